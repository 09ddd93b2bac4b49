#include "container/layout.hpp"

#include <cmath>

namespace mocarc::layout {

std::vector<std::uint32_t> gap_intervals(const Recording& rec) {
  std::vector<std::uint32_t> rows;
  const std::size_t nm = rec.n_markers();
  for (std::size_t m = 0; m < nm; ++m) {
    std::size_t f = 0;
    while (f < rec.n_frames) {
      if (rec.valid[f * nm + m]) {
        ++f;
        continue;
      }
      const std::size_t start = f;
      while (f < rec.n_frames && !rec.valid[f * nm + m]) ++f;
      rows.push_back(static_cast<std::uint32_t>(m));
      rows.push_back(static_cast<std::uint32_t>(start));
      rows.push_back(static_cast<std::uint32_t>(f - start));
    }
  }
  return rows;
}

bool apply_gap_intervals(const std::vector<std::uint32_t>& rows, std::size_t n_frames, std::size_t n_markers,
                         std::vector<std::uint8_t>& valid) {
  valid.assign(n_frames * n_markers, 1);
  for (std::size_t i = 0; i + 2 < rows.size(); i += 3) {
    const std::uint64_t m = rows[i], start = rows[i + 1], len = rows[i + 2];
    if (m >= n_markers || len == 0 || start + len > n_frames) return false;
    for (std::uint64_t f = start; f < start + len; ++f) valid[f * n_markers + m] = 0;
  }
  return true;
}

double round_up_float32(double x) {
  if (!std::isfinite(x)) return x;
  float f = static_cast<float>(x);
  if (static_cast<double>(f) < x) f = std::nextafter(f, INFINITY);
  return static_cast<double>(f);
}

const char* target_kind_name(TargetKind kind) {
  return kind == TargetKind::max_abs_error ? "max_abs_error_mm" : "max_error_rate";
}

bool parse_target_kind(const std::string& name, TargetKind* kind) {
  if (name == "max_abs_error_mm") *kind = TargetKind::max_abs_error;
  else if (name == "max_error_rate") *kind = TargetKind::max_error_rate;
  else return false;
  return true;
}

}  // namespace mocarc::layout
