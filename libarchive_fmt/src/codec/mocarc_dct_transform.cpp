// Orthonormal DCT-II / DCT-III of mocarc-dct (spec/CODEC-mocarc-dct.md §7.1) through FFTW's REDFT10/REDFT01.
// Plans are FFTW_ESTIMATE (no timing, so the same plan every run) and executed single-threaded: the decode is
// deterministic on a given build. The planner is not thread-safe, so plan creation is serialised here.
#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <vector>
#include <map>
#include <mutex>

#include "core/fftw_planner.hpp"
#include <utility>

#include "codec/mocarc_dct_format.hpp"
#include "codec/mocarc_dct_plan.hpp"
#include "codec/clones.hpp"

namespace mocarc::detail::dct {

namespace {

// A growing per-thread buffer from fftw_malloc (FFTW's alignment rule for the plans made below).
template <class T>
struct AlignedArray {
  T* p = nullptr;
  std::size_t n = 0;
  ~AlignedArray() {
    if (p) fftw_free(p);
  }
  T* get(std::size_t want) {
    if (want > n) {
      if (p) fftw_free(p);
      p = static_cast<T*>(fftw_malloc(sizeof(T) * want));
      n = want;
    }
    return p;
  }
};
using AlignedBuffer = AlignedArray<double>;

// Plans are kept for the life of the process, one per (length, kind); they are made on fftw_malloc'ed
// buffers so that executing them on other fftw_malloc'ed buffers meets FFTW's alignment rule.
fftw_plan get_plan(std::size_t n, fftw_r2r_kind kind) {
  static std::map<std::pair<std::size_t, int>, fftw_plan> plans;
  std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
  const auto key = std::make_pair(n, static_cast<int>(kind));
  auto it = plans.find(key);
  if (it != plans.end()) return it->second;
  double* a = static_cast<double*>(fftw_malloc(sizeof(double) * n));
  double* b = static_cast<double*>(fftw_malloc(sizeof(double) * n));
  fftw_plan p = fftw_plan_r2r_1d(static_cast<int>(n), a, b, kind, FFTW_ESTIMATE);
  fftw_free(a);
  fftw_free(b);
  plans.emplace(key, p);
  return p;
}

thread_local AlignedBuffer t_in, t_out;

// Even lengths: Makhoul's algorithm, one real FFT of length N (FFTW r2c / c2r, which use its SIMD complex
// codelets) plus a twiddle pass, measured 2.4x fewer cycles than FFTW's REDFT01/REDFT10 at N = 2048. Odd
// lengths (only a last block can have one) keep REDFT. Plans and twiddles are made once per length and
// cached per thread, so the planner lock is taken only on a thread's first use of a length.
struct EvenPlan {
  std::size_t n = 0;
  fftw_plan r2c = nullptr, c2r = nullptr;
  std::vector<double> cs, sn;  // cos, sin of pi k / (2N), k < N
};

// The build's wisdom for the even lengths (libarchive_fmt/gen/make_fftw_wisdom.cpp), imported before the first
// plan; the caller holds the planner lock. Importing it takes ~4 ms, planning one length and direction without
// it 1-7 ms (bench/README.md). Wisdom that does not fit the running FFTW or CPU is FFTW's to ignore: the plans
// are then searched for as before.
constexpr char kBuiltinWisdom[] = {
#include "mocarc_fftw_wisdom.inc"
};
bool import_wisdom_locked() {
  static const bool imported = fftw_import_wisdom_from_string(kBuiltinWisdom) != 0;
  return imported;
}

fftw_plan get_dft_plan(std::size_t n, bool forward) {
  static std::map<std::pair<std::size_t, int>, fftw_plan> plans;
  std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
  const auto key = std::make_pair(n, forward ? 1 : 0);
  auto it = plans.find(key);
  if (it != plans.end()) return it->second;
  import_wisdom_locked();
  fftw_plan p = make_dft_plan(n, forward);
  plans.emplace(key, p);
  return p;
}

// Each direction is planned on its first use: a decode-only process (unpack, verify) never pays for the
// forward plans (FFTW_ESTIMATE planning is ~1-4 ms per length and direction, callgrind: 36 M instructions
// of unpack's 242 M on choreonet/14 went to the unused r2c plans).
const EvenPlan& even_plan(std::size_t n, bool forward) {
  thread_local std::map<std::size_t, EvenPlan> cache;
  thread_local EvenPlan* last = nullptr;
  if (last && last->n == n && (forward ? last->r2c : last->c2r)) return *last;
  EvenPlan& e = cache[n];
  last = &e;
  if (forward && !e.r2c) e.r2c = get_dft_plan(n, true);
  if (!forward && !e.c2r) e.c2r = get_dft_plan(n, false);
  if (e.n != n) {
    e.n = n;
    e.cs.resize(n);
    e.sn.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      const double a = M_PI * static_cast<double>(k) / (2.0 * static_cast<double>(n));
      e.cs[k] = std::cos(a);
      e.sn[k] = std::sin(a);
    }
  }
  return e;
}

}  // namespace

