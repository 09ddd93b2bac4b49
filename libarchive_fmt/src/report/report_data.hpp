// report_data.hpp: the numbers behind the report's pictures, shared by the HTML page and the SVG/PNG plots so
// that both show the same thing: decimation, envelopes, power spectra, errors, marker lookup.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"
#include "mocarc/report.hpp"

namespace mocarc::report {

// The original must describe the same markers and frames as the rebuilt recording to be compared sample by sample.
Status check_comparable(const Recording& rebuilt, const Recording& original);

// Index of the marker named `query` (exact, then normalized), or of the marker whose number it is.
std::optional<std::size_t> find_marker(const std::vector<std::string>& names, std::string_view query);

// `count` frame indices evenly spread over [0, n_frames), first and last included (all frames if n <= count).
std::vector<std::size_t> strided_frames(std::size_t n_frames, std::size_t count);

// Min/max of one channel per column: what a line plot can show at that width without losing the extremes.
// A column with no valid sample is a gap (has == 0).
struct Envelope {
  std::vector<double> lo, hi;
  std::vector<std::uint8_t> has;
  double frames_per_column = 1.0;  // column c covers frames [c * fpc, (c+1) * fpc)
};
Envelope channel_envelope(const Recording& rec, std::size_t marker, int axis, std::size_t columns);

// Power spectrum |rfft|^2 of the mean-removed valid samples, averaged into `bins` bins. Gaps count as the mean
// (zero after removal) so they add no power of their own. freq_hz[i] is the centre of bin i.
struct Spectrum {
  std::vector<double> freq_hz;
  std::vector<double> power;  // in units^2; 0 where nothing
};
Spectrum channel_spectrum(const Recording& rec, std::size_t marker, int axis, std::size_t bins);

// Per frame, the 3-D distance between original and rebuilt over markers valid in both: the mean and the largest.
// A frame with no such marker has n == 0.
struct FrameErrors {
  std::vector<double> mean, max;
  std::vector<std::uint32_t> n;
};
FrameErrors frame_errors(const Recording& rebuilt, const Recording& original);

// Largest value (mean and max series) in each of at most `bars` equal groups of frames.
struct ErrorBars {
  std::vector<double> mean, max;  // negative = no valid frame in the group
  double frames_per_bar = 1.0;
};
ErrorBars error_bars(const FrameErrors& fe, std::size_t bars);

// Per-marker comparison, in the recording's units (rate is the study's eq. 2, per axis).
struct MarkerComparison {
  double max_abs[3] = {0, 0, 0};
  double rate[3] = {0, 0, 0};
  double rms_3d = 0;
  double max_3d = 0;
  std::size_t n_valid = 0;  // frames valid in both
};
std::vector<MarkerComparison> compare_markers(const Recording& rebuilt, const Recording& original);

// Axis pair of a plane: horizontal then vertical axis index.
inline void plane_axes(Plane p, int& h, int& v) {
  switch (p) {
    case Plane::yz: h = 1; v = 2; break;
    case Plane::xz: h = 0; v = 2; break;
    default: h = 0; v = 1; break;
  }
}
inline const char* plane_name(Plane p) {
  switch (p) {
    case Plane::yz: return "Y-Z";
    case Plane::xz: return "X-Z";
    default: return "X-Y";
  }
}

}  // namespace mocarc::report
