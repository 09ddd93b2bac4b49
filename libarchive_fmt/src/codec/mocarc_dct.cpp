// mocarc-dct: the default scheme (spec/CODEC-mocarc-dct.md). Per channel and block of frames: orthonormal
// DCT-II, uniform quantisation with a small deadzone, then a sparse correction layer with step 2*bound that
// guarantees |decoded - x| <= bound on every valid sample, all entropy-coded with an adaptive binary range coder.
// Within a block, a channel's coefficients may be predicted from one or two other channels of the same axis
// (spec §3.1, paths of at most 8 references): markers on one body share their motion, 0.5 mm 2.013 -> 1.857
// bits/coord on the dance files with one reference (v3), 1.768 -> 1.745 with the second and the correction models
// from the first (v7; bench/README.md). Decoding a marker subset reads its segments and their references only.
#include <algorithm>
#include <array>
#include <atomic>
#include <numeric>
#include <bit>
#include <cmath>
#include <cstring>
#include <immintrin.h>
#include <limits>
#include <future>
#include <thread>

#include "codec/mocarc_dct_format.hpp"
#include "codec/mocarc_dct_rc.hpp"
#include "codec/clones.hpp"
#include "codec/parallel.hpp"
#include "codec/schemes.hpp"
#include "mocarc/sha256.hpp"

namespace mocarc::detail {

namespace {

using namespace dct;

// Encoder choices (not part of the format: any values decode).
// step = 2^(5/4) * bound = 2.38 * bound. Dance files (mocarc_bench, nine files), bits/coord at 0.1 / 0.5 / 1.0 mm
// with the correction costs below: step code 144 (2 x bound, the best of 1.5/2/2.5/3 x) 3.962 / 1.857 / 1.284;
// at 0.5 / 1.0 mm 146 1.851 / 1.277, 147 1.851 / 1.275, 148 1.850 / 1.275, 150 1.853 / 1.279, 152 1.862 / 1.287
// (before the correction costs were refitted for it, next).
constexpr unsigned kStepCodeDefault = kDefaultStepCode;  // spec §3 (v6): the step a header byte implies
constexpr double kDeadzone = 0.15;
// The same for prediction residuals (spec §3.1): dance files 0.5 / 1.0 mm, 0.15 1.870 / 1.293, 0.10 1.860 / 1.286,
// 0.05 1.857 / 1.284, 0 1.861 / 1.288 (a deadzone pulls q towards the prediction, which is biased).
constexpr double kResidualDeadzone = 0.05;                         // rounding offset towards zero for k >= 1 (0.1-0.2 best)

// Cost model of the cutoff choice (choose_cutoff): estimated bits of a quantized coefficient k >= 1 and of one
// correction. Rough fits to the range coder on the dance files; only the choice of the cutoff depends on them.
constexpr double kBitsZero = 0.5, kBitsOne = 4.5, kBitsLarger = 6.0;
// Refitted for step code 148 by a grid over the dance files at 0.5 / 1.0 mm (bits/coord): (2.5, 1.0) 1.850 / 1.275,
// (2.5, 0.5) 1.839 / 1.271, (3.0, 0.4) 1.837 / 1.271, (2.75, 0.3) 1.836 / 1.271, (2.75, 0.0) 1.835 / 1.277,
// (3.75, 0.2) 1.845 / 1.273, (2.0, 0.75) 1.859 / 1.276. kBits* and the deadzones were at their best already.
constexpr double kCorrBitsFixed = 2.75, kCorrBitsPerLog = 0.4;

// Estimated bits of a quantized coefficient k >= 1 of magnitude a (the cost model of choose_cutoff).
double coefficient_bits_formula(std::uint64_t a) {
  return a == 0 ? kBitsZero : a == 1 ? kBitsOne : kBitsLarger + 2.0 * std::log2(static_cast<double>(a));
}
// The same through a table for small a (the same doubles: log2 dominated the encoder's profile).
constexpr std::size_t kBitsTableSize = 4096;  // the DC and low coefficients of a 2048-frame block often pass 256
const std::array<double, kBitsTableSize>& coefficient_bits_table() {
  static const auto table = [] {
    std::array<double, kBitsTableSize> t{};
    for (std::size_t i = 0; i < t.size(); ++i) t[i] = coefficient_bits_formula(i);
    return t;
  }();
  return table;
}
// Above the table, 2 log2(a) = 2 log2(a >> s) + 2 s for the shift s that brings a into [2048, 4096): within
// 2 log2(1 + 1/2048) = 0.0014 bits of the formula, without a call of log2 (at 0.1 mm, where magnitudes pass 4096
// often, log2 and llround were 2.9 % of the bench's profile).
inline unsigned table_shift(std::uint64_t a) {  // a >= kBitsTableSize
  return static_cast<unsigned>(std::bit_width(a)) - static_cast<unsigned>(std::bit_width(kBitsTableSize - 1));
}
inline double coefficient_bits(std::uint64_t a, const std::array<double, kBitsTableSize>& table) {
  if (a < kBitsTableSize) return table[a];
  const unsigned sh = table_shift(a);
  return table[a >> sh] + 2.0 * sh;
}

// The same in fixed point (1/1024 bit), for ranking reference candidates: integer sums have no dependent
// floating-point adds (one per coefficient and candidate: 41 x 41 candidates per axis and block).
constexpr double kFixedBitsScale = 1024.0;
const std::array<std::uint32_t, kBitsTableSize>& coefficient_bits_fixed_table() {
  static const auto table = [] {
    std::array<std::uint32_t, kBitsTableSize> t{};
    for (std::size_t i = 0; i < t.size(); ++i)
      t[i] = static_cast<std::uint32_t>(std::lround(coefficient_bits_formula(i) * kFixedBitsScale));
    return t;
  }();
  return table;
}
inline std::uint64_t coefficient_bits_fixed(std::uint64_t a, const std::array<std::uint32_t, kBitsTableSize>& table) {
  if (a < kBitsTableSize) return table[a];
  const unsigned sh = table_shift(a);  // as coefficient_bits
  return table[a >> sh] + std::uint64_t{2 * static_cast<std::uint64_t>(kFixedBitsScale)} * sh;
}

// Estimated correction bits per frame of a block whose error is Gaussian with variance var: P(|e| > bound) =
// erfc(z), z = bound / sqrt(2 var), times the bits of one correction (its position, sign and magnitude:
// kCorrBits* plus the magnitude's length, 2 log2(sigma / (2 bound)) = -2 log2(2 sqrt(2) z) when positive).
// A function of z alone.
double correction_bits_exact(double z) {
  const double p = std::max(std::erfc(z), 1e-9);
  return p * (kCorrBitsFixed + kCorrBitsPerLog * -std::log2(p) + 2.0 * std::max(0.0, -std::log2(2.0 * std::sqrt(2.0) * z)));
}
// The same as a function of the variance relative to the bound, r = var / bound^2 (z = 1 / sqrt(2 r)), through a
// table on r's octaves, 64 steps each, indexed by the bits of the double and linearly interpolated: erfc and two
// log2 per tried cutoff were a fifth of the encoder's instructions (callgrind, choreonet/14 at 0.5 mm), and a table
// in z still needed a square root and a division per cutoff on the search's path. The interpolation is within
// 5e-5 bits per frame of correction_bits_exact everywhere (a Python check on a 0.07 % grid of r; the earlier
// table in z was within 0.005). Below r = 2^-6 (z > 5.6) erfc(z) < 1e-9 and the value is constant; above 2^32
// it is computed. (The table went to 2^11 until 2026-12-22: at 0.1 mm the early cutoffs' r passes it often, and
// erfc and log2 were 1.1 % of the bench's profile; encode at 0.1 mm 80.0 -> 82.6 MB/s, the same bytes.)
// Against the table in z, timed in one process with a switch between the two (nine dance files, best of eight):
// encode 78.9 -> 82.3, 80.8 -> 86.2, 82.3 -> 86.3, 77.7 -> 82.8 MB/s at 0.5 mm, 128.3 -> 134.2, 130.2 -> 135.2,
// 129.9 -> 133.3 at 1.0 mm, 53.7 -> 54.4 at 0.1 mm; codec bytes 1239318 / 575209 / 394503 -> 1239318 / 575218 / 394503.
constexpr int kROctaveLo = -6, kROctaveHi = 32;
constexpr std::size_t kRSteps = 64;   // per octave: the top 6 bits of the mantissa
constexpr unsigned kRFracBits = 46;   // the mantissa's bits below them
constexpr double kZMax = 4.5;         // erfc(z) < 1e-9 beyond
constexpr double kRLo = 1.0 / static_cast<double>(std::uint64_t{1} << -kROctaveLo);       // 2^kROctaveLo
constexpr double kRHi = static_cast<double>(std::uint64_t{1} << kROctaveHi);               // 2^kROctaveHi
constexpr double kRFracScale = 1.0 / static_cast<double>(std::uint64_t{1} << kRFracBits);  // 2^-kRFracBits
double correction_bits_per_frame(double r) {
  static const std::vector<double> table = [] {
    std::vector<double> t(static_cast<std::size_t>(kROctaveHi - kROctaveLo) * kRSteps + 1);
    for (std::size_t i = 0; i < t.size(); ++i) {
      const double at = std::ldexp(1.0 + static_cast<double>(i % kRSteps) / kRSteps, kROctaveLo + static_cast<int>(i / kRSteps));
      t[i] = correction_bits_exact(1.0 / std::sqrt(2.0 * at));
    }
    return t;
  }();
  static const double beyond = correction_bits_exact(kZMax + 1.0);
  if (!(r >= kRLo)) return beyond;  // also r = 0 and NaN
  if (r >= kRHi) return correction_bits_exact(1.0 / std::sqrt(2.0 * r));
  std::uint64_t u;
  std::memcpy(&u, &r, sizeof u);  // r = 2^e (1 + m / 2^52), e in [kROctaveLo, kROctaveHi)
  const int e = static_cast<int>(u >> 52) - 1023;
  const std::size_t i = static_cast<std::size_t>(e - kROctaveLo) * kRSteps + ((u >> kRFracBits) & (kRSteps - 1));
  const double f = static_cast<double>(u & ((std::uint64_t{1} << kRFracBits) - 1)) * kRFracScale;
  return table[i] + f * (table[i + 1] - table[i]);
}

struct Cutoff {
  std::size_t k = 0;  // coefficients at or above k are coded as zero
  double bits = 0;    // the estimated size of the block with that cutoff
};

// Chooses the cutoff Kmax (coefficients >= Kmax are coded as zero) that minimises the estimated size of a
// block: coefficient bits below the cutoff + bits of the corrections the dropped and quantized parts cause.
// The L-infinity bound only needs the decoded curve inside the +-bound tube: isolated small high-frequency
// coefficients spread over all n frames move no sample far, yet cost several bits each, so cutting them and
// correcting the few samples that leave the tube is cheaper. The error is modelled as Gaussian with the
// variance of the dropped energy plus the quantization error (orthonormal DCT: energies add), so
// P(|e| > bound) = erfc(bound / sqrt(2 var)). Measured over the dance files (0.5 mm): 2.12 -> 2.04 bits per
// coordinate; an exhaustive search over 7 cutoffs with the real coder reached 2.02 at 7x the encode time.
// The values a cutoff is chosen over: the first head.size() from `head` (a prediction residual, spec §3.1), the
// others from `rest` (the channel's own spectrum and its quantization); energy(k) is the energy of the values
// at and above k (all N, also beyond the cutoffs tried).
struct Spectrum {
  std::span<const double> head_coef, rest_coef;
  std::span<const std::int64_t> head_q, rest_q;
  std::span<const double> head_tail, rest_tail;  // suffix energies: head_tail[k] for k < head size, else rest_tail[k]
  std::size_t head_size() const { return head_coef.size(); }
  double energy(std::size_t k) const { return k < head_tail.size() ? head_tail[k] : rest_tail[k]; }
  std::int64_t q(std::size_t k) const { return k < head_q.size() ? head_q[k] : rest_q[k]; }
};

// Whether the AVX2 loops below run: the CPU has AVX2 (asked once) and the tests' switch is on (set_vector_loops);
// otherwise their scalar forms do.
std::atomic<bool> g_vector_loops{true};
bool cpu_has_avx2() {
  static const bool avx2 = __builtin_cpu_supports("avx2");
  return avx2;
}
bool have_avx2() { return cpu_has_avx2() && g_vector_loops.load(std::memory_order_relaxed); }

// add_block_sums' loop for AVX2, four values at a time while their magnitudes are in the table (gathered), each
// magnitude as a double through its bits OR 2^52's less 2^52 (AVX2 has no int64 conversion): returns where it
// stopped. Four partial sums, added pairwise at the end: the sums differ from the scalar loop's in their last bits
// (the nine dance files: the same codec bytes). Callgrind, the bench's encode of choreonet/14 at 0.5 mm: 329.3 ->
// 314.8 M instructions.
[[gnu::target("avx2")]] std::size_t add_block_sums_avx2(const double* coef, const std::int64_t* q, std::size_t a,
                                                        std::size_t b, double step, const double* table, double& bits,
                                                        double& e2) {
  const __m256d st = _mm256_set1_pd(step), abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffff));
  const __m256i two52 = _mm256_set1_epi64x(0x4330000000000000), zero = _mm256_setzero_si256(),
                last = _mm256_set1_epi64x(static_cast<std::int64_t>(kBitsTableSize) - 1);
  const __m256d two52d = _mm256_castsi256_pd(two52);
  __m256d vb = _mm256_setzero_pd(), ve = _mm256_setzero_pd();
  std::size_t k = a;
  for (; k + 4 <= b; k += 4) {
    const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(q + k));
    const __m256i neg = _mm256_cmpgt_epi64(zero, v);
    const __m256i m = _mm256_sub_epi64(_mm256_xor_si256(v, neg), neg);
    const __m256i over = _mm256_cmpgt_epi64(m, last);
    if (!_mm256_testz_si256(over, over)) break;
    const __m256d md = _mm256_sub_pd(_mm256_castsi256_pd(_mm256_or_si256(m, two52)), two52d);
    const __m256d e = _mm256_sub_pd(_mm256_and_pd(_mm256_loadu_pd(coef + k), abs_mask), _mm256_mul_pd(md, st));
    vb = _mm256_add_pd(vb, _mm256_i64gather_pd(table, m, 8));
    ve = _mm256_add_pd(ve, _mm256_mul_pd(e, e));
  }
  alignas(32) double tb[4], te[4];
  _mm256_store_pd(tb, vb);
  _mm256_store_pd(te, ve);
  bits += (tb[0] + tb[1]) + (tb[2] + tb[3]);
  e2 += (te[0] + te[1]) + (te[2] + te[3]);
  return k;
}
// Bits and quantization error of values [a, b) of one source.
inline void add_block_sums(std::span<const double> coef, std::span<const std::int64_t> q, std::size_t a, std::size_t b,
                           double step, const std::array<double, kBitsTableSize>& table, double& bits, double& e2) {
  if (b - a >= 4 && have_avx2()) a = add_block_sums_avx2(coef.data(), q.data(), a, b, step, table.data(), bits, e2);
  for (std::size_t k = a; k < b; ++k) {
    const std::uint64_t m = static_cast<std::uint64_t>(q[k] < 0 ? -q[k] : q[k]);  // |q| < 2^62
    const double e = std::fabs(coef[k]) - static_cast<double>(m) * step;
    bits += coefficient_bits(m, table);
    e2 += e * e;
  }
}

// The cutoffs tried are 0, 4, ..., 64, then every 16th, and L (<= N). The coefficient bits and quantization
// error below a cutoff are summed per stretch between two of them (short independent sums), only as far as a
// cutoff can still win: the bits never decrease and the corrections cost >= 0, so the search stops at the
// first cutoff whose bits alone reach the best estimate (the values above it are never visited).
// With a limit, the search also stops where the bits reach it: the result is the same whenever its estimate is
// below the limit (the true best lies before any cutoff whose bits alone reach the limit), else {L, limit}.
MOCARC_CLONES Cutoff choose_cutoff(const Spectrum& sp, std::size_t L, double step, double bound, std::size_t n, std::size_t N,
                     double limit = std::numeric_limits<double>::infinity()) {
  const auto& table = coefficient_bits_table();
  Cutoff best{L, limit};
  const double nn = static_cast<double>(n), inv_n_bound2 = 1.0 / (static_cast<double>(N) * bound * bound);
  const std::size_t H = std::min(sp.head_size(), L);
  double bits = 0, qerr = 0;  // below K
  for (std::size_t K = 0;;) {
    if (bits >= best.bits) break;
    const double cost = bits + nn * correction_bits_per_frame((qerr + sp.energy(K)) * inv_n_bound2);
    if (cost < best.bits) best = {K, cost};
    if (K == L) break;
    const std::size_t next = std::min(K + (K < 64 ? 4 : 16), L);
    double b = 0, e2 = 0;
    if (K < H) add_block_sums(sp.head_coef, sp.head_q, K, std::min(next, H), step, table, b, e2);
    if (next > H) add_block_sums(sp.rest_coef, sp.rest_q, std::max(K, H), next, step, table, b, e2);
    bits += b;
    qerr += e2;
    K = next;
  }
  return best;
}

std::uint64_t magnitude(std::int64_t v) { return static_cast<std::uint64_t>(v < 0 ? -v : v); }

// Quantizes X / step: k = 0 rounds, k >= 1 has the deadzone (spec §8).
std::int64_t quantize(double v, bool dc, double deadzone = kDeadzone) {
  const double t = std::fabs(v) + (dc ? 0.5 : 0.5 - deadzone);
  const std::int64_t m = static_cast<std::int64_t>(std::floor(std::min(t, 0x1p60)));  // 2u < 2^62 (spec §3.3)
  return v < 0 ? -m : m;
}

