// Mangled inputs (issue "hostile input"): a TRC, CSV or C3D with bytes flipped or cut is either rejected as
// invalid input (ErrorKind::input, a message naming the file) or, if it still reads, packs into an archive
// that verifies. Runs on the shipped samples, so it needs no ../shared.
#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include "mocarc/files.hpp"
#include "mocarc/pipeline.hpp"
#include "mocarc/recording_io.hpp"
#include "test_support.hpp"

namespace mocarc {
namespace {

void mangle_and_pack(const std::string& sample, const std::string& ext, unsigned seed) {
  auto bytes = read_file_bytes(std::string(MOCARC_SOURCE_DIR) + "/" + sample);
  ASSERT_TRUE(bytes.ok());
  std::mt19937 rng(seed);
  test::TempDir dir;
  int rejected = 0, packed = 0;
  for (int trial = 0; trial < 24; ++trial) {
    std::vector<std::uint8_t> b = *bytes;
    if (trial % 3 == 0) {
      b.resize(std::uniform_int_distribution<std::size_t>(0, b.size() - 1)(rng));  // cut anywhere
    } else {
      for (int k = 0; k < 1 + trial % 4; ++k) b[std::uniform_int_distribution<std::size_t>(0, b.size() - 1)(rng)] ^= 0x5a;
    }
    const std::string in = dir.file("in" + std::to_string(trial) + ext);
    std::ofstream(in, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    auto rec = read_recording(in);
    if (!rec) {
      EXPECT_EQ(rec.error().kind, ErrorKind::input);
      EXPECT_NE(rec.error().message.find(in), std::string::npos) << rec.error().message;
      ++rejected;
      continue;
    }
    PackSettings s;
    s.target = {TargetKind::max_abs_error, 0.5};
    const std::string out = dir.file("a" + std::to_string(trial) + ".mocarc");
    auto p = pack_recording(*rec, out, s);
    if (!p) {
      // A readable but absurd recording (e.g. a flipped exponent giving 1e30 mm) may be refused, cleanly.
      EXPECT_NE(p.error().kind, ErrorKind::verification) << p.error().message;
      EXPECT_FALSE(std::filesystem::exists(out));
      ++rejected;
      continue;
    }
    auto reader = ArchiveReader::open(out);
    ASSERT_TRUE(reader.ok()) << reader.error().message;
    EXPECT_TRUE(reader->check_integrity().ok()) << sample << " trial " << trial;
    ++packed;
  }
  std::cout << sample << ": " << packed << " mangled copies packed and verified, " << rejected << " rejected\n";
}

TEST(MangledInput, C3dTrcCsvRejectedOrArchivedAndVerified) {
  mangle_and_pack("samples/Eb015pi.c3d", ".c3d", 1);
  mangle_and_pack("samples/cmu_85_02_dance.c3d", ".c3d", 2);
  mangle_and_pack("samples/vicon_nexus_markers.csv", ".csv", 3);
  mangle_and_pack("tests/golden/sources/synthetic.trc", ".trc", 4);
}

}  // namespace
}  // namespace mocarc
