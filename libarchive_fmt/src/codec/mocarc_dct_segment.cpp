// mocarc-dct segment bitstream: header bytes, binarisation and contexts (spec/CODEC-mocarc-dct.md §3–§7).
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <immintrin.h>
#include <optional>
#include <string>

#include "codec/mocarc_dct_format.hpp"
#include "codec/clones.hpp"
#include "codec/mocarc_dct_init.hpp"
#include "codec/mocarc_dct_rc.hpp"

namespace mocarc::detail::dct {

static_assert(sizeof(Models) == sizeof(kInitProbs), "Models and its initial table (spec Appendix C, versions 4 to 7) must agree");
constexpr bool init_probs_in_range() {
  for (std::uint16_t p : kInitProbs)
    if (p < 31 || p > 2017) return false;
  return true;
}
static_assert(init_probs_in_range(), "the range decoders renormalise once per bit: they need initial probabilities in [31, 2017]");

static_assert(sizeof(ModelsV3) == sizeof(kInitProbsV3), "ModelsV3 and version 3's initial table must agree");
void ModelsV3::reset() { std::memcpy(static_cast<void*>(this), kInitProbsV3, sizeof(kInitProbsV3)); }

void Models::reset() {
  // Every segment (versions 4 to 7) starts from the fixed table of spec Appendix C (§5.2, §9).
  std::memcpy(static_cast<void*>(this), kInitProbs, sizeof(kInitProbs));
}

static_assert(sizeof(ModelsV8) == sizeof(kInitProbsV8), "ModelsV8 and its initial table (spec Appendix A) must agree");
constexpr bool init_probs_v8_in_range() {
  for (std::uint16_t p : kInitProbsV8)
    if (p < 31 || p > 2017) return false;
  return true;
}
static_assert(init_probs_v8_in_range(), "the range decoders renormalise once per bit: they need initial probabilities in [31, 2017]");
void ModelsV8::reset() { std::memcpy(static_cast<void*>(this), kInitProbsV8, sizeof(kInitProbsV8)); }

template <class M>
void CorrectionModels::save(const M& m) {
  std::memcpy(ncorr, m.ncorr, sizeof ncorr);
  std::memcpy(gap, m.gap, sizeof gap);
  std::memcpy(cmag, m.cmag, sizeof cmag);
  std::memcpy(csign, m.csign, sizeof csign);
  std::memcpy(gap_run, m.gap_run, sizeof gap_run);
}
template <class M>
void CorrectionModels::load(M& m) const {
  std::memcpy(m.ncorr, ncorr, sizeof ncorr);
  std::memcpy(m.gap, gap, sizeof gap);
  std::memcpy(m.cmag, cmag, sizeof cmag);
  std::memcpy(m.csign, csign, sizeof csign);
  std::memcpy(m.gap_run, gap_run, sizeof gap_run);
}
template void CorrectionModels::save(const Models&);
template void CorrectionModels::save(const ModelsV8&);
template void CorrectionModels::load(Models&) const;
template void CorrectionModels::load(ModelsV8&) const;

std::size_t transform_length(std::size_t n) {
  for (std::size_t m = std::max<std::size_t>(n, 1);; ++m)
    if (is_transform_length(m)) return m;
}

double segment_bound(double base_bound, unsigned bound_shift) {
  return base_bound * std::exp2(-static_cast<double>(bound_shift) / 8.0);
}
double segment_step(double bound, unsigned step_code) {
  return bound * std::exp2((static_cast<double>(step_code) - kStepCodeBias) / 16.0);
}

namespace {

unsigned bit_length(std::uint64_t v) { return static_cast<unsigned>(std::bit_width(v)); }

// spec §5.4: adaptive Elias-gamma code of v >= 1 with prefix models m[0..63]. Coder: RangeEncoder, or the
// model-bit counter of count_model_bits.
template <class Coder>
[[gnu::always_inline]] inline void put_gamma(Coder& rc, std::uint16_t* m, std::uint64_t v) {
  const unsigned len = bit_length(v);  // 1..64
  for (unsigned i = 0; i + 1 < len; ++i) rc.encode_bit(m[i], 1);
  if (len < kGammaLen) rc.encode_bit(m[len - 1], 0);
  rc.encode_direct(v, len - 1);  // the leading 1 is implied
}
// An adaptive bit used as data: without a branch on it where the decoder can (version 6 on).
template <class Decoder>
[[gnu::always_inline]] inline unsigned data_bit(Decoder& rc, std::uint16_t& p) {
  if constexpr (requires { rc.decode_bit_select(p); }) return rc.decode_bit_select(p);
  else return rc.decode_bit(p);
}
template <class Decoder>
[[gnu::always_inline]] inline bool get_gamma(Decoder& rc, std::uint16_t* m, std::uint64_t& v) {
  unsigned len = 1;
  while (len < kGammaLen && rc.decode_bit(m[len - 1]) == 1) ++len;
  const std::uint64_t low = rc.decode_direct(len - 1);
  v = (len == 64 ? 0 : (std::uint64_t{1} << (len - 1))) | low;
  if (len == 64) v |= std::uint64_t{1} << 63;
  return !rc.overrun();
}
template <class Decoder>
[[gnu::always_inline]] inline bool get_gamma_msb(Decoder& rc, std::uint16_t* m, std::uint16_t* msb, std::uint64_t& v) {
  unsigned len = 1;
  while (len < kGammaLen && rc.decode_bit(m[len - 1]) == 1) ++len;
  if (len == 1) {
    v = 1;
    return !rc.overrun();
  }
  const std::uint64_t top = rc.decode_bit(msb[std::min(len, kMsbLengths - 1)]);
  const std::uint64_t low = rc.decode_direct(len - 2);
  v = (len == 64 ? 0 : (std::uint64_t{1} << (len - 1))) | (top << (len - 2)) | low;
  if (len == 64) v |= std::uint64_t{1} << 63;
  return !rc.overrun();
}

// spec §3.1: unsigned LEB128, 7 bits per byte, least significant group first, at most kMaxLeb128Bytes bytes.
void put_leb128(std::vector<std::uint8_t>& out, std::uint64_t u) {
  do {
    out.push_back(static_cast<std::uint8_t>((u & 0x7F) | (u > 0x7F ? 0x80 : 0)));
    u >>= 7;
  } while (u != 0);
}
// Reads one at bytes[pos...] and moves pos past it; empty if it is damaged (runs past the end or past
// kMaxLeb128Bytes) or not minimal (a last byte 0x00 after the first), with what.
std::optional<std::uint64_t> get_leb128(std::span<const std::uint8_t> bytes, std::size_t& pos, std::string& what) {
  std::uint64_t u = 0;
  for (unsigned i = 0;; ++i) {
    if (i == kMaxLeb128Bytes || pos >= bytes.size()) {
      what = "is damaged";
      return std::nullopt;
    }
    const std::uint8_t byte = bytes[pos++];
    u |= std::uint64_t{byte & 0x7Fu} << (7 * i);
    if ((byte & 0x80) == 0) {
      if (i > 0 && byte == 0) {
        what = "is not minimal";
        return std::nullopt;
      }
      return u;
    }
  }
}

// -a if neg else a (a < 2^62), without a branch: the signs are coin flips, and GCC branches on a sign that comes from
// the raw stream (callgrind, choreonet/14 at 0.1 mm: 1.22 M -> 0.91 M mispredicted branches (simulated) in the bench's decode).
[[gnu::always_inline]] inline std::int64_t with_sign(std::uint64_t a, bool neg) {
  const std::int64_t m = -static_cast<std::int64_t>(neg);
  return (static_cast<std::int64_t>(a) ^ m) - m;
}

// spec §4 step 6: sign model of a correction d >= 1 frames after the previous one.
inline unsigned sign_distance(std::uint64_t d) { return d >= 3 ? 2u : static_cast<unsigned>(d - 1); }

constexpr std::uint64_t kMaxMagnitude = std::uint64_t{1} << 62;  // spec §4: |values| < 2^62

std::uint64_t magnitude(std::int64_t v) {
  return v < 0 ? static_cast<std::uint64_t>(-(v + 1)) + 1 : static_cast<std::uint64_t>(v);
}

}  // namespace

namespace {

// spec §4 step 2: the DC q0 (and a time-domain segment's Q[0], §3.5): a bit with model dc_zero (1 = non-zero),
// then the sign (direct) and |q0| by adaptive gamma with models dc.
template <class Coder>
[[gnu::always_inline]] inline void put_dc(Coder& rc, ModelsV8& m, std::int64_t q0) {
  rc.encode_bit(m.dc_zero[0], q0 != 0);
  if (q0 != 0) {
    rc.encode_direct(q0 < 0, 1);
    put_gamma(rc, m.dc, magnitude(q0));
  }
}

// spec §6.2 (version 8): value q as a tree symbol of context ctx: S's kTreeLevels bits from the root, then the
// escape (its row by the context sum), the sign, the bits below L - 2.
template <class Coder>
[[gnu::always_inline]] inline void put_tree_value(Coder& rc, ModelsV8& m, unsigned ctx, std::uint64_t sum, std::int64_t q) {
  const std::uint64_t a = magnitude(q);
  unsigned L = 0;
  const unsigned S = tree_symbol(a, L);
  std::uint16_t* tm = m.tree[ctx];
  // level l's node is 2^l - 1 + (S's first l bits), its decision S's bit l from the top
#pragma GCC unroll 4
  for (unsigned l = 0; l < kTreeLevels; ++l)
    rc.encode_bit(tm[(1u << l) - 1 + (S >> (kTreeLevels - l))], (S >> (kTreeLevels - 1 - l)) & 1);
  if (S >= 2 * kTreeEscapeLength - 2) put_gamma(rc, m.esc[rest_row(sum)], L - kTreeEscapeLength + 1);
  if (a != 0) rc.encode_direct(q < 0, 1);
  if (L >= 2) rc.encode_direct(a, L - 2);
}

// spec §4-§6: the symbols of a segment's body, through the range coder (write_segment) or the counter of
// count_model_bits (version 8, the one mocarc writes).
template <class Coder>
[[gnu::always_inline]] inline void code_symbols(const SegmentSymbols& s, std::size_t N, ModelsV8& m, Coder& rc) {
  const std::size_t K = s.coefficients.size();
  put_gamma(rc, m.count, K + 1);  // spec §6: K in [0, n]
  if (K >= 1) {
    put_dc(rc, m, s.coefficients[0]);
  }
  std::uint64_t prev1 = 0, prev2 = 0, prev3 = 0, prev4 = 0;  // |q_{k-1}| ... |q_{k-4}|, DC excluded (spec §6.1)
  TreeBandWalk bands(N);
  for (std::size_t k = 1; k < K; ++k) {
    const std::int64_t q = s.coefficients[k];
    const std::uint64_t sum = context_sum(prev1, prev2, prev3, prev4);
    const std::uint64_t a = magnitude(q);
    put_tree_value(rc, m, tree_context(bands.at(k), sum), sum, q);
    prev4 = prev3;
    prev3 = prev2;
    prev2 = prev1;
    prev1 = std::min<std::uint64_t>(a, 1u << 20);
  }
  put_gamma(rc, m.ncorr, s.corrections.size() + 1);
  // spec §4 step 6: corrections cluster (31 % follow one at the previous frame) and their signs correlate
  // (same sign at distance 1 in 79 %, opposite at distance 2 in 86 %): gap models by whether the previous
  // correction followed its predecessor, sign relative to the previous correction's by distance.
  std::uint64_t next = 0;  // first frame a correction may be at
  bool run = false;        // the previous correction's gap was 0 and it was not the first
  for (std::size_t i = 0; i < s.corrections.size(); ++i) {
    const auto [frame, v] = s.corrections[i];
    const std::uint64_t g = frame - next;
    put_gamma(rc, run ? m.gap_run : m.gap, g + 1);
    if (i == 0) {
      rc.encode_direct(v < 0, 1);
    } else {
      const auto [pframe, pv] = s.corrections[i - 1];
      rc.encode_bit(m.csign[sign_distance(frame - pframe)], (v < 0) != (pv < 0));
    }
    put_gamma(rc, m.cmag, magnitude(v));
    run = i > 0 && g == 0;
    next = std::uint64_t{frame} + 1;
  }
}

// count_model_bits' coder: counts each adaptive decision by model index; direct bits are not modelled.
struct ModelBitCounter {
  const std::uint16_t* base;
  std::span<std::array<std::uint64_t, 2>> counts;
  std::size_t skip_from = 0, skip_to = 0;  // model indices [skip_from, skip_to) not counted
  void encode_bit(std::uint16_t& p, unsigned bit) {
    const auto i = static_cast<std::size_t>(&p - base);
    if (i < skip_from || i >= skip_to) ++counts[i][bit != 0];
  }
  void encode_direct(std::uint64_t, unsigned) {}
};
// direct_bits' coder: counts the direct bits only.
struct DirectBitCounter {
  std::size_t bits = 0;
  void encode_bit(std::uint16_t&, unsigned) {}
  void encode_direct(std::uint64_t, unsigned n_bits) { bits += n_bits; }
};

}  // namespace


namespace {
// spec §3.2: the range-coded part, then the raw part's bytes from its last to its first (the decoder reads the raw
// part backwards from the segment's end).
void append_body(RangeEncoder& rc, std::vector<std::uint8_t>& out) {
  const std::vector<std::uint8_t>& range_part = rc.finish();
  const std::vector<std::uint8_t>& raw_part = rc.raw();
  out.insert(out.end(), range_part.begin(), range_part.end());
  out.insert(out.end(), raw_part.rbegin(), raw_part.rend());
}
}  // namespace

MOCARC_CLONES void write_segment(const SegmentSymbols& s, std::size_t n, std::vector<std::uint8_t>& out, const CorrectionModels* init,
                   CorrectionModels* final_models) {
  // spec §3: the header byte, bound_shift and step_code unless they are 0 and the default, the reference channel
  // (LEB128) and, when its weight has no code, the weight byte.
  const bool explicit_step = s.bound_shift != 0 || s.step_code != kDefaultStepCode;
  // Version 7: a second reference (with a first one) sets header bit 3 and follows as its channel (LEB128) and
  // its weight (a two's-complement byte).
  const unsigned wc = s.reference == kNoReference ? 0 : weight_code(s.weight);
  const bool second = s.reference != kNoReference && s.reference2 != kNoReference;
  out.push_back(static_cast<std::uint8_t>((explicit_step ? kHeaderExplicitStep : 0) | (second ? kHeaderSecondReference : 0) |
                                         (s.dependent ? kHeaderDependent : 0) | wc));
  if (explicit_step) {
    out.push_back(static_cast<std::uint8_t>(s.bound_shift));
    out.push_back(static_cast<std::uint8_t>(s.step_code));
  }
  if (s.reference != kNoReference) put_leb128(out, s.reference);
  if (wc == kWeightByteCode) out.push_back(static_cast<std::uint8_t>(s.weight));
  if (second) {
    put_leb128(out, s.reference2);
    out.push_back(static_cast<std::uint8_t>(static_cast<std::int8_t>(s.weight2)));
  }
  ModelsV8 m;
  m.reset();
  if (init) init->load(m);
  RangeEncoder rc;
  code_symbols(s, transform_length(n), m, rc);
  if (final_models) final_models->save(m);
  append_body(rc, out);
}

namespace {

// spec §3.5.2 (version 12): the residual r of the value u a Rice code holds (zigzag's inverse); |r| = (u + 1) / 2.
inline std::int64_t unzigzag(std::uint64_t u) {
  return static_cast<std::int64_t>(u >> 1) ^ -static_cast<std::int64_t>(u & 1);
}

// spec §3.5.2 (version 12): bits into a body from its first byte on, each byte's most significant bit first. The
// bits not yet whole bytes sit at the top of a 64-bit word, which every put stores whole (8 bytes, big-endian)
// before moving on by the bytes it completed: no branch on the data. The bytes go to a buffer of this thread
// sized for the worst case (a body of n values takes at most 11 n + 16 bytes, and a put writes 8 bytes ahead).
class ForwardBitWriter {
 public:
  explicit ForwardBitWriter(std::size_t n_values) : buf_(buffer()) {
    const std::size_t need = 11 * n_values + 32;
    if (buf_.size() < need) buf_.resize(need);
    p_ = buf_.data();
  }
  // The low n bits of v (v < 2^n), 1 <= n <= 56: fewer than 8 bits are held between calls.
  [[gnu::always_inline]] void put(std::uint64_t v, unsigned n) {
    acc_ |= v << (64 - held_ - n);
    held_ += n;
    std::uint64_t w = acc_;
    if constexpr (std::endian::native == std::endian::little) w = __builtin_bswap64(w);
    std::memcpy(p_, &w, 8);
    p_ += held_ >> 3;
    acc_ <<= held_ & ~7u;
    held_ &= 7;
  }
  void put_long(std::uint64_t v, unsigned n) {  // n <= 128, v < 2^min(n, 64)
    for (; n > 64; n -= std::min(n - 64, 32u)) put(0, std::min(n - 64, 32u));  // the zeros above v's 64 bits
    if (n > 32) {
      put(v >> 32, n - 32);
      v &= 0xFFFFFFFFu;
      n = 32;
    }
    if (n > 0) put(v, n);
  }
  // The bytes written (the last one's unused bits 0: put stored them as 0), appended to out.
  void finish(std::vector<std::uint8_t>& out) {
    out.insert(out.end(), buf_.data(), p_ + (held_ != 0 ? 1 : 0));
  }

