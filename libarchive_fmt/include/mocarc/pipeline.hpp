// pipeline.hpp: the whole jobs, built from the stages: pack a recording into an archive with its bound
// checked after decoding, and compare a decoded recording with its original.
#pragma once

#include <string>
#include <vector>

#include "mocarc/archive.hpp"
#include "mocarc/codec.hpp"
#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"

namespace mocarc {

struct PackSettings {
  std::string scheme = std::string(kDefaultScheme);
  UserTarget target;                 // mm or the study's error rate
  std::size_t window = 1024;         // study-fft
  std::size_t overlap = 0;           // study-fft
  Selection select = Selection::frequency;
  unsigned threads = 1;
  Metadata metadata;
  std::string writer;                // "mocarc <version>"
};

// Error of a decoded recording against its original, on every present sample, per marker and axis.
struct Comparison {
  bool same_shape = true;  // same markers (names, order) and frame count
  bool same_gaps = true;
  std::string mismatch;    // what differs, if anything
  std::vector<MarkerErrors> per_marker;
  double max_abs_error_mm = 0;
  double max_error_rate = 0;
  bool within(const UserTarget& t) const;
};
Comparison compare_recordings(const Recording& original, const Recording& decoded);

struct PackResult {
  ArchiveSummary summary;  // of the archive as written
  Comparison checked;      // the decode-after-write check
  double encode_seconds = 0;
};

// Encodes `rec` under settings.target, writes the archive to `tmp_path`, re-opens and decodes it with the
// reader unpack uses and checks every present sample against `rec`. On any failure tmp_path is removed.
// The caller renames tmp_path into place (files.hpp commit_temporary).
Result<PackResult> pack_recording(const Recording& rec, const std::string& tmp_path, const PackSettings& settings);

}  // namespace mocarc
