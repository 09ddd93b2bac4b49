// Golden archives (tests/golden/v<VERSION>/, made by tests/golden/make_golden.sh): every archive of every
// released format version decodes, in every test run, to its pinned output within 1e-9 mm, shows its pinned
// inspect facts and passes every integrity check; the Python reference decoder agrees when it can run.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>

#include "cli_support.hpp"
#include "mocarc/archive.hpp"
#include "mocarc/recording_io.hpp"

namespace mocarc {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> golden_archives() {
  std::vector<fs::path> out;
  const fs::path dir = fs::path(MOCARC_SOURCE_DIR) / "tests" / "golden";
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().extension() == ".mocarc") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

fs::path sibling(const fs::path& archive, const std::string& suffix) {
  return archive.parent_path() / (archive.stem().string() + suffix);
}

void expect_same_coordinates(const Recording& expected, const Recording& got, const std::string& what) {
  ASSERT_EQ(expected.marker_names, got.marker_names) << what;
  ASSERT_EQ(expected.n_frames, got.n_frames) << what;
  ASSERT_EQ(expected.valid, got.valid) << what;
  double worst = 0;
  const double mm = millimetres_per_unit(got.units);
  for (std::size_t i = 0; i < expected.xyz.size(); ++i)
    if (expected.valid[i / 3]) worst = std::max(worst, std::fabs(expected.xyz[i] - got.xyz[i]) * mm);
  EXPECT_LE(worst, 1e-9) << what << ": decoded coordinates moved by " << worst << " mm";
}

TEST(Golden, EveryGoldenArchiveDecodesToItsPinnedOutput) {
  const auto archives = golden_archives();
  ASSERT_GE(archives.size(), 2u) << "tests/golden/ holds no archives (run tests/golden/make_golden.sh)";
  std::set<std::string> schemes;
  for (const auto& a : archives) {
    SCOPED_TRACE(a.string());
    auto r = ArchiveReader::open(a.string());
    ASSERT_TRUE(r.ok()) << r.error().message;
    for (const auto& c : r->check_all()) EXPECT_TRUE(c.ok) << c.part << " " << c.check << ": " << c.message;
    auto decoded = r->decode();
    ASSERT_TRUE(decoded.ok()) << decoded.error().message;
    auto expected = read_recording(sibling(a, ".expected.csv").string());
    ASSERT_TRUE(expected.ok()) << expected.error().message;
    expect_same_coordinates(*expected, *decoded, a.filename().string());
    // The inspect facts.
    const auto facts = nlohmann::json::parse(test::slurp(sibling(a, ".inspect.json").string()));
    const ArchiveSummary& s = r->summary();
    EXPECT_EQ(facts["format_version"], s.format_version);
    EXPECT_EQ(facts["scheme"]["name"], s.layout.scheme);
    EXPECT_EQ(facts["recording"]["markers"], s.marker_names.size());
    EXPECT_EQ(facts["recording"]["frames"], s.n_frames);
    EXPECT_EQ(facts["recording"]["rate_hz"], s.rate_hz);
    EXPECT_EQ(facts["recording"]["units"], s.units);
    EXPECT_EQ(facts["recording"]["first_frame"], s.first_frame);
    EXPECT_EQ(facts["recording"]["gap_samples"], s.n_gap_samples);
    EXPECT_EQ(facts["source"]["sha256"], s.source.sha256);
    EXPECT_EQ(facts["target"]["value"], s.target.value);
    EXPECT_EQ(facts["attachments"].size(), s.attachment_names.size());
    for (std::size_t m = 0; m < s.marker_names.size(); ++m) EXPECT_EQ(facts["markers"][m]["name"], s.marker_names[m]);
    schemes.insert(s.layout.scheme);
  }
  EXPECT_TRUE(schemes.count("mocarc-dct") && schemes.count("study-fft")) << "a golden archive per scheme";
}

TEST(Golden, PythonReferenceDecoderAgrees) {
  if (std::system("/usr/bin/python3 -c 'import numpy, h5py, zstandard' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 lacks numpy, h5py or zstandard; reference decoder not run";
  test::TempDir dir;
  const std::string script = std::string(MOCARC_SOURCE_DIR) + "/spec/reference_decoder/decode_archive.py";
  for (const auto& a : golden_archives()) {
    SCOPED_TRACE(a.string());
    const std::string out = dir.file(a.stem().string() + ".csv");
    const int rc = std::system(("/usr/bin/python3 " + test::q(script) + " " + test::q(a.string()) + " " + test::q(out) +
                                " --check-fixity").c_str());
    ASSERT_EQ(rc, 0) << "the reference decoder failed (or found a fixity difference)";
    auto expected = read_recording(sibling(a, ".expected.csv").string());
    auto got = read_recording(out);
    ASSERT_TRUE(expected.ok() && got.ok()) << (got.ok() ? "" : got.error().message);
    expect_same_coordinates(*expected, *got, "reference decoder on " + a.filename().string());
  }
}

}  // namespace
}  // namespace mocarc