 private:
  static std::vector<std::uint8_t>& buffer() {
    thread_local std::vector<std::uint8_t> b;
    return b;
  }
  std::vector<std::uint8_t>& buf_;
  std::uint8_t* p_;
  std::uint64_t acc_ = 0;
  unsigned held_ = 0;
};

// spec §3.5.2 (version 12): the residual of context sum `sum` as its Rice code: with k = kTimeRiceK[row(sum)] and
// q = u >> k, q zero bits, a one bit and u's low k bits when q < kTimeEscapeZeros; else kTimeEscapeZeros zero bits,
// u's bit length L in 6 bits and u's L - 1 bits below its leading one.
[[gnu::always_inline]] inline void rice_code(std::uint64_t u, std::uint64_t sum, ForwardBitWriter& w) {
  const unsigned k = kTimeRiceK[rest_row(sum)];
  const std::uint64_t q = u >> k;
  if (q < kTimeEscapeZeros) [[likely]] {
    w.put((std::uint64_t{1} << k) | (u & ((std::uint64_t{1} << k) - 1)), static_cast<unsigned>(q) + 1 + k);
  } else {
    const unsigned L = static_cast<unsigned>(std::bit_width(u));
    w.put(L, kTimeEscapeZeros + kTimeEscapeLengthBits);
    w.put_long(u - (std::uint64_t{1} << (L - 1)), L - 1);
  }
}

}  // namespace

MOCARC_CLONES void write_time_segment(unsigned bound_shift, std::span<const std::int64_t> Q, bool rice,
                                      std::vector<std::uint8_t>& out) {
  // spec §3.5: the header byte (bit 5: a Rice-coded body), bound_shift unless it is 0.
  out.push_back(static_cast<std::uint8_t>(kHeaderTimeDomain | (rice ? kHeaderRice : 0) |
                                          (bound_shift != 0 ? kHeaderExplicitStep : 0)));
  if (bound_shift != 0) out.push_back(static_cast<std::uint8_t>(bound_shift));
  std::uint64_t prev1 = 0, prev2 = 0, prev3 = 0, prev4 = 0;
  if (!rice) {  // spec §3.5.1
    ModelsV8 m;
    m.reset();
    RangeEncoder rc;
    put_dc(rc, m, Q.empty() ? 0 : Q[0]);
    for (std::size_t t = 1; t < Q.size(); ++t) {
      const std::int64_t r = time_residual(Q, t);
      const std::uint64_t sum = context_sum(prev1, prev2, prev3, prev4);
      put_tree_value(rc, m, tree_context(kTreeBandGroups - 1, sum), sum, r);
      prev4 = prev3;
      prev3 = prev2;
      prev2 = prev1;
      prev1 = std::min<std::uint64_t>(magnitude(r), 1u << 20);
    }
    append_body(rc, out);
    return;
  }
  ForwardBitWriter w(Q.size());  // spec §3.5.2
  const std::uint64_t v0 = zigzag(Q.empty() ? 0 : Q[0]) + 1;
  w.put_long(v0, 2 * static_cast<unsigned>(std::bit_width(v0)) - 1);  // z zeros, then v0's z + 1 bits
  for (std::size_t t = 1; t < Q.size(); ++t) {
    const std::int64_t r = time_residual(Q, t);
    rice_code(zigzag(r), context_sum(prev1, prev2, prev3, prev4), w);
    prev4 = prev3;
    prev3 = prev2;
    prev2 = prev1;
    prev1 = std::min<std::uint64_t>(magnitude(r), 1u << 20);
  }
  w.finish(out);
}

void write_copy_segment(std::size_t source, std::vector<std::uint8_t>& out) {
  out.push_back(kCopySegment);  // spec §3.4
  put_leb128(out, source);
}

void count_model_bits(const SegmentSymbols& s, std::size_t n, std::span<std::array<std::uint64_t, 2>> counts,
                      bool count_corrections) {
  ModelsV8 m;
  m.reset();
  const auto* base = reinterpret_cast<const std::uint16_t*>(&m);
  ModelBitCounter c{base, counts};
  if (!count_corrections) {  // ncorr ... gap_run: one run of the flat order (spec §5.2)
    c.skip_from = static_cast<std::size_t>(m.ncorr - base);
    c.skip_to = static_cast<std::size_t>(m.gap_run + kGammaLen - base);
  }
  code_symbols(s, transform_length(n), m, c);
}

std::size_t direct_bits(const SegmentSymbols& s) {
  ModelsV8 m;
  m.reset();
  DirectBitCounter c;
  code_symbols(s, kDefaultBlockFrames, m, c);  // the direct bits do not depend on the contexts
  return c.bits;
}

namespace {

// The contexts of the coefficient magnitudes (spec §6.1, §9): versions 4 to 7's, and version 3's for its archives.
struct ContextsV4 {
  static constexpr bool kTree = false;
  static constexpr unsigned kN = kClasses;
  static unsigned cls(std::uint64_t sum) { return magnitude_class(sum); }
  template <class Decoder>
  [[gnu::always_inline]] static bool rest(Decoder& rc, Models& m, std::uint64_t sum, unsigned, std::uint64_t& v) {
    const unsigned row = rest_row(sum);
    return get_gamma_msb(rc, m.rest[row], m.rest_msb[row], v);
  }
};
struct ContextsV3 {
  static constexpr bool kTree = false;
  static constexpr unsigned kN = kClassesV3;
  static unsigned cls(std::uint64_t sum) { return magnitude_class_v3(sum); }
  template <class Decoder>
  [[gnu::always_inline]] static bool rest(Decoder& rc, ModelsV3& m, std::uint64_t, unsigned cls, std::uint64_t& v) {
    return get_gamma(rc, m.rest[cls], v);
  }
};

// Version 8 (spec §6.2): the coefficients as tree symbols (read_body's first loop).
struct ContextsV8 {
  static constexpr bool kTree = true;
};

// spec §4 step 2: the DC (a time-domain segment's Q[0] too, §3.5) with models dc_zero and dc; false if out of range.
// Every model table has its dc_zero and dc (versions 3 to 11).
template <class Decoder>
[[gnu::always_inline]] inline bool get_dc(Decoder& rc, std::uint16_t* dc_zero, std::uint16_t* dc, std::int64_t& q0) {
  q0 = 0;
  if (!rc.decode_bit(dc_zero[0])) return true;
  const bool neg = rc.decode_direct(1) != 0;
  std::uint64_t v = 0;
  if (!get_gamma(rc, dc, v) || v >= kMaxMagnitude) return false;
  q0 = with_sign(v, neg);
  return true;
}

// spec §6.2 (version 8): one value coded as a tree symbol of context ctx (sum: its context sum, for the escape's
// row), then an escape's length, the sign and the bits below the leading two: its magnitude a and value q. False if
// the escape is out of range.
template <class Decoder>
[[gnu::always_inline]] inline bool get_tree_value(Decoder& rc, ModelsV8& m, unsigned ctx, std::uint64_t sum, std::uint64_t& a,
                                                  std::int64_t& q) {
  const unsigned S = rc.template decode_tree<kTreeLevels>(m.tree[ctx]);
  bool neg = false;
  if (S >= 2 * kTreeEscapeLength - 2) [[unlikely]] {
    // L = 7 + v; |q| < 2^62 needs L <= 62
    std::uint64_t v = 0;
    if (!get_gamma(rc, m.esc[rest_row(sum)], v) || v > 62 - (kTreeEscapeLength - 1)) return false;
    const unsigned L = kTreeEscapeLength - 1 + static_cast<unsigned>(v);
    neg = rc.decode_direct(1) != 0;
    a = (std::uint64_t{2} << (L - 2)) | (std::uint64_t{S & 1u} << (L - 2)) | rc.decode_direct(L - 2);
  } else {
    // S = 0, 1: |q| = S; S = 2 + 2 (L - 2) + msb for 2 <= L <= 7
    neg = rc.decode_direct_short(S != 0 ? 1u : 0u) != 0;
    const unsigned nlow = S >= 2 ? (S >> 1) - 1 : 0u;
    const std::uint64_t low = rc.decode_direct_short(nlow);
    a = S >= 2 ? (std::uint64_t{2} << nlow) | (std::uint64_t{S & 1u} << nlow) | low : S;
  }
  q = with_sign(a, neg);
  return true;
}

// spec §3.5.1 (versions 11 and 12): a range-coded time-domain body: Q[0] as the DC of §4 step 2, then r[t] for t = 1 .. n-1 as tree
// values of band group 7 whose context sums are over the previous |r|; s.coefficients gets Q[t] = 2 Q[t-1] - Q[t-2]
// + r[t] (Q[-1] = Q[0]), |Q| < 2^62. Its end as §4 step 7.
template <class Decoder>
MOCARC_CLONES Status read_time_body(Decoder rc, std::size_t n, SegmentSymbols& s, ModelsV8& m) {
  std::int64_t q0 = 0;
  if (!get_dc(rc, m.dc_zero, m.dc, q0)) return verification_error("mocarc-dct segment: first value out of range");
  s.coefficients.resize(n);
  if (n > 0) s.coefficients[0] = q0;
  std::uint64_t prev1 = 0, prev2 = 0, prev3 = 0, prev4 = 0;
  std::int64_t back1 = q0, back2 = q0;  // Q[t-1], Q[t-2]
  for (std::size_t t = 1; t < n; ++t) {
    const std::uint64_t sum = context_sum(prev1, prev2, prev3, prev4);
    std::uint64_t a = 0;
    std::int64_t r = 0;
    if (!get_tree_value(rc, m, tree_context(kTreeBandGroups - 1, sum), sum, a, r))
      return verification_error("mocarc-dct segment: value out of range");
    if (rc.overrun()) return verification_error("mocarc-dct segment is truncated (values)");
    std::int64_t Q = 0;  // |2 back1| < 2^63; the sums may not fit, which is damaged too
    if (__builtin_sub_overflow(2 * back1, back2, &Q) || __builtin_add_overflow(Q, r, &Q) ||
        magnitude(Q) >= kMaxMagnitude)
      return verification_error("mocarc-dct segment: value out of range");
    back2 = back1;
    back1 = Q;
    s.coefficients[t] = back1;
    prev4 = prev3;
    prev3 = prev2;
    prev2 = prev1;
    prev1 = std::min<std::uint64_t>(a, 1u << 20);
  }
  if (!rc.finished_cleanly()) return verification_error("mocarc-dct segment is damaged (range coder did not end cleanly)");
  return {};
}

// spec §3.5.2 (version 12): a body's bits from its first byte on, each byte's most significant bit first; bits past
// its end read as 0 (the end test of read_time_rice finds a body read past its end).
class ForwardBitReader {
 public:
  explicit ForwardBitReader(std::span<const std::uint8_t> body) : data_(body.data()), size_(body.size()) {}
  // The 64 bits from the current position on; at least the first 57 are the body's (or the zeros past it).
  [[gnu::always_inline]] std::uint64_t peek() const {
    const std::size_t p = pos_ >> 3;
    std::uint64_t v = 0;
    if (p + 8 <= size_) [[likely]] {
      std::memcpy(&v, data_ + p, 8);
      if constexpr (std::endian::native == std::endian::little) v = __builtin_bswap64(v);
    } else {
      for (std::size_t i = 0; i < 8; ++i) v = (v << 8) | (p + i < size_ ? data_[p + i] : 0u);
    }
    return v << (pos_ & 7);
  }
  [[gnu::always_inline]] void skip(unsigned n) { pos_ += n; }
  // The next n <= 57 bits as a number.
  [[gnu::always_inline]] std::uint64_t bits(unsigned n) {
    const std::uint64_t v = n == 0 ? 0 : peek() >> (64 - n);
    pos_ += n;
    return v;
  }
  std::uint64_t long_bits(unsigned n) {  // n <= 64
    if (n <= 32) return bits(n);
    const std::uint64_t hi = bits(n - 32);
    return (hi << 32) | bits(32);
  }
  std::uint64_t position() const { return pos_; }
  std::size_t size() const { return size_; }
  std::uint8_t byte(std::size_t i) const { return data_[i]; }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::uint64_t pos_ = 0;  // bits read
};

// spec §3.5.2 (version 12): the Rice-coded body of a time-domain segment: Q[0] in Exp-Golomb, then n - 1 Rice-coded residuals;
// s.coefficients gets Q[t] = 2 Q[t-1] - Q[t-2] + r[t] (Q[-1] = Q[0]), |Q| < 2^62. The body ends in the byte of its
// last bit, whose bits after it are 0. No adaptive decision and one data-dependent branch, on the rare escape:
// 6.4 ns per sample against the range-coded version 11's 19.8 (bench/README.md, twenty-third session).
MOCARC_CLONES Status read_time_rice(std::span<const std::uint8_t> body, std::size_t n, SegmentSymbols& s) {
  ForwardBitReader br(body);
  unsigned z = 0;  // Q[0]: z zero bits, then the z + 1 bits of zigzag(Q[0]) + 1
  while (z < 64 && br.bits(1) == 0) ++z;
  if (z >= 63) return verification_error("mocarc-dct segment: first value out of range");
  const std::uint64_t u0 = ((std::uint64_t{1} << z) | br.long_bits(z)) - 1;
  const std::int64_t q0 = unzigzag(u0);
  if (magnitude(q0) >= kMaxMagnitude) return verification_error("mocarc-dct segment: first value out of range");
  s.coefficients.resize(n);
  if (n > 0) s.coefficients[0] = q0;
  std::int64_t* out = s.coefficients.data();
  std::uint64_t prev1 = 0, prev2 = 0, prev3 = 0, prev4 = 0;
  std::int64_t back1 = q0, back2 = q0;  // Q[t-1], Q[t-2]
  for (std::size_t t = 1; t < n; ++t) {
    const unsigned k = kTimeRiceK[rest_row(context_sum(prev1, prev2, prev3, prev4))];
    const std::uint64_t w = br.peek();
    const unsigned q = static_cast<unsigned>(std::countl_zero(w));  // 64 for w = 0
    std::uint64_t u = 0;
    if (q < kTimeEscapeZeros) [[likely]] {
      u = (std::uint64_t{q} << k) | ((w << q << 1) >> 1 >> (63 - k));  // q + 1 + k <= 32 bits of the 57
      br.skip(q + 1 + k);
    } else {
      br.skip(kTimeEscapeZeros);
      const unsigned L = static_cast<unsigned>(br.bits(kTimeEscapeLengthBits));
      if (L == 0) return verification_error("mocarc-dct segment: value out of range");
      u = (std::uint64_t{1} << (L - 1)) | br.long_bits(L - 1);
      if ((u >> k) < kTimeEscapeZeros) return verification_error("mocarc-dct segment: an escape of a short value");
    }
    const std::int64_t r = unzigzag(u);
    std::int64_t Q = 0;  // |2 back1| < 2^63; the sums may not fit, which is damaged too
    if (__builtin_sub_overflow(2 * back1, back2, &Q) || __builtin_add_overflow(Q, r, &Q) ||
        magnitude(Q) >= kMaxMagnitude) [[unlikely]]
      return verification_error("mocarc-dct segment: value out of range");
    back2 = back1;
    back1 = Q;
    out[t] = Q;
    prev4 = prev3;
    prev3 = prev2;
    prev2 = prev1;
    prev1 = std::min<std::uint64_t>((u >> 1) + (u & 1), 1u << 20);  // |r|
  }
  const std::uint64_t used = br.position();
  if (used > 8 * std::uint64_t{br.size()}) return verification_error("mocarc-dct segment is truncated (values)");
  if ((used + 7) / 8 != br.size()) return verification_error("mocarc-dct segment has trailing bytes");
  if (used % 8 != 0 && static_cast<std::uint8_t>(br.byte(br.size() - 1) << (used % 8)) != 0)
    return verification_error("mocarc-dct segment: the last byte's padding bits are not 0");
  return {};
}

// spec §4-§6: the symbols of a segment's body. The decoder is a local whose address is never taken (everything
// it calls is inlined), so that its range and code stay in registers: held in memory, every decision waited for
// a store and a reload on its dependency chain.
template <class Ctx, class M, class Decoder>
MOCARC_CLONES Status read_body(Decoder rc, std::size_t n, SegmentSymbols& s, M& m) {
  std::uint64_t v = 0;
  const std::size_t N = transform_length(n);
  if (!get_gamma(rc, m.count, v) || v - 1 > N)
    return verification_error("mocarc-dct segment: coefficient count out of range");
  const std::size_t K = static_cast<std::size_t>(v - 1);
  s.coefficients.resize(K);
  if (K >= 1 && !get_dc(rc, m.dc_zero, m.dc, s.coefficients[0]))
    return verification_error("mocarc-dct segment: DC coefficient out of range");
  std::uint64_t prev1 = 0, prev2 = 0, prev3 = 0, prev4 = 0;
  if constexpr (Ctx::kTree) {
    TreeBandWalk bands(N);
    // spec §6.2 (version 8): the tree symbol S, an escape's length, the sign, the bits below the leading two.
    for (std::size_t k = 1; k < K; ++k) {
      const std::uint64_t sum = context_sum(prev1, prev2, prev3, prev4);
      std::uint64_t a = 0;
      std::int64_t q = 0;
      if (!get_tree_value(rc, m, tree_context(bands.at(k), sum), sum, a, q))
        return verification_error("mocarc-dct segment: coefficient out of range");
      if (rc.overrun()) return verification_error("mocarc-dct segment is truncated (coefficients)");
      s.coefficients[k] = q;
      prev4 = prev3;
      prev3 = prev2;
      prev2 = prev1;
      prev1 = std::min<std::uint64_t>(a, 1u << 20);
    }
  } else {
    for (std::size_t k = 1; k < K; ++k) {
      const std::uint64_t sum = context_sum(prev1, prev2, prev3, prev4);
      const unsigned band = coefficient_band(k), cls = Ctx::cls(sum);
      std::uint64_t a = 0;
      std::int64_t q = 0;
      if (rc.decode_bit(m.zero[band * Ctx::kN + cls])) {
        const bool neg = rc.decode_direct(1) != 0;
        const unsigned g = std::min(band / 4, 3u) * Ctx::kN + cls;
        a = 1;
        if (rc.decode_bit(m.gt1[g])) {
          a = 2;
          if (rc.decode_bit(m.gt2[g])) {
            if (!Ctx::rest(rc, m, sum, cls, v) || v >= kMaxMagnitude)
              return verification_error("mocarc-dct segment: coefficient out of range");
            a = v + 2;
          }
        }
        q = with_sign(a, neg);
      }
      if (rc.overrun()) return verification_error("mocarc-dct segment is truncated (coefficients)");
      s.coefficients[k] = q;
      prev4 = prev3;
      prev3 = prev2;
      prev2 = prev1;
      prev1 = std::min<std::uint64_t>(a, 1u << 20);
    }
  }
  // spec §6: the last coded coefficient is non-zero (K is the count up to the last non-zero one).
  if (K >= 1 && s.coefficients[K - 1] == 0)
    return verification_error("mocarc-dct segment: last coded coefficient is zero");
  if (!get_gamma(rc, m.ncorr, v) || v - 1 > n)
    return verification_error("mocarc-dct segment: correction count out of range");
  const std::size_t n_corr = static_cast<std::size_t>(v - 1);
  s.corrections.reserve(n_corr);
  std::uint64_t next = 0;
  bool run = false, prev_neg = false;
  for (std::size_t i = 0; i < n_corr; ++i) {
    if (!get_gamma(rc, run ? m.gap_run : m.gap, v) || v - 1 >= n - std::min<std::uint64_t>(next, n))
      return verification_error("mocarc-dct segment: correction position out of range");
    const std::uint64_t frame = next + (v - 1);
    run = i > 0 && v == 1;
    const bool neg = i == 0 ? rc.decode_direct(1) != 0
                            : (data_bit(rc, m.csign[sign_distance(frame - s.corrections.back().first)]) != 0) != prev_neg;
    prev_neg = neg;
    if (!get_gamma(rc, m.cmag, v) || v >= kMaxMagnitude)
      return verification_error("mocarc-dct segment: correction out of range");
    s.corrections.emplace_back(static_cast<std::uint32_t>(frame),
                               with_sign(v, neg));
    next = frame + 1;
  }
  if (!rc.finished_cleanly())
    return verification_error("mocarc-dct segment is damaged (range coder did not end cleanly)");
  return {};
}

}  // namespace

namespace {

// spec §3 (versions 6 and 7): the header byte and its optional fields; pos: where the body starts.
Status read_header_v6(std::span<const std::uint8_t> bytes, SegmentSymbols& s, std::int64_t version, std::size_t& pos) {
  const std::uint8_t h = bytes[0];
  s.copy_of = kNoReference;
  s.time_domain = s.rice = false;
  if (version >= 11 && (h & kHeaderTimeDomain) != 0) {
    // spec §3.5: bit 7 and its bound_shift byte, then the body; bit 5 (version 12): a Rice-coded body.
    const std::uint8_t allowed = kHeaderTimeDomain | kHeaderExplicitStep | (version >= 12 ? kHeaderRice : 0);
    if ((h & ~allowed) != 0)
      return verification_error("mocarc-dct segment: a time-domain header byte has other bits set");
    pos = 1;
    s.bound_shift = 0;
    s.step_code = default_step_code(version);
    if ((h & kHeaderExplicitStep) != 0) {
      if (bytes.size() < 2) return verification_error("mocarc-dct segment is shorter than its header");
      s.bound_shift = bytes[1];
      pos = 2;
    }
    s.time_domain = true;
    s.rice = (h & kHeaderRice) != 0;
    s.half_steps = s.dependent = false;
    s.reference = s.reference2 = kNoReference;
    s.weight = kWeightOne;
    s.weight2 = 0;
    if (pos >= bytes.size()) return verification_error("mocarc-dct segment has no body");
    return {};
  }
  if (version >= 10 && (h & kCopySegment) != 0) {
    // spec §3.4: the header byte alone, then the source channel (LEB128), which ends the segment.
    if (h != kCopySegment) return verification_error("mocarc-dct segment: a copy's header byte has other bits set");
    pos = 1;
    std::string what;
    const std::optional<std::uint64_t> r = get_leb128(bytes, pos, what);
    if (!r) return verification_error("mocarc-dct segment: copied channel " + what);
    if (pos != bytes.size()) return verification_error("mocarc-dct copy segment has trailing bytes");
    s.copy_of = static_cast<std::size_t>(*r);
    s.reference = s.reference2 = kNoReference;
    return {};
  }
  const std::uint8_t reserved = version >= 11 ? 0
                                : version >= 10 ? kHeaderReservedV10
                                : version >= 9 ? kHeaderReserved
                                : version >= 7 ? kHeaderReservedV7
                                               : kHeaderReservedV6;
  if ((h & reserved) != 0) return verification_error("mocarc-dct segment: reserved header bits are set");
  s.half_steps = version >= 9;
  s.dependent = version >= 9 && (h & kHeaderDependent) != 0;
  const unsigned wc = h & kHeaderWeightMask;
  if (wc > kWeightByteCode) return verification_error("mocarc-dct segment: weight code 7 is reserved");
  pos = 1;
  s.bound_shift = 0;
  s.step_code = default_step_code(version);
  if ((h & kHeaderExplicitStep) != 0) {
    if (bytes.size() < 3) return verification_error("mocarc-dct segment is shorter than its header");
    s.bound_shift = bytes[1];
    s.step_code = bytes[2];
    pos = 3;
  }
  s.reference = kNoReference;
  s.weight = kWeightOne;
  if (wc != 0) {
    std::string what;
    const std::optional<std::uint64_t> r = get_leb128(bytes, pos, what);
    if (!r) return verification_error("mocarc-dct segment: reference channel " + what);
    s.reference = static_cast<std::size_t>(*r);
    if (wc == kWeightByteCode) {
      if (pos >= bytes.size() || bytes[pos] == 0) return verification_error("mocarc-dct segment: prediction weight is 0 or missing");
      s.weight = bytes[pos++];
    } else {
      s.weight = kCodedWeights[wc];
    }
  }
  s.reference2 = kNoReference;
  s.weight2 = 0;
  if ((h & kHeaderSecondReference) != 0) {
    if (wc == 0) return verification_error("mocarc-dct segment: a second reference without a first");
    std::string what;
    const std::optional<std::uint64_t> r = get_leb128(bytes, pos, what);
    if (!r) return verification_error("mocarc-dct segment: second reference channel " + what);
    s.reference2 = static_cast<std::size_t>(*r);
    if (s.reference2 == s.reference) return verification_error("mocarc-dct segment: both references are the same channel");
    if (pos >= bytes.size() || bytes[pos] == 0)
      return verification_error("mocarc-dct segment: second prediction weight is 0 or missing");
    s.weight2 = static_cast<std::int8_t>(bytes[pos++]);
  }
  if (pos >= bytes.size()) return verification_error("mocarc-dct segment has no body");
  return {};
}

// spec §3 and §3.2 (versions 6 to 8): the header, then the body: the range-coded part from its start, the raw
// part from its end. Versions 7 and 8: a predicted segment starts its correction models from `init` (spec §5.2).
template <class Ctx, class M>
Status read_body_v6(std::span<const std::uint8_t> body, std::size_t n, SegmentSymbols& s, std::int64_t version,
                    const CorrectionModels* init, CorrectionModels* final_models) {
  M m;
  m.reset();
  if (version >= 7 && s.reference != kNoReference) {
    if (!init) return verification_error("mocarc-dct segment: its reference's correction models were not given");
    init->load(m);
  }
  Status st = read_body<Ctx>(RangeDecoder(body.data(), body.size(), BackwardRawBitReader(body.data(), body.size())), n, s, m);
  if (st && final_models) final_models->save(m);
  return st;
}
Status read_segment_v6(std::span<const std::uint8_t> bytes, std::size_t n, SegmentSymbols& s, std::int64_t version,
                       const CorrectionModels* init, CorrectionModels* final_models) {
  std::size_t pos = 0;
  MOCARC_TRY(read_header_v6(bytes, s, version, pos));
  if (s.copy_of != kNoReference) return {};  // spec §3.4: no body; resolve_segment takes the copied segment's
  const std::span<const std::uint8_t> body = bytes.subspan(pos);
  if (s.time_domain) {
    if (s.rice) return read_time_rice(body, n, s);
    ModelsV8 m;
    m.reset();
    return read_time_body(RangeDecoder(body.data(), body.size(), BackwardRawBitReader(body.data(), body.size())), n, s, m);
  }
  if (version >= 8) return read_body_v6<ContextsV8, ModelsV8>(body, n, s, version, init, final_models);
  return read_body_v6<ContextsV4, Models>(body, n, s, version, init, final_models);
}

// spec §3: whether the segment is the one byte of a block without valid samples (damaged if empty or longer).
Status read_all_gap(std::span<const std::uint8_t> bytes, bool& all_gap) {
  all_gap = false;
  if (bytes.empty()) return verification_error("mocarc-dct segment is empty");
  if (bytes[0] != kAllGapSegment) return {};
  if (bytes.size() != 1) return verification_error("mocarc-dct all-gap segment has trailing bytes");
  all_gap = true;
  return {};
}

}  // namespace

Status read_segment_references(std::span<const std::uint8_t> bytes, SegmentSymbols& s, bool& all_gap, std::int64_t version) {
  s.reference = s.reference2 = s.copy_of = kNoReference;
  s.time_domain = s.rice = false;
  MOCARC_TRY(read_all_gap(bytes, all_gap));
  if (all_gap || version < 7) return {};  // no correction models from the references: read_segment alone decodes them
  std::size_t pos = 0;
  return read_header_v6(bytes, s, version, pos);
}

Status read_segment(std::span<const std::uint8_t> bytes, std::size_t n, SegmentSymbols& s, bool& all_gap,
                    std::int64_t version, const CorrectionModels* init, CorrectionModels* final_models) {
  s.coefficients.clear();
  s.corrections.clear();
  s.reference2 = kNoReference;
  s.weight2 = 0;
  s.half_steps = false;  // versions before 9 (read_header_v6 sets both for version 9)
  s.dependent = false;
  s.copy_of = kNoReference;
  s.time_domain = s.rice = false;
  MOCARC_TRY(read_all_gap(bytes, all_gap));
  if (all_gap) return {};
  if (version >= 6) return read_segment_v6(bytes, n, s, version, init, final_models);
  // spec §9: at least 4 bytes in version 5 (an empty range-coded part reads as zeros), 7 before.
  if (bytes.size() < (version >= 5 ? 4u : 7u)) return verification_error("mocarc-dct segment is shorter than its header");
  s.bound_shift = bytes[0];
  s.step_code = bytes[1];
  // spec §9: reference field (LEB128 of 0 or the channel + 1), then the weight if there is one.
  std::size_t pos = 2;
  std::string what;
  const std::optional<std::uint64_t> field = get_leb128(bytes, pos, what);
  if (!field) return verification_error("mocarc-dct segment: reference field " + what);
  const std::uint64_t u = *field;
  s.reference = u == 0 ? kNoReference : static_cast<std::size_t>(u - 1);
  s.weight = kWeightOne;
  if (u != 0) {
    if (pos >= bytes.size() || bytes[pos] == 0) return verification_error("mocarc-dct segment: prediction weight is 0 or missing");
    s.weight = bytes[pos++];
  }
  if (version >= 5) {
    // spec §9 (version 5): LEB128 of the range-coded part's length, the range-coded part, then the raw part.
    const std::optional<std::uint64_t> length = get_leb128(bytes, pos, what);
    if (!length) return verification_error("mocarc-dct segment: length of the range-coded part " + what);
    const std::uint64_t range_len = *length;
    if (range_len > bytes.size() - pos) return verification_error("mocarc-dct segment is shorter than its range-coded part");
    const std::size_t raw_at = pos + static_cast<std::size_t>(range_len);
    Models m;
    m.reset();
    return read_body<ContextsV4>(RangeDecoderV5(bytes.data() + pos, static_cast<std::size_t>(range_len),
                                                RawBitReader(bytes.data() + raw_at, bytes.size() - raw_at)),
                                 n, s, m);
  }
  if (bytes.size() < pos + 4) return verification_error("mocarc-dct segment is shorter than its header");
  const std::span<const std::uint8_t> body = bytes.subspan(pos);
  if (version >= 4) {
    Models m;
    m.reset();
    return read_body<ContextsV4>(RangeDecoderV4(body.data(), body.size()), n, s, m);
  }
  ModelsV3 m;
  m.reset();
  return read_body<ContextsV3>(RangeDecoderV4(body.data(), body.size()), n, s, m);
}

namespace {
// segment_coefficients' usual case (every value in the 64-bit range it checks): q[k] += pred[k], in three runs:
// both references, then the longer one alone (one reference: that). Compiled for AVX2 too, whose 64-bit products
// GCC builds from 32-bit ones four at a time.
[[gnu::target_clones("avx2", "default")]] void add_predictions(std::int64_t* q, const std::int64_t* r1, std::size_t n1,
                                                                const std::int64_t* r2, std::size_t n2, std::int64_t w,
                                                                std::int64_t w2) {
  constexpr std::int64_t kHalf = 1 << (kWeightShift - 1);
  const std::size_t both = std::min(n1, n2);
  for (std::size_t k = 0; k < both; ++k) q[k] += (r1[k] * w + r2[k] * w2 + kHalf) >> kWeightShift;
  for (std::size_t k = both; k < n1; ++k) q[k] += (r1[k] * w + kHalf) >> kWeightShift;
  for (std::size_t k = both; k < n2; ++k) q[k] += (r2[k] * w2 + kHalf) >> kWeightShift;
}
}  // namespace

namespace {
// segment_coefficients' walk (spec §3.3) 64 coefficients at a time with AVX2, from k = 1 while 64 remain: the
// parities of a block's values as the bits of a word W, and each coefficient's quantizer hi[k] = hi[k - 2] ^ p[k - 1]
// by a prefix XOR of W over every other bit; then u = 2 d - hi sgn(d) four at a time. prev, cur: hi of the
// coefficients before the next one and of the next one. Returns the first coefficient not done.
[[gnu::target("avx2")]] std::size_t half_steps_avx2(const std::int64_t* src, std::int64_t* q, std::size_t K, std::uint64_t walk,
                                                    std::uint64_t& prev, std::uint64_t& cur, std::uint64_t& out_of_range) {
  constexpr std::uint64_t kEven = 0x5555555555555555u;
  const __m256i zero = _mm256_setzero_si256(), lane_bits = _mm256_setr_epi64x(1, 2, 4, 8);
  __m256i over = zero;
  std::size_t k0 = 1;
  for (; k0 + 64 <= K; k0 += 64) {
    std::uint64_t W = 0;
    for (unsigned g = 0; g < 16; ++g) {
      const __m256i d = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src + k0 + 4 * g));
      W |= static_cast<std::uint64_t>(_mm256_movemask_pd(_mm256_castsi256_pd(_mm256_slli_epi64(d, 63)))) << (4 * g);
    }
    W &= walk ? ~std::uint64_t{0} : 0;
    std::uint64_t E = W;  // bit j: W's bits j, j - 2, j - 4, ... XORed
    E ^= E << 2;
    E ^= E << 4;
    E ^= E << 8;
    E ^= E << 16;
    E ^= E << 32;
    // hi[k0 + i] = hi[k0] ^ E[i - 1] for even i, hi[k0 - 1] ^ E[i - 1] for odd i
    const std::uint64_t H = (E << 1) ^ (cur ? kEven : 0) ^ (prev ? ~kEven : 0);
    for (unsigned g = 0; g < 16; ++g) {
      std::int64_t* at = q + k0 + 4 * g;
      const __m256i d = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src + k0 + 4 * g));
      const __m256i hb = _mm256_set1_epi64x(static_cast<std::int64_t>((H >> (4 * g)) & 15));
      const __m256i hi = _mm256_cmpeq_epi64(_mm256_and_si256(hb, lane_bits), lane_bits);
      const __m256i sgn = _mm256_sub_epi64(_mm256_cmpgt_epi64(zero, d), _mm256_cmpgt_epi64(d, zero));  // sgn(d)
      const __m256i u = _mm256_sub_epi64(_mm256_add_epi64(d, d), _mm256_and_si256(hi, sgn));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(at), u);
      const __m256i neg = _mm256_cmpgt_epi64(zero, u);  // |u| >> 62, |u| < 2^63
      over = _mm256_or_si256(over, _mm256_srli_epi64(_mm256_sub_epi64(_mm256_xor_si256(u, neg), neg), 62));
    }
    prev = (H >> 63) & 1;                    // hi[k0 + 63]
    cur = ((H >> 62) ^ (W >> 63)) & 1;       // hi[k0 + 64] = hi[k0 + 62] ^ p[k0 + 63]
  }
  out_of_range |= static_cast<std::uint64_t>(_mm256_testz_si256(over, over) == 0);
  _mm256_zeroupper();
  return k0;
}
}  // namespace

