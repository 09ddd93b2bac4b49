// report_data.cpp: the numbers behind the report's pictures (see report_data.hpp).
#include "report/report_data.hpp"

#include <mutex>

#include "core/fftw_planner.hpp"

#include <fftw3.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <memory>

namespace mocarc::report {

Status check_comparable(const Recording& rebuilt, const Recording& original) {
  if (original.n_markers() != rebuilt.n_markers())
    return input_error("the original has " + std::to_string(original.n_markers()) + " markers but the archive has " +
                       std::to_string(rebuilt.n_markers()) + "; they cannot be compared");
  if (original.n_frames != rebuilt.n_frames)
    return input_error("the original has " + std::to_string(original.n_frames) + " frames but the archive has " +
                       std::to_string(rebuilt.n_frames) + "; they cannot be compared");
  for (std::size_t m = 0; m < rebuilt.n_markers(); ++m)
    if (normalized_marker_name(original.marker_names[m]) != normalized_marker_name(rebuilt.marker_names[m]))
      return input_error("marker " + std::to_string(m + 1) + " is \"" + original.marker_names[m] +
                         "\" in the original but \"" + rebuilt.marker_names[m] + "\" in the archive");
  const double a = millimetres_per_unit(original.units), b = millimetres_per_unit(rebuilt.units);
  if (a != b)
    return input_error("the original is in \"" + original.units + "\" but the archive in \"" + rebuilt.units + "\"");
  return {};
}

std::optional<std::size_t> find_marker(const std::vector<std::string>& names, std::string_view query) {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == query) return i;
  const std::string q = normalized_marker_name(query);
  for (std::size_t i = 0; i < names.size(); ++i)
    if (normalized_marker_name(names[i]) == q) return i;
  // A 1-based number, as inspect lists them.
  std::size_t n = 0;
  const auto [p, ec] = std::from_chars(query.data(), query.data() + query.size(), n);
  if (ec == std::errc() && p == query.data() + query.size() && n >= 1 && n <= names.size()) return n - 1;
  return std::nullopt;
}

std::vector<std::size_t> strided_frames(std::size_t n_frames, std::size_t count) {
  std::vector<std::size_t> out;
  if (n_frames == 0) return out;
  if (count < 2 || n_frames <= count) {
    const std::size_t n = count < 2 && n_frames > count ? std::max<std::size_t>(count, 1) : n_frames;
    for (std::size_t i = 0; i < n; ++i) out.push_back(i);
    return out;
  }
  out.reserve(count);
  for (std::size_t i = 0; i < count; ++i)
    out.push_back(static_cast<std::size_t>(std::llround(static_cast<double>(i) * static_cast<double>(n_frames - 1) /
                                                        static_cast<double>(count - 1))));
  return out;
}

Envelope channel_envelope(const Recording& rec, std::size_t marker, int axis, std::size_t columns) {
  Envelope e;
  const std::size_t n = rec.n_frames;
  const std::size_t cols = std::max<std::size_t>(1, std::min(columns, n));
  e.frames_per_column = n == 0 ? 1.0 : static_cast<double>(n) / static_cast<double>(cols);
  e.lo.assign(cols, 0.0);
  e.hi.assign(cols, 0.0);
  e.has.assign(cols, 0);
  for (std::size_t f = 0; f < n; ++f) {
    if (!rec.is_valid(f, marker)) continue;
    const double v = rec.at(f, marker, axis);
    const auto c = std::min(cols - 1, static_cast<std::size_t>(static_cast<double>(f) / e.frames_per_column));
    if (!e.has[c]) {
      e.lo[c] = e.hi[c] = v;
      e.has[c] = 1;
    } else {
      e.lo[c] = std::min(e.lo[c], v);
      e.hi[c] = std::max(e.hi[c], v);
    }
  }
  return e;
}

