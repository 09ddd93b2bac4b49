// report_test.cpp: the report page and plots: content, self-containment, gaps, size caps, and (when Chromium is
// installed) that the page draws, animates and raises no script error in a headless browser.
#include <cairo/cairo.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "mocarc/report.hpp"
#include "report/report_data.hpp"
#include "test_support.hpp"

namespace mocarc {
namespace {

const std::vector<std::string> kCmuNames = {
    "LFHD", "RFHD", "LBHD", "RBHD", "C7",   "T10",  "CLAV", "STRN", "RBAC", "LSHO", "LUPA", "LELB", "LFRM", "LWRA",
    "LWRB", "LFIN", "RSHO", "RUPA", "RELB", "RFRM", "RWRA", "RWRB", "RFIN", "LFWT", "RFWT", "LBWT", "RBWT", "LTHI",
    "LKNE", "LSHN", "LANK", "LHEE", "LTOE", "LMT5", "RTHI", "RKNE", "RSHN", "RANK", "RHEE", "RTOE", "RMT5"};

// A rough standing body (mm, Z up, facing +X) for the CMU set: [x, y, z] per marker, left side at +Y.
void body_position(const std::string& n, double p[3]) {
  const bool left = n[0] == 'L';
  const double side = left ? 1.0 : -1.0;
  struct Row { const char* key; double x, y, z; };
  static const Row rows[] = {
      {"FHD", 80, 60, 1700}, {"BHD", -80, 60, 1700}, {"C7", -60, 0, 1480}, {"T10", -90, 0, 1250},
      {"CLAV", 50, 0, 1430}, {"STRN", 90, 0, 1300}, {"BAC", -100, -60, 1300}, {"SHO", 0, 190, 1440},
      {"UPA", 0, 220, 1300}, {"ELB", 0, 230, 1140}, {"FRM", 20, 230, 1020}, {"WRA", 30, 210, 900},
      {"WRB", 10, 250, 900}, {"FIN", 30, 240, 820}, {"FWT", 110, 130, 1000}, {"BWT", -110, 110, 1000},
      {"THI", 50, 140, 740}, {"KNE", 40, 110, 520}, {"SHN", 60, 110, 330}, {"ANK", 0, 100, 90},
      {"HEE", -60, 100, 50}, {"TOE", 160, 100, 40}, {"MT5", 110, 140, 40}};
  for (const auto& r : rows) {
    const std::string key = r.key;
    if (n == key || (n.size() == key.size() + 1 && n.substr(1) == key)) {
      p[0] = r.x;
      p[1] = (n == key) ? r.y : side * std::abs(r.y);
      p[2] = r.z;
      return;
    }
  }
  p[0] = p[1] = 0;
  p[2] = 1000;
}

// A figure walking along X with swinging arms and legs; `prefix` mimics Vicon's "Subject:" labels.
Recording walking(std::size_t frames, double rate = 60.0, const std::string& prefix = "Male:") {
  Recording r;
  for (const auto& n : kCmuNames) r.marker_names.push_back(prefix + n);
  r.rate_hz = rate;
  r.units = "mm";
  r.resize(frames, kCmuNames.size());
  for (std::size_t f = 0; f < frames; ++f) {
    const double t = static_cast<double>(f) / rate;
    for (std::size_t m = 0; m < kCmuNames.size(); ++m) {
      const std::string& n = kCmuNames[m];
      double p[3];
      body_position(n, p);
      const double phase = (n[0] == 'L' ? 0.0 : M_PI);
      // Limbs swing about the shoulder (z 1440) and the hip (z 1000), more the further from the joint.
      const bool arm = p[2] < 1440 && p[2] > 800 && std::abs(p[1]) > 180;
      const bool leg = p[2] < 1000 && !arm;
      double swing = 0;
      if (arm) swing = -0.35 * std::sin(2 * M_PI * 0.9 * t + phase) * (1440 - p[2]);
      if (leg) swing = 0.45 * std::sin(2 * M_PI * 0.9 * t + phase) * (1000 - p[2]);
      r.at(f, m, 0) = p[0] + swing + 400.0 * std::sin(2 * M_PI * 0.05 * t);
      r.at(f, m, 1) = p[1] + 30.0 * std::sin(2 * M_PI * 0.45 * t);
      r.at(f, m, 2) = p[2] + 15.0 * std::abs(std::sin(2 * M_PI * 0.9 * t));
      r.valid[f * r.n_markers() + m] = 1;
    }
  }
  return r;
}

// The same motion with a small deterministic error, as a lossy archive would give back.
Recording perturbed(const Recording& o, double amplitude) {
  Recording r = o;
  std::uint32_t s = 12345;
  for (std::size_t i = 0; i < r.xyz.size(); ++i) {
    s = s * 1664525u + 1013904223u;
    if (r.valid[i / 3]) r.xyz[i] += amplitude * (static_cast<double>(s >> 8) / 16777216.0 - 0.5);
  }
  return r;
}

void make_gap(Recording& r, std::size_t marker, std::size_t begin, std::size_t end) {
  for (std::size_t f = begin; f < end && f < r.n_frames; ++f) {
    r.valid[f * r.n_markers() + marker] = 0;
    for (int a = 0; a < 3; ++a) r.at(f, marker, a) = std::nan("");
  }
}

ReportInput sample_input(std::size_t frames = 600, bool with_original = true) {
  ReportInput in;
  in.title = "walk_sample.c3d";
  in.metadata = {{"performer", "Aiko Tanaka"}, {"piece", "Okitsu nami"}, {"rights", "CC-BY <see notes> & co"}};
  in.facts = {{"format version", "1.0"}, {"scheme", "mocarc-dct"}, {"bound", "0.5 mm"}};
  Recording orig = walking(frames);
  make_gap(orig, 13, frames / 4, frames / 2);  // LWRA hidden for a quarter of the take
  in.rebuilt = perturbed(orig, 1.0);
  if (with_original) in.original = std::move(orig);
  return in;
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Standard deviation of the grey level of a PNG, and how many pixels look like the rebuilt colour (orange) in
// the column range [x0, x1).
struct PngStats {
  int width = 0, height = 0;
  double stddev = 0;
  bool ok = false;
};
PngStats png_stats(const std::string& path) {
  PngStats st;
  cairo_surface_t* s = cairo_image_surface_create_from_png(path.c_str());
  if (cairo_surface_status(s) == CAIRO_STATUS_SUCCESS) {
    st.ok = true;
    st.width = cairo_image_surface_get_width(s);
    st.height = cairo_image_surface_get_height(s);
    const int stride = cairo_image_surface_get_stride(s);
    const unsigned char* d = cairo_image_surface_get_data(s);
    double sum = 0, sum2 = 0;
    for (int y = 0; y < st.height; ++y)
      for (int x = 0; x < st.width; ++x) {
        const auto* px = reinterpret_cast<const std::uint32_t*>(d + y * stride) + x;
        const double g = (((*px >> 16) & 255) + ((*px >> 8) & 255) + (*px & 255)) / 3.0;
        sum += g;
        sum2 += g * g;
      }
    const double n = static_cast<double>(st.width) * st.height;
    st.stddev = std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
  }
  cairo_surface_destroy(s);
  return st;
}

int orange_pixels(const std::string& path, int x0, int x1, int y0, int y1) {
  cairo_surface_t* s = cairo_image_surface_create_from_png(path.c_str());
  int n = 0;
  if (cairo_surface_status(s) == CAIRO_STATUS_SUCCESS) {
    const int stride = cairo_image_surface_get_stride(s);
    const unsigned char* d = cairo_image_surface_get_data(s);
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const auto px = *(reinterpret_cast<const std::uint32_t*>(d + y * stride) + x);
        const int r = (px >> 16) & 255, g = (px >> 8) & 255, b = px & 255;
        if (r > 180 && g < 170 && b < 110 && r - b > 100) ++n;
      }
  }
  cairo_surface_destroy(s);
  return n;
}

TEST(ReportMarkerSets, RecognisesCmuWithSubjectPrefix) {
  std::vector<std::string> names;
  for (const auto& n : kCmuNames) names.push_back("Male:" + n);
  const auto fig = stick_figure_for(names);
  EXPECT_EQ(fig.marker_set, "CMU 41-marker");
  EXPECT_GE(fig.links.size(), 50u);
  for (const auto& [a, b] : fig.links) {
    EXPECT_LT(a, names.size());
    EXPECT_LT(b, names.size());
    EXPECT_NE(a, b);
  }
  EXPECT_EQ(normalized_marker_name("vskvsk2:LFHD "), "lfhd");
}

TEST(ReportMarkerSets, RecognisesPlugInGaitAndOpenSim) {
  const std::vector<std::string> pig = {"LFHD", "RFHD", "LBHD", "RBHD", "C7",   "T10",  "CLAV", "STRN", "RBAK",
                                        "LSHO", "LELB", "LWRA", "LWRB", "LFIN", "RSHO", "RELB", "RWRA", "RWRB",
                                        "RFIN", "LASI", "RASI", "LPSI", "RPSI", "LTHI", "LKNE", "LTIB", "LANK",
                                        "LHEE", "LTOE", "RTHI", "RKNE", "RTIB", "RANK", "RHEE", "RTOE"};
  EXPECT_EQ(stick_figure_for(pig).marker_set, "Vicon Plug-in Gait");
  // The names of ../shared/data/opensim/subject01_walk1.trc.
  const std::vector<std::string> os = {
      "R.ASIS", "L.ASIS", "V.Sacral", "R.Thigh.Upper", "R.Thigh.Front", "R.Thigh.Rear", "L.Thigh.Upper",
      "L.Thigh.Front", "L.Thigh.Rear", "R.Shank.Upper", "R.Shank.Front", "R.Shank.Rear", "L.Shank.Upper",
      "L.Shank.Front", "L.Shank.Rear", "R.Heel", "R.Midfoot.Sup", "R.Midfoot.Lat", "R.Toe.Tip", "L.Heel",
      "L.Midfoot.Sup", "L.Midfoot.Lat", "L.Toe.Tip", "Sternum", "R.Acromium", "L.Acromium", "R.Bicep", "L.Bicep",
      "R.Elbow", "L.Elbow", "R.Wrist.Med", "R.Wrist.Lat", "L.Wrist.Med", "L.Wrist.Lat", "R.Toe.Lat", "R.Toe.Med",
      "L.Toe.Lat", "L.Toe.Med", "R.Temple", "L.Temple", "Top.Head"};
  EXPECT_EQ(stick_figure_for(os).marker_set, "OpenSim gait");
}

TEST(ReportMarkerSets, UnknownNamesGivePointsOnly) {
  // Labels of ../shared/data/ezc3d/Vicon.c3d (a shoulder model): a couple of chance matches are not a figure.
  const std::vector<std::string> names = {"Daphnee:ASISr", "Daphnee:STER", "Daphnee:T1", "Daphnee:T10",
                                          "Daphnee:CLAV_SC", "Daphnee:EPICl", "Daphnee:WRIST", "boite:avant_droit"};
  const auto fig = stick_figure_for(names);
  EXPECT_TRUE(fig.links.empty());
  EXPECT_TRUE(fig.marker_set.empty());
  // Only a few matching links (head only) is still points only.
  EXPECT_TRUE(stick_figure_for({"LFHD", "RFHD", "LBHD"}).links.empty());
}

TEST(ReportHtml, HoldsMetadataMarkersAndNoNetworkUrls) {
  ReportInput in = sample_input();
  in.metadata.emplace_back("source_url", "https://example.org/dance");  // text, never a link
  const auto html = render_report_html(in);
  ASSERT_TRUE(html.ok()) << html.error().message;
  const std::string& h = *html;
  EXPECT_NE(h.find("<!DOCTYPE html>"), std::string::npos);
  EXPECT_NE(h.find("Aiko Tanaka"), std::string::npos);
  EXPECT_NE(h.find("Okitsu nami"), std::string::npos);
  EXPECT_NE(h.find("CC-BY &lt;see notes&gt; &amp; co"), std::string::npos);  // escaped
  EXPECT_NE(h.find("mocarc-dct"), std::string::npos);
  for (const auto& n : kCmuNames) EXPECT_NE(h.find("\"Male:" + n + "\""), std::string::npos) << n;
  EXPECT_NE(h.find("CMU 41-marker"), std::string::npos);
  EXPECT_NE(h.find("<canvas"), std::string::npos);
  EXPECT_EQ(h.find("http://"), std::string::npos);
  EXPECT_EQ(h.find("https://"), std::string::npos);
  EXPECT_EQ(h.find("url("), std::string::npos);
  EXPECT_EQ(h.find("@import"), std::string::npos);
  // Every src or href is inline (data: or a fragment); none names another file or host.
  const std::regex attr(R"re(\b(src|href)\s*=\s*["']?([^"' >]*))re", std::regex::icase);
  for (auto it = std::sregex_iterator(h.begin(), h.end(), attr); it != std::sregex_iterator(); ++it) {
    const std::string v = (*it)[2];
    EXPECT_TRUE(v.rfind("data:", 0) == 0 || v.rfind("#", 0) == 0) << "external reference: " << (*it)[0];
  }
  // The data cannot end the script early.
  const auto data_at = h.find("id=\"report-data\"");
  ASSERT_NE(data_at, std::string::npos);
  const auto data_end = h.find("</script>", data_at);
  EXPECT_EQ(h.substr(data_at, data_end - data_at).find('<'), std::string::npos);
}

