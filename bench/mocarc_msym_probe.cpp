// mocarc_msym_probe: an experiment, not a codec of mocarc. Measures what a multi-symbol adaptive range coder
// would give mocarc-dct's segments instead of its binary coder (spec/CODEC-mocarc-dct.md §5; "v4" below is the
// bitstream mocarc writes: v6 from 2026-12-15's seventh session, whose symbols are v4's, v8 since 2026-12-19, whose
// coefficient decisions are a tree's, not v4's: the probe's multi-symbol coding keeps v4's contexts; the probe's
// segments get v6's header and, unlike v6, the length of one of their two streams):
// the same symbols (the real encoder's coefficients and corrections, parsed back from its segments), the same
// context choices where they apply, coded as 16-ary symbols with adaptive cumulative frequencies and raw bits in
// a separate bit stream. Prints per bound: bytes of v4 and of the probe's coding, and the time of the entropy
// decode of every segment (v4's read_segment, the probe's decoder; best of several passes, one thread).
// The probe's initial frequencies are counted on the same files first (as bench/train_init.sh trains v4's table
// on three of them): an upper bound of what a trained table would give.
//
// Usage: mocarc_msym_probe [--rate R] FILE...
#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "codec/mocarc_dct_format.hpp"
#include "codec/mocarc_dct_rc.hpp"
#include "mocarc/codec.hpp"
#include "mocarc/recording_io.hpp"

namespace {

using namespace mocarc;
using namespace mocarc::detail::dct;

constexpr unsigned kTotalBits = 15;
constexpr std::uint32_t kTotal = 1u << kTotalBits;
constexpr unsigned kAlpha = 16;  // symbols per model (binary models use 2)
constexpr std::uint32_t kMinFreq = 4;  // every symbol keeps at least this much of kTotal
unsigned g_rate = 5;

// Cumulative frequencies F[0..n] of n symbols, F[0] = 0, F[n] = kTotal - kMinFreq * n (kMinFreq * i is added on use).
struct Model {
  std::array<std::uint16_t, kAlpha + 1> f{};
  unsigned n = kAlpha;
  void init(unsigned symbols, const std::vector<double>* counts) {
    n = symbols;
    const std::uint32_t span = kTotal - kMinFreq * n;
    double total = 0;
    for (unsigned i = 0; i < n; ++i) total += counts ? (*counts)[i] + 0.5 : 1.0;
    double acc = 0;
    f[0] = 0;
    for (unsigned i = 0; i < n; ++i) {
      acc += counts ? (*counts)[i] + 0.5 : 1.0;
      f[i + 1] = static_cast<std::uint16_t>(std::lround(acc / total * span));
    }
    for (unsigned i = n; i <= kAlpha; ++i) f[i] = static_cast<std::uint16_t>(span);
  }
  std::uint32_t lo(unsigned s) const { return f[s] + kMinFreq * s; }
  // Every F[i], i in 1..n-1, moves towards 0 (i <= s) or towards the span (i > s) by 2^-rate of the distance,
  // on all 16 entries at once (entries n..16 of a smaller model stay at the span: their target), in 16-bit lanes.
  [[gnu::always_inline]] void update(unsigned s) {
    const std::uint16_t span = static_cast<std::uint16_t>(kTotal - kMinFreq * n);
#if defined(__SSE2__)
    const __m128i vs = _mm_set1_epi16(static_cast<short>(s));
    const __m128i vspan = _mm_set1_epi16(static_cast<short>(span));
    const __m128i rate = _mm_cvtsi32_si128(static_cast<int>(g_rate));
    const __m128i idx0 = _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7), idx1 = _mm_setr_epi16(8, 9, 10, 11, 12, 13, 14, 15);
    for (int h = 0; h < 2; ++h) {
      __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(f.data() + 8 * h));
      const __m128i up = _mm_and_si128(_mm_cmpgt_epi16(h ? idx1 : idx0, vs), _mm_srl_epi16(_mm_sub_epi16(vspan, v), rate));
      const __m128i dn = _mm_andnot_si128(_mm_cmpgt_epi16(h ? idx1 : idx0, vs), _mm_srl_epi16(v, rate));
      v = _mm_sub_epi16(_mm_add_epi16(v, up), dn);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(f.data() + 8 * h), v);
    }
    f[0] = 0;  // lane 0 (i = 0 <= s) stays 0: 0 - (0 >> rate)