bool builtin_wisdom_has_plan(std::size_t n, bool forward) {
  std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
  if (!import_wisdom_locked()) return false;
  fftw_plan p = make_dft_plan(n, forward, FFTW_WISDOM_ONLY);
  if (p) fftw_destroy_plan(p);
  return p != nullptr;
}

void prepare_transform(std::size_t n, bool forward) {
  if (n == 0) return;
  if (n % 2 == 0) {
    get_dft_plan(n, forward);
  } else {
    get_plan(n, forward ? FFTW_REDFT10 : FFTW_REDFT01);
  }
}

namespace {

thread_local AlignedBuffer t_real;
thread_local AlignedArray<fftw_complex> t_cplx;

}  // namespace

MOCARC_CLONES void forward_dct(std::span<const double> x, std::span<double> coef) {
  const std::size_t n = x.size();
  if (n == 0) return;
  if (n % 2 == 0) {
    // v = x[0], x[2], ..., x[n-2], x[n-1], ..., x[3], x[1]; V = DFT(v);
    // sum_t x_t cos(pi k (2t+1) / 2N) = Re(exp(-i pi k / 2N) V_k), V_{N-k} = conj(V_k).
    const EvenPlan& e = even_plan(n, true);
    double* v = t_real.get(n + 2);
    fftw_complex* V = t_cplx.get(n / 2 + 1);
    const std::size_t h = n / 2;
    for (std::size_t t = 0; t < h; ++t) {
      v[t] = x[2 * t];
      v[n - 1 - t] = x[2 * t + 1];
    }
    fftw_execute_dft_r2c(e.r2c, v, V);
    const double s0 = std::sqrt(1.0 / static_cast<double>(n));
    const double sk = std::sqrt(2.0 / static_cast<double>(n));
    coef[0] = V[0][0] * s0;
    for (std::size_t k = 1; k <= h; ++k) coef[k] = (e.cs[k] * V[k][0] + e.sn[k] * V[k][1]) * sk;
    for (std::size_t k = h + 1; k < n; ++k) {
      const std::size_t m = n - k;  // V_k = conj(V_m)
      coef[k] = (e.cs[k] * V[m][0] - e.sn[k] * V[m][1]) * sk;
    }
    return;
  }
  double* in = t_in.get(n);
  double* out = t_out.get(n);
  for (std::size_t i = 0; i < n; ++i) in[i] = x[i];
  fftw_execute_r2r(get_plan(n, FFTW_REDFT10), in, out);  // out_k = 2 sum x_n cos(pi k (n + 1/2) / N)
  const double s0 = 0.5 * std::sqrt(1.0 / static_cast<double>(n));
  const double sk = 0.5 * std::sqrt(2.0 / static_cast<double>(n));
  coef[0] = out[0] * s0;
  for (std::size_t k = 1; k < n; ++k) coef[k] = out[k] * sk;
}

void inverse_dct(std::span<const double> coef, std::span<double> x) {
  inverse_dct(coef, coef.size(), x);
}

namespace {

// The inverse's loops without branches (K <= N/2), compiled for AVX2 too and chosen at load time: the same
// doubles either way (no FMA, no reordering: each element is one multiplication or a move).
[[gnu::target_clones("avx2", "default")]] void pre_twiddle(const double* coef, const double* cs, const double* sn, double sk,
                                                            std::size_t lim, std::size_t h, fftw_complex* V) {
  for (std::size_t k = 1; k < lim; ++k) {
    const double a = coef[k] * sk;
    V[k][0] = cs[k] * a + 0.0;
    V[k][1] = sn[k] * a;
  }
  for (std::size_t k = lim; k <= h; ++k) {
    V[k][0] = 0.0;
    V[k][1] = -0.0;
  }
}
[[gnu::target_clones("avx2", "default")]] void deinterleave(const double* v, std::size_t n, double* x) {
  const std::size_t h = n / 2;
  for (std::size_t t = 0; t < h; ++t) {
    x[2 * t] = v[t];
    x[2 * t + 1] = v[n - 1 - t];
  }
}

}  // namespace

