// c3d.hpp: C3D files (FORMATS.md §1): Intel, DEC and MIPS; integer and float storage.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"
#include "mocarc/recording_io.hpp"

namespace mocarc {

// Parses a C3D file's bytes. Coordinates go to rec.xyz (units from POINT:UNITS); everything else the file
// holds (header block, parameter section, residual/mask words, analog data) goes to rec.attachments verbatim,
// and events to rec.events. `name` is used in messages.
Result<Recording> parse_c3d(std::span<const std::uint8_t> bytes, const std::string& name,
                            const ReadOptions& options = {});

// A C3D file: the original's header and parameters when rec came from a C3D (its attachments), else a new
// Intel float file. Point data from rec.xyz, gaps as residual -1.
Result<std::vector<std::uint8_t>> format_c3d(const Recording& rec);
// The same bytes handed to `write` in pieces of about a mebibyte (as format_csv's text). A recording that cannot be
// written as C3D is an error before any piece.
Status format_c3d(const Recording& rec, const std::function<void(std::string_view)>& write);

// The extra error format_c3d adds to rec's coordinates, in rec.units: |POINT:SCALE|/2 when it rebuilds an
// integer-storage C3D (coordinates are re-quantised to int16 x scale), 0 otherwise (float storage or a fresh
// float file). The packer tightens its error bound by this much so that unpack -> C3D still meets the bound.
double c3d_write_rounding(const Recording& rec);

}  // namespace mocarc
