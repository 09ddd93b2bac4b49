// Reading the container (spec/FORMAT.md §3, §6). open() is the one place that decides whether a file's
// structure can be trusted (STYLE.md habit 6); verify and unpack both go through it.
#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>

#include "container/fixity.hpp"
#include "container/h5.hpp"
#include "container/layout.hpp"
#include "mocarc/archive.hpp"
#include "mocarc/format.hpp"
#include "mocarc/sha256.hpp"
#include "mocarc/timing.hpp"

namespace mocarc {

struct ArchiveReader::Impl {
  std::string path;
  h5::Handle file;
  h5::Handle payload;
  ArchiveSummary summary;
  const Scheme* scheme = nullptr;
  std::vector<std::uint64_t> segment_index;  // offsets: S + 1, from /codec/segment_sizes
  std::vector<std::uint8_t> valid;  // [f * n_markers + m]

  Error fail(const std::string& what) const { return input_error(path + ": " + what); }
  Result<std::vector<std::uint8_t>> read_segment(std::size_t channel, std::size_t block) const;
  // The attachments table (spec §3.4), read by open().
  std::vector<std::string> attachment_descriptions;
  std::vector<std::uint64_t> attachment_sizes;
  std::vector<std::string> attachment_sha256;  // lowercase hex
  std::vector<std::pair<std::size_t, std::size_t>> attachment_lanes;  // (w, L) of the lane-delta transform, w = 0: none
  // Decompresses the attachments frame; one entry per attachment, each checked against its SHA-256.
  std::vector<Result<Attachment>> read_attachments() const;
  Result<Recording> decode(const DecodeSelection& selection, bool with_attachments) const;
};

namespace {

// Undoes the lane-delta transform of spec §3.4 (the writer's lane_delta in archive_write.cpp).
std::vector<std::uint8_t> undo_lane_delta(const std::vector<std::uint8_t>& in, std::size_t w, std::size_t lanes) {
  const std::size_t rows = in.size() / (w * lanes);
  std::vector<std::uint8_t> out(in.size());
  for (std::size_t l = 0; l < lanes; ++l) {
    std::uint64_t v = 0;
    for (std::size_t r = 0; r < rows; ++r) {
      std::uint64_t d = 0;
      for (std::size_t b = 0; b < w; ++b) d |= static_cast<std::uint64_t>(in[(b * lanes + l) * rows + r]) << (8 * b);
      v += d;
      std::uint8_t* p = out.data() + (r * lanes + l) * w;
      for (std::size_t b = 0; b < w; ++b) p[b] = static_cast<std::uint8_t>(v >> (8 * b));
    }
  }
  return out;
}

bool parse_version(const std::string& v, int* major, int* minor) {
  const auto dot = v.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 >= v.size()) return false;
  try {
    std::size_t used = 0;
    *major = std::stoi(v.substr(0, dot), &used);
    if (used != dot) return false;
    *minor = std::stoi(v.substr(dot + 1), &used);
    return used == v.size() - dot - 1 && *major >= 0 && *minor >= 0;
  } catch (...) {
    return false;
  }
}

// One column of /codec/markers (spec §3.6) as float64: `width` values per marker, n_markers rows.
Result<std::vector<double>> read_marker_column(hid_t codec, const char* member, std::size_t width, std::size_t n_markers) {
  h5::Handle d(H5Dopen2(codec, "markers", H5P_DEFAULT));
  if (!d.valid()) return input_error("the dataset is missing");
  auto dims = h5::dataset_dims(d.get());
  if (!dims || dims->size() != 1 || (*dims)[0] != n_markers) return input_error("it does not have one row per marker");
  h5::Handle ft(H5Dget_type(d.get()));
  if (H5Tget_class(ft.get()) != H5T_COMPOUND) return input_error("it is not a table");
  const int idx = H5Tget_member_index(ft.get(), member);
  if (idx < 0) return input_error(std::string("it lacks the column ") + member);
  h5::Handle col(H5Tget_member_type(ft.get(), static_cast<unsigned>(idx)));
  const H5T_class_t cls = H5Tget_class(col.get());
  bool ok = width == 1 ? cls == H5T_FLOAT : cls == H5T_ARRAY;
  if (ok && width > 1) {
    h5::Handle base(H5Tget_super(col.get()));
    hsize_t n = 0;
    ok = H5Tget_array_ndims(col.get()) == 1 && H5Tget_array_dims2(col.get(), &n) == 1 && n == width &&
         H5Tget_class(base.get()) == H5T_FLOAT;
  }
  if (!ok) return input_error(std::string("its column ") + member + " is not " + std::to_string(width) + " real number(s)");
  const hsize_t w = width;
  h5::Handle mcol(width == 1 ? H5Tcopy(H5T_NATIVE_DOUBLE) : H5Tarray_create2(H5T_NATIVE_DOUBLE, 1, &w));
  h5::Handle mt(H5Tcreate(H5T_COMPOUND, width * sizeof(double)));
  H5Tinsert(mt.get(), member, 0, mcol.get());
  std::vector<double> out(n_markers * width);
  if (!h5::chunks_plausible(d.get())) return verification_error("it has a chunk larger than, or outside, the file");
  if (n_markers > 0 && H5Dread(d.get(), mt.get(), H5S_ALL, H5S_ALL, h5::transfer_plist(), out.data()) < 0)
    return verification_error("it cannot be read: " + h5::error_stack_text());
  return out;
}

Result<std::vector<Event>> read_events(hid_t rec_group) {
  std::vector<Event> out;
  if (H5Lexists(rec_group, "events", H5P_DEFAULT) <= 0) return out;
  h5::Handle d(H5Dopen2(rec_group, "events", H5P_DEFAULT));
  auto dims = h5::dataset_dims(d.get());
  if (!dims || dims->size() != 1 || (*dims)[0] > 1000000) return input_error("/recording/events has the wrong shape");
  h5::Handle ft(H5Dget_type(d.get()));
  if (H5Tget_class(ft.get()) != H5T_COMPOUND) return input_error("/recording/events is not a table");
  // Read each member on its own, so that any string width (or a variable-length writer) works.
  const std::size_t n = (*dims)[0];
  auto read_text = [&](const char* member, std::vector<std::string>& col) -> Status {
    const int idx = H5Tget_member_index(ft.get(), member);
    if (idx < 0) return input_error(std::string("/recording/events lacks the column ") + member);
    h5::Handle mt(H5Tget_member_type(ft.get(), static_cast<unsigned>(idx)));
    if (H5Tget_class(mt.get()) != H5T_STRING || H5Tis_variable_str(mt.get()) > 0)
      return input_error(std::string("/recording/events column ") + member + " is not fixed-length text");
    const std::size_t w = H5Tget_size(mt.get());
    if (w == 0 || w > 65536) return input_error(std::string("/recording/events column ") + member + " is implausibly wide");
    h5::Handle st = h5::fixed_utf8_type(w - 1);
    h5::Handle ct(H5Tcreate(H5T_COMPOUND, w));
    H5Tinsert(ct.get(), member, 0, st.get());
    std::vector<char> buf(n * w + 1, '\0');
    if (!h5::chunks_plausible(d.get())) return input_error("/recording/events has a chunk larger than, or outside, the file");
    if (n && H5Dread(d.get(), ct.get(), H5S_ALL, H5S_ALL, h5::transfer_plist(), buf.data()) < 0)
      return input_error("/recording/events cannot be read: " + h5::error_stack_text());
    for (std::size_t i = 0; i < n; ++i) col.emplace_back(buf.data() + i * w, strnlen(buf.data() + i * w, w));
    return {};
  };
  std::vector<std::string> label, context, source;
  MOCARC_TRY(read_text("label", label));
  MOCARC_TRY(read_text("context", context));
  MOCARC_TRY(read_text("source", source));
  std::vector<double> times(n);
  h5::Handle ct(H5Tcreate(H5T_COMPOUND, sizeof(double)));
  H5Tinsert(ct.get(), "time_s", 0, H5T_NATIVE_DOUBLE);
  if (H5Tget_member_index(ft.get(), "time_s") < 0) return input_error("/recording/events lacks the column time_s");
  if (n && H5Dread(d.get(), ct.get(), H5S_ALL, H5S_ALL, h5::transfer_plist(), times.data()) < 0)
    return input_error("/recording/events cannot be read: " + h5::error_stack_text());
  for (std::size_t i = 0; i < n; ++i) out.push_back({label[i], context[i], times[i], source[i]});
  return out;
}

}  // namespace

