// Writing the container (spec/FORMAT.md §3). The layout keeps the number of HDF5 objects small: a short
// recording's archive is dominated by its coefficients, not by HDF5 structure (spec §3.1).
#include <zstd.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>
#include <filesystem>
#include <set>
#include <string_view>
#include <thread>

#include <fcntl.h>
#include <unistd.h>
#include <cerrno>

#include "container/fixity.hpp"
#include "container/h5.hpp"
#include "container/layout.hpp"
#include "mocarc/archive.hpp"
#include "mocarc/format.hpp"
#include "mocarc/sha256.hpp"
#include "mocarc/timing.hpp"

// Exported by every HDF5 library since 1.8.7 (H5private.h): the checksum of its metadata blocks.
extern "C" std::uint32_t H5_checksum_metadata(const void* data, std::size_t len, std::uint32_t initval);

namespace mocarc {

namespace {

std::string now_utc_iso8601() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

// Whether a group's attribute order is kept: only where the order means something (metadata and source
// properties, spec §3.3, §3.5); tracking costs 2 bytes per attribute and a header message.
enum class Order { kept, free };

// What a scalar attribute of this name and value size costs in an object header, about (spec §3.1).
std::size_t attr_bytes(std::string_view name, std::size_t value_bytes) { return name.size() + value_bytes + 32; }

// Sizes a group's first object header for its links and for `attrs` bytes of attributes: what does not fit
// goes to continuation blocks, each about 30 bytes of overhead (the root had five of them). HDF5 sizes the
// header from the expected link count, so the attribute bytes are expressed as links of 16-byte names (27
// bytes each); links stay compact (no dense-storage heap) however many are expected.
void size_group_header(hid_t gcpl, std::size_t n_links, std::size_t attrs) {
  H5Pset_link_phase_change(gcpl, 60000, 50000);
  H5Pset_est_link_info(gcpl, static_cast<unsigned>(std::min<std::size_t>(n_links + (attrs + 39) / 40, 50000)), 16);
}

h5::Handle group_creation_plist(unsigned n_links, Order order, std::size_t attrs) {
  // Tracked but not indexed, and compact up to 256 attributes: they stay in the object header instead of
  // a dense-storage B-tree and heap (about 4 KiB saved per group).
  h5::Handle p = h5::object_create_plist(H5P_GROUP_CREATE);
  if (order == Order::kept) H5Pset_attr_creation_order(p.get(), H5P_CRT_ORDER_TRACKED);
  H5Pset_attr_phase_change(p.get(), 256, 200);
  // The object header is sized for the links and attributes the group will hold (HDF5's default guesses 4
  // links and no attributes), so that it needs neither unused space nor continuation blocks (spec §3.1).
  size_group_header(p.get(), n_links, attrs);
  return p;
}

Result<h5::Handle> make_group(hid_t file, const char* path, unsigned n_links, Order order, std::size_t attrs) {
  h5::Handle gcpl = group_creation_plist(n_links, order, attrs);
  h5::Handle g(H5Gcreate2(file, path, H5P_DEFAULT, gcpl.get(), H5P_DEFAULT));
  if (!g.valid()) return output_error(std::string("cannot create group ") + path + ": " + h5::error_stack_text());
  return g;
}

Status write_params(hid_t group, const Params& params) {
  for (const auto& [key, value] : params) {
    if (key.empty() || key == "fixity_sha256") return output_error("scheme parameter '" + key + "' cannot be stored");
    Status st;
    if (const auto* i = std::get_if<std::int64_t>(&value)) st = h5::write_int_attr(group, key.c_str(), *i);
    else if (const auto* d = std::get_if<double>(&value)) st = h5::write_double_attr(group, key.c_str(), *d);
    else st = h5::write_string_attr(group, key.c_str(), std::get<std::string>(value));
    if (!st) return st;
  }
  return {};
}

Status write_payload(hid_t codec, const std::vector<std::uint8_t>& payload) {
  // Always chunked with Fletcher32 (spec §3.6), however small: HDF5 then checks every byte it reads.
  const hsize_t n = payload.size();
  h5::Handle space(H5Screate_simple(1, &n, nullptr));
  h5::Handle dcpl = h5::object_create_plist(H5P_DATASET_CREATE);
  // Chunks of at most kPayloadChunkBytes, all nearly the same size, so the last one is not mostly empty.
  const hsize_t n_chunks = std::max<hsize_t>(1, (n + format::kPayloadChunkBytes - 1) / format::kPayloadChunkBytes);
  const hsize_t chunk = std::max<hsize_t>(1, (n + n_chunks - 1) / n_chunks);
  H5Pset_chunk(dcpl.get(), 1, &chunk);
  H5Pset_fletcher32(dcpl.get());
  h5::Handle d(H5Dcreate2(codec, "payload", H5T_NATIVE_UINT8, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  if (!d.valid() || (n > 0 && H5Dwrite(d.get(), H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, h5::transfer_plist(), payload.data()) < 0))
    return output_error("cannot write the coefficient payload: " + h5::error_stack_text());
  return {};
}

// /codec/markers (spec §3.6): per marker, the measured errors per axis as float32 rounded up (seven significant
// digits, never below the measured figure) and the decoded-content sum (§8.2). One table, not three datasets:
// each dataset costs about 130 bytes of headers.
Status write_marker_table(hid_t codec, const EncodedSet& enc, const std::vector<double>& sums, double mm_per_unit) {
  struct Row {
    float max_abs_error_mm[3];
    float error_rate[3];
    double decoded_sum;
  };
  static_assert(sizeof(Row) == 32);
  const std::size_t nm = sums.size();
  std::vector<Row> rows(nm);
  for (std::size_t m = 0; m < nm; ++m) {
    for (std::size_t a = 0; a < 3; ++a) {
      rows[m].max_abs_error_mm[a] = static_cast<float>(layout::round_up_float32(enc.max_abs_error[3 * m + a] * mm_per_unit));
      rows[m].error_rate[a] = static_cast<float>(layout::round_up_float32(enc.error_rate[3 * m + a]));
    }
    rows[m].decoded_sum = sums[m];
  }
  const hsize_t three = 3;
  h5::Handle f3(H5Tarray_create2(H5T_IEEE_F32LE, 1, &three));
  h5::Handle ft(H5Tcreate(H5T_COMPOUND, sizeof(Row)));
  H5Tinsert(ft.get(), "max_abs_error_mm", offsetof(Row, max_abs_error_mm), f3.get());
  H5Tinsert(ft.get(), "error_rate", offsetof(Row, error_rate), f3.get());
  H5Tinsert(ft.get(), "decoded_sum", offsetof(Row, decoded_sum), H5T_IEEE_F64LE);
  h5::Handle m3(H5Tarray_create2(H5T_NATIVE_FLOAT, 1, &three));
  h5::Handle mt(H5Tcreate(H5T_COMPOUND, sizeof(Row)));
  H5Tinsert(mt.get(), "max_abs_error_mm", offsetof(Row, max_abs_error_mm), m3.get());
  H5Tinsert(mt.get(), "error_rate", offsetof(Row, error_rate), m3.get());
  H5Tinsert(mt.get(), "decoded_sum", offsetof(Row, decoded_sum), H5T_NATIVE_DOUBLE);
  const hsize_t n = nm;
  h5::Handle space(H5Screate_simple(1, &n, nullptr));
  h5::Handle dcpl = h5::object_create_plist(H5P_DATASET_CREATE);
  if (n > 0 && n * sizeof(Row) < 32768) H5Pset_layout(dcpl.get(), H5D_COMPACT);
  h5::Handle d(H5Dcreate2(codec, "markers", ft.get(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  if (!d.valid() || (n > 0 && H5Dwrite(d.get(), mt.get(), H5S_ALL, H5S_ALL, h5::transfer_plist(), rows.data()) < 0))
    return output_error("cannot write /codec/markers: " + h5::error_stack_text());
  return {};
}

Status write_events(hid_t rec_group, const std::vector<Event>& events) {
  if (events.empty()) return {};
  // Compound rows of fixed-length UTF-8 strings (spec §3.3), each as wide as its longest value.
  std::size_t wl = 0, wc = 0, ws = 0;
  for (const auto& e : events) {
    wl = std::max(wl, e.label.size());
    wc = std::max(wc, e.context.size());
    ws = std::max(ws, e.source.size());
  }
  const std::size_t ol = 0, oc = ol + wl + 1, os = oc + wc + 1, ot = os + ws + 1, row = ot + sizeof(double);
  h5::Handle tl = h5::fixed_utf8_type(wl), tc = h5::fixed_utf8_type(wc), ts = h5::fixed_utf8_type(ws);
  h5::Handle t(H5Tcreate(H5T_COMPOUND, row));
  H5Tinsert(t.get(), "label", ol, tl.get());
  H5Tinsert(t.get(), "context", oc, tc.get());
  H5Tinsert(t.get(), "source", os, ts.get());
  H5Tinsert(t.get(), "time_s", ot, H5T_NATIVE_DOUBLE);
  std::vector<char> buf(row * events.size(), '\0');
  for (std::size_t i = 0; i < events.size(); ++i) {
    char* r = buf.data() + i * row;
    std::memcpy(r + ol, events[i].label.data(), events[i].label.size());
    std::memcpy(r + oc, events[i].context.data(), events[i].context.size());
    std::memcpy(r + os, events[i].source.data(), events[i].source.size());
    std::memcpy(r + ot, &events[i].time_s, sizeof(double));
  }
  const hsize_t n = events.size();
  h5::Handle space(H5Screate_simple(1, &n, nullptr));
  h5::Handle dcpl = h5::object_create_plist(H5P_DATASET_CREATE);
  if (buf.size() < 32768) H5Pset_layout(dcpl.get(), H5D_COMPACT);
  h5::Handle d(H5Dcreate2(rec_group, "events", t.get(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  if (!d.valid() || H5Dwrite(d.get(), t.get(), H5S_ALL, H5S_ALL, h5::transfer_plist(), buf.data()) < 0)
    return output_error("cannot write the events: " + h5::error_stack_text());
  return {};
}

// The attachments as stored (spec §3.4): one zstd frame of all their bytes, in the source's order, each
// attachment as is or through the lane-delta transform (w, L): w = 0 for "as is".
struct StoredAttachments {
  std::vector<std::uint8_t> z;
  std::vector<std::uint32_t> lanes;  // [A, 2]: (w, L) per attachment
};

// One zstd context for all of an archive's attachment frames (the lane-delta trials and the stored frame), so
// that its tables are allocated once, with hash and chain tables of at most 2^17 and 2^16 entries. At level 8
// the defaults for inputs above 256 KiB are 2^20 and 2^19: a 6.8 MB context instead of 1.3 MB, which a pack
// pays for in fresh pages (~1 ms per MB on this project's VM). Level 8 frames of the attachments, default
// tables -> capped: choreonet/14.c3d (0.8 MB of all-zero fourth words) 618 -> 618 bytes, 03_rolling.c3d
// 123159 -> 123149, 85_12.c3d 1036 -> 1036; "pack: write archive" RSS growth of choreonet/14 9.2 -> 2.9 MB.
class AttachmentCompressor {
 public:
  AttachmentCompressor() : cctx_(ZSTD_createCCtx(), ZSTD_freeCCtx) {}
  // The zstd frame of b at the level, or an error text.
  Result<std::vector<std::uint8_t>> compress(const std::vector<std::uint8_t>& b, int level) {
    ZSTD_CCtx* c = cctx_.get();
    if (!c) return output_error("zstd: out of memory");
    ZSTD_CCtx_reset(c, ZSTD_reset_session_and_parameters);
    std::vector<std::uint8_t> z(ZSTD_compressBound(b.size()));
    std::size_t n = ZSTD_CCtx_setParameter(c, ZSTD_c_compressionLevel, level);
    // (zstd shrinks both for small inputs, below these caps, as it does without them)
    if (!ZSTD_isError(n)) n = ZSTD_CCtx_setParameter(c, ZSTD_c_hashLog, kHashLog);
    if (!ZSTD_isError(n)) n = ZSTD_CCtx_setParameter(c, ZSTD_c_chainLog, kChainLog);
    if (!ZSTD_isError(n)) n = ZSTD_compress2(c, z.data(), z.size(), b.data(), b.size());
    if (ZSTD_isError(n)) return output_error(std::string("zstd failed on the attachments: ") + ZSTD_getErrorName(n));
    z.resize(n);
    return z;
  }
  std::size_t size(const std::vector<std::uint8_t>& b, int level) {
    auto z = compress(b, level);
    return z ? z->size() : SIZE_MAX;
  }

 private:
  static constexpr int kHashLog = 17, kChainLog = 16;  // level 3's own for large inputs
  std::unique_ptr<ZSTD_CCtx, std::size_t (*)(ZSTD_CCtx*)> cctx_;
};

// The lane-delta transform of spec §3.4: words of w bytes (little-endian) in rows of L lanes; each word minus
// the one a row above it (mod 2^(8w)), then stored byte plane by byte plane, lane by lane, row by row.
std::vector<std::uint8_t> lane_delta(const std::vector<std::uint8_t>& in, std::size_t w, std::size_t lanes) {
  const std::size_t rows = in.size() / (w * lanes);
  std::vector<std::uint8_t> out(in.size());
  for (std::size_t l = 0; l < lanes; ++l) {
    std::uint64_t prev = 0;
    for (std::size_t r = 0; r < rows; ++r) {
      const std::uint8_t* p = in.data() + (r * lanes + l) * w;
      std::uint64_t v = 0;
      for (std::size_t b = 0; b < w; ++b) v |= static_cast<std::uint64_t>(p[b]) << (8 * b);
      const std::uint64_t d = v - prev;
      prev = v;
      for (std::size_t b = 0; b < w; ++b) out[(b * lanes + l) * rows + r] = static_cast<std::uint8_t>(d >> (8 * b));
    }
  }
  return out;
}

// The (w, L) worth trying for an attachment: C3D analog samples (lanes = analog channels) and 4th words
// (lanes = points), whose columns change slowly; none for anything else or anything small.
std::pair<std::size_t, std::size_t> lane_candidate(const Attachment& a, const Recording& rec) {
  auto prop = [&](const char* k) -> std::string {
    for (const auto& [key, v] : rec.properties)
      if (key == k) return v;
    return "";
  };
  if (a.bytes.size() < 65536) return {0, 0};
  const std::string storage = prop("c3d.storage");
  const std::size_t w = storage == "float" ? 4 : storage == "integer" ? 2 : 0;
  std::size_t lanes = 0;
  try {
    if (a.name == "c3d.analog") lanes = std::stoul(prop("c3d.analog_used"));
    if (a.name == "c3d.point_word4") lanes = std::stoul(prop("c3d.points"));
  } catch (...) {
    lanes = 0;
  }
  if (!w || !lanes || lanes > 65535 || a.bytes.size() % (w * lanes) != 0) return {0, 0};
  return {w, lanes};
}

Result<StoredAttachments> compress_attachments(const Recording& rec) {
  const std::vector<Attachment>& attachments = rec.attachments;
  StoredAttachments out;
  if (attachments.empty()) return out;
  std::vector<std::uint8_t> all;
  std::set<std::string> names;
  AttachmentCompressor zstd;
  for (const Attachment& a : attachments) {
    if (a.name.empty() || !names.insert(a.name).second)
      return output_error("attachment name '" + a.name + "' is empty or repeated");
    auto [w, lanes] = lane_candidate(a, rec);
    if (w) {
      // Kept only where it pays (judged at a fast zstd level: the final frame is level 19 or 8, below).
      std::vector<std::uint8_t> t = lane_delta(a.bytes, w, lanes);
      if (zstd.size(t, 3) < zstd.size(a.bytes, 3)) {
        all.insert(all.end(), t.begin(), t.end());
        out.lanes.insert(out.lanes.end(), {static_cast<std::uint32_t>(w), static_cast<std::uint32_t>(lanes)});
        continue;
      }
    }
    all.insert(all.end(), a.bytes.begin(), a.bytes.end());
    out.lanes.insert(out.lanes.end(), {0u, 0u});
  }
  // zstd level 19 costs ~0.4 ms per KB: fine for the few KB of a header and parameters, 0.5 s for the 1.2 MB
  // of attachments of mocaprecovery/03_rolling.c3d (68 points, 175 Hz). Above 256 KiB level 8: 13 ms and 7 %
  // larger there (103380 vs 96489 bytes; Vicon.c3d 1.9 MB: 540585 vs 526840 bytes, 16 vs 353 ms). From 32 to
  // 256 KiB level 15 (analog channels of short trials), "write archive" (MOCARC_TIMINGS) and archive bytes:
  // c3dorg/gait-raw.c3d 155 KB raw, 68-77 -> 29-34 ms, 30503 -> 31032 B; Walk1.c3d 210 KB, 44-48 -> 27-29 ms,
  // 69088 -> 69712 B; Dance1.c3d 102 KB, 7.5-9 -> 5.5 ms, 38392 -> 38426 B.
  const int level = all.size() <= (32u << 10) ? 19 : all.size() <= (256u << 10) ? 15 : 8;
  auto z = zstd.compress(all, level);
  if (!z) return z.error();
  out.z = std::move(*z);
  return out;
}

Status write_attachments(hid_t file, const std::vector<Attachment>& attachments, const StoredAttachments& stored) {
  if (attachments.empty()) return {};
  std::vector<std::string> names;
  std::string descriptions;
  std::vector<std::uint64_t> sizes;
  std::vector<std::uint8_t> digests;
  std::size_t table_bytes = 0;
  for (const Attachment& a : attachments) {
    names.push_back(a.name);
    if (a.description.find('\n') != std::string::npos)
      return output_error("the description of attachment " + a.name + " is not one line");
    descriptions += (names.size() > 1 ? "\n" : "") + a.description;
    sizes.push_back(a.bytes.size());
    const std::string hex = sha256_hex(a.bytes);  // 64 lowercase hex digits -> 32 bytes
    for (std::size_t i = 0; i + 1 < hex.size(); i += 2)
      digests.push_back(static_cast<std::uint8_t>(std::stoi(hex.substr(i, 2), nullptr, 16)));
    table_bytes += a.name.size() + a.description.size() + 42;
  }
  // Attributes live in the object header, whose messages HDF5 limits to 64 KiB.
  if (table_bytes > 16384) return output_error("too many attachments, or descriptions too long, to be stored");
  MOCARC_TRY(h5::write_numeric_dataset(file, format::kAttachments, H5T_NATIVE_UINT8, {stored.z.size()}, stored.z.data(), 1));
  h5::Handle d(H5Dopen2(file, format::kAttachments, H5P_DEFAULT));
  const hsize_t n = attachments.size();
  MOCARC_TRY(h5::write_string_array_attr(d.get(), "names", names));
  // One text, the descriptions joined by line feeds: an array of fixed-length texts would pad every one to the
  // longest (spec §3.4).
  MOCARC_TRY(h5::write_string_attr(d.get(), "descriptions", descriptions));
  const bool small = std::all_of(sizes.begin(), sizes.end(), [](std::uint64_t x) { return x <= 0xffffffffu; });
  MOCARC_TRY(h5::write_uint_array_attr(d.get(), "raw_sizes", small ? H5T_STD_U32LE : H5T_STD_U64LE, {n},
                                       H5T_NATIVE_UINT64, sizes.data()));
  MOCARC_TRY(h5::write_uint_array_attr(d.get(), "raw_sha256", H5T_STD_U8LE, {n, 32}, H5T_NATIVE_UINT8, digests.data()));
  // Only when some attachment is transformed (spec §3.4); its absence means every one is stored as is.
  if (std::any_of(stored.lanes.begin(), stored.lanes.end(), [](std::uint32_t x) { return x != 0; }))
    MOCARC_TRY(h5::write_uint_array_attr(d.get(), "lane_delta", H5T_STD_U16LE, {n, 2}, H5T_NATIVE_UINT32, stored.lanes.data()));
  return {};
}

Status write_all(hid_t file, const Recording& rec, const EncodedSet& enc, const ArchiveWriteInfo& info,
                 const StoredAttachments& attachments) {
  const EncodedLayout& L = enc.layout;
  const double mm_per_unit = millimetres_per_unit(rec.units);
  // Root: what this file is (spec §3.2).
  {
    h5::Handle root(H5Gopen2(file, "/", H5P_DEFAULT));
    unsigned maj = 0, min = 0, rel = 0;
    H5get_libversion(&maj, &min, &rel);
    MOCARC_TRY(h5::write_string_attr(root.get(), "format_name", std::string(format::kFormatName)));
    MOCARC_TRY(h5::write_string_attr(root.get(), "format_version", std::string(format::kVersion)));
    MOCARC_TRY(h5::write_string_attr(root.get(), "min_reader_version", std::string(format::kMinReaderVersion)));
    MOCARC_TRY(h5::write_string_attr(root.get(), "writer", info.writer));
    MOCARC_TRY(h5::write_string_attr(root.get(), "created", info.created_utc.empty() ? now_utc_iso8601() : info.created_utc));
    MOCARC_TRY(h5::write_string_attr(root.get(), "hdf5_version",
                                     std::to_string(maj) + "." + std::to_string(min) + "." + std::to_string(rel)));
  }
  // Descriptive metadata, in the order given; no group when there is none (spec §3.5).
  if (!info.metadata.empty()) {
    auto g = make_group(file, format::kMetadataGroup, 0, Order::kept, 0);  // as /recording/properties
    if (!g) return g.error();
    for (const auto& [k, v] : info.metadata) {
      if (k.empty() || k.find('/') != std::string::npos) return usage_error("metadata key '" + k + "' is not allowed");
      MOCARC_TRY(h5::write_string_attr(g->get(), k.c_str(), v));
    }
  }
  // The recording: everything but the coordinates, exactly.
  {
    auto g = make_group(file, format::kRecordingGroup,
                        1 + !layout::gap_intervals(rec).empty() + !rec.properties.empty() +
                            !rec.events.empty() + !rec.warnings.empty(),
                        Order::free,
                        5 * attr_bytes("source_size_bytes", 20) + attr_bytes("units", rec.units.size()) +
                            attr_bytes("source_file_name", rec.source.file_name.size()) +
                            attr_bytes("source_format", rec.source.format.size()) +
                            attr_bytes("source_sha256", rec.source.sha256.size()));
    if (!g) return g.error();
    const hid_t r = g->get();
    MOCARC_TRY(h5::write_double_attr(r, "rate_hz", rec.rate_hz));
    MOCARC_TRY(h5::write_string_attr(r, "units", rec.units));
    MOCARC_TRY(h5::write_int_attr(r, "first_frame", rec.first_frame));
    MOCARC_TRY(h5::write_uint_attr(r, "n_frames", rec.n_frames));
    MOCARC_TRY(h5::write_uint_attr(r, "n_markers", rec.n_markers()));
    MOCARC_TRY(h5::write_string_attr(r, "source_file_name", rec.source.file_name));
    MOCARC_TRY(h5::write_string_attr(r, "source_format", rec.source.format));
    MOCARC_TRY(h5::write_string_attr(r, "source_sha256", rec.source.sha256));
    MOCARC_TRY(h5::write_uint_attr(r, "source_size_bytes", rec.source.size_bytes));
    MOCARC_TRY(h5::write_string_dataset(r, "marker_names", rec.marker_names));
    // No gaps dataset when nothing is missing (spec §3.3).
    const std::vector<std::uint32_t> gaps = layout::gap_intervals(rec);
    if (!gaps.empty())
      MOCARC_TRY(h5::write_numeric_dataset(r, "gaps", H5T_NATIVE_UINT32, {gaps.size() / 3, 3}, gaps.data(), 4));
    if (!rec.properties.empty()) {
      // One text attribute per property, in order: each only as long as its value (spec §3.3).
      // No reservation: a group of many attributes grows with few continuation blocks anyway (measured).
      auto pg = make_group(file, format::kProperties, 0, Order::kept, 0);
      if (!pg) return pg.error();
      for (const auto& [k, v] : rec.properties) {
        if (k.empty() || H5Aexists(pg->get(), k.c_str()) > 0)
          return output_error("property '" + k + "' is empty or repeated");
        MOCARC_TRY(h5::write_string_attr(pg->get(), k.c_str(), v));
      }
    }
    MOCARC_TRY(write_events(r, rec.events));
    if (!rec.warnings.empty()) MOCARC_TRY(h5::write_string_dataset(r, "warnings", rec.warnings));
  }
  MOCARC_TRY(write_attachments(file, rec.attachments, attachments));
  // The coded coordinates.
  {
    auto g = make_group(file, format::kCodecGroup, 3, Order::free,
                        attr_bytes("scheme", L.scheme.size()) + attr_bytes("target_kind", 16) + 3 * attr_bytes("coefficients_kept", 20));
    if (!g) return g.error();
    const hid_t c = g->get();
    MOCARC_TRY(h5::write_string_attr(c, "scheme", L.scheme));
    // N and C are /recording's, K = ceil(N / L): not repeated here (spec §3.6).
    MOCARC_TRY(h5::write_uint_attr(c, "block_frames", L.block_frames));
    MOCARC_TRY(h5::write_string_attr(c, "target_kind", layout::target_kind_name(info.target.kind)));
    MOCARC_TRY(h5::write_double_attr(c, "target_value", info.target.value));
    MOCARC_TRY(h5::write_uint_attr(c, "coefficients_kept", enc.coefficients_kept));
    std::vector<std::uint64_t> sizes;
    std::uint64_t total = 0, largest = 0;
    for (const auto& seg : enc.segments) {
      sizes.push_back(seg.size());
      total += seg.size();
      largest = std::max<std::uint64_t>(largest, seg.size());
    }
    std::vector<std::uint8_t> payload;
    payload.reserve(total);
    for (const auto& seg : enc.segments) payload.insert(payload.end(), seg.begin(), seg.end());
    // Segment sizes in the smallest unsigned type that holds the largest (spec §3.6): usually uint8 or uint16,
    // where offsets would need uint32 once the payload passes 64 KiB.
    auto write_sizes = [&](auto zero, hid_t type) {
      using T = decltype(zero);
      std::vector<T> v(sizes.begin(), sizes.end());
      return h5::write_numeric_dataset(c, "segment_sizes", type, {v.size()}, v.data(), sizeof(T));
    };
    if (largest <= 0xffu) MOCARC_TRY(write_sizes(std::uint8_t{}, H5T_NATIVE_UINT8));
    else if (largest <= 0xffffu) MOCARC_TRY(write_sizes(std::uint16_t{}, H5T_NATIVE_UINT16));
    else if (largest <= 0xffffffffu) MOCARC_TRY(write_sizes(std::uint32_t{}, H5T_NATIVE_UINT32));
    else MOCARC_TRY(write_sizes(std::uint64_t{}, H5T_NATIVE_UINT64));
    MOCARC_TRY(write_payload(c, payload));
    {
      // The scheme's parameters are attributes of the payload they decode (spec §3.6).
      h5::Handle pd(H5Dopen2(c, "payload", H5P_DEFAULT));
      MOCARC_TRY(write_params(pd.get(), L.params));
    }
    // The decoded-content sums (spec §8.2), FLAC's MD5 of the decoded audio made robust to last-bit rounding.
    const Scheme* scheme = find_scheme(L.scheme);
    if (!scheme) return output_error("unknown scheme " + L.scheme);
    // From the encoder's own decode of these segments (EncodedSet::decoded, or its per-channel sums without
    // the values); decode only if it kept neither.
    std::vector<double> sums;
    if (enc.decoded.empty() && enc.decoded_channel_sums.size() == L.n_channels && L.n_channels % 3 == 0) {
      sums.assign(L.n_channels / 3, 0.0);
      for (std::size_t m = 0; m < sums.size(); ++m)
        sums[m] = enc.decoded_channel_sums[3 * m] + enc.decoded_channel_sums[3 * m + 1] + enc.decoded_channel_sums[3 * m + 2];
    } else {
      std::vector<double> decoded_here;
      const std::vector<double>* decoded = &enc.decoded;
      if (enc.decoded.size() != L.n_channels * L.n_frames) {
        auto d = decode_all(*scheme, enc, std::max(1u, std::thread::hardware_concurrency()));
        if (!d) return output_error("the encoded set cannot be decoded: " + d.error().message);
        decoded_here = std::move(*d);
        decoded = &decoded_here;
      }
      sums = fixity::decoded_sums(*decoded, L.n_frames, L.n_channels, rec.valid);
    }
    MOCARC_TRY(write_marker_table(c, enc, sums, mm_per_unit));
  }
  return {};
}

Status file_image(hid_t file, std::vector<std::uint8_t>& image) {
  if (H5Fflush(file, H5F_SCOPE_GLOBAL) < 0) return output_error("cannot flush the archive: " + h5::error_stack_text());
  const ssize_t n = H5Fget_file_image(file, nullptr, 0);
  if (n <= 0) return output_error("cannot get the archive's bytes: " + h5::error_stack_text());
  image.assign(static_cast<std::size_t>(n), 0);
  if (H5Fget_file_image(file, image.data(), image.size()) != n)
    return output_error("cannot get the archive's bytes: " + h5::error_stack_text());
  // HDF5 1.10 clears the superblock's "open for writing" flag in the image but keeps the checksum it computed
  // with the flag set; recompute it (superblock version 2: Jenkins lookup3 over the bytes before it).
  if (image.size() >= 48 && image[8] >= 2 && image[11] == 0) {
    const std::size_t offsets = image[9];
    const std::size_t at = 12 + 4 * offsets;
    if (offsets >= 2 && offsets <= 8 && at + 4 <= image.size()) {
      const std::uint32_t sum = H5_checksum_metadata(image.data(), at, 0);
      for (int i = 0; i < 4; ++i) image[at + i] = static_cast<std::uint8_t>(sum >> (8 * i));
    }
  }
  return {};
}

// Writes the bytes to `path` (created or truncated); on any error (a full disk) removes it.
Status write_image(const std::string& path, const std::vector<std::uint8_t>& image) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return output_error(std::string("cannot create the archive: ") + std::strerror(errno));
  std::size_t done = 0;
  int err = 0;
  while (done < image.size()) {
    const ssize_t w = ::write(fd, image.data() + done, image.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      err = errno;
      break;
    }
    done += static_cast<std::size_t>(w);
  }
  if (::close(fd) != 0 && !err) err = errno;
  if (err) {
    ::unlink(path.c_str());
    return output_error(std::string("cannot write the archive: ") + std::strerror(err));
  }
  return {};
}

}  // namespace

Status write_archive(const std::string& path, const Recording& rec, const EncodedSet& enc, const ArchiveWriteInfo& info) {
  h5::silence_errors();
  const EncodedLayout& L = enc.layout;
  if (L.n_channels != rec.n_channels() || L.n_frames != rec.n_frames ||
      enc.segments.size() != L.n_channels * L.n_blocks || enc.max_abs_error.size() != L.n_channels ||
      enc.error_rate.size() != L.n_channels)
    return output_error(path + ": internal error: the encoded set does not match the recording");
  // The file is built in memory (HDF5's core driver, no backing store) and written out by write_image():
  // HDF5 then never meets a write error, so a full disk is one clean error here (HDF5 1.10 crashes at exit
  // after a failed H5Fclose on a full disk) and nothing half-written stays at `path`.
  auto make_fapl = [] {
    h5::Handle fapl(H5Pcreate(H5P_FILE_ACCESS));
    H5Pset_fapl_core(fapl.get(), 1 << 20, false);
    // spec §3.1: object formats of the HDF5 1.8 family, readable by every current HDF5 library.
    H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18);
    // Small allocation blocks: HDF5's default 2 KiB aggregators leave up to 4 KiB unused at the end of a
    // small file (spec §3.1).
    H5Pset_meta_block_size(fapl.get(), 256);
    H5Pset_small_data_block_size(fapl.get(), 256);
    return fapl;
  };
  timing::Scope t_att("write: attachments");
  auto attachments = compress_attachments(rec);
  if (!attachments) return Error{attachments.error().kind, path + ": " + attachments.error().message};
  t_att.stop();
  // The most chunks any chunked dataset will have: the payload's, or a large attachment's, or the gaps'.
  hsize_t max_chunks = 0;
  {
    std::uint64_t payload = 0;
    for (const auto& seg : enc.segments) payload += seg.size();
    max_chunks = std::max<hsize_t>(1, (payload + format::kPayloadChunkBytes - 1) / format::kPayloadChunkBytes);
    max_chunks = std::max(max_chunks, h5::numeric_chunks({attachments->z.size()}, 1));
    const std::size_t gap_rows = layout::gap_intervals(rec).size() / 3;
    max_chunks = std::max(max_chunks, h5::numeric_chunks({gap_rows, 3}, 4));
  }
  Status st;
  std::vector<std::uint8_t> image;
  timing::Scope t_create("write: create");
  {
    h5::Handle fapl = make_fapl();
    h5::Handle fcpl(H5Pcreate(H5P_FILE_CREATE));
    H5Pset_attr_phase_change(fcpl.get(), 256, 200);  // root attributes stay in its object header
    // The root holds at most four objects, six short attributes and the fixity table (spec §3.2, §8.1).
    {
      std::size_t objects = 2 + 4 + !info.metadata.empty() + !rec.attachments.empty() + !rec.properties.empty() +
                            !layout::gap_intervals(rec).empty() + !rec.events.empty() + !rec.warnings.empty();
      size_group_header(fcpl.get(), 4, 6 * attr_bytes("min_reader_version", 24) + attr_bytes("fixity_sha256", 32 * objects + 16));
    }
    // Chunk-index B-tree nodes hold 2k entries and cost about 48 + 64 k bytes whether full or not: the
    // default k = 32 costs 2 KiB per chunked dataset, which would dominate a short recording's archive. k is
    // chosen so that one node holds the chunks of the largest chunked dataset (k = 1, a 112-byte node, for a
    // short recording), at most k = 32 (spec §3.1).
    H5Pset_istore_k(fcpl.get(), static_cast<unsigned>(std::clamp<hsize_t>((max_chunks + 1) / 2, 1, 32)));
    h5::Handle file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()));
    if (!file.valid()) return output_error(path + ": cannot create the archive: " + h5::error_stack_text());
    t_create.stop();
    timing::Scope t_objects("write: objects");
    st = write_all(file.get(), rec, enc, info, *attachments);
    if (st) st = file_image(file.get(), image);
    t_objects.stop();
    timing::Scope t_close("write: close");
    file = h5::Handle();
  }
  if (st) {
    // The last pass (spec §8.1): re-open the finished file, read every object back with the code verify
    // uses, and store its digest. Writer and verifier cannot disagree about the serialisation.
    timing::Scope t_fixity("write: fixity digests");
    h5::Handle fapl = make_fapl();
    H5Pset_file_image(fapl.get(), image.data(), image.size());
    h5::Handle file(H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get()));
    if (!file.valid()) st = output_error("cannot re-open the archive: " + h5::error_stack_text());
    else st = fixity::write_digests(file.get(), image.size());
    if (st) st = file_image(file.get(), image);
  }
  timing::Scope t_file("write: file");
  if (st) st = write_image(path, image);
  if (!st) return Error{st.error().kind, path + ": " + st.error().message};
  return {};
}

}  // namespace mocarc