// quantize(v[k] * inv_step, k == 0, deadzone) for k < N into q (draft_segment, residual_of). The values k >= 1
// go four at a time through a loop for AVX2 where the CPU has it: floor(t) for 0 <= t < 2^52 is the bits of
// floor(t) + 2^52 less those of 2^52 (AVX2 has no int64 conversion); the last few through quantize(). Past 2^52
// (absurd steps only) quantize() does them all again: the same integers either way. Callgrind, the bench's encode
// of choreonet/14 at 0.5 mm: 349.0 -> 329.3 M instructions.
[[gnu::target("avx2")]] bool quantize_tail_avx2(const double* v, double inv_step, double deadzone, std::int64_t* q,
                                                std::size_t n) {
  constexpr double kTwo52 = 4503599627370496.0;
  const __m256d s = _mm256_set1_pd(inv_step), off = _mm256_set1_pd(0.5 - deadzone), two52 = _mm256_set1_pd(kTwo52),
                zero = _mm256_setzero_pd(), abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffff));
  const __m256i two52_bits = _mm256_castpd_si256(two52);
  __m256d big = zero;
  std::size_t k = 0;
  for (; k + 4 <= n; k += 4) {
    const __m256d x = _mm256_mul_pd(_mm256_loadu_pd(v + k), s);
    const __m256d t = _mm256_floor_pd(_mm256_add_pd(_mm256_and_pd(x, abs_mask), off));
    big = _mm256_or_pd(big, _mm256_cmp_pd(t, two52, _CMP_NLT_UQ));
    const __m256i m = _mm256_sub_epi64(_mm256_castpd_si256(_mm256_add_pd(_mm256_min_pd(t, two52), two52)), two52_bits);
    const __m256i neg = _mm256_castpd_si256(_mm256_cmp_pd(x, zero, _CMP_LT_OQ));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(q + k), _mm256_sub_epi64(_mm256_xor_si256(m, neg), neg));
  }
  for (; k < n; ++k) q[k] = quantize(v[k] * inv_step, false, deadzone);
  return _mm256_movemask_pd(big) == 0;
}
MOCARC_CLONES void quantize_all(std::span<const double> v, double inv_step, std::span<std::int64_t> q, double deadzone = kDeadzone) {
  const std::size_t N = v.size();
  if (N == 0) return;
  q[0] = quantize(v[0] * inv_step, true);
  if (have_avx2() && quantize_tail_avx2(v.data() + 1, inv_step, deadzone, q.data() + 1, N - 1)) return;
  for (std::size_t k = 1; k < N; ++k) q[k] = quantize(v[k] * inv_step, false, deadzone);
}

// Dependent quantization (spec §3.3, version 9): the coded values d[k] of target values t[k] (the coefficients,
// or the residual after the prediction) chosen by a Viterbi search over the four states, minimising
//   sum_k (t[k] - u[k] h)^2 + lambda step^2 bits(d[k])        (h = step / 2, u the values in half steps)
// where bits(d) is the cost of the tree symbol (spec §6.2) under version 8's initial probabilities in the context
// that the survivor path's previous values give (§6.1), plus its sign and raw bits. In each state the candidates
// are 0 and the two values of its quantizer nearest |t|; one of those is even and one odd, so per state the best
// even and the best odd value, then each next state takes the better of its two predecessors (next 0 <- 0 even,
// 1 odd; 2 <- 0 odd, 1 even; 1 <- 2 even, 3 odd; 3 <- 2 odd, 3 even), without data-dependent branches.
// t holds the first M values of a transform of length N; the values k >= M are 0 (the cutoff lies below).
// d[0] is quantized alone (rounded).
// ecoef gets values whose error against |d| * step is the error against u h (for choose_cutoff's sums).
// Dance files (nine, mocarc_bench), bits/coord at 0.5 mm: lambda 0.08 / 0.10 / 0.12 / 0.14 / 0.17 gave 1.696 /
// 1.696 / 1.697 / 1.699 / 1.701 (1.0 mm: 1.154 / 1.153 / 1.153 / 1.154 / 1.156); in the probe before it, step codes
// 149 / 151 / 153 / 155 gave 1.700 / 1.695 / 1.697 / 1.706 (bench/README.md, nineteenth session).
constexpr double kTrellisLambda = 0.10;
// spec §3.5: a DCT segment above this many bits per valid sample is also coded in the time domain. The nine dance
// files' codec bytes at 0.1 / 0.5 / 1.0 mm with 6, 4.5, 3 and 2: 1205420 / 550800 / 374727, 1177494 / 550719 /
// 374724, 1161144 / 549256 / 374601, 1161111 / 544617 / 373790; 2 cost 5 % of the encode and 3 % of the decode at
// 0.5 mm, 3 nothing there (bench/README.md, twenty-first session).
constexpr double kTimeDomainTryBits = 3.0;
// draft_segment: a draft above this many bits per valid sample, whose time-domain coding is estimated smaller, is no
// reference's candidate. All 30 recordings of ../shared/data at 0.1 / 0.5 / 1.0 mm (mocarc_bench --all), without
// the rule 3.391 / 1.657 / 1.146 bits/coord, with 8 3.305 / 1.644 / 1.139, with 5 3.227 / 1.638 / 1.138 but some
// recordings worse than without (opensim/subject02_running.trc 1.606 -> 1.722 at 0.5 mm), none with 8 at 0.5 and
// 1.0 mm (bench/README.md, twenty-first session).
constexpr double kUnreferencedBits = 8.0;
// encode_block, time-first segments (spec §3.5): a draft above kTimeFirstBits per valid sample gets its time-domain
// bits (time_cost: the Rice-coded body's, exact, or the range-coded body's estimate). One whose bits are below
// kTimeFirst of its DCT estimate (direct.bits less its reference's gain) skips the DCT's search and write, unless
// a segment that stays in the DCT names it. It is then kept in the time domain if its bits are below the DCT
// estimate times what the block's DCT segments of the axis took of theirs (that ratio: median 0.62 at 0.1 mm on
// the nine dance files, 0.56 at 0.5 mm; kDctSpentRatio when fewer than kDctRatioSegments were measured), else coded
// in the DCT after the others. Nine dance files at 0.1 / 0.5 / 1.0 mm, codec bytes 1146840 / 549209 / 374599 ->
// 1105670 / 548274 / 374332, encode at 0.1 mm 69 -> 92 MB/s (bench/README.md, twenty-second session).
constexpr double kTimeFirstBits = 5.0;
// spec §3.5: a time-domain segment is Rice-coded (§3.5.2), 3 times faster to decode, unless its Rice bits pass
// kRiceOverRange times the estimate of its range-coded body (§3.5.1, time_cost). By the actual bodies of the nine
// dance files' time-domain segments at 0.1 mm, the Rice body is 1.015 times the range-coded one (median; 1.043 at
// 0.5 mm), and Rice unless the range-coded body is smaller by more than 2 / 3 / 5 / 8 % Rice-codes 74 / 90 / 98 /
// 100 % of their samples at +0.7 / +1.1 / +1.4 / +1.45 % bytes; btkdata/Gait.trc's unlabelled trajectories, mostly
// zero residuals, take 1.9 times the bytes Rice-coded at 0.5 mm and stay range-coded. With 1.05, 98.1 % of the
// time-domain samples at 0.1 mm are Rice-coded. The first build wrote both bodies when the Rice bits passed the
// estimate and kept the smaller (by 5 %): 0.05 % fewer bytes at 0.1 mm, encode 88.9 MB/s, where choosing by the
// estimate alone (with the costs in one pass and a faster writer) gives 101-103 (bench/README.md, twenty-third session).
constexpr double kRiceOverRange = 1.05;
constexpr double kTimeFirst = 0.75;
constexpr double kDctSpentRatio = 0.62;
constexpr std::size_t kDctRatioSegments = 4;

constexpr std::size_t kTrellisMargin = 16;  // coefficients searched beyond the estimate's cutoff (encode_segment_plan)
constexpr double kMaxLevel = 0x1p59;  // the search's values stay below 2^59 + 2 (half steps below 2^61)
const std::vector<std::array<double, 16>>& tree_symbol_bits() {
  static const auto table = [] {
    ModelsV8 m;
    m.reset();
    std::vector<std::array<double, 16>> t(kTreeContexts);
    for (unsigned c = 0; c < kTreeContexts; ++c)
      for (unsigned S = 0; S < 16; ++S) {
        double b = 0;
        unsigned node = 0;
        for (unsigned level = 0; level < kTreeLevels; ++level) {
          const unsigned bit = (S >> (kTreeLevels - 1 - level)) & 1;
          const double p0 = m.tree[c][node] / static_cast<double>(1u << kProbBits);
          b -= std::log2(bit ? 1.0 - p0 : p0);
          node = 2 * node + 1 + bit;
        }
        t[c][S] = b;
      }
    return t;
  }();
  return table;
}
// The bits of an escape's gamma code (roughly) by bit length L: 2 log2(L - 6) + 1 for L >= 8, 0 below (a table,
// which the AVX2 preparation gathers from).
const std::array<double, 64>& escape_bits() {
  static const auto table = [] {
    std::array<double, 64> t{};
    for (unsigned L = kTreeEscapeLength; L < 64; ++L) t[L] = 2.0 * std::log2(L - 6.0) + 1.0;
    return t;
  }();
  return table;
}
// The tree symbol of magnitude a (spec §6.2) and its other bits (sign, raw bits, an escape's gamma code).
inline unsigned magnitude_symbol(std::uint64_t a, double& other_bits) {
  unsigned L;
  const unsigned S = tree_symbol(a, L);
  other_bits = a <= 1 ? static_cast<double>(a) : (1.0 + (std::max(L, 2u) - 2)) + escape_bits()[L];
  return S;
}
// The candidates of the coefficients k = 1 .. M - 1, per quantizer q: its even value E and its odd value O
// nearest |t[k]| (in half steps ax = |t[k]| / h, quantizer 0 gives 2j, quantizer 1 gives 2j - 1), their tree
// symbols, and their costs without the symbol's rate: the squared error plus lambda times the other bits. f0 is
// the zero's squared error. The values depend on t[k] alone, not on the state, so they are prepared before the
// search, four coefficients at a time with AVX2.
struct TrellisPrep {
  std::vector<double> fE[2], fO[2], f0;
  std::vector<std::uint64_t> E[2], O[2];
  std::vector<std::uint32_t> SE[2], SO[2];
  void resize(std::size_t M) {
    for (unsigned q = 0; q < 2; ++q) {
      fE[q].resize(M);
      fO[q].resize(M);
      E[q].resize(M);
      O[q].resize(M);
      SE[q].resize(M);
      SO[q].resize(M);
    }
    f0.resize(M);
  }
};
// Coefficient k's candidates: quantizer 0 (states 0, 1) has A = j0 (2 j0 half steps) and B = j0 + 1; quantizer 1
// (states 2, 3) has A = max(j1, 1) (2 A - 1) and B = A + 1. A = 0 for quantizer 0 repeats the zero, harmlessly.
inline void trellis_candidates(double ax, double h2, double lam, TrellisPrep& p, std::size_t k) {
  const auto j0 = static_cast<std::uint64_t>(std::min(ax * 0.5, kMaxLevel));
  const auto j1 = static_cast<std::uint64_t>(std::min((ax + 1.0) * 0.5, kMaxLevel));
  const std::uint64_t A[2] = {j0, std::max<std::uint64_t>(j1, 1)};
  for (unsigned q = 0; q < 2; ++q) {
    const std::uint64_t B = A[q] + 1;
    double oa, ob;
    const unsigned sa = magnitude_symbol(A[q], oa), sb = magnitude_symbol(B, ob);
    const double ra = A[q] == 0 ? 0.0 : 2.0 * static_cast<double>(A[q]) - q, rb = 2.0 * static_cast<double>(B) - q;
    const double fa = (ax - ra) * (ax - ra) * h2 + lam * oa, fb = (ax - rb) * (ax - rb) * h2 + lam * ob;
    const bool a_even = (A[q] & 1) == 0;
    p.E[q][k] = a_even ? A[q] : B;
    p.O[q][k] = a_even ? B : A[q];
    p.SE[q][k] = a_even ? sa : sb;
    p.SO[q][k] = a_even ? sb : sa;
    p.fE[q][k] = a_even ? fa : fb;
    p.fO[q][k] = a_even ? fb : fa;
  }
  p.f0[k] = ax * ax * h2;
}
// The tree symbols and other bits (magnitude_symbol) of four levels a, exact integers with 0 <= a < 2^52.
[[gnu::target("avx2")]] inline __m256i magnitude_symbols_avx2(__m256d a, const double* esc, __m256d& other) {
  const __m256i two52_bits = _mm256_castpd_si256(_mm256_set1_pd(0x1p52)), one = _mm256_set1_epi64x(1),
                fourteen = _mm256_set1_epi64x(2 * kTreeEscapeLength - 2);
  const __m256i bits = _mm256_castpd_si256(a);
  const __m256i e = _mm256_sub_epi64(_mm256_srli_epi64(bits, 52), _mm256_set1_epi64x(1023));  // L - 1 for a >= 1
  const __m256i m = _mm256_and_si256(_mm256_srli_epi64(bits, 51), one);
  const __m256i e2 = _mm256_add_epi64(e, e);
  const __m256i big = _mm256_add_epi64(_mm256_blendv_epi8(fourteen, e2, _mm256_cmpgt_epi64(fourteen, e2)), m);
  const __m256i ai = _mm256_sub_epi64(_mm256_castpd_si256(_mm256_add_pd(a, _mm256_set1_pd(0x1p52))), two52_bits);
  const __m256i small = _mm256_cmpgt_epi64(_mm256_set1_epi64x(2), ai);  // a <= 1
  // L - 2 = e - 1 as a double, and the escape's bits by L = e + 1
  const __m256i L = _mm256_add_epi64(e, one);
  const __m256i Lc = _mm256_blendv_epi8(L, _mm256_setzero_si256(), small);
  const __m256d l = _mm256_sub_pd(_mm256_castsi256_pd(_mm256_or_si256(_mm256_sub_epi64(L, _mm256_set1_epi64x(2)), two52_bits)),
                                  _mm256_set1_pd(0x1p52));
  const __m256d ex = _mm256_i64gather_pd(esc, Lc, 8);
  other = _mm256_blendv_pd(_mm256_add_pd(_mm256_add_pd(_mm256_set1_pd(1.0), l), ex), a, _mm256_castsi256_pd(small));
  return _mm256_blendv_epi8(big, ai, small);
}
// The low 32 bits of four 64-bit lanes to dst.
[[gnu::target("avx2")]] inline void store_low_words_avx2(std::uint32_t* dst, __m256i s) {
  const __m128i lo = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(s, _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6)));
  _mm_storeu_si128(reinterpret_cast<__m128i*>(dst), lo);
}
// trellis_candidates for k = 1 .. M - 1, four at a time in AVX2 where the values allow: the same operations in
// the same order, so the same doubles. The levels are doubles, exact as integers while ax < 2^51 (a group with a
// larger value goes through trellis_candidates); a level's bit length and the bit below its leading one are its
// exponent and its first fraction bit.
[[gnu::target("avx2")]] void trellis_prepare_avx2(const double* t, std::size_t M, double inv_h, double h2, double lam,
                                                  TrellisPrep& p) {
  const __m256d vinv = _mm256_set1_pd(inv_h), vh2 = _mm256_set1_pd(h2), vlam = _mm256_set1_pd(lam),
                half = _mm256_set1_pd(0.5), one = _mm256_set1_pd(1.0), two = _mm256_set1_pd(2.0),
                zero = _mm256_setzero_pd(), two52 = _mm256_set1_pd(0x1p52), limit = _mm256_set1_pd(0x1p51),
                abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffff));
  const __m256i two52_bits = _mm256_castpd_si256(two52), one_i = _mm256_set1_epi64x(1);
  const double* esc = escape_bits().data();
  std::size_t k = 1;
  for (; k + 4 <= M; k += 4) {
    const __m256d ax = _mm256_mul_pd(_mm256_and_pd(_mm256_loadu_pd(t + k), abs_mask), vinv);
    if (_mm256_movemask_pd(_mm256_cmp_pd(ax, limit, _CMP_NLT_UQ)) != 0) [[unlikely]] {
      for (std::size_t i = k; i < k + 4; ++i) trellis_candidates(std::fabs(t[i]) * inv_h, h2, lam, p, i);
      continue;
    }
    const __m256d j0 = _mm256_floor_pd(_mm256_mul_pd(ax, half));
    const __m256d j1 = _mm256_floor_pd(_mm256_mul_pd(_mm256_add_pd(ax, one), half));
    const __m256d A[2] = {j0, _mm256_max_pd(j1, one)};
    for (unsigned q = 0; q < 2; ++q) {
      const __m256d B = _mm256_add_pd(A[q], one);
      __m256d oa, ob;
      const __m256i sa = magnitude_symbols_avx2(A[q], esc, oa), sb = magnitude_symbols_avx2(B, esc, ob);
      const __m256d qd = _mm256_set1_pd(static_cast<double>(q));
      const __m256d ra = _mm256_andnot_pd(_mm256_cmp_pd(A[q], zero, _CMP_EQ_OQ), _mm256_sub_pd(_mm256_mul_pd(two, A[q]), qd));
      const __m256d rb = _mm256_sub_pd(_mm256_mul_pd(two, B), qd);
      const __m256d da = _mm256_sub_pd(ax, ra), db = _mm256_sub_pd(ax, rb);
      const __m256d fa = _mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(da, da), vh2), _mm256_mul_pd(vlam, oa));
      const __m256d fb = _mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(db, db), vh2), _mm256_mul_pd(vlam, ob));
      const __m256i ai = _mm256_sub_epi64(_mm256_castpd_si256(_mm256_add_pd(A[q], two52)), two52_bits);
      const __m256i bi = _mm256_add_epi64(ai, one_i);
      const __m256i odd_a = _mm256_sub_epi64(_mm256_setzero_si256(), _mm256_and_si256(ai, one_i));  // all ones if A odd
      const __m256d odd_ad = _mm256_castsi256_pd(odd_a);
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(p.E[q].data() + k), _mm256_blendv_epi8(ai, bi, odd_a));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(p.O[q].data() + k), _mm256_blendv_epi8(bi, ai, odd_a));
      store_low_words_avx2(p.SE[q].data() + k, _mm256_blendv_epi8(sa, sb, odd_a));
      store_low_words_avx2(p.SO[q].data() + k, _mm256_blendv_epi8(sb, sa, odd_a));
      _mm256_storeu_pd(p.fE[q].data() + k, _mm256_blendv_pd(fa, fb, odd_ad));
      _mm256_storeu_pd(p.fO[q].data() + k, _mm256_blendv_pd(fb, fa, odd_ad));
    }
    _mm256_storeu_pd(p.f0.data() + k, _mm256_mul_pd(_mm256_mul_pd(ax, ax), vh2));
  }
  for (; k < M; ++k) trellis_candidates(std::fabs(t[k]) * inv_h, h2, lam, p, k);
}
// dependent_quantize's search with the four states in the four lanes of AVX2 registers: the same sums in the same
// order and the same comparisons, so the same values (MocarcDct.VectorLoopsMakeTheScalarBytes). The contexts' rows
// come from the context sum's float exponent and the bit below its leading one (exact below 2^24). One step per
// coefficient k = 1, 2, ...: each step waits for the one before it (the costs, and the contexts that the
// survivors' values give), so two segments' searches run as two interleaved chains (dependent_search2_avx2).
struct SearchLanes {
  const TrellisPrep* c;
  std::size_t M;
  const double* rate;
  std::array<std::uint64_t, 4>* level;
  std::uint8_t* from;
  TreeBandWalk walk;
  __m256d cost;
  __m128i h0, h1, h2v, h3;  // lane = state: |d| at k-1 .. k-4