MOCARC_CLONES Status segment_coefficients(const SegmentSymbols& s, std::span<const std::int64_t> ref_q,
                            std::span<const std::int64_t> ref2_q, std::vector<std::int64_t>& q) {
  if (!s.half_steps) {
    q.assign(s.coefficients.begin(), s.coefficients.end());
  } else {
    // spec §3.3 (version 9): the coded values in half steps. The state stays 0 (u = 2 d) for the DC and for a
    // segment without the dependent quantizers. |d| < 2^62, so |u| < 2^63; |u| >= 2^62 is damaged.
    // The state walk without its table: a state (hi, lo) = (state >> 1, state & 1) moves to (lo ^ p, hi) after
    // a value of parity p (0 -> 0, 2; 1 -> 2, 0; 2 -> 1, 3; 3 -> 3, 1), so the quantizer hi of coefficient k + 1
    // is hi[k - 1] ^ p[k]: two chains of one XOR each, where the table's walk made one chain of four operations
    // (MocarcDct.DependentQuantizersFollowTheSpec holds the two equal).
    const std::uint64_t walk = s.dependent ? 1u : 0u;
    // The values go from s.coefficients to q in the one pass.
    const std::int64_t* src = s.coefficients.data();
    const std::size_t K = s.coefficients.size();
    q.resize(K);
    std::uint64_t out_of_range = 0;
    // |u| >= 2^62, i.e. u outside [-(2^62 - 1), 2^62 - 1], is damaged (both signs; |u| < 2^63 here)
    const auto beyond = [](std::int64_t u) { return (u < 0 ? 0 - static_cast<std::uint64_t>(u) : static_cast<std::uint64_t>(u)) >> 62; };
    if (K > 0) {
      q[0] = dependent_value(0, src[0]);
      out_of_range |= beyond(q[0]);
    }
    std::uint64_t prev = 0, cur = 0;  // hi of coefficients k - 1 and k (at k = 1: the state is 0)
    std::size_t k = 1;
    if (vector_loops_on()) k = half_steps_avx2(src, q.data(), K, walk, prev, cur, out_of_range);
    for (; k < K; ++k) {
      const std::int64_t d = src[k];
      const std::int64_t u = dependent_value(static_cast<unsigned>(cur << 1), d);  // a state with hi = cur
      q[k] = u;
      const std::uint64_t next = prev ^ (static_cast<std::uint64_t>(d) & walk);
      prev = cur;
      cur = next;
      out_of_range |= beyond(u);
    }
    if (out_of_range != 0) return verification_error("mocarc-dct segment: coefficient out of range");
  }
  if (s.reference == kNoReference) return {};
  if (s.reference2 == kNoReference) ref2_q = {};
  // spec §3.1: q[k] = pred[k] + d[k] for k < max(K, K_ref, K_ref2); d[k] = 0 for k >= K, a reference's q[k] = 0
  // beyond its K.
  const std::size_t P = std::max(ref_q.size(), ref2_q.size());
  if (q.size() < P) q.resize(P, 0);
  // The usual case in 64 bits: with -2^54 <= ref_q[k], ref2_q[k] < 2^54 and -2^60 <= d[k] < 2^60,
  // |w * ref_q[k] + w2 * ref2_q[k]| < 2^62 + 2^61, |pred[k]| < 2^59 and |q[k]| < 2^62, so neither the 128-bit
  // product nor the range check per coefficient is needed. (x + 2^j) >> (j + 1), unsigned, is 0 exactly for
  // -2^j <= x < 2^j: an OR over the coefficients, no branch.
  std::uint64_t out_of_range = 0;
  for (std::int64_t r : ref_q) out_of_range |= (static_cast<std::uint64_t>(r) + (std::uint64_t{1} << 54)) >> 55;
  for (std::int64_t r : ref2_q) out_of_range |= (static_cast<std::uint64_t>(r) + (std::uint64_t{1} << 54)) >> 55;
  for (std::int64_t d : q) out_of_range |= (static_cast<std::uint64_t>(d) + (std::uint64_t{1} << 60)) >> 61;
  const auto w = static_cast<std::int64_t>(s.weight);
  if (out_of_range == 0) {
    add_predictions(q.data(), ref_q.data(), ref_q.size(), ref2_q.data(), ref2_q.size(), w, s.weight2);
    return {};
  }
  for (std::size_t k = 0; k < P; ++k) {
    const std::int64_t a = k < ref_q.size() ? ref_q[k] : 0, b = k < ref2_q.size() ? ref2_q[k] : 0;
    const Int128 v = q[k] + predict_coefficient(a, s.weight, b, ref2_q.empty() ? 0 : s.weight2);
    if (v >= kMaxCoefficient || v <= -kMaxCoefficient)
      return verification_error("mocarc-dct segment: predicted coefficient out of range");
    q[k] = static_cast<std::int64_t>(v);
  }
  return {};
}