#else
    for (unsigned i = 1; i < kAlpha; ++i)
      f[i] = static_cast<std::uint16_t>(i > s ? f[i] + ((span - f[i]) >> g_rate) : f[i] - (f[i] >> g_rate));
#endif
  }
};

// Version 4's low register and its bytes (spec/CODEC-mocarc-dct.md §9): LZMA's carry propagation through a cached
// byte and a count of pending 0xFF bytes; the first byte, always 0, is not written. The probe's coder writes
// through it (mocarc itself writes version 5 and no longer needs it).
class CarryLow {
 public:
  explicit CarryLow(std::vector<std::uint8_t>& out) : out_(out) {}
  [[gnu::always_inline]] void add(std::uint64_t v) { low_ += v; }
  // Moves low's top byte out (after range <<= 8). Inlined, so that a coder's state can stay in registers (an
  // out-of-line call takes its address); the rare carry runs are not.
  [[gnu::always_inline]] void shift() {
    if (static_cast<std::uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
      const std::uint8_t carry = static_cast<std::uint8_t>(low_ >> 32);
      if (pending_ff_ == 0 && !first_) {
        out_.push_back(static_cast<std::uint8_t>(cache_ + carry));
      } else {
        emit_run(out_, first_, static_cast<std::uint8_t>(cache_ + carry), static_cast<std::uint8_t>(0xFF + carry), pending_ff_);
        first_ = false;
        pending_ff_ = 0;
      }
      cache_ = static_cast<std::uint8_t>(low_ >> 24);
    } else {
      ++pending_ff_;
    }
    low_ = (low_ & 0x00FFFFFFu) << 8;
  }
  // Writes the final 4 bytes of low (spec §5.1): afterwards the decoder's code register is exactly 0.
  void finish() {
    for (int i = 0; i < 5; ++i) shift();
  }

 private:
  // The cached byte (none before the first: spec §5.1, LZMA's first byte is 0 and dropped), then the pending
  // 0xFFs. Static and by value: the coder's own state never has its address taken.
  [[gnu::noinline]] static void emit_run(std::vector<std::uint8_t>& out, bool first, std::uint8_t byte, std::uint8_t ff,
                                         std::uint64_t pending) {
    if (!first) out.push_back(byte);
    for (; pending > 0; --pending) out.push_back(ff);
  }
  std::vector<std::uint8_t>& out_;
  std::uint64_t low_ = 0;
  std::uint8_t cache_ = 0;
  std::uint64_t pending_ff_ = 0;
  bool first_ = true;
};

class Enc {
 public:
  explicit Enc(std::vector<std::uint8_t>& out) : low_(out) {}
  void put(Model& m, unsigned s) {
    const std::uint32_t r = range_ >> kTotalBits;
    const std::uint32_t a = r * m.lo(s);
    low_.add(a);
    range_ = s + 1 == m.n ? range_ - a : r * (m.lo(s + 1) - m.lo(s));
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      low_.shift();
    }
    m.update(s);
  }
  void finish() { low_.finish(); }

 private:
  CarryLow low_;  // v4's byte output with its carry (above)
  std::uint32_t range_ = 0xFFFFFFFFu;
};

class Dec {
 public:
  Dec(const std::uint8_t* p, std::size_t n) : p_(p), end_(p + n) {
    for (int i = 0; i < 4; ++i) code_ = (code_ << 8) | next();
  }
  [[gnu::always_inline]] unsigned get(Model& m) {
    const std::uint32_t r = range_ >> kTotalBits;
    // A scan: measured faster than code / r and a branch-free count of the entries (0.78x of v4's speed
    // instead of 1.07x at 0.5 mm on choreonet/14: the division costs more than the scan's mispredicted exit).
    unsigned s = 0;
    while (s + 1 < m.n && r * m.lo(s + 1) <= code_) ++s;
    const std::uint32_t a = r * m.lo(s);
    code_ -= a;
    range_ = s + 1 == m.n ? range_ - a : r * (m.lo(s + 1) - m.lo(s));
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      code_ = (code_ << 8) | next();
    }
    m.update(s);
    return s;
  }

 private:
  std::uint32_t next() { return p_ < end_ ? *p_++ : 0u; }
  const std::uint8_t* p_;
  const std::uint8_t* end_;
  std::uint32_t code_ = 0, range_ = 0xFFFFFFFFu;
};