  [[gnu::target("avx2"), gnu::always_inline]] inline void start() {
    cost = _mm256_setr_pd(0.0, 1e300, 1e300, 1e300);
    h0 = h1 = h2v = h3 = _mm_setzero_si128();
  }
  [[gnu::target("avx2"), gnu::always_inline]] inline void step(std::size_t k) {
    const __m128i one = _mm_set1_epi32(1), two = _mm_set1_epi32(2), bias = _mm_set1_epi32(127),
                  last_row = _mm_set1_epi32(static_cast<int>(kRestRows) - 1);
    const __m256i cap64 = _mm256_set1_epi64x(1 << 20);
    const __m128i base_x = _mm_setr_epi32(0, 2, 0, 2);
    static constexpr std::uint8_t kSpread[16] = {0x00, 0x01, 0x04, 0x05, 0x10, 0x11, 0x14, 0x15,
                                                 0x40, 0x41, 0x44, 0x45, 0x50, 0x51, 0x54, 0x55};
    const TrellisPrep& p = *c;
    const unsigned g = walk.at(k);
    // the context sum and its row per state (spec §6.1)
    const __m128i sum = _mm_add_epi32(h0, _mm_srli_epi32(_mm_add_epi32(_mm_add_epi32(_mm_add_epi32(h1, h2v), h3), one), 1));
    const __m128i fb = _mm_castps_si128(_mm_cvtepi32_ps(sum));
    const __m128i e = _mm_sub_epi32(_mm_srli_epi32(fb, 23), bias);
    const __m128i mb = _mm_and_si128(_mm_srli_epi32(fb, 22), one);
    const __m128i big_row = _mm_min_epi32(_mm_add_epi32(_mm_add_epi32(e, e), mb), last_row);
    const __m128i row = _mm_blendv_epi8(big_row, sum, _mm_cmplt_epi32(sum, two));
    const __m128i idx = _mm_slli_epi32(_mm_add_epi32(_mm_set1_epi32(static_cast<int>(g * kRestRows)), row), 4);
    // The rates by four scalar loads per candidate rather than gathers: a gather's latency sat on the search's
    // chain (the next contexts depend on this choice).
    const double* r0 = rate + _mm_cvtsi128_si32(idx);
    const double* r1 = rate + _mm_extract_epi32(idx, 1);
    const double* r2 = rate + _mm_extract_epi32(idx, 2);
    const double* r3 = rate + _mm_extract_epi32(idx, 3);
    const unsigned se0 = p.SE[0][k], se1 = p.SE[1][k], so0 = p.SO[0][k], so1 = p.SO[1][k];
    const __m256d rz = _mm256_setr_pd(r0[0], r1[0], r2[0], r3[0]);
    const __m256d re = _mm256_setr_pd(r0[se0], r1[se0], r2[se1], r3[se1]);
    const __m256d ro = _mm256_setr_pd(r0[so0], r1[so0], r2[so1], r3[so1]);
    const __m256d fe = _mm256_setr_pd(p.fE[0][k], p.fE[0][k], p.fE[1][k], p.fE[1][k]);
    const __m256d fo = _mm256_setr_pd(p.fO[0][k], p.fO[0][k], p.fO[1][k], p.fO[1][k]);
    const __m256d jz = _mm256_add_pd(_mm256_add_pd(cost, _mm256_set1_pd(p.f0[k])), rz);
    const __m256d je = _mm256_add_pd(_mm256_add_pd(cost, fe), re), jo = _mm256_add_pd(_mm256_add_pd(cost, fo), ro);
    const auto de0 = static_cast<long long>(p.E[0][k]), de1 = static_cast<long long>(p.E[1][k]);
    const auto do0 = static_cast<long long>(p.O[0][k]), do1 = static_cast<long long>(p.O[1][k]);
    const __m256d zero = _mm256_cmp_pd(jz, je, _CMP_LE_OQ);
    const __m256d even = _mm256_blendv_pd(je, jz, zero), odd = jo;
    const __m256d even_d = _mm256_andnot_pd(zero, _mm256_castsi256_pd(_mm256_setr_epi64x(de0, de0, de1, de1)));
    const __m256d odd_d = _mm256_castsi256_pd(_mm256_setr_epi64x(do0, do0, do1, do1));
    // X = (even 0, even 2, odd 0, odd 2), Y = (odd 1, odd 3, even 1, even 3); next state s takes Y's lane if smaller
    const __m256d X = _mm256_blend_pd(_mm256_permute4x64_pd(even, 0x88), _mm256_permute4x64_pd(odd, 0x88), 0xC);
    const __m256d Y = _mm256_blend_pd(_mm256_permute4x64_pd(odd, 0xDD), _mm256_permute4x64_pd(even, 0xDD), 0xC);
    const __m256d Xd = _mm256_blend_pd(_mm256_permute4x64_pd(even_d, 0x88), _mm256_permute4x64_pd(odd_d, 0x88), 0xC);
    const __m256d Yd = _mm256_blend_pd(_mm256_permute4x64_pd(odd_d, 0xDD), _mm256_permute4x64_pd(even_d, 0xDD), 0xC);
    const __m256d pm_v = _mm256_cmp_pd(Y, X, _CMP_LT_OQ);
    cost = _mm256_blendv_pd(X, Y, pm_v);
    const __m256i nd = _mm256_castpd_si256(_mm256_blendv_pd(Xd, Yd, pm_v));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(level[k].data()), nd);
    const int pm = _mm256_movemask_pd(pm_v);
    from[k] = static_cast<std::uint8_t>(0x88 + kSpread[pm]);
    // the survivors' histories: lane s from lane pr[s] = base + p
    const __m128i pr = _mm_add_epi32(base_x, _mm_setr_epi32(pm & 1, (pm >> 1) & 1, (pm >> 2) & 1, (pm >> 3) & 1));
    const __m256i capped = _mm256_blendv_epi8(nd, cap64, _mm256_cmpgt_epi64(nd, cap64));  // min(|d|, 2^20), |d| < 2^60
    const __m128i n0 = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(capped, _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6)));
    const __m128i n1 = _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(h0), pr));
    const __m128i n2 = _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(h1), pr));
    const __m128i n3 = _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(h2v), pr));
    h0 = n0;
    h1 = n1;
    h2v = n2;
    h3 = n3;
  }
};
// One segment's search, its lanes a local (in registers: through the caller's reference they went to memory
// at every step).
[[gnu::target("avx2")]] void dependent_search_avx2(const SearchLanes& in, double* final_cost) {
  SearchLanes a = in;
  a.start();
  for (std::size_t k = 1; k < a.M; ++k) a.step(k);
  _mm256_storeu_pd(final_cost, a.cost);
  _mm256_zeroupper();
}
// Two segments' searches, their steps interleaved: the two chains overlap in the CPU.
[[gnu::target("avx2")]] void dependent_search2_avx2(const SearchLanes& in_a, double* cost_a, const SearchLanes& in_b,
                                                    double* cost_b) {
  SearchLanes a = in_a, b = in_b;
  a.start();
  b.start();
  const std::size_t m = std::min(a.M, b.M);
  std::size_t k = 1;
  for (; k < m; ++k) {
    a.step(k);
    b.step(k);
  }
  for (std::size_t j = k; j < a.M; ++j) a.step(j);
  for (std::size_t j = k; j < b.M; ++j) b.step(j);
  _mm256_storeu_pd(cost_a, a.cost);
  _mm256_storeu_pd(cost_b, b.cost);
  _mm256_zeroupper();
}
// One segment's search (dependent_quantize): its targets t (the first M values of a transform of length N; the
// values k >= M are 0) and step; its results d and ecoef; its working arrays.
struct TrellisJob {
  std::vector<double> t;
  std::size_t N = 0;
  double step = 0;
  std::vector<std::int64_t> d;
  std::vector<double> ecoef;
  TrellisPrep prep;
  std::vector<std::array<std::uint64_t, 4>> level;  // |d| reaching each state at k
  std::vector<std::uint8_t> from;                   // each state's predecessor at k, 2 bits each
  const double* rate = nullptr;
  double cost[4] = {};
};
// lambda step^2 times the tree symbols' bits, by context (16 per row), for the lambdas of up to two searches at
// once: `keep` is a table in use that must not be replaced.
const double* trellis_rates(double lam, const double* keep) {
  struct Table {
    double lam = -1;
    std::vector<std::array<double, 16>> rate;
  };
  thread_local Table tables[2];
  for (Table& t : tables)
    if (t.lam == lam) return t.rate[0].data();
  Table& t = tables[0].rate.empty() || tables[0].rate[0].data() != keep ? tables[0] : tables[1];
  const auto& bits = tree_symbol_bits();
  t.rate.resize(kTreeContexts);
  for (unsigned c = 0; c < kTreeContexts; ++c)
    for (unsigned S = 0; S < 16; ++S) t.rate[c][S] = lam * bits[c][S];
  t.lam = lam;
  return t.rate[0].data();
}
// The search without AVX2.
void dependent_search_scalar(TrellisJob& j) {
  const std::size_t M = j.t.size();
  const TrellisPrep& c = j.prep;
  double* cost = j.cost;
  std::uint32_t hist[4][4] = {};  // per state: |d| at k-1 .. k-4 on its survivor path (min 2^20, spec §6.1)
  TreeBandWalk walk(j.N);
  for (std::size_t k = 1; k < M; ++k) {
    const unsigned g = walk.at(k);
    double even[4], odd[4];
    std::uint64_t even_d[4], odd_d[4];
    for (unsigned st = 0; st < 4; ++st) {
      const std::uint32_t* hh = hist[st];
      const std::uint64_t sum = hh[0] + (std::uint64_t{hh[1]} + hh[2] + hh[3] + 1) / 2;
      const double* r = j.rate + 16 * tree_context(g, sum);
      const unsigned q = st >> 1;
      const double jz = cost[st] + c.f0[k] + r[0], je = cost[st] + c.fE[q][k] + r[c.SE[q][k]];
      const bool zero = jz <= je;
      even[st] = zero ? jz : je;
      even_d[st] = zero ? 0 : c.E[q][k];
      odd[st] = cost[st] + c.fO[q][k] + r[c.SO[q][k]];
      odd_d[st] = c.O[q][k];
    }
    const bool p0 = odd[1] < even[0], p1 = odd[3] < even[2], p2 = even[1] < odd[0], p3 = even[3] < odd[2];
    const double nc[4] = {p0 ? odd[1] : even[0], p1 ? odd[3] : even[2], p2 ? even[1] : odd[0], p3 ? even[3] : odd[2]};
    const std::uint64_t nd[4] = {p0 ? odd_d[1] : even_d[0], p1 ? odd_d[3] : even_d[2], p2 ? even_d[1] : odd_d[0],
                                 p3 ? even_d[3] : odd_d[2]};
    const unsigned pr[4] = {p0 ? 1u : 0u, p1 ? 3u : 2u, p2 ? 1u : 0u, p3 ? 3u : 2u};
    std::uint32_t nh[4][4];
    for (unsigned st = 0; st < 4; ++st) {
      const std::uint32_t* hh = hist[pr[st]];
      nh[st][0] = static_cast<std::uint32_t>(std::min<std::uint64_t>(nd[st], 1u << 20));
      nh[st][1] = hh[0];
      nh[st][2] = hh[1];
      nh[st][3] = hh[2];
      cost[st] = nc[st];
      j.level[k][st] = nd[st];
    }
    j.from[k] = static_cast<std::uint8_t>(pr[0] | pr[1] << 2 | pr[2] << 4 | pr[3] << 6);
    std::memcpy(hist, nh, sizeof hist);
  }
}
// The searches of one or two segments (jobs[1] may be null): their values d and ecoef. With AVX2 the two run
// interleaved (dependent_search2_avx2): in the bench's encode at 0.5 mm one search took 19 % of the time, and a
// second one beside it, on the same values, added 1.3 % (bench/README.md, twentieth session).
MOCARC_CLONES void dependent_quantize(TrellisJob* const jobs[2]) {
  const bool avx2 = have_avx2();
  TrellisJob* run[2] = {nullptr, nullptr};  // the jobs with something to search
  unsigned n_run = 0;
  const double* keep = nullptr;
  for (unsigned i = 0; i < 2; ++i) {
    TrellisJob* j = jobs[i];
    if (!j) continue;
    const std::size_t M = j->t.size();
    j->d.assign(M, 0);
    j->ecoef.assign(j->t.begin(), j->t.end());
    if (M == 0) continue;
    j->d[0] = quantize(j->t[0] / j->step, true);
    const double h = 0.5 * j->step, inv_h = 1.0 / h, h2 = h * h, lam = kTrellisLambda * j->step * j->step;
    j->rate = keep = trellis_rates(lam, keep);
    j->level.resize(M);
    j->from.resize(M);
    j->prep.resize(M);
    j->cost[0] = 0.0;
    j->cost[1] = j->cost[2] = j->cost[3] = 1e300;
    if (avx2) {
      trellis_prepare_avx2(j->t.data(), M, inv_h, h2, lam, j->prep);
    } else {
      for (std::size_t k = 1; k < M; ++k) trellis_candidates(std::fabs(j->t[k]) * inv_h, h2, lam, j->prep, k);
    }
    run[n_run++] = j;
  }
  auto lanes = [](TrellisJob& j) {
    return SearchLanes{&j.prep, j.t.size(), j.rate, j.level.data(), j.from.data(), TreeBandWalk(j.N), {}, {}, {}, {}, {}};
  };
  if (avx2 && n_run == 2) {
    dependent_search2_avx2(lanes(*run[0]), run[0]->cost, lanes(*run[1]), run[1]->cost);
  } else {
    for (unsigned i = 0; i < n_run; ++i) {
      if (avx2) dependent_search_avx2(lanes(*run[i]), run[i]->cost);
      else dependent_search_scalar(*run[i]);
    }
  }
  for (unsigned i = 0; i < n_run; ++i) {
    TrellisJob& j = *run[i];
    const double h = 0.5 * j.step;
    unsigned st = static_cast<unsigned>(std::min_element(j.cost, j.cost + 4) - j.cost);
    for (std::size_t k = j.t.size(); k-- > 1;) {
      const auto a = static_cast<std::int64_t>(j.level[k][st]);
      const std::int64_t v = j.t[k] < 0 ? -a : a;
      const unsigned prev = (j.from[k] >> (2 * st)) & 3;
      j.d[k] = v;
      j.ecoef[k] = j.t[k] - static_cast<double>(dependent_value(prev, v)) * h + static_cast<double>(v) * j.step;
      st = prev;
    }
  }
}

// tail[k] = end + the sum of v[i]^2 for k <= i < n (tail has n values), four at a time, so that the chain of
// dependent additions is a quarter as long (each four's partial sums are off it). Against one at a time, timed in
// one process with a switch (nine dance files, best of eight): encode 105.1 -> 106.3 and 102.0 -> 104.3 MB/s at
// 0.5 mm, 130.8 -> 133.7 and 88.3 -> 88.4 at 1.0 mm, 67.1 -> 67.7 at 0.1 mm; the same codec bytes (the sums differ
// in their last bits only).
MOCARC_CLONES void suffix_energies(const double* v, std::size_t n, double end, double* tail) {
  double t = end;
  std::size_t k = n;
  for (; k >= 4; k -= 4) {
    const double a = v[k - 1] * v[k - 1], b = v[k - 2] * v[k - 2], c = v[k - 3] * v[k - 3], d = v[k - 4] * v[k - 4];
    const double ab = a + b, abc = ab + c;
    tail[k - 1] = t + a;
    tail[k - 2] = t + ab;
    tail[k - 3] = t + abc;
    t = tail[k - 4] = t + (abc + d);
  }
  for (; k-- > 0;) tail[k] = t = t + v[k] * v[k];
}

// spec §3.5: the values Q[t] of a time-domain segment of x with bound b: the nearest multiple of 2 b to each valid
// sample, checked with the decoder's own product (2 b) Q; a gap holds the value before it (the first valid one
// before the first). False if a sample cannot be held within b or |Q| or a difference would pass 2^58.
MOCARC_CLONES bool time_values(std::span<const double> x, std::span<const std::uint8_t> valid, double b, std::vector<std::int64_t>& Q) {
  const std::size_t n = x.size();
  Q.assign(n, 0);
  const double unit = 2.0 * b;
  constexpr double kLimit = 0x1p58;
  std::size_t first = n;
  for (std::size_t t = 0; t < n; ++t) {
    if (!valid[t]) {
      if (t > 0) Q[t] = Q[t - 1];
      continue;
    }
    const double v = std::nearbyint(x[t] / unit);
    if (!(std::fabs(v) < kLimit)) return false;
    auto q = static_cast<std::int64_t>(v);
    if (std::fabs(x[t] - unit * static_cast<double>(q)) > b) {
      const std::int64_t other = x[t] > unit * static_cast<double>(q) ? q + 1 : q - 1;
      if (std::fabs(x[t] - unit * static_cast<double>(other)) > b) return false;
      q = other;
    }
    Q[t] = q;
    if (first == n) first = t;
  }
  if (first == n) return false;
  for (std::size_t t = 0; t < first; ++t) Q[t] = Q[first];
  return true;
}

