// files.hpp: whole-file reads and safe writes (write a temporary file beside the target, fsync, rename).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "mocarc/error.hpp"

namespace mocarc {

// Reads the whole file. Missing or unreadable: ErrorKind::input naming the path.
Result<std::vector<std::uint8_t>> read_file_bytes(const std::string& path);

// A unique temporary name in the directory of `final_path` (".<name>.tmp-<pid>-<n>").
std::string temporary_path_for(const std::string& final_path);

// fsyncs `tmp_path` and renames it to `final_path` (replacing it), then fsyncs the directory. With
// sync = false the rename alone: no half-written file ever has the final name, but after a crash of the
// system the file may be missing or empty (for outputs that can be made again, as gzip -d and tar x write).
// On failure removes tmp_path. ErrorKind::output naming final_path.
Status commit_temporary(const std::string& tmp_path, const std::string& final_path, bool sync = true);

// Writes bytes to final_path through a temporary file and commit_temporary().
Status write_file_atomic(const std::string& final_path, std::span<const std::uint8_t> bytes, bool sync = true);

}  // namespace mocarc
