// report.hpp: the pictures of the study for one archive: a self-contained HTML page (wire-frame figure animated in
// the X-Y, Y-Z and X-Z planes, trajectories with power spectra, per-frame error, per-marker error table) and the
// same pictures as SVG or PNG files. The library only renders; reading the archive and the original is the CLI's.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "mocarc/archive.hpp"
#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"

namespace mocarc {

struct ReportInput {
  std::string title;                   // page heading, e.g. the archive's file name
  Metadata metadata;                   // descriptive metadata as stored in the archive
  std::vector<std::pair<std::string, std::string>> facts;  // format version, scheme, bound, sizes... (shown as given)
  Recording rebuilt;                   // the decoded archive
  std::optional<Recording> original;   // --against: same markers and frames as `rebuilt`
  // Errors the encoder stored, per marker of `rebuilt` (shown when there is no original; may be empty).
  std::vector<MarkerErrors> stored_errors;
  // The archive's per-axis bound |error| <= B in the units of `rebuilt`; 0 when its target is an error rate.
  // The per-frame error plots draw sqrt(3) B, the largest 3-D error that bound allows.
  double axis_bound = 0;
};

// Builds the facts and metadata of a report from an archive's summary (no file access).
ReportInput report_input_from_summary(const ArchiveSummary& summary, std::string title, Recording rebuilt,
                                      std::optional<Recording> original);

// Limits that keep a long recording's page small (a 15-minute, 41-marker, 120 Hz take stays well under 10 MB).
struct ReportLimits {
  std::size_t max_animation_frames = 3000;  // evenly strided
  std::size_t trajectory_columns = 800;     // min/max envelope per column, per channel
  std::size_t spectrum_bins = 256;          // power averaged over neighbouring frequencies
  std::size_t error_bars = 1200;            // per-frame error: the largest value in each bar
};

// The HTML page: inline CSS, JS and JSON, drawn on <canvas>; it loads nothing from anywhere.
// Errors: ErrorKind::input if the original does not match the rebuilt recording's shape or markers.
Result<std::string> render_report_html(const ReportInput& input, const ReportLimits& limits = {});

// ---- Single pictures for `mocarc plot` ----

enum class PlotKind {
  wireframe,              // the figure at one frame, in one plane or all three side by side
  trajectory,             // one marker's axis over time, with its power spectrum below
  frame_error,            // per-frame error bars (needs the original)
  error_vs_coefficients,  // error against coefficients kept, for any number of series (the study's curves)
};
enum class Plane { xy, yz, xz, all };

// One curve of the error-vs-coefficients plot; points need not be sorted.
struct CoefficientSeries {
  std::string label;
  std::vector<std::pair<double, double>> points;  // (coefficients kept, error)
};

struct PlotRequest {
  PlotKind kind = PlotKind::wireframe;
  int width = 1000;   // pixels (PNG) or points (SVG)
  int height = 600;
  std::string title;  // "" = a heading that says what the plot is
  // wireframe
  std::size_t frame = 0;       // index into the stored frames
  Plane plane = Plane::all;
  bool follow = false;         // scale to the figure at this frame (default: to the whole take, a fixed floor)
  // trajectory: marker by name (case-insensitive, "Subject:" prefix ignored) and axis 0..2
  std::string marker;
  int axis = 0;
  // error_vs_coefficients: needs no recording (the ReportInput may be empty)
  std::vector<CoefficientSeries> series;
  std::string x_label = "coefficients kept";
  std::string y_label = "error";
  bool log_y = true;
};

// Parsers for the CLI's option values: "wireframe" "trajectory" "frame-error" "error-vs-coefficients";
// "xy" "yz" "xz" "all" (also "X-Y" etc.); "x" "y" "z" or 0..2. ErrorKind::usage naming the value.
Result<PlotKind> parse_plot_kind(std::string_view text);
Result<Plane> parse_plane(std::string_view text);
Result<int> parse_axis(std::string_view text);

// The picture as an SVG document. ErrorKind::usage for an unknown marker, a frame out of range, a frame_error
// plot without an original, or an empty series list.
Result<std::string> render_plot_svg(const ReportInput& input, const PlotRequest& request);
// The picture as a PNG file, written through a temporary file. ErrorKind::output if it cannot be written.
Status write_plot_png(const ReportInput& input, const PlotRequest& request, const std::string& path);

// ---- Marker sets (exposed for tests and for `inspect`) ----

// Name used for matching: "Subject:LKNE" -> "lkne".
std::string normalized_marker_name(std::string_view name);
struct StickFigure {
  std::string marker_set;                                 // "CMU 41-marker", "Vicon Plug-in Gait", or "" (points only)
  std::vector<std::pair<std::size_t, std::size_t>> links;  // marker indices
};
// Links of the best-matching known marker set whose both ends are present; none if fewer than 5 match.
StickFigure stick_figure_for(const std::vector<std::string>& marker_names);

}  // namespace mocarc
