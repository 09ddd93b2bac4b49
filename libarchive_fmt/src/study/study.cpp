// study.cpp: the study's experiments (docs/STUDY.md) on any recording. The curves code every channel with exactly
// k coefficients per window (study-fft's fixed-k knob); the tables pack real archives with pack_recording, so the
// compression rate and the true bytes come from the same archive, checked after decoding.
#include "mocarc/study.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <thread>

#include "codec/study_fft.hpp"
#include "mocarc/files.hpp"
#include "mocarc/pipeline.hpp"

namespace mocarc {

namespace {

namespace fs = std::filesystem;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const char* select_name(Selection s) { return s == Selection::power ? "power" : "frequency"; }

// k = 1..8, then about 4 steps per octave, up to `last`.
std::vector<std::size_t> k_grid(std::size_t last) {
  std::vector<std::size_t> ks;
  for (std::size_t k = 1; k <= std::min<std::size_t>(8, last); ++k) ks.push_back(k);
  for (std::size_t base = 8; base < last; base *= 2)
    for (std::size_t step : {base + base / 4, base + base / 2, base + 3 * base / 4, 2 * base})
      if (step <= last && step > ks.back()) ks.push_back(step);
  if (!ks.empty() && ks.back() != last && last > 0) ks.push_back(last);
  return ks;
}

// One curve point: every channel coded with k coefficients per window, measured with the decoder.
Result<StudyCurvePoint> curve_point(const ChannelSet& cs, std::size_t window, Selection select, std::size_t k,
                                    double mm_per_unit, std::uint64_t valid_coordinates) {
  EncodeOptions eo;
  eo.window = window;
  eo.overlap = 0;
  eo.select = select;
  eo.threads = 1;  // the caller runs points in parallel
  detail::StudyFftTuning tuning;
  tuning.fixed_k = k;
  tuning.zstd_level = 1;  // the bytes are not used here
  auto set = detail::study_fft_encode(cs, eo, tuning);
  if (!set) return set.error();
  StudyCurvePoint p;
  p.k = k;
  p.compression_rate = valid_coordinates ? static_cast<double>(set->coefficients_kept) / static_cast<double>(valid_coordinates) : 0;
  std::size_t n = 0;
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    bool any = false;
    for (std::size_t f = 0; f < cs.n_frames && !any; ++f) any = cs.is_valid(c, f);
    if (!any) continue;
    ++n;
    const double mm = set->max_abs_error[c] * mm_per_unit;
    p.mean_error_rate += set->error_rate[c];
    p.max_error_rate = std::max(p.max_error_rate, set->error_rate[c]);
    p.mean_max_abs_error_mm += mm;
    p.max_abs_error_mm = std::max(p.max_abs_error_mm, mm);
  }
  if (n) {
    p.mean_error_rate /= static_cast<double>(n);
    p.mean_max_abs_error_mm /= static_cast<double>(n);
  }
  return p;
}

StudyCell pack_cell(const Recording& rec, const std::string& tmp, PackSettings settings, StudyCell cell) {
  const auto t0 = std::chrono::steady_clock::now();
  auto packed = pack_recording(rec, tmp, settings);
  cell.seconds = seconds_since(t0);
  std::error_code ec;
  if (!packed) {
    cell.ok = false;
    cell.why_not = packed.error().message;
    cell.why_not_kind = packed.error().kind;
    fs::remove(tmp, ec);
    return cell;
  }
  const ArchiveSummary& s = packed->summary;
  cell.ok = true;
  cell.file_bytes = fs::file_size(tmp, ec);
  if (ec) cell.file_bytes = s.file_bytes;
  fs::remove(tmp, ec);
  cell.payload_bytes = s.payload_bytes;
  cell.coefficients_kept = s.coefficients_kept;
  cell.float32_bytes = s.float32_bytes();
  cell.valid_coordinates = s.valid_coordinates();
  const double valid = static_cast<double>(cell.valid_coordinates);
  cell.compression_rate = valid > 0 ? static_cast<double>(cell.coefficients_kept) / valid : 0;
  cell.bits_per_coordinate = valid > 0 ? 8.0 * static_cast<double>(cell.file_bytes) / valid : 0;
  cell.size_ratio = cell.float32_bytes ? static_cast<double>(cell.file_bytes) / static_cast<double>(cell.float32_bytes) : 0;
  cell.achieved_max_error_rate = packed->checked.max_error_rate;
  cell.achieved_max_abs_error_mm = packed->checked.max_abs_error_mm;
  return cell;
}

std::string num(double v, int significant = 3) {
  if (v == 0) return "0";
  std::ostringstream o;
  o.precision(significant);
  if (std::fabs(v) >= 1e-3 && std::fabs(v) < 1e6) {
    const int digits = std::max(0, significant - 1 - static_cast<int>(std::floor(std::log10(std::fabs(v)))));
    o << std::fixed;
    o.precision(digits);
  }
  o << v;
  return o.str();
}

// A value as the user gave it: 0.1, 0.05, 0.5 (shortest form).
std::string plain(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

// A cell for a Markdown table: the value, or "n/a" with a footnote number.
struct Notes {
  std::vector<std::string> lines;
  std::string mark(const std::string& why) {
    for (std::size_t i = 0; i < lines.size(); ++i)
      if (lines[i] == why) return "[" + std::to_string(i + 1) + "]";
    lines.push_back(why);
    return "[" + std::to_string(lines.size()) + "]";
  }
  std::string text() const {
    std::string s;
    for (std::size_t i = 0; i < lines.size(); ++i) s += "\n[" + std::to_string(i + 1) + "] " + lines[i] + "\n";
    return s;
  }
};

std::string cell_or_na(const StudyCell* c, const std::string& value, Notes& notes) {
  if (!c) return "–";
  if (!c->ok) return "n/a " + notes.mark(c->why_not);
  if (!c->note.empty()) return value + " " + notes.mark(c->note);
  return value;
}

// The row order of the study's Table 1, then the two combinations it did not report.
struct RowSpec {
  int study_no;  // 0 = not in the study's table
  double rate;
  StudyLayout layout;
  Selection select;
};
std::vector<RowSpec> table_rows(const std::vector<double>& rates) {
  std::vector<RowSpec> rows;
  for (double r : rates) {
    const bool first = r == 0.1, second = r == 0.05;
    rows.push_back({first ? 1 : second ? 5 : 0, r, StudyLayout::overlapping, Selection::power});
    rows.push_back({first ? 2 : 0, r, StudyLayout::side_by_side, Selection::power});
    rows.push_back({first ? 3 : 0, r, StudyLayout::side_by_side, Selection::frequency});
    rows.push_back({first ? 4 : second ? 6 : 0, r, StudyLayout::overlapping, Selection::frequency});
  }
  return rows;
}

}  // namespace

const StudyCell* StudyResult::find(std::size_t window, StudyLayout layout, Selection select, double error_rate) const {
  for (const auto& c : study_cells)
    if (c.window == window && c.layout == layout && c.select == select && c.target.value == error_rate) return &c;
  return nullptr;
}

Result<StudyResult> run_study(const Recording& rec, const StudyOptions& opt) {
  std::string why;
  if (!recording_is_consistent(rec, &why)) return input_error(rec.source.file_name + ": " + why);
  if (rec.n_frames < 2 || rec.n_markers() == 0)
    return input_error(rec.source.file_name + ": the study needs at least 2 frames and one marker.");
  const ChannelSet cs = channels_from_recording(rec);
  StudyResult r;
  r.options = opt;
  r.source = rec.source.file_name;
  r.n_markers = rec.n_markers();
  r.n_frames = rec.n_frames;
  r.rate_hz = rec.rate_hz;
  r.units = rec.units;
  for (auto v : rec.valid) r.valid_coordinates += v ? 3 : 0;
  if (r.valid_coordinates == 0) return input_error(rec.source.file_name + ": the recording has no valid sample.");
  if (opt.windows.empty() || opt.overlap_divisor < 2) return usage_error("study: no window, or an overlap divisor below 2.");
  const double mm_per_unit = millimetres_per_unit(rec.units) > 0 ? millimetres_per_unit(rec.units) : 1.0;
  const unsigned threads = std::max(1u, opt.threads);

  // (a) Curves: windows x selections, side by side; the points are independent, so they run in parallel.
  const auto t0 = std::chrono::steady_clock::now();
  struct Job {
    std::size_t curve, point;
  };
  std::vector<Job> jobs;
  for (std::size_t w : opt.windows)
    for (Selection sel : {Selection::power, Selection::frequency}) {
      StudyCurve c;
      c.window = w;
      c.window_used = std::min(w, rec.n_frames);
      c.select = sel;
      for (std::size_t k : k_grid(std::min(opt.max_k, c.window_used / 2))) {
        c.points.push_back({});
        c.points.back().k = k;
        jobs.push_back({r.curves.size(), c.points.size() - 1});
      }
      r.curves.push_back(std::move(c));
    }
  std::vector<Status> job_status(jobs.size());
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t i; (i = next.fetch_add(1)) < jobs.size();) {
      StudyCurve& c = r.curves[jobs[i].curve];
      StudyCurvePoint& p = c.points[jobs[i].point];
      auto got = curve_point(cs, c.window, c.select, p.k, mm_per_unit, r.valid_coordinates);
      if (!got) job_status[i] = got.error();
      else p = *got;
    }
  };
  {
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < std::min<unsigned>(threads, static_cast<unsigned>(jobs.size())); ++t) pool.emplace_back(worker);
    worker();
    for (auto& t : pool) t.join();
  }
  for (const auto& st : job_status)
    if (!st) return Error{st.error().kind, rec.source.file_name + ": error curves: " + st.error().message};
  r.curve_seconds = seconds_since(t0);

  // (b, c) Tables: real archives, one after another (HDF5 is not used from two threads); each encode is threaded.
  const auto t1 = std::chrono::steady_clock::now();
  std::error_code ec;
  const fs::path base = opt.work_dir.empty() ? fs::temp_directory_path(ec) : fs::path(opt.work_dir);
  if (ec || !fs::is_directory(base, ec))
    return output_error("study: the work folder " + base.string() + " does not exist.");
  const std::string tmp = !opt.temp_archive.empty()
                              ? opt.temp_archive
                              : (base / (".mocarc-study-" + std::to_string(::getpid()) + ".mocarc")).string();
  const TemporaryFile registered(tmp);  // removed by the tools' signal handlers if the study is interrupted
  PackSettings ps;
  ps.threads = threads;
  ps.writer = opt.writer;
  for (double rate : opt.error_rates)
    for (StudyLayout layout : {StudyLayout::side_by_side, StudyLayout::overlapping})
      for (Selection sel : {Selection::power, Selection::frequency})
        for (std::size_t w : opt.windows) {
          StudyCell cell;
          cell.scheme = std::string(kStudyScheme);
          cell.window = w;
          cell.layout = layout;
          cell.select = sel;
          cell.overlap = layout == StudyLayout::overlapping ? w / opt.overlap_divisor : 0;
          cell.target = {TargetKind::max_error_rate, rate};
          if (w >= rec.n_frames)
            cell.note = "the recording (" + std::to_string(rec.n_frames) + " frames) is not longer than the window " +
                        std::to_string(w) + ": one window of " + std::to_string(rec.n_frames) +
                        " frames covers it, so both layouts are the same";
          ps.scheme = cell.scheme;
          ps.target = cell.target;
          ps.window = w;
          ps.overlap = cell.overlap;
          ps.select = sel;
          r.study_cells.push_back(pack_cell(rec, tmp, ps, cell));
          // A temporary archive that cannot be written is no property of the configuration: stop.
          if (!r.study_cells.back().ok && r.study_cells.back().why_not_kind == ErrorKind::output)
            return output_error("study: " + r.study_cells.back().why_not);
        }
  for (double mm : opt.default_bounds_mm) {
    StudyCell cell;
    cell.scheme = std::string(kDefaultScheme);
    cell.target = {TargetKind::max_abs_error, mm};
    ps.scheme = cell.scheme;
    ps.target = cell.target;
    r.default_cells.push_back(pack_cell(rec, tmp, ps, cell));
    if (!r.default_cells.back().ok && r.default_cells.back().why_not_kind == ErrorKind::output)
      return output_error("study: " + r.default_cells.back().why_not);
  }
  r.table_seconds = seconds_since(t1);
  return r;
}