MOCARC_CLONES Status resolve_segment(std::span<ResolvedSegment> segs, const std::function<Result<std::span<const std::uint8_t>>(std::size_t)>& bytes,
                       std::size_t c, std::size_t n, std::int64_t version, std::size_t links,
                       const std::function<Error(std::size_t, const std::string&)>& error) {
  ResolvedSegment& p = segs[c];
  const auto too_long = [&] {
    return error(c, "chain of references is longer than " + std::to_string(kMaxReferenceDepth) + " (or a cycle)");
  };
  if (links > kMaxReferenceDepth || (p.done && links + p.chain > kMaxReferenceDepth)) return too_long();
  if (p.done) return {};
  auto b = bytes(c);
  if (!b) return b.error();
  const std::span<const std::uint8_t> data = *b;
  auto reference = [&](std::size_t r, const char* which) -> Status {
    if (r >= segs.size() || r == c) return error(c, std::string(which) + " channel " + std::to_string(r) + " is invalid");
    return resolve_segment(segs, bytes, r, n, version, links + 1, error);
  };
  Status st;
  if (version >= 7) {
    SegmentSymbols head;
    st = read_segment_references(data, head, p.all_gap, version);
    if (!st) return error(c, st.error().message);
    if (const std::size_t r = head.copy_of; r != kNoReference) {
      // spec §3.4: the copied segment's symbols, coefficients and final correction models. Its segment must be
      // neither a copy (looked at before it is resolved, so that copies cannot loop) nor all-gap; a copy adds no
      // link to a chain of references.
      if (r >= segs.size() || r == c) return error(c, "copied channel " + std::to_string(r) + " is invalid");
      auto rb = bytes(r);
      if (!rb) return rb.error();
      SegmentSymbols source;
      bool source_gap = false;
      st = read_segment_references(*rb, source, source_gap, version);
      if (!st) return error(r, st.error().message);
      if (source.copy_of != kNoReference) return error(c, "copied channel " + std::to_string(r) + " is a copy");
      if (source_gap) return error(c, "copied channel " + std::to_string(r) + " is all-gap");
      if (source.time_domain) return error(c, "copied channel " + std::to_string(r) + " is time-domain");
      MOCARC_TRY(resolve_segment(segs, bytes, r, n, version, links, error));
      p.symbols = segs[r].symbols;
      p.symbols.copy_of = r;
      p.q = segs[r].q;
      p.models = segs[r].models;
      p.chain = segs[r].chain;
      p.done = true;
      return {};
    }
    if (head.reference != kNoReference) MOCARC_TRY(reference(head.reference, "reference"));
    if (head.reference2 != kNoReference) MOCARC_TRY(reference(head.reference2, "second reference"));
    const CorrectionModels* init = head.reference != kNoReference ? &segs[head.reference].models : nullptr;
    st = read_segment(data, n, p.symbols, p.all_gap, version, init, &p.models);
    if (!st) return error(c, st.error().message);
  } else {
    st = read_segment(data, n, p.symbols, p.all_gap, version);
    if (!st) return error(c, st.error().message);
    if (!p.all_gap && p.symbols.reference != kNoReference) MOCARC_TRY(reference(p.symbols.reference, "reference"));
  }
  if (p.all_gap) {
    if (links > 0) return error(c, "an all-gap segment is a reference");
    p.q.clear();
    p.chain = 0;
    p.done = true;
    return {};
  }
  if (p.symbols.time_domain) {  // spec §3.5: no coefficients, so no reference's
    if (links > 0) return error(c, "a time-domain segment is a reference");
    p.q.clear();
    p.chain = 0;
    p.done = true;
    return {};
  }
  std::span<const std::int64_t> ref_q, ref2_q;
  p.chain = 0;
  if (const std::size_t r = p.symbols.reference; r != kNoReference) {
    ref_q = segs[r].q;
    p.chain = segs[r].chain + 1;
  }
  if (const std::size_t r = p.symbols.reference2; r != kNoReference) {
    ref2_q = segs[r].q;
    p.chain = std::max(p.chain, segs[r].chain + 1);
  }
  if (links + p.chain > kMaxReferenceDepth) return too_long();
  st = segment_coefficients(p.symbols, ref_q, ref2_q, p.q);
  if (!st) return error(c, st.error().message);
  p.done = true;
  return {};
}

