// recording.hpp: a motion-capture recording in memory, whatever file it came from.
// Every reader (TRC, CSV, C3D) produces one; every writer and the archive consume one.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace mocarc {

// An event marked in the recording (C3D header events or EVENT group).
struct Event {
  std::string label;
  std::string context;      // e.g. "Left", "Right", "General"; empty if none
  double time_s = 0.0;      // seconds; the convention is the source format's (see the source C3D)
  std::string source;       // "header" or "EVENT"
};

// Bytes a format carries that mocarc keeps verbatim (e.g. the C3D parameter section).
// The archive stores each one losslessly under its name; the writer of that format reads them back.
struct Attachment {
  std::string name;         // stable key, e.g. "c3d.parameters" (spec/FORMAT.md lists the known ones)
  std::string description;  // one line, stored beside the bytes
  std::vector<std::uint8_t> bytes;
};

// Where the recording came from.
struct SourceInfo {
  std::string file_name;    // base name of the input file
  std::string format;       // "trc", "csv-nexus", "csv-plain", "c3d"
  std::string sha256;       // hex SHA-256 of the input file's bytes
  std::uint64_t size_bytes = 0;
};

struct Recording {
  std::vector<std::string> marker_names;  // in file order; may repeat; never empty strings after reading
  double rate_hz = 0.0;
  std::string units = "mm";               // units of xyz as in the source: "mm", "cm" or "m"
  std::int64_t first_frame = 1;           // absolute number of the first stored frame
  std::size_t n_frames = 0;

  // Coordinates, frame-major: xyz[(f * n_markers + m) * 3 + axis]. A gap holds NaN.
  std::vector<double> xyz;
  // valid[f * n_markers + m] is 1 where the sample is present, 0 for a gap. This, not NaN, is the truth.
  std::vector<std::uint8_t> valid;

  std::vector<Event> events;
  // Format-specific header fields kept as text (e.g. TRC's CameraRate, OrigDataStartFrame), in order.
  std::vector<std::pair<std::string, std::string>> properties;
  std::vector<Attachment> attachments;
  // Messages about oddities found while reading (e.g. header and parameters disagree). Reported by inspect.
  std::vector<std::string> warnings;
  SourceInfo source;

  std::size_t n_markers() const { return marker_names.size(); }
  std::size_t n_channels() const { return marker_names.size() * 3; }
  double& at(std::size_t f, std::size_t m, int axis) { return xyz[(f * n_markers() + m) * 3 + axis]; }
  double at(std::size_t f, std::size_t m, int axis) const { return xyz[(f * n_markers() + m) * 3 + axis]; }
  bool is_valid(std::size_t f, std::size_t m) const { return valid[f * n_markers() + m] != 0; }

  // Sizes xyz and valid for n_frames x n_markers, all gaps.
  void resize(std::size_t frames, std::size_t markers);
  const Attachment* find_attachment(const std::string& name) const;
  const std::string* find_property(const std::string& key) const;
};

// Millimetres per unit of `units` ("mm" 1, "cm" 10, "m" 1000); 0 if unknown.
double millimetres_per_unit(const std::string& units);

// Checks shapes and values (sizes agree, rate > 0, finite coordinates where valid); the message names `what`.
bool recording_is_consistent(const Recording& rec, std::string* why);

}  // namespace mocarc
