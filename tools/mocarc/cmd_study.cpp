// mocarc study: the study's experiments (docs/STUDY.md) on any recording: error against coefficients kept, the
// compression-rate table (its Table 1) and the same archives in true bytes beside mocarc's default codec.
// Writes study.md and the plots into a folder, and prints the tables.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <iostream>
#include <thread>

#include "cli.hpp"
#include "mocarc/files.hpp"
#include "mocarc/recording_io.hpp"
#include "mocarc/study.hpp"

namespace mocarc::cli {

namespace {

namespace fs = std::filesystem;

struct StudyArgs {
  std::string input, output_dir, markers;
  std::size_t frames = 0, overlap_divisor = 4;
  unsigned threads = 0;
  bool force = false;
};

// The first `frames` frames (0 = all) of the markers `keep` (empty = all).
Recording slice(const Recording& rec, const std::vector<std::size_t>& keep, std::size_t frames) {
  Recording out;
  out.rate_hz = rec.rate_hz;
  out.units = rec.units;
  out.first_frame = rec.first_frame;
  out.source = rec.source;
  std::vector<std::size_t> markers = keep;
  if (markers.empty())
    for (std::size_t m = 0; m < rec.n_markers(); ++m) markers.push_back(m);
  for (std::size_t m : markers) out.marker_names.push_back(rec.marker_names[m]);
  const std::size_t n = frames ? std::min(frames, rec.n_frames) : rec.n_frames;
  out.resize(n, markers.size());
  for (std::size_t f = 0; f < n; ++f)
    for (std::size_t i = 0; i < markers.size(); ++i) {
      out.valid[f * markers.size() + i] = rec.valid[f * rec.n_markers() + markers[i]];
      for (int a = 0; a < 3; ++a) out.at(f, i, a) = rec.at(f, markers[i], a);
    }
  return out;
}

// Marker indices for comma-separated names: exact, else ignoring case and a "Subject:" prefix.
Result<std::vector<std::size_t>> find_markers(const std::string& list, const std::vector<std::string>& names,
                                              const std::string& input) {
  std::vector<std::size_t> out;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    auto it = std::find(names.begin(), names.end(), item);
    if (it == names.end())
      it = std::find_if(names.begin(), names.end(),
                        [&](const std::string& n) { return normalized_marker_name(n) == normalized_marker_name(item); });
    if (it == names.end()) return usage_error(input + ": no marker named '" + item + "' in the recording");
    out.push_back(static_cast<std::size_t>(it - names.begin()));
  }
  if (out.empty()) return usage_error("--markers names no marker");
  return out;
}

Status write_text_file(const fs::path& path, const std::string& text) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(text.data());
  return write_file_atomic(path.string(), std::span<const std::uint8_t>(p, text.size()));
}

