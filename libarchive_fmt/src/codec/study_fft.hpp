// study_fft.hpp (private): internals of the `study-fft` scheme (spec/CODEC-study-fft.md) that tests and
// experiments need: the window geometry, the blend weights and an encoder entry with tuning knobs.
#pragma once

#include <cstddef>
#include <mutex>
#include <optional>
#include <vector>

#include "mocarc/codec.hpp"

namespace mocarc::detail {


// Where the windows of a series lie (spec/CODEC-study-fft.md "Window placement").
struct StudyFftGeometry {
  std::size_t n = 0;        // frames in the series
  std::size_t window = 0;   // N: FFT length actually used (min(requested, n))
  std::size_t overlap = 0;  // o: frames shared by consecutive windows (0 when a single window covers the series)
  std::size_t hop = 0;      // H = N - o
  std::size_t n_windows = 0;
  std::size_t windows_per_segment = 0;  // W
  std::size_t block_frames = 0;         // B = H * W
  std::size_t n_blocks = 0;             // ceil(n / B)
  // s_j = min(j * H, n - N): regular steps, the last window aligned to end the series.
  std::size_t start(std::size_t j) const { return std::min(j * hop, n - window); }
  // First window j with start(j) >= frame (n_windows if none).
  std::size_t first_window_starting_at_or_after(std::size_t frame) const;
  // First window j whose span [s_j, s_j + N) reaches past `frame` (n_windows if none).
  std::size_t first_window_ending_after(std::size_t frame) const;
};

// Geometry for n frames; requested window and overlap as in EncodeOptions; windows_per_segment 0 = automatic.
Result<StudyFftGeometry> study_fft_geometry(std::size_t n, std::size_t window, std::size_t overlap,
                                            std::size_t windows_per_segment);

// Un-normalised taper of window j at offset t (0 <= t < N); the blend weight is this divided by the sum of the
// tapers of every window covering the frame (spec "Blend").
double study_fft_taper(const StudyFftGeometry& g, std::size_t j, std::size_t t);

struct StudyFftTuning {
  std::optional<std::size_t> fixed_k;    // experiments: keep exactly k per window (no target, no guarantee)
  // Measured on 123 ch x 72000 frames (N=1024): level 19 took 5.4 s against 2.1 s at level 9 for 0.2% fewer
  // bytes (the payload is mostly float mantissas), so 9 is the default.
  int zstd_level = 9;
  std::size_t windows_per_segment = 0;   // 0 = automatic (a segment spans about 4096 frames)
};

// The encoder behind study_fft_scheme().encode(), with tuning knobs for tests and measurements.
Result<EncodedSet> study_fft_encode(const ChannelSet& channels, const EncodeOptions& options,
                                    const StudyFftTuning& tuning);

}  // namespace mocarc::detail