TEST(ReportHtml, GapsAreNullNotZero) {
  ReportInput in = sample_input(400);
  const auto html = render_report_html(in);
  ASSERT_TRUE(html.ok()) << html.error().message;
  EXPECT_NE(html->find("null,null,null"), std::string::npos);
  // The envelope of the hidden marker has gap columns, not zeros.
  const auto e = report::channel_envelope(*in.original, 13, 0, 100);
  std::size_t gaps = 0;
  for (std::size_t i = 0; i < e.has.size(); ++i) {
    if (!e.has[i]) ++gaps;
    else EXPECT_GT(std::abs(e.lo[i]), 1.0);
  }
  EXPECT_GE(gaps, 20u);
  EXPECT_LE(gaps, 30u);
  // The per-frame error ignores the gap instead of counting it as a huge error.
  const auto fe = report::frame_errors(in.rebuilt, *in.original);
  for (std::size_t f = 0; f < fe.max.size(); ++f) EXPECT_LT(fe.max[f], 1.0);
}

TEST(ReportHtml, RejectsAnOriginalOfAnotherShape) {
  ReportInput in = sample_input(200);
  in.original = walking(150);
  const auto html = render_report_html(in);
  ASSERT_FALSE(html.ok());
  EXPECT_EQ(html.error().kind, ErrorKind::input);
}

