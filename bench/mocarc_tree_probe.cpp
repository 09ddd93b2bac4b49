// mocarc_tree_probe: an experiment, not a codec of mocarc. Measures a binarisation of the coefficients that a
// decoder can read without branching on the decoded bits. v7's binarisation (spec §6.2: zero flag, gt1, gt2, a
// unary gamma prefix) branches after nearly every decision, and earlier sessions took the decoder to be bound by
// those mispredicted branches (bench/README.md; this probe's results, eleventh session, say it is not only that).
//
// The real encoder's segments are parsed back and every segment's body is coded twice with the same range coder
// (spec §5.1's adaptive bits; direct bits in a buffer of their own, read by a branch-free reader in both):
//   v7:   the body of spec §4 (the count, the DC, the coefficients of §6.2, the corrections of §4 step 6);
//   tree: the same count, DC and corrections, but each coefficient k >= 1 as one symbol S of 5 bits coded by a
//         binary tree of adaptive decisions (always 5, node = 2 node + bit, models by a context of k and of the
//         context sum of §6.1): S = 0 for q = 0, 1 for |q| = 1, else 2 + 2 (L - 2) + (bit L - 2 of |q|) for
//         its bit length L <= 15, 30 + that bit for L >= 16 (then L - 15 by an adaptive gamma); then the sign
//         (direct, for q != 0) and the L - 2 bits below (direct).
// Both start their models from tables counted on the same files (v7 also from Appendix A, the real table).
// v7's loops are copied from mocarc_dct_segment.cpp rather than called, so that both variants go through the same
// raw-bit reader and range decoder, inlined the same way (the library's decoder sits behind its header parsing).
// Prints bytes and the time to decode every body, best of the passes, the two decoders alternated in one process.
// The tree's decisions select their next model without a branch (cmov), the children's probabilities loaded
// before the bit is known.
// --flat decodes v7 with get_v7_flat instead: one loop of decisions whose position in the unary chain (zero flag,
// gt1, gt2, rest prefix) is a state, so that a coefficient's end is a select, not a loop exit.
// --no-corrections codes the segments without their corrections (what the coefficients alone cost).
// --pairs decodes the tree variant two segments at a time, one coefficient of each in turn (two independent chains).
// --levels 4: a tree of four decisions (16 leaves: 0, 1, lengths 2 to 7 with their bit, 14 + that bit for L >= 8,
// then L - 7 by the adaptive gamma).
//
// Usage: mocarc_tree_probe [--ctx N] [--levels 4|5] [--passes P] [--flat] [--pairs] [--no-corrections] FILE...
//        (N: 0 band group min(band / 4, 3) x row, 1 band x class, 2 band x row, 3 min(band / 2, 7) x row)
// The library's bitstream v8 (2026-12-19) is --levels 4 --ctx 3 with two changes this probe does not make: the
// escape's gamma by row, and the band group taken on a 2048-frame scale of k (spec §6.1).
#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string_view>
#include <vector>

#include "codec/mocarc_dct_format.hpp"
#include "codec/mocarc_dct_rc.hpp"
#include "mocarc/codec.hpp"
#include "mocarc/recording_io.hpp"

