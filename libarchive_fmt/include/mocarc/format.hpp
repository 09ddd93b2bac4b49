// format.hpp: the constants of the mocarc container format, in one place (spec/FORMAT.md).
// Values here are part of the file format: never change one without a new format version.
#pragma once

#include <cstdint>
#include <string_view>

namespace mocarc::format {

inline constexpr std::string_view kFormatName = "mocarc";
inline constexpr int kVersionMajor = 1;  // an old reader must refuse a file of a newer major version
inline constexpr int kVersionMinor = 1;  // a newer minor adds only parts an old reader may ignore
inline constexpr std::string_view kVersion = "1.1";
inline constexpr std::string_view kMinReaderVersion = "1.1";
inline constexpr std::string_view kSpecDate = "2026-12-14";

// HDF5 paths (spec/FORMAT.md §3).
inline constexpr const char* kMetadataGroup = "/metadata";
inline constexpr const char* kRecordingGroup = "/recording";
inline constexpr const char* kMarkerNames = "/recording/marker_names";
inline constexpr const char* kGaps = "/recording/gaps";
inline constexpr const char* kProperties = "/recording/properties";
inline constexpr const char* kEvents = "/recording/events";
inline constexpr const char* kWarnings = "/recording/warnings";
inline constexpr const char* kAttachments = "/attachments";
inline constexpr const char* kCodecGroup = "/codec";
inline constexpr const char* kSegmentSizes = "/codec/segment_sizes";
inline constexpr const char* kPayload = "/codec/payload";
inline constexpr const char* kMarkerTable = "/codec/markers";  // errors per axis and decoded-content sum

// Limits a reader enforces before allocating (spec/FORMAT.md §6): a file that claims more is rejected.
inline constexpr std::uint64_t kMaxMarkers = 1u << 20;
inline constexpr std::uint64_t kMaxFrames = 1ull << 32;
inline constexpr std::uint64_t kMaxSegments = 1ull << 28;
inline constexpr std::uint64_t kPayloadChunkBytes = 1u << 16;

}  // namespace mocarc::format