Result<std::vector<std::uint8_t>> ArchiveReader::Impl::read_segment(std::size_t channel, std::size_t block) const {
  const EncodedLayout& L = summary.layout;
  if (channel >= L.n_channels || block >= L.n_blocks)
    return verification_error(path + ": segment (" + std::to_string(channel) + ", " + std::to_string(block) + ") does not exist");
  const std::size_t i = channel * L.n_blocks + block;
  const std::uint64_t begin = segment_index[i], end = segment_index[i + 1];
  std::vector<std::uint8_t> bytes(end - begin);
  if (bytes.empty()) return bytes;
  h5::Handle fspace(H5Dget_space(payload.get()));
  const hsize_t start = begin, count = end - begin;
  H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, &start, nullptr, &count, nullptr);
  h5::Handle mspace(H5Screate_simple(1, &count, nullptr));
  if (H5Dread(payload.get(), H5T_NATIVE_UINT8, mspace.get(), fspace.get(), h5::transfer_plist(), bytes.data()) < 0)
    return verification_error(path + ": coefficient data of marker " + std::to_string(channel / 3) + " (" +
                              summary.marker_names[channel / 3] + ") cannot be read: " + h5::error_stack_text());
  return bytes;
}

std::vector<Result<Attachment>> ArchiveReader::Impl::read_attachments() const {
  const std::vector<std::string>& names = summary.attachment_names;
  std::vector<Result<Attachment>> out;
  auto all_fail = [&](const std::string& why) {
    out.clear();
    for (const auto& name : names) out.push_back(verification_error(path + ": attachment " + name + ": " + why));
    return out;
  };
  if (names.empty()) return out;
  auto z = h5::read_numeric_dataset<std::uint8_t>(file.get(), format::kAttachments, H5T_NATIVE_UINT8, summary.file_bytes);
  if (!z) return all_fail(z.error().message);
  std::uint64_t want = 0;
  for (std::uint64_t n : attachment_sizes) want += n;  // each at most 2^40 (checked by open), so no overflow
  // Never trust the sizes for an allocation: decompress as a stream into a buffer that grows with the output
  // actually produced, and stop as soon as it exceeds their sum.
  std::vector<std::uint8_t> bytes;
  std::unique_ptr<ZSTD_DStream, std::size_t (*)(ZSTD_DStream*)> ds(ZSTD_createDStream(), ZSTD_freeDStream);
  ZSTD_inBuffer in{z->data(), z->size(), 0};
  std::size_t last = 1;
  while (true) {
    const std::size_t old = bytes.size();
    const std::size_t grow = static_cast<std::size_t>(std::min<std::uint64_t>(want - std::min<std::uint64_t>(want, old), 1u << 20)) + 1;
    bytes.resize(old + grow);
    ZSTD_outBuffer o{bytes.data() + old, grow, 0};
    last = ZSTD_decompressStream(ds.get(), &o, &in);
    bytes.resize(old + o.pos);
    if (ZSTD_isError(last) || bytes.size() > want) break;
    if (last == 0) break;                                  // frame complete
    if (in.pos == in.size && o.pos < grow) break;          // input exhausted mid-frame
  }
  if (ZSTD_isError(last) || last != 0 || in.pos != in.size || bytes.size() != want)
    return all_fail("damaged (the attachments frame does not decompress to the stored sizes)");
  std::size_t at = 0;
  for (std::size_t i = 0; i < names.size(); ++i) {
    Attachment a;
    a.name = names[i];
    a.description = attachment_descriptions[i];
    a.bytes.assign(bytes.begin() + static_cast<std::ptrdiff_t>(at), bytes.begin() + static_cast<std::ptrdiff_t>(at + attachment_sizes[i]));
    at += attachment_sizes[i];
    if (attachment_lanes[i].first) a.bytes = undo_lane_delta(a.bytes, attachment_lanes[i].first, attachment_lanes[i].second);
    if (sha256_hex(a.bytes) != attachment_sha256[i])
      out.push_back(verification_error(path + ": attachment " + a.name + " is damaged (its SHA-256 does not match)"));
    else
      out.push_back(std::move(a));
  }
  return out;
}

