// Orthonormal DCT-II / DCT-III of mocarc-dct (spec/CODEC-mocarc-dct.md §7.1) through FFTW's REDFT10/REDFT01.
// Plans are FFTW_ESTIMATE (no timing, so the same plan every run) and executed single-threaded: the decode is
// deterministic on a given build. The planner is not thread-safe, so plan creation is serialised here.
#include <fftw3.h>

#include <cmath>
#include <map>
#include <mutex>

#include "core/fftw_planner.hpp"
#include <utility>

#include "codec/mocarc_dct_format.hpp"

namespace mocarc::detail::dct {

namespace {

struct AlignedBuffer {
  double* p = nullptr;
  std::size_t n = 0;
  ~AlignedBuffer() {
    if (p) fftw_free(p);
  }
  double* get(std::size_t want) {
    if (want > n) {
      if (p) fftw_free(p);
      p = static_cast<double*>(fftw_malloc(sizeof(double) * want));
      n = want;
    }
    return p;
  }
};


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

}  // namespace

void forward_dct(std::span<const double> x, std::span<double> coef) {
  const std::size_t n = x.size();
  if (n == 0) return;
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
  const std::size_t n = x.size();
  if (n == 0) return;
  double* in = t_in.get(n);
  double* out = t_out.get(n);
  // spec §7.1: x_n = X_0 / sqrt(N) + sqrt(2/N) sum_{k>=1} X_k cos(pi k (n + 1/2) / N);
  // REDFT01 computes y_n = Z_0 + 2 sum_{k>=1} Z_k cos(...), so Z_0 = X_0 / sqrt(N), Z_k = X_k / sqrt(2N).
  const double s0 = std::sqrt(1.0 / static_cast<double>(n));
  const double sk = std::sqrt(1.0 / (2.0 * static_cast<double>(n)));
  in[0] = coef[0] * s0;
  for (std::size_t k = 1; k < n; ++k) in[k] = coef[k] * sk;
  fftw_execute_r2r(get_plan(n, FFTW_REDFT01), in, out);
  for (std::size_t i = 0; i < n; ++i) x[i] = out[i];
}

}  // namespace mocarc::detail::dct