class BitWriter {
 public:
  explicit BitWriter(std::vector<std::uint8_t>& out) : out_(out) {}
  void put(std::uint64_t v, unsigned nbits) {
    for (unsigned i = nbits; i-- > 0;) {
      acc_ = (acc_ << 1) | ((v >> i) & 1u);
      if (++n_ == 8) {
        out_.push_back(static_cast<std::uint8_t>(acc_));
        acc_ = 0;
        n_ = 0;
      }
    }
  }
  void finish() {
    if (n_) out_.push_back(static_cast<std::uint8_t>(acc_ << (8 - n_)));
  }

 private:
  std::vector<std::uint8_t>& out_;
  unsigned acc_ = 0, n_ = 0;
};

class BitReader {
 public:
  BitReader(const std::uint8_t* p, std::size_t n) : p_(p), end_(p + n) {}
  [[gnu::always_inline]] std::uint64_t get(unsigned nbits) {
    if (nbits == 0) return 0;
    while (have_ < nbits) {
      buf_ = (buf_ << 8) | (p_ < end_ ? *p_++ : 0u);
      have_ += 8;
    }
    have_ -= nbits;
    return (buf_ >> have_) & ((std::uint64_t{1} << nbits) - 1);
  }

 private:
  const std::uint8_t* p_;
  const std::uint8_t* end_;
  std::uint64_t buf_ = 0;
  unsigned have_ = 0;
};

// The models of a segment, flat: index ranges per kind.
enum Kind : unsigned { kCount, kDcZero, kDcLen, kCoef, kRestLen, kRestMsb, kNcorr, kGap, kGapRun, kCsign, kCmag, kKinds };
struct Layout {
  std::array<unsigned, kKinds> base{}, size{}, symbols{};
  unsigned total = 0;
  Layout() {
    const unsigned sizes[kKinds] = {1, 1, 1, kBands * kClasses, kRestRows, kRestRows * kMsbLengths, 1, 1, 1, 3, 1};
    const unsigned syms[kKinds] = {16, 2, 16, 16, 16, 2, 16, 16, 16, 2, 16};
    for (unsigned k = 0; k < kKinds; ++k) {
      base[k] = total;
      size[k] = sizes[k];
      symbols[k] = syms[k];
      total += sizes[k];
    }
  }
};
const Layout kLayout;

struct ProbeModels {
  std::vector<Model> m;
  Model& at(Kind k, unsigned i) { return m[kLayout.base[k] + i]; }
};

// Initial frequencies per model (counted in the first pass).
std::vector<std::vector<double>> g_counts;
bool g_counting = false;

void reset(ProbeModels& ms) {
  ms.m.resize(kLayout.total);
  for (unsigned k = 0; k < kKinds; ++k)
    for (unsigned i = 0; i < kLayout.size[k]; ++i) {
      const unsigned idx = kLayout.base[k] + i;
      ms.m[idx].init(kLayout.symbols[k], g_counts.empty() ? nullptr : &g_counts[idx]);
    }
}

unsigned bit_length(std::uint64_t v) { return static_cast<unsigned>(std::bit_width(v)); }
std::uint64_t mag(std::int64_t v) { return static_cast<std::uint64_t>(v < 0 ? -v : v); }

std::size_t g_syms = 0, g_raw = 0;
// A symbol sink: the encoder, or the first pass's counter.
struct Sink {
  Enc* enc = nullptr;
  BitWriter* raw = nullptr;
  ProbeModels* ms = nullptr;
  void sym(Kind k, unsigned i, unsigned s) {
    Model& m = ms->at(k, i);
    if (g_counting) {
      g_counts[kLayout.base[k] + i][s] += 1;
      return;
    }
    enc->put(m, s);
    ++g_syms;
  }
  void bits(std::uint64_t v, unsigned n) {
    if (!g_counting) { raw->put(v, n); g_raw += n; }
  }
  // v >= 1: its bit length L as symbol L - 1 (15 = L >= 16, then L - 16 as a second symbol of the same model),
  // then the L - 1 bits below the leading one raw.
  void len(Kind k, unsigned i, std::uint64_t v) {
    const unsigned L = bit_length(v);
    if (L - 1 < 15) {
      sym(k, i, L - 1);
    } else {
      sym(k, i, 15);
      sym(k, i, L - 16);
    }
    bits(v, L - 1);
  }
};

