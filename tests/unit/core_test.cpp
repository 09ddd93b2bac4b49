#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "container/layout.hpp"
#include "mocarc/files.hpp"
#include "mocarc/recording_io.hpp"
#include "mocarc/recording.hpp"
#include "mocarc/sha256.hpp"
#include "test_support.hpp"

namespace mocarc {

TEST(Sha256, KnownVectors) {
  EXPECT_EQ(sha256_hex(std::string()), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex(std::string("abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

// The stored error tables are float32 and never below the measured errors (spec/FORMAT.md §3.6). Runs in the
// sanitizer build too: GCC 12 at -O2 with AddressSanitizer was seen to drop a double -> float -> double round trip.
TEST(Layout, RoundUpFloat32IsAFloatNotBelow) {
  for (double x : {-66.430480155941154, 0.1, 1.0 / 3.0, 0.4998765, 1e-9, 123456.789, -1e-30, 0.0, 3.0}) {
    volatile double xv = x;  // not a constant the compiler folds
    const double r = mocarc::layout::round_up_float32(xv);
    EXPECT_GE(r, x) << x;
    EXPECT_EQ(r, static_cast<double>(static_cast<float>(r))) << x;
    EXPECT_LE(r - x, std::fabs(x) * 1.2e-7) << x;  // within one float32 ulp
  }
  EXPECT_TRUE(std::isinf(mocarc::layout::round_up_float32(INFINITY)));
}

TEST(Recording, ResizeMakesAllGaps) {
  Recording r;
  r.resize(4, 2);
  EXPECT_EQ(r.xyz.size(), 24u);
  EXPECT_EQ(r.valid.size(), 8u);
  EXPECT_FALSE(r.is_valid(3, 1));
  r.rate_hz = 100;
  std::string why;
  EXPECT_TRUE(recording_is_consistent(r, &why)) << why;
  r.valid[0] = 1;  // present but NaN
  EXPECT_FALSE(recording_is_consistent(r, &why));
}

TEST(Units, MillimetresPerUnit) {
  EXPECT_EQ(millimetres_per_unit("m"), 1000.0);
  EXPECT_EQ(millimetres_per_unit("mm"), 1.0);
  EXPECT_EQ(millimetres_per_unit("furlong"), 0.0);
}

TEST(Files, AtomicWriteLeavesNoTemporary) {
  test::TempDir dir;
  const std::string target = dir.file("out.bin");
  const std::vector<std::uint8_t> bytes = {1, 2, 3};
  ASSERT_TRUE(write_file_atomic(target, bytes).ok());
  auto back = read_file_bytes(target);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(*back, bytes);
  int entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, 1);
}

TEST(Files, MissingFileIsInputError) {
  auto r = read_file_bytes("/nonexistent/file.trc");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().kind, ErrorKind::input);
  EXPECT_NE(r.error().message.find("/nonexistent/file.trc"), std::string::npos);
}

// The mapped bytes are the file's; an empty file is not mapped (read it instead); a missing one is an input
// error naming it. A C3D read through the map gives the same recording as one read by copy.
TEST(Files, MappedFileHoldsTheFile) {
  test::TempDir dir;
  const std::string target = dir.file("data.bin");
  std::vector<std::uint8_t> bytes(70000);
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<std::uint8_t>(i * 7 + i / 300);
  ASSERT_TRUE(write_file_atomic(target, bytes).ok());
  auto m = MappedFile::open(target);
  ASSERT_TRUE(m.ok());
  ASSERT_TRUE(m->mapped());
  EXPECT_TRUE(std::equal(bytes.begin(), bytes.end(), m->bytes().begin(), m->bytes().end()));
  MappedFile moved = std::move(*m);
  EXPECT_FALSE(m->mapped());
  EXPECT_EQ(moved.bytes().size(), bytes.size());

  const std::string empty = dir.file("empty.bin");
  ASSERT_TRUE(write_file_atomic(empty, std::vector<std::uint8_t>{}).ok());
  auto e = MappedFile::open(empty);
  ASSERT_TRUE(e.ok());
  EXPECT_FALSE(e->mapped());

  auto missing = MappedFile::open("/nonexistent/file.c3d");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().kind, ErrorKind::input);
  EXPECT_NE(missing.error().message.find("/nonexistent/file.c3d"), std::string::npos);
}

TEST(Files, MappedReadGivesTheSameRecording) {
  const std::string path = std::string(MOCARC_SOURCE_DIR) + "/samples/cmu_85_02_dance.c3d";
  ReadOptions copy, map;
  map.map_file = true;
  auto a = read_recording(path, copy), b = read_recording(path, map);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->xyz.size(), b->xyz.size());
  EXPECT_TRUE(std::equal(a->xyz.begin(), a->xyz.end(), b->xyz.begin(), b->xyz.end(),
                         [](double x, double y) { return std::isnan(x) ? std::isnan(y) : x == y; }));
  EXPECT_EQ(a->valid, b->valid);
  EXPECT_EQ(a->source.sha256, b->source.sha256);
  ASSERT_EQ(a->attachments.size(), b->attachments.size());
  for (std::size_t i = 0; i < a->attachments.size(); ++i) EXPECT_EQ(a->attachments[i].bytes, b->attachments[i].bytes);
}

}  // namespace mocarc