// The direct bits of a time-domain value of magnitude a and bit length L (spec §6.2): its sign, the bits below the
// leading two, and an escape's length bits (counted as a gamma code's).
unsigned time_direct_bits(std::uint64_t a, unsigned L) {
  return (a != 0 ? 1u : 0u) + (L >= 2 ? L - 2 : 0u) + (L >= 8 ? 2u * static_cast<unsigned>(std::bit_width(L - 7u)) : 0u);
}

// spec §3.5: what a time-domain segment of Q costs: its Rice-coded body's bits (§3.5.2, exact) and an estimate of
// its range-coded one's (§3.5.1), in one pass. The estimate is what adaptive models of the tree symbols reach in
// 14 groups of context rows (rows 2g and 2g + 1): each group's entropy, plus half a log2 of its count for each
// symbol it holds beyond the first (what an adaptive model pays to learn it), plus the direct bits. On the nine
// dance files' time-domain segments at 0.1 mm the range-coded bodies are 0.988 / 1.002 / 1.016 of it (10th, 50th,
// 90th percentiles), where one histogram for all rows was 0.910 / 0.976 / 1.018, and 0.70 to 0.85 on recordings
// whose noise level changes within a segment (ezc3d/BTS.c3d), which then went Rice-coded at +22 % (bench/README.md,
// twenty-third session). Four copies of the histograms, one per t % 4, so that consecutive samples of the same
// symbol do not wait on each other's increment. The symbol and direct bits of a magnitude below 64 come from a
// table (tree_symbol's compares on small magnitudes were mispredicted branches: encode at 0.1 mm 89.2 -> 95.6 MB/s,
// twenty-second session).
struct TimeCost {
  double rice = std::numeric_limits<double>::infinity();
  double range = std::numeric_limits<double>::infinity();
  std::size_t nonzero = 0;  // of Q[0] and the residuals (tree symbol 0 is a zero residual)
  // Which body the encoder writes: the Rice-coded one, 3 times faster to decode, unless its bits pass
  // kRiceOverRange times the range-coded estimate; and the bits of that one.
  bool use_rice() const { return rice <= kRiceOverRange * range; }
  double bits() const { return use_rice() ? rice : range; }
};
constexpr unsigned kTimeCostGroups = kRestRows / 2;
MOCARC_CLONES TimeCost time_cost(std::span<const std::int64_t> Q) {
  static const auto small = [] {
    std::array<std::pair<std::uint8_t, std::uint8_t>, 64> t{};
    for (std::uint64_t a = 0; a < t.size(); ++a) {
      unsigned L = 0;
      const unsigned S = tree_symbol(a, L);
      t[a] = {static_cast<std::uint8_t>(S), static_cast<std::uint8_t>(time_direct_bits(a, L))};
    }
    return t;
  }();
  // c log2 c for the counts of a 2048-frame block and below (more: computed).
  static const auto clog = [] {
    std::vector<double> t(kDefaultBlockFrames + 1, 0.0);
    for (std::size_t c = 1; c < t.size(); ++c) t[c] = static_cast<double>(c) * std::log2(static_cast<double>(c));
    return t;
  }();
  const auto c_log_c = [&](std::uint32_t c) {
    return c < clog.size() ? clog[c] : static_cast<double>(c) * std::log2(static_cast<double>(c));
  };
  if (Q.empty()) return {};
  std::array<std::array<std::array<std::uint32_t, 16>, kTimeCostGroups>, 4> count{};
  std::uint64_t direct = 0, rice = first_value_bits(Q[0]);
  std::uint64_t prev1 = 0, prev2 = 0, prev3 = 0, prev4 = 0;
  for (std::size_t t = 1; t < Q.size(); ++t) {
    const std::int64_t r = time_residual(Q, t);
    const std::uint64_t a = magnitude(r);
    const unsigned row = rest_row(context_sum(prev1, prev2, prev3, prev4));
    rice += rice_code_bits(zigzag(r), row);
    prev4 = prev3;
    prev3 = prev2;
    prev2 = prev1;
    prev1 = std::min<std::uint64_t>(a, 1u << 20);
    std::array<std::uint32_t, 16>& h = count[t & 3][row >> 1];
    if (a < small.size()) [[likely]] {
      ++h[small[a].first];
      direct += small[a].second;
    } else {
      unsigned L = 0;
      ++h[tree_symbol(a, L)];
      direct += time_direct_bits(a, L);
    }
  }
  double bits = static_cast<double>(direct);
  std::size_t zeros = 0;
  for (unsigned g = 0; g < kTimeCostGroups; ++g) {
    zeros += count[0][g][0] + count[1][g][0] + count[2][g][0] + count[3][g][0];
    std::uint32_t total = 0, symbols = 0;
    double sum = 0;
    for (std::size_t S = 0; S < 16; ++S) {
      const std::uint32_t c = count[0][g][S] + count[1][g][S] + count[2][g][S] + count[3][g][S];
      if (c == 0) continue;
      total += c;
      ++symbols;
      sum += c_log_c(c);
    }
    if (symbols > 1) bits += c_log_c(total) - sum + 0.5 * (symbols - 1) * std::log2(static_cast<double>(total));
  }
  return {static_cast<double>(rice), bits, (Q[0] != 0 ? 1 : 0) + (Q.size() - 1 - zeros)};
}

struct ChannelPlan {
  unsigned bound_shift = 0;
  unsigned step_code = kStepCodeDefault;
};

// One segment as the encoder sees it before the references of its block are chosen: the direct coding.
struct SegmentDraft {
  bool all_gap = true;
  double bound = 0, step = 0;
  std::size_t n = 0;             // frames of the block (the samples are the channel's own, not kept here)
  std::vector<double> coef;      // the DCT of the block, gaps filled (N values)
  std::vector<std::int64_t> q;   // quantized coef, before the cutoff (N values)
  std::vector<double> tail;      // tail[k] = energy of coef[k..N-1]
  Cutoff direct;                 // cutoff and estimated bits of the direct coding
  std::vector<std::int64_t> qd;  // the direct coding's coefficients (K values: up to the last non-zero below the cutoff)
  std::size_t reference = kNoReference;  // chosen reference channel (spec §3.1), or none
  unsigned weight = kWeightOne;
  std::vector<std::size_t> likely;       // channels of the axis by the ranking's pre-selection, best first
  std::size_t valid_count = 0;           // valid samples in the block
  // Too costly to be a reference (spec §3.5), since the time domain is likely to code it in fewer bits: left free
  // to be coded there (draft_segment).
  bool time_likely = false;
  // The bits of its time-domain coding (infinity if not counted) and its values then (time_values);
  // the estimated gain of its chosen reference over direct.bits (choose_references).
  TimeCost time;
  std::vector<std::int64_t> time_q;
  double reference_gain = 0;
  // Coded in the time domain without a DCT coding to compare (encode_block).
  bool time_first = false;
};

// Drafts the direct coding of x (gaps filled, n values) over one block; x is extended to N values on the way.
// The draft keeps no copy of the samples (encode_segment_finish reads the channel's own): a block's drafts of every
// channel of an axis are alive at once (choose_references), 16 KB less each at 2048 frames.
MOCARC_CLONES void draft_segment(std::vector<double>& x, std::span<const std::uint8_t> valid, double bound, double step,
                   SegmentDraft& d) {
  const std::size_t n = x.size(), N = transform_length(n);
  d.reference = kNoReference;
  d.weight = kWeightOne;
  d.valid_count = static_cast<std::size_t>(std::count(valid.begin(), valid.end(), std::uint8_t{1}));
  d.all_gap = d.valid_count == 0;
  d.time_likely = d.time_first = false;
  d.time = TimeCost{};
  d.reference_gain = 0;
  if (d.all_gap) return;
  d.bound = bound;
  d.step = step;
  d.n = n;
  // spec §7.1: the transform runs over N >= n values; frames n..N-1 are free, like the gaps (discarded).
  fill_gaps(x, valid, N);
  d.coef.resize(N);
  forward_dct(x, d.coef);
  d.q.resize(N);
  // Times 1 / step rather than divided by it (a division costs several multiplications): the two differ in the
  // last bit or two, which moves a quantized value only at a near tie (none on the dance files: the same bytes).
  const double inv_step = 1.0 / step;
  quantize_all(d.coef, inv_step, d.q);
  d.tail.resize(N + 1);
  d.tail[N] = 0.0;
  suffix_energies(d.coef.data(), N, 0.0, d.tail.data());
  d.direct = choose_cutoff(Spectrum{{}, d.coef, {}, d.q, {}, d.tail}, N, step, bound, n, N);
  // Above kTimeFirstBits per valid sample, its time-domain bits (for a time-first segment, encode_block). Above
  // kUnreferencedBits, with the time domain estimated smaller, it is no reference's candidate, so that its segment
  // may be coded in the time domain (spec §3.5: a segment another names may not be): the unlabelled trajectories of
  // btkdata/Gait.trc, 24337 -> 19272 codec bytes at 0.5 mm.
  if (d.direct.bits > kTimeFirstBits * static_cast<double>(d.valid_count) &&
      time_values(std::span<const double>(x.data(), n), valid, bound, d.time_q)) {
    d.time = time_cost(d.time_q);
    d.time_likely = d.direct.bits > kUnreferencedBits * static_cast<double>(d.valid_count) && d.time.bits() < d.direct.bits;
  }
  std::size_t K = 0;
  for (std::size_t k = 0; k < d.direct.k; ++k)
    if (d.q[k] != 0) K = k + 1;
  d.qd.assign(d.q.begin(), d.q.begin() + static_cast<std::ptrdiff_t>(K));
}

// The values segment j codes when predicted from the reference's coefficients q_ref with weight w (spec §3.1):
// y[k] = coef[k] - pred[k] * unit and its quantization in steps for k < q_ref.size() (y, dq, their suffix
// energies y_tail), j's own spectrum above (pred = 0 there). unit: what one of q_ref's units is worth, the step
// for the drafts' coefficients, half of it for the final ones (spec §3.3).
// The shared body: pred(k) gives pred[k] as a double for k < Kr.
template <class Pred>
MOCARC_CLONES Spectrum residual_of(const SegmentDraft& j, std::size_t Kr, Pred pred, double unit, std::vector<double>& y,
                                   std::vector<std::int64_t>& dq, std::vector<double>& y_tail) {
  y.resize(Kr);
  dq.resize(Kr);
  y_tail.resize(Kr);
  const double inv_step = 1.0 / j.step;  // as in draft_segment
  for (std::size_t k = 0; k < Kr; ++k) y[k] = j.coef[k] - pred(k) * unit;
  quantize_all(y, inv_step, dq, kResidualDeadzone);
  suffix_energies(y.data(), Kr, j.tail[Kr], y_tail.data());
  return Spectrum{y, j.coef, dq, j.q, y_tail, j.tail};
}
Spectrum residual(const SegmentDraft& j, std::span<const std::int64_t> q_ref, unsigned weight, double unit,
                  std::vector<double>& y, std::vector<std::int64_t>& dq, std::vector<double>& y_tail) {
  return residual_of(j, q_ref.size(), [&](std::size_t k) { return predict_coefficient_double(q_ref[k], weight); }, unit, y,
                     dq, y_tail);
}
// The same with two references (spec §3.1, version 7): pred[k] = (w q_ref[k] + w2 q_ref2[k] + 8) >> 4 for k below
// the longer of the two.
Spectrum residual(const SegmentDraft& j, std::span<const std::int64_t> q_ref, unsigned weight,
                  std::span<const std::int64_t> q_ref2, int weight2, double unit, std::vector<double>& y,
                  std::vector<std::int64_t>& dq, std::vector<double>& y_tail) {
  const auto pred = [&](std::size_t k) {
    const std::int64_t a = k < q_ref.size() ? q_ref[k] : 0, b = k < q_ref2.size() ? q_ref2[k] : 0;
    return static_cast<double>(predict_coefficient(a, weight, b, weight2));
  };
  return residual_of(j, std::max(q_ref.size(), q_ref2.size()), pred, unit, y, dq, y_tail);
}

// Estimated bits of segment j predicted from `ref` with weight w, trying cutoffs up to max(K_ref, j's direct
// cutoff) only (beyond both the residual is j's own spectrum, which the direct coding found not worth coding).
// Infinity if they are not below `limit` (a prediction that does not beat the limit is of no use to the caller).
MOCARC_CLONES double predicted_bits(const SegmentDraft& j, const SegmentDraft& ref, unsigned weight, std::size_t n, double limit) {
  thread_local std::vector<double> y, y_tail;
  thread_local std::vector<std::int64_t> dq;
  const std::size_t N = j.coef.size();
  const std::size_t L = std::min(N, std::max(ref.qd.size(), j.direct.k));
  const Spectrum sp = residual(j, std::span(ref.qd).first(std::min(ref.qd.size(), L)), weight, j.step, y, dq, y_tail);
  const double bits = choose_cutoff(sp, L, j.step, j.bound, n, N, limit).bits;
  return bits < limit ? bits : std::numeric_limits<double>::infinity();
}

// Encoder choices of the references (not part of the format). References within a block form chains of at most
// kEncoderReferenceDepth links (spec §3.1), channels of the same axis only (c % 3), kPreselected candidates
// pre-selected by the change of the bits of the first kPreselectLength coefficients, these ranked by the change
// of the coefficient bits over the reference's support when subtracting its coefficients, the best kCandidates
// of them estimated with the cutoff model.
constexpr std::size_t kCandidates = 3;
constexpr std::size_t kPreselected = 16, kPreselectLength = 16;  // the pre-selection of the ranking (below)
constexpr std::size_t kSecondLikely = 8;  // the pre-selection's best, kept as candidates of a second reference
// Longest chain of references the encoder makes (the format allows kMaxReferenceDepth). Dance files, 0.5 / 1.0 mm
// total bits/coord: depth 1 1.900 / 1.329, 2 1.881 / 1.311, 4 1.873 / 1.301, 8 1.870 / 1.297 (= unlimited).
// A one-marker decode of choreonet/14 at 1.0 mm reads 4.9 segments per block at depth 1, 11.4 at depth 8.
constexpr std::size_t kEncoderReferenceDepth = kMaxReferenceDepth;
constexpr unsigned kOtherWeights[] = {8, 12, 14, 18};  // w / 16, besides w = 16