ArchiveReader::ArchiveReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ArchiveReader::ArchiveReader(ArchiveReader&&) noexcept = default;
ArchiveReader& ArchiveReader::operator=(ArchiveReader&&) noexcept = default;
ArchiveReader::~ArchiveReader() = default;

const ArchiveSummary& ArchiveReader::summary() const { return impl_->summary; }

Result<ArchiveReader> ArchiveReader::open(const std::string& path) {
  h5::silence_errors();
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return input_error(path + ": no such file");
  if (H5Fis_hdf5(path.c_str()) <= 0) return input_error(path + ": not a mocarc archive (not an HDF5 file)");
  impl->file = h5::Handle(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT));
  if (!impl->file.valid()) return input_error(path + ": cannot open the archive: " + h5::error_stack_text());
  const hid_t f = impl->file.get();
  ArchiveSummary& S = impl->summary;
  auto need = [&](auto r, const char* where) -> decltype(r) {
    if (!r) return input_error(path + ": " + where + ": " + r.error().message);
    return r;
  };

  // Root: format identity and version (spec §6: a newer major version is refused).
  {
    h5::Handle root(H5Gopen2(f, "/", H5P_DEFAULT));
    auto name = h5::read_string_attr(root.get(), "format_name");
    if (!name || *name != format::kFormatName) return impl->fail("not a mocarc archive (format_name is not \"mocarc\")");
    auto version = need(h5::read_string_attr(root.get(), "format_version"), "root");
    if (!version) return version.error();
    int major = 0, minor = 0;
    if (!parse_version(*version, &major, &minor)) return impl->fail("format_version \"" + *version + "\" is not major.minor");
    if (major > format::kVersionMajor)
      return impl->fail("written in mocarc format " + *version + ", newer than this reader understands (" +
                        std::string(format::kVersion) + "); a newer mocarc is needed");
    if (major == format::kVersionMajor && minor > format::kVersionMinor)
      S.warnings.push_back("written in format " + *version + ", a newer minor version: parts this reader does not know were ignored");
    S.format_version = *version;
    auto w = h5::read_string_attr(root.get(), "writer");
    S.writer = w ? *w : "";
    auto c = h5::read_string_attr(root.get(), "created");
    S.created_utc = c ? *c : "";
    auto hv = h5::read_string_attr(root.get(), "hdf5_version");
    S.hdf5_version = hv ? *hv : "";
  }
  // Metadata (all text attributes, in creation order).
  if (h5::exists(f, format::kMetadataGroup)) {
    h5::Handle g(H5Gopen2(f, format::kMetadataGroup, H5P_DEFAULT));
    auto attrs = need(h5::read_all_attrs(g.get(), fixity::kAttr), "/metadata");
    if (!attrs) return attrs.error();
    for (auto& [k, v] : *attrs)
      S.metadata.emplace_back(k, v.kind == h5::AttrValue::Kind::string ? v.s
                                 : v.kind == h5::AttrValue::Kind::integer ? std::to_string(v.i) : std::to_string(v.d));
  }
  // Recording.
  if (!h5::exists(f, format::kRecordingGroup)) return impl->fail("the /recording group is missing");
  h5::Handle rec(H5Gopen2(f, format::kRecordingGroup, H5P_DEFAULT));
  {
    const hid_t r = rec.get();
    auto rate = need(h5::read_double_attr(r, "rate_hz"), "/recording");
    auto units = need(h5::read_string_attr(r, "units"), "/recording");
    auto first = need(h5::read_int_attr(r, "first_frame"), "/recording");
    auto nf = need(h5::read_int_attr(r, "n_frames"), "/recording");
    auto nm = need(h5::read_int_attr(r, "n_markers"), "/recording");
    for (const Status& st : {Status(rate ? Status() : rate.error()), Status(units ? Status() : units.error()),
                             Status(first ? Status() : first.error()), Status(nf ? Status() : nf.error()),
                             Status(nm ? Status() : nm.error())})
      if (!st) return st.error();
    if (!(*rate > 0) || !std::isfinite(*rate)) return impl->fail("/recording rate_hz is not a positive number");
    if (millimetres_per_unit(*units) == 0) return impl->fail("/recording units \"" + *units + "\" are not mm, cm or m");
    if (*nf < 0 || static_cast<std::uint64_t>(*nf) > format::kMaxFrames) return impl->fail("/recording n_frames is out of range");
    if (*nm < 0 || static_cast<std::uint64_t>(*nm) > format::kMaxMarkers) return impl->fail("/recording n_markers is out of range");
    S.rate_hz = *rate;
    S.units = *units;
    S.first_frame = *first;
    S.n_frames = static_cast<std::size_t>(*nf);
    const std::size_t n_markers = static_cast<std::size_t>(*nm);
    if (S.n_frames * n_markers > (1ull << 34)) return impl->fail("/recording is implausibly large");
    auto text = [&](const char* k) { auto v = h5::read_string_attr(r, k); return v ? *v : std::string(); };
    S.source.file_name = text("source_file_name");
    S.source.format = text("source_format");
    S.source.sha256 = text("source_sha256");
    auto sz = h5::read_int_attr(r, "source_size_bytes");
    S.source.size_bytes = sz ? static_cast<std::uint64_t>(*sz) : 0;
    auto names = need(h5::read_string_dataset(r, "marker_names"), "/recording/marker_names");
    if (!names) return names.error();
    if (names->size() != n_markers) return impl->fail("/recording/marker_names has " + std::to_string(names->size()) +
                                                      " names but n_markers is " + std::to_string(n_markers));
    S.marker_names = std::move(*names);
    // No gaps dataset: nothing is missing (spec §3.3).
    const bool has_gaps = H5Lexists(r, "gaps", H5P_DEFAULT) > 0;
    auto gaps = has_gaps ? need(h5::read_numeric_dataset<std::uint32_t>(r, "gaps", H5T_NATIVE_UINT32,
                                                                         3 * (S.n_frames * n_markers + 1)),
                                "/recording/gaps")
                         : Result<std::vector<std::uint32_t>>(std::vector<std::uint32_t>{});
    if (!gaps) return gaps.error();
    if (has_gaps) {
      h5::Handle gd(H5Dopen2(r, "gaps", H5P_DEFAULT));
      auto gdims = h5::dataset_dims(gd.get());
      if (!gdims || gdims->size() != 2 || (*gdims)[1] != 3) return impl->fail("/recording/gaps does not have the shape [G, 3]");
    }
    if (gaps->size() % 3 != 0) return impl->fail("/recording/gaps does not have 3 columns");
    if (!layout::apply_gap_intervals(*gaps, S.n_frames, n_markers, impl->valid))
      return impl->fail("/recording/gaps has a row outside the recording");
    S.n_gap_samples = static_cast<std::uint64_t>(std::count(impl->valid.begin(), impl->valid.end(), 0));
    if (H5Lexists(r, "properties", H5P_DEFAULT) > 0) {
      h5::Handle pg(H5Gopen2(r, "properties", H5P_DEFAULT));
      if (!pg.valid()) return impl->fail("/recording/properties is not a group");
      auto attrs = need(h5::read_all_attrs(pg.get(), fixity::kAttr), "/recording/properties");
      if (!attrs) return attrs.error();
      for (auto& [k, v] : *attrs) {
        if (v.kind != h5::AttrValue::Kind::string) return impl->fail("/recording/properties/" + k + " is not text");
        S.properties.emplace_back(k, v.s);
      }
    }
    auto events = need(read_events(r), "/recording/events");
    if (!events) return events.error();
    S.events = std::move(*events);
    if (H5Lexists(r, "warnings", H5P_DEFAULT) > 0) {
      auto w = need(h5::read_string_dataset(r, "warnings"), "/recording/warnings");
      if (!w) return w.error();
      S.warnings.insert(S.warnings.begin(), w->begin(), w->end());
    }
  }
  if (h5::exists(f, format::kAttachments)) {
    h5::Handle d(H5Dopen2(f, format::kAttachments, H5P_DEFAULT));
    if (!d.valid()) return impl->fail("/attachments is not a dataset");
    auto names = need(h5::read_string_array_attr(d.get(), "names", 10000), "/attachments");
    auto joined = need(h5::read_string_attr(d.get(), "descriptions"), "/attachments");
    if (!joined) return joined.error();
    std::vector<std::string> lines;  // spec §3.4: one line per attachment, joined by line feeds
    for (std::size_t at = 0;;) {
      const std::size_t lf = joined->find('\n', at);
      lines.push_back(joined->substr(at, lf == std::string::npos ? std::string::npos : lf - at));
      if (lf == std::string::npos) break;
      at = lf + 1;
    }
    Result<std::vector<std::string>> descs(std::move(lines));
    std::vector<hsize_t> sdims, ddims;
    auto sizes = need(h5::read_uint_array_attr(d.get(), "raw_sizes", 10000, &sdims), "/attachments");
    auto shas = need(h5::read_uint_array_attr(d.get(), "raw_sha256", 32 * 10000, &ddims), "/attachments");
    if (!names) return names.error();
    if (!descs) return descs.error();
    if (!sizes) return sizes.error();
    if (!shas) return shas.error();
    const std::size_t n = names->size();
    if (descs->size() != n || sizes->size() != n || sdims.size() != 1 || ddims.size() != 2 || ddims[0] != n || ddims[1] != 32)
      return impl->fail("/attachments: names, descriptions, raw_sizes and raw_sha256 do not describe the same attachments");
    static const char* hex = "0123456789abcdef";
    for (std::size_t i = 0; i < n; ++i) {
      if ((*sizes)[i] > (1ull << 40)) return impl->fail("/attachments: attachment " + (*names)[i] + " is implausibly large");
      std::string h;
      for (std::size_t k = 0; k < 32; ++k) {
        const std::uint64_t b = (*shas)[i * 32 + k];
        h.push_back(hex[(b >> 4) & 15]);
        h.push_back(hex[b & 15]);
      }
      impl->attachment_sha256.push_back(std::move(h));
    }
    impl->attachment_lanes.assign(n, {0, 0});
    if (H5Aexists(d.get(), "lane_delta") > 0) {
      std::vector<hsize_t> ldims;
      auto lanes = need(h5::read_uint_array_attr(d.get(), "lane_delta", 2 * 10000, &ldims), "/attachments");
      if (!lanes) return lanes.error();
      if (ldims.size() != 2 || ldims[0] != n || ldims[1] != 2) return impl->fail("/attachments lane_delta is not [A, 2]");
      for (std::size_t i = 0; i < n; ++i) {
        const std::uint64_t w = (*lanes)[2 * i], l = (*lanes)[2 * i + 1];
        if (w == 0) continue;
        if (w > 8 || l == 0 || l > 65535 || (*sizes)[i] % (w * l) != 0)
          return impl->fail("/attachments lane_delta of " + (*names)[i] + " does not fit its size");
        impl->attachment_lanes[i] = {static_cast<std::size_t>(w), static_cast<std::size_t>(l)};
      }
    }
    S.attachment_names = std::move(*names);
    impl->attachment_descriptions = std::move(*descs);
    impl->attachment_sizes = std::move(*sizes);
  }
  // Codec.
  if (!h5::exists(f, format::kCodecGroup)) return impl->fail("the /codec group is missing");
  {
    h5::Handle c(H5Gopen2(f, format::kCodecGroup, H5P_DEFAULT));
    EncodedLayout& L = S.layout;
    auto scheme = need(h5::read_string_attr(c.get(), "scheme"), "/codec");
    if (!scheme) return scheme.error();
    L.scheme = *scheme;
    impl->scheme = find_scheme(L.scheme);
    if (!impl->scheme) return impl->fail("coded with scheme \"" + L.scheme + "\", which this reader does not know");
    // N and C come from /recording, K = ceil(N / L) (spec §3.6).
    auto bf = need(h5::read_int_attr(c.get(), "block_frames"), "/codec");
    if (!bf) return bf.error();
    if (*bf < 0 || (S.n_frames > 0 && *bf == 0)) return impl->fail("/codec block_frames is not a positive number");
    L.n_frames = S.n_frames;
    L.n_channels = 3 * S.marker_names.size();
    L.block_frames = static_cast<std::size_t>(*bf);
    L.n_blocks = L.n_frames == 0 ? 0 : (L.n_frames + L.block_frames - 1) / L.block_frames;
    if (static_cast<std::uint64_t>(L.n_channels) * L.n_blocks > format::kMaxSegments)
      return impl->fail("/codec has implausibly many segments");
    auto kind = need(h5::read_string_attr(c.get(), "target_kind"), "/codec");
    if (!kind) return kind.error();
    if (!layout::parse_target_kind(*kind, &S.target.kind)) return impl->fail("/codec target_kind \"" + *kind + "\" is unknown");
    auto tv = need(h5::read_double_attr(c.get(), "target_value"), "/codec");
    if (!tv) return tv.error();
    S.target.value = *tv;
    auto ck = h5::read_int_attr(c.get(), "coefficients_kept");
    S.coefficients_kept = ck ? static_cast<std::uint64_t>(*ck) : 0;
    if (!h5::exists(f, format::kPayload)) return impl->fail("/codec/payload is missing");
    h5::Handle p(H5Dopen2(f, format::kPayload, H5P_DEFAULT));
    if (!p.valid()) return impl->fail("/codec/payload is not a dataset");
    auto attrs = need(h5::read_all_attrs(p.get(), fixity::kAttr), "/codec/payload (scheme parameters)");
    if (!attrs) return attrs.error();
    for (auto& [k, a] : *attrs) {
      if (a.kind == h5::AttrValue::Kind::string) L.params.emplace_back(k, a.s);
      else if (a.kind == h5::AttrValue::Kind::integer) L.params.emplace_back(k, a.i);
      else L.params.emplace_back(k, a.d);
    }
    const std::uint64_t n_segments = static_cast<std::uint64_t>(L.n_channels) * L.n_blocks;
    auto sizes = need(h5::read_numeric_dataset<std::uint64_t>(c.get(), "segment_sizes", H5T_NATIVE_UINT64, n_segments),
                      "/codec/segment_sizes");
    if (!sizes) return sizes.error();
    if (sizes->size() != n_segments) return impl->fail("/codec/segment_sizes has the wrong length");
    // Offsets from the sizes; a sum past 2^62 cannot describe a payload (checked below against its length).
    impl->segment_index.assign(1, 0);
    for (std::uint64_t n : *sizes) {
      if (n > (1ull << 62) || impl->segment_index.back() > (1ull << 62))
        return impl->fail("/codec/segment_sizes does not describe /codec/payload");
      impl->segment_index.push_back(impl->segment_index.back() + n);
    }
    impl->payload = h5::Handle(H5Dopen2(c.get(), "payload", H5P_DEFAULT));
    if (!impl->payload.valid()) return impl->fail("/codec/payload is missing");
    // Every dataset read checks its chunks first (h5::chunks_plausible): HDF5 allocates a chunk's buffer before it
    // reads it (fuzz_archive: a damaged chunk index entry of 4 GB). The payload is read later, segment by segment.
    if (!h5::chunks_plausible(impl->payload.get()))
      return verification_error(path + ": /codec/payload: a chunk larger than, or outside, the file: the archive is damaged");
    auto pdims = h5::dataset_dims(impl->payload.get());
    h5::Handle ptype(H5Dget_type(impl->payload.get()));
    if (!pdims || pdims->size() != 1 || H5Tget_class(ptype.get()) != H5T_INTEGER || H5Tget_size(ptype.get()) != 1)
      return impl->fail("/codec/payload is not a 1-D byte array");
    S.payload_bytes = (*pdims)[0];
    // The payload is stored uncompressed (its segments are already compressed), so it cannot be larger than
    // the file: a lying dataspace must not make a reader allocate for it.
    std::error_code sec;
    const std::uint64_t fbytes = std::filesystem::file_size(path, sec);
    if (!sec && S.payload_bytes > fbytes) return impl->fail("/codec/payload claims more bytes than the file holds");
    if (impl->segment_index.back() != S.payload_bytes)
      return impl->fail("/codec/segment_sizes does not add up to the length of /codec/payload");
    const std::size_t nm = S.marker_names.size();
    auto maxe = need(read_marker_column(c.get(), "max_abs_error_mm", 3, nm), "/codec/markers");
    auto rate = need(read_marker_column(c.get(), "error_rate", 3, nm), "/codec/markers");
    if (!maxe) return maxe.error();
    if (!rate) return rate.error();
    S.errors.resize(nm);
    for (std::size_t m = 0; m < nm; ++m)
      for (int a = 0; a < 3; ++a) {
        S.errors[m].max_abs_error_mm[a] = (*maxe)[m * 3 + a];
        S.errors[m].error_rate[a] = (*rate)[m * 3 + a];
      }
  }
  std::error_code fec;
  S.file_bytes = std::filesystem::file_size(path, fec);
  return ArchiveReader(std::move(impl));
}