TEST(ReportHtml, WithoutOriginalShowsStoredErrors) {
  ReportInput in = sample_input(200, false);
  in.stored_errors.resize(in.rebuilt.n_markers());
  in.stored_errors[2].max_abs_error_mm[1] = 0.4321;
  const auto html = render_report_html(in);
  ASSERT_TRUE(html.ok()) << html.error().message;
  EXPECT_NE(html->find("0.4321"), std::string::npos);
  EXPECT_NE(html->find("\"original\":null"), std::string::npos);
}

TEST(ReportHtml, LongRecordingIsDecimatedUnderTenMegabytes) {
  // 15 minutes of 41 markers at 120 Hz, with the original: the size of the page must not follow the frames.
  ReportInput in;
  in.title = "long take";
  in.original = walking(108000, 120.0);
  in.rebuilt = perturbed(*in.original, 0.8);
  const auto html = render_report_html(in);
  ASSERT_TRUE(html.ok()) << html.error().message;
  std::printf("[report] page for 108000 frames x 41 markers with original: %zu bytes\n", html->size());
  EXPECT_LT(html->size(), 10u * 1000 * 1000);
  EXPECT_NE(html->find("\"n_frames\":108000"), std::string::npos);
  EXPECT_EQ(report::strided_frames(108000, 3000).size(), 3000u);
  EXPECT_EQ(report::strided_frames(108000, 3000).back(), 107999u);
}