// Chooses the references of one block (drafts of all channels): greedy on the estimated gain, largest first,
// each channel either coded directly or predicted from another, without cycles and chains longer than the limit.
// The gains are estimated against the reference's direct coding (its final coefficients may differ slightly).
// Only the channels `chans` (all of one axis) are drafted and considered.
MOCARC_CLONES void choose_references(std::span<SegmentDraft> drafts, std::span<const std::size_t> chans, std::size_t n, unsigned threads) {
  struct Edge {
    double gain;
    std::size_t j, r;
    unsigned w;
  };
  const auto& fixed = coefficient_bits_fixed_table();
  const std::size_t C = drafts.size();
  // The candidate edges of each channel j, found independently (in parallel), then merged in channel order.
  std::vector<std::vector<Edge>> edges_of(C);
  parallel_for(chans.size(), threads, [&](std::size_t ci) {
    const std::size_t j = chans[ci];
    std::vector<Edge>& edges = edges_of[j];
    const SegmentDraft& dj = drafts[j];
    if (dj.all_gap || dj.qd.empty()) return;
    thread_local std::vector<std::pair<std::int64_t, std::size_t>> rank;
    thread_local std::vector<std::uint64_t> bits_j;
    rank.clear();
    // bits_j[k]: estimated bits (fixed point) of j's direct coefficients below k, for k up to the longest
    // candidate's support (the sums below never look further).
    std::size_t support = std::min(kPreselectLength, dj.q.size());
    for (std::size_t r = j % 3; r < C; r += 3)
      if (r != j && !drafts[r].all_gap) support = std::max(support, std::min(drafts[r].qd.size(), dj.q.size()));
    bits_j.resize(support + 1);
    bits_j[0] = 0;
    for (std::size_t k = 0; k < support; ++k) bits_j[k + 1] = bits_j[k] + coefficient_bits_fixed(magnitude(dj.q[k]), fixed);
    // rank holds the best kCandidates so far, sorted by (value, r). A candidate's sum only grows, and a later r
    // ranks after an equal value, so its sum stops as soon as it cannot enter them (the same candidates as a
    // full sum of every r; choreonet/15 at 0.5 mm: 120 -> 76 M instructions in this function, callgrind).
    // Pre-selection: the kPreselected candidates of best bit change over their first kPreselectLength
    // coefficients (the DC and lowest frequencies, where most bits are) go on to the full ranking below. The nine
    // dance files at 0.1 / 0.5 / 1.0 mm: 2253696 -> 2253809 codec bytes (+0.005 %), choreonet/14 at 0.5 mm
    // encode 411.9 -> 386.7 M instructions (callgrind); 8 coefficients: 384.9 M, +0.016 %; 12 candidates +0.020 %.
    thread_local std::vector<std::pair<std::int64_t, std::size_t>> pre;
    pre.clear();
    for (std::size_t r = j % 3; r < C; r += 3) {
      const SegmentDraft& dr = drafts[r];
      if (r == j || dr.all_gap || dr.qd.empty() || dr.step != dj.step || dr.time_likely) continue;
      const std::size_t P = std::min(kPreselectLength, dr.qd.size());
      std::int64_t b = -static_cast<std::int64_t>(bits_j[P]);
      for (std::size_t k = 0; k < P; ++k) b += static_cast<std::int64_t>(coefficient_bits_fixed(magnitude(dj.q[k] - dr.qd[k]), fixed));
      pre.emplace_back(b, r);
    }
    // The full sums below go in the pre-selection's order, its best first: the kept values are then close to the
    // best early, and the other candidates' sums stop sooner. The same candidates as in any order (the bound
    // below admits exactly the entries that rank before the worst kept one).
    std::sort(pre.begin(), pre.end());
    drafts[j].likely.clear();
    for (std::size_t i = 0; i < std::min(pre.size(), kSecondLikely); ++i) drafts[j].likely.push_back(pre[i].second);
    if (pre.size() > kPreselected) pre.resize(kPreselected);
    for (const auto& candidate : pre) {
      const std::size_t r = candidate.second;
      const SegmentDraft& dr = drafts[r];
      const std::size_t K = dr.qd.size();
      const std::int64_t own = static_cast<std::int64_t>(bits_j[K]);
      // the sum must stay below own + (the worst kept value, < 0, once kCandidates are kept; else 0), or reach it
      // only if r is below the worst kept one's channel (entries rank by value, then channel)
      const std::int64_t limit =
          own + (rank.size() == kCandidates ? rank.back().first + (r < rank.back().second ? 1 : 0) : 0);
      std::int64_t bits = 0;
      std::size_t k = 0;
      for (std::size_t k8 = K & ~std::size_t{7}; k < k8 && bits < limit; k += 8)
        for (std::size_t i = k; i < k + 8; ++i) bits += static_cast<std::int64_t>(coefficient_bits_fixed(magnitude(dj.q[i] - dr.qd[i]), fixed));
      for (; k < K && bits < limit; ++k) bits += static_cast<std::int64_t>(coefficient_bits_fixed(magnitude(dj.q[k] - dr.qd[k]), fixed));
      if (k < K || bits >= limit) continue;
      const std::pair<std::int64_t, std::size_t> entry{bits - own, r};
      rank.insert(std::upper_bound(rank.begin(), rank.end(), entry), entry);
      if (rank.size() > kCandidates) rank.pop_back();
    }
    const std::size_t m = rank.size();
    // The candidates with w = 16 (1.0), then the other weights for the best of them.
    const std::size_t first = edges.size();
    std::size_t best = first;
    for (std::size_t i = 0; i < m; ++i) {
      const double gain = dj.direct.bits - predicted_bits(dj, drafts[rank[i].second], kWeightOne, n, dj.direct.bits);
      if (gain <= 0) continue;
      edges.push_back({gain, j, rank[i].second, kWeightOne});
      if (edges[best].gain < gain) best = edges.size() - 1;
    }
    if (edges.size() == first) return;
    // The other weights for the best of them: ranked by the fixed-point bits of j's coefficients minus the
    // weighted reference's (a pass like the candidates' above), only the best estimated with the cutoff model.
    // The nine dance files at 0.1 / 0.5 / 1.0 mm: 3.921 / 1.837 / 1.271 bits/coord as when all four were
    // estimated, encode of choreonet/14 449.6 -> 423.3 M instructions at 0.5 mm (callgrind).
    const SegmentDraft& dr = drafts[edges[best].r];
    std::pair<std::int64_t, unsigned> best_w{std::numeric_limits<std::int64_t>::max(), kWeightOne};
    for (unsigned w : kOtherWeights) {
      std::int64_t bits = 0;
      for (std::size_t k = 0; k < dr.qd.size(); ++k)
        bits += static_cast<std::int64_t>(
            coefficient_bits_fixed(magnitude(dj.q[k] - static_cast<std::int64_t>(predict_coefficient(dr.qd[k], w))), fixed));
      best_w = std::min(best_w, std::pair<std::int64_t, unsigned>{bits, w});
    }
    // Not estimated when the ranking finds it no better than w = 16 (the nine dance files at 0.1 + 0.5 + 1.0 mm:
    // 2253809 -> 2253691 codec bytes; choreonet/14 at 0.5 mm encode 384.8 -> 378.5 M instructions, callgrind).
    std::int64_t bits16 = std::numeric_limits<std::int64_t>::max();
    for (const auto& [v, r] : rank)
      if (r == edges[best].r) bits16 = v + static_cast<std::int64_t>(bits_j[dr.qd.size()]);
    if (best_w.first >= bits16) return;
    const double gain = dj.direct.bits - predicted_bits(dj, dr, best_w.second, n, dj.direct.bits - edges[best].gain);
    if (gain > edges[best].gain) edges[best] = {gain, j, edges[best].r, best_w.second};
  });
  std::vector<Edge> edges;
  for (const auto& e : edges_of) edges.insert(edges.end(), e.begin(), e.end());
  std::sort(edges.begin(), edges.end(), [](const Edge& a, const Edge& b) {
    return a.gain != b.gain ? a.gain > b.gain : (a.j != b.j ? a.j < b.j : a.r < b.r);
  });
  // parent[c]: the chosen reference; a chain c -> parent -> ... has at most kMaxReferenceDepth links (spec §3.1).
  std::vector<std::size_t> parent(C, kNoReference);
  auto depth_of = [&](std::size_t c) {
    std::size_t d = 0;
    for (; parent[c] != kNoReference; c = parent[c]) ++d;
    return d;
  };
  auto height_of = [&](std::size_t j) {  // the longest chain ending at j
    std::size_t h = 0;
    for (std::size_t x = 0; x < C; ++x) {
      std::size_t t = 0;
      for (std::size_t y = x; y != kNoReference && y != j; y = parent[y]) ++t;
      bool reaches = false;
      for (std::size_t y = x; y != kNoReference; y = parent[y])
        if (y == j) reaches = true;
      if (reaches) h = std::max(h, t);
    }
    return h;
  };
  for (const Edge& e : edges) {
    if (parent[e.j] != kNoReference) continue;
    bool cycle = false;
    for (std::size_t y = e.r; y != kNoReference; y = parent[y])
      if (y == e.j) cycle = true;
    if (cycle || depth_of(e.r) + 1 + height_of(e.j) > kEncoderReferenceDepth) continue;
    parent[e.j] = e.r;
    drafts[e.j].reference = e.r;
    drafts[e.j].weight = e.w;
    drafts[e.j].reference_gain = e.gain;
  }
}

// A second reference for a predicted segment (spec §3.1, version 7; an encoder choice): a channel of the same axis
// whose final coefficients are known (a lower depth of the block's references: no cycle, no longer chain) and the
// pair of weights (w, w2) of pred = (w q_ref + w2 q_ref2 + 8) >> 4.
struct SecondReference {
  std::size_t r = kNoReference;
  unsigned weight = kWeightOne;  // the first reference's weight with the second
  int weight2 = 0;
};
// The choice's sizes, measured on the nine dance files at 0.1 / 0.5 / 1.0 mm (codec bytes, mocarc_bench; all with
// the correction models from the reference, spec §5.2): no second reference 1238111 / 572698 / 391431; as below
// 1231913 / 567679 / 386583; 3 costed 1231770 / 567531 / 386519 and 1 costed 1232440 / 568053 / 386897 (each
// costing is a pass over max(K_a, K_r) coefficients: 2 is ~4 % faster to encode than 3); the ranking over all
// coefficients instead of 31 the same bytes, slower; the LS weights against a 5 x 5 grid of (w, w2) the same.
constexpr std::size_t kSecondRankLength = 32;  // coefficients 1..31 rank the candidates by least squares
constexpr std::size_t kSecondRanked = 2;       // the best of that ranking are fitted, with the kSecondLikely of j
constexpr std::size_t kSecondCosted = 2;       // of the fitted, those of smallest residual energy are costed
// A second reference is kept if its estimated gain passes ~58.6 bits (its header fields take 2-4 bytes); 16 and
// 39 bits gave 570234 and 570196 codec bytes at 0.5 mm against 570168 (before the correction models were inherited).
constexpr std::int64_t kSecondMinGain = 60000;  // fixed point, 1/1024 bit (kFixedBitsScale)

// Sums over k in [lo, hi) of b[k]^2 and b[k] t[k] (b integers, t doubles) in four interleaved partial sums, sample k
// in sum (k - lo) mod 4 and the four added pairwise: a quarter of the chain of dependent additions of one sum (the
// second-reference search's least-squares fits, 14 % of the encoder's per-depth loop at 0.1 mm, ran at one addition's
// latency per coefficient). The results differ from one running sum in their last bits only.
struct Sums2 {
  double bb, bt;
};
MOCARC_CLONES Sums2 lane_sums(const std::int64_t* b, const double* t, std::size_t lo, std::size_t hi) {
  double b0 = 0, b1 = 0, b2 = 0, b3 = 0, t0 = 0, t1 = 0, t2 = 0, t3 = 0;  // in registers (an indexed array was not)
  std::size_t k = lo;
  for (; k + 4 <= hi; k += 4) {
    const double v0 = static_cast<double>(b[k]), v1 = static_cast<double>(b[k + 1]), v2 = static_cast<double>(b[k + 2]),
                 v3 = static_cast<double>(b[k + 3]);
    b0 += v0 * v0;
    b1 += v1 * v1;
    b2 += v2 * v2;
    b3 += v3 * v3;
    t0 += v0 * t[k];
    t1 += v1 * t[k + 1];
    t2 += v2 * t[k + 2];
    t3 += v3 * t[k + 3];
  }
  auto add = [&](double& bs, double& ts) {
    const double v = static_cast<double>(b[k]);
    bs += v * v;
    ts += v * t[k];
    ++k;
  };
  if (k < hi) add(b0, t0);
  if (k < hi) add(b1, t1);
  if (k < hi) add(b2, t2);
  return {(b0 + b1) + (b2 + b3), (t0 + t1) + (t2 + t3)};
}
// The same sums of b[k]^2 and b[k] t[k], and of a[k] b[k] (a as doubles: a zero beyond its support adds +-0,
// which changes no sum), interleaved the same way: one conversion of each b[k] for the three.
struct Fit3 {
  double ab, bb, bt;
};
Fit3 lane_fit(const double* a, const std::int64_t* b, const double* t, std::size_t lo, std::size_t hi) {
  double a0 = 0, a1 = 0, a2 = 0, a3 = 0, b0 = 0, b1 = 0, b2 = 0, b3 = 0, t0 = 0, t1 = 0, t2 = 0, t3 = 0;
  std::size_t k = lo;
  auto add = [&](double& as, double& bs, double& ts, std::size_t i) {
    const double v = static_cast<double>(b[i]);
    as += a[i] * v;
    bs += v * v;
    ts += v * t[i];
  };
  for (; k + 4 <= hi; k += 4) {
    add(a0, b0, t0, k);
    add(a1, b1, t1, k + 1);
    add(a2, b2, t2, k + 2);
    add(a3, b3, t3, k + 3);
  }
  if (k < hi) add(a0, b0, t0, k++);
  if (k < hi) add(a1, b1, t1, k++);
  if (k < hi) add(a2, b2, t2, k);
  return {(a0 + a1) + (a2 + a3), (b0 + b1) + (b2 + b3), (t0 + t1) + (t2 + t3)};
}

// The second reference of segment j, predicted from q_a with weight wa, among `cands` (channel r, its final
// coefficients): ranked by how much of j's residual after the first reference alone their coefficients explain
// (least squares over 1 <= k < kSecondRankLength; the DC is left to the cost), the best kSecondRanked and those of
// `likely` (j's pre-selection) given both weights by a joint least-squares fit, the kSecondCosted of them that
// leave the least residual energy costed like the reference ranking (fixed-point bits of the quantized residual);
// the best is kept if it gains more than kSecondMinGain over the first reference alone.
MOCARC_CLONES SecondReference choose_second_reference(const SegmentDraft& j, std::span<const std::int64_t> qa, unsigned wa,
                                        std::span<const std::pair<std::size_t, std::span<const std::int64_t>>> cands,
                                        std::span<const std::size_t> likely) {
  SecondReference none;
  if (cands.empty() || qa.empty()) return none;
  const auto& fixed = coefficient_bits_fixed_table();
  const std::size_t N = j.coef.size();
  const double inv_step = 2.0 / j.step;
  // t: j's coefficients in the units of qa, the final coefficients' half steps (spec §3.3), e: its residual after
  // the first reference alone (filled up to `filled`).
  thread_local std::vector<double> t, e;
  thread_local std::vector<std::int64_t> single;
  std::size_t filled = 0;
  auto fill = [&](std::size_t M) {
    if (M <= filled) return;
    t.resize(M);
    e.resize(M);
    for (std::size_t k = filled; k < M; ++k) {
      t[k] = j.coef[k] * inv_step;
      e[k] = t[k] - (k < qa.size() ? predict_coefficient_double(qa[k], wa) : 0.0);
    }
    filled = M;
  };
  const std::size_t R = std::min(N, kSecondRankLength);
  fill(R);
  std::vector<std::pair<double, std::size_t>> ranked;
  for (std::size_t i = 0; i < cands.size(); ++i) {
    const std::span<const std::int64_t> qb = cands[i].second;
    const auto [norm, cross] = lane_sums(qb.data(), e.data(), 1, std::min(R, qb.size()));
    if (norm > 0) ranked.emplace_back(-cross * cross / norm, i);
  }
  if (ranked.empty()) return none;
  std::size_t m = std::min(kSecondRanked, ranked.size());
  std::partial_sort(ranked.begin(), ranked.begin() + static_cast<std::ptrdiff_t>(m), ranked.end());
  for (std::size_t i = m; i < ranked.size(); ++i)
    if (std::find(likely.begin(), likely.end(), cands[ranked[i].second].first) != likely.end()) std::swap(ranked[m++], ranked[i]);
  std::size_t M = qa.size();
  for (std::size_t i = 0; i < m; ++i) M = std::max(M, cands[ranked[i].second].second.size());
  M = std::min(M, N);
  fill(M);
  // The rough bits of a residual value v in step units (quantize()'s rounding, the ranking's table); single[k]:
  // those of e below k.
  auto bits_of = [&](double v, std::size_t k) {
    const double mag = std::min(std::fabs(v) + (k == 0 ? 0.5 : 0.5 - kResidualDeadzone), 4.0e18);
    // through int64 (mag <= 4e18 < 2^63): the baseline has no direct conversion to uint64, only a sequence for it
    return static_cast<std::int64_t>(coefficient_bits_fixed(static_cast<std::uint64_t>(static_cast<std::int64_t>(mag)), fixed));
  };
  single.resize(M + 1);
  single[0] = 0;
  for (std::size_t k = 0; k < M; ++k) single[k + 1] = single[k] + bits_of(e[k], k);
  thread_local std::vector<std::int64_t> qa_pad;
  qa_pad.assign(M, 0);
  std::copy(qa.begin(), qa.begin() + static_cast<std::ptrdiff_t>(std::min(M, qa.size())), qa_pad.begin());
  std::uint64_t qa_wide = 0;
  for (const std::int64_t a : qa) qa_wide |= (static_cast<std::uint64_t>(a) + (std::uint64_t{1} << 54)) >> 55;
  const bool qa_narrow = qa_wide == 0;
  // The joint fit's terms that do not depend on the candidate, over k >= 1: q_a^2 and q_a t up to K_a (every
  // candidate's span Mb reaches K_a, and q_a is 0 beyond), t^2 up to Mb from j's suffix energies.
  thread_local std::vector<double> qa_d;  // qa_pad as doubles
  qa_d.resize(M);
  for (std::size_t k = 0; k < M; ++k) qa_d[k] = static_cast<double>(qa_pad[k]);
  const auto [saa, sat] = lane_sums(qa.data(), t.data(), 1, std::min(M, qa.size()));
  const double inv_step2 = inv_step * inv_step;
  auto stt = [&](std::size_t Mb) { return Mb <= 1 ? 0.0 : (j.tail[1] - j.tail[Mb]) * inv_step2; };
  struct Fit {
    double left;  // the residual energy of the joint least-squares fit, relative to t's
    std::size_t i, Mb;
    long w, w2;
  };
  thread_local std::vector<Fit> fits;
  fits.clear();
  for (std::size_t i = 0; i < m; ++i) {
    const std::span<const std::int64_t> qb = cands[ranked[i].second].second;
    // Both references over Mb = max(K_a, K_b) coefficients (beyond, the residual is the same with one or two).
    const std::size_t Mb = std::min(M, std::max(qa.size(), qb.size())), Kb = std::min(Mb, qb.size());
    const auto [sab, sbb, sbt] = lane_fit(qa_d.data(), qb.data(), t.data(), 1, Kb);
    const double det = saa * sbb - sab * sab;
    if (!(det > 1e-9 * saa * sbb)) continue;
    const double alpha = (sat * sbb - sbt * sab) / det, beta = (sbt * saa - sat * sab) / det;
    const long w = std::clamp(std::lround(alpha * kWeightOne), 1L, 255L);
    const long w2 = std::clamp(std::lround(beta * kWeightOne), -128L, 127L);
    if (w2 == 0) continue;
    const double tt = stt(Mb);
    fits.push_back({(tt - alpha * sat - beta * sbt) / std::max(tt, 1e-300), i, Mb, w, w2});
  }
  const std::size_t costed = std::min(fits.size(), kSecondCosted);
  std::partial_sort(fits.begin(), fits.begin() + static_cast<std::ptrdiff_t>(costed), fits.end(),
                    [](const Fit& x, const Fit& y) { return x.left < y.left; });
  std::int64_t best_gain = kSecondMinGain;
  SecondReference chosen;
  for (std::size_t f = 0; f < costed; ++f) {
    const auto [left, i, Mb, w, w2] = fits[f];
    const std::span<const std::int64_t> qb = cands[ranked[i].second].second;
    std::int64_t bits = 0;
    // qa and qb zero-padded to Mb (qa once, above); in 64 bits when every |value| < 2^54 (|w a + w2 b + 8| < 2^63).
    const std::size_t Kb = std::min(Mb, qb.size());
    std::uint64_t wide = 0;
    for (std::size_t k = 0; k < Kb; ++k) wide |= (static_cast<std::uint64_t>(qb[k]) + (std::uint64_t{1} << 54)) >> 55;
    if (wide == 0 && qa_narrow) {
      const std::int64_t* A = qa_pad.data();
      std::size_t k = 0;
      for (; k < Kb; ++k)
        bits += bits_of(t[k] - static_cast<double>((A[k] * w + qb[k] * w2 + (1 << (kWeightShift - 1))) >> kWeightShift), k);
      for (; k < Mb; ++k) bits += bits_of(t[k] - static_cast<double>((A[k] * w + (1 << (kWeightShift - 1))) >> kWeightShift), k);
    } else {
      for (std::size_t k = 0; k < Mb; ++k)
        bits += bits_of(t[k] - static_cast<double>(predict_coefficient(qa_pad[k], static_cast<unsigned>(w), k < Kb ? qb[k] : 0,
                                                                       static_cast<int>(w2))), k);
    }
    const std::int64_t gain = single[Mb] - bits;
    if (gain > best_gain) {
      best_gain = gain;
      chosen = {cands[ranked[i].second].first, static_cast<unsigned>(w), static_cast<int>(w2)};
    }
  }
  return chosen;
}