Result<Recording> ArchiveReader::decode(const DecodeSelection& sel) const { return impl_->decode(sel, true); }

Result<Recording> ArchiveReader::Impl::decode(const DecodeSelection& sel, bool with_attachments) const {
  const Impl& I = *this;
  const ArchiveSummary& S = I.summary;
  const std::size_t nm = S.marker_names.size();
  const std::size_t f0 = sel.frame_begin, f1 = sel.frame_end.value_or(S.n_frames);
  if (f0 > f1 || f1 > S.n_frames) return usage_error(I.path + ": frame range is outside the recording");
  std::vector<std::size_t> markers = sel.markers;
  if (markers.empty())
    for (std::size_t m = 0; m < nm; ++m) markers.push_back(m);
  for (std::size_t m : markers)
    if (m >= nm) return usage_error(I.path + ": marker index out of range");
  const bool whole = markers.size() == nm && f0 == 0 && f1 == S.n_frames;

  Recording rec;
  rec.rate_hz = S.rate_hz;
  rec.units = S.units;
  rec.first_frame = S.first_frame + static_cast<std::int64_t>(f0);
  rec.source = S.source;
  rec.properties = S.properties;
  rec.events = S.events;
  for (std::size_t m : markers) rec.marker_names.push_back(S.marker_names[m]);
  const std::size_t n = f1 - f0, k = markers.size();
  rec.n_frames = n;
  rec.xyz.assign(n * k * 3, std::nan(""));  // the decode below writes every value if it runs
  rec.valid.assign(n * k, 0);
  for (std::size_t f = 0; f < n; ++f)
    for (std::size_t i = 0; i < k; ++i) rec.valid[f * k + i] = I.valid[(f0 + f) * nm + markers[i]];

  if (n > 0 && k > 0) {
    DecodeRequest req;
    for (std::size_t m : markers)
      for (std::size_t a = 0; a < 3; ++a) req.channels.push_back(m * 3 + a);
    req.frame_begin = f0;
    req.frame_end = f1;
    SegmentFetcher fetch = [&I](std::size_t c, std::size_t b) { return I.read_segment(c, b); };
    Status st;
    // A whole decode reads the payload in one go and decodes on every core (decode_parallel: parts of one axis
    // and one block), each part written straight into rec.xyz (no channel-major copy of the recording: 5 MB
    // less memory for choreonet/14); a subset reads only its segments (and their references), one HDF5 read
    // each. If the one read fails (a damaged chunk), the segment-by-segment path runs instead and names the marker.
    std::vector<std::uint8_t> all;
    timing::Scope t_read("decode: read payload");
    if (whole && S.payload_bytes > 0) {
      all.resize(S.payload_bytes);
      if (H5Dread(I.payload.get(), H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, h5::transfer_plist(), all.data()) < 0) all.clear();
    }
    t_read.stop();
    timing::Scope t_codec("decode: codec");
    if (!all.empty()) {
      const EncodedLayout& L = S.layout;
      SegmentFetcher from_memory = [&](std::size_t c, std::size_t b) -> Result<std::vector<std::uint8_t>> {
        if (c >= L.n_channels || b >= L.n_blocks)
          return verification_error(I.path + ": segment (" + std::to_string(c) + ", " + std::to_string(b) + ") does not exist");
        const std::size_t i = c * L.n_blocks + b;
        return std::vector<std::uint8_t>(all.begin() + static_cast<std::ptrdiff_t>(I.segment_index[i]),
                                         all.begin() + static_cast<std::ptrdiff_t>(I.segment_index[i + 1]));
      };
      // Position i of req.channels is rec's channel i (marker i / 3, axis i % 3); gaps become NaN.
      const std::size_t nc = 3 * k;
      constexpr std::size_t kTileFrames = 64;
      const double nan = std::nan("");
      auto to_frames = [&](std::span<const std::size_t> index, std::size_t a, std::size_t z, std::span<const double> v) {
        const std::size_t len = z - a;
        for (std::size_t t0 = a; t0 < z; t0 += kTileFrames) {  // tiles: a few cache lines per channel at a time
          const std::size_t t1 = std::min(z, t0 + kTileFrames);
          for (std::size_t j = 0; j < index.size(); ++j) {
            const std::size_t i = index[j], m = i / 3;
            const double* src = v.data() + j * len - a;
            for (std::size_t f = t0; f < t1; ++f)
              rec.xyz[(f - f0) * nc + i] = rec.valid[(f - f0) * k + m] ? src[f] : nan;
          }
        }
      };
      st = decode_parallel(*I.scheme, L, from_memory, req, to_frames, std::max(1u, std::thread::hardware_concurrency()));
    } else {
      std::vector<double> out(req.channels.size() * n);
      st = I.scheme->decode(S.layout, fetch, req, out);
      if (st) store_channels(rec, out);  // out holds rec's channels (i * 3 + a) frame after frame; gaps become NaN
    }
    t_codec.stop();
    if (!st) {
      const Error& e = st.error();
      return Error{e.kind, e.message.rfind(I.path, 0) == 0 ? e.message : I.path + ": " + e.message};
    }
  }
  if (whole) {
    // Attachments describe the whole source file; a partial decode has no use for them (spec §5).
    timing::Scope t_att("decode: attachments");
    if (with_attachments)
      for (auto& a : I.read_attachments()) {
        if (!a) return a.error();
        rec.attachments.push_back(std::move(*a));
      }
    rec.warnings = S.warnings;
  }
  return rec;
}