std::uint64_t ctx_sum(std::uint64_t a1, std::uint64_t a2, std::uint64_t a3, std::uint64_t a4) {
  return a1 + (a2 + a3 + a4 + 1) / 2;
}

void code_segment(const SegmentSymbols& s, Sink& o) {
  const std::size_t K = s.coefficients.size();
  o.len(kCount, 0, K + 1);
  if (K >= 1) {
    const std::int64_t q0 = s.coefficients[0];
    o.sym(kDcZero, 0, q0 != 0);
    if (q0 != 0) {
      o.bits(q0 < 0, 1);
      o.len(kDcLen, 0, mag(q0));
    }
  }
  std::uint64_t p1 = 0, p2 = 0, p3 = 0, p4 = 0;
  for (std::size_t k = 1; k < K; ++k) {
    const std::uint64_t sum = ctx_sum(p1, p2, p3, p4);
    const unsigned ctx = coefficient_band(k) * kClasses + magnitude_class(sum);
    const std::uint64_t a = mag(s.coefficients[k]);
    o.sym(kCoef, ctx, static_cast<unsigned>(std::min<std::uint64_t>(a, 15)));
    if (a >= 15) {
      // a - 14 >= 1: length by the row of the context sum, the bit below the leading one adaptive
      const std::uint64_t v = a - 14;
      const unsigned L = bit_length(v), row = rest_row(sum);
      if (L - 1 < 15) {
        o.sym(kRestLen, row, L - 1);
      } else {
        o.sym(kRestLen, row, 15);
        o.sym(kRestLen, row, L - 16);
      }
      if (L >= 2) {
        o.sym(kRestMsb, row * kMsbLengths + std::min(L, kMsbLengths - 1), static_cast<unsigned>((v >> (L - 2)) & 1));
        o.bits(v, L - 2);
      }
    }
    if (a != 0) o.bits(s.coefficients[k] < 0, 1);
    p4 = p3;
    p3 = p2;
    p2 = p1;
    p1 = std::min<std::uint64_t>(a, 1u << 20);
  }
  o.len(kNcorr, 0, s.corrections.size() + 1);
  std::uint64_t next = 0;
  bool run = false;
  for (std::size_t i = 0; i < s.corrections.size(); ++i) {
    const auto [frame, v] = s.corrections[i];
    const std::uint64_t g = frame - next;
    o.len(run ? kGapRun : kGap, 0, g + 1);
    if (i == 0) {
      o.bits(v < 0, 1);
    } else {
      const auto [pf, pv] = s.corrections[i - 1];
      const std::uint64_t d = frame - pf;
      o.sym(kCsign, d >= 3 ? 2u : static_cast<unsigned>(d - 1), (v < 0) != (pv < 0));
    }
    o.len(kCmag, 0, mag(v));
    run = i > 0 && g == 0;
    next = std::uint64_t{frame} + 1;
  }
}

// Decoder of code_segment's output.
struct Src {
  Dec* dec;
  BitReader* raw;
  ProbeModels* ms;
  [[gnu::always_inline]] unsigned sym(Kind k, unsigned i) { return dec->get(ms->at(k, i)); }
  [[gnu::always_inline]] std::uint64_t len(Kind k, unsigned i) {
    unsigned L = sym(k, i) + 1;
    if (L == 16) L = sym(k, i) + 16;
    return (std::uint64_t{1} << (L - 1)) | raw->get(L - 1);
  }
};

