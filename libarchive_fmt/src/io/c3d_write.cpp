// c3d_write.cpp: format_c3d and c3d_write_rounding (FORMATS.md §1).
//
// Two ways to write:
// * Rebuild. When rec came from a C3D (the attachments listed at the top of c3d_read.cpp) and still has the
//   original number of points and frames, the original file is rebuilt: leading zeros, header, parameter section,
//   analog bytes and trailing bytes verbatim; point X,Y,Z from rec.xyz coded in the original storage (float32 or
//   scaled int16, §1.5) and processor format (Intel, DEC F-float, MIPS big-endian, §1.2); the 4th word from
//   "c3d.point_word4". Gap samples: the raw X,Y,Z of "c3d.gap_xyz" (if the sample has a record) or zeros,
//   with the original 4th word when that already marks the gap (negative) or the sample has a record;
//   otherwise (a sample that was present in the original) X=Y=Z=0 and the gap flag -1 (§1.5 writer rule).
//   A present sample whose original word was negative gets word 0 ("modified", §1.5).
//   With unchanged coordinates the output is byte-identical to the original.
// * Fresh. Otherwise (no C3D attachments, or a subset with fewer points/frames, e.g. a partial decode; the label
//   names, rate and first frame of rec are used, the original header/parameters/analog are not) a new Intel float
//   file following c3d.org: header, parameters POINT (USED, SCALE = -(max|coord|/32000), RATE, DATA_START,
//   FRAMES, LABELS/LABELS2.., DESCRIPTIONS.., UNITS; LONG_FRAMES when frames >= 65535), ANALOG (USED = 0, RATE),
//   TRIAL (ACTUAL_START_FIELD/ACTUAL_END_FIELD) when frames or frame numbers exceed the uint16 header fields,
//   EVENT (USED, LABELS, CONTEXTS, TIMES as (minutes, seconds)) for events not from the header; events whose
//   source is "header" go to the header's 18 event slots (4-character labels). Gaps as 0,0,0 with word -1.0f.
//   Lossy points of a fresh file: coordinates become float32; labels longer than 255 bytes and header event
//   labels longer than 4 characters are cut; a negative first frame is written as 0.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <optional>
#include <string_view>

#include "io/c3d_detail.hpp"
#include "mocarc/c3d.hpp"
#include "mocarc/files.hpp"

namespace mocarc {

using namespace c3d_detail;

namespace {

// The file's bytes handed on in pieces of about kPieceBytes (files.hpp, as the text writers': a long take's C3D need
// not be held whole, a 101020-frame, 41-marker file is 66 MB). Space for the point data is taken frame by frame,
// zero-filled.
class ByteSink {
 public:
  explicit ByteSink(const std::function<void(std::string_view)>& write) : write_(write) { buf_.reserve(kPieceBytes); }
  void append(const std::uint8_t* p, std::size_t n) {
    if (buf_.size() + n > kPieceBytes) flush();
    if (n >= kPieceBytes) {
      write_({reinterpret_cast<const char*>(p), n});
      return;
    }
    buf_.insert(buf_.end(), p, p + n);
  }
  void append(const std::vector<std::uint8_t>& v) { append(v.data(), v.size()); }
  void zeros(std::size_t n) {
    while (n > 0) {
      const std::size_t k = std::min(n, kPieceBytes);
      take(k);
      n -= k;
    }
  }
  // n zero bytes at the end of the pending piece, for the caller to fill.
  std::uint8_t* take(std::size_t n) {
    if (buf_.size() + n > kPieceBytes) flush();
    const std::size_t at = buf_.size();
    buf_.resize(at + n);
    return buf_.data() + at;
  }
  void flush() {
    if (!buf_.empty()) write_({reinterpret_cast<const char*>(buf_.data()), buf_.size()});
    buf_.clear();
  }