Status read_block_segments(const std::function<std::span<const std::uint8_t>(std::size_t)>& segment, std::size_t n_channels,
                           std::size_t n, std::int64_t version, std::vector<SegmentSymbols>& s,
                           std::vector<std::vector<std::int64_t>>& q, std::vector<char>& all_gap,
                           std::vector<CorrectionModels>* models) {
  std::vector<ResolvedSegment> segs(n_channels);
  const auto bytes = [&](std::size_t c) -> Result<std::span<const std::uint8_t>> { return segment(c); };
  const auto error = [](std::size_t c, const std::string& what) {
    return verification_error("mocarc-dct: segment of channel " + std::to_string(c) + ": " + what);
  };
  for (std::size_t c = 0; c < n_channels; ++c) MOCARC_TRY(resolve_segment(segs, bytes, c, n, version, 0, error));
  s.resize(n_channels);
  q.resize(n_channels);
  all_gap.assign(n_channels, 0);
  if (models) models->resize(n_channels);
  for (std::size_t c = 0; c < n_channels; ++c) {
    s[c] = std::move(segs[c].symbols);
    q[c] = std::move(segs[c].q);
    all_gap[c] = segs[c].all_gap ? 1 : 0;
    if (models) (*models)[c] = segs[c].models;
  }
  return {};
}