// What the encoder measures of a segment's decode (its own reconstruction) on the valid samples.
struct SegmentStats {
  double max_abs_error = 0;
  double rate_sum = 0;        // sum of |e| / |x| over the samples with x != 0 (study eq. 2)
  std::size_t rate_count = 0;
  double weighted_sum = 0;    // sum of decoded_sum_weight(3 f + axis) * decoded (spec/FORMAT.md §8.2)
};

using Correction = std::pair<std::uint32_t, std::int64_t>;

// The corrections of spec §8 for the samples [i, n) of a segment, appended at out[m...] in increasing frames:
// (t, round(r / (2 bound))) for every valid t whose r = x[t] - rc[t] has |r| > bound and rounds to a value other
// than 0. Returns the new m. out has room for n entries.
std::size_t find_corrections_from(const double* x, const double* rc, const std::uint8_t* valid, std::size_t i,
                                  std::size_t n, double bound, Correction* out, std::size_t m) {
  const double corr_step = 2.0 * bound;
  for (; i < n; ++i) {
    if (!valid[i]) continue;
    const double r = x[i] - rc[i];
    if (!(std::fabs(r) > bound)) continue;  // as the AVX2 loop's ordered comparison: a NaN is no correction
    const double v = std::nearbyint(std::clamp(r / corr_step, -4.0e18, 4.0e18));
    if (v != 0) out[m++] = {static_cast<std::uint32_t>(i), static_cast<std::int64_t>(v)};
  }
  return m;
}
// The same four samples at a time for AVX2, with the same divisions and the same rounding (to nearest, ties to
// even, as nearbyint in the default mode): at 0.1 mm 42 % of the samples are corrected, and the branch on each
// sample's |r| was mispredicted as often (bench/README.md, seventeenth session). A group of four with no sample
// over the bound is skipped; in the others each lane is written and counted only if it is a correction.
[[gnu::target("avx2")]] std::size_t find_corrections_avx2(const double* x, const double* rc, const std::uint8_t* valid,
                                                          std::size_t n, double bound, Correction* out) {
  const __m256d b = _mm256_set1_pd(bound), cs = _mm256_set1_pd(2.0 * bound), lo = _mm256_set1_pd(-4.0e18),
                hi = _mm256_set1_pd(4.0e18), abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffff));
  const __m256i zero = _mm256_setzero_si256();
  std::size_t m = 0, i = 0;
  for (; i + 4 <= n; i += 4) {
    std::uint32_t vb;
    std::memcpy(&vb, valid + i, 4);
    const __m256d is_valid =
        _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_cvtepu8_epi64(_mm_cvtsi32_si128(static_cast<int>(vb))), zero));
    const __m256d r = _mm256_and_pd(_mm256_sub_pd(_mm256_loadu_pd(x + i), _mm256_loadu_pd(rc + i)), is_valid);
    const int over = _mm256_movemask_pd(_mm256_cmp_pd(_mm256_and_pd(r, abs_mask), b, _CMP_GT_OQ));
    if (over == 0) continue;
    const __m256d v = _mm256_round_pd(_mm256_min_pd(_mm256_max_pd(_mm256_div_pd(r, cs), lo), hi),
                                      _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    alignas(32) double vv[4];
    _mm256_store_pd(vv, v);
    for (unsigned l = 0; l < 4; ++l) {
      const auto vi = static_cast<std::int64_t>(vv[l]);
      out[m] = {static_cast<std::uint32_t>(i + l), vi};
      m += static_cast<std::size_t>(((over >> l) & 1) & (vi != 0));
    }
  }
  return find_corrections_from(x, rc, valid, i, n, bound, out, m);
}
// A segment's measure (SegmentStats) over its n samples x against the decoder's values rc, the weights of
// frames from f0 on the given axis. Sample i adds to sum i mod 4 of the rate and of the weighted values, and the
// four sums are added pairwise at the end, so that the AVX2 loop below gives the same bits as this one (an
// interleaving, not a per-sample order: the sums are measures, compared within 1e-9 by verify, spec/FORMAT.md §8.2).
struct StatSums {
  double max_abs_error = 0;
  double rate[4] = {0, 0, 0, 0}, weighted[4] = {0, 0, 0, 0};
  std::size_t rate_count = 0;
};
void stats_from(const double* x, const double* rc, const std::uint8_t* valid, std::size_t i, std::size_t n,
                std::uint64_t k0, StatSums& s) {
  for (; i < n; ++i) {
    if (!valid[i]) continue;
    const double xi = x[i], e = std::fabs(rc[i] - xi);
    s.max_abs_error = std::max(s.max_abs_error, std::isfinite(e) ? e : INFINITY);
    s.weighted[i & 3] += decoded_sum_weight(k0 + 3 * i) * rc[i];
    if (xi == 0) continue;
    s.rate[i & 3] += e / std::fabs(xi);
    ++s.rate_count;
  }
}
// The same four samples at a time: a lane not counted adds +0, which leaves its sum as it is (a sum that starts at
// +0 is never -0). The weights' (k mod 2^16) * 40503 mod 2^16 in 32-bit lanes, exact as doubles. The division of
// every sample by |x| went at the speed of one scalar division; encode 0.1 mm: bench/README.md, eighteenth session.
[[gnu::target("avx2")]] void stats_avx2(const double* x, const double* rc, const std::uint8_t* valid, std::size_t n,
                                        std::uint64_t k0, StatSums& s) {
  const __m256d abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffff)),
                big = _mm256_set1_pd(std::numeric_limits<double>::max()), inf = _mm256_set1_pd(INFINITY),
                zero_d = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0), scale = _mm256_set1_pd(1.0 / 65536.0);
  const __m256i zero = _mm256_setzero_si256();
  const __m128i mult = _mm_set1_epi32(40503), low16 = _mm_set1_epi32(0xffff), step = _mm_set1_epi32(12);
  const auto k = static_cast<std::uint32_t>(k0);
  __m128i kv = _mm_setr_epi32(static_cast<int>(k), static_cast<int>(k + 3), static_cast<int>(k + 6), static_cast<int>(k + 9));
  __m256d vmax = zero_d, vrate = zero_d, vw = zero_d;
  __m256i vcount = zero;
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4, kv = _mm_add_epi32(kv, step)) {
    std::uint32_t vb;
    std::memcpy(&vb, valid + i, 4);
    const __m256d is_valid =
        _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_cvtepu8_epi64(_mm_cvtsi32_si128(static_cast<int>(vb))), zero));
    const __m256d xv = _mm256_loadu_pd(x + i), rv = _mm256_loadu_pd(rc + i);
    const __m256d e = _mm256_and_pd(_mm256_sub_pd(rv, xv), abs_mask);
    const __m256d e_max = _mm256_blendv_pd(inf, e, _mm256_cmp_pd(e, big, _CMP_LE_OQ));  // a NaN counts as infinite
    vmax = _mm256_max_pd(vmax, _mm256_and_pd(e_max, is_valid));
    const __m128i wi = _mm_and_si128(_mm_mullo_epi32(_mm_and_si128(kv, low16), mult), low16);
    const __m256d w = _mm256_add_pd(one, _mm256_mul_pd(_mm256_cvtepi32_pd(wi), scale));
    vw = _mm256_add_pd(vw, _mm256_and_pd(_mm256_mul_pd(w, rv), is_valid));
    const __m256d rated = _mm256_and_pd(is_valid, _mm256_cmp_pd(xv, zero_d, _CMP_NEQ_UQ));
    vrate = _mm256_add_pd(vrate, _mm256_and_pd(_mm256_div_pd(e, _mm256_and_pd(xv, abs_mask)), rated));
    vcount = _mm256_sub_epi64(vcount, _mm256_castpd_si256(rated));
  }
  alignas(32) double m[4];
  alignas(32) std::int64_t c[4];
  _mm256_store_pd(m, vmax);
  _mm256_storeu_pd(s.rate, vrate);  // the sums start at 0: this loop is first
  _mm256_storeu_pd(s.weighted, vw);
  _mm256_store_si256(reinterpret_cast<__m256i*>(c), vcount);
  s.max_abs_error = std::max({s.max_abs_error, m[0], m[1], m[2], m[3]});
  s.rate_count += static_cast<std::size_t>(c[0] + c[1] + c[2] + c[3]);
  // GCC put no vzeroupper before this call (not inlined): the SSE code after it then ran with the upper halves
  // dirty, and the encoder's per-depth loop went 11 % slower (encode 0.1 mm 93.8 -> 83.2 MB/s).
  _mm256_zeroupper();
  stats_from(x, rc, valid, i, n, k0, s);
}
SegmentStats segment_stats(std::span<const double> x, std::span<const double> rc, std::span<const std::uint8_t> valid,
                           std::size_t n, std::uint64_t k0) {
  StatSums s;
  if (have_avx2())
    stats_avx2(x.data(), rc.data(), valid.data(), n, k0, s);
  else
    stats_from(x.data(), rc.data(), valid.data(), 0, n, k0, s);
  SegmentStats st;
  st.max_abs_error = s.max_abs_error;
  st.rate_sum = (s.rate[0] + s.rate[1]) + (s.rate[2] + s.rate[3]);
  st.rate_count = s.rate_count;
  st.weighted_sum = (s.weighted[0] + s.weighted[1]) + (s.weighted[2] + s.weighted[3]);
  return st;
}

// The corrections of a segment of n frames into `corrections` (spec §8).
MOCARC_CLONES void find_corrections(std::span<const double> x, std::span<const double> rc, std::span<const std::uint8_t> valid,
                      std::size_t n, double bound, std::vector<Correction>& corrections) {
  thread_local std::vector<Correction> found;
  if (found.size() < n) found.resize(n);
  const std::size_t m = have_avx2() ? find_corrections_avx2(x.data(), rc.data(), valid.data(), n, bound, found.data())
                                    : find_corrections_from(x.data(), rc.data(), valid.data(), 0, n, bound, found.data(), 0);
  corrections.assign(found.begin(), found.begin() + static_cast<std::ptrdiff_t>(m));
}

// A segment between encode_segment_plan, the search (dependent_quantize) and encode_segment_finish: the symbols
// of the coding chosen and the search's job. Planned in pairs, two segments' searches run together.
struct SegmentInFlight {
  SegmentSymbols s;
  TrellisJob job;
};

// Encoding a drafted segment, first part: chooses its coding (direct, or predicted from one or two references)
// and sets up the search over its values. ref: the reference's coded coefficients if d.reference is set.
MOCARC_CLONES void encode_segment_plan(const SegmentDraft& d, std::span<const std::int64_t> ref, const SecondReference& second,
                                       std::span<const std::int64_t> ref2, unsigned bound_shift, unsigned step_code,
                                       SegmentInFlight& f) {
  f.job.t.clear();
  if (d.all_gap) return;
  const std::size_t n = d.n, N = d.coef.size();
  SegmentSymbols& s = f.s;
  {
    // a fresh SegmentSymbols but for its vectors' memory (f is kept per thread: no allocation per segment)
    std::vector<std::int64_t> coefficients = std::move(s.coefficients);
    std::vector<std::pair<std::uint32_t, std::int64_t>> corrections = std::move(s.corrections);
    s = SegmentSymbols{};
    s.coefficients = std::move(coefficients);
    s.corrections = std::move(corrections);
    s.corrections.clear();
  }
  s.bound_shift = bound_shift;
  s.step_code = step_code;
  s.coefficients = d.qd;
  s.half_steps = true;  // spec §3.3: the final coefficients (references' too) are in half steps
  const double half = 0.5 * d.step;
  if (d.reference != kNoReference) {
    // The residual's own cutoff over all N coefficients; kept only if estimated smaller than the direct coding.
    thread_local std::vector<double> y, y_tail;
    thread_local std::vector<std::int64_t> dq;
    // With a second reference chosen (its estimated gain over the first alone passed kSecondMinGain) the first
    // alone is not tried again: measured, the same bytes within 0.05 % and one cutoff search less.
    const bool skip1 = second.r != kNoReference;
    const Spectrum sp = skip1 ? Spectrum{} : residual(d, ref, d.weight, half, y, dq, y_tail);
    const Cutoff cut = skip1 ? Cutoff{0, std::numeric_limits<double>::infinity()} : choose_cutoff(sp, N, d.step, d.bound, n, N);
    auto take = [&](const Spectrum& from, const Cutoff& c) {
      std::size_t K = 0;
      for (std::size_t k = 0; k < c.k; ++k)
        if (from.q(k) != 0) K = k + 1;
      s.coefficients.resize(K);
      for (std::size_t k = 0; k < K; ++k) s.coefficients[k] = from.q(k);
    };
    double best = d.direct.bits;
    if (cut.bits < best) {
      take(sp, cut);
      s.reference = d.reference;
      s.weight = d.weight;
      best = cut.bits;
    }
    if (second.r != kNoReference) {
      // Two references, kept if estimated smaller with the header bytes they add.
      thread_local std::vector<double> y2, y2_tail;
      thread_local std::vector<std::int64_t> dq2;
      const Spectrum sp2 = residual(d, ref, second.weight, ref2, second.weight2, half, y2, dq2, y2_tail);
      const Cutoff cut2 = choose_cutoff(sp2, N, d.step, d.bound, n, N);
      const double header = 8.0 * (3 + (second.r >= 128) + (d.reference >= 128) + (weight_code(second.weight) == kWeightByteCode));
      if (cut2.bits + header < best) {
        take(sp2, cut2);
        s.reference = d.reference;
        s.weight = second.weight;
        s.reference2 = second.r;
        s.weight2 = second.weight2;
      }
    }
  }
  // The chosen coding's values by the trellis (spec §3.3, §8) over the coefficients below its estimate's cutoff
  // and the references' length. The estimates above, which chose the coding, quantize each value alone in whole
  // steps; searching in each of them as well made the same bytes at half the speed (bench/README.md).
  const std::span<const std::int64_t> r1 = s.reference == kNoReference ? std::span<const std::int64_t>() : ref;
  const std::span<const std::int64_t> r2 = s.reference2 == kNoReference ? std::span<const std::int64_t>() : ref2;
  const std::size_t P = std::min(N, std::max(r1.size(), r2.size()));
  // The search covers the prediction's length and a little beyond the estimate's cutoff; above, the values
  // are j's own coefficients, whose energy (d.tail) the cutoff model counts as dropped.
  const std::size_t M = std::min(N, std::max({P, s.coefficients.size(), d.direct.k}) + kTrellisMargin);
  std::vector<double>& t = f.job.t;
  t.assign(d.coef.begin(), d.coef.begin() + static_cast<std::ptrdiff_t>(M));
  for (std::size_t k = 0; k < P; ++k) {
    const std::int64_t a = k < r1.size() ? r1[k] : 0, b = k < r2.size() ? r2[k] : 0;
    t[k] -= (r2.empty() ? predict_coefficient_double(a, s.weight)
                        : static_cast<double>(predict_coefficient(a, s.weight, b, s.weight2))) * half;
  }
  f.job.N = N;
  f.job.step = d.step;
}