MOCARC_CLONES void inverse_dct(std::span<const double> coef, std::size_t n_nonzero, std::span<double> x) {
  const std::size_t n = x.size();
  if (n == 0) return;
  const std::size_t K = std::min(n_nonzero, n);  // coef[k] for k >= K are zero and need not be read
  if (n % 2 == 0) {
    // The inverse of forward_dct's even path: with C_0 = X_0 sqrt(1/N), C_k = X_k sqrt(1/(2N)) (so that the
    // unnormalised inverse DCT-II of C is x), V_k = exp(i pi k / 2N) (C_k - i C_{N-k}), C_N = 0; v = the
    // unnormalised c2r of V_0..V_{N/2}; x_{2t} = v_t, x_{2t+1} = v_{N-1-t}.
    const EvenPlan& e = even_plan(n, false);
    double* v = t_real.get(n + 2);
    fftw_complex* V = t_cplx.get(n / 2 + 1);
    const std::size_t h = n / 2;
    const double s0 = std::sqrt(1.0 / static_cast<double>(n));
    const double sk = std::sqrt(1.0 / (2.0 * static_cast<double>(n)));
    auto C = [&](std::size_t k) { return k < K ? coef[k] * sk : 0.0; };
    V[0][0] = K > 0 ? coef[0] * s0 : 0.0;
    V[0][1] = 0.0;
    const std::size_t lim = std::min(h + 1, std::max<std::size_t>(K, 1));  // below: both terms may be non-zero
    if (K <= h) {
      // The usual case (K below half the block): C_{N-k} = 0 for every k <= N/2, so no term needs a branch and
      // the loops vectorise (callgrind, unpack of choreonet/14 at 1.0 mm: inverse_dct's own instructions 7.1 ->
      // 3.8 M, the whole unpack 194.7 -> 191.0 M, the same output bytes). The same doubles as the general loops
      // below, signed zeros included: there b = -0.0, and x - s * (-0.0) = x + 0.0, y + c * (-0.0) = y, with the
      // table's cos and sin > 0 for 1 <= k <= N/2.
      pre_twiddle(coef.data(), e.cs.data(), e.sn.data(), sk, lim, h, V);
    } else {
      for (std::size_t k = 1; k < lim; ++k) {
        const double a = C(k), b = -C(n - k);
        V[k][0] = e.cs[k] * a - e.sn[k] * b;
        V[k][1] = e.sn[k] * a + e.cs[k] * b;
      }
      for (std::size_t k = lim; k <= h; ++k) {
        const double b = -C(n - k);  // C_k = 0 here
        V[k][0] = -e.sn[k] * b;
        V[k][1] = e.cs[k] * b;
      }
    }
    fftw_execute_dft_c2r(e.c2r, V, v);
    deinterleave(v, n, x.data());
    return;
  }
  double* in = t_in.get(n);
  double* out = t_out.get(n);
  // spec §7.1: x_n = X_0 / sqrt(N) + sqrt(2/N) sum_{k>=1} X_k cos(pi k (n + 1/2) / N);
  // REDFT01 computes y_n = Z_0 + 2 sum_{k>=1} Z_k cos(...), so Z_0 = X_0 / sqrt(N), Z_k = X_k / sqrt(2N).
  const double s0 = std::sqrt(1.0 / static_cast<double>(n));
  const double sk = std::sqrt(1.0 / (2.0 * static_cast<double>(n)));
  in[0] = K > 0 ? coef[0] * s0 : 0.0;
  for (std::size_t k = 1; k < n; ++k) in[k] = k < K ? coef[k] * sk : 0.0;
  fftw_execute_r2r(get_plan(n, FFTW_REDFT01), in, out);
  for (std::size_t i = 0; i < n; ++i) x[i] = out[i];
}