void decode_segment(Src& in, SegmentSymbols& s) {
  const std::size_t K = static_cast<std::size_t>(in.len(kCount, 0) - 1);
  s.coefficients.resize(K);
  if (K >= 1) {
    std::int64_t q0 = 0;
    if (in.sym(kDcZero, 0)) {
      const bool neg = in.raw->get(1) != 0;
      const std::int64_t m = static_cast<std::int64_t>(in.len(kDcLen, 0));
      q0 = neg ? -m : m;
    }
    s.coefficients[0] = q0;
  }
  std::uint64_t p1 = 0, p2 = 0, p3 = 0, p4 = 0;
  for (std::size_t k = 1; k < K; ++k) {
    const std::uint64_t sum = ctx_sum(p1, p2, p3, p4);
    const unsigned ctx = coefficient_band(k) * kClasses + magnitude_class(sum);
    std::uint64_t a = in.sym(kCoef, ctx);
    if (a == 15) {
      const unsigned row = rest_row(sum);
      unsigned L = in.sym(kRestLen, row) + 1;
      if (L == 16) L = in.sym(kRestLen, row) + 16;
      std::uint64_t v = 1;
      if (L >= 2) {
        const std::uint64_t top = in.sym(kRestMsb, row * kMsbLengths + std::min(L, kMsbLengths - 1));
        v = (std::uint64_t{1} << (L - 1)) | (top << (L - 2)) | in.raw->get(L - 2);
      }
      a = v + 14;
    }
    std::int64_t q = static_cast<std::int64_t>(a);
    if (a != 0 && in.raw->get(1)) q = -q;
    s.coefficients[k] = q;
    p4 = p3;
    p3 = p2;
    p2 = p1;
    p1 = std::min<std::uint64_t>(a, 1u << 20);
  }
  const std::size_t M = static_cast<std::size_t>(in.len(kNcorr, 0) - 1);
  s.corrections.resize(M);
  std::uint64_t next = 0;
  bool run = false, prev_neg = false;
  for (std::size_t i = 0; i < M; ++i) {
    const std::uint64_t g = in.len(run ? kGapRun : kGap, 0) - 1;
    const std::uint64_t frame = next + g;
    bool neg;
    if (i == 0) {
      neg = in.raw->get(1) != 0;
    } else {
      const std::uint64_t d = frame - s.corrections[i - 1].first;
      neg = (in.sym(kCsign, d >= 3 ? 2u : static_cast<unsigned>(d - 1)) != 0) != prev_neg;
    }
    prev_neg = neg;
    const std::int64_t m = static_cast<std::int64_t>(in.len(kCmag, 0));
    s.corrections[i] = {static_cast<std::uint32_t>(frame), neg ? -m : m};
    run = i > 0 && g == 0;
    next = frame + 1;
  }
}

// spec §3 (v6): the header byte, the step fields unless they are the default, the reference channel (LEB128) and a
// weight byte for a weight without a code.
std::size_t header_bytes(const SegmentSymbols& s) {
  std::size_t h = 1 + (s.bound_shift != 0 || s.step_code != kDefaultStepCode ? 2 : 0);
  if (s.reference == kNoReference) return h;
  for (std::uint64_t u = s.reference;; u >>= 7) {
    ++h;
    if (u < 0x80) break;
  }
  const bool coded = std::find(std::begin(kCodedWeights) + 1, std::end(kCodedWeights), s.weight) != std::end(kCodedWeights);
  return h + (coded ? 0 : 1);
}

