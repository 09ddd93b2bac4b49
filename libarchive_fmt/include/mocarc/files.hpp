// files.hpp: whole-file reads and safe writes (write a temporary file beside the target, fsync, rename).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "mocarc/error.hpp"

namespace mocarc {

// Reads the whole file. Missing or unreadable: ErrorKind::input naming the path.
Result<std::vector<std::uint8_t>> read_file_bytes(const std::string& path);

// A whole regular file mapped read-only (mmap, pages populated at once): no copy and no fresh memory. If the
// file shrinks while mapped, reading the lost pages raises SIGBUS (the CLI reports it; see ReadOptions).
class MappedFile {
 public:
  // ErrorKind::input naming the path if it is missing or unreadable; an empty, non-regular or unmappable
  // file gives an empty MappedFile (mapped() false: read it with read_file_bytes).
  static Result<MappedFile> open(const std::string& path);
  MappedFile() = default;
  MappedFile(MappedFile&& o) noexcept;
  MappedFile& operator=(MappedFile&& o) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile();
  bool mapped() const { return data_ != nullptr; }
  std::span<const std::uint8_t> bytes() const { return {data_, size_}; }

 private:
  const std::uint8_t* data_ = nullptr;
  std::size_t size_ = 0;
};

// The temporary files this process is writing, so that a signal handler can remove them. write_file_atomic_from
// registers its own while it writes; a caller that writes one otherwise (pack's archive, study's) holds a
// TemporaryFile for it. remove_temporary_files() unlinks every registered one and is async-signal-safe: the tools
// call it on SIGINT, SIGTERM and SIGHUP before they die of the signal. A path of 4096 bytes or more, or more
// than 16 at once, is not registered (it is still never left under the final name).
class TemporaryFile {
 public:
  explicit TemporaryFile(const std::string& path);
  ~TemporaryFile();
  TemporaryFile(const TemporaryFile&) = delete;
  TemporaryFile& operator=(const TemporaryFile&) = delete;

 private:
  int slot_ = -1;
};
void remove_temporary_files() noexcept;

// A unique temporary name in the directory of `final_path` (".<name>.tmp-<pid>-<n>").
std::string temporary_path_for(const std::string& final_path);

// fsyncs `tmp_path` and renames it to `final_path` (replacing it), then fsyncs the directory. With
// sync = false the rename alone: no half-written file ever has the final name, but after a crash of the
// system the file may be missing or empty (for outputs that can be made again, as gzip -d and tar x write).
// On failure removes tmp_path. ErrorKind::output naming final_path.
Status commit_temporary(const std::string& tmp_path, const std::string& final_path, bool sync = true);

// Writes bytes to final_path through a temporary file and commit_temporary().
Status write_file_atomic(const std::string& final_path, std::span<const std::uint8_t> bytes, bool sync = true);

// The same for bytes that `produce` hands, in order, to the writer it is given, piece by piece: a long output
// need not be held whole in memory (unpack's TRC, CSV and C3D). If `produce` returns an error, nothing is left
// behind and that error is returned.
using PieceWriter = std::function<void(std::string_view)>;
inline constexpr std::size_t kPieceBytes = std::size_t{1} << 20;  // the size of the pieces io's writers hand on
Status write_file_atomic_from(const std::string& final_path, const std::function<Status(const PieceWriter&)>& produce,
                              bool sync = true);

}  // namespace mocarc