std::vector<IntegrityCheck> ArchiveReader::check_decoded(const Recording& decoded) const {
  const Impl& I = *impl_;
  const ArchiveSummary& S = I.summary;
  std::vector<IntegrityCheck> out;
  const std::size_t nm = S.marker_names.size();
  h5::Handle codec(H5Gopen2(I.file.get(), format::kCodecGroup, H5P_DEFAULT));
  auto sums = codec.valid() ? read_marker_column(codec.get(), "decoded_sum", 1, nm)
                            : Result<std::vector<double>>(input_error("/codec cannot be opened"));
  if (!sums) {
    out.push_back({fixity::kDecodedSums, "decoded_sums", false,
                   I.path + ": " + fixity::kDecodedSums + ": " + sums.error().message});
    return out;
  }
  if (decoded.n_markers() != nm || decoded.n_frames != S.n_frames) {
    out.push_back({fixity::kDecodedSums, "decoded_sums", false, I.path + ": the decoded recording is not whole"});
    return out;
  }
  bool all_ok = true;
  for (std::size_t m = 0; m < nm; ++m) {
    double s = 0, w_abs = 0;
    for (std::size_t f = 0; f < S.n_frames; ++f) {
      if (!I.valid[f * nm + m]) continue;
      for (int a = 0; a < 3; ++a) {
        const double x = decoded.at(f, m, a), w = fixity::sum_weight(3 * static_cast<std::uint64_t>(f) + a);
        s += w * x;
        w_abs += w * std::fabs(x);
      }
    }
    if (!fixity::sums_agree((*sums)[m], s, w_abs)) {
      all_ok = false;
      out.push_back({"marker " + S.marker_names[m], "decoded_sums", false,
                     I.path + ": marker " + std::to_string(m) + " (" + S.marker_names[m] +
                         "): decoded content differs from the sums stored at pack time"});
    }
  }
  if (all_ok) out.push_back({fixity::kDecodedSums, "decoded_sums", true, ""});
  return out;
}

