// fixity.hpp (private): the per-object fixity digests of spec/FORMAT.md §8 and the decoded-content sums.
// The writer and verify both use object_digest(): the writer's last pass reads every object back and stores
// the digest it computes, so the two cannot disagree about the canonical serialisation.
#pragma once

#include <hdf5.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "mocarc/archive.hpp"
#include "mocarc/error.hpp"

namespace mocarc::fixity {

// The root attribute holding the digest of every object (spec §8.1): uint8 [objects, 32].
inline constexpr const char* kAttr = "fixity_sha256";
inline constexpr std::size_t kDigestBytes = 32;
inline constexpr std::size_t kMaxTableRows = 1024;  // 32 KiB: an attribute stays below HDF5's 64 KiB message limit
using Digest = std::array<std::uint8_t, kDigestBytes>;
inline constexpr const char* kDecodedSums = "/codec/markers";  // its column decoded_sum
// Relative tolerance of the decoded-content sums (spec §8.2).
inline constexpr double kSumTolerance = 1e-9;
// Limits that keep a damaged file from exhausting memory or time during the walk.
inline constexpr std::size_t kMaxObjects = 100000;
inline constexpr int kMaxDepth = 32;

// One object found by walking the file from "/".
struct ObjectEntry {
  std::string path;
  bool is_group = false;
};

// All groups and datasets reachable from "/" through hard links, sorted by path (bytewise; "/" first).
// A soft or external link, a named datatype, a cycle or a too-deep tree is an error naming the path.
Result<std::vector<ObjectEntry>> walk(hid_t file);

// SHA-256 of the canonical serialisation of one object (spec §8.1). `file_bytes` bounds
// the data a dataset may claim (a lying dataspace cannot make the reader allocate or loop without end).
Result<Digest> object_digest(hid_t file, const ObjectEntry& obj, std::uint64_t file_bytes);

// The last pass of the writer: walks the finished file and writes the table of every object's digest, in walk
// order, as the root attribute fixity_sha256.
Status write_digests(hid_t file, std::uint64_t file_bytes);

// Checks every object's digest against the table; one IntegrityCheck per object (one for "/" when the walk,
// the table or the object count fails).
std::vector<IntegrityCheck> check_digests(hid_t file, std::uint64_t file_bytes);

// The weight of sample k = 3 f + axis (f the stored frame index) in the decoded-content sums (spec §8.2):
// 1 + ((k * 40503) mod 65536) / 65536, in [1, 2), exact in float64 (mocarc::decoded_sum_weight, codec.hpp,
// which the encoder uses for EncodedSet::decoded_channel_sums).
double sum_weight(std::uint64_t k);
// Per-marker weighted sum of the decoded values: over present frames f in order, axes 0..2, w(3 f + a) * x, float64.
// decoded[c * n_frames + f]; valid[f * n_markers + m].
std::vector<double> decoded_sums(const std::vector<double>& decoded, std::size_t n_frames, std::size_t n_channels,
                                 const std::vector<std::uint8_t>& valid);
// Whether a recomputed weighted sum agrees with the stored one (spec §8.2): |sum - stored| <= 1e-9 * weighted_abs,
// weighted_abs being the verifier's sum of w(f) * |x| over the same samples; any non-finite value fails.
bool sums_agree(double stored_sum, double sum, double weighted_abs);

}  // namespace mocarc::fixity
