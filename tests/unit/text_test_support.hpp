// text_test_support.hpp: helpers for the TRC and CSV tests: synthetic recordings with gaps, bit-exact comparison.
#pragma once

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <string>

#include "mocarc/files.hpp"
#include "mocarc/recording.hpp"

namespace mocarc::test {

// The file's bytes as text (fails the test if unreadable).
inline std::string read_text(const std::string& path) {
  auto bytes = read_file_bytes(path);
  EXPECT_TRUE(bytes.ok()) << (bytes.ok() ? "" : bytes.error().message);
  if (!bytes.ok()) return {};
  return std::string(bytes->begin(), bytes->end());
}

// A recording with awkward values (thirds, tiny and huge magnitudes, negative zero on one axis) and gaps:
// every 7th sample, one marker gapped for a run of frames, and one marker never valid.
inline Recording synthetic_recording(std::size_t frames, std::size_t markers) {
  Recording r;
  for (std::size_t m = 0; m < markers; ++m) r.marker_names.push_back("M" + std::to_string(m));
  r.resize(frames, markers);
  r.rate_hz = 120.0;
  r.units = "mm";
  r.first_frame = 1;
  for (std::size_t f = 0; f < frames; ++f)
    for (std::size_t m = 0; m < markers; ++m) {
      const std::size_t k = f * markers + m;
      if (k % 7 == 3) continue;
      if (m == 1 && f >= 2 && f < 6) continue;
      if (markers > 2 && m == markers - 1) continue;
      r.valid[k] = 1;
      r.at(f, m, 0) = 1000.0 / 3.0 * static_cast<double>(f + 1) + static_cast<double>(m);
      r.at(f, m, 1) = (m % 2 == 0) ? -0.0 : 1e-300 * static_cast<double>(k + 1);
      r.at(f, m, 2) = std::sin(static_cast<double>(k)) * 1e6 + 0.1;
    }
  return r;
}

// Same names, rate, units, first frame, gaps, and bit-identical coordinates where present.
inline void expect_same_recording(const Recording& a, const Recording& b) {
  EXPECT_EQ(a.marker_names, b.marker_names);
  EXPECT_EQ(a.rate_hz, b.rate_hz);
  EXPECT_EQ(a.units, b.units);
  EXPECT_EQ(a.first_frame, b.first_frame);
  ASSERT_EQ(a.n_frames, b.n_frames);
  ASSERT_EQ(a.valid, b.valid);
  ASSERT_EQ(a.xyz.size(), b.xyz.size());
  std::size_t mismatches = 0;
  for (std::size_t i = 0; i < a.valid.size(); ++i) {
    if (!a.valid[i]) continue;
    for (int axis = 0; axis < 3; ++axis)
      if (std::bit_cast<std::uint64_t>(a.xyz[i * 3 + axis]) != std::bit_cast<std::uint64_t>(b.xyz[i * 3 + axis]))
        ++mismatches;
  }
  EXPECT_EQ(mismatches, 0u);
}

inline std::size_t count_gaps(const Recording& r) {
  std::size_t g = 0;
  for (auto v : r.valid) g += v ? 0 : 1;
  return g;
}

inline std::size_t count_never_valid(const Recording& r) {
  std::size_t n = 0;
  for (std::size_t m = 0; m < r.n_markers(); ++m) {
    bool any = false;
    for (std::size_t f = 0; f < r.n_frames && !any; ++f) any = r.is_valid(f, m);
    n += any ? 0 : 1;
  }
  return n;
}

inline bool has_warning_containing(const Recording& r, const std::string& s) {
  for (const auto& w : r.warnings)
    if (w.find(s) != std::string::npos) return true;
  return false;
}

}  // namespace mocarc::test
