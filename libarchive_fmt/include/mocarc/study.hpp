// study.hpp: the study's experiments (docs/STUDY.md) on any recording: the error against the number of
// coefficients kept per window, and its Table 1 (compression rate by window, layout and selection at given error
// rates), again in true archive bytes beside mocarc's default codec at mm bounds. The library computes and
// formats; reading the input and writing the files is the CLI's.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "mocarc/archive.hpp"
#include "mocarc/codec.hpp"
#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"
#include "mocarc/report.hpp"

namespace mocarc {

struct StudyOptions {
  std::vector<std::size_t> windows = {128, 1024};
  // The overlapped layout shares overlap = window / overlap_divisor frames between consecutive windows.
  std::size_t overlap_divisor = 4;
  std::vector<double> error_rates = {0.1, 0.05};       // the study's eq. 2 targets, per marker axis
  std::vector<double> default_bounds_mm = {0.5, 1.0};  // mocarc-dct beside them
  std::size_t max_k = 128;   // curves: k = 1 .. min(max_k, N/2) coefficients per window, about log-spaced
  unsigned threads = 1;
  std::string work_dir;      // temporary archives are written (and removed) here; "" = the system's temp folder
  std::string temp_archive;  // the temporary archive's full path; "" = work_dir/.mocarc-study-<pid>.mocarc
  std::string writer;        // "mocarc <version>", stored in the temporary archives
};

enum class StudyLayout { side_by_side, overlapping };

// One point of an error curve: every channel coded with exactly k coefficients per window (no target).
struct StudyCurvePoint {
  std::size_t k = 0;
  double compression_rate = 0;       // coefficients kept / valid coordinates
  double mean_error_rate = 0;        // mean over channels (with a valid sample) of the study's eq. 2
  double max_error_rate = 0;         // worst channel
  double mean_max_abs_error_mm = 0;  // mean over channels of the channel's largest |error|, in mm
  double max_abs_error_mm = 0;       // largest |error| anywhere, in mm
};
struct StudyCurve {
  std::size_t window = 0;       // as asked
  std::size_t window_used = 0;  // min(window, frames): a shorter recording is one window
  Selection select = Selection::frequency;
  std::vector<StudyCurvePoint> points;
};

// One configuration packed into a real archive (pack_recording: encoded, written, re-opened, checked).
struct StudyCell {
  std::string scheme;
  std::size_t window = 0, overlap = 0;  // study-fft only
  StudyLayout layout = StudyLayout::side_by_side;
  Selection select = Selection::frequency;
  UserTarget target;
  bool ok = false;
  std::string why_not;  // when !ok: the reason, e.g. the encoder's message
  ErrorKind why_not_kind = ErrorKind::input;
  std::string note;     // e.g. "one window covers the recording: overlapped = side by side"
  std::uint64_t coefficients_kept = 0, file_bytes = 0, payload_bytes = 0, float32_bytes = 0, valid_coordinates = 0;
  double compression_rate = 0;     // the study's: coefficients kept / valid coordinates
  double bits_per_coordinate = 0;  // 8 * file bytes / valid coordinates
  double size_ratio = 0;           // file bytes / float32 bytes of the coordinates
  double achieved_max_error_rate = 0, achieved_max_abs_error_mm = 0;  // checked after decoding
  double seconds = 0;
};

struct StudyResult {
  StudyOptions options;
  std::string source;  // file name of the recording
  std::size_t n_markers = 0, n_frames = 0;
  double rate_hz = 0;
  std::string units;
  std::uint64_t valid_coordinates = 0;
  std::vector<StudyCurve> curves;          // windows x {power, frequency}, side by side
  std::vector<StudyCell> study_cells;      // error rates x layouts x selections x windows
  std::vector<StudyCell> default_cells;    // mocarc-dct at each mm bound
  double curve_seconds = 0, table_seconds = 0;
  // The cell of the study table, or nullptr.
  const StudyCell* find(std::size_t window, StudyLayout layout, Selection select, double error_rate) const;
};

// Runs every experiment. A configuration that cannot meet its target is a cell with ok = false and the reason;
// only a recording that cannot be studied at all (no frames, no valid sample) or an unusable work_dir is an error.
Result<StudyResult> run_study(const Recording& rec, const StudyOptions& options);

// The tables only (Markdown): Table 1 layout (compression rate), true bytes, default codec, the curves.
std::string study_tables_markdown(const StudyResult& r);
// study.md: a heading naming the recording, what every number means, the tables, and the plots' file names.
std::string study_markdown(const StudyResult& r, const std::vector<std::string>& plot_files);

enum class StudyMetric { mean_error_rate, mean_max_abs_error_mm };
// The curves as plot series (x = coefficients kept per window), one per window and selection.
std::vector<CoefficientSeries> study_curve_series(const StudyResult& r, StudyMetric metric);

}  // namespace mocarc
