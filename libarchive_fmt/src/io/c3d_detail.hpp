// c3d_detail.hpp: private pieces shared by the C3D reader and writer (FORMATS.md §1).
// Processor-dependent number coding (§1.2), the parameter-section walker (§1.4) and the
// "layout" (where the data is and how each frame is built, §1.5) that both sides derive from
// the same header and parameter bytes, so that the writer rebuilds exactly what the reader saw.
#pragma once

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace mocarc::c3d_detail {

// Byte 4 of the first parameter block (FORMATS.md §1.2).
enum class Processor : std::uint8_t { intel = 84, dec = 85, mips = 86 };

inline const char* processor_name(Processor p) {
  switch (p) {
    case Processor::intel: return "intel";
    case Processor::dec: return "dec";
    case Processor::mips: return "mips";
  }
  return "unknown";
}

// ---- number coding (FORMATS.md §1.2). All functions take a pointer to at least 2 or 4 valid bytes. ----

inline std::uint16_t get_u16(const std::uint8_t* p, Processor proc) {
  if (proc == Processor::mips) return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
inline std::int16_t get_i16(const std::uint8_t* p, Processor proc) {
  return std::bit_cast<std::int16_t>(get_u16(p, proc));
}
inline void put_u16(std::uint8_t* p, std::uint16_t v, Processor proc) {
  if (proc == Processor::mips) {
    p[0] = static_cast<std::uint8_t>(v >> 8);
    p[1] = static_cast<std::uint8_t>(v & 0xFF);
  } else {
    p[0] = static_cast<std::uint8_t>(v & 0xFF);
    p[1] = static_cast<std::uint8_t>(v >> 8);
  }
}
inline void put_i16(std::uint8_t* p, std::int16_t v, Processor proc) { put_u16(p, std::bit_cast<std::uint16_t>(v), proc); }

// DEC (VAX F-float): 16-bit little-endian words, the first holding sign, 8-bit exponent (bias 128) and the
// high 7 mantissa bits; value = (0.5 + m/2^24) * 2^(e-128). Exponent 0 is zero (sign 1 would be VAX's
// "reserved operand": read as NaN). Decoded straight into double, which holds every F-float exactly,
// so encode(decode(bytes)) gives the bytes back for every non-zero-exponent pattern (§1.2: py-c3d's IEEE
// route is inexact for exponents < 2; this one is not).
inline double dec_to_double(const std::uint8_t* p) {
  const std::uint32_t hi = static_cast<std::uint32_t>(p[0] | (p[1] << 8));
  const std::uint32_t lo = static_cast<std::uint32_t>(p[2] | (p[3] << 8));
  const std::uint32_t bits = (hi << 16) | lo;
  const int exponent = static_cast<int>((bits >> 23) & 0xFF);
  const bool negative = (bits >> 31) != 0;
  if (exponent == 0) return negative ? std::nan("") : 0.0;
  const double mantissa = 1.0 + static_cast<double>(bits & 0x7FFFFF) / 8388608.0;  // 1.m
  const double v = std::ldexp(mantissa, exponent - 129);
  return negative ? -v : v;
}

inline void double_to_dec(double v, std::uint8_t* p) {
  std::uint32_t bits = 0;
  if (std::isnan(v)) {
    bits = 0x80000000u;  // reserved operand
  } else if (v != 0.0) {
    const bool negative = v < 0;
    int k = 0;
    double f = std::frexp(std::fabs(v), &k);  // f in [0.5, 1)
    // round the 24-bit mantissa (hidden bit included)
    double m = std::nearbyint(std::ldexp(f, 24));
    if (m >= 16777216.0) {
      m /= 2;
      ++k;
    }
    int exponent = k + 128;
    std::uint32_t mant = static_cast<std::uint32_t>(m) & 0x7FFFFF;
    if (exponent <= 0) {  // underflow: zero
      bits = 0;
    } else {
      if (exponent > 255 || std::isinf(v)) {  // overflow: largest magnitude
        exponent = 255;
        mant = 0x7FFFFF;
      }
      bits = (negative ? 0x80000000u : 0u) | (static_cast<std::uint32_t>(exponent) << 23) | mant;
    }
  }
  const std::uint32_t hi = bits >> 16, lo = bits & 0xFFFF;
  p[0] = static_cast<std::uint8_t>(hi & 0xFF);
  p[1] = static_cast<std::uint8_t>(hi >> 8);
  p[2] = static_cast<std::uint8_t>(lo & 0xFF);
  p[3] = static_cast<std::uint8_t>(lo >> 8);
}

// A float32 as stored by `proc`, widened to double (exact).
inline double get_f32(const std::uint8_t* p, Processor proc) {
  if (proc == Processor::dec) return dec_to_double(p);
  std::uint32_t u = 0;
  if (proc == Processor::mips)
    u = (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
  else
    u = p[0] | (std::uint32_t{p[1]} << 8) | (std::uint32_t{p[2]} << 16) | (std::uint32_t{p[3]} << 24);
  return static_cast<double>(std::bit_cast<float>(u));
}

inline void put_f32(std::uint8_t* p, double v, Processor proc) {
  if (proc == Processor::dec) {
    double_to_dec(v, p);
    return;
  }
  const std::uint32_t u = std::bit_cast<std::uint32_t>(static_cast<float>(v));
  if (proc == Processor::mips) {
    p[0] = static_cast<std::uint8_t>(u >> 24);
    p[1] = static_cast<std::uint8_t>((u >> 16) & 0xFF);
    p[2] = static_cast<std::uint8_t>((u >> 8) & 0xFF);
    p[3] = static_cast<std::uint8_t>(u & 0xFF);
  } else {
    p[0] = static_cast<std::uint8_t>(u & 0xFF);
    p[1] = static_cast<std::uint8_t>((u >> 8) & 0xFF);
    p[2] = static_cast<std::uint8_t>((u >> 16) & 0xFF);
    p[3] = static_cast<std::uint8_t>(u >> 24);
  }
}

// The 4th word of a point as the recommended reader rule reads it (FORMATS.md §1.5):
// integer storage w = int16; float storage w = (int32) lround(float). A non-finite word counts as negative.
inline std::int32_t word4_value(const std::uint8_t* p, bool is_float, Processor proc) {
  if (!is_float) return get_i16(p, proc);
  const double f = get_f32(p, proc);
  if (!std::isfinite(f)) return -1;
  if (f <= -2147483648.0) return std::numeric_limits<std::int32_t>::min();
  if (f >= 2147483647.0) return std::numeric_limits<std::int32_t>::max();
  return static_cast<std::int32_t>(std::lround(f));
}

// ---- parameter section (FORMATS.md §1.4) ----

struct Param {
  std::string group;  // upper-case group name ("" if its group record is missing)
  std::string name;   // upper-case
  int type = 0;       // -1 char, 1 byte, 2 int16, 4 float32
  std::vector<int> dims;
  std::size_t data_offset = 0;  // into the parameter-section bytes
  std::size_t data_size = 0;    // prod(dims) * |type|, checked to lie inside the section
};

struct ParamSection {
  Processor proc = Processor::intel;
  std::vector<Param> params;
  std::vector<std::string> groups;  // group names found, upper-case
  std::vector<std::string> notes;   // oddities met while walking the records
};

// Walks the records of `sec` (the section starting at its 4-byte header), at most `limit` bytes.
// Never reads outside [0, min(limit, sec.size())).
ParamSection parse_param_section(const std::vector<std::uint8_t>& sec, std::size_t limit, Processor proc);

// Typed access to parameters; all bounds-checked against the section bytes.
class Params {
 public:
  Params(const std::vector<std::uint8_t>& bytes, ParamSection ps) : bytes_(bytes), ps_(std::move(ps)) {}
  const Param* find(const std::string& group, const std::string& name) const;
  bool has_group(const std::string& group) const;
  // Element i as a number (int16 read signed unless as_unsigned; byte unsigned; float as is).
  std::optional<double> number(const Param& p, std::size_t i = 0, bool as_unsigned = false) const;
  std::optional<double> number(const std::string& g, const std::string& n, std::size_t i = 0,
                               bool as_unsigned = false) const;
  // A char parameter as strings (dims[0] = length, the rest = count), right-trimmed. A 1-D or scalar
  // char parameter is one string.
  std::vector<std::string> strings(const Param& p) const;
  std::vector<std::string> strings(const std::string& g, const std::string& n) const;
  // NAME, NAME2, NAME3, ... concatenated (FORMATS.md §1.4: more than 255 entries).
  std::vector<std::string> strings_continued(const std::string& g, const std::string& n) const;
  std::size_t count(const Param& p) const;  // number of elements
  const ParamSection& section() const { return ps_; }

 private:
  const std::vector<std::uint8_t>& bytes_;
  ParamSection ps_;
};

// ---- layout: everything the data section's coding depends on ----

struct Layout {
  std::size_t leading_zeros = 0;   // zero bytes before the header (§1.1)
  std::size_t param_offset = 0;    // file offset of the parameter section
  std::size_t data_offset = 0;     // file offset of the data section
  Processor proc = Processor::intel;
  bool is_float = false;
  double scale = 1.0;              // POINT:SCALE as used (parameter, else header)
  std::size_t points = 0;          // POINT:USED
  std::size_t analog_bytes_per_frame = 0;
  std::size_t analog_used = 0;
  std::size_t analog_samples_per_frame = 0;
  double analog_rate = 0.0;
  std::size_t point_bytes() const { return is_float ? 16 : 8; }
  std::size_t word_bytes() const { return is_float ? 4 : 2; }
  std::size_t frame_bytes() const { return points * point_bytes() + analog_bytes_per_frame; }
};

// POINT:SCALE as the reader uses it: the parameter when present and finite, else header words 7-8 (§1.5:
// the parameters win). `header` is the 512-byte header block.
double choose_scale(const Params& params, const std::uint8_t* header, Processor proc, bool* from_params);

// The largest magnitude a parameter value may have to be converted to an integer type (2^53: every integer up
// to it is exact in a double). A float parameter can hold anything (NaN, -3, 4.7e22), and converting such a
// value to an integer type is undefined behaviour (found by fuzz_c3d).
inline constexpr double kMaxIntegerParam = 9007199254740992.0;

// A parameter value used as a count or a block number: nullopt unless finite and in [0, kMaxIntegerParam]; a
// fraction is truncated, as before.
inline std::optional<std::size_t> as_count(std::optional<double> v) {
  if (!v || !std::isfinite(*v) || *v < 0 || *v > kMaxIntegerParam) return std::nullopt;
  return static_cast<std::size_t>(*v);
}

// Trims spaces, NULs, tabs and CR/LF on the right.
inline std::string rtrim(std::string s) {
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0' || s.back() == '\t' || s.back() == '\r' ||
                        s.back() == '\n'))
    s.pop_back();
  return s;
}

}  // namespace mocarc::c3d_detail
