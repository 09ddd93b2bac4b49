#include <gtest/gtest.h>

#include "mocarc/files.hpp"
#include "mocarc/recording.hpp"
#include "mocarc/sha256.hpp"
#include "test_support.hpp"

namespace mocarc {

TEST(Sha256, KnownVectors) {
  EXPECT_EQ(sha256_hex(std::string()), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex(std::string("abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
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

}  // namespace mocarc