 private:
  const std::function<void(std::string_view)>& write_;
  std::vector<std::uint8_t> buf_;
};

// What the rebuild needs, derived from the attachments exactly as parse_c3d derived it from the file.
struct Original {
  const Attachment* header = nullptr;
  const Attachment* pre = nullptr;
  const Attachment* params = nullptr;
  const Attachment* word4 = nullptr;
  const Attachment* analog = nullptr;
  const Attachment* trailing = nullptr;
  const Attachment* gap_xyz = nullptr;
  std::size_t zeros = 0;
  Processor proc = Processor::intel;
  bool is_float = false;
  double scale = 1.0;
  std::size_t analog_bytes_per_frame = 0;
};

std::optional<Original> original_layout(const Recording& rec) {
  Original o;
  o.header = rec.find_attachment("c3d.header");
  o.params = rec.find_attachment("c3d.parameters");
  o.word4 = rec.find_attachment("c3d.point_word4");
  o.analog = rec.find_attachment("c3d.analog");
  o.pre = rec.find_attachment("c3d.pre_parameters");
  o.trailing = rec.find_attachment("c3d.trailing");
  o.gap_xyz = rec.find_attachment("c3d.gap_xyz");
  if (!o.header || !o.params || !o.word4 || !o.analog) return std::nullopt;
  if (o.header->bytes.size() != 512 || o.header->bytes[1] != 0x50 || o.params->bytes.size() < 4) return std::nullopt;
  const int proc_byte = o.params->bytes[3];
  if (proc_byte < 84 || proc_byte > 86) return std::nullopt;
  o.proc = static_cast<Processor>(proc_byte);
  const auto& sec = o.params->bytes;
  Params params(sec, parse_param_section(sec, sec.size(), o.proc));
  o.scale = choose_scale(params, o.header->bytes.data(), o.proc, nullptr);
  if (!std::isfinite(o.scale) || o.scale == 0.0) return std::nullopt;
  o.is_float = o.scale < 0;
  std::size_t points = get_u16(o.header->bytes.data() + 2, o.proc);
  if (auto u = as_count(params.number("POINT", "USED", 0, true))) points = *u;
  const std::size_t wb = o.is_float ? 4 : 2;
  if (points != rec.n_markers() || o.word4->bytes.size() != rec.n_frames * points * wb) return std::nullopt;
  if (rec.n_frames == 0) {
    if (!o.analog->bytes.empty()) return std::nullopt;
  } else {
    if (o.analog->bytes.size() % rec.n_frames != 0) return std::nullopt;
    o.analog_bytes_per_frame = o.analog->bytes.size() / rec.n_frames;
  }
  if (o.gap_xyz && o.gap_xyz->bytes.size() % (4 + 3 * wb) != 0) return std::nullopt;
  if (const std::string* z = rec.find_property("c3d.leading_zero_bytes")) {
    char* end = nullptr;
    const unsigned long long v = std::strtoull(z->c_str(), &end, 10);
    if (end == z->c_str() || v > (1u << 20)) return std::nullopt;
    o.zeros = static_cast<std::size_t>(v);
  }
  return o;
}

void rebuild(const Recording& rec, const Original& o, ByteSink& out) {
  const std::size_t points = rec.n_markers(), frames = rec.n_frames;
  const std::size_t wb = o.is_float ? 4 : 2, pb = 4 * wb, xyzb = 3 * wb;
  const std::size_t frame_bytes = points * pb + o.analog_bytes_per_frame;
  out.zeros(o.zeros);
  out.append(o.header->bytes);
  if (o.pre) out.append(o.pre->bytes);
  out.append(o.params->bytes);

  const std::vector<std::uint8_t> empty;
  const std::vector<std::uint8_t>& gx = o.gap_xyz ? o.gap_xyz->bytes : empty;
  const std::size_t rec_bytes = 4 + xyzb;
  std::size_t next_rec = 0;  // records are in ascending sample order
  auto record_index = [&](std::size_t r) {
    const std::uint8_t* p = &gx[r * rec_bytes];
    return static_cast<std::size_t>(p[0] | (p[1] << 8) | (p[2] << 16)) | (static_cast<std::size_t>(p[3]) << 24);
  };
  const std::size_t n_records = gx.size() / rec_bytes;

  std::uint8_t zero_word[4] = {0, 0, 0, 0};
  std::uint8_t flag_word[4] = {0, 0, 0, 0};
  if (o.is_float) {
    put_f32(zero_word, 0.0, o.proc);
    put_f32(flag_word, -1.0, o.proc);
  } else {
    put_i16(zero_word, 0, o.proc);
    put_i16(flag_word, -1, o.proc);
  }
  const double scale = o.scale;
  for (std::size_t f = 0; f < frames; ++f) {
    std::uint8_t* frame = out.take(frame_bytes);
    for (std::size_t m = 0; m < points; ++m) {
      const std::size_t s = f * points + m;
      std::uint8_t* p = frame + m * pb;
      const std::uint8_t* w = o.word4->bytes.data() + s * wb;
      const std::int32_t wv = word4_value(w, o.is_float, o.proc);
      while (next_rec < n_records && record_index(next_rec) < s) ++next_rec;
      const bool has_record = next_rec < n_records && record_index(next_rec) == s;
      const bool present = rec.valid[s] && std::isfinite(rec.xyz[s * 3]) && std::isfinite(rec.xyz[s * 3 + 1]) &&
                           std::isfinite(rec.xyz[s * 3 + 2]);
      if (present) {
        for (int a = 0; a < 3; ++a) {
          const double v = rec.xyz[s * 3 + a];
          if (o.is_float) {
            put_f32(p + a * 4, v, o.proc);
          } else {
            const double q = std::clamp(std::nearbyint(v / scale), -32768.0, 32767.0);
            put_i16(p + a * 2, static_cast<std::int16_t>(q), o.proc);
          }
        }
        std::memcpy(p + xyzb, wv >= 0 ? w : zero_word, wb);
      } else if (has_record) {
        std::memcpy(p, &gx[next_rec * rec_bytes + 4], xyzb);
        std::memcpy(p + xyzb, w, wb);
      } else {
        // X=Y=Z stay 0 (the frame was zero-filled)
        std::memcpy(p + xyzb, wv < 0 ? w : flag_word, wb);
      }
    }
    if (o.analog_bytes_per_frame)
      std::memcpy(frame + points * pb, o.analog->bytes.data() + f * o.analog_bytes_per_frame,
                  o.analog_bytes_per_frame);
  }
  if (o.trailing) out.append(o.trailing->bytes);
}

// ---- fresh Intel float file ----

constexpr Processor kIntel = Processor::intel;

void append_i16(std::vector<std::uint8_t>& v, int x) {
  std::uint8_t b[2];
  put_u16(b, static_cast<std::uint16_t>(x & 0xFFFF), kIntel);
  for (std::uint8_t c : b) v.push_back(c);  // (insert() trips a GCC 12 -Wstringop-overflow false positive)
}
void append_f32(std::vector<std::uint8_t>& v, double x) {
  std::uint8_t b[4];
  put_f32(b, x, kIntel);
  for (std::uint8_t c : b) v.push_back(c);
}

// Parameter records (FORMATS.md §1.4). Each record's offset-to-next is filled in; the last record gets 0.
class ParamWriter {
 public:
  void group(int id, const std::string& name, const std::string& desc) {
    begin(name, -id);
    out_.push_back(static_cast<std::uint8_t>(desc.size()));
    out_.insert(out_.end(), desc.begin(), desc.end());
  }
  // Returns the offset of the data in the section (including the 4-byte parameter header).
  std::size_t param(int group_id, const std::string& name, int type, const std::vector<int>& dims,
                    const std::vector<std::uint8_t>& data) {
    begin(name, group_id);
    out_.push_back(static_cast<std::uint8_t>(static_cast<std::int8_t>(type)));
    out_.push_back(static_cast<std::uint8_t>(dims.size()));
    for (int d : dims) out_.push_back(static_cast<std::uint8_t>(d));
    const std::size_t at = out_.size() + 4;
    out_.insert(out_.end(), data.begin(), data.end());
    out_.push_back(0);  // no description
    return at;
  }
  void i16(int g, const std::string& n, int v) {
    std::vector<std::uint8_t> d;
    append_i16(d, v);
    param(g, n, 2, {}, d);
  }
  void f32(int g, const std::string& n, double v) {
    std::vector<std::uint8_t> d;
    append_f32(d, v);
    param(g, n, 4, {}, d);
  }
  void text(int g, const std::string& n, const std::string& s) {
    param(g, n, -1, {static_cast<int>(s.size())}, std::vector<std::uint8_t>(s.begin(), s.end()));
  }
  // NAME, NAME2, ... each with at most 255 strings and under 32 KiB (§1.4).
  void strings(int g, const std::string& n, const std::vector<std::string>& values) {
    std::size_t len = 1;
    for (const auto& v : values) len = std::max(len, std::min<std::size_t>(v.size(), 255));
    const std::size_t per = std::max<std::size_t>(1, std::min<std::size_t>(255, 30000 / len));
    std::size_t k = 0;
    int part = 1;
    do {
      const std::size_t cnt = std::min(per, values.size() - k);
      std::vector<std::uint8_t> d;
      for (std::size_t i = 0; i < cnt; ++i) {
        std::string s = values[k + i].substr(0, len);
        s.resize(len, ' ');
        d.insert(d.end(), s.begin(), s.end());
      }
      param(g, part == 1 ? n : n + std::to_string(part), -1, {static_cast<int>(len), static_cast<int>(cnt)}, d);
      k += cnt;
      ++part;
    } while (k < values.size());
  }
  // The section: 4-byte header, records, zero padding to whole blocks.
  Result<std::vector<std::uint8_t>> finish(std::size_t* blocks) {
    if (last_ != npos) put_offset(last_, 0);
    std::vector<std::uint8_t> sec = {1, 0x50, 0, static_cast<std::uint8_t>(kIntel)};
    sec.insert(sec.end(), out_.begin(), out_.end());
    const std::size_t n = (sec.size() + 511) / 512;
    if (n > 255) return output_error("the C3D parameter section would need more than 255 blocks");
    sec.resize(n * 512, 0);
    sec[2] = static_cast<std::uint8_t>(n);
    *blocks = n;
    return sec;
  }
  bool ok() const { return ok_; }

