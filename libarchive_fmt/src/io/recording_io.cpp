#include "mocarc/recording_io.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <future>

#include "mocarc/c3d.hpp"
#include "mocarc/csv.hpp"
#include "mocarc/files.hpp"
#include "mocarc/sha256.hpp"
#include "mocarc/timing.hpp"
#include "mocarc/trc.hpp"

namespace mocarc {

FileFormat format_from_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".trc") return FileFormat::trc;
  if (ext == ".csv") return FileFormat::csv;
  if (ext == ".c3d") return FileFormat::c3d;
  return FileFormat::unknown;
}

// C3D: byte 2 is 0x50 after any leading zero bytes (FORMATS.md §1.1).
static bool looks_like_c3d(std::span<const std::uint8_t> b) {
  std::size_t i = 0;
  while (i < b.size() && i < 4096 && b[i] == 0) ++i;
  return i + 1 < b.size() && b[i + 1] == 0x50 && b[i] >= 1;
}

Result<Recording> read_recording(const std::string& path, const ReadOptions& options) {
  timing::Scope t_bytes("read: file bytes");
  MappedFile mapped;
  std::vector<std::uint8_t> copy;
  if (options.map_file) {
    auto m = MappedFile::open(path);
    if (!m) return m.error();
    mapped = std::move(*m);
  }
  if (!mapped.mapped()) {
    auto b = read_file_bytes(path);
    if (!b) return b.error();
    copy = std::move(*b);
  }
  const std::span<const std::uint8_t> bytes = mapped.mapped() ? mapped.bytes() : std::span<const std::uint8_t>(copy);
  t_bytes.stop();
  if (bytes.empty()) return input_error(path + ": the file is empty");
  FileFormat fmt = format_from_extension(path);
  if (looks_like_c3d(bytes) && fmt != FileFormat::trc && fmt != FileFormat::csv) fmt = FileFormat::c3d;
  if (fmt == FileFormat::unknown) return input_error(path + ": unknown file type (expected a .trc, .csv or .c3d file)");
  Result<Recording> rec = input_error("");
  // The source's SHA-256 on another core while the bytes are parsed (2-3 ms for a 3.3 MB C3D either way).
  auto digest = std::async(std::launch::async, [bytes] { return sha256_hex(bytes); });
  timing::Scope t_parse("read: parse");
  const std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  switch (fmt) {
    case FileFormat::trc: rec = parse_trc(text, path, options); break;
    case FileFormat::csv: rec = parse_csv(text, path, options); break;
    case FileFormat::c3d: rec = parse_c3d(bytes, path, options); break;
    case FileFormat::unknown: break;  // rejected above
  }
  if (!rec) return rec;
  t_parse.stop();
  timing::Scope t_sha("read: sha256 (wait)");
  rec->source.file_name = std::filesystem::path(path).filename().string();
  rec->source.sha256 = digest.get();
  rec->source.size_bytes = bytes.size();
  t_sha.stop();
  timing::Scope t_check("read: consistency");
  std::string why;
  if (!recording_is_consistent(*rec, &why)) return input_error(path + ": " + why);
  return rec;
}

Status write_recording(const Recording& rec, const std::string& path, bool sync) {
  switch (format_from_extension(path)) {
    // Every format goes to the file a piece at a time: the whole text of a long take is several times the size of
    // its coordinates (a 101020-frame, 41-marker CSV: 235 MB; written whole, unpack peaked at 502 MB), and its
    // C3D is 66 MB.
    case FileFormat::trc:
      return write_file_atomic_from(path, [&](const PieceWriter& write) {
        format_trc(rec, write);
        return Status{};
      }, sync);
    case FileFormat::csv:
      return write_file_atomic_from(path, [&](const PieceWriter& write) {
        format_csv(rec, write);
        return Status{};
      }, sync);
    case FileFormat::c3d:
      return write_file_atomic_from(path, [&](const PieceWriter& write) { return format_c3d(rec, write); }, sync);
    case FileFormat::unknown: break;
  }
  return usage_error(path + ": unknown output type (use a .trc, .csv or .c3d name)");
}

}  // namespace mocarc