// Fills the samples no valid one pins, the gaps of x (n values) and the frames n..N-1 the transform adds (spec
// §7.1), and extends x to N values. Their values are free (the decoder's are discarded, spec §8), so the encoder
// takes those that minimise ||L x||^2, L the second difference under the DCT-II's own reflecting boundaries
// (x[-1] = x[0], x[N] = x[N - 1]). The DCT diagonalises L, ||L x||^2 = sum_k (4 sin^2(pi k / 2N))^2 X_k^2: the
// fill leaves the least energy in the high frequencies. Linear interpolation with the value held at the ends (the
// fill before; it minimises the first difference instead) left a kink wherever a moving marker's gap began or
// ended, whose spectrum decays as 1/k^2 only. The free samples' system L^T L is pentadiagonal in their order too
// (it couples samples at most two frames apart), positive definite with one sample pinned; a band Cholesky solves
// it. Written by hand: a pentadiagonal solve is not worth a LAPACK dependency. (The fourth difference, ||L^2 x||^2,
// was worse on the 30 recordings and ill-conditioned on long gaps: bench/README.md, twenty-first session.)
void fill_gaps(std::vector<double>& x, std::span<const std::uint8_t> valid, std::size_t N) {
  const std::size_t n = x.size();
  x.resize(N, n > 0 ? x[n - 1] : 0.0);
  auto pinned = [&](std::size_t i) { return i < n && valid[i] != 0; };
  thread_local std::vector<std::size_t> free_at;
  free_at.clear();
  for (std::size_t i = 0; i < N; ++i)
    if (!pinned(i)) free_at.push_back(i);
  const std::size_t m = free_at.size();
  if (m == 0) return;
  if (m == N) {
    std::fill(x.begin(), x.end(), 0.0);
    return;
  }
  constexpr std::size_t w = 2;  // half-bandwidth of L^T L
  auto l = [&](std::size_t r, std::size_t c) {  // L[r][c], |r - c| <= 1
    if (r != c) return 1.0;
    return -2.0 + (r == 0 ? 1.0 : 0.0) + (r + 1 == N ? 1.0 : 0.0);
  };
  auto a = [&](std::size_t i, std::size_t j) {  // (L^T L)[i][j], |i - j| <= 2
    const std::size_t top = std::max(i, j), lo = top == 0 ? 0 : top - 1, hi = std::min({i, j, N - 2}) + 1;
    double sum = 0.0;
    for (std::size_t r = lo; r <= hi; ++r) sum += l(r, i) * l(r, j);
    return sum;
  };
  // M (upper band, M[k * (w + 1) + d] = the entry of free samples k and k + d) and the right-hand side.
  thread_local std::vector<double> M, y;
  M.assign(m * (w + 1), 0.0);
  y.assign(m, 0.0);
  for (std::size_t k = 0; k < m; ++k) {
    const std::size_t i = free_at[k];
    for (std::size_t d = 0; d <= w && k + d < m; ++d)
      if (free_at[k + d] - i <= w) M[k * (w + 1) + d] = a(i, free_at[k + d]);
    double b = 0.0;
    for (std::size_t j = i >= w ? i - w : 0; j <= std::min(N - 1, i + w); ++j)
      if (pinned(j)) b -= a(i, j) * x[j];
    y[k] = b;
  }
  // M = R^T R with R upper triangular in M's place, then R^T z = y and R x = z.
  for (std::size_t k = 0; k < m; ++k) {
    double* rk = &M[k * (w + 1)];
    for (std::size_t c = k >= w ? k - w : 0; c < k; ++c) {
      const double* rc = &M[c * (w + 1)];
      for (std::size_t d = 0; d + (k - c) <= w; ++d) rk[d] -= rc[k - c] * rc[k - c + d];
    }
    rk[0] = std::sqrt(rk[0]);
    for (std::size_t d = 1; d <= w; ++d) rk[d] /= rk[0];
  }
  for (std::size_t k = 0; k < m; ++k) {
    for (std::size_t c = k >= w ? k - w : 0; c < k; ++c) y[k] -= M[c * (w + 1) + (k - c)] * y[c];
    y[k] /= M[k * (w + 1)];
  }
  for (std::size_t k = m; k-- > 0;) {
    for (std::size_t d = 1; d <= w && k + d < m; ++d) y[k] -= M[k * (w + 1) + d] * y[k + d];
    y[k] /= M[k * (w + 1)];
  }
  for (std::size_t k = 0; k < m; ++k) x[free_at[k]] = y[k];
}

}  // namespace mocarc::detail::dct
