// recording_io.hpp: reading and writing recordings in the formats mocarc knows (TRC, CSV, C3D).
// Format-specific entry points live in trc.hpp, csv.hpp and c3d.hpp; this header dispatches on the name.
#pragma once

#include <string>

#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"

namespace mocarc {

enum class FileFormat { unknown, trc, csv, c3d };

struct ReadOptions {
  // An exact (0,0,0) sample is a gap (as OpenSim and BTK treat it). False keeps it as data.
  bool zero_is_gap = true;
  // Read the file through a read-only memory map (MappedFile) instead of copying it into memory: for a 3.3 MB
  // C3D 1.5-1.7 ms instead of 2.4-11 ms on this project's VM. If the file shrinks while it is read the process
  // gets SIGBUS, so only a caller that handles it should set this (mocarc pack does: exit 3 naming the file).
  bool map_file = false;
};

// Format from the file's extension (case-insensitive): .trc, .csv, .c3d.
FileFormat format_from_extension(const std::string& path);

// Reads any supported file; the format comes from its content where it can (C3D magic), else the extension.
// Fills source.file_name, source.sha256 and source.size_bytes. Errors are ErrorKind::input and name the file.
Result<Recording> read_recording(const std::string& path, const ReadOptions& options = {});

// Writes `rec` to `path` in the format its extension names. Does not check for existing files
// (the tools do that) and writes through a temporary file renamed into place, flushed to disk first if `sync`
// (commit_temporary).
Status write_recording(const Recording& rec, const std::string& path, bool sync = true);

}  // namespace mocarc