 private:
  static constexpr std::size_t npos = static_cast<std::size_t>(-1);
  void begin(const std::string& name, int id) {
    if (last_ != npos) {
      const std::size_t off = out_.size() - last_;  // counted from the offset field itself
      if (off > 32767) ok_ = false;
      put_offset(last_, off);
    }
    out_.push_back(static_cast<std::uint8_t>(name.size()));
    out_.push_back(static_cast<std::uint8_t>(static_cast<std::int8_t>(id)));
    out_.insert(out_.end(), name.begin(), name.end());
    last_ = out_.size();
    out_.push_back(0);
    out_.push_back(0);
  }
  void put_offset(std::size_t at, std::size_t v) { put_u16(&out_[at], static_cast<std::uint16_t>(v), kIntel); }
  std::vector<std::uint8_t> out_;
  std::size_t last_ = npos;
  bool ok_ = true;
};

// Every error comes before the first byte goes to `out`.
Status fresh(const Recording& rec, ByteSink& out) {
  const std::size_t points = rec.n_markers(), frames = rec.n_frames;
  const std::string what = rec.source.file_name.empty() ? std::string("recording") : rec.source.file_name;
  if (points == 0) return output_error(what + ": a C3D file needs at least one marker");
  if (points > 65535) return output_error(what + ": too many markers for a C3D file (over 65535)");
  double max_abs = 0;
  for (std::size_t s = 0; s < frames * points; ++s)
    if (rec.valid[s])
      for (int a = 0; a < 3; ++a)
        if (std::isfinite(rec.xyz[s * 3 + a])) max_abs = std::max(max_abs, std::fabs(rec.xyz[s * 3 + a]));
  // §1.5: a float file's |scale| is still the residual scale: max coordinate / 32000.
  const double scale = max_abs > 0 ? -(max_abs / 32000.0) : -1.0;
  const std::int64_t first = std::max<std::int64_t>(rec.first_frame, 0);
  const std::int64_t last = first + static_cast<std::int64_t>(frames) - 1;
  const bool long_file = frames >= 65535 || last > 65535 || first > 65535;

  std::vector<const Event*> header_events, group_events;
  for (const auto& e : rec.events) (e.source == "header" && header_events.size() < 18 ? header_events : group_events)
      .push_back(&e);
  if (group_events.size() > 255) return output_error(what + ": more than 255 events for the C3D EVENT group");

  ParamWriter pw;
  pw.group(1, "POINT", "3-D point parameters");
  pw.i16(1, "USED", static_cast<int>(points));
  pw.f32(1, "SCALE", scale);
  pw.f32(1, "RATE", rec.rate_hz);
  std::vector<std::uint8_t> ds(2, 0);
  const std::size_t data_start_at = pw.param(1, "DATA_START", 2, {}, ds);
  pw.i16(1, "FRAMES", frames >= 65535 ? 65535 : static_cast<int>(frames));
  if (frames >= 65535) pw.f32(1, "LONG_FRAMES", static_cast<double>(frames));
  pw.strings(1, "LABELS", rec.marker_names);
  pw.strings(1, "DESCRIPTIONS", std::vector<std::string>(points, " "));
  pw.text(1, "UNITS", rec.units);
  pw.group(2, "ANALOG", "Analog data parameters");
  pw.i16(2, "USED", 0);
  pw.f32(2, "RATE", 0.0);
  if (long_file) {
    pw.group(3, "TRIAL", "Trial frame range");
    auto pair = [](std::int64_t v) {
      std::vector<std::uint8_t> d;
      append_i16(d, static_cast<int>(v & 0xFFFF));
      append_i16(d, static_cast<int>((v >> 16) & 0xFFFF));
      return d;
    };
    pw.param(3, "ACTUAL_START_FIELD", 2, {2}, pair(first));
    pw.param(3, "ACTUAL_END_FIELD", 2, {2}, pair(std::max(last, first)));
  }
  if (!group_events.empty()) {
    pw.group(4, "EVENT", "Events");
    pw.i16(4, "USED", static_cast<int>(group_events.size()));
    std::vector<std::string> labels, contexts;
    std::vector<std::uint8_t> times;
    for (const Event* e : group_events) {
      labels.push_back(e->label);
      contexts.push_back(e->context);
      const double minutes = std::floor(e->time_s / 60.0);
      append_f32(times, minutes);
      append_f32(times, e->time_s - minutes * 60.0);
    }
    pw.strings(4, "LABELS", labels);
    pw.strings(4, "CONTEXTS", contexts);
    pw.param(4, "TIMES", 4, {2, static_cast<int>(group_events.size())}, times);
  }
  if (!pw.ok()) return output_error(what + ": a C3D parameter is too large (over 32 KiB)");
  std::size_t blocks = 0;
  auto sec = pw.finish(&blocks);
  if (!sec) return output_error(what + ": " + sec.error().message);
  const std::size_t data_block = 2 + blocks;
  if (data_block > 65535) return output_error(what + ": the C3D parameter section is too large");
  put_u16(&sec.value()[data_start_at], static_cast<std::uint16_t>(data_block), kIntel);

  // Header (§1.3).
  std::vector<std::uint8_t> hdr(512, 0);
  hdr[0] = 2;
  hdr[1] = 0x50;
  auto w16 = [&](std::size_t byte, std::int64_t v) {
    put_u16(&hdr[byte], static_cast<std::uint16_t>(std::clamp<std::int64_t>(v, 0, 65535)), kIntel);
  };
  w16(2, static_cast<std::int64_t>(points));
  w16(4, 0);
  w16(6, first);
  w16(8, frames == 0 ? first : last);
  put_f32(&hdr[12], scale, kIntel);
  w16(16, static_cast<std::int64_t>(data_block));
  w16(18, 0);
  put_f32(&hdr[20], rec.rate_hz, kIntel);
  w16(298, 12345);  // 4-character event labels
  w16(300, static_cast<std::int64_t>(header_events.size()));
  for (std::size_t i = 0; i < header_events.size(); ++i) {
    put_f32(&hdr[304 + 4 * i], header_events[i]->time_s, kIntel);
    std::string l = header_events[i]->label.substr(0, 4);
    l.resize(4, ' ');
    std::memcpy(&hdr[396 + 4 * i], l.data(), 4);
  }

  out.append(hdr);
  out.append(*sec);
  std::uint8_t gap_word[4];
  put_f32(gap_word, -1.0, kIntel);
  for (std::size_t f = 0; f < frames; ++f) {
    std::uint8_t* frame = out.take(points * 16);
    for (std::size_t m = 0; m < points; ++m) {
      const std::size_t s = f * points + m;
      std::uint8_t* p = frame + m * 16;
      const bool present = rec.valid[s] && std::isfinite(rec.xyz[s * 3]) && std::isfinite(rec.xyz[s * 3 + 1]) &&
                           std::isfinite(rec.xyz[s * 3 + 2]);
      if (present) {
        for (int a = 0; a < 3; ++a) put_f32(p + 4 * a, rec.xyz[s * 3 + a], kIntel);  // word 4 stays 0.0f
      } else {
        std::memcpy(p + 12, gap_word, 4);  // X=Y=Z=0, word -1.0f (§1.5)
      }
    }
  }
  const std::size_t size = hdr.size() + sec->size() + frames * points * 16;
  out.zeros((size + 511) / 512 * 512 - size);  // whole blocks, as c3d.org files are
  return {};
}

}  // namespace

Status format_c3d(const Recording& rec, const std::function<void(std::string_view)>& write) {
  const std::string what = rec.source.file_name.empty() ? std::string("recording") : rec.source.file_name;
  std::string why;
  if (!recording_is_consistent(rec, &why)) return output_error(what + ": cannot write C3D: " + why);
  ByteSink out(write);
  if (auto o = original_layout(rec)) {
    rebuild(rec, *o, out);
  } else if (Status st = fresh(rec, out); !st) {
    return st;
  }
  out.flush();
  return {};
}

Result<std::vector<std::uint8_t>> format_c3d(const Recording& rec) {
  std::vector<std::uint8_t> bytes;
  const Status st = format_c3d(rec, [&](std::string_view piece) {
    bytes.insert(bytes.end(), reinterpret_cast<const std::uint8_t*>(piece.data()),
                 reinterpret_cast<const std::uint8_t*>(piece.data()) + piece.size());
  });
  if (!st) return st.error();
  return bytes;
}

double c3d_write_rounding(const Recording& rec) {
  const auto o = original_layout(rec);
  if (!o || o->is_float) return 0.0;
  return std::fabs(o->scale) / 2.0;
}

}  // namespace mocarc
