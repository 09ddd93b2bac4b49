// ezc3d/Vicon.c3d and pyomeca/markers.csv are the same Vicon trial (C3D and its Nexus CSV export): they must
// agree sample for sample, gaps included, and so must their archives.
#include <gtest/gtest.h>

#include <cmath>

#include "mocarc/pipeline.hpp"
#include "mocarc/recording_io.hpp"
#include "test_support.hpp"

namespace mocarc {
namespace {

// Nexus writes "Subject:Marker"; the C3D label is the marker name, possibly with the same prefix.
std::string strip_subject(const std::string& s) {
  const auto colon = s.rfind(':');
  return colon == std::string::npos ? s : s.substr(colon + 1);
}

void expect_same_trial(const Recording& c3d, const Recording& csv, double tol_mm) {
  ASSERT_EQ(c3d.n_markers(), csv.n_markers());
  ASSERT_EQ(c3d.n_frames, csv.n_frames);
  EXPECT_EQ(c3d.rate_hz, csv.rate_hz);
  for (std::size_t m = 0; m < c3d.n_markers(); ++m)
    EXPECT_EQ(strip_subject(c3d.marker_names[m]), strip_subject(csv.marker_names[m]));
  std::size_t gaps = 0;
  double worst = 0;
  for (std::size_t f = 0; f < c3d.n_frames; ++f)
    for (std::size_t m = 0; m < c3d.n_markers(); ++m) {
      ASSERT_EQ(c3d.is_valid(f, m), csv.is_valid(f, m)) << "frame " << f << " marker " << c3d.marker_names[m];
      if (!c3d.is_valid(f, m)) {
        ++gaps;
        continue;
      }
      for (int a = 0; a < 3; ++a) worst = std::max(worst, std::fabs(c3d.at(f, m, a) - csv.at(f, m, a)));
    }
  EXPECT_EQ(gaps, 305u);
  EXPECT_LE(worst, tol_mm);
}

TEST(SameTrial, ViconC3dAndNexusCsvAgreeSampleForSample) {
  MOCARC_REQUIRE_SHARED_DATA();
  auto c3d = read_recording(test::shared_data_dir() + "/ezc3d/Vicon.c3d");
  auto csv = read_recording(test::shared_data_dir() + "/pyomeca/markers.csv");
  ASSERT_TRUE(c3d.ok()) << c3d.error().message;
  ASSERT_TRUE(csv.ok()) << csv.error().message;
  // The CSV prints the float32 C3D values rounded to 0.01 mm (measured: at most 0.005 mm apart).
  expect_same_trial(*c3d, *csv, 0.005 + 1e-6);

  // Their archives at 0.5 mm decode to the same gaps and stay within 2 x 0.5 mm of each other.
  test::TempDir dir;
  PackSettings s;
  s.target = {TargetKind::max_abs_error, 0.5};
  auto a = pack_recording(*c3d, dir.file("c.mocarc"), s);
  auto b = pack_recording(*csv, dir.file("v.mocarc"), s);
  ASSERT_TRUE(a.ok() && b.ok());
  auto ra = ArchiveReader::open(dir.file("c.mocarc"));
  auto rb = ArchiveReader::open(dir.file("v.mocarc"));
  ASSERT_TRUE(ra.ok() && rb.ok());
  auto da = ra->decode(), db = rb->decode();
  ASSERT_TRUE(da.ok() && db.ok());
  expect_same_trial(*da, *db, 1.0 + 0.005 + 1e-6);
}

}  // namespace
}  // namespace mocarc
