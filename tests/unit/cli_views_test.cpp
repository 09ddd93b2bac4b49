// cli_views_test.cpp: `mocarc report`, `mocarc plot` and `mocarc study` as a user runs them: exit codes, the
// files they make, pictures that are not blank, and study tables whose numbers are sane.
#include <cairo/cairo.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <regex>
#include <sstream>

#include "cli_support.hpp"

namespace mocarc {
namespace {

using test::q;
using test::run_mocarc;

// Grey-level standard deviation of a PNG (0 = one flat colour), or -1 if it is not a PNG.
double png_stddev(const std::string& path, int* width = nullptr) {
  cairo_surface_t* s = cairo_image_surface_create_from_png(path.c_str());
  double sd = -1;
  if (cairo_surface_status(s) == CAIRO_STATUS_SUCCESS) {
    const int w = cairo_image_surface_get_width(s), h = cairo_image_surface_get_height(s);
    const int stride = cairo_image_surface_get_stride(s);
    const unsigned char* d = cairo_image_surface_get_data(s);
    double sum = 0, sum2 = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const auto px = *(reinterpret_cast<const std::uint32_t*>(d + y * stride) + x);
        const double g = (((px >> 16) & 255) + ((px >> 8) & 255) + (px & 255)) / 3.0;
        sum += g;
        sum2 += g * g;
      }
    const double n = static_cast<double>(w) * h;
    sd = std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
    if (width) *width = w;
  }
  cairo_surface_destroy(s);
  return sd;
}

// One archive of the bundled CMU dance (41 markers, 810 frames), packed once for every test here.
class CliViews : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    const auto r = run_mocarc("pack " + q(test::sample("cmu_85_02_dance.c3d")) + " -o " + q(archive()) + " --max-error 1mm");
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string archive() { return dir_->file("dance.mocarc"); }
  static std::string original() { return test::sample("cmu_85_02_dance.c3d"); }
  test::TempDir dir;  // this test's outputs

 private:
  static test::TempDir* dir_;
};
test::TempDir* CliViews::dir_ = nullptr;

