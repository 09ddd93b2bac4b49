// mocarc_dct_format.hpp (private): constants and segment coding of mocarc-dct (spec/CODEC-mocarc-dct.md).
// One place for every number of the bitstream; the spec section is named beside each.
#pragma once

#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "mocarc/error.hpp"

namespace mocarc::detail::dct {

inline constexpr std::int64_t kFormatVersion = 12;      // spec §2: params "version" (3 to 11 are decoded too, spec §9)
inline constexpr std::size_t kDefaultBlockFrames = 2048; // spec §2: 2048 measured 1.3 % smaller than 1024, 4096 only 0.5 % more (bench/README)
// spec §2: the encoder's block length for a recording of n frames: kDefaultBlockFrames, except that a recording
// of at most kMaxSingleBlockFrames frames whose last block would be shorter than kShortLastBlock frames is one
// block (a short last block costs its segments' fixed parts and models learnt afresh for few frames:
// bench/README.md, the layout of short tails). Any block length decodes; this is the encoder's choice.
inline constexpr std::size_t kMaxSingleBlockFrames = 8192;
inline constexpr std::size_t kShortLastBlock = 512;
inline std::size_t encoder_block_frames(std::size_t n_frames) {
  const std::size_t tail = n_frames % kDefaultBlockFrames;
  const bool one = n_frames > kDefaultBlockFrames && n_frames <= kMaxSingleBlockFrames && tail != 0 && tail < kShortLastBlock;
  return one ? n_frames : kDefaultBlockFrames;
}
inline constexpr std::uint8_t kAllGapSegment = 0xFF;     // spec §3: byte 0 of a block without valid samples
inline constexpr unsigned kMaxBoundShift = 254;          // spec §3: bound_shift in [0, 254]
inline constexpr unsigned kStepCodeBias = 128;           // spec §3: step = bound * 2^((step_code - 128) / 16)
// spec §3 (version 7): the header byte. Bit 7: bound_shift and step_code follow (else 0 and the version's default
// step code); bits 0-2: the weight code (0: no reference; 1-5: a reference with weight kCodedWeights[code]; 6: a
// reference with a weight byte); bit 3: a second reference follows (version 7; only with a first one); bit 4: the
// coded values are dependently quantized (version 9, spec §3.3); bit 6 is 0 (version 9: bits 5-6; versions 7 and 8:
// bits 4-6; version 6: bits 3-6). Version 10: the header byte 0x20 (bit 5 alone) is a copy segment, the block's
// samples of another channel (spec §3.4); bit 5 with any other bit is damaged.
inline constexpr std::uint8_t kCopySegment = 0x20;
inline constexpr std::uint8_t kHeaderReservedV10 = 0x40;
// Version 11: bit 6 is a time-domain segment (spec §3.5), with bit 7 (its bound_shift byte) and no other bit;
// version 12: and bit 5, a Rice-coded body (spec §3.5.2).
inline constexpr std::uint8_t kHeaderTimeDomain = 0x40;
inline constexpr std::uint8_t kHeaderRice = 0x20;
inline constexpr std::uint8_t kHeaderExplicitStep = 0x80;
inline constexpr std::uint8_t kHeaderSecondReference = 0x08;
inline constexpr std::uint8_t kHeaderDependent = 0x10;
inline constexpr std::uint8_t kHeaderReserved = 0x60;
inline constexpr std::uint8_t kHeaderReservedV7 = 0x70;
inline constexpr std::uint8_t kHeaderReservedV6 = 0x78;
inline constexpr std::uint8_t kHeaderWeightMask = 0x07;
// spec §3: the step code a header without step fields implies. Version 9: step = 2^(23/16) bound = 2.71 bound
// (the trellis of §3.3 reaches the bound with a coarser step); versions 6 to 8: 2^(5/4) bound = 2.38 bound.
inline constexpr unsigned kDefaultStepCode = kStepCodeBias + 23;
inline constexpr unsigned kDefaultStepCodeV8 = kStepCodeBias + 20;
inline constexpr unsigned default_step_code(std::int64_t version) { return version >= 9 ? kDefaultStepCode : kDefaultStepCodeV8; }
inline constexpr unsigned kCodedWeights[6] = {0, 16, 8, 12, 14, 18};  // index: weight code 1-5 (0: no reference)
inline constexpr unsigned kWeightByteCode = 6;
// spec §3: the header byte's weight code of a reference with weight w (kWeightByteCode: a weight byte).
inline unsigned weight_code(unsigned w) {
  for (unsigned c = 1; c < kWeightByteCode; ++c)
    if (kCodedWeights[c] == w) return c;
  return kWeightByteCode;
}
inline constexpr std::size_t kMaxBlockFrames = 1u << 20; // spec §2: a decoder may reject larger blocks
// spec §3.1: inter-channel prediction. A segment may name a reference channel of the same block; its
// coefficients are q[k] = pred[k] + d[k], pred[k] = (w * q_ref[k] + 2^(kWeightShift-1)) >> kWeightShift.
inline constexpr std::size_t kNoReference = static_cast<std::size_t>(-1);
inline constexpr unsigned kWeightShift = 4;              // spec §3.1: w / 16
inline constexpr unsigned kWeightOne = 1u << kWeightShift;
inline constexpr unsigned kMaxLeb128Bytes = 5;           // spec §3.1, §3.2: a LEB128 field (< 2^35) has at most 5 bytes
inline constexpr std::size_t kMaxReferenceDepth = 8;     // spec §3.1: longest chain of references a decoder follows
inline constexpr std::int64_t kMaxCoefficient = std::int64_t{1} << 62;  // spec §4: |q| < 2^62

// Coefficient contexts (spec §6.1).
inline constexpr unsigned kBands = 16;
inline constexpr unsigned kClasses = 10;                 // classes of the context sum (zero, gt1, gt2)
inline constexpr unsigned kRestRows = 28;                // half-octaves of the context sum (rest)
// spec §3.5.2 (version 12): a time-domain residual's Rice parameter by the row of its context sum (rest_row), and its
// escape: kTimeEscapeZeros zero bits, then the bit length of the mapped value in kTimeEscapeLengthBits bits. The
// table was fitted on the time-domain residuals of the nine dance files at 0.1 mm (rows from 12 on: row / 2 - 1).
inline constexpr std::uint8_t kTimeRiceK[kRestRows] = {0, 0, 1, 1, 2, 2, 2, 3, 3, 4, 4, 5, 5, 5,
                                                       6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12};
inline constexpr unsigned kTimeEscapeZeros = 20;
inline constexpr unsigned kTimeEscapeLengthBits = 6;
inline constexpr unsigned kMsbLengths = 16;              // rest_msb: prefix lengths 2..15 (15: and longer)
inline constexpr unsigned kGammaLen = 64;                // unary prefix positions of an adaptive gamma code

// Probability models of one segment of versions 4 to 7 (spec §9; their table is Appendix C, kInitProbs).
struct Models {
  std::uint16_t zero[kBands * kClasses];      // coefficient k >= 1 is zero
  std::uint16_t gt1[4 * kClasses];            // |q| > 1
  std::uint16_t gt2[4 * kClasses];            // |q| > 2
  std::uint16_t rest[kRestRows][kGammaLen];   // gamma prefix of |q| - 2, by the row of the context sum
  std::uint16_t count[kGammaLen];             // gamma prefix of K + 1 (coefficients coded)
  std::uint16_t dc_zero[1];
  std::uint16_t dc[kGammaLen];                // gamma prefix of |q0|
  std::uint16_t ncorr[kGammaLen];             // gamma prefix of the number of corrections + 1
  std::uint16_t gap[kGammaLen];               // gamma prefix of the run before a correction + 1
  std::uint16_t cmag[kGammaLen];              // gamma prefix of |correction|
  std::uint16_t csign[3];                     // correction sign differs from the previous one's, by distance 1, 2, >= 3
  std::uint16_t gap_run[kGammaLen];           // gap prefix when the previous correction directly followed its predecessor
  std::uint16_t rest_msb[kRestRows][kMsbLengths];  // first bit below the leading 1 of |q| - 2, by row and prefix length
  void reset();
};

// Version 8 (spec §6.2): each coefficient k >= 1 is a symbol S of kTreeLevels bits, coded by a binary tree of
// adaptive decisions (node i's children 2i + 1 and 2i + 2, leaf S = node - kTreeNodes) whose models are chosen by
// tree_context; S = 0: q = 0; 1: |q| = 1; 2 + 2 (L - 2) + (bit L - 2 of |q|) for a bit length 2 <= L < 8;
// 14 + that bit for L >= 8 (then L - 7 by an adaptive gamma with the models esc of its row). ModelsV8 is the
// version's model table (spec §5.2; its initial values are Appendix A, kInitProbsV8).
inline constexpr unsigned kTreeLevels = 4;
inline constexpr unsigned kTreeNodes = (1u << kTreeLevels) - 1;        // 15 decisions' models per context
inline constexpr unsigned kTreeEscapeLength = 1u << (kTreeLevels - 1);  // 8: bit lengths from here escape
inline constexpr unsigned kTreeBandGroups = 8;                          // tree_band_group
inline constexpr unsigned kTreeContexts = kTreeBandGroups * kRestRows;  // 224
struct ModelsV8 {
  std::uint16_t tree[kTreeContexts][kTreeNodes];  // the coefficient symbol's decisions, by context and node
  std::uint16_t esc[kRestRows][kGammaLen];        // gamma prefix of L - 7 for a bit length L >= 8, by row (spec §6.1)
  std::uint16_t count[kGammaLen];
  std::uint16_t dc_zero[1];
  std::uint16_t dc[kGammaLen];
  std::uint16_t ncorr[kGammaLen];
  std::uint16_t gap[kGammaLen];
  std::uint16_t cmag[kGammaLen];
  std::uint16_t csign[3];
  std::uint16_t gap_run[kGammaLen];
  void reset();
};
// spec §5.2 (versions 7 and 8): the correction models, which a predicted segment starts from its (first)
// reference's final ones.
struct CorrectionModels {
  std::uint16_t ncorr[kGammaLen], gap[kGammaLen], cmag[kGammaLen], csign[3], gap_run[kGammaLen];
  template <class M>
  void save(const M& m);
  template <class M>
  void load(M& m) const;
};

// spec §6.1: band of coefficient index k >= 1.
inline unsigned coefficient_band(std::size_t k) {
  if (k < 4) return static_cast<unsigned>(k - 1);  // 0, 1, 2
  // half-octaves from 4: [4,6) -> 3, [6,8) -> 4, [8,12) -> 5, [12,16) -> 6, ...
  const unsigned l = static_cast<unsigned>(std::bit_width(k)) - 1;  // floor(log2 k) >= 2
  const unsigned half = (k >= (std::size_t{3} << (l - 1))) ? 1u : 0u;
  const unsigned b = 3 + 2 * (l - 2) + half;
  return b < kBands ? b : kBands - 1;
}
// spec §6.1: class of the context sum s (zero, gt1, gt2 models).
inline unsigned magnitude_class(std::uint64_t s) {
  // s <= 2: s; <= 4: 3; <= 8: 4; <= 16: 5 (a table: the branches were mispredicted in the decoder); above, one
  // class per octave: 17-31: 6, 32-63: 7, 64-127: 8, >= 128: 9
  static constexpr auto kClass = [] {
    std::array<std::uint8_t, 128> t{};
    for (unsigned v = 0; v < 128; ++v)
      t[v] = static_cast<std::uint8_t>(v <= 2 ? v : v <= 4 ? 3 : v <= 8 ? 4 : v <= 16 ? 5 : v <= 31 ? 6 : v <= 63 ? 7 : 8);
    return t;
  }();
  return s < 128 ? kClass[s] : kClasses - 1;
}
// Version 3 (spec §9; read for the archives written with it): 7 classes, the rest prefix by class, no rest_msb.
inline constexpr std::int64_t kOldestVersion = 3;
inline constexpr unsigned kClassesV3 = 7;
struct ModelsV3 {
  std::uint16_t zero[kBands * kClassesV3];
  std::uint16_t gt1[4 * kClassesV3];
  std::uint16_t gt2[4 * kClassesV3];
  std::uint16_t rest[kClassesV3][kGammaLen];
  std::uint16_t count[kGammaLen];
  std::uint16_t dc_zero[1];
  std::uint16_t dc[kGammaLen];
  std::uint16_t ncorr[kGammaLen];
  std::uint16_t gap[kGammaLen];
  std::uint16_t cmag[kGammaLen];
  std::uint16_t csign[3];
  std::uint16_t gap_run[kGammaLen];
  void reset();
};
inline unsigned magnitude_class_v3(std::uint64_t s) {
  const unsigned c = magnitude_class(s);
  return c < kClassesV3 ? c : kClassesV3 - 1;  // the same classes up to 6 (s > 16)
}

// spec §6.1: row of the context sum s (rest models): s for s < 2, then two rows per octave (by the bit below the
// leading one), capped at kRestRows - 1: 2, 3, 4-5, 6-7, 8-11, 12-15, 16-23, ...
inline unsigned rest_row(std::uint64_t s) {
  if (s < 2) return static_cast<unsigned>(s);
  const unsigned w = static_cast<unsigned>(std::bit_width(s));  // >= 2
  const unsigned r = 2 * w - 2 + static_cast<unsigned>((s >> (w - 2)) & 1);
  return r < kRestRows ? r : kRestRows - 1;
}

// spec §6.1: the context sum of the previous magnitudes a1 = a[k-1] ... a4 = a[k-4] (DC excluded). v2 looks
// four back (v1: a1 + a2): 0.5 mm 2.028 -> 2.013 bits/coord on the dance files (bench/README.md).
inline std::uint64_t context_sum(std::uint64_t a1, std::uint64_t a2, std::uint64_t a3, std::uint64_t a4) {
  return a1 + (a2 + a3 + a4 + 1) / 2;
}

// spec §3.5.2 (version 12): a time-domain residual r as the unsigned value u its Rice code holds, 2r for r >= 0
// and -2r - 1 for r < 0; and the bits of that code in the row of its context sum (see rice_code, mocarc_dct_segment.cpp).
inline std::uint64_t zigzag(std::int64_t r) {
  return r >= 0 ? 2 * static_cast<std::uint64_t>(r) : 2 * (static_cast<std::uint64_t>(-(r + 1))) + 1;
}
inline unsigned rice_code_bits(std::uint64_t u, unsigned row) {
  const unsigned k = kTimeRiceK[row];
  const std::uint64_t q = u >> k;
  return q < kTimeEscapeZeros ? static_cast<unsigned>(q) + 1 + k
                              : kTimeEscapeZeros + kTimeEscapeLengthBits + static_cast<unsigned>(std::bit_width(u)) - 1;
}
// spec §3.5.2: the bits of Q[0]'s Exp-Golomb code.
inline unsigned first_value_bits(std::int64_t q0) { return 2 * static_cast<unsigned>(std::bit_width(zigzag(q0) + 1)) - 1; }

// spec §6.1 (version 8): the tree's band group of coefficient k >= 1 of a transform of length N: with f =
// floor(2048 k / N), k's frequency on the scale of a 2048-point block, min(7, bit length of floor(f / 3)): f = 0-2
// -> 0, 3-5 -> 1, 6-11 -> 2, 12-23 -> 3, 24-47 -> 4, 48-95 -> 5, 96-191 -> 6, >= 192 -> 7 (two bands of §6.1 each
// at N = 2048). The scale keeps a short block's coefficients, which are of higher frequencies, out of the
// contexts of a long block's first ones (bench/README.md, twelfth session).
inline unsigned tree_band_group(std::size_t k, std::size_t N) {
  const unsigned g = static_cast<unsigned>(std::bit_width(k * kDefaultBlockFrames / N / 3));
  return g < kTreeBandGroups ? g : kTreeBandGroups - 1;
}
// tree_band_group for k = 1, 2, 3, ... in turn, without a division per coefficient: group g >= 1 starts at the
// first k with floor(2048 k / N) >= 3 * 2^(g - 1), k = ceil(3 * 2^(g - 1) * N / 2048).
class TreeBandWalk {
 public:
  explicit TreeBandWalk(std::size_t N) : N_(N), next_(first_k(1)) {}
  // The group of k; k must not decrease from call to call.
  [[gnu::always_inline]] unsigned at(std::size_t k) {
    while (k >= next_) [[unlikely]] {
      ++group_;
      next_ = group_ + 1 < kTreeBandGroups ? first_k(group_ + 1) : ~std::size_t{0};
    }
    return group_;
  }