struct Seg {
  std::vector<std::uint8_t> v4;
  std::size_t n = 0;
  SegmentSymbols sym;
  bool predicted = false;             // version 7: its correction models start from init (spec §5.2)
  CorrectionModels init{};
  std::vector<std::uint8_t> rc, raw;  // the probe's two streams
};

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> files;
  for (int a = 1; a < argc; ++a) {
    if (std::strcmp(argv[a], "--rate") == 0 && a + 1 < argc) {
      g_rate = static_cast<unsigned>(std::atoi(argv[++a]));
    } else {
      files.push_back(argv[a]);
    }
  }
  const Scheme* dct = find_scheme("mocarc-dct");
  if (!dct || files.empty()) {
    std::fprintf(stderr, "usage: mocarc_msym_probe [--rate R] FILE...\n");
    return 2;
  }
  std::printf("| bound mm | v4 decisions/coord | probe symbols/coord | raw bits/coord | v4 bytes | probe bytes | change | v4 decode ns/coord | "
              "probe decode ns/coord | speed-up |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (double bound_mm : {0.1, 0.5, 1.0}) {
    std::vector<Seg> segs;
    std::size_t coords = 0;
    for (const auto& f : files) {
      auto rec = read_recording(f);
      if (!rec) {
        std::fprintf(stderr, "%s: %s\n", f.c_str(), rec.error().message.c_str());
        return 1;
      }
      const ChannelSet cs = channels_from_recording(*rec);
      const double mm = millimetres_per_unit(rec->units);
      EncodeOptions o;
      o.target = {TargetKind::max_abs_error, bound_mm / mm};
      auto enc = dct->encode(cs, o);
      if (!enc) return 1;
      const EncodedLayout& L = enc->layout;
      coords += cs.n_frames * cs.n_channels;
      for (std::size_t b = 0; b < L.n_blocks; ++b) {
        const std::size_t n = std::min(L.block_frames, L.n_frames - b * L.block_frames);
        std::vector<SegmentSymbols> sym;
        std::vector<std::vector<std::int64_t>> q;
        std::vector<char> gap;
        std::vector<CorrectionModels> models;
        if (!read_block_segments([&](std::size_t c) { return std::span<const std::uint8_t>(enc->segments[c * L.n_blocks + b]); },
                                 L.n_channels, n, kFormatVersion, sym, q, gap, &models))
          return 1;
        for (std::size_t c = 0; c < L.n_channels; ++c) {
          if (gap[c]) continue;
          Seg g;
          g.v4 = enc->segments[c * L.n_blocks + b];
          g.n = n;
          g.sym = std::move(sym[c]);
          g.predicted = g.sym.reference != kNoReference;
          if (g.predicted) g.init = models[g.sym.reference];
          segs.push_back(std::move(g));
        }
      }
    }
    // Pass 1: counts for the initial frequencies; pass 2: code.
    g_counts.assign(kLayout.total, std::vector<double>(kAlpha, 0.0));
    g_counting = true;
    for (auto& g : segs) {
      ProbeModels ms;
      reset(ms);
      Sink o{nullptr, nullptr, &ms};
      code_segment(g.sym, o);
    }
    g_counting = false;
    std::size_t v4_bytes = 0, probe_bytes = 0;
    for (auto& g : segs) {
      ProbeModels ms;
      reset(ms);
      Enc e(g.rc);
      BitWriter w(g.raw);
      Sink o{&e, &w, &ms};
      code_segment(g.sym, o);
      e.finish();
      w.finish();
      v4_bytes += g.v4.size();
      // the same header, the two streams, and the length of the raw stream (LEB128)
      std::size_t lenb = 1;
      for (std::size_t r = g.raw.size(); r >= 0x80; r >>= 7) ++lenb;
      probe_bytes += header_bytes(g.sym) + g.rc.size() + g.raw.size() + lenb;
    }
    // The bitstream's adaptive binary decisions (count_model_bits: version 8's), for comparison with the probe's symbols.
    std::vector<std::array<std::uint64_t, 2>> decisions(sizeof(ModelsV8) / sizeof(std::uint16_t), {0, 0});
    for (auto& g : segs) count_model_bits(g.sym, g.n, decisions);
    std::uint64_t n_decisions = 0;
    for (const auto& [a, b] : decisions) n_decisions += a + b;
    // Check and time the decoders.
    ProbeModels init;
    reset(init);
    SegmentSymbols t;
    for (auto& g : segs) {
      ProbeModels ms = init;
      Dec d(g.rc.data(), g.rc.size());
      BitReader r(g.raw.data(), g.raw.size());
      Src in{&d, &r, &ms};
      decode_segment(in, t);
      if (t.coefficients != g.sym.coefficients || t.corrections != g.sym.corrections) {
        std::fprintf(stderr, "probe decode mismatch\n");
        return 1;
      }
    }
    double best_v4 = 1e9, best_probe = 1e9;
    for (int rep = 0; rep < 5; ++rep) {
      double t0 = now_s();
      bool all_gap = false;
      for (auto& g : segs)
        if (!read_segment(g.v4, g.n, t, all_gap, kFormatVersion, g.predicted ? &g.init : nullptr)) return 1;
      best_v4 = std::min(best_v4, now_s() - t0);
      t0 = now_s();
      ProbeModels ms;
      for (auto& g : segs) {
        ms = init;
        Dec d(g.rc.data(), g.rc.size());
        BitReader r(g.raw.data(), g.raw.size());
        Src in{&d, &r, &ms};
        decode_segment(in, t);
      }
      best_probe = std::min(best_probe, now_s() - t0);
    }
    std::printf("| %.1f | %.3f | %.3f | %.3f | %zu | %zu | %+.2f %% | %.2f | %.2f | %.2fx |\n", bound_mm,
                static_cast<double>(n_decisions) / static_cast<double>(coords), static_cast<double>(g_syms) / static_cast<double>(coords), static_cast<double>(g_raw) / static_cast<double>(coords),
                v4_bytes, probe_bytes,
                100.0 * (static_cast<double>(probe_bytes) / static_cast<double>(v4_bytes) - 1.0),
                1e9 * best_v4 / static_cast<double>(coords), 1e9 * best_probe / static_cast<double>(coords),
                best_v4 / best_probe);
    g_syms = g_raw = 0;
  }
  return 0;
}