TEST(ReportPlot, SvgOfEveryKind) {
  const ReportInput in = sample_input(300);
  PlotRequest rq;
  for (auto plane : {Plane::all, Plane::xy, Plane::yz, Plane::xz}) {
    rq.kind = PlotKind::wireframe;
    rq.plane = plane;
    rq.frame = 10;
    const auto svg = render_plot_svg(in, rq);
    ASSERT_TRUE(svg.ok()) << svg.error().message;
    EXPECT_NE(svg->find("<svg"), std::string::npos);
    EXPECT_NE(svg->find("</svg>"), std::string::npos);
    EXPECT_NE(svg->find("<path"), std::string::npos);
  }
  rq.kind = PlotKind::trajectory;
  rq.marker = "lwra";  // case and prefix ignored
  rq.axis = 2;
  auto svg = render_plot_svg(in, rq);
  ASSERT_TRUE(svg.ok()) << svg.error().message;
  EXPECT_NE(svg->find("</svg>"), std::string::npos);
  rq.kind = PlotKind::frame_error;
  svg = render_plot_svg(in, rq);
  ASSERT_TRUE(svg.ok()) << svg.error().message;
  rq.kind = PlotKind::error_vs_coefficients;
  rq.series = {{"window 128", {{1, 0.3}, {5, 0.08}, {10, 0.02}, {40, 0.01}}},
               {"window 1024", {{10, 0.2}, {2, 0.5}, {40, 0.015}, {80, 0.004}}}};
  svg = render_plot_svg(in, rq);
  ASSERT_TRUE(svg.ok()) << svg.error().message;
  EXPECT_GT(svg->size(), 1000u);
}