TEST_F(CliViews, ReportWritesOneOfflinePage) {
  const std::string out = dir.file("report.html");
  auto r = run_mocarc("report " + q(archive()) + " --against " + q(original()) + " -o " + q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string html = test::slurp(out);
  EXPECT_NE(html.find("<canvas"), std::string::npos);
  EXPECT_NE(html.find("LWRA"), std::string::npos) << "marker names are missing";
  EXPECT_NE(html.find("cmu_85_02_dance.c3d"), std::string::npos) << "the source is not named";
  // Nothing is loaded from anywhere: no src/href to a URL, no fetch or import of one.
  EXPECT_FALSE(std::regex_search(html, std::regex(R"((src|href)\s*=\s*["']?(https?:)?//)"))) << "loads from the network";
  EXPECT_EQ(html.find("@import"), std::string::npos);

  // Without --against the page still draws (stored errors).
  auto r2 = run_mocarc("report " + q(archive()) + " -o " + q(dir.file("alone.html")));
  EXPECT_EQ(r2.exit_code, 0) << r2.err;
}

// The page `mocarc report` wrote, as a user opens it: headless Chromium with no network, a screenshot that is not
// blank, an animation that advances, nothing on the console.
TEST_F(CliViews, ReportPageDrawsInHeadlessChromium) {
  const char* chromium = "/usr/bin/chromium";
  if (!std::filesystem::exists(chromium)) GTEST_SKIP() << chromium << " is absent (Debian package chromium)";
  const std::string page = dir.file("report.html");
  auto r = run_mocarc("report " + q(archive()) + " --against " + q(original()) + " -o " + q(page));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto browse = [&](const std::string& profile, const std::string& extra, const std::string& out) {
    // A proxy that does not exist: any network request would fail and show on the console.
    const std::string cmd = std::string("timeout 90 ") + chromium +
                            " --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking"
                            " --disable-component-update --disable-sync --disable-extensions --hide-scrollbars"
                            " --proxy-server=127.0.0.1:9 --user-data-dir=" + dir.file(profile) +
                            " --window-size=1200,900 " + extra + " file://" + page + " >" + out + " 2>&1";
    return std::system(cmd.c_str());
  };
  const std::string shot = dir.file("shot.png"), log = dir.file("chromium.log");
  ASSERT_EQ(browse("p1", "--enable-logging=stderr --v=0 --virtual-time-budget=1500 --screenshot=" + shot, log), 0)
      << test::slurp(log);
  int w = 0;
  EXPECT_GT(png_stddev(shot, &w), 10.0) << "the screenshot is blank";
  EXPECT_EQ(w, 1200);
  const std::string console = test::slurp(log);
  EXPECT_EQ(console.find("Uncaught"), std::string::npos) << console;
  EXPECT_EQ(console.find(":CONSOLE"), std::string::npos) << "the page wrote to the console:\n" << console;
  int frames[2] = {-1, -1};
  for (int i = 0; i < 2; ++i) {
    const std::string dom = dir.file("dom" + std::to_string(i) + ".html");
    ASSERT_EQ(browse("pd" + std::to_string(i), "--virtual-time-budget=" + std::to_string(1000 + 2000 * i) + " --dump-dom", dom), 0);
    const std::string d = test::slurp(dom);
    EXPECT_NE(d.find("data-errors=\"0\""), std::string::npos) << "script errors";
    std::smatch m;
    if (std::regex_search(d, m, std::regex(R"re(id="frame-no">(\d+)<)re"))) frames[i] = std::stoi(m[1]);
  }
  EXPECT_GT(frames[0], 1);
  EXPECT_GT(frames[1], frames[0]) << "the animation did not advance";
}

TEST_F(CliViews, ReportRefusesExistingOutputWithoutForce) {
  const std::string out = dir.file("report.html");
  test::write_text(out, "keep me");
  auto r = run_mocarc("report " + q(archive()) + " -o " + q(out));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
  EXPECT_EQ(test::slurp(out), "keep me");
  r = run_mocarc("report " + q(archive()) + " -o " + q(out) + " --force");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(test::slurp(out).find("<canvas"), std::string::npos);
}

TEST_F(CliViews, ReportAgainstAnotherRecordingIsExit3) {
  const std::string out = dir.file("report.html");
  auto r = run_mocarc("report " + q(archive()) + " --against " + q(test::sample("c3dorg_dance1.c3d")) + " -o " + q(out));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("c3dorg_dance1.c3d"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("does not match"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  r = run_mocarc("report " + q(dir.file("missing.mocarc")) + " -o " + q(out));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_EQ(test::count_files(dir.path()), 0);
  r = run_mocarc("report " + q(archive()) + " -o " + q(dir.file("no/such/folder/r.html")));
  EXPECT_EQ(r.exit_code, 4) << r.err;
}

TEST_F(CliViews, PlotEveryKindAsPngIsNotBlank) {
  const std::vector<std::pair<std::string, std::string>> kinds = {
      {"wireframe", "--frame 400"},
      {"wireframe", "--frame 400 --plane xz"},
      {"wireframe", "--frame 400 --plane xy --follow"},
      {"trajectory", "--marker RWRA --axis z"},
      {"spectrum", "--marker LFHD --axis y"},
      {"error", ""},
  };
  int i = 0;
  for (const auto& [kind, extra] : kinds) {
    const std::string out = dir.file("p" + std::to_string(i++) + ".png");
    auto r = run_mocarc("plot " + q(archive()) + " --against " + q(original()) + " --kind " + kind + " " + extra +
                        " --width 800 --height 500 -o " + q(out));
    ASSERT_EQ(r.exit_code, 0) << kind << ": " << r.err;
    int w = 0;
    EXPECT_GT(png_stddev(out, &w), 5.0) << kind << " " << extra << ": the picture is blank";
    EXPECT_EQ(w, 800);
  }
}

TEST_F(CliViews, PlotSvgHasDrawing) {
  const std::string out = dir.file("w.svg");
  auto r = run_mocarc("plot " + q(archive()) + " --kind wireframe --frame 10 -o " + q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string svg = test::slurp(out);
  EXPECT_NE(svg.find("<svg"), std::string::npos);
  EXPECT_NE(svg.find("<path"), std::string::npos) << "the SVG draws nothing";
}

TEST_F(CliViews, PlotBadRequestsAreUsageErrors) {
  const std::string out = dir.file("x.png");
  const std::string a = "plot " + q(archive()) + " ";
  auto pie = run_mocarc(a + "--kind pie -o " + q(out));
  EXPECT_EQ(pie.exit_code, 2);
  EXPECT_NE(pie.err.find("use wireframe, trajectory, spectrum or error"), std::string::npos) << pie.err;  // as --help
  EXPECT_EQ(run_mocarc(a + "--kind wireframe -o " + q(dir.file("x.jpg"))).exit_code, 2);
  EXPECT_EQ(run_mocarc(a + "--kind error -o " + q(out)).exit_code, 2);  // needs --against
  // What the recording lacks is said with the archive's name, as the other commands' messages name their file.
  const std::string name = std::filesystem::path(archive()).filename().string();
  auto r = run_mocarc(a + "--kind trajectory --marker NOSUCH -o " + q(out));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(name + ": no marker named \"NOSUCH\""), std::string::npos) << r.err;
  EXPECT_EQ(run_mocarc(a + "--kind trajectory --axis w -o " + q(out)).exit_code, 2);
  r = run_mocarc(a + "--kind wireframe --frame 100000 -o " + q(out));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(name + ": frame index 100000 is out of range"), std::string::npos) << r.err;
  r = run_mocarc(a + "--kind wireframe --frame -1 -o " + q(out));  // once wrapped to 18446744073709551615
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--frame: must be a whole number >= 0, not '-1'"), std::string::npos) << r.err;
  EXPECT_EQ(run_mocarc(a + "--kind wireframe --plane ab -o " + q(out)).exit_code, 2);
  EXPECT_EQ(test::count_files(dir.path()), 0) << "a failed plot left a file";
  test::write_text(out, "x");
  EXPECT_EQ(run_mocarc(a + "-o " + q(out)).exit_code, 4);
  EXPECT_EQ(run_mocarc(a + "-o " + q(out) + " --force").exit_code, 0);
}

// Compression-rate table rows of study.md: (error rate, windows, kept by) -> the values of the window columns.
std::map<std::string, std::vector<double>> rate_table(const std::string& md) {
  std::map<std::string, std::vector<double>> rows;
  const auto start = md.find("### Compression rate");
  const auto end = md.find("###", start + 3);
  std::istringstream in(md.substr(start, end - start));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("| ", 0) != 0 || line.find("---") != std::string::npos || line.find("No.") != std::string::npos) continue;
    std::vector<std::string> cells;
    std::stringstream ss(line.substr(1));
    std::string c;
    while (std::getline(ss, c, '|')) cells.push_back(c.substr(c.find_first_not_of(' ')));
    // No. | study No. | error rate | windows | kept by | w1 | w2
    std::vector<double> values;
    for (std::size_t i = 5; i < cells.size(); ++i) values.push_back(cells[i].rfind("n/a", 0) == 0 ? NAN : std::atof(cells[i].c_str()));
    rows[cells[2].substr(0, cells[2].find(' ')) + " " + cells[3].substr(0, cells[3].find(' ')) + " " +
         cells[4].substr(0, cells[4].find(' '))] = values;
  }
  return rows;
}

TEST_F(CliViews, StudyWritesTablesAndPlotsWithSaneNumbers) {
  const std::string out = dir.file("study");
  auto r = run_mocarc("study " + q(original()) + " --frames 600 --markers LFHD,RFHD,C7,LELB,RELB,LWRA,RWRA,LKNE,RKNE,LANK,RANK -o " + q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("### Compression rate"), std::string::npos) << "the tables are not printed";
  const std::string md = test::slurp(out + "/study.md");
  for (const char* h : {"### Compression rate", "### The same archives in true bytes", "### mocarc's default codec",
                        "### Error against coefficients kept", "| No. | study No. | error rate | windows | kept by | 128 | 1024 |",
                        "overlap = window/4", "0.5 mm", "1 mm"})
    EXPECT_NE(md.find(h), std::string::npos) << "study.md lacks: " << h << "\n" << md;
  // 600 frames < 1024: the window-1024 cells say that one window covers the recording.
  EXPECT_NE(md.find("not longer than the window 1024"), std::string::npos);
  const auto rows = rate_table(md);
  ASSERT_EQ(rows.size(), 8u) << md;
  for (const auto& [key, values] : rows) {
    ASSERT_EQ(values.size(), 2u) << key;
    for (double v : values) {
      EXPECT_GT(v, 0.0) << key;
      EXPECT_LE(v, 1.0) << key;
    }
  }
  for (const char* method : {"overlapped power", "overlapped frequency", "contiguous power", "contiguous frequency"})
    for (int w = 0; w < 2; ++w)
      EXPECT_GE(rows.at(std::string("0.05 ") + method)[w], rows.at(std::string("0.1 ") + method)[w]) << method;
  for (const char* f : {"error_rate_vs_coefficients.png", "error_mm_vs_coefficients.png"})
    EXPECT_GT(png_stddev(out + "/" + f), 5.0) << f;
  for (const char* f : {"error_rate_vs_coefficients.svg", "error_mm_vs_coefficients.svg"})
    EXPECT_NE(test::slurp(out + "/" + f).find("<path"), std::string::npos) << f;
  // No temporary archive is left beside the output.
  for (const auto& e : std::filesystem::directory_iterator(dir.path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();

  // Again without --force: refused; with it: replaced.
  r = run_mocarc("study " + q(original()) + " --frames 200 --markers LFHD,RFHD -o " + q(out));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  r = run_mocarc("study " + q(original()) + " --frames 200 --markers LFHD,RFHD -o " + q(out) + " --force");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(test::slurp(out + "/study.md").find("200 frames"), std::string::npos);
}

TEST_F(CliViews, StudyBadInputs) {
  EXPECT_EQ(run_mocarc("study " + q(dir.file("none.c3d")) + " -o " + q(dir.file("s"))).exit_code, 3);
  EXPECT_EQ(run_mocarc("study " + q(original()) + " --markers NOSUCH -o " + q(dir.file("s"))).exit_code, 2);
  EXPECT_EQ(test::count_files(dir.path()), 0);
}

}  // namespace
}  // namespace mocarc