// Encoding a drafted segment, last part, after its search: the values' cutoff, the corrections and the bytes, whose
// decode is within the segment's bound of x (the channel's n samples of the block, as recorded: only the valid
// ones are read) on valid samples. Returns the number of non-zero coefficients kept (the study's count;
// corrections are not coefficients). What the decoder makes of the segment (the same reconstruct() and
// add_corrections() on the same symbols) goes to `decoded` if it is not empty (n values), and is measured into
// `stats` if it is not null (frames from f0, axis for the weights).
MOCARC_CLONES std::size_t encode_segment_finish(const SegmentDraft& d, std::span<const double> x, std::span<const std::uint8_t> valid,
                                                std::span<const std::int64_t> ref, std::span<const std::int64_t> ref2,
                                                double base_bound, std::vector<std::uint8_t>& out, std::vector<std::int64_t>& q,
                                                std::span<double> decoded, SegmentStats* stats, std::size_t f0, unsigned axis,
                                                const CorrectionModels* ref_models, CorrectionModels* final_models,
                                                std::array<std::size_t, 2>& references, SegmentInFlight& f) {
  q.clear();
  references = {kNoReference, kNoReference};
  if (d.all_gap) {
    out.push_back(kAllGapSegment);
    std::fill(decoded.begin(), decoded.end(), 0.0);  // spec §3: gaps decode as 0
    if (stats) *stats = {};
    return 0;
  }
  const std::size_t n = d.n, N = d.coef.size();
  SegmentSymbols& s = f.s;
  {
    thread_local std::vector<double> t_tail;
    const std::vector<double>& t = f.job.t;
    const std::vector<std::int64_t>& dv = f.job.d;
    const std::size_t M = t.size();
    t_tail.resize(M + 1);
    t_tail[M] = d.tail[M];  // suffix_energies fills [0, M)
    suffix_energies(t.data(), M, d.tail[M], t_tail.data());
    const Cutoff c = choose_cutoff(Spectrum{f.job.ecoef, {}, dv, {}, t_tail, {}}, M, d.step, d.bound, n, N);
    std::size_t K = 0;
    for (std::size_t k = 0; k < c.k; ++k)
      if (dv[k] != 0) K = k + 1;
    s.coefficients.assign(dv.begin(), dv.begin() + static_cast<std::ptrdiff_t>(K));
    s.dependent = true;
  }
  // The coefficients after the prediction, the reconstruction without corrections, the corrections, the bytes.
  auto complete = [&](SegmentSymbols& sy, std::vector<std::int64_t>& qq, std::vector<double>& rc, std::vector<std::uint8_t>& bytes) {
    rc.resize(N);
    if (!segment_coefficients(sy, sy.reference == kNoReference ? std::span<const std::int64_t>() : ref,
                              sy.reference2 == kNoReference ? std::span<const std::int64_t>() : ref2, qq)) {
      // Out of the coefficient range (|q| >= 2^62, only for absurd steps): code directly.
      sy.reference = kNoReference;
      sy.weight = kWeightOne;
      sy.reference2 = kNoReference;
      sy.weight2 = 0;
      sy.coefficients = d.qd;
      sy.dependent = false;
      if (!segment_coefficients(sy, {}, {}, qq)) qq.assign(N, 0);  // |d.qd| <= 2^60 (quantize): cannot fail
    }
    reconstruct(sy, qq, base_bound, n, rc);  // the decoder's routine, corrections still empty
    find_corrections(x, rc, valid, n, d.bound, sy.corrections);
    write_segment(sy, n, bytes, sy.reference != kNoReference ? ref_models : nullptr, final_models);
  };
  thread_local std::vector<double> rec;
  complete(s, q, rec, out);
  references = {s.reference, s.reference2};
  if (!decoded.empty() || stats) add_corrections(s, segment_bound(base_bound, s.bound_shift), n, rec);
  if (!decoded.empty()) std::copy(rec.begin(), rec.begin() + static_cast<std::ptrdiff_t>(n), decoded.begin());
  // As measure_errors and fixity's decoded sums do, on this block's samples.
  if (stats) *stats = segment_stats(x, rec, valid, n, 3 * static_cast<std::uint64_t>(f0) + axis);
  return static_cast<std::size_t>(std::count_if(q.begin(), q.end(), [](std::int64_t v) { return v != 0; }));
}

// spec §3.4: the earliest channel of `earlier` (not copies themselves) that channel c of the block [f0, f0 + n) may
// copy: valid wherever c is, with c's values there exactly, and the same plan (so its bound is c's too). None if
// c has no valid sample in the block.
std::size_t copy_source(const ChannelSet& cs, std::size_t c, std::size_t f0, std::size_t n, std::span<const std::size_t> earlier,
                        std::span<const ChannelPlan> plans) {
  const double* x = cs.x.data() + c * cs.n_frames + f0;
  const std::uint8_t* valid = cs.valid.data() + c * cs.n_frames + f0;
  const std::size_t first = static_cast<std::size_t>(std::find(valid, valid + n, std::uint8_t{1}) - valid);
  if (first == n) return kNoReference;
  for (std::size_t r : earlier) {
    if (plans[r].bound_shift != plans[c].bound_shift || plans[r].step_code != plans[c].step_code) continue;
    const double* xr = cs.x.data() + r * cs.n_frames + f0;
    const std::uint8_t* vr = cs.valid.data() + r * cs.n_frames + f0;
    if (!vr[first] || xr[first] != x[first]) continue;
    bool same = true;
    for (std::size_t t = first; t < n && same; ++t) same = !valid[t] || (vr[t] && xr[t] == x[t]);
    if (same) return r;
  }
  return kNoReference;
}

class MocarcDct final : public Scheme {
 public:
  std::string_view name() const override { return kDefaultScheme; }

  std::pair<std::size_t, std::size_t> blocks_needed(const EncodedLayout& layout, std::size_t frame_begin,
                                                    std::size_t frame_end) const override {
    const std::size_t bf = std::max<std::size_t>(layout.block_frames, 1);
    if (frame_end <= frame_begin || layout.n_blocks == 0) return {0, 0};
    return {frame_begin / bf, std::min((frame_end - 1) / bf, layout.n_blocks - 1)};
  }

  Result<EncodedSet> encode(const ChannelSet& cs, const EncodeOptions& options) const override;
  Status decode(const EncodedLayout& layout, const SegmentFetcher& fetch, const DecodeRequest& request,
                std::span<double> out) const override;

 private:
  // spec §3.5: codes channel c's segment of block b in the time domain (with the draft's values and cost when it
  // counted them, draft_segment), and keeps it if only_if_smaller is false or it is smaller than the segment there;
  // then its kept count, decoded samples and stats. False if not kept.
  static bool code_time_domain(const ChannelSet& cs, std::size_t b, unsigned axis, const EncodedLayout& L, double base_bound,
                               std::span<const ChannelPlan> plans, std::size_t c, EncodedSet& set, std::vector<std::size_t>& kept,
                               std::vector<SegmentStats>& stats, const SegmentDraft& draft, bool only_if_smaller) {
    const std::size_t f0 = b * L.block_frames, n = std::min(cs.n_frames, f0 + L.block_frames) - f0;
    const std::span<const double> x(cs.x.data() + c * cs.n_frames + f0, n);
    const std::span<const std::uint8_t> valid(cs.valid.data() + c * cs.n_frames + f0, n);
    std::vector<std::uint8_t>& seg = set.segments[c * L.n_blocks + b];
    const double bound = segment_bound(base_bound, plans[c].bound_shift);
    thread_local std::vector<std::int64_t> own;
    thread_local std::vector<std::uint8_t> alt;
    const bool counted = std::isfinite(draft.time.rice);
    if (!counted && !time_values(x, valid, bound, own)) return false;
    const std::vector<std::int64_t>& Q = counted ? draft.time_q : own;
    const TimeCost tc = counted ? draft.time : time_cost(Q);
    // Not written when it cannot be smaller: the Rice bits are exact; the range-coded estimate, less 3 %, is within
    // about 2 % of its body (time_cost).
    const double header = plans[c].bound_shift != 0 ? 2 : 1;
    if (only_if_smaller && (tc.use_rice() ? std::ceil(tc.rice / 8) : 0.97 * tc.range / 8) + header >= static_cast<double>(seg.size()))
      return false;
    alt.clear();
    write_time_segment(plans[c].bound_shift, Q, tc.use_rice(), alt);
    if (only_if_smaller && alt.size() >= seg.size()) return false;
    seg.assign(alt.begin(), alt.end());
    // The study's "coefficients kept": here the non-zero values the segment stores, Q[0] and the residuals.
    kept[c * L.n_blocks + b] = tc.nonzero;
    // What the decoder makes of it: its own reconstruct().
    thread_local SegmentSymbols ts;
    thread_local std::vector<double> rec;
    ts.time_domain = true;
    ts.bound_shift = plans[c].bound_shift;
    ts.coefficients.assign(Q.begin(), Q.end());
    rec.resize(n);
    reconstruct(ts, {}, base_bound, n, rec);
    if (!set.decoded.empty()) std::copy(rec.begin(), rec.end(), set.decoded.begin() + static_cast<std::ptrdiff_t>(c * cs.n_frames + f0));
    if (!stats.empty()) stats[c * L.n_blocks + b] = segment_stats(x, rec, valid, n, 3 * static_cast<std::uint64_t>(f0) + axis);
    return true;
  }

  // Encodes block b of the channels of one axis (c % 3 == axis): drafts, references (spec §3.1: a reference
  // has the same axis, so the axes of a block are independent), segments.
  MOCARC_CLONES void encode_block(const ChannelSet& cs, std::size_t b, unsigned axis, const EncodedLayout& L, double base_bound,
                    std::span<const ChannelPlan> plans, EncodedSet& set, std::vector<std::size_t>& kept,
                    std::vector<SegmentStats>& stats, unsigned threads) const {
    const std::size_t f0 = b * L.block_frames, f1 = std::min(cs.n_frames, f0 + L.block_frames), n = f1 - f0;
    std::vector<std::size_t> chans;
    // spec §3.4: a channel whose valid samples are those of an earlier one of the axis, at frames where that one is
    // valid too, and with the same plan, is a copy of it (the second of two markers a C3D file holds twice: 48 of
    // c3dorg/Walking_Hybrid_2.c3d's 73). Its decoded samples are the source's, within the source's bound of its own.
    std::vector<std::pair<std::size_t, std::size_t>> copies;  // (channel, source)
    for (std::size_t c = axis; c < cs.n_channels; c += 3) {
      const std::size_t r = copy_source(cs, c, f0, n, chans, plans);
      if (r != kNoReference) copies.emplace_back(c, r);
      else chans.push_back(c);
    }
    // Indexed by channel; the other axes' stay empty (all gap). This axis' drafts take their arrays from a pool
    // kept per thread, one per channel of an axis, and give them back at the end: no allocation and zero-filling
    // of fresh memory per block and axis (choreonet/14 at 0.5 mm: encode 425.7 -> 411.5 M instructions, callgrind).
    std::vector<SegmentDraft> drafts(cs.n_channels);
    thread_local std::vector<SegmentDraft> pool;
    if (pool.size() < chans.size()) pool.resize(chans.size());
    for (std::size_t i = 0; i < chans.size(); ++i) std::swap(drafts[chans[i]], pool[i]);
    struct GiveBack {
      std::vector<SegmentDraft>& drafts;
      const std::vector<std::size_t>& chans;
      ~GiveBack() {
        for (std::size_t i = 0; i < chans.size(); ++i) std::swap(drafts[chans[i]], pool[i]);
      }
    } give_back{drafts, chans};
    parallel_for(chans.size(), threads, [&](std::size_t i) {
      const std::size_t c = chans[i];
      thread_local std::vector<double> x;
      x.assign(cs.x.begin() + static_cast<std::ptrdiff_t>(c * cs.n_frames + f0),
               cs.x.begin() + static_cast<std::ptrdiff_t>(c * cs.n_frames + f1));
      const std::span<const std::uint8_t> valid(cs.valid.data() + c * cs.n_frames + f0, n);
      const double bound = segment_bound(base_bound, plans[c].bound_shift);
      draft_segment(x, valid, bound, segment_step(bound, plans[c].step_code), drafts[c]);
    });
    choose_references(drafts, chans, n, threads);
    // The time-first segments (kTimeFirst): no copy's source, and none that a segment staying in the DCT names
    // (its chain of references stays there: spec §3.5, a time-domain segment is named by none). They are left out
    // of the DCT's coding below and are no second reference's candidates.
    for (std::size_t c : chans) {
      SegmentDraft& d = drafts[c];
      d.time_first = !d.all_gap && d.time.bits() < kTimeFirst * (d.direct.bits - d.reference_gain);
    }
    for (const auto& cr : copies) drafts[cr.second].time_first = false;
    for (std::size_t c : chans)
      if (!drafts[c].time_first)
        for (std::size_t y = drafts[c].reference; y != kNoReference; y = drafts[y].reference) drafts[y].time_first = false;
    std::vector<std::size_t> timed;
    std::erase_if(chans, [&](std::size_t c) {
      if (drafts[c].time_first) timed.push_back(c);
      return drafts[c].time_first;
    });
    // References first (spec §3.1): a predicted segment needs its reference's final coefficients.
    std::vector<std::size_t> order = chans, depth(cs.n_channels, 0);
    for (std::size_t c : chans)
      for (std::size_t y = c; drafts[y].reference != kNoReference; y = drafts[y].reference) ++depth[c];
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t z) { return depth[a] < depth[z]; });
    std::vector<std::vector<std::int64_t>> final_q(cs.n_channels);
    std::vector<CorrectionModels> final_models(cs.n_channels);
    // One depth after the other; within a depth the segments are independent (their references are done).
    // height[c]: the longest chain of first references ending at c (its descendants').
    // true_depth[c]: the longest chain of references from c once encoded (with its second reference).
    std::vector<std::size_t> height(cs.n_channels, 0), true_depth(cs.n_channels, 0);
    for (std::size_t c : chans) {
      std::size_t h = 0;
      for (std::size_t y = c; drafts[y].reference != kNoReference; y = drafts[y].reference) {
        ++h;
        height[drafts[y].reference] = std::max(height[drafts[y].reference], h);
      }
    }
    std::vector<std::array<std::size_t, 2>> chosen_refs(cs.n_channels, {kNoReference, kNoReference});
    std::vector<std::vector<double>> source_rec(cs.n_channels);
    for (const auto& [c, r] : copies)
      if (set.decoded.empty() && !stats.empty()) source_rec[r].resize(n);
    // Codes the segments of `groups` (sorted by depth) in the DCT.
    auto code_dct = [&](const std::vector<std::size_t>& groups) {
      for (std::size_t lo = 0; lo < groups.size();) {
        std::size_t hi = lo;
        while (hi < groups.size() && depth[groups[hi]] == depth[groups[lo]]) ++hi;
        // The segments of a depth two at a time, so that their searches run together (dependent_quantize).
        parallel_for((hi - lo + 1) / 2, threads, [&](std::size_t pair) {
          thread_local SegmentInFlight flight[2];
          const std::size_t first = lo + 2 * pair, count = std::min<std::size_t>(2, hi - first);
          std::array<std::span<const std::int64_t>, 2> ref, ref2;
          for (std::size_t i = 0; i < count; ++i) {
            const std::size_t c = groups[first + i];
            const SegmentDraft& d = drafts[c];
            ref[i] = d.reference == kNoReference ? std::span<const std::int64_t>() : std::span<const std::int64_t>(final_q[d.reference]);
            SecondReference second;
            if (d.reference != kNoReference) {
              thread_local std::vector<std::pair<std::size_t, std::span<const std::int64_t>>> cands;
              cands.clear();
              for (std::size_t r : chans)
                if (depth[r] < depth[c] && r != d.reference && !drafts[r].all_gap && !drafts[r].time_likely && !final_q[r].empty() &&
                    drafts[r].step == d.step && true_depth[r] + 1 + height[c] <= kEncoderReferenceDepth)
                  cands.emplace_back(r, final_q[r]);
              second = choose_second_reference(d, ref[i], d.weight, cands, d.likely);
            }
            ref2[i] = second.r == kNoReference ? std::span<const std::int64_t>() : std::span<const std::int64_t>(final_q[second.r]);
            encode_segment_plan(d, ref[i], second, ref2[i], plans[c].bound_shift, plans[c].step_code, flight[i]);
          }
          TrellisJob* const jobs[2] = {&flight[0].job, count == 2 ? &flight[1].job : nullptr};
          dependent_quantize(jobs);
          for (std::size_t i = 0; i < count; ++i) {
            const std::size_t c = groups[first + i];
            const SegmentDraft& d = drafts[c];
            std::vector<std::uint8_t>& seg = set.segments[c * L.n_blocks + b];
            seg.clear();
            std::array<std::size_t, 2> refs;
            // A copy's source keeps its samples for the copy (its stats) when set.decoded does not.
            std::span<double> decoded =
                set.decoded.empty() ? std::span<double>() : std::span<double>(set.decoded.data() + c * cs.n_frames + f0, n);
            if (decoded.empty() && !stats.empty() && !source_rec[c].empty()) decoded = std::span<double>(source_rec[c]);
            kept[c * L.n_blocks + b] = encode_segment_finish(
                d, std::span(cs.x.data() + c * cs.n_frames + f0, n), std::span(cs.valid.data() + c * cs.n_frames + f0, n),
                ref[i], ref2[i], base_bound, seg, final_q[c], decoded, stats.empty() ? nullptr : &stats[c * L.n_blocks + b], f0,
                axis, d.reference == kNoReference ? nullptr : &final_models[d.reference], &final_models[c], refs, flight[i]);
            true_depth[c] = 0;
            for (const std::size_t r : refs)
              if (r != kNoReference) true_depth[c] = std::max(true_depth[c], true_depth[r] + 1);
            chosen_refs[c] = refs;
          }
        });
        lo = hi;
      }
    };
    code_dct(order);
    // A time-first segment stays in the time domain if its bits are below its DCT estimate times what the DCT
    // segments above took of theirs; else it is coded in the DCT after them, all at one depth (so none is another's
    // second reference), with its first reference if that one is coded by now and the chain stays short enough.
    double spent = 0, estimated = 0;
    std::size_t measured = 0;
    for (std::size_t c : chans) {
      const double e = drafts[c].direct.bits - drafts[c].reference_gain;
      if (drafts[c].all_gap || !(e > 0)) continue;
      spent += 8.0 * static_cast<double>(set.segments[c * L.n_blocks + b].size());
      estimated += e;
      ++measured;
    }
    const double ratio = measured >= kDctRatioSegments ? spent / estimated : kDctSpentRatio;
    std::vector<std::size_t> late;
    std::erase_if(timed, [&](std::size_t c) {
      const SegmentDraft& d = drafts[c];
      if (d.time.bits() < ratio * (d.direct.bits - d.reference_gain)) return false;
      late.push_back(c);
      return true;
    });
    if (!late.empty()) {
      std::size_t top = 0;
      for (std::size_t c : chans) top = std::max(top, depth[c]);
      // A reference still time-first (in the time domain, or one of these) is not coded in the DCT by now.
      for (std::size_t c : late) {
        SegmentDraft& d = drafts[c];
        depth[c] = top + 1;
        const std::size_t r = d.reference;
        if (r != kNoReference && (drafts[r].time_first || true_depth[r] + 1 > kEncoderReferenceDepth)) {
          d.reference = kNoReference;
          d.weight = kWeightOne;
        }
      }
      for (std::size_t c : late) drafts[c].time_first = false;
      code_dct(late);
      chans.insert(chans.end(), late.begin(), late.end());
    }
    parallel_for(timed.size(), threads, [&](std::size_t i) { code_time_domain(cs, b, axis, L, base_bound, plans, timed[i], set, kept, stats, drafts[timed[i]], false); });
    // spec §3.5: a segment that no other names (as a reference or a copy's source) and costs more than
    // kTimeDomainTryBits per valid sample is also coded in the time domain, and the smaller kept: a channel that
    // jumps (the unlabelled trajectories of btkdata/Gait.trc: a point of one marker, then of another) costs the DCT
    // nearly every coefficient and correction, a second-order prediction only its jumps.
    std::vector<char> named(cs.n_channels, 0);
    for (std::size_t c : chans)
      for (const std::size_t r : chosen_refs[c])
        if (r != kNoReference) named[r] = 1;
    for (const auto& cr : copies) named[cr.second] = 1;
    for (std::size_t c : chans) {
      const std::vector<std::uint8_t>& seg = set.segments[c * L.n_blocks + b];
      if (named[c] || drafts[c].all_gap) continue;
      if (8.0 * static_cast<double>(seg.size()) <= kTimeDomainTryBits * static_cast<double>(drafts[c].valid_count)) continue;
      code_time_domain(cs, b, axis, L, base_bound, plans, c, set, kept, stats, drafts[c], true);
    }
    for (const auto& [c, r] : copies) {
      std::vector<std::uint8_t>& seg = set.segments[c * L.n_blocks + b];
      seg.clear();
      write_copy_segment(r, seg);
      kept[c * L.n_blocks + b] = 0;
      const std::span<const double> rec =
          set.decoded.empty() ? std::span<const double>(source_rec[r]) : std::span<const double>(set.decoded.data() + r * cs.n_frames + f0, n);
      if (!set.decoded.empty()) std::copy(rec.begin(), rec.end(), set.decoded.begin() + static_cast<std::ptrdiff_t>(c * cs.n_frames + f0));
      if (!stats.empty())
        stats[c * L.n_blocks + b] = segment_stats(std::span(cs.x.data() + c * cs.n_frames + f0, n), rec,
                                                  std::span(cs.valid.data() + c * cs.n_frames + f0, n), n, 3 * static_cast<std::uint64_t>(f0) + axis);
    }
  }
};