TEST(ReportPlot, CoefficientCurvesNeedNoRecording) {
  // What `mocarc study` will do: curves only, from an empty input.
  PlotRequest rq;
  rq.kind = PlotKind::error_vs_coefficients;
  rq.title = "Okitsu nami, by power";
  rq.log_y = false;
  rq.series = {{"X", {{1, 0.3}, {5, 0.08}}}, {"Y", {{1, 0.1}, {5, 0.01}}}, {"Z", {{3, 0.2}, {9, 0.05}}}};
  const auto svg = render_plot_svg(ReportInput{}, rq);
  ASSERT_TRUE(svg.ok()) << svg.error().message;
  EXPECT_NE(svg->find("</svg>"), std::string::npos);
  test::TempDir dir;
  ASSERT_TRUE(write_plot_png(ReportInput{}, rq, dir.file("c.png")).ok());
  EXPECT_GT(png_stats(dir.file("c.png")).stddev, 5.0);
}

TEST(ReportPlot, BadRequestsAreUsageErrors) {
  ReportInput in = sample_input(100, false);
  PlotRequest rq;
  rq.frame = 100;
  EXPECT_EQ(render_plot_svg(in, rq).error().kind, ErrorKind::usage);
  rq = {};
  rq.kind = PlotKind::trajectory;
  rq.marker = "NOPE";
  EXPECT_EQ(render_plot_svg(in, rq).error().kind, ErrorKind::usage);
  rq.kind = PlotKind::frame_error;
  EXPECT_EQ(render_plot_svg(in, rq).error().kind, ErrorKind::usage);
  rq.kind = PlotKind::error_vs_coefficients;
  EXPECT_EQ(render_plot_svg(in, rq).error().kind, ErrorKind::usage);
  EXPECT_EQ(parse_plot_kind("frame-error").value(), PlotKind::frame_error);
  EXPECT_EQ(parse_plane("X-Z").value(), Plane::xz);
  EXPECT_EQ(parse_axis("Y").value(), 1);
  EXPECT_FALSE(parse_plane("xyz").ok());
  EXPECT_EQ(parse_axis("w").error().kind, ErrorKind::usage);
}