MOCARC_CLONES void reconstruct(const SegmentSymbols& s, std::span<const std::int64_t> q, double base_bound, std::size_t n,
                 std::span<double> out) {
  // spec §7: x = IDCT(q * step) + (2 * bound) * c, every product and sum in IEEE double.
  const double bound = segment_bound(base_bound, s.bound_shift);
  if (s.time_domain) {  // spec §3.5: x[t] = (2 bound) Q[t]
    const double unit = 2.0 * bound;
    for (std::size_t t = 0; t < n && t < s.coefficients.size(); ++t) out[t] = unit * static_cast<double>(s.coefficients[t]);
    return;
  }
  const double step = segment_step(bound, s.step_code) * (s.half_steps ? 0.5 : 1.0);  // spec §7.2
  const std::size_t N = transform_length(n);
  const std::size_t K = std::min(q.size(), N);
  thread_local std::vector<double> coef;
  coef.resize(K);
  for (std::size_t k = 0; k < K; ++k) coef[k] = static_cast<double>(q[k]) * step;
  inverse_dct(coef, K, out.first(N));  // coefficients K..N-1 are zero
  add_corrections(s, bound, n, out);
}

MOCARC_CLONES void add_corrections(const SegmentSymbols& s, double bound, std::size_t n, std::span<double> out) {
  const double corr_step = 2.0 * bound;
  for (const auto& [frame, v] : s.corrections)
    if (frame < n) out[frame] += corr_step * static_cast<double>(v);
}

}  // namespace mocarc::detail::dct
