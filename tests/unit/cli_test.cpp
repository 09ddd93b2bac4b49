// CLI behaviour as a user meets it: exit codes (README "Exit codes"), messages, nothing half-written.
#include <hdf5.h>

#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_support.hpp"
#include "mocarc/recording_io.hpp"

namespace mocarc {
namespace {

using test::q;
using test::run_mocarc;

const char* kSmallTrc =
    "PathFileType\t4\t(X/Y/Z)\tsmall.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
    "100\t100\t4\t2\tmm\t100\t1\t4\n"
    "Frame#\tTime\tA\t\t\tB\t\t\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
    "\n"
    "1\t0.00\t1.0\t2.0\t3.0\t4.0\t5.0\t6.0\n"
    "2\t0.01\t1.1\t2.1\t3.1\t\t\t\n"
    "3\t0.02\t1.2\t2.2\t3.2\t4.2\t5.2\t6.2\n"
    "4\t0.03\t1.3\t2.3\t3.3\t4.3\t5.3\t6.3\n";

class Cli : public ::testing::Test {
 protected:
  test::TempDir dir;
  std::string trc() {
    const std::string p = dir.file("small.trc");
    test::write_text(p, kSmallTrc);
    return p;
  }
  void expect_failure(const test::RunResult& r, int code, const std::string& must_mention) {
    EXPECT_EQ(r.exit_code, code) << r.err;
    EXPECT_NE(r.err.find(must_mention), std::string::npos) << "stderr: " << r.err;
  }
};

TEST_F(Cli, PackMissingInputIsExit3AndWritesNothing) {
  auto r = run_mocarc("pack " + q(dir.file("nope.trc")) + " -o " + q(dir.file("a.mocarc")));
  expect_failure(r, 3, "nope.trc");
  EXPECT_EQ(test::count_files(dir.path()), 0);
}

TEST_F(Cli, PackEmptyFileIsExit3) {
  test::write_text(dir.file("empty.trc"), "");
  auto r = run_mocarc("pack " + q(dir.file("empty.trc")) + " -o " + q(dir.file("a.mocarc")));
  expect_failure(r, 3, "empty.trc");
  EXPECT_FALSE(std::filesystem::exists(dir.file("a.mocarc")));
}

TEST_F(Cli, PackBinaryGarbageIsExit3) {
  std::string junk;
  for (int i = 0; i < 4096; ++i) junk.push_back(static_cast<char>((i * 7919) & 0xff));
  test::write_text(dir.file("junk.trc"), junk);
  auto r = run_mocarc("pack " + q(dir.file("junk.trc")) + " -o " + q(dir.file("a.mocarc")));
  expect_failure(r, 3, "junk.trc");
  EXPECT_EQ(test::count_files(dir.path()), 1);
}

TEST_F(Cli, PackTrcCutMidRowIsExit3) {
  std::string text = kSmallTrc;
  text.resize(text.size() - 12);  // the last row loses its last fields
  test::write_text(dir.file("cut.trc"), text);
  auto r = run_mocarc("pack " + q(dir.file("cut.trc")) + " -o " + q(dir.file("a.mocarc")));
  expect_failure(r, 3, "cut.trc");
  EXPECT_FALSE(std::filesystem::exists(dir.file("a.mocarc")));
}

TEST_F(Cli, PackWrongColumnCountIsExit3) {
  std::string text = kSmallTrc;
  text += "5\t0.04\t1.4\t2.4\t3.4\t4.4\t5.4\t6.4\t7.7\n";
  test::write_text(dir.file("cols.trc"), text);
  auto r = run_mocarc("pack " + q(dir.file("cols.trc")) + " -o " + q(dir.file("a.mocarc")));
  expect_failure(r, 3, "cols.trc");
  EXPECT_FALSE(std::filesystem::exists(dir.file("a.mocarc")));
}

TEST_F(Cli, BadUsageIsExit2) {
  EXPECT_EQ(run_mocarc("").exit_code, 2);
  EXPECT_EQ(run_mocarc("pack " + q(trc())).exit_code, 2);  // no -o
  EXPECT_EQ(run_mocarc("pack " + q(trc()) + " -o x.mocarc --max-error abc").exit_code, 2);
  EXPECT_EQ(run_mocarc("pack " + q(trc()) + " -o x.mocarc --max-error 1furlong").exit_code, 2);
  EXPECT_EQ(run_mocarc("pack " + q(trc()) + " -o x.mocarc --max-error 0.5 --max-relative-error 0.1").exit_code, 2);
  EXPECT_EQ(run_mocarc("frobnicate").exit_code, 2);
  EXPECT_EQ(run_mocarc("pack " + q(trc()) + " -o x.mocarc --meta novalue").exit_code, 2);
  // One value per key: a repeated key is refused rather than the first value silently lost.
  expect_failure(run_mocarc("pack " + q(trc()) + " -o x.mocarc --meta performer=A --meta piece=P --meta performer=B"), 2,
                 "--meta performer is given twice ('A' and 'B')");
  // Counts are whole numbers >= 0: "-5" used to be read as 2^64 - 5 (study --frames -5 studied every frame).
  expect_failure(run_mocarc("pack " + q(trc()) + " -o x.mocarc --scheme study-fft --window -1"), 2,
                 "--window: must be a whole number >= 0, not '-1'");
  expect_failure(run_mocarc("pack " + q(trc()) + " -o x.mocarc --scheme study-fft --overlap -3"), 2, "--overlap");
  expect_failure(run_mocarc("study " + q(trc()) + " -o " + q(dir.file("st")) + " --frames -5"), 2,
                 "--frames: must be a whole number >= 0, not '-5'");
  EXPECT_FALSE(std::filesystem::exists("x.mocarc"));
  EXPECT_FALSE(std::filesystem::exists(dir.file("st")));
}

TEST_F(Cli, ExistingOutputNeedsForce) {
  const std::string out = dir.file("a.mocarc");
  test::write_text(out, "precious");
  auto r = run_mocarc("pack " + q(trc()) + " -o " + q(out));
  expect_failure(r, 4, "a.mocarc");
  EXPECT_EQ(test::slurp(out), "precious");
  r = run_mocarc("pack " + q(trc()) + " -o " + q(out) + " --force");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(test::slurp(out), "precious");
  // unpack refuses too.
  const std::string back = dir.file("back.trc");
  test::write_text(back, "keep");
  r = run_mocarc("unpack " + q(out) + " -o " + q(back));
  expect_failure(r, 4, "back.trc");
  EXPECT_EQ(test::slurp(back), "keep");
}

TEST_F(Cli, OutputInMissingFolderIsExit4) {
  auto r = run_mocarc("pack " + q(trc()) + " -o " + q(dir.file("no/such/dir/a.mocarc")));
  EXPECT_EQ(r.exit_code, 4) << r.err;
}

TEST_F(Cli, PackUnpackKeepsGapsNamesAndBound) {
  const std::string out = dir.file("a.mocarc"), back = dir.file("back.trc");
  auto r = run_mocarc("pack " + q(trc()) + " -o " + q(out) + " --max-error 0.05");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_mocarc("unpack " + q(out) + " -o " + q(back));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto a = read_recording(dir.file("small.trc"));
  auto b = read_recording(back);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->marker_names, b->marker_names);
  EXPECT_EQ(a->valid, b->valid);
  EXPECT_EQ(a->rate_hz, b->rate_hz);
  EXPECT_EQ(a->first_frame, b->first_frame);
  for (std::size_t i = 0; i < a->valid.size(); ++i) {
    if (!a->valid[i]) continue;
    for (int k = 0; k < 3; ++k) EXPECT_LE(std::fabs(a->xyz[i * 3 + k] - b->xyz[i * 3 + k]), 0.05);
  }
}

TEST_F(Cli, InspectJsonShowsMetadataAndScheme) {
  const std::string out = dir.file("a.mocarc");
  auto r = run_mocarc("pack " + q(trc()) + " -o " + q(out) +
                      " --meta performer='Ana Perez' --meta piece=Okitsu --meta section='part 3'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_mocarc("inspect --json " + q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["metadata"]["performer"], "Ana Perez");
  EXPECT_EQ(j["metadata"]["piece"], "Okitsu");
  EXPECT_EQ(j["metadata"]["section"], "part 3");
  EXPECT_EQ(j["metadata"].size(), 3u) << "only the given metadata, not the fixity digest";
  EXPECT_FALSE(j["scheme"]["params"].contains("fixity_sha256"));
  EXPECT_EQ(j["format_version"], "1.1");
  EXPECT_EQ(j["recording"]["markers"], 2);
  EXPECT_EQ(j["recording"]["frames"], 4);
  EXPECT_EQ(j["recording"]["gap_samples"], 1);
  EXPECT_TRUE(j["scheme"].contains("name"));
  EXPECT_TRUE(j["scheme"].contains("params"));
}

TEST_F(Cli, InspectTableHasOneColumnPerAxis) {
  // Names of unequal length: the table pads them, so that every row's separator and axes line up.
  std::string text = kSmallTrc;
  text.replace(text.find("\tB\t"), 3, "\tLongMarkerName\t");
  const std::string in = dir.file("names.trc"), out = dir.file("n.mocarc");
  test::write_text(in, text);
  auto r = run_mocarc("pack " + q(in) + " -o " + q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_mocarc("inspect " + q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream lines(r.out);
  std::vector<std::string> rows;
  for (std::string line; std::getline(lines, line);)
    if (line.rfind("  marker ", 0) == 0 || line.rfind("  A ", 0) == 0 || line.rfind("  LongMarkerName ", 0) == 0)
      rows.push_back(line);
  ASSERT_EQ(rows.size(), 3u) << r.out;
  for (const auto& row : rows) {
    EXPECT_EQ(row.find('|'), rows[0].find('|')) << r.out;
    EXPECT_EQ(row.size(), rows[0].size()) << r.out;
    std::istringstream words(row);
    std::size_t n = 0;
    for (std::string w; words >> w;) ++n;
    EXPECT_EQ(n, 8u) << "a name, three errors, the separator, three rates, none run together: " << row;
  }
}

// A longer synthetic TRC: 3 markers x 400 frames of smooth motion with a gap.
std::string long_trc(const test::TempDir& dir) {
  std::ostringstream o;
  o << "PathFileType\t4\t(X/Y/Z)\tlong.trc\n"
    << "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
    << "100\t100\t400\t3\tmm\t100\t1\t400\nFrame#\tTime\tP\t\t\tQ\t\t\tR\t\t\t\n"
    << "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3\n\n";
  o.precision(17);
  for (int f = 0; f < 400; ++f) {
    o << f + 1 << "\t" << f / 100.0;
    for (int m = 0; m < 3; ++m) {
      if (m == 1 && f >= 100 && f < 130) {
        o << "\t\t\t";
        continue;
      }
      const double t = f / 100.0;
      o << "\t" << 500 + 100 * std::sin(t * (1 + m)) << "\t" << 900 + 40 * std::cos(2 * t + m) << "\t" << 300 + 10 * t * t;
    }
    o << "\n";
  }
  const std::string p = dir.file("long.trc");
  test::write_text(p, o.str());
  return p;
}

TEST_F(Cli, StudySchemeOptionsAreStored) {
  const std::string out = dir.file("a.mocarc");
  auto r = run_mocarc("pack " + q(long_trc(dir)) + " -o " + q(out) + " --window 128 --overlap 32 --select power");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_mocarc("inspect --json " + q(out));
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["scheme"]["name"], "study-fft");
  EXPECT_EQ(j["scheme"]["params"]["window"], 128);
  EXPECT_EQ(j["scheme"]["params"]["overlap"], 32);
  EXPECT_EQ(j["scheme"]["params"]["select"], "power");
}

// Flips one byte inside the first payload chunk, found through HDF5 itself.
void flip_payload_byte(const std::string& path) {
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  hid_t d = H5Dopen2(f, "/codec/payload", H5P_DEFAULT);
  hsize_t offset[1];
  unsigned mask = 0;
  haddr_t addr = 0;
  hsize_t size = 0;
  hid_t space = H5Dget_space(d);
  ASSERT_GE(H5Dget_chunk_info(d, space, 0, offset, &mask, &addr, &size), 0);
  ASSERT_GT(size, 8u);
  H5Sclose(space);
  H5Dclose(d);
  H5Fclose(f);
  std::fstream io(path, std::ios::in | std::ios::out | std::ios::binary);
  io.seekg(static_cast<std::streamoff>(addr + size / 2));
  char c = 0;
  io.read(&c, 1);
  c = static_cast<char>(c ^ 0x5a);
  io.seekp(static_cast<std::streamoff>(addr + size / 2));
  io.write(&c, 1);
}

TEST_F(Cli, VerifyGoodAndDamaged) {
  const std::string out = dir.file("a.mocarc");
  ASSERT_EQ(run_mocarc("pack " + q(trc()) + " -o " + q(out)).exit_code, 0);
  auto r = run_mocarc("verify " + q(out));
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  r = run_mocarc("verify --json " + q(out) + " --against " + q(dir.file("small.trc")));
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_LE(j["measured"]["max_abs_error_mm"].get<double>(), 0.5);
  flip_payload_byte(out);
  r = run_mocarc("verify " + q(out));
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("FAILED"), std::string::npos);
  r = run_mocarc("unpack " + q(out) + " -o " + q(dir.file("x.trc")));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.trc")));
}

TEST_F(Cli, NewerMajorVersionIsRefused) {
  const std::string out = dir.file("a.mocarc");
  ASSERT_EQ(run_mocarc("pack " + q(trc()) + " -o " + q(out)).exit_code, 0);
  hid_t f = H5Fopen(out.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  H5Adelete(f, "format_version");
  hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, H5T_VARIABLE);
  hid_t s = H5Screate(H5S_SCALAR);
  hid_t a = H5Acreate2(f, "format_version", t, s, H5P_DEFAULT, H5P_DEFAULT);
  const char* v = "2.0";
  H5Awrite(a, t, &v);
  H5Aclose(a);
  H5Sclose(s);
  H5Tclose(t);
  H5Fclose(f);
  auto r = run_mocarc("inspect " + q(out));
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("2.0"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("newer"), std::string::npos) << r.err;
}

TEST_F(Cli, NotAnArchiveIsExit3) {
  test::write_text(dir.file("x.mocarc"), "hello");
  auto r = run_mocarc("inspect " + q(dir.file("x.mocarc")));
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("x.mocarc"), std::string::npos);
  r = run_mocarc("verify " + q(dir.file("missing.mocarc")));
  EXPECT_EQ(r.exit_code, 3);
}

TEST_F(Cli, PartialUnpackSelectsMarkersAndTime) {
  const std::string out = dir.file("a.mocarc");
  ASSERT_EQ(run_mocarc("pack " + q(trc()) + " -o " + q(out)).exit_code, 0);
  auto r = run_mocarc("unpack " + q(out) + " -o " + q(dir.file("b.csv")) + " --markers B --from 0.01 --to 0.03");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto b = read_recording(dir.file("b.csv"));
  ASSERT_TRUE(b.ok()) << b.error().message;
  EXPECT_EQ(b->marker_names, std::vector<std::string>{"B"});
  EXPECT_EQ(b->n_frames, 2u);
  EXPECT_EQ(b->first_frame, 2);
  EXPECT_FALSE(b->is_valid(0, 0));  // frame 2 of B is a gap
  EXPECT_NEAR(b->at(1, 0, 0), 4.2, 0.5);
  EXPECT_EQ(run_mocarc("unpack " + q(out) + " -o " + q(dir.file("c.csv")) + " --markers Nope").exit_code, 2);
}

// A time range that holds no frame is refused, naming the archive and the recording's end, and writes nothing.
// (The fixture: 4 frames at 100 Hz, at 0, 0.01, 0.02 and 0.03 s.)
TEST_F(Cli, UnpackOfAnEmptyTimeRangeIsAUsageError) {
  const std::string out = dir.file("a.mocarc");
  ASSERT_EQ(run_mocarc("pack " + q(trc()) + " -o " + q(out)).exit_code, 0);
  const std::string csv = dir.file("b.csv");
  auto r = run_mocarc("unpack " + q(out) + " -o " + q(csv) + " --from 0.035");
  expect_failure(r, 2, "a.mocarc");
  EXPECT_NE(r.err.find("4 frames at 100 Hz, the last at 0.03 s"), std::string::npos) << r.err;
  r = run_mocarc("unpack " + q(out) + " -o " + q(csv) + " --from 0.011 --to 0.019");
  expect_failure(r, 2, "no frame lies in [0.011 s, 0.019 s)");
  expect_failure(run_mocarc("unpack " + q(out) + " -o " + q(csv) + " --from 0.02 --to 0.01"), 2, "--to must be after --from");
  // A time far past the end is the end (it once overflowed its conversion to a frame: --to inf held no frame).
  expect_failure(run_mocarc("unpack " + q(out) + " -o " + q(csv) + " --from 1e300"), 2, "after the recording's last frame");
  expect_failure(run_mocarc("unpack " + q(out) + " -o " + q(csv) + " --from nan"), 2, "--from must be a number of seconds");
  expect_failure(run_mocarc("unpack " + q(out) + " -o " + q(csv) + " --markers ''"), 2, "--markers names no marker");
  EXPECT_EQ(test::count_files(dir.path()), 2);  // small.trc and a.mocarc: no output was written
  r = run_mocarc("unpack " + q(out) + " -o " + q(csv) + " --to inf");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto whole = read_recording(csv);
  ASSERT_TRUE(whole.ok()) << whole.error().message;
  EXPECT_EQ(whole->n_frames, 4u);
  // The last frame alone, and a --to past the end, which stops at the last frame.
  r = run_mocarc("unpack " + q(out) + " -o " + q(csv) + " --from 0.03 --to 1e300 --force");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto b = read_recording(csv);
  ASSERT_TRUE(b.ok()) << b.error().message;
  EXPECT_EQ(b->n_frames, 1u);
  EXPECT_EQ(b->first_frame, 4);
  // A folder in the output's place is named as one, with or without --force.
  const std::string folder = dir.file("c.csv");
  std::filesystem::create_directory(folder);
  expect_failure(run_mocarc("unpack " + q(out) + " -o " + q(folder)), 4, "c.csv: is a directory");
  expect_failure(run_mocarc("unpack " + q(out) + " -o " + q(folder) + " --force"), 4, "c.csv: is a directory");
}

}  // namespace
}  // namespace mocarc