TEST(ReportPlot, PngIsWrittenAndNotBlank) {
  test::TempDir dir;
  const ReportInput in = sample_input(300);
  PlotRequest rq;
  rq.width = 900;
  rq.height = 400;
  rq.frame = 42;
  const std::string path = dir.file("wire.png");
  ASSERT_TRUE(write_plot_png(in, rq, path).ok());
  const auto st = png_stats(path);
  ASSERT_TRUE(st.ok);
  EXPECT_EQ(st.width, 900);
  EXPECT_EQ(st.height, 400);
  EXPECT_GT(st.stddev, 5.0);
  EXPECT_GT(orange_pixels(path, 0, 900, 0, 400), 200);
  EXPECT_FALSE(write_plot_png(in, rq, dir.file("no/such/dir/x.png")).ok());
  if (const char* keep = std::getenv("MOCARC_KEEP_REPORT")) {  // for looking at the pictures by eye
    const std::string k = keep;
    (void)write_plot_png(in, rq, k + "/wire.png");
    rq.kind = PlotKind::trajectory;
    rq.marker = "LWRA";
    (void)write_plot_png(in, rq, k + "/traj.png");
    rq.kind = PlotKind::frame_error;
    (void)write_plot_png(in, rq, k + "/ferr.png");
    rq.kind = PlotKind::error_vs_coefficients;
    rq.series = {{"window 128", {{1, 0.3}, {5, 0.08}, {10, 0.02}, {40, 0.01}}},
                 {"window 1024", {{10, 0.2}, {2, 0.5}, {40, 0.015}, {80, 0.004}}}};
    (void)write_plot_png(in, rq, k + "/evc.png");
    if (auto svg = render_plot_svg(in, rq); svg.ok()) std::ofstream(k + "/evc.svg") << *svg;
  }
}

TEST(ReportPlot, GapsAreNotDrawnInTrajectories) {
  test::TempDir dir;
  ReportInput in = sample_input(400, false);
  make_gap(in.rebuilt, 13, 200, 400);  // LWRA: the whole second half of the rebuilt take is missing
  PlotRequest rq;
  rq.kind = PlotKind::trajectory;
  rq.marker = "Male:LWRA";
  rq.width = 1000;
  rq.height = 600;
  const std::string path = dir.file("traj.png");
  ASSERT_TRUE(write_plot_png(in, rq, path).ok());
  // Trajectory box spans x 70..984, y 30..~296; frames 100..200 (gap from 100 to 200 in the input, 200.. gone).
  const int left_half = orange_pixels(path, 80, 520, 32, 290);
  const int right_half = orange_pixels(path, 540, 980, 32, 290);
  EXPECT_GT(left_half, 50);
  EXPECT_EQ(right_half, 0);
}

TEST(ReportInput, FromSummary) {
  ArchiveSummary s;
  s.format_version = "1.0";
  s.layout.scheme = "study-fft";
  s.target = {TargetKind::max_error_rate, 0.1};
  s.metadata = {{"performer", "X"}};
  s.errors.resize(2);
  s.n_frames = 10;
  s.marker_names = {"a", "b"};
  s.coefficients_kept = 12;
  s.file_bytes = 1234;
  const auto in = report_input_from_summary(s, "t", walking(10), std::nullopt);
  EXPECT_EQ(in.metadata, s.metadata);
  EXPECT_EQ(in.stored_errors.size(), 2u);
  bool has_scheme = false;
  for (const auto& [k, v] : in.facts) has_scheme |= (k == "scheme" && v == "study-fft");
  EXPECT_TRUE(has_scheme);
  EXPECT_EQ(in.axis_bound, 0.0) << "an error-rate target gives no per-axis bound";

  s.target = {TargetKind::max_abs_error, 0.5};  // mm
  EXPECT_DOUBLE_EQ(report_input_from_summary(s, "t", walking(10), std::nullopt).axis_bound, 0.5);
  Recording in_metres = walking(10);
  in_metres.units = "m";
  EXPECT_DOUBLE_EQ(report_input_from_summary(s, "t", in_metres, std::nullopt).axis_bound, 0.0005);
}

TEST(ReportHtml, FrameErrorsCarryTheBoundsLimit) {
  ReportInput in = sample_input(300);
  auto html = render_report_html(in);
  ASSERT_TRUE(html.ok()) << html.error().message;
  EXPECT_NE(html->find("\"limit\":0,"), std::string::npos) << "no bound: no line";
  in.axis_bound = 0.5;
  html = render_report_html(in);
  ASSERT_TRUE(html.ok()) << html.error().message;
  EXPECT_NE(html->find("\"limit\":0.8660254"), std::string::npos) << "sqrt(3) x 0.5, the largest 3-D error";
}

