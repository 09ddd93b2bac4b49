// csv.hpp: CSV marker files: the Vicon Nexus trajectory export and mocarc's plain CSV (README "CSV").
#pragma once

#include <functional>
#include <string>
#include <string_view>

#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"
#include "mocarc/recording_io.hpp"

namespace mocarc {

// Parses either CSV dialect (detected from the first line). `name` is used in messages.
Result<Recording> parse_csv(std::string_view text, const std::string& name, const ReadOptions& options = {});

// mocarc's plain CSV: a header row "frame,time,<m>_X,<m>_Y,<m>_Z,...", one row per frame, empty fields for gaps,
// round-trip precision. Rate, units and first frame go in leading "# key: value" comment lines.
std::string format_csv(const Recording& rec);
// The same text handed to `write` in pieces of about a mebibyte, so that it need not be held whole
// (write_recording streams it into the file).
void format_csv(const Recording& rec, const std::function<void(std::string_view)>& write);

}  // namespace mocarc