int run_study_command(const StudyArgs& a) {
  if (a.overlap_divisor < 2) return fail(usage_error("--overlap-divisor must be at least 2"));
  const fs::path dir = a.output_dir.empty() ? fs::path(fs::path(a.input).stem().string() + "_study") : fs::path(a.output_dir);
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) return fail(output_error(dir.string() + ": exists and is not a folder"));
  if (fs::exists(dir / "study.md", ec) && !a.force)
    return fail(output_error((dir / "study.md").string() + ": already exists; not overwritten (use --force to replace it)"));
  const fs::path parent = fs::absolute(dir, ec).parent_path();
  if (!fs::is_directory(parent, ec)) return fail(output_error(dir.string() + ": folder " + parent.string() + " does not exist"));

  auto rec = read_recording(a.input);
  if (!rec) return fail(rec.error());
  std::vector<std::size_t> keep;
  if (!a.markers.empty()) {
    auto m = find_markers(a.markers, rec->marker_names, a.input);
    if (!m) return fail(m.error());
    keep = *m;
  }
  const Recording studied = (keep.empty() && a.frames == 0) ? *rec : slice(*rec, keep, a.frames);

  StudyOptions opt;
  opt.threads = a.threads ? a.threads : std::max(1u, std::thread::hardware_concurrency());
  opt.overlap_divisor = a.overlap_divisor;
  opt.writer = "mocarc " MOCARC_VERSION;
  opt.work_dir = parent.string();  // temporary archives beside the output folder, removed as they are measured
  // Beside DIR (which is made only once everything is computed): ".<DIR>.study.mocarc.tmp-<pid>-<n>".
  opt.temp_archive = temporary_path_for((parent / (dir.filename().string() + ".study.mocarc")).string());
  auto result = mocarc::run_study(studied, opt);  // its temporary archive is registered (files.hpp, main.cpp)
  if (!result) return fail(result.error());

  // Everything is computed; only now is anything written.
  fs::create_directories(dir, ec);
  if (ec) return fail(output_error(dir.string() + ": cannot create the folder: " + ec.message()));
  std::vector<std::string> files;
  struct PlotSpec {
    StudyMetric metric;
    std::string stem, y_label, title;
  };
  const PlotSpec plots[] = {
      {StudyMetric::mean_error_rate, "error_rate_vs_coefficients", "mean error rate (eq. 2)",
       "Error rate against coefficients kept per window: " + result->source},
      {StudyMetric::mean_max_abs_error_mm, "error_mm_vs_coefficients", "mean of the largest |error| per axis (mm)",
       "Largest error (mm) against coefficients kept per window: " + result->source},
  };
  for (const auto& p : plots) {
    PlotRequest rq;
    rq.kind = PlotKind::error_vs_coefficients;
    rq.series = study_curve_series(*result, p.metric);
    rq.x_label = "coefficients kept per window";
    rq.y_label = p.y_label;
    rq.title = p.title;
    rq.log_y = true;
    const ReportInput none;
    if (Status st = write_plot_png(none, rq, (dir / (p.stem + ".png")).string()); !st) return fail(st.error());
    auto svg = render_plot_svg(none, rq);
    if (!svg) return fail(svg.error());
    if (Status st = write_text_file(dir / (p.stem + ".svg"), *svg); !st) return fail(st.error());
    files.push_back(p.stem + ".png");
    files.push_back(p.stem + ".svg");
  }
  if (Status st = write_text_file(dir / "study.md", study_markdown(*result, files)); !st) return fail(st.error());

  std::cout << "study of " << a.input << ": " << studied.n_markers() << " markers x " << studied.n_frames
            << " frames at " << studied.rate_hz << " Hz; curves " << result->curve_seconds << " s, tables "
            << result->table_seconds << " s\n\n"
            << study_tables_markdown(*result) << "\nwrote " << (dir / "study.md").string();
  for (const auto& f : files) std::cout << ", " << f;
  std::cout << "\n";
  return 0;
}

}  // namespace

void add_study(CLI::App& app, int& rc) {
  auto a = std::make_shared<StudyArgs>();
  CLI::App* sub = app.add_subcommand("study", "Reproduce the study's experiments and Table 1 on a recording");
  sub->add_option("INPUT", a->input, "recording to study (.c3d, .trc, .csv)")->required();
  sub->add_option("-o,--output", a->output_dir, "folder for study.md and the plots (default: INPUT's name + _study)");
  sub->add_option("--markers", a->markers, "only these markers, comma-separated names");
  sub->add_option("--frames", a->frames, "only the first N frames (default: all)")->check(whole_number());
  sub->add_option("--overlap-divisor", a->overlap_divisor, "overlapped windows share window/D frames (default 4)")->check(whole_number());
  sub->add_option("--threads", a->threads, "worker threads (default: all cores)");
  sub->add_flag("-f,--force", a->force, "replace an existing study.md and plots");
  sub->callback([a, &rc] { rc = run_study_command(*a); });
}

}  // namespace mocarc::cli