namespace {

using namespace mocarc;
using namespace mocarc::detail::dct;

int g_ctx_mode = 0;
unsigned g_levels = 5;  // --levels 4: a 16-leaf tree, lengths from 8 up escaped
[[gnu::always_inline]] inline unsigned escape_length() { return 1u << (g_levels - 1); }  // L from which S escapes
bool g_flat = false;            // --flat: v7 through get_v7_flat instead of get_v7
bool g_pairs = false;            // --pairs: the tree variant decodes two segments interleaved
bool g_no_corrections = false;  // --no-corrections: the segments without their corrections (the coefficients' share)
constexpr unsigned kTreeLeaves = 32;
constexpr unsigned kTreeContexts = kBands * kRestRows;  // the largest of the modes

template <int Mode = -1>
[[gnu::always_inline]] inline unsigned tree_context(std::size_t k, std::uint64_t sum) {
  const unsigned band = coefficient_band(k);
  switch (Mode >= 0 ? Mode : g_ctx_mode) {
    case 0: return std::min(band / 4, 3u) * kRestRows + rest_row(sum);
    case 1: return band * kClasses + magnitude_class(sum);
    case 3: return std::min(band / 2, 7u) * kRestRows + rest_row(sum);
    default: return band * kRestRows + rest_row(sum);
  }
}

struct TreeModels {
  std::uint16_t tree[kTreeContexts][kTreeLeaves];  // node 1..31
  std::uint16_t esc[kGammaLen];
};

// Direct bits, forward, in a buffer of their own (both variants): get(n) for 0 <= n <= 32 without a branch on n.
struct FastRaw {
  const std::uint8_t* p = nullptr;
  std::uint64_t buf = 0;
  unsigned have = 0;
  FastRaw(const std::uint8_t* data, std::size_t) : p(data) {}
  [[gnu::always_inline]] std::uint64_t get(unsigned n) {
    if (have < 32) {
      const std::uint64_t w = (std::uint64_t{p[0]} << 24) | (std::uint64_t{p[1]} << 16) | (std::uint64_t{p[2]} << 8) | p[3];
      p += 4;
      buf |= w << (32 - have);
      have += 32;
    }
    const std::uint64_t v = (buf >> 1) >> (63 - n);
    buf <<= n;
    have -= n;
    return v;
  }
  bool overrun() const { return false; }
};
// spec §5.1's range decoder (the same arithmetic as mocarc's), with a tree decode whose children's probabilities
// are loaded before the bit is known (off the dependency chain).
struct Decoder {
  const std::uint8_t* p;
  std::uint64_t code = 0, range = ~std::uint64_t{0};
  FastRaw raw;
  Decoder(const std::uint8_t* data, std::size_t, FastRaw r) : p(data), raw(r) {
    code = (std::uint64_t{word()} << 32) | word();
  }
  [[gnu::always_inline]] std::uint32_t word() {
    const std::uint32_t w = (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
    p += 4;
    return w;
  }
  [[gnu::always_inline]] void norm() {
    if (range < kTop64) {
      range <<= 32;
      code = (code << 32) | word();
    }
  }
  [[gnu::always_inline]] unsigned decode_bit(std::uint16_t& pr) {
    const bool bit = decide(code, range, pr);
    norm();
    return bit;
  }
  [[gnu::always_inline]] std::uint64_t decode_direct(unsigned n) { return raw.get(n); }
  // g_levels levels of the tree tm[1 .. 2^g_levels - 1]; returns the leaf, 0 .. 2^g_levels - 1.
  [[gnu::always_inline]] unsigned tree_leaf(std::uint16_t* tm) {
    unsigned node = 1;
    std::uint16_t pv = tm[1];
    for (unsigned level = 0; level < g_levels; ++level) {
      const std::uint64_t bound = (range >> kProbBits) * pv;
      std::uint64_t r = range - bound, c = code;
      const std::uint64_t nc = code - bound;
      std::uint16_t c0 = tm[(2 * node) & 31];
      const std::uint16_t c1 = tm[(2 * node + 1) & 31];
      unsigned bit = 0;
#if defined(__x86_64__)
      // GCC turns the portable selects below into a branch on the bit (measured: 0.86x); cmov by hand.
      asm("cmp %[b], %[c]\n\t"
          "cmovb %[b], %[r]\n\t"
          "cmovae %[nc], %[c]\n\t"
          "cmovae %[c1], %w[p]\n\t"
          "setae %b[bit]"
          : [r] "+r"(r), [c] "+r"(c), [p] "+r"(c0), [bit] "+q"(bit)
          : [b] "r"(bound), [nc] "r"(nc), [c1] "r"(c1)
          : "cc");
#else
      bit = code >= bound ? 1u : 0u;
      r = bit ? r : bound;
      c = bit ? nc : c;
      c0 = bit ? c1 : c0;
#endif
      code = c;
      range = r;
      tm[node] = adapt(pv, bit != 0);
      node = 2 * node + bit;
      pv = c0;
      norm();
    }
    return node - (1u << g_levels);
  }
  bool overrun() const { return false; }
};

unsigned bit_length(std::uint64_t v) { return static_cast<unsigned>(std::bit_width(v)); }
std::uint64_t magnitude(std::int64_t v) { return v < 0 ? static_cast<std::uint64_t>(-(v + 1)) + 1 : static_cast<std::uint64_t>(v); }
std::int64_t with_sign(std::uint64_t a, bool neg) { return neg ? -static_cast<std::int64_t>(a) : static_cast<std::int64_t>(a); }

template <class C>
[[gnu::always_inline]] inline void put_gamma(C& rc, std::uint16_t* m, std::uint64_t v) {
  const unsigned len = bit_length(v);
  for (unsigned i = 0; i + 1 < len; ++i) rc.encode_bit(m[i], 1);
  if (len < kGammaLen) rc.encode_bit(m[len - 1], 0);
  rc.encode_direct(v, len - 1);
}
template <class C>
[[gnu::always_inline]] inline void put_gamma_msb(C& rc, std::uint16_t* m, std::uint16_t* msb, std::uint64_t v) {
  const unsigned len = bit_length(v);
  for (unsigned i = 0; i + 1 < len; ++i) rc.encode_bit(m[i], 1);
  if (len < kGammaLen) rc.encode_bit(m[len - 1], 0);
  if (len < 2) return;
  rc.encode_bit(msb[std::min(len, kMsbLengths - 1)], static_cast<unsigned>((v >> (len - 2)) & 1));
  rc.encode_direct(v, len - 2);
}
[[gnu::always_inline]] inline std::uint64_t get_gamma(Decoder& rc, std::uint16_t* m) {
  unsigned len = 1;
  while (len < 40 && rc.decode_bit(m[len - 1]) == 1) ++len;
  return (std::uint64_t{1} << (len - 1)) | rc.decode_direct(len - 1);
}
[[gnu::always_inline]] inline std::uint64_t get_gamma_msb(Decoder& rc, std::uint16_t* m, std::uint16_t* msb) {
  unsigned len = 1;
  while (len < 40 && rc.decode_bit(m[len - 1]) == 1) ++len;
  if (len == 1) return 1;
  const std::uint64_t top = rc.decode_bit(msb[std::min(len, kMsbLengths - 1)]);
  return (std::uint64_t{1} << (len - 1)) | (top << (len - 2)) | rc.decode_direct(len - 2);
}

// The count, the DC (spec §4 steps 1, 2) and the corrections (steps 5, 6): the same in both variants.
template <class C>
void put_head(const SegmentSymbols& s, Models& m, C& rc) {
  const std::size_t K = s.coefficients.size();
  put_gamma(rc, m.count, K + 1);
  if (K >= 1) {
    const std::int64_t q0 = s.coefficients[0];
    rc.encode_bit(m.dc_zero[0], q0 != 0);
    if (q0 != 0) {
      rc.encode_direct(q0 < 0, 1);
      put_gamma(rc, m.dc, magnitude(q0));
    }
  }
}
template <class C>
void put_corrections(const SegmentSymbols& s, Models& m, C& rc) {
  put_gamma(rc, m.ncorr, s.corrections.size() + 1);
  std::uint64_t next = 0;
  bool run = false;
  for (std::size_t i = 0; i < s.corrections.size(); ++i) {
    const auto [frame, v] = s.corrections[i];
    const std::uint64_t g = frame - next;
    put_gamma(rc, run ? m.gap_run : m.gap, g + 1);
    if (i == 0) {
      rc.encode_direct(v < 0, 1);
    } else {
      const auto [pframe, pv] = s.corrections[i - 1];
      const std::uint64_t d = frame - pframe;
      rc.encode_bit(m.csign[d >= 3 ? 2 : d - 1], (v < 0) != (pv < 0));
    }
    put_gamma(rc, m.cmag, magnitude(v));
    run = i > 0 && g == 0;
    next = std::uint64_t{frame} + 1;
  }
}
[[gnu::always_inline]] inline std::size_t get_head(Decoder& rc, Models& m, std::vector<std::int64_t>& q) {
  const std::size_t K = static_cast<std::size_t>(get_gamma(rc, m.count) - 1);
  q.resize(K);
  if (K >= 1) {
    std::int64_t q0 = 0;
    if (rc.decode_bit(m.dc_zero[0])) {
      const bool neg = rc.decode_direct(1) != 0;
      q0 = with_sign(get_gamma(rc, m.dc), neg);
    }
    q[0] = q0;
  }
  return K;
}
[[gnu::always_inline]] inline void get_corrections(Decoder& rc, Models& m, std::vector<std::pair<std::uint32_t, std::int64_t>>& corr) {
  const std::size_t n_corr = static_cast<std::size_t>(get_gamma(rc, m.ncorr) - 1);
  corr.clear();
  std::uint64_t next = 0;
  bool run = false, prev_neg = false;
  for (std::size_t i = 0; i < n_corr; ++i) {
    const std::uint64_t v = get_gamma(rc, run ? m.gap_run : m.gap);
    const std::uint64_t frame = next + (v - 1);
    run = i > 0 && v == 1;
    bool neg;
    if (i == 0) {
      neg = rc.decode_direct(1) != 0;
    } else {
      const std::uint64_t d = frame - corr.back().first;
      neg = (rc.decode_bit(m.csign[d >= 3 ? 2 : d - 1]) != 0) != prev_neg;
    }
    prev_neg = neg;
    corr.emplace_back(static_cast<std::uint32_t>(frame), with_sign(get_gamma(rc, m.cmag), neg));
    next = frame + 1;
  }
}

// v7's coefficients (spec §6.2).
template <class C>
void put_v7(const SegmentSymbols& s, Models& m, C& rc) {
  put_head(s, m, rc);
  std::uint64_t p1 = 0, p2 = 0, p3 = 0, p4 = 0;
  for (std::size_t k = 1; k < s.coefficients.size(); ++k) {
    const std::int64_t q = s.coefficients[k];
    const std::uint64_t sum = p1 + (p2 + p3 + p4 + 1) / 2;
    const unsigned band = coefficient_band(k), cls = magnitude_class(sum);
    const std::uint64_t a = magnitude(q);
    rc.encode_bit(m.zero[band * kClasses + cls], a != 0);
    if (a != 0) {
      rc.encode_direct(q < 0, 1);
      const unsigned g = std::min(band / 4, 3u) * kClasses + cls;
      rc.encode_bit(m.gt1[g], a > 1);
      if (a > 1) {
        rc.encode_bit(m.gt2[g], a > 2);
        if (a > 2) put_gamma_msb(rc, m.rest[rest_row(sum)], m.rest_msb[rest_row(sum)], a - 2);
      }
    }
    p4 = p3, p3 = p2, p2 = p1, p1 = std::min<std::uint64_t>(a, 1u << 20);
  }
  put_corrections(s, m, rc);
}
[[gnu::noinline]] void get_v7(Decoder rc, Models& m, SegmentSymbols& s) {
  const std::size_t K = get_head(rc, m, s.coefficients);
  std::uint64_t p1 = 0, p2 = 0, p3 = 0, p4 = 0;
  for (std::size_t k = 1; k < K; ++k) {
    const std::uint64_t sum = p1 + (p2 + p3 + p4 + 1) / 2;
    const unsigned band = coefficient_band(k), cls = magnitude_class(sum);
    std::uint64_t a = 0;
    std::int64_t q = 0;
    if (rc.decode_bit(m.zero[band * kClasses + cls])) {
      const bool neg = rc.decode_direct(1) != 0;
      const unsigned g = std::min(band / 4, 3u) * kClasses + cls;
      a = 1;
      if (rc.decode_bit(m.gt1[g])) {
        a = 2;
        if (rc.decode_bit(m.gt2[g])) a = get_gamma_msb(rc, m.rest[rest_row(sum)], m.rest_msb[rest_row(sum)]) + 2;
      }
      q = with_sign(a, neg);
    }
    s.coefficients[k] = q;
    p4 = p3, p3 = p2, p2 = p1, p1 = std::min<std::uint64_t>(a, 1u << 20);
  }
  get_corrections(rc, m, s.corrections);
}

// v7's coefficients again, decoded as one flat loop of decisions: the position in the unary chain zero flag, gt1,
// gt2, rest prefix is a state, and a coefficient's end (a decision 0) selects the next coefficient's zero model
// (worked out before the decision) instead of leaving a loop: no branch on the bits, except into the rest's
// msb (|q| >= 4).
[[gnu::always_inline]] inline unsigned rest_row_nb(std::uint64_t s) {
  const std::uint64_t t = s < 2 ? 2 : s;
  const unsigned w = static_cast<unsigned>(std::bit_width(t));
  const unsigned r = std::min(2 * w - 2 + static_cast<unsigned>((t >> (w - 2)) & 1), kRestRows - 1);
  return s < 2 ? static_cast<unsigned>(s) : r;
}
[[gnu::always_inline]] inline unsigned class_nb(std::uint64_t s) {
  static constexpr auto kClass = [] {
    std::array<std::uint8_t, 128> t{};
    for (unsigned v = 0; v < 128; ++v)
      t[v] = static_cast<std::uint8_t>(v <= 2 ? v : v <= 4 ? 3 : v <= 8 ? 4 : v <= 16 ? 5 : v <= 31 ? 6 : v <= 63 ? 7 : 8);
    return t;
  }();
  const unsigned c = kClass[s & 127];
  return s < 128 ? c : kClasses - 1;
}
struct Ctx {
  std::uint16_t *zp, *g1, *g2, *rb, *mb;
};
[[gnu::always_inline]] inline Ctx context_of(Models& m, std::size_t k, std::uint64_t sum) {
  const unsigned band = coefficient_band(k), cls = class_nb(sum), row = rest_row_nb(sum);
  const unsigned g = std::min(band / 4, 3u) * kClasses + cls;
  return {m.zero + band * kClasses + cls, m.gt1 + g, m.gt2 + g, m.rest[row], m.rest_msb[row]};
}
[[gnu::noinline]] void get_v7_flat(Decoder rc, Models& m, SegmentSymbols& s) {
  const std::size_t K = get_head(rc, m, s.coefficients);
  if (K >= 2) {
    std::int64_t* out = s.coefficients.data();
    std::uint64_t p1 = 0, p2 = 0, p3 = 0;
    std::size_t k = 1;
    unsigned pos = 0;
    std::uint64_t neg = 0;
    Ctx c = context_of(m, 1, 0);
    std::uint16_t* mp = c.zp;
    for (;;) {
      // If this decision is 0 with pos <= 3, |q| = pos and the next coefficient's context is known now.
      const std::uint64_t sum_h = pos + (p1 + p2 + p3 + 1) / 2;
      const Ctx h = context_of(m, k + 1, sum_h);
      std::uint16_t* const cont = pos == 0 ? c.g1 : pos == 1 ? c.g2 : c.rb + (pos - 2);
      const unsigned b = rc.decode_bit(*mp);
      const std::uint64_t r = rc.decode_direct(pos == 0 ? b : 0u);
      neg = pos == 0 ? r : neg;
      if (b == 0 && pos >= 4) {  // the rest's length L = pos - 2 >= 2: its msb and low bits
        const unsigned L = pos - 2;
        const std::uint64_t t = rc.decode_bit(c.mb[std::min(L, kMsbLengths - 1)]);
        const std::uint64_t v = (std::uint64_t{1} << (L - 1)) | (t << (L - 2)) | rc.decode_direct(L - 2);
        const std::uint64_t a = v + 2;
        out[k] = neg ? -static_cast<std::int64_t>(a) : static_cast<std::int64_t>(a);
        const std::uint64_t a1 = std::min<std::uint64_t>(a, 1u << 20);
        const std::uint64_t sum = a1 + (p1 + p2 + p3 + 1) / 2;
        p3 = p2, p2 = p1, p1 = a1;
        if (++k == K) break;
        c = context_of(m, k, sum);
        mp = c.zp;
        pos = 0;
        continue;
      }
      if (pos >= 64) break;  // damaged (a length >= 63)
      const bool stop = b == 0;
      out[k] = neg ? -static_cast<std::int64_t>(pos) : static_cast<std::int64_t>(pos);
      p3 = stop ? p2 : p3;
      p2 = stop ? p1 : p2;
      p1 = stop ? pos : p1;
      k += stop;
      c.zp = stop ? h.zp : c.zp;
      c.g1 = stop ? h.g1 : c.g1;
      c.g2 = stop ? h.g2 : c.g2;
      c.rb = stop ? h.rb : c.rb;
      c.mb = stop ? h.mb : c.mb;
      mp = stop ? h.zp : cont;
      pos = stop ? 0 : pos + 1;
      if (k == K) break;
    }
  }
  get_corrections(rc, m, s.corrections);
}

// The tree's symbol of |q|.
unsigned tree_symbol(std::uint64_t a, unsigned& L) {
  L = bit_length(a);
  if (L < 2) return static_cast<unsigned>(a);
  const unsigned msb = static_cast<unsigned>((a >> (L - 2)) & 1);
  const unsigned esc = escape_length();
  return (L >= esc ? 2 * esc - 2 : 2 + 2 * (L - 2)) + msb;
}
template <class C>
void put_tree(const SegmentSymbols& s, Models& m, TreeModels& t, C& rc) {
  put_head(s, m, rc);
  std::uint64_t p1 = 0, p2 = 0, p3 = 0, p4 = 0;
  for (std::size_t k = 1; k < s.coefficients.size(); ++k) {
    const std::int64_t q = s.coefficients[k];
    const std::uint64_t sum = p1 + (p2 + p3 + p4 + 1) / 2;
    const std::uint64_t a = magnitude(q);
    unsigned L = 0;
    const unsigned S = tree_symbol(a, L);
    std::uint16_t* tm = t.tree[tree_context(k, sum)];
    unsigned node = 1;
    for (int i = static_cast<int>(g_levels) - 1; i >= 0; --i) {
      const unsigned b = (S >> i) & 1;
      rc.encode_bit(tm[node], b);
      node = 2 * node + b;
    }
    if (S >= 2 * escape_length() - 2) put_gamma(rc, t.esc, L - escape_length() + 1);
    if (a != 0) rc.encode_direct(q < 0, 1);
    if (L >= 2) rc.encode_direct(a, L - 2);
    p4 = p3, p3 = p2, p2 = p1, p1 = std::min<std::uint64_t>(a, 1u << 20);
  }
  put_corrections(s, m, rc);
}
template <int Mode>
[[gnu::noinline]] void get_tree(Decoder rc, Models& m, TreeModels& t, SegmentSymbols& s) {
  const std::size_t K = get_head(rc, m, s.coefficients);
  std::uint64_t p1 = 0, p2 = 0, p3 = 0, p4 = 0;
  for (std::size_t k = 1; k < K; ++k) {
    const std::uint64_t sum = p1 + (p2 + p3 + p4 + 1) / 2;
    std::uint16_t* tm = t.tree[tree_context<Mode>(k, sum)];
    const unsigned S = rc.tree_leaf(tm);
    unsigned L = S < 2 ? S : (S >> 1) + 1;
    if (S >= 2 * escape_length() - 2) [[unlikely]] L = static_cast<unsigned>(escape_length() - 1 + get_gamma(rc, t.esc));
    const bool neg = rc.decode_direct(S != 0 ? 1u : 0u) != 0;
    const unsigned nlow = L >= 2 ? L - 2 : 0;
    const std::uint64_t low = rc.decode_direct(nlow);
    const std::uint64_t big = (std::uint64_t{2} << nlow) | (std::uint64_t{S & 1u} << nlow) | low;
    const std::uint64_t a = L >= 2 ? big : S;
    s.coefficients[k] = neg ? -static_cast<std::int64_t>(a) : static_cast<std::int64_t>(a);
    p4 = p3, p3 = p2, p2 = p1, p1 = std::min<std::uint64_t>(a, 1u << 20);
  }
  get_corrections(rc, m, s.corrections);
}

// --pairs: two segments' tree decodes interleaved, one coefficient of each per step (two independent chains of
// decisions, neither branching on its bits), then each one's corrections.
struct TreeLane {
  Decoder rc;
  Models* m;
  TreeModels* t;
  SegmentSymbols* s;
  std::size_t K = 0, k = 1;
  std::uint64_t p1 = 0, p2 = 0, p3 = 0, p4 = 0;
};
template <int Mode>
[[gnu::always_inline]] inline void tree_step(TreeLane& x) {
  const std::uint64_t sum = x.p1 + (x.p2 + x.p3 + x.p4 + 1) / 2;
  std::uint16_t* tm = x.t->tree[tree_context<Mode>(x.k, sum)];
  const unsigned S = x.rc.tree_leaf(tm);
  unsigned L = S < 2 ? S : (S >> 1) + 1;
  if (S >= 2 * escape_length() - 2) [[unlikely]] L = static_cast<unsigned>(escape_length() - 1 + get_gamma(x.rc, x.t->esc));
  const bool neg = x.rc.decode_direct(S != 0 ? 1u : 0u) != 0;
  const unsigned nlow = L >= 2 ? L - 2 : 0;
  const std::uint64_t low = x.rc.decode_direct(nlow);
  const std::uint64_t big = (std::uint64_t{2} << nlow) | (std::uint64_t{S & 1u} << nlow) | low;
  const std::uint64_t a = L >= 2 ? big : S;
  x.s->coefficients[x.k] = neg ? -static_cast<std::int64_t>(a) : static_cast<std::int64_t>(a);
  x.p4 = x.p3, x.p3 = x.p2, x.p2 = x.p1, x.p1 = std::min<std::uint64_t>(a, 1u << 20);
  ++x.k;
}
template <int Mode>
[[gnu::noinline]] void get_tree_pair(TreeLane a, TreeLane b) {
  a.K = get_head(a.rc, *a.m, a.s->coefficients);
  b.K = get_head(b.rc, *b.m, b.s->coefficients);
  while (a.k < a.K && b.k < b.K) {
    tree_step<Mode>(a);
    tree_step<Mode>(b);
  }
  while (a.k < a.K) tree_step<Mode>(a);
  while (b.k < b.K) tree_step<Mode>(b);
  get_corrections(a.rc, *a.m, a.s->corrections);
  get_corrections(b.rc, *b.m, b.s->corrections);
}

// Counts of every decision by model (index from base), for the tables.
struct Counter {
  const std::uint16_t* base;
  std::vector<std::array<double, 2>>& counts;
  void encode_bit(std::uint16_t& p, unsigned b) { counts[static_cast<std::size_t>(&p - base)][b != 0] += 1; }
  void encode_direct(std::uint64_t, unsigned) {}
};
template <class T>
void table_from(std::vector<std::array<double, 2>>& counts, T& out) {
  auto* p = reinterpret_cast<std::uint16_t*>(&out);
  for (std::size_t i = 0; i < counts.size(); ++i) {
    const auto [n0, n1] = counts[i];
    p[i] = static_cast<std::uint16_t>(std::clamp(std::lround(2048.0 * (n0 + 0.5) / (n0 + n1 + 1.0)), 31L, 2017L));
  }
}

struct Coded {
  std::vector<std::uint8_t> range, raw;
};
template <class Put>
Coded code_one(Put&& put) {
  RangeEncoder rc;
  put(rc);
  Coded c;
  c.range = rc.finish();
  c.raw = rc.raw();
  c.range.resize(c.range.size() + 16, 0);  // the decoder may read past the end (zeros)
  c.raw.resize(c.raw.size() + 16, 0);
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  int first = 1, passes = 20;
  while (first < argc && argv[first][0] == '-') {
    const std::string_view a = argv[first];
    if (a == "--ctx" && first + 1 < argc) g_ctx_mode = std::atoi(argv[++first]);
    else if (a == "--passes" && first + 1 < argc) passes = std::atoi(argv[++first]);
    else if (a == "--flat") g_flat = true;
    else if (a == "--levels" && first + 1 < argc) g_levels = std::atoi(argv[++first]) == 4 ? 4u : 5u;
    else if (a == "--no-corrections") g_no_corrections = true;
    else if (a == "--pairs") g_pairs = true;
    else {
      std::fprintf(stderr, "usage: mocarc_tree_probe [--ctx N] [--levels 4|5] [--passes P] [--flat] [--pairs] [--no-corrections] FILE...\n");
      return 2;
    }
    ++first;
  }
  const Scheme* dct = find_scheme("mocarc-dct");
  if (!dct) return 1;
  std::printf("| bound mm | v7 bytes (Appendix A) | v7 bytes (counted table) | tree bytes | change | v7 decode ns/coord | tree ns/coord | speed |\n|---|---|---|---|---|---|---|---|\n");
  for (double bound_mm : {0.1, 0.5, 1.0}) {
    std::vector<SegmentSymbols> segs;
    std::size_t coords = 0;
    std::vector<std::size_t> seg_frames;
    for (int f = first; f < argc; ++f) {
      auto rec = read_recording(argv[f]);
      if (!rec) {
        std::fprintf(stderr, "%s\n", rec.error().message.c_str());
        return 1;
      }
      const ChannelSet cs = channels_from_recording(*rec);
      EncodeOptions o;
      o.target = {TargetKind::max_abs_error, bound_mm / millimetres_per_unit(rec->units)};
      auto enc = dct->encode(cs, o);
      if (!enc) return 1;
      const EncodedLayout& L = enc->layout;
      for (std::size_t b = 0; b < L.n_blocks; ++b) {
        const std::size_t n = std::min(L.block_frames, L.n_frames - b * L.block_frames);
        std::vector<SegmentSymbols> sym;
        std::vector<char> gap;
        std::vector<std::vector<std::int64_t>> q;
        if (!read_block_segments([&](std::size_t c) { return std::span<const std::uint8_t>(enc->segments[c * L.n_blocks + b]); },
                                 L.n_channels, n, kFormatVersion, sym, q, gap))
          return 1;
        for (std::size_t c = 0; c < L.n_channels; ++c) {
          if (gap[c]) continue;
          if (g_no_corrections) sym[c].corrections.clear();
          segs.push_back(std::move(sym[c]));
          seg_frames.push_back(n);
          coords += n;
        }
      }
    }
    if (g_pairs && segs.size() % 2 == 1) {  // both variants decode the same even number of segments
      coords -= seg_frames.back();
      segs.pop_back();
    }
    // Tables counted on these segments.
    auto v7_counts = std::vector<std::array<double, 2>>(sizeof(Models) / 2);
    auto tree_counts = std::vector<std::array<double, 2>>(sizeof(TreeModels) / 2);
    for (const auto& s : segs) {
      Models m;
      m.reset();
      Counter cv{reinterpret_cast<const std::uint16_t*>(&m), v7_counts};
      put_v7(s, m, cv);
      TreeModels t{};
      Counter ct{reinterpret_cast<const std::uint16_t*>(&t), tree_counts};
      // the tree's decisions alone (its count, DC and corrections are v7's, counted above)
      struct Both {
        Counter& t;
        const std::uint16_t* tb;
        void encode_bit(std::uint16_t& p, unsigned b) {
          if (&p >= tb && &p < tb + sizeof(TreeModels) / 2) t.encode_bit(p, b);
        }
        void encode_direct(std::uint64_t, unsigned) {}
      } both{ct, reinterpret_cast<const std::uint16_t*>(&t)};
      Models mx;
      mx.reset();
      put_tree(s, mx, t, both);
    }
    Models v7_table;
    table_from(v7_counts, v7_table);
    TreeModels tree_table;
    table_from(tree_counts, tree_table);
    Models appendix;
    appendix.reset();
    const Models& tree_head = v7_table;  // count, DC and corrections: the same decisions in both
    std::size_t bytes_a = 0, bytes_v7 = 0, bytes_tree = 0;
    std::vector<Coded> cv7, ctree;
    for (const auto& s : segs) {
      Models m = appendix;
      bytes_a += [&] {
        const Coded c = code_one([&](RangeEncoder& rc) { put_v7(s, m, rc); });
        return c.range.size() + c.raw.size() - 32;
      }();
      m = v7_table;
      cv7.push_back(code_one([&](RangeEncoder& rc) { put_v7(s, m, rc); }));
      bytes_v7 += cv7.back().range.size() + cv7.back().raw.size() - 32;
      m = tree_head;
      TreeModels t = tree_table;
      ctree.push_back(code_one([&](RangeEncoder& rc) { put_tree(s, m, t, rc); }));
      bytes_tree += ctree.back().range.size() + ctree.back().raw.size() - 32;
    }
    // Decode both, alternated; check the symbols.
    double best_v7 = 1e30, best_tree = 1e30;
    SegmentSymbols out;
    out.coefficients.reserve(1 << 14);
    out.corrections.reserve(1 << 14);
    for (int p = 0; p < passes; ++p) {
      for (int variant = 0; variant < 2; ++variant) {
        const auto t0 = std::chrono::steady_clock::now();
        if (variant == 1 && g_pairs) {
          SegmentSymbols out2;
          out2.coefficients.reserve(1 << 14);
          out2.corrections.reserve(1 << 14);
          for (std::size_t i = 0; i + 1 < segs.size(); i += 2) {
            const Coded& c0 = ctree[i];
            const Coded& c1 = ctree[i + 1];
            Models m0 = tree_head, m1 = tree_head;
            TreeModels tm0 = tree_table, tm1 = tree_table;
            TreeLane l0{Decoder(c0.range.data(), c0.range.size(), FastRaw(c0.raw.data(), c0.raw.size())), &m0, &tm0, &out};
            TreeLane l1{Decoder(c1.range.data(), c1.range.size(), FastRaw(c1.raw.data(), c1.raw.size())), &m1, &tm1, &out2};
            if (g_ctx_mode == 0) get_tree_pair<0>(l0, l1);
            else if (g_ctx_mode == 1) get_tree_pair<1>(l0, l1);
            else get_tree_pair<2>(l0, l1);
            if (p == 0 && (out.coefficients != segs[i].coefficients || out.corrections != segs[i].corrections ||
                           out2.coefficients != segs[i + 1].coefficients || out2.corrections != segs[i + 1].corrections)) {
              std::fprintf(stderr, "pairs: segments %zu, %zu decoded wrongly\n", i, i + 1);
              return 1;
            }
          }
        }
        for (std::size_t i = 0; i < segs.size() && !(variant == 1 && g_pairs); ++i) {
          const Coded& c = variant == 0 ? cv7[i] : ctree[i];
          Decoder rc(c.range.data(), c.range.size(), FastRaw(c.raw.data(), c.raw.size()));
          Models m = variant == 0 ? v7_table : tree_head;
          if (variant == 0) {
            if (g_flat) get_v7_flat(rc, m, out); else get_v7(rc, m, out);
          } else {
            TreeModels t = tree_table;
            if (g_ctx_mode == 0) get_tree<0>(rc, m, t, out);
            else if (g_ctx_mode == 1) get_tree<1>(rc, m, t, out);
            else if (g_ctx_mode == 3) get_tree<3>(rc, m, t, out);
            else get_tree<2>(rc, m, t, out);
          }
          if (p == 0 && (out.coefficients != segs[i].coefficients || out.corrections != segs[i].corrections)) {
            std::fprintf(stderr, "variant %d: segment %zu decoded wrongly\n", variant, i);
            return 1;
          }
        }
        const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / static_cast<double>(coords);
        (variant == 0 ? best_v7 : best_tree) = std::min(variant == 0 ? best_v7 : best_tree, ns);
      }
    }
    std::printf("| %.1f | %zu | %zu | %zu | %+.2f %% | %.2f | %.2f | %.2fx |\n", bound_mm, bytes_a, bytes_v7, bytes_tree,
                100.0 * (static_cast<double>(bytes_tree) / static_cast<double>(bytes_v7) - 1.0), best_v7, best_tree, best_v7 / best_tree);
    std::fflush(stdout);
  }
  return 0;
}