std::string study_tables_markdown(const StudyResult& r) {
  std::ostringstream o;
  Notes notes;
  const auto rows = table_rows(r.options.error_rates);
  const std::string ov = "overlap = window/" + std::to_string(r.options.overlap_divisor);

  o << "### Compression rate (the study's Table 1: coefficients kept / samples)\n\n";
  o << "| No. | study No. | error rate | windows | kept by |";
  for (std::size_t w : r.options.windows) o << " " << w << " |";
  o << "\n|---|---|---|---|---|";
  for (std::size_t i = 0; i < r.options.windows.size(); ++i) o << "---|";
  o << "\n";
  int no = 0;
  for (const auto& row : rows) {
    o << "| " << ++no << " | " << (row.study_no ? std::to_string(row.study_no) : "–") << " | " << plain(row.rate)
      << " | " << (row.layout == StudyLayout::overlapping ? "overlapped" : "contiguous") << " | "
      << select_name(row.select) << " |";
    for (std::size_t w : r.options.windows) {
      const StudyCell* c = r.find(w, row.layout, row.select, row.rate);
      o << " " << cell_or_na(c, c ? num(c->compression_rate) : "", notes) << " |";
    }
    o << "\n";
  }
  o << "\nOverlapped: " << ov << ". Every marker axis meets the error rate (eq. 2) after decoding.\n";

  o << "\n### The same archives in true bytes (whole archive file)\n\n";
  o << "| No. | error rate | windows | kept by |";
  for (std::size_t w : r.options.windows)
    o << " " << w << ": file bytes | coded bytes | bits/coord | size ratio | max \\|err\\| mm |";
  o << "\n|---|---|---|---|";
  for (std::size_t i = 0; i < r.options.windows.size(); ++i) o << "---|---|---|---|---|";
  o << "\n";
  no = 0;
  for (const auto& row : rows) {
    o << "| " << ++no << " | " << plain(row.rate) << " | "
      << (row.layout == StudyLayout::overlapping ? "overlapped" : "contiguous") << " | " << select_name(row.select) << " |";
    for (std::size_t w : r.options.windows) {
      const StudyCell* c = r.find(w, row.layout, row.select, row.rate);
      if (!c || !c->ok) {
        const std::string na = cell_or_na(c, "", notes);
        o << " " << na << " | " << na << " | " << na << " | " << na << " | " << na << " |";
      } else {
        o << " " << c->file_bytes << " | " << c->payload_bytes << " | " << num(c->bits_per_coordinate) << " | " << num(c->size_ratio) << " | "
          << num(c->achieved_max_abs_error_mm) << " |";
      }
    }
    o << "\n";
  }

  o << "\n### mocarc's default codec (mocarc-dct) at mm bounds\n\n";
  o << "| bound | file bytes | coded bytes | bits/coord | size ratio | max \\|err\\| mm | max error rate (eq. 2) |\n"
       "|---|---|---|---|---|---|---|\n";
  for (const auto& c : r.default_cells) {
    o << "| " << plain(c.target.value) << " mm |";
    if (!c.ok) {
      const std::string na = cell_or_na(&c, "", notes);
      o << " " << na << " | " << na << " | " << na << " | " << na << " | " << na << " | " << na << " |\n";
    } else {
      o << " " << c.file_bytes << " | " << c.payload_bytes << " | " << num(c.bits_per_coordinate) << " | " << num(c.size_ratio) << " | "
        << num(c.achieved_max_abs_error_mm) << " | " << num(c.achieved_max_error_rate) << " |\n";
    }
  }

  o << "\n### Error against coefficients kept per window (side by side, mean over " << r.n_markers * 3
    << " marker axes)\n\n";
  o << "| k |";
  for (const auto& c : r.curves) o << " " << c.window << " " << select_name(c.select) << ": rate | mm |";
  o << "\n|---|";
  for (std::size_t i = 0; i < r.curves.size(); ++i) o << "---|---|";
  o << "\n";
  std::vector<std::size_t> ks;
  for (const auto& c : r.curves)
    for (const auto& p : c.points) ks.push_back(p.k);
  std::sort(ks.begin(), ks.end());
  ks.erase(std::unique(ks.begin(), ks.end()), ks.end());
  for (std::size_t k : ks) {
    o << "| " << k << " |";
    for (const auto& c : r.curves) {
      auto it = std::find_if(c.points.begin(), c.points.end(), [&](const StudyCurvePoint& p) { return p.k == k; });
      if (it == c.points.end()) o << " – | – |";
      else o << " " << num(it->mean_error_rate) << " | " << num(it->mean_max_abs_error_mm) << " |";
    }
    o << "\n";
  }
  o << notes.text();
  return o.str();
}