 private:
  std::size_t first_k(unsigned g) const {
    return ((std::size_t{3} << (g - 1)) * N_ + kDefaultBlockFrames - 1) / kDefaultBlockFrames;
  }
  std::size_t N_;
  std::size_t next_;
  unsigned group_ = 0;
};
// spec §6.2 (version 8): the tree symbol S of a magnitude a, and a's bit length L, without a branch on a <= 1
// (the encoder's trellis weighs candidates 0, 1, 2, ... in no order a predictor learns): with l = max(L, 2) - 2
// and m the bit below the leading one, S = min(2 + 2 l + m, 14 + m) for a >= 2 (2 + 2 l >= 14 exactly when L >= 8).
inline unsigned tree_symbol(std::uint64_t a, unsigned& L) {
  L = static_cast<unsigned>(std::bit_width(a));
  const unsigned l = std::max(L, 2u) - 2, m = static_cast<unsigned>((a >> l) & 1);
  const unsigned big = std::min(2 + 2 * l + m, 2 * kTreeEscapeLength - 2 + m);
  return a <= 1 ? static_cast<unsigned>(a) : big;
}
// spec §6.1 (version 8): the tree's context, band group x row of the context sum.
inline unsigned tree_context(unsigned band_group, std::uint64_t s) { return band_group * kRestRows + rest_row(s); }

// What one segment holds once entropy-decoded (spec §4).
struct SegmentSymbols {
  unsigned bound_shift = 0;
  unsigned step_code = kStepCodeBias;
  std::size_t reference = kNoReference;            // spec §3.1: channel whose coefficients predict these, or none
  unsigned weight = kWeightOne;                    // spec §3.1: prediction weight w (1..255), w / 16
  std::size_t reference2 = kNoReference;           // spec §3.1 (version 7): a second reference channel, or none
  int weight2 = 0;                                 // spec §3.1: its weight w2 (-128..127, not 0), w2 / 16
  bool half_steps = false;                         // version 9: q in units of step / 2 (spec §3.3)
  bool dependent = false;                          // version 9: the coded values are dependently quantized (§3.3)
  std::size_t copy_of = kNoReference;              // version 10: a copy of this channel's segment (spec §3.4)
  bool time_domain = false;                        // version 11: coefficients holds the values Q[t] (spec §3.5)
  bool rice = false;                               // version 12: a time-domain segment's body is Rice-coded (§3.5.2)
  std::vector<std::int64_t> coefficients;          // K coded values d (spec §3.1, §3.3)
  std::vector<std::pair<std::uint32_t, std::int64_t>> corrections;  // (frame in block, value), increasing frames
};

// Entropy-codes `s` for a block of n frames (spec §4–6). Appends to out.
// init: the correction models to start from (versions 7 and 8: the reference's final ones for a predicted segment;
// nullptr: the table's); final_models, if not null, receives the segment's final correction models.
void write_segment(const SegmentSymbols& s, std::size_t n, std::vector<std::uint8_t>& out,
                   const CorrectionModels* init = nullptr, CorrectionModels* final_models = nullptr);
// spec §3.4 (version 10): a copy segment, the block's samples of channel `source`.
void write_copy_segment(std::size_t source, std::vector<std::uint8_t>& out);
// spec §3.5: the residual r[t] = Q[t] - (2 Q[t-1] - Q[t-2]) (Q[-1] = Q[0]) of a time-domain segment's values,
// t >= 1 (the encoder keeps |Q| < 2^58).
inline std::int64_t time_residual(std::span<const std::int64_t> Q, std::size_t t) {
  return Q[t] - (2 * Q[t - 1] - Q[t >= 2 ? t - 2 : 0]);
}
// spec §3.5: a time-domain segment of the values Q[0 .. n-1] (steps of 2 bound_seg), bound_shift s; its body
// Rice-coded (spec §3.5.2, version 12) or range-coded (§3.5.1).
void write_time_segment(unsigned bound_shift, std::span<const std::int64_t> Q, bool rice, std::vector<std::uint8_t>& out);
// The encoder's binary decisions of `s` per model (index in the flat order of spec §5.2, the order of ModelsV8's
// fields, version 8's): counts[i][b] += 1 for every decision b with model i. What the initial table is trained
// from (bench/mocarc_train_init.cpp). counts must have sizeof(ModelsV8) / 2 entries.
// count_corrections = false leaves out the correction models' decisions (versions 7 and 8: a predicted segment starts
// them from its reference's, not from the table).
void count_model_bits(const SegmentSymbols& s, std::size_t n, std::span<std::array<std::uint64_t, 2>> counts,
                      bool count_corrections = true);
// The number of direct bits of `s` (spec §5.3: the raw part holds ceil(direct_bits / 8) bytes).
std::size_t direct_bits(const SegmentSymbols& s);
// Parses a segment of bitstream `version` (kOldestVersion..kFormatVersion) for a block of n frames. all_gap is
// set for a block without valid samples.
// Versions 7 and 8: a segment with a reference needs `init`, the final correction models of its (first) reference
// (read_segment's final_models of that segment); final_models, if not null, receives this segment's.
Status read_segment(std::span<const std::uint8_t> bytes, std::size_t n, SegmentSymbols& s, bool& all_gap,
                    std::int64_t version = kFormatVersion, const CorrectionModels* init = nullptr,
                    CorrectionModels* final_models = nullptr);
// The references of a segment from its header alone (versions 7 and 8: what must be read before it), in s.reference
// and s.reference2 (none for versions before 7, whose segments read_segment decodes alone).
Status read_segment_references(std::span<const std::uint8_t> bytes, SegmentSymbols& s, bool& all_gap,
                               std::int64_t version = kFormatVersion);
// One segment of a block as the decoder resolves it (spec §3.1): its symbols, its coefficients after the
// prediction, the longest path of references below it, and its final correction models (versions 7 and 8: where a
// segment predicted from it starts, spec §5.2).
struct ResolvedSegment {
  bool done = false;  // resolved (the caller clears it for a new block)
  bool all_gap = false;
  SegmentSymbols symbols;
  std::vector<std::int64_t> q;
  std::size_t chain = 0;
  CorrectionModels models;
};
// Resolves segment c of a block of n frames, its references first (each segment once: `done`), `links` references
// away from the segment asked for: bytes(c) gives channel c's bytes (c < segs.size()), valid for the whole block
// (the walk may come back to c through a cycle before it fails); a failure is worded by error(channel, what).
// Versions 7 and 8 read a segment's header, resolve its references, then read its body from the first reference's
// correction models; before version 7 the body comes first. Damaged (spec §3.1): a reference to the segment's own
// channel or to none, a path of references longer than kMaxReferenceDepth (a cycle recurses until it is), an
// all-gap reference.
Status resolve_segment(std::span<ResolvedSegment> segs, const std::function<Result<std::span<const std::uint8_t>>(std::size_t)>& bytes,
                       std::size_t c, std::size_t n, std::int64_t version, std::size_t links,
                       const std::function<Error(std::size_t, const std::string&)>& error);
// The segments of one block of n frames, segment(c) giving channel c's bytes (c < n_channels), resolved by
// resolve_segment (each after its references); q[c] gets each segment's coefficients after its prediction
// (spec §3.1), all_gap[c] whether it is all-gap; models, if not null, each segment's final correction models.
Status read_block_segments(const std::function<std::span<const std::uint8_t>(std::size_t)>& segment, std::size_t n_channels,
                           std::size_t n, std::int64_t version, std::vector<SegmentSymbols>& s,
                           std::vector<std::vector<std::int64_t>>& q, std::vector<char>& all_gap,
                           std::vector<CorrectionModels>* models = nullptr);

// spec §3.1: pred[k] = (w * ref[k] + 8) >> 4 (floor), in exact integer arithmetic (|w * ref| < 2^70).
__extension__ using Int128 = __int128;  // GCC and clang
inline Int128 predict_coefficient(std::int64_t ref, unsigned weight) {
  constexpr std::int64_t kFast = std::int64_t{1} << 54;  // |w * ref + 8| < 2^63: 64-bit arithmetic is exact
  if (ref < kFast && ref > -kFast) return (ref * static_cast<std::int64_t>(weight) + (1 << (kWeightShift - 1))) >> kWeightShift;
  return (static_cast<Int128>(ref) * weight + (1 << (kWeightShift - 1))) >> kWeightShift;  // arithmetic shift
}
// spec §3.1 (version 7), two references: pred[k] = (w * ref[k] + w2 * ref2[k] + 8) >> 4 (|sum| < 2^71).
inline Int128 predict_coefficient(std::int64_t ref, unsigned weight, std::int64_t ref2, int weight2) {
  return (static_cast<Int128>(ref) * weight + static_cast<Int128>(ref2) * weight2 + (1 << (kWeightShift - 1))) >> kWeightShift;
}
// The same as a double (the encoder's residuals): through int64 where it fits, the same rounding as from
// __int128 without libgcc's __floattidf (17 % of the encoder's residual() in callgrind on choreonet/15).
inline double predict_coefficient_double(std::int64_t ref, unsigned weight) {
  const Int128 v = predict_coefficient(ref, weight);
  constexpr Int128 kLo = std::numeric_limits<std::int64_t>::min(), kHi = std::numeric_limits<std::int64_t>::max();
  return v >= kLo && v <= kHi ? static_cast<double>(static_cast<std::int64_t>(v)) : static_cast<double>(v);
}
// spec §3.3: the value in half steps of coded value d in state `state` (quantizer 0 for states 0 and 1: 2 d;
// quantizer 1 for 2 and 3: 2 d - sgn(d)).
inline std::int64_t dependent_value(unsigned state, std::int64_t d) {
  return 2 * d - static_cast<std::int64_t>(state >> 1) * ((d > 0) - (d < 0));
}
// spec §3.1: the coefficients of a segment, q[k] = pred[k] + d[k] for k < max(K, K_ref, K_ref2) (q = d without
// a reference). ref_q and ref2_q are the reference segments' q (empty without them). Fails if some |q[k]| >= 2^62.
Status segment_coefficients(const SegmentSymbols& s, std::span<const std::int64_t> ref_q,
                            std::span<const std::int64_t> ref2_q, std::vector<std::int64_t>& q);
inline Status segment_coefficients(const SegmentSymbols& s, std::span<const std::int64_t> ref_q, std::vector<std::int64_t>& q) {
  return segment_coefficients(s, ref_q, {}, q);
}

// spec §7: x = IDCT(q * step) + 2 * bound * correction; N = transform_length(n) values, out.size() >= N, with
// q the segment's coefficients (segment_coefficients). The one reconstruction routine: the encoder measures
// its error through it (via decode), the decoder uses it.
void reconstruct(const SegmentSymbols& s, std::span<const std::int64_t> q, double base_bound, std::size_t n,
                 std::span<double> out);

// Makes (and keeps) the FFTW plan of the length-n transform in one direction, so that a later forward_dct /
// inverse_dct of that length on any thread finds it made: planning costs 1-4 ms per length (warm_up_async).
void prepare_transform(std::size_t n, bool forward);
// Whether the wisdom embedded at build time holds the plan of even length n in that direction (for tests).
bool builtin_wisdom_has_plan(std::size_t n, bool forward);

// The codec's AVX2 loops (the encoder's quantization, cutoff sums and trellis; the decoder's half-step walk):
// whether this CPU has them, a switch back to their scalar forms (for tests: the two are to make the same codec
// bytes and values), and whether they run (the CPU has them and the switch is on). The switch is not for use
// while another thread encodes or decodes.
bool vector_loops_available();
void set_vector_loops(bool on);
bool vector_loops_on();

// spec §7: out[frame] += (2 * bound) * c for the segment's corrections (frames < n); reconstruct's last step,
// shared with the encoder's own reconstruction.
void add_corrections(const SegmentSymbols& s, double bound, std::size_t n, std::span<double> out);

// Orthonormal DCT-II and its inverse (spec §7.1), deterministic (FFTW_ESTIMATE plans, one thread).
void forward_dct(std::span<const double> x, std::span<double> coef);
// The encoder's fill (informative, spec §8): x's n samples, the valid ones pinned, become N >= n values whose
// free ones (gaps, frames n..N-1) minimise the energy of the second difference under the DCT-II's boundaries.
void fill_gaps(std::vector<double>& x, std::span<const std::uint8_t> valid, std::size_t N);
void inverse_dct(std::span<const double> coef, std::span<double> x);
// The same with coef[k] = 0 assumed for k >= n_nonzero (coef may be shorter than x then).
void inverse_dct(std::span<const double> coef, std::size_t n_nonzero, std::span<double> x);

// spec §7.1: the DCT length of a block of n frames: the smallest 2^a 3^b 5^c >= n (FFTW is fast there; a
// prime-length last block was measured to cost more than the whole rest of a decode).
// spec §7.1: whether n >= 1 is a transform length, 2^a 3^b 5^c.
inline bool is_transform_length(std::size_t n) {
  if (n == 0) return false;
  n >>= std::countr_zero(n);  // the factors 2 at once: a loop of divisions by 2 was 0.4 % of the bench's profile
  while (n % 3 == 0) n /= 3;  // divisions by constants: multiplications
  while (n % 5 == 0) n /= 5;
  return n == 1;
}
std::size_t transform_length(std::size_t n);

double segment_bound(double base_bound, unsigned bound_shift);  // spec §3
double segment_step(double bound, unsigned step_code);          // spec §3

}  // namespace mocarc::detail::dct