// ---- headless browser ----

const char* kChromium = "/usr/bin/chromium";

std::string chromium_command(const std::string& profile, const std::string& extra, const std::string& url) {
  return std::string("timeout 90 ") + kChromium +
         " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run --disable-background-networking"
         " --disable-component-update --disable-sync --disable-extensions --disable-default-apps"
         " --hide-scrollbars --mute-audio --user-data-dir=" + profile + " --window-size=1200,900 " + extra + " " + url;
}

int frame_number_in(const std::string& dom) {
  std::smatch m;
  if (std::regex_search(dom, m, std::regex(R"re(id="frame-no">(\d+)<)re"))) return std::stoi(m[1]);
  return -1;
}

TEST(ReportBrowser, DrawsAnimatesAndHasNoScriptErrors) {
  if (!std::filesystem::exists(kChromium))
    GTEST_SKIP() << kChromium << " is absent (Debian package chromium): skipping the headless-browser test";
  test::TempDir dir;
  const auto html = render_report_html(sample_input(1200));
  ASSERT_TRUE(html.ok()) << html.error().message;
  const std::string page = dir.file("report.html");
  {
    std::ofstream f(page, std::ios::binary);
    f << *html;
  }
  const std::string url = "file://" + page;
  const std::string shot = dir.file("shot.png");

  // Screenshot, with the console on stderr so uncaught errors show there as well as in the page.
  const std::string log = dir.file("chromium.log");
  int rc = std::system((chromium_command(dir.file("profile1"), "--enable-logging=stderr --v=0 --virtual-time-budget=1500 --screenshot=" + shot, url) +
                        " >" + log + " 2>&1").c_str());
  ASSERT_EQ(rc, 0) << "chromium failed or timed out; its output:\n" << read_text(log);
  const auto st = png_stats(shot);
  ASSERT_TRUE(st.ok) << "no screenshot written; chromium said:\n" << read_text(log);
  EXPECT_EQ(st.width, 1200);
  EXPECT_GT(st.stddev, 10.0) << "the screenshot is blank";
  EXPECT_GT(orange_pixels(shot, 0, st.width, 0, st.height), 300) << "the rebuilt figure is not drawn";
  const std::string console = read_text(log);
  EXPECT_EQ(console.find("Uncaught"), std::string::npos) << console;
  EXPECT_EQ(console.find(":CONSOLE"), std::string::npos) << "the page wrote to the console:\n" << console;
  if (const char* keep = std::getenv("MOCARC_KEEP_REPORT")) {
    std::filesystem::copy_file(shot, std::string(keep) + "/report_shot.png", std::filesystem::copy_options::overwrite_existing);
    std::filesystem::copy_file(page, std::string(keep) + "/report.html", std::filesystem::copy_options::overwrite_existing);
  }

  // The animation advances: the frame shown after 1 s of page time is not the one shown after 3 s.
  int frames[2] = {-1, -1};
  const int budgets[2] = {1000, 3000};
  for (int i = 0; i < 2; ++i) {
    const std::string dom = dir.file("dom" + std::to_string(i) + ".html");
    // The second run also draws the side-by-side view and follows the figure.
    rc = std::system((chromium_command(dir.file("profile-dom" + std::to_string(i)),
                                       "--virtual-time-budget=" + std::to_string(budgets[i]) + " --dump-dom",
                                       i == 0 ? url : url + "#side,follow") +
                      " >" + dom + " 2>" + log).c_str());
    ASSERT_EQ(rc, 0) << read_text(log);
    const std::string d = read_text(dom);
    EXPECT_NE(d.find("data-ready=\"1\""), std::string::npos) << "the script did not finish";
    EXPECT_NE(d.find("data-errors=\"0\""), std::string::npos) << "script errors:\n" << d.substr(d.find("js-errors"), 2000);
    frames[i] = frame_number_in(d);
  }
  EXPECT_GT(frames[0], 1);
  EXPECT_GT(frames[1], frames[0]) << "the animation did not advance";
}

}  // namespace
}  // namespace mocarc