std::string study_markdown(const StudyResult& r, const std::vector<std::string>& plot_files) {
  std::ostringstream o;
  const double seconds = r.rate_hz > 0 ? static_cast<double>(r.n_frames) / r.rate_hz : 0;
  o << "# The study's experiments on " << r.source << "\n\n";
  o << r.n_markers << " markers, " << r.n_frames << " frames at " << plain(r.rate_hz) << " Hz (" << num(seconds, 3)
    << " s), units " << r.units << ", " << r.valid_coordinates << " valid coordinates. Made by `mocarc study` in "
    << num(r.curve_seconds, 2) << " s (curves) + " << num(r.table_seconds, 2) << " s (" << r.study_cells.size() + r.default_cells.size()
    << " archives packed and checked).\n\n";
  o << "What the numbers mean:\n\n"
    << "- **error rate** is the study's eq. 2 for one marker axis: the mean over its valid samples of |f' − f| / |f| "
       "(samples where f is exactly 0 are left out). It divides by the coordinate itself, so it depends on where the "
       "origin is: an axis far from the origin tolerates larger errors in mm. A target \"error rate 0.1\" holds for "
       "*every* marker axis after decoding, as in the study (\"every marker's error ≤ 0.1\").\n"
    << "- **compression rate** is the study's: coefficients kept / valid coordinates (a complex coefficient counts as "
       "one). It counts numbers, not bytes.\n"
    << "- **file bytes** is the whole archive file (HDF5 structure, metadata, gap mask, coded coefficients); **coded "
       "bytes** the coded segments alone. The container stores the segments in 64 KiB chunks and allocates the last one "
       "whole, so file sizes grow in steps of up to 64 KiB: compare coded bytes between close configurations. "
       "**bits/coord** = 8 × file bytes / valid coordinates; **size ratio** = bytes / (frames × markers × 3 × 4), the float32 size of the "
       "coordinates. **max |err| mm** is the largest error anywhere, measured after decoding.\n"
    << "- **windows**: contiguous = side by side; overlapped = consecutive windows share window/"
    << r.options.overlap_divisor << " frames, crossfaded with a raised cosine (spec/CODEC-study-fft.md). "
    << "**kept by** power = largest |F(k)|² first; frequency = lowest frequencies first.\n"
    << "- The curves keep exactly k coefficients per window in every window of every channel (no target) and give "
       "the mean over marker axes of the error rate and of the largest |error| in mm.\n"
    << "- **study No.** is the row of the study's own Table 1 with the same method (it reported six of these rows).\n\n";
  o << study_tables_markdown(r);
  if (!plot_files.empty()) {
    o << "\n### Plots\n\n";
    for (const auto& f : plot_files)
      if (f.size() > 4 && f.substr(f.size() - 4) == ".png") o << "![" << f << "](" << f << ")\n\n";
  }
  return o.str();
}

std::vector<CoefficientSeries> study_curve_series(const StudyResult& r, StudyMetric metric) {
  std::vector<CoefficientSeries> out;
  for (const auto& c : r.curves) {
    CoefficientSeries s;
    s.label = "N=" + std::to_string(c.window_used) + ", " + select_name(c.select);  // short: the legend is narrow
    for (const auto& p : c.points)
      s.points.emplace_back(static_cast<double>(p.k),
                            metric == StudyMetric::mean_error_rate ? p.mean_error_rate : p.mean_max_abs_error_mm);
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace mocarc