Spectrum channel_spectrum(const Recording& rec, std::size_t marker, int axis, std::size_t bins) {
  Spectrum s;
  const std::size_t n = rec.n_frames;
  if (n < 4 || bins == 0) return s;
  double sum = 0;
  std::size_t k = 0;
  for (std::size_t f = 0; f < n; ++f)
    if (rec.is_valid(f, marker)) {
      sum += rec.at(f, marker, axis);
      ++k;
    }
  const std::size_t n_out = n / 2 + 1;
  const std::size_t nb = std::min(bins, n_out - 1);  // bin 0 (DC) is zero after mean removal: leave it out
  if (k == 0 || nb == 0) return s;
  const double mean = sum / static_cast<double>(k);

  std::unique_ptr<double, decltype(&fftw_free)> in(fftw_alloc_real(n), &fftw_free);
  std::unique_ptr<fftw_complex, decltype(&fftw_free)> out(fftw_alloc_complex(n_out), &fftw_free);
  for (std::size_t f = 0; f < n; ++f) in.get()[f] = rec.is_valid(f, marker) ? rec.at(f, marker, axis) - mean : 0.0;
  // FFTW's planner is not thread-safe; ESTIMATE keeps planning cheap and does not touch the input.
  fftw_plan plan = nullptr;
  {
    std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
    plan = fftw_plan_dft_r2c_1d(static_cast<int>(n), in.get(), out.get(), FFTW_ESTIMATE);
  }
  fftw_execute(plan);
  {
    std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
    fftw_destroy_plan(plan);
  }

  s.freq_hz.assign(nb, 0.0);
  s.power.assign(nb, 0.0);
  const double per_bin = static_cast<double>(n_out - 1) / static_cast<double>(nb);
  std::vector<std::size_t> count(nb, 0);
  for (std::size_t i = 1; i < n_out; ++i) {
    const auto b = std::min(nb - 1, static_cast<std::size_t>(static_cast<double>(i - 1) / per_bin));
    const double re = out.get()[i][0], im = out.get()[i][1];
    s.power[b] += re * re + im * im;
    ++count[b];
  }
  for (std::size_t b = 0; b < nb; ++b) {
    if (count[b]) s.power[b] /= static_cast<double>(count[b]);
    s.freq_hz[b] = (1.0 + (static_cast<double>(b) + 0.5) * per_bin) * rec.rate_hz / static_cast<double>(n);
  }
  return s;
}

FrameErrors frame_errors(const Recording& rebuilt, const Recording& original) {
  FrameErrors fe;
  const std::size_t n = rebuilt.n_frames, nm = rebuilt.n_markers();
  fe.mean.assign(n, 0.0);
  fe.max.assign(n, 0.0);
  fe.n.assign(n, 0);
  for (std::size_t f = 0; f < n; ++f) {
    double sum = 0, mx = 0;
    std::uint32_t k = 0;
    for (std::size_t m = 0; m < nm; ++m) {
      if (!rebuilt.is_valid(f, m) || !original.is_valid(f, m)) continue;
      double d2 = 0;
      for (int a = 0; a < 3; ++a) {
        const double d = rebuilt.at(f, m, a) - original.at(f, m, a);
        d2 += d * d;
      }
      const double d = std::sqrt(d2);
      sum += d;
      mx = std::max(mx, d);
      ++k;
    }
    fe.n[f] = k;
    fe.mean[f] = k ? sum / k : 0.0;
    fe.max[f] = mx;
  }
  return fe;
}

ErrorBars error_bars(const FrameErrors& fe, std::size_t bars) {
  ErrorBars b;
  const std::size_t n = fe.mean.size();
  const std::size_t nb = std::max<std::size_t>(1, std::min(bars, n));
  b.frames_per_bar = n == 0 ? 1.0 : static_cast<double>(n) / static_cast<double>(nb);
  b.mean.assign(nb, -1.0);
  b.max.assign(nb, -1.0);
  for (std::size_t f = 0; f < n; ++f) {
    if (fe.n[f] == 0) continue;
    const auto i = std::min(nb - 1, static_cast<std::size_t>(static_cast<double>(f) / b.frames_per_bar));
    // The largest in the group, so a decimated bar never hides a spike.
    b.mean[i] = std::max(b.mean[i], fe.mean[f]);
    b.max[i] = std::max(b.max[i], fe.max[f]);
  }
  return b;
}

std::vector<MarkerComparison> compare_markers(const Recording& rebuilt, const Recording& original) {
  const std::size_t nm = rebuilt.n_markers();
  std::vector<MarkerComparison> out(nm);
  for (std::size_t m = 0; m < nm; ++m) {
    MarkerComparison& c = out[m];
    double sum_sq = 0;
    double rate_sum[3] = {0, 0, 0};
    std::size_t rate_n[3] = {0, 0, 0};
    for (std::size_t f = 0; f < rebuilt.n_frames; ++f) {
      if (!rebuilt.is_valid(f, m) || !original.is_valid(f, m)) continue;
      double d2 = 0;
      for (int a = 0; a < 3; ++a) {
        const double o = original.at(f, m, a);
        const double d = std::abs(rebuilt.at(f, m, a) - o);
        c.max_abs[a] = std::max(c.max_abs[a], d);
        d2 += d * d;
        // Eq. 2 divides by the coordinate; like the codec's measure, a zero coordinate with an error is infinite.
        rate_sum[a] += o != 0.0 ? d / std::abs(o) : (d == 0.0 ? 0.0 : INFINITY);
        ++rate_n[a];
      }
      sum_sq += d2;
      c.max_3d = std::max(c.max_3d, std::sqrt(d2));
      ++c.n_valid;
    }
    c.rms_3d = c.n_valid ? std::sqrt(sum_sq / static_cast<double>(c.n_valid)) : 0.0;
    for (int a = 0; a < 3; ++a) c.rate[a] = rate_n[a] ? rate_sum[a] / static_cast<double>(rate_n[a]) : 0.0;
  }
  return out;
}

}  // namespace mocarc::report