std::vector<IntegrityCheck> ArchiveReader::check_all() const {
  const Impl& I = *impl_;
  const ArchiveSummary& S = I.summary;
  std::vector<IntegrityCheck> out = fixity::check_digests(I.file.get(), S.file_bytes);
  for (auto& c : out)
    if (!c.ok) c.message = I.path + ": " + c.message;
  // Coordinates: every segment read (Fletcher32 checked by HDF5) and decoded.
  DecodeSelection all;
  for (std::size_t m = 0; m < S.marker_names.size(); ++m) all.markers.push_back(m);
  all.frame_end = S.n_frames;
  {
    auto decoded = I.decode(all, false);
    if (!decoded) {
      out.push_back({format::kPayload, "payload", false, decoded.error().message});
    } else {
      out.push_back({format::kPayload, "payload", true, ""});
      auto d = check_decoded(*decoded);
      out.insert(out.end(), d.begin(), d.end());
    }
  }
  {
    auto attachments = I.read_attachments();
    for (std::size_t i = 0; i < attachments.size(); ++i)
      out.push_back({std::string(format::kAttachments) + " " + S.attachment_names[i], "raw_sha256", attachments[i].ok(),
                     attachments[i] ? "" : attachments[i].error().message});
  }
  // The stored per-axis errors must honour the stored bound.
  double stored_mm = 0, stored_rate = 0;
  for (const auto& e : S.errors)
    for (int a = 0; a < 3; ++a) {
      stored_mm = std::max(stored_mm, e.max_abs_error_mm[a]);
      stored_rate = std::max(stored_rate, e.error_rate[a]);
    }
  const bool abs = S.target.kind == TargetKind::max_abs_error;
  // The tables are float32 rounded up (spec §3.6): compare with the bound rounded the same way.
  const double bound = layout::round_up_float32(S.target.value);
  const bool within = abs ? stored_mm <= bound : stored_rate <= bound;
  out.push_back({format::kCodecGroup, "bound", within, within ? "" : I.path + ": the stored errors exceed the stored bound"});
  return out;
}

