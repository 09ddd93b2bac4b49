// archive.hpp: the mocarc HDF5 container (spec/FORMAT.md): writing an encoded recording with its metadata,
// and reading it back, whole or in part. The container never transforms signals; it stores what codec.hpp
// produces and hands segments back to the scheme that made them.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "mocarc/codec.hpp"
#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"

namespace mocarc {

using Metadata = std::vector<std::pair<std::string, std::string>>;  // key -> UTF-8 text, in given order

// The target as the user gave it: an absolute bound in mm, or the study's error rate.
struct UserTarget {
  TargetKind kind = TargetKind::max_abs_error;
  double value = 0.5;  // mm for max_abs_error; a fraction for max_error_rate
};

struct ArchiveWriteInfo {
  UserTarget target;
  Metadata metadata;         // descriptive: performer, piece, section, capture_system, rights, ...
  std::string writer;        // "mocarc <version>"
  std::string created_utc;   // ISO 8601 with offset; empty = now
};

// Per-marker errors as stored (measured by the encoder with the same decoder unpack uses).
struct MarkerErrors {
  double max_abs_error_mm[3] = {0, 0, 0};
  double error_rate[3] = {0, 0, 0};
};

struct ArchiveSummary {
  std::string format_version;  // "major.minor"
  std::string writer;
  std::string created_utc;
  std::string hdf5_version;
  Metadata metadata;

  std::vector<std::string> marker_names;
  double rate_hz = 0;
  std::string units;
  std::int64_t first_frame = 1;
  std::size_t n_frames = 0;
  std::uint64_t n_gap_samples = 0;  // marker-frames missing
  SourceInfo source;
  std::vector<std::pair<std::string, std::string>> properties;
  std::vector<Event> events;
  std::vector<std::string> attachment_names;
  std::vector<std::string> warnings;   // reader warnings stored at pack time

  EncodedLayout layout;
  UserTarget target;
  std::vector<MarkerErrors> errors;
  std::uint64_t coefficients_kept = 0;
  std::uint64_t file_bytes = 0;        // the whole archive file
  std::uint64_t payload_bytes = 0;     // coded segments only
  // Derived figures.
  std::uint64_t valid_coordinates() const { return (static_cast<std::uint64_t>(n_frames) * marker_names.size() - n_gap_samples) * 3; }
  std::uint64_t float32_bytes() const { return static_cast<std::uint64_t>(n_frames) * marker_names.size() * 3 * 4; }
};

// One check that verify ran on one stored part (spec/FORMAT.md §8).
struct IntegrityCheck {
  std::string part;     // the HDF5 path, e.g. "/recording/marker_names", or "marker LWRA"
  std::string check;    // "fixity_sha256", "payload", "raw_sha256", "decoded_sums", "bound", "structure"
  bool ok = true;
  std::string message;  // what is wrong ("digest mismatch", ...); empty when ok
};

// Writes the archive to `path` (which must not exist or will be truncated; the tools handle --force and
// temporary names). On error nothing is left at `path`.
Status write_archive(const std::string& path, const Recording& rec, const EncodedSet& encoded,
                     const ArchiveWriteInfo& info);

// What to decode: a subset of markers (by index, empty = all) and a frame range (indices into the stored
// frames, end exclusive; nullopt = to the end).
struct DecodeSelection {
  std::vector<std::size_t> markers;
  std::size_t frame_begin = 0;
  std::optional<std::size_t> frame_end;
};

// The root format_version attribute of an HDF5 file, if it has a readable one (to tell a refused newer version
// from a damaged file). Never fails loudly: nullopt for anything else.
std::optional<std::string> peek_format_version(const std::string& path);

class ArchiveReader {
 public:
  // Opens and validates the structure (format name, version, shapes, required attributes).
  // A newer major version, a missing part or a wrong type is ErrorKind::input with a message naming the file.
  static Result<ArchiveReader> open(const std::string& path);
  ArchiveReader(ArchiveReader&&) noexcept;
  ArchiveReader& operator=(ArchiveReader&&) noexcept;
  ~ArchiveReader();

  const ArchiveSummary& summary() const;
  // Decodes the selection into a Recording (metadata, gaps, attachments included for a whole decode).
  Result<Recording> decode(const DecodeSelection& selection = {}) const;
  // Reads every stored part, checking HDF5 checksums and the stored digests; ErrorKind::verification names
  // the damaged parts ("<file>: /recording/marker_names: digest mismatch; ...").
  Status check_integrity() const;
  // The same checks, one entry per check, every part checked even after a failure.
  std::vector<IntegrityCheck> check_all() const;
  // Checks of a decoded recording against the decoded-content sums stored at pack time (spec §8.2);
  // `decoded` must be a whole decode of this archive.
  std::vector<IntegrityCheck> check_decoded(const Recording& decoded) const;
  // Only the per-object fixity digests, on a file that open() may have refused: names the damaged parts of
  // an archive whose structure cannot be trusted. Never throws, never crashes on a damaged file.
  static std::vector<IntegrityCheck> check_file_digests(const std::string& path);

 private:
  struct Impl;
  explicit ArchiveReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace mocarc
