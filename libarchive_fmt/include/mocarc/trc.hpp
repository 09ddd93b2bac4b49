// trc.hpp: Motion Analysis / OpenSim TRC text files (FORMATS.md §2).
#pragma once

#include <functional>
#include <string>
#include <string_view>

#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"
#include "mocarc/recording_io.hpp"

namespace mocarc {

// Parses TRC text. `name` is used in messages. Blank, NaN and (by option) exact 0,0,0 samples are gaps.
Result<Recording> parse_trc(std::string_view text, const std::string& name, const ReadOptions& options = {});

// TRC text that OpenSim's strict reader accepts: the 8 header keys, tabs, X1 Y1 Z1..., a blank line 6,
// blank fields for gaps, and round-trip precision (%.17g) for coordinates.
std::string format_trc(const Recording& rec);
// The same text handed to `write` in pieces of about a mebibyte (as format_csv's).
void format_trc(const Recording& rec, const std::function<void(std::string_view)>& write);

}  // namespace mocarc
