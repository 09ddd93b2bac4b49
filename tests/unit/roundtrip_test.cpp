// Round trips over every real recording in ../shared/data at several bounds (ACL-style regression):
// pack with the library's pipeline, re-open, decode, and check every valid sample and the gaps exactly.
#include <gtest/gtest.h>

#include <cmath>

#include "mocarc/pipeline.hpp"
#include "mocarc/recording_io.hpp"
#include "test_support.hpp"

namespace mocarc {
namespace {

struct Case {
  std::string scheme;
  UserTarget target;
  std::size_t window = 1024, overlap = 0;
};

void round_trip(const std::string& path, const Case& c) {
  SCOPED_TRACE(path + " scheme " + c.scheme + " target " + std::to_string(c.target.value));
  auto rec = read_recording(path);
  if (!rec) {
    // Known-malformed inputs are rejected with a message naming the file, never a crash.
    EXPECT_EQ(rec.error().kind, ErrorKind::input);
    EXPECT_NE(rec.error().message.find(path), std::string::npos);
    return;
  }
  test::TempDir dir;
  PackSettings s;
  s.scheme = c.scheme;
  s.target = c.target;
  s.window = c.window;
  s.overlap = c.overlap;
  s.threads = 2;
  auto packed = pack_recording(*rec, dir.file("a.mocarc"), s);
  ASSERT_TRUE(packed.ok()) << packed.error().message;
  auto reader = ArchiveReader::open(dir.file("a.mocarc"));
  ASSERT_TRUE(reader.ok()) << reader.error().message;
  auto decoded = reader->decode();
  ASSERT_TRUE(decoded.ok()) << decoded.error().message;
  EXPECT_EQ(decoded->marker_names, rec->marker_names);
  EXPECT_EQ(decoded->n_frames, rec->n_frames);
  EXPECT_EQ(decoded->rate_hz, rec->rate_hz);
  EXPECT_EQ(decoded->first_frame, rec->first_frame);
  EXPECT_EQ(decoded->units, rec->units);
  ASSERT_EQ(decoded->valid, rec->valid) << "gaps must come back exactly";
  const double mm = millimetres_per_unit(rec->units);
  double worst = 0;
  std::size_t over = 0;
  for (std::size_t i = 0; i < rec->valid.size(); ++i) {
    if (!rec->valid[i]) continue;
    for (int a = 0; a < 3; ++a) {
      const double e = std::fabs(decoded->xyz[i * 3 + a] - rec->xyz[i * 3 + a]) * mm;
      worst = std::max(worst, e);
      if (c.target.kind == TargetKind::max_abs_error && !(e <= c.target.value)) ++over;
    }
  }
  EXPECT_EQ(over, 0u) << "samples beyond the bound; worst " << worst << " mm";
  if (c.target.kind == TargetKind::max_error_rate) {
    const Comparison cmp = compare_recordings(*rec, *decoded);
    EXPECT_LE(cmp.max_error_rate, c.target.value);
  }
  // The attachments (C3D header, parameters, analog, residuals) come back byte-identical.
  ASSERT_EQ(decoded->attachments.size(), rec->attachments.size());
  for (std::size_t i = 0; i < rec->attachments.size(); ++i) {
    EXPECT_EQ(decoded->attachments[i].name, rec->attachments[i].name);
    EXPECT_EQ(decoded->attachments[i].bytes, rec->attachments[i].bytes);
  }
  EXPECT_EQ(decoded->events.size(), rec->events.size());
  EXPECT_EQ(decoded->properties, rec->properties);
}

std::vector<std::string> all_recordings() {
  std::vector<std::string> files;
  for (const char* ext : {".trc", ".csv", ".c3d"})
    for (auto& f : test::shared_files(ext)) files.push_back(f);
  return files;
}

TEST(RoundTrip, EveryRealRecordingDefaultSchemeAtThreeBounds) {
  MOCARC_REQUIRE_SHARED_DATA();
  for (const auto& f : all_recordings())
    for (double mm : {0.1, 0.5, 1.0}) round_trip(f, {std::string(kDefaultScheme), {TargetKind::max_abs_error, mm}});
}

TEST(RoundTrip, EveryRealTextRecordingStudySchemeAbsoluteAndRate) {
  MOCARC_REQUIRE_SHARED_DATA();
  for (const char* ext : {".trc", ".csv"})
    for (const auto& f : test::shared_files(ext)) {
      round_trip(f, {std::string(kStudyScheme), {TargetKind::max_abs_error, 0.5}, 128, 32});
      round_trip(f, {std::string(kStudyScheme), {TargetKind::max_error_rate, 0.05}, 1024, 0});
    }
}

TEST(RoundTrip, DefaultSchemeMeetsTheStudyErrorRate) {
  MOCARC_REQUIRE_SHARED_DATA();
  for (const char* ext : {".trc", ".csv"})
    for (const auto& f : test::shared_files(ext))
      round_trip(f, {std::string(kDefaultScheme), {TargetKind::max_error_rate, 0.05}});
}

}  // namespace
}  // namespace mocarc

namespace mocarc {
namespace {

// The container's own bytes (spec/FORMAT.md §3.1): archive file minus coded payload, at 0.5 mm. Format 1.1
// measured 4999 B for a 41-marker, 100-frame TRC and 7409 B for a 41-marker dance C3D with its attachments
// (the 1.0 draft: 10942 and 15161); the limits leave room for small changes, not for a return of per-object
// overhead. Vicon.c3d's 1.7 MB of float analog data go through the lane-delta transform (spec §3.4).
TEST(RoundTrip, ContainerOverheadStaysSmall) {
  MOCARC_REQUIRE_SHARED_DATA();
  struct Want {
    const char* file;
    std::uint64_t max_overhead;
  };
  for (const Want& w : {Want{"btkdata/ballet_reduced.trc", 5600}, Want{"choreonet/mm_hez_03_1.c3d", 8000},
                        Want{"ezc3d/Vicon.c3d", 560000}}) {
    const std::string path = test::shared_data_dir() + "/" + w.file;
    SCOPED_TRACE(path);
    auto rec = read_recording(path);
    ASSERT_TRUE(rec.ok()) << rec.error().message;
    test::TempDir dir;
    auto packed = pack_recording(*rec, dir.file("a.mocarc"), PackSettings{});
    ASSERT_TRUE(packed.ok()) << packed.error().message;
    auto r = ArchiveReader::open(dir.file("a.mocarc"));
    ASSERT_TRUE(r.ok()) << r.error().message;
    const std::uint64_t overhead = r->summary().file_bytes - r->summary().payload_bytes;
    EXPECT_LE(overhead, w.max_overhead) << "archive " << r->summary().file_bytes << " B, payload "
                                        << r->summary().payload_bytes << " B";
    auto d = r->decode();
    ASSERT_TRUE(d.ok()) << d.error().message;
    ASSERT_EQ(d->attachments.size(), rec->attachments.size());
    for (std::size_t i = 0; i < d->attachments.size(); ++i) EXPECT_EQ(d->attachments[i].bytes, rec->attachments[i].bytes);
  }
}

}  // namespace
}  // namespace mocarc