Status ArchiveReader::check_integrity() const {
  std::string failed;
  for (const auto& c : check_all())
    if (!c.ok) {
      const std::string m = c.message.rfind(impl_->path + ": ", 0) == 0 ? c.message.substr(impl_->path.size() + 2) : c.message;
      failed += (failed.empty() ? "" : "; ") + m;
    }
  if (!failed.empty()) return verification_error(impl_->path + ": " + failed);
  return {};
}

std::optional<std::string> peek_format_version(const std::string& path) {
  h5::silence_errors();
  h5::Handle f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT));
  if (!f.valid()) return std::nullopt;
  h5::Handle root(H5Gopen2(f.get(), "/", H5P_DEFAULT));
  auto v = h5::read_string_attr(root.get(), "format_version");
  if (!v) return std::nullopt;
  return *v;
}

std::vector<IntegrityCheck> ArchiveReader::check_file_digests(const std::string& path) {
  h5::silence_errors();
  std::error_code ec;
  const std::uint64_t bytes = std::filesystem::file_size(path, ec);
  h5::Handle f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT));
  if (!f.valid()) return {{"/", "structure", false, path + ": the HDF5 structure cannot be opened (truncated or damaged)"}};
  auto out = fixity::check_digests(f.get(), ec ? 0 : bytes);
  for (auto& c : out)
    if (!c.ok) c.message = path + ": " + c.message;
  return out;
}

}  // namespace mocarc