struct LayoutCheck {
  double base_bound = 0;
  std::int64_t version = kFormatVersion;
};

Result<LayoutCheck> check_layout(const EncodedLayout& L) {
  if (L.scheme != kDefaultScheme) return verification_error("codec layout is not mocarc-dct: '" + L.scheme + "'");
  auto version = param_int(L.params, "version");
  if (!version) return version.error();
  // spec §9: version 3's archives stay readable (its contexts and table); the encoder writes the newest.
  if (*version < kOldestVersion || *version > kFormatVersion)
    return verification_error("mocarc-dct bitstream version " + std::to_string(*version) +
                              " is not supported (this decoder reads versions " + std::to_string(kOldestVersion) + " to " +
                              std::to_string(kFormatVersion) + ")");
  auto bound = param_double(L.params, "bound");
  if (!bound) return bound.error();
  if (!(std::isfinite(*bound) && *bound > 0)) return verification_error("mocarc-dct parameter 'bound' is not > 0");
  if (L.block_frames == 0 || L.block_frames > kMaxBlockFrames)
    return verification_error("mocarc-dct block_frames is out of range");
  const std::size_t want = (L.n_frames + L.block_frames - 1) / L.block_frames;
  if (L.n_blocks != want) return verification_error("mocarc-dct n_blocks does not match n_frames / block_frames");
  return LayoutCheck{*bound, *version};
}

Result<EncodedSet> MocarcDct::encode(const ChannelSet& cs, const EncodeOptions& options) const {
  const double target = options.target.value;
  if (!(std::isfinite(target) && target > 0)) return input_error("mocarc-dct: the error target must be > 0");
  if (cs.x.size() != cs.n_frames * cs.n_channels || cs.valid.size() != cs.x.size())
    return input_error("mocarc-dct: channel arrays do not match n_frames x n_channels");
  EncodedSet set;
  EncodedLayout& L = set.layout;
  L.scheme = std::string(kDefaultScheme);
  L.n_frames = cs.n_frames;
  L.n_channels = cs.n_channels;
  L.block_frames = encoder_block_frames(cs.n_frames);
  L.n_blocks = (cs.n_frames + L.block_frames - 1) / L.block_frames;
  set.segments.resize(L.n_channels * L.n_blocks);
  std::vector<std::size_t> kept(L.n_channels * L.n_blocks, 0);  // non-zero coefficients per segment

  // Per channel: the largest |x| (float32 margin) and, for error-rate targets, mean(1/|x|) (a division per
  // coordinate, not made for absolute targets).
  const bool rate_target = options.target.kind != TargetKind::max_abs_error;
  std::vector<double> max_abs(cs.n_channels, 0.0), mean_inv(cs.n_channels, 0.0);
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    std::size_t nv = 0;
    double m = 0;
    bool finite = true;
    const double* x = cs.x.data() + c * cs.n_frames;
    const std::uint8_t* valid = cs.valid.data() + c * cs.n_frames;
    for (std::size_t f = 0; f < cs.n_frames; ++f) {
      if (!valid[f]) continue;
      finite &= std::isfinite(x[f]);
      m = std::max(m, std::fabs(x[f]));
    }
    if (!finite) return input_error("mocarc-dct: channel " + std::to_string(c) + " has a non-finite valid value");
    max_abs[c] = m;
    if (!rate_target) continue;
    for (std::size_t f = 0; f < cs.n_frames; ++f) {
      // Eq. 2 leaves out coordinates of exactly 0, where it is undefined (spec/FORMAT.md §3.6).
      if (!valid[f] || x[f] == 0) continue;
      mean_inv[c] += 1.0 / std::fabs(x[f]);
      ++nv;
    }
    if (nv) mean_inv[c] /= static_cast<double>(nv);
  }
  // The internal bound leaves room for a later float32 conversion (|x| * 2^-24, doubled) and double rounding.
  std::vector<double> chan_bound(cs.n_channels, 0.0);
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    double b;
    if (options.target.kind == TargetKind::max_abs_error) {
      b = target;
    } else {
      // |e| <= b everywhere  =>  mean(|e| / |x|) <= b * mean(1/|x|) (study eq. 2): a bound that always holds.
      b = mean_inv[c] > 0 ? target / mean_inv[c] * (1.0 - 0x1p-20) : target;
    }
    chan_bound[c] = b - max_abs[c] * 0x1p-23 - 1e-9;
    if (!(chan_bound[c] > 0) || chan_bound[c] < max_abs[c] * 0x1p-40)
      return input_error("mocarc-dct: the error target is too small for the magnitude of channel " + std::to_string(c));
  }
  // B: the largest channel bound, unless all channels are within 1 % of the smallest; then the smallest, so that
  // every segment has shift 0. (With the largest, channels whose float32 margin is a few 1e-4 mm larger got
  // shift 1, i.e. a 2^(-1/8) = 8 % smaller bound: measured 5 % more bytes at 0.5 mm on the dance files.)
  double base_bound = target;
  if (!chan_bound.empty()) {
    const auto [lo, hi] = std::minmax_element(chan_bound.begin(), chan_bound.end());
    base_bound = *hi <= *lo * 1.01 ? *lo : *hi;
  }
  std::vector<ChannelPlan> plans(cs.n_channels);
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    // spec §3: bound_seg = base * 2^(-shift/8) must not exceed the channel's bound.
    unsigned s = static_cast<unsigned>(std::max(0.0, std::ceil(8.0 * std::log2(base_bound / chan_bound[c]))));
    while (s <= kMaxBoundShift && segment_bound(base_bound, s) > chan_bound[c]) ++s;
    if (s > kMaxBoundShift)
      return input_error("mocarc-dct: the channels' error bounds span more than 2^31 (channel " + std::to_string(c) + ")");
    plans[c].bound_shift = s;
  }
  L.params = {{"version", kFormatVersion}, {"bound", base_bound}};
  if (cs.n_channels == 0 || cs.n_frames == 0) {
    set.max_abs_error.assign(cs.n_channels, 0.0);
    set.error_rate.assign(cs.n_channels, 0.0);
    return set;
  }

  // The axes of a block are independent (a reference is a channel of the same axis in the same block): the
  // (block, axis) parts run in parallel, each on one thread, when there are at least as many parts as threads;
  // else the parts run one after the other with the channels of each in parallel (drafts, reference candidates,
  // then the segments of each reference depth). The bytes do not depend on the number of threads.
  // choreonet/14.c3d (3 blocks), 0.5 mm, mocarc_bench --threads 2, encode MB/s: the channels of each block in
  // parallel 50.0, the blocks in parallel 64.1; in a later run the blocks in parallel 67.1, the (block, axis)
  // parts in parallel 73.0 (runs alternated, medians of 3). One block (under 2048 frames), pack, medians of 25
  // alternated runs: the channels of each axis in parallel -> the three axes in parallel, mm_tg_03_1.c3d
  // 42.2 -> 40.0 ms, Dance1.c3d 40.4 -> 38.0 ms, mm_hez_03_1.c3d 46.1 -> 43.4 ms.
  // Without check_by_decoding the encoder's own reconstruction is measured segment by segment (stats), and kept
  // in set.decoded only if the caller wants the values.
  const bool own = !options.check_by_decoding;
  std::vector<SegmentStats> stats(own ? L.n_channels * L.n_blocks : 0);
  auto run = [&] {
    const unsigned threads = std::max(1u, options.threads);
    if (threads >= 2 && 3 * L.n_blocks >= threads) {
      parallel_for(3 * L.n_blocks, threads, [&](std::size_t t) {
        encode_block(cs, t / 3, static_cast<unsigned>(t % 3), L, base_bound, plans, set, kept, stats, 1);
      });
    } else {
      for (std::size_t b = 0; b < L.n_blocks; ++b)
        for (unsigned axis = 0; axis < 3; ++axis) encode_block(cs, b, axis, L, base_bound, plans, set, kept, stats, threads);
    }
  };
  if (own && options.keep_decoded) set.decoded.assign(cs.n_channels * cs.n_frames, 0.0);  // written segment by segment
  run();
  std::vector<std::size_t> todo;

  // The guarantee (issue: "checked after decoding with exactly the decoder unpack uses"): decode everything
  // through the public decode() (or take the decoder's arithmetic on the coded symbols, when the caller decodes
  // the stored bytes itself), measure, and re-encode offending channels with a finer step.
  for (int attempt = 0;; ++attempt) {
    ChannelErrors e;
    if (options.check_by_decoding) {
      auto decoded = decode_all(*this, set, options.threads);
      if (!decoded) return decoded.error();
      e = measure_errors(cs, *decoded);
      set.decoded = std::move(*decoded);
    } else {
      // The blocks of each channel in order (the study's rate as measure_errors takes it, up to rounding).
      e.max_abs_error.assign(cs.n_channels, 0.0);
      e.error_rate.assign(cs.n_channels, 0.0);
      for (std::size_t c = 0; c < cs.n_channels; ++c) {
        double rate_sum = 0;
        std::size_t rate_count = 0;
        for (std::size_t b = 0; b < L.n_blocks; ++b) {
          const SegmentStats& st = stats[c * L.n_blocks + b];
          e.max_abs_error[c] = std::max(e.max_abs_error[c], st.max_abs_error);
          rate_sum += st.rate_sum;
          rate_count += st.rate_count;
        }
        e.error_rate[c] = rate_count ? rate_sum / static_cast<double>(rate_count) : 0.0;
      }
    }
    todo.clear();
    for (std::size_t c = 0; c < cs.n_channels; ++c) {
      const bool ok = options.target.kind == TargetKind::max_abs_error ? e.max_abs_error[c] <= target
                                                                         : e.error_rate[c] <= target;
      if (!ok) todo.push_back(c);
    }
    if (todo.empty()) {
      set.max_abs_error = std::move(e.max_abs_error);
      set.error_rate = std::move(e.error_rate);
      break;
    }
    if (attempt >= 3)
      return input_error("mocarc-dct: could not meet the error target on channel " + std::to_string(todo[0]));
    // A finer step for the offending channels; everything is re-encoded, since predicted segments depend on
    // their references' coefficients.
    for (std::size_t c : todo) plans[c].step_code = plans[c].step_code > 32 ? plans[c].step_code - 32 : 0;
    run();
  }
  if (!options.keep_decoded) {
    set.decoded_channel_sums.assign(cs.n_channels, 0.0);
    for (std::size_t c = 0; c < cs.n_channels; ++c) {
      double sum = 0;
      if (own) {
        for (std::size_t b = 0; b < L.n_blocks; ++b) sum += stats[c * L.n_blocks + b].weighted_sum;
      } else {
        for (std::size_t f = 0; f < cs.n_frames; ++f)
          if (cs.is_valid(c, f)) sum += decoded_sum_weight(3 * static_cast<std::uint64_t>(f) + c % 3) * set.decoded[c * cs.n_frames + f];
      }
      set.decoded_channel_sums[c] = sum;
    }
    std::vector<double>().swap(set.decoded);
  }
  set.coefficients_kept = std::accumulate(kept.begin(), kept.end(), std::uint64_t{0});
  return set;
}

Status MocarcDct::decode(const EncodedLayout& L, const SegmentFetcher& fetch, const DecodeRequest& req,
                         std::span<double> out) const {
  auto chk = check_layout(L);
  if (!chk) return chk.error();
  if (req.frame_end < req.frame_begin || req.frame_end > L.n_frames)
    return usage_error("mocarc-dct: frame range is outside the recording");
  const std::size_t len = req.frame_end - req.frame_begin;
  if (out.size() < req.channels.size() * len) return usage_error("mocarc-dct: output buffer is too small");
  if (len == 0) return {};
  for (std::size_t c : req.channels)
    if (c >= L.n_channels) return usage_error("mocarc-dct: channel " + std::to_string(c) + " does not exist");
  const auto [b0, b1] = blocks_needed(L, req.frame_begin, req.frame_end);
  std::vector<double> block(transform_length(L.block_frames));
  // The segments of the current block, by channel (resolve_segment): a reference is fetched and parsed once per
  // block, whether it was asked for or only predicts one that was (spec §3.1: a subset decode reads the references
  // too). Kept from call to call on this thread (decode_parallel makes one call per axis and block): the symbol and
  // coefficient vectors keep their memory instead of being allocated again for every part.
  // Each segment's bytes are fetched once per block (fetched[c]: the block they are of): a span into them stays
  // valid while the walk goes on, even through a cycle that comes back to the segment.
  thread_local std::vector<ResolvedSegment> parsed;
  thread_local std::vector<std::vector<std::uint8_t>> bytes;
  thread_local std::vector<std::size_t> fetched;
  if (parsed.size() < L.n_channels) parsed.resize(L.n_channels);
  if (bytes.size() < L.n_channels) bytes.resize(L.n_channels);
  fetched.assign(L.n_channels, kNoReference);
  const std::span<ResolvedSegment> segs(parsed.data(), L.n_channels);
  std::size_t b = 0;
  const auto fetch_segment = [&](std::size_t c) -> Result<std::span<const std::uint8_t>> {
    if (fetched[c] != b) {
      auto got = fetch(c, b);
      if (!got) return got.error();
      bytes[c] = std::move(*got);
      fetched[c] = b;
    }
    return std::span<const std::uint8_t>(bytes[c]);
  };
  const auto segment_error = [&](std::size_t c, const std::string& what) {
    return verification_error("mocarc-dct: segment (channel " + std::to_string(c) + ", block " + std::to_string(b) +
                              "): " + what);
  };
  const std::int64_t version = chk->version;
  for (b = b0; b <= b1; ++b) {
    const std::size_t f0 = b * L.block_frames, f1 = std::min(L.n_frames, f0 + L.block_frames), n = f1 - f0;
    if (block.size() < transform_length(n)) block.resize(transform_length(n));
    for (ResolvedSegment& p : segs) p.done = false;
    for (std::size_t i = 0; i < req.channels.size(); ++i) {
      const std::size_t c = req.channels[i];
      MOCARC_TRY(resolve_segment(segs, fetch_segment, c, n, version, 0, segment_error));
      const ResolvedSegment& p = segs[c];
      const std::size_t a = std::max(f0, req.frame_begin), z = std::min(f1, req.frame_end);
      // A whole block of transform length n goes straight to `out`; otherwise through `block` (N > n values, or
      // only some frames wanted).
      const bool direct = a == f0 && z == f1 && transform_length(n) == n;
      const std::span<double> dst = direct ? out.subspan(i * len + (a - req.frame_begin), n) : std::span<double>(block);
      if (p.all_gap) {
        std::fill(dst.begin(), dst.begin() + static_cast<std::ptrdiff_t>(n), 0.0);  // spec §3: gaps decode as 0
      } else {
        reconstruct(p.symbols, p.q, chk->base_bound, n, dst);
      }
      if (!direct)
        std::copy(block.begin() + static_cast<std::ptrdiff_t>(a - f0), block.begin() + static_cast<std::ptrdiff_t>(z - f0),
                  out.begin() + static_cast<std::ptrdiff_t>(i * len + (a - req.frame_begin)));
    }
  }
  return {};
}

}  // namespace

const Scheme& mocarc_dct_scheme() {
  static const MocarcDct scheme;
  return scheme;
}

bool dct::vector_loops_available() { return cpu_has_avx2(); }
void dct::set_vector_loops(bool on) { g_vector_loops.store(on, std::memory_order_relaxed); }
bool dct::vector_loops_on() { return have_avx2(); }

}  // namespace mocarc::detail

namespace mocarc {

std::future<void> warm_up_async(std::size_t n_frames, std::size_t block_frames, bool forward, bool inverse) {
  return std::async(std::launch::async, [=] {
    (void)sha256_hex(std::span<const std::uint8_t>());  // OpenSSL's one-time set-up
    const std::size_t bf = block_frames       ? block_frames
                           : n_frames != 0    ? detail::dct::encoder_block_frames(n_frames)
                                              : detail::dct::kDefaultBlockFrames;
    std::vector<std::size_t> lengths;
    if (n_frames == 0 || n_frames >= bf) lengths.push_back(bf);
    if (n_frames % bf != 0) lengths.push_back(n_frames % bf);
    for (std::size_t n : lengths)
      for (bool fwd : {true, false})
        if (fwd ? forward : inverse) detail::dct::prepare_transform(detail::dct::transform_length(n), fwd);
  });
}

}  // namespace mocarc
