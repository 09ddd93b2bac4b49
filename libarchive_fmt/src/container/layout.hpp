// layout.hpp (private): conversions between in-memory concepts and their stored form (spec/FORMAT.md §3).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "mocarc/archive.hpp"
#include "mocarc/recording.hpp"

namespace mocarc::layout {

// Gaps as rows (marker, first frame index, length), by marker then frame: spec §3.3 /recording/gaps.
std::vector<std::uint32_t> gap_intervals(const Recording& rec);
// Inverse of gap_intervals into valid[f * n_markers + m]; false if a row is out of range.
bool apply_gap_intervals(const std::vector<std::uint32_t>& rows, std::size_t n_frames, std::size_t n_markers,
                         std::vector<std::uint8_t>& valid);

// x rounded toward +infinity to the nearest float32 value (returned as a double): the stored error tables
// are float32 and never below the measured errors (spec §3.6). Non-finite values are kept.
double round_up_float32(double x);

const char* target_kind_name(TargetKind kind);  // "max_abs_error_mm" or "max_error_rate"
bool parse_target_kind(const std::string& name, TargetKind* kind);

}  // namespace mocarc::layout
