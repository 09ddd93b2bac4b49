// study_test.cpp: the study stage (study.hpp) on a bundled recording: curves that fall with k, sane table cells,
// and a configuration that cannot be met reported as "n/a" with its reason rather than failing the study.
#include <gtest/gtest.h>

#include "mocarc/recording_io.hpp"
#include "mocarc/study.hpp"
#include "test_support.hpp"

namespace mocarc {
namespace {

std::string sample(const std::string& name) { return std::string(MOCARC_SOURCE_DIR) + "/samples/" + name; }

TEST(Study, CurvesTablesAndAnUnmeetableBound) {
  auto rec = read_recording(sample("Eb015pi.c3d"));  // int16 storage: 0.083 mm resolution, 1.9% gaps
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  test::TempDir dir;
  StudyOptions opt;
  opt.windows = {64, 1024};
  opt.error_rates = {0.1, 0.05};
  opt.default_bounds_mm = {0.5, 0.001};  // 0.001 mm is finer than the file's integer resolution
  opt.max_k = 32;
  opt.threads = 2;
  opt.work_dir = dir.path().string();
  auto r = run_study(*rec, opt);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(static_cast<int>(std::distance(std::filesystem::directory_iterator(dir.path()), std::filesystem::directory_iterator())), 0) << "temporary archives left behind";

  ASSERT_EQ(r->curves.size(), 4u);
  for (const auto& c : r->curves) {
    ASSERT_GE(c.points.size(), 10u);
    EXPECT_EQ(c.points.front().k, 1u);
    EXPECT_LE(c.points.back().k, std::min<std::size_t>(32, c.window_used / 2));
    // More coefficients, less error (end to end; eq. 2 need not fall at every step).
    EXPECT_LT(c.points.back().mean_error_rate, c.points.front().mean_error_rate);
    EXPECT_LT(c.points.back().mean_max_abs_error_mm, c.points.front().mean_max_abs_error_mm);
    for (std::size_t i = 1; i < c.points.size(); ++i) EXPECT_GT(c.points[i].compression_rate, c.points[i - 1].compression_rate);
  }
  ASSERT_EQ(r->study_cells.size(), 2u * 2u * 2u * 2u);
  for (const auto& c : r->study_cells) {
    ASSERT_TRUE(c.ok) << c.why_not;
    EXPECT_GT(c.compression_rate, 0);
    EXPECT_LE(c.compression_rate, 1);
    EXPECT_LE(c.achieved_max_error_rate, c.target.value);
    EXPECT_GT(c.file_bytes, c.payload_bytes);
    EXPECT_EQ(c.window == 1024, !c.note.empty()) << c.note;  // 450 frames: one window covers the recording
  }
  for (StudyLayout l : {StudyLayout::side_by_side, StudyLayout::overlapping})
    for (Selection s : {Selection::power, Selection::frequency}) {
      const StudyCell* a = r->find(64, l, s, 0.1);
      const StudyCell* b = r->find(64, l, s, 0.05);
      ASSERT_TRUE(a && b);
      EXPECT_GE(b->coefficients_kept, a->coefficients_kept);
    }
  ASSERT_EQ(r->default_cells.size(), 2u);
  EXPECT_TRUE(r->default_cells[0].ok) << r->default_cells[0].why_not;
  EXPECT_LE(r->default_cells[0].achieved_max_abs_error_mm, 0.5);
  EXPECT_FALSE(r->default_cells[1].ok);
  EXPECT_NE(r->default_cells[1].why_not.find("resolution"), std::string::npos) << r->default_cells[1].why_not;

  const std::string md = study_markdown(*r, {"a.png"});
  EXPECT_NE(md.find("| 0.001 mm | n/a [2] |"), std::string::npos) << md;
  EXPECT_NE(md.find("resolution"), std::string::npos);
  EXPECT_NE(md.find("![a.png](a.png)"), std::string::npos);
  EXPECT_EQ(study_curve_series(*r, StudyMetric::mean_error_rate).size(), 4u);
}

TEST(Study, UnwritableTemporaryArchiveStopsTheStudy) {
  auto rec = read_recording(sample("Eb015pi.c3d"));
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  test::TempDir dir;
  // A folder where the study's temporary archive would go: every pack fails to write, and that is not "n/a".
  std::filesystem::create_directories(dir.path() / (".mocarc-study-" + std::to_string(::getpid()) + ".mocarc") / "x");
  StudyOptions opt;
  opt.windows = {64};
  opt.max_k = 4;
  opt.work_dir = dir.path().string();
  auto r = run_study(*rec, opt);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().kind, ErrorKind::output) << r.error().message;
}

TEST(Study, RecordingTooShortIsAnInputError) {
  Recording rec;
  rec.marker_names = {"A"};
  rec.rate_hz = 100;
  rec.resize(1, 1);
  rec.at(0, 0, 0) = rec.at(0, 0, 1) = rec.at(0, 0, 2) = 1;
  rec.valid[0] = 1;
  auto r = run_study(rec, StudyOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().kind, ErrorKind::input);
}

}  // namespace
}  // namespace mocarc
