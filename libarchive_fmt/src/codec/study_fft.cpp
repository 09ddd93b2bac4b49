// study_fft.cpp: the `study-fft` scheme, the method of the study (docs/STUDY.md "Method"): windowed FFT of
// each channel, windows side by side or overlapping with a raised-cosine crossfade, coefficients kept by power or
// by frequency, the number kept per window chosen as the smallest that meets the target as the decoder rebuilds.
// The byte layout and every formula a decoder needs are in spec/CODEC-study-fft.md; keep the two in step.
#include <fftw3.h>
#include <zstd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <complex>
#include <cstring>
#include <limits>
#include <map>
#include <numbers>
#include <string>
#include <thread>

#include "codec/schemes.hpp"
#include "codec/study_fft.hpp"
#include "core/fftw_planner.hpp"

namespace mocarc::detail {

namespace {

constexpr std::size_t kSegmentSpanFrames = 4096;  // a segment spans about this many frames (brief: "a few thousand")
constexpr std::size_t kMaxWindow = std::size_t{1} << 24;  // sanity bound on parameters read from an archive
constexpr std::uint8_t kFlagFloat64 = 1;              // per-window flag: coefficients stored as float64

// ---------------------------------------------------------------------------------------------------------------
// FFTW plans, one pair per length, created once under the planner mutex with FFTW_ESTIMATE (deterministic: the
// same plan and the same (fftw_malloc) alignment give bit-identical results in encoder and decoder).
struct PlanPair {
  fftw_plan r2c = nullptr;
  fftw_plan c2r = nullptr;
};

class PlanCache {
 public:
  ~PlanCache() {
    for (auto& [n, p] : plans_) {
      fftw_destroy_plan(p.r2c);
      fftw_destroy_plan(p.c2r);
    }
  }
  const PlanPair& get(std::size_t n) {
    std::lock_guard<std::mutex> lock(fftw_planner_mutex());
    auto it = plans_.find(n);
    if (it != plans_.end()) return it->second;
    double* re = fftw_alloc_real(n);
    fftw_complex* cx = fftw_alloc_complex(n / 2 + 1);
    const int ni = static_cast<int>(n);
    PlanPair p;
    p.r2c = fftw_plan_dft_r2c_1d(ni, re, cx, FFTW_ESTIMATE);
    p.c2r = fftw_plan_dft_c2r_1d(ni, cx, re, FFTW_ESTIMATE);
    fftw_free(re);
    fftw_free(cx);
    return plans_.emplace(n, p).first->second;
  }

 private:
  std::map<std::size_t, PlanPair> plans_;
};

PlanCache& plan_cache() {
  static PlanCache cache;
  return cache;
}

// Scratch arrays for one length, allocated with fftw_malloc so that every execution has the plan's alignment.
class FftScratch {
 public:
  explicit FftScratch(std::size_t n)
      : n_(n), plans_(&plan_cache().get(n)), re_(fftw_alloc_real(n)), cx_(fftw_alloc_complex(n / 2 + 1)) {}
  ~FftScratch() {
    fftw_free(re_);
    fftw_free(cx_);
  }
  FftScratch(const FftScratch&) = delete;
  FftScratch& operator=(const FftScratch&) = delete;
  std::size_t bins() const { return n_ / 2 + 1; }

  // F(k) = sum_n f(n) exp(-j 2 pi k n / N), un-normalised (study eq. 1).
  void forward(const double* f, std::vector<std::complex<double>>& spectrum) {
    std::copy(f, f + n_, re_);
    fftw_execute_dft_r2c(plans_->r2c, re_, cx_);
    spectrum.resize(bins());
    for (std::size_t k = 0; k < bins(); ++k) spectrum[k] = {cx_[k][0], cx_[k][1]};
  }
  // Rebuilds y from the kept bins (all others zero): y(n) = c2r(F)(n) / N, like numpy.fft.irfft.
  void inverse(const std::uint32_t* bins_kept, const std::complex<double>* coefs, std::size_t k, bool implicit_bins,
               double* y) {
    std::memset(cx_, 0, sizeof(fftw_complex) * bins());
    for (std::size_t i = 0; i < k; ++i) {
      const std::size_t b = implicit_bins ? i : bins_kept[i];
      cx_[b][0] = coefs[i].real();
      cx_[b][1] = coefs[i].imag();
    }
    fftw_execute_dft_c2r(plans_->c2r, cx_, re_);
    const double nd = static_cast<double>(n_);
    for (std::size_t i = 0; i < n_; ++i) y[i] = re_[i] / nd;
  }

 private:
  std::size_t n_;
  const PlanPair* plans_;
  double* re_;
  fftw_complex* cx_;
};

// ---------------------------------------------------------------------------------------------------------------
// Little-endian byte writing and bounded reading (spec "Segment layout").
void put_u32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void put_u64(std::vector<std::uint8_t>& out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

class Reader {
 public:
  Reader(const std::uint8_t* p, std::size_t n) : p_(p), n_(n) {}
  bool u8(std::uint8_t& v) {
    if (n_ - pos_ < 1) return false;
    v = p_[pos_++];
    return true;
  }
  bool u32(std::uint32_t& v) {
    if (n_ - pos_ < 4) return false;
    v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p_[pos_ + static_cast<std::size_t>(i)]) << (8 * i);
    pos_ += 4;
    return true;
  }
  bool u64(std::uint64_t& v) {
    if (n_ - pos_ < 8) return false;
    v = 0;
    for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p_[pos_ + static_cast<std::size_t>(i)]) << (8 * i);
    pos_ += 8;
    return true;
  }
  std::size_t remaining() const { return n_ - pos_; }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
  std::size_t pos_ = 0;
};

// One window's kept coefficients, exactly as stored (coefficients already rounded to the stored type).
struct WindowCode {
  bool float64 = false;
  std::vector<std::uint32_t> bins;            // ascending; empty for frequency selection (bins 0..k-1)
  std::vector<std::complex<double>> coefs;    // k values, in the order of `bins`
  std::size_t k() const { return coefs.size(); }
};

// The value a window's coefficient has once stored (float32 unless the window is promoted to float64), as the
// decoder reads it back. Through volatile floats: GCC 12.2 at -O2 with -fsanitize=address drops this double ->
// float -> double round trip (plain casts, std::complex<float>, even std::bit_cast through uint32 all come back
// unrounded: checked on a 10-line program), so the sanitizer build's encoder checked unrounded coefficients that
// pack_segment then stored rounded, and its decode missed tiny targets by float32 rounding (3e-5 for 1e-9).
std::complex<double> stored_value(std::complex<double> c, bool float64) {
  if (float64) return c;
  volatile float re = static_cast<float>(c.real()), im = static_cast<float>(c.imag());
  return {static_cast<double>(re), static_cast<double>(im)};
}

// ---------------------------------------------------------------------------------------------------------------
// Blend: one precomputed ramp per geometry so that encoder and decoder use the very same doubles.
class Blend {
 public:
  explicit Blend(const StudyFftGeometry& g) : g_(g), ramp_(g.overlap) {
    for (std::size_t t = 0; t < g.overlap; ++t)
      ramp_[t] = 0.5 - 0.5 * std::cos(std::numbers::pi * (static_cast<double>(t) + 0.5) / static_cast<double>(g.overlap));
  }
  double taper(std::size_t j, std::size_t t) const {
    double w = 1.0;
    if (g_.overlap == 0) return w;
    if (j > 0 && t < g_.overlap) w *= ramp_[t];
    if (j + 1 < g_.n_windows && t >= g_.window - g_.overlap) w *= ramp_[g_.window - 1 - t];
    return w;
  }

 private:
  const StudyFftGeometry& g_;
  std::vector<double> ramp_;
};

// Sum of tapers at every frame in [begin, end), accumulated in ascending window order (the decoder's order).
std::vector<double> taper_sums(const StudyFftGeometry& g, const Blend& blend, std::size_t begin, std::size_t end) {
  std::vector<double> den(end - begin, 0.0);
  if (begin >= end) return den;
  const std::size_t j0 = g.first_window_ending_after(begin), j1 = g.first_window_starting_at_or_after(end);
  for (std::size_t j = j0; j < j1; ++j) {
    const std::size_t s = g.start(j);
    const std::size_t a = std::max(s, begin), b = std::min(s + g.window, end);
    for (std::size_t f = a; f < b; ++f) den[f - begin] += blend.taper(j, f - s);
  }
  return den;
}

// ---------------------------------------------------------------------------------------------------------------
// Segment bytes: header (first window, count) then per window k, flags, [bins], coefficients; one zstd frame.
Result<std::vector<std::uint8_t>> pack_segment(ZSTD_CCtx* cctx, std::size_t first_window,
                                               const std::vector<WindowCode>& codes, std::size_t begin,
                                               std::size_t end, bool power) {
  std::vector<std::uint8_t> raw;
  put_u32(raw, static_cast<std::uint32_t>(first_window));
  put_u32(raw, static_cast<std::uint32_t>(end - begin));
  for (std::size_t j = begin; j < end; ++j) {
    const WindowCode& w = codes[j];
    put_u32(raw, static_cast<std::uint32_t>(w.k()));
    raw.push_back(w.float64 ? kFlagFloat64 : 0);
    if (power)
      for (std::uint32_t b : w.bins) put_u32(raw, b);
    for (const auto& c : w.coefs) {
      if (w.float64) {
        put_u64(raw, std::bit_cast<std::uint64_t>(c.real()));
        put_u64(raw, std::bit_cast<std::uint64_t>(c.imag()));
      } else {
        put_u32(raw, std::bit_cast<std::uint32_t>(static_cast<float>(c.real())));
        put_u32(raw, std::bit_cast<std::uint32_t>(static_cast<float>(c.imag())));
      }
    }
  }
  std::vector<std::uint8_t> out(ZSTD_compressBound(raw.size()));
  const std::size_t r = ZSTD_compress2(cctx, out.data(), out.size(), raw.data(), raw.size());
  if (ZSTD_isError(r)) return input_error(std::string("study-fft: zstd compression failed: ") + ZSTD_getErrorName(r));
  out.resize(r);
  return out;
}

Result<std::vector<WindowCode>> unpack_segment(const std::vector<std::uint8_t>& bytes, std::size_t channel,
                                               std::size_t block, std::size_t first_window, std::size_t count,
                                               std::size_t n_bins, bool power) {
  const std::string where = "study-fft segment (channel " + std::to_string(channel) + ", block " +
                            std::to_string(block) + ")";
  const unsigned long long declared = ZSTD_getFrameContentSize(bytes.data(), bytes.size());
  if (declared == ZSTD_CONTENTSIZE_ERROR || declared == ZSTD_CONTENTSIZE_UNKNOWN)
    return verification_error(where + " is not a zstd frame with a declared size: the archive is damaged.");
  // Largest possible content: header + every window with every bin as float64 and an index.
  const unsigned long long limit = 8ull + count * (5ull + n_bins * (4ull + 16ull));
  if (declared > limit)
    return verification_error(where + " declares " + std::to_string(declared) + " bytes, more than the " +
                              std::to_string(limit) + " its windows can hold: the archive is damaged.");
  std::vector<std::uint8_t> raw(static_cast<std::size_t>(declared));
  const std::size_t got = ZSTD_decompress(raw.data(), raw.size(), bytes.data(), bytes.size());
  if (ZSTD_isError(got) || got != raw.size())
    return verification_error(where + " does not decompress (" +
                              std::string(ZSTD_isError(got) ? ZSTD_getErrorName(got) : "size mismatch") +
                              "): the archive is damaged.");
  Reader rd(raw.data(), raw.size());
  std::uint32_t first = 0, n = 0;
  if (!rd.u32(first) || !rd.u32(n) || first != first_window || n != count)
    return verification_error(where + " has a wrong header (first window or count): the archive is damaged.");
  std::vector<WindowCode> codes(count);
  for (std::size_t i = 0; i < count; ++i) {
    std::uint32_t k = 0;
    std::uint8_t flags = 0;
    if (!rd.u32(k) || !rd.u8(flags) || k > n_bins || (flags & ~kFlagFloat64) != 0)
      return verification_error(where + ", window " + std::to_string(first_window + i) +
                                ": bad count or flags: the archive is damaged.");
    WindowCode& w = codes[i];
    w.float64 = (flags & kFlagFloat64) != 0;
    const std::size_t need = std::size_t{k} * ((power ? 4u : 0u) + (w.float64 ? 16u : 8u));
    if (rd.remaining() < need)
      return verification_error(where + ", window " + std::to_string(first_window + i) +
                                ": coefficients run past the end of the segment: the archive is damaged.");
    if (power) {
      w.bins.resize(k);
      for (std::uint32_t t = 0; t < k; ++t) {
        if (!rd.u32(w.bins[t]) || w.bins[t] >= n_bins || (t > 0 && w.bins[t] <= w.bins[t - 1]))
          return verification_error(where + ", window " + std::to_string(first_window + i) +
                                    ": bin indices not strictly increasing below N/2+1: the archive is damaged.");
      }
    }
    w.coefs.resize(k);
    for (std::uint32_t t = 0; t < k; ++t) {
      double re = 0, im = 0;
      if (w.float64) {
        std::uint64_t a = 0, b = 0;
        (void)rd.u64(a);
        (void)rd.u64(b);
        re = std::bit_cast<double>(a);
        im = std::bit_cast<double>(b);
      } else {
        std::uint32_t a = 0, b = 0;
        (void)rd.u32(a);
        (void)rd.u32(b);
        re = static_cast<double>(std::bit_cast<float>(a));
        im = static_cast<double>(std::bit_cast<float>(b));
      }
      if (!std::isfinite(re) || !std::isfinite(im))
        return verification_error(where + ", window " + std::to_string(first_window + i) +
                                  ": a coefficient is not finite: the archive is damaged.");
      w.coefs[t] = {re, im};
    }
  }
  if (rd.remaining() != 0)
    return verification_error(where + " has " + std::to_string(rd.remaining()) +
                              " trailing bytes: the archive is damaged.");
  return codes;
}

// ---------------------------------------------------------------------------------------------------------------
// Geometry read back from an archive's parameters, every value checked (the parameters may be damaged too).
Result<StudyFftGeometry> geometry_from_layout(const EncodedLayout& L, bool* power) {
  auto window = param_int(L.params, "window");
  auto overlap = param_int(L.params, "overlap");
  auto hop = param_int(L.params, "hop");
  auto wps = param_int(L.params, "windows_per_segment");
  auto select = param_string(L.params, "select");
  auto blend = param_string(L.params, "blend");
  auto ctype = param_string(L.params, "coefficient_type");
  if (!window) return window.error();
  if (!overlap) return overlap.error();
  if (!hop) return hop.error();
  if (!wps) return wps.error();
  if (!select) return select.error();
  if (!blend) return blend.error();
  if (!ctype) return ctype.error();
  if (*select != "power" && *select != "frequency")
    return verification_error("study-fft parameter 'select' is '" + *select + "', not power or frequency.");
  if (*blend != "raised-cosine")
    return verification_error("study-fft parameter 'blend' is '" + *blend + "', not raised-cosine.");
  if (*ctype != "float32")
    return verification_error("study-fft parameter 'coefficient_type' is '" + *ctype + "', not float32.");
  *power = (*select == "power");
  if (L.n_frames == 0) {
    StudyFftGeometry g;
    if (L.n_blocks != 0) return verification_error("study-fft: an empty series has no segments.");
    return g;
  }
  if (*window < 1 || static_cast<std::uint64_t>(*window) > std::min<std::uint64_t>(L.n_frames, kMaxWindow) ||
      *overlap < 0 || *overlap >= *window || *hop != *window - *overlap || *wps < 1 ||
      static_cast<std::uint64_t>(*wps) > kMaxWindow)
    return verification_error("study-fft parameters window/overlap/hop/windows_per_segment are inconsistent.");
  auto g = study_fft_geometry(L.n_frames, static_cast<std::size_t>(*window), static_cast<std::size_t>(*overlap),
                              static_cast<std::size_t>(*wps));
  if (!g) return verification_error("study-fft parameters are inconsistent: " + g.error().message);
  if (g->window != static_cast<std::size_t>(*window) || g->overlap != static_cast<std::size_t>(*overlap) ||
      g->block_frames != L.block_frames || g->n_blocks != L.n_blocks)
    return verification_error("study-fft parameters do not match the layout (block_frames, n_blocks).");
  return g;
}

// ---------------------------------------------------------------------------------------------------------------
// Encoder of one channel.
struct ChannelJob {
  const ChannelSet* cs;
  const EncodeOptions* opt;
  const StudyFftTuning* tuning;
  const StudyFftGeometry* g;
  const Blend* blend;
  const std::vector<double>* den;  // taper sums over the whole series
};

// Gaps filled before the transform so that they do not ring: linear between the valid neighbours, constant at
// the ends (gaps are never counted in errors; ARCHITECTURE.md). Returns false if the channel has no valid sample.
bool fill_gaps(const ChannelSet& cs, std::size_t c, std::vector<double>& f) {
  const std::size_t n = cs.n_frames;
  f.assign(n, 0.0);
  std::size_t prev = n;  // last valid frame seen (n = none yet)
  for (std::size_t i = 0; i < n; ++i) {
    if (!cs.is_valid(c, i)) continue;
    f[i] = cs.value(c, i);
    if (prev == n) {
      for (std::size_t t = 0; t < i; ++t) f[t] = f[i];
    } else {
      for (std::size_t t = prev + 1; t < i; ++t) {
        const double a = static_cast<double>(t - prev) / static_cast<double>(i - prev);
        f[t] = f[prev] + a * (f[i] - f[prev]);
      }
    }
    prev = i;
  }
  if (prev == n) return false;
  for (std::size_t t = prev + 1; t < n; ++t) f[t] = f[prev];
  return true;
}

// Encodes every window of channel c; factor[j] (<= 1) tightens window j's bound (used when the blended decode
// misses the target by rounding, see study_fft_encode).
Result<std::vector<WindowCode>> encode_channel(const ChannelJob& job, std::size_t c, const std::vector<double>& factor,
                                               FftScratch& fft) {
  const ChannelSet& cs = *job.cs;
  const StudyFftGeometry& g = *job.g;
  const std::size_t N = g.window, M = N / 2 + 1;
  const bool power = job.opt->select == Selection::power;
  const bool rate = job.opt->target.kind == TargetKind::max_error_rate;
  std::vector<WindowCode> codes(g.n_windows);
  std::vector<double> f;
  if (!fill_gaps(cs, c, f)) return codes;  // all gaps: zeros, nothing stored

  std::vector<std::complex<double>> F;
  std::vector<std::uint32_t> order(M), kept;
  std::vector<std::complex<double>> coefs;
  std::vector<double> y(N), wnorm(N);
  for (std::size_t j = 0; j < g.n_windows; ++j) {
    const std::size_t s = g.start(j);
    std::size_t n_valid = 0;
    double wsum = 0;
    for (std::size_t t = 0; t < N; ++t) {
      wnorm[t] = job.blend->taper(j, t) / (*job.den)[s + t];
      if (cs.is_valid(c, s + t)) {
        ++n_valid;
        // Eq. 2 is undefined where the coordinate is exactly 0: such samples are left out of the rate
        // (spec/FORMAT.md §3.6), so they are left out of its weight too.
        if (cs.value(c, s + t) != 0) wsum += wnorm[t];
      }
    }
    if (n_valid == 0) continue;  // nothing to guarantee: k = 0
    fft.forward(f.data() + s, F);
    for (std::uint32_t i = 0; i < M; ++i) order[i] = i;
    if (power)  // largest |F(k)|^2 first, ties to the lower bin (docs/STUDY.md "Reduction")
      std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
        return std::norm(F[a]) > std::norm(F[b]);
      });

    // Builds the k-coefficient code exactly as it will be stored and rebuilds it as the decoder does.
    auto build = [&](std::size_t k, bool f64) {
      kept.assign(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(k));
      if (power) std::sort(kept.begin(), kept.end());
      coefs.resize(k);
      for (std::size_t i = 0; i < k; ++i) coefs[i] = stored_value(F[kept[i]], f64);
      fft.inverse(kept.data(), coefs.data(), k, false, y.data());
    };
    const double bound = job.opt->target.value * factor[j];
    // Max-abs: every valid sample of the span within the bound; the blend is a convex combination of window
    // rebuilds, so the blended error is within it too. Rate (study eq. 2): the blend-weighted sum over the span,
    // sum_f w_j(f) |y_j - x| / |x| <= bound * sum_f w_j(f); summing over windows and using sum_j w_j(f) = 1,
    // the channel's sum of |f' - f| / |f| is <= bound * (valid samples), i.e. the channel rate is <= bound.
    auto passes = [&](std::size_t k, bool f64) {
      build(k, f64);
      if (job.tuning->fixed_k) return true;
      double acc = 0;
      for (std::size_t t = 0; t < N; ++t) {
        if (!cs.is_valid(c, s + t)) continue;
        const double x = cs.value(c, s + t), e = std::fabs(y[t] - x);
        if (!rate) {
          if (!(e <= bound)) return false;
        } else {
          if (x != 0) acc += wnorm[t] * e / std::fabs(x);
        }
      }
      return !rate || acc <= bound * wsum;
    };

    std::size_t k_found = M + 1;
    bool f64 = false;
    if (job.tuning->fixed_k) {
      k_found = std::min(*job.tuning->fixed_k, M);
    } else if (passes(0, false)) {
      k_found = 0;
    } else {
      // Galloping search then bisection: the error is not strictly monotone in k, so the k found is the
      // smallest in the bracket the bisection explored that passes, and it is always verified (the last
      // passing build is rebuilt below). Costs about 2 log2(M) transforms per window.
      for (int pass = 0; pass < 2 && k_found > M; ++pass) {
        f64 = (pass == 1);
        std::size_t lo = 0, hi = 1;
        bool ok = false;
        for (;;) {
          hi = std::min(hi, M);
          if (passes(hi, f64)) {
            ok = true;
            break;
          }
          lo = hi;
          if (hi == M) break;
          hi *= 2;
        }
        if (!ok) continue;  // float32 cannot meet it: try float64 (tiny bounds)
        while (hi - lo > 1) {
          const std::size_t mid = lo + (hi - lo) / 2;
          if (passes(mid, f64)) hi = mid;
          else lo = mid;
        }
        k_found = hi;
      }
      if (k_found > M)
        return input_error("study-fft: channel " + std::to_string(c) + ", window at frame " + std::to_string(s) +
                           " cannot meet the target " + std::to_string(job.opt->target.value) +
                           " even with all " + std::to_string(M) +
                           " coefficients in float64 (rounding, or an error rate at a coordinate of exactly 0).");
    }
    build(k_found, f64);
    WindowCode& w = codes[j];
    w.float64 = f64 && k_found > 0;
    if (power) w.bins = kept;
    w.coefs = coefs;
  }
  return codes;
}

Result<std::vector<std::vector<std::uint8_t>>> pack_channel(const StudyFftGeometry& g, const std::vector<WindowCode>& codes,
                                                            bool power, ZSTD_CCtx* cctx) {
  std::vector<std::vector<std::uint8_t>> segs(g.n_blocks);
  for (std::size_t b = 0; b < g.n_blocks; ++b) {
    const std::size_t j0 = g.first_window_starting_at_or_after(b * g.block_frames);
    const std::size_t j1 = g.first_window_starting_at_or_after((b + 1) * g.block_frames);
    auto s = pack_segment(cctx, j0, codes, j0, j1, power);
    if (!s) return s.error();
    segs[b] = std::move(*s);
  }
  return segs;
}

// Runs fn(c) for every channel in `which` on `threads` workers; the first error wins.
Status for_channels(const std::vector<std::size_t>& which, unsigned threads,
                    const std::function<Status(std::size_t, ZSTD_CCtx*, FftScratch&)>& fn, std::size_t N, int level) {
  std::atomic<std::size_t> next{0};
  std::vector<Status> results(which.size());
  auto worker = [&]() {
    ZSTD_CCtx* cctx = ZSTD_createCCtx();
    ZSTD_CCtx_setParameter(cctx, ZSTD_c_compressionLevel, level);
    ZSTD_CCtx_setParameter(cctx, ZSTD_c_checksumFlag, 1);  // damaged bytes are caught by the frame checksum
    FftScratch fft(std::max<std::size_t>(N, 1));
    for (std::size_t i; (i = next.fetch_add(1)) < which.size();) results[i] = fn(which[i], cctx, fft);
    ZSTD_freeCCtx(cctx);
  };
  const unsigned n = std::max(1u, std::min<unsigned>(threads, static_cast<unsigned>(which.size())));
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < n; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  for (auto& r : results)
    if (!r) return r;
  return {};
}

class StudyFftScheme final : public Scheme {
 public:
  std::string_view name() const override { return kStudyScheme; }
  Result<EncodedSet> encode(const ChannelSet& channels, const EncodeOptions& options) const override {
    return study_fft_encode(channels, options, StudyFftTuning{});
  }
  std::pair<std::size_t, std::size_t> blocks_needed(const EncodedLayout& layout, std::size_t frame_begin,
                                                    std::size_t frame_end) const override;
  Status decode(const EncodedLayout& layout, const SegmentFetcher& fetch, const DecodeRequest& request,
                std::span<double> out) const override;
};

std::pair<std::size_t, std::size_t> StudyFftScheme::blocks_needed(const EncodedLayout& L, std::size_t fb,
                                                                  std::size_t fe) const {
  if (L.n_blocks == 0 || L.block_frames == 0) return {0, 0};
  bool power = false;
  auto g = geometry_from_layout(L, &power);
  fe = std::min(fe, L.n_frames);
  if (!g || fb >= fe) return {0, 0};
  // Windows covering [fb, fe) start in [first window ending after fb, last window starting before fe]; with
  // overlap the first one may start in the previous block.
  const std::size_t j0 = g->first_window_ending_after(fb), j1 = g->first_window_starting_at_or_after(fe);
  if (j0 >= j1) return {0, 0};
  return {g->start(j0) / g->block_frames, g->start(j1 - 1) / g->block_frames};
}

Status StudyFftScheme::decode(const EncodedLayout& L, const SegmentFetcher& fetch, const DecodeRequest& req,
                              std::span<double> out) const {
  if (L.scheme != kStudyScheme) return verification_error("study-fft asked to decode scheme '" + L.scheme + "'.");
  if (req.frame_begin > req.frame_end || req.frame_end > L.n_frames)
    return usage_error("study-fft: frame range [" + std::to_string(req.frame_begin) + ", " +
                       std::to_string(req.frame_end) + ") is outside the " + std::to_string(L.n_frames) + " frames.");
  const std::size_t len = req.frame_end - req.frame_begin;
  if (out.size() < req.channels.size() * len) return usage_error("study-fft: output buffer too small.");
  for (std::size_t c : req.channels)
    if (c >= L.n_channels) return usage_error("study-fft: channel " + std::to_string(c) + " does not exist.");
  bool power = false;
  auto gr = geometry_from_layout(L, &power);
  if (!gr) return gr.error();
  const StudyFftGeometry& g = *gr;
  if (len == 0) return {};
  const Blend blend(g);
  const std::vector<double> den = taper_sums(g, blend, req.frame_begin, req.frame_end);
  const std::size_t j0 = g.first_window_ending_after(req.frame_begin);
  const std::size_t j1 = g.first_window_starting_at_or_after(req.frame_end);
  const std::size_t b0 = g.start(j0) / g.block_frames, b1 = g.start(j1 - 1) / g.block_frames;
  FftScratch fft(g.window);
  std::vector<double> y(g.window), acc(len);
  for (std::size_t i = 0; i < req.channels.size(); ++i) {
    const std::size_t c = req.channels[i];
    std::fill(acc.begin(), acc.end(), 0.0);
    for (std::size_t b = b0; b <= b1; ++b) {
      auto bytes = fetch(c, b);
      if (!bytes) return bytes.error();
      const std::size_t w0 = g.first_window_starting_at_or_after(b * g.block_frames);
      const std::size_t w1 = g.first_window_starting_at_or_after((b + 1) * g.block_frames);
      auto codes = unpack_segment(*bytes, c, b, w0, w1 - w0, g.window / 2 + 1, power);
      if (!codes) return codes.error();
      // Ascending window order, as taper_sums and the encoder: full and partial decodes are bit-identical.
      for (std::size_t j = std::max(w0, j0); j < std::min(w1, j1); ++j) {
        const WindowCode& w = (*codes)[j - w0];
        const std::size_t s = g.start(j);
        fft.inverse(w.bins.data(), w.coefs.data(), w.k(), !power, y.data());
        const std::size_t a = std::max(s, req.frame_begin), e = std::min(s + g.window, req.frame_end);
        for (std::size_t f = a; f < e; ++f) acc[f - req.frame_begin] += blend.taper(j, f - s) * y[f - s];
      }
    }
    for (std::size_t t = 0; t < len; ++t) out[i * len + t] = acc[t] / den[t];
  }
  return {};
}

const StudyFftScheme& the_scheme() {
  static const StudyFftScheme s;
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
std::size_t StudyFftGeometry::first_window_starting_at_or_after(std::size_t frame) const {
  std::size_t lo = 0, hi = n_windows;  // starts are non-decreasing in j
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (start(mid) < frame) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

std::size_t StudyFftGeometry::first_window_ending_after(std::size_t frame) const {
  std::size_t lo = 0, hi = n_windows;
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (start(mid) + window <= frame) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

Result<StudyFftGeometry> study_fft_geometry(std::size_t n, std::size_t window, std::size_t overlap,
                                            std::size_t windows_per_segment) {
  if (window < 1 || window > kMaxWindow)
    return usage_error("study-fft: window must be between 1 and " + std::to_string(kMaxWindow) + " frames.");
  if (overlap >= window)
    return usage_error("study-fft: overlap (" + std::to_string(overlap) + ") must be smaller than the window (" +
                       std::to_string(window) + ").");
  StudyFftGeometry g;
  g.n = n;
  if (n == 0) return g;
  if (n <= window) {  // a series no longer than the window: one window of the series' length
    g.window = n;
    g.overlap = 0;
    g.hop = n;
    g.n_windows = 1;
  } else {
    g.window = window;
    g.overlap = overlap;
    g.hop = window - overlap;
    g.n_windows = 1 + (n - window + g.hop - 1) / g.hop;  // last window aligned to end at frame n
  }
  g.windows_per_segment =
      windows_per_segment ? windows_per_segment : std::max<std::size_t>(1, (kSegmentSpanFrames + g.hop - 1) / g.hop);
  g.block_frames = g.hop * g.windows_per_segment;
  g.n_blocks = (n + g.block_frames - 1) / g.block_frames;
  return g;
}

double study_fft_taper(const StudyFftGeometry& g, std::size_t j, std::size_t t) { return Blend(g).taper(j, t); }

Result<EncodedSet> study_fft_encode(const ChannelSet& cs, const EncodeOptions& opt, const StudyFftTuning& tuning) {
  if (!tuning.fixed_k && !(opt.target.value > 0 && std::isfinite(opt.target.value)))
    return usage_error("study-fft: the target must be a positive finite number, not " +
                       std::to_string(opt.target.value) + ".");
  if (cs.x.size() != cs.n_frames * cs.n_channels || cs.valid.size() != cs.x.size())
    return input_error("study-fft: channel arrays do not match n_frames x n_channels.");
  for (std::size_t i = 0; i < cs.x.size(); ++i)
    if (cs.valid[i] && !std::isfinite(cs.x[i]))
      return input_error("study-fft: channel " + std::to_string(i / std::max<std::size_t>(cs.n_frames, 1)) +
                         " has a non-finite valid sample.");
  auto gr = study_fft_geometry(cs.n_frames, opt.window, opt.overlap, tuning.windows_per_segment);
  if (!gr) return gr.error();
  const StudyFftGeometry& g = *gr;
  const bool power = opt.select == Selection::power;

  EncodedSet set;
  EncodedLayout& L = set.layout;
  L.scheme = std::string(kStudyScheme);
  L.n_frames = cs.n_frames;
  L.n_channels = cs.n_channels;
  L.block_frames = g.block_frames;
  L.n_blocks = g.n_blocks;
  L.params = {
      {"window", static_cast<std::int64_t>(g.window)},
      {"overlap", static_cast<std::int64_t>(g.overlap)},
      {"hop", static_cast<std::int64_t>(g.hop)},
      {"n_windows", static_cast<std::int64_t>(g.n_windows)},
      {"requested_window", static_cast<std::int64_t>(opt.window)},
      {"select", std::string(power ? "power" : "frequency")},
      {"windows_per_segment", static_cast<std::int64_t>(g.windows_per_segment)},
      {"coefficient_type", std::string("float32")},  // per-window flag promotes a window to float64
      {"blend", std::string("raised-cosine")},
      {"last_window", std::string("aligned-to-end")},
      {"fft", std::string("r2c-unnormalised/c2r-divide-by-N")},
      {"segment_format", std::int64_t{1}},
      {"zstd_level", std::int64_t{tuning.zstd_level}},
      {"target_kind", std::string(opt.target.kind == TargetKind::max_abs_error ? "max_abs_error" : "max_error_rate")},
      {"target_value", opt.target.value},
  };
  set.max_abs_error.assign(cs.n_channels, 0.0);
  set.error_rate.assign(cs.n_channels, 0.0);
  set.segments.resize(cs.n_channels * g.n_blocks);
  if (cs.n_frames == 0 || cs.n_channels == 0) return set;

  const Blend blend(g);
  const std::vector<double> den = taper_sums(g, blend, 0, g.n);
  ChannelJob job{&cs, &opt, &tuning, &g, &blend, &den};
  std::vector<std::vector<WindowCode>> codes(cs.n_channels);
  std::vector<std::vector<double>> factor(cs.n_channels, std::vector<double>(g.n_windows, 1.0));

  auto run = [&](const std::vector<std::size_t>& which) -> Status {
    return for_channels(
        which, opt.threads,
        [&](std::size_t c, ZSTD_CCtx* cctx, FftScratch& fft) -> Status {
          auto r = encode_channel(job, c, factor[c], fft);
          if (!r) return r.error();
          codes[c] = std::move(*r);
          auto segs = pack_channel(g, codes[c], power, cctx);
          if (!segs) return segs.error();
          for (std::size_t b = 0; b < g.n_blocks; ++b) set.segments[c * g.n_blocks + b] = std::move((*segs)[b]);
          return {};
        },
        g.window, tuning.zstd_level);
  };
  std::vector<std::size_t> all(cs.n_channels);
  for (std::size_t c = 0; c < cs.n_channels; ++c) all[c] = c;
  MOCARC_TRY(run(all));

  // The guarantee is checked on the real decode path. A miss can only come from rounding in the blend (a few
  // ulps over a bound met with equality); the offending windows (max-abs) or all windows of the channel (rate)
  // get a tighter internal bound and are encoded again.
  static constexpr double kTighten[] = {1 - 1e-12, 1 - 1e-9, 1 - 1e-6, 1 - 1e-3, 0.9};
  for (std::size_t round = 0;; ++round) {
    auto decoded = decode_all(the_scheme(), set, opt.threads);
    if (!decoded) return decoded.error();
    const ChannelErrors e = measure_errors(cs, *decoded);
    set.max_abs_error = e.max_abs_error;
    set.error_rate = e.error_rate;
    if (tuning.fixed_k) break;
    std::vector<std::size_t> redo;
    for (std::size_t c = 0; c < cs.n_channels; ++c) {
      const bool abs_kind = opt.target.kind == TargetKind::max_abs_error;
      const double got = abs_kind ? e.max_abs_error[c] : e.error_rate[c];
      if (got <= opt.target.value) continue;
      if (round >= std::size(kTighten))
        return input_error("study-fft: channel " + std::to_string(c) + " misses the target " +
                           std::to_string(opt.target.value) + " after decoding (" + std::to_string(got) +
                           ") even after tightening the window bounds.");
      redo.push_back(c);
      for (std::size_t j = 0; j < g.n_windows; ++j) {
        bool offends = !abs_kind;
        for (std::size_t f = g.start(j); abs_kind && f < g.start(j) + g.window; ++f)
          if (cs.is_valid(c, f) && std::fabs((*decoded)[c * g.n + f] - cs.value(c, f)) > opt.target.value) {
            offends = true;
            break;
          }
        if (offends) factor[c][j] = std::min(factor[c][j], kTighten[round]);
      }
    }
    if (redo.empty()) {
      set.decoded = std::move(*decoded);
      break;
    }
    MOCARC_TRY(run(redo));
  }
  set.coefficients_kept = 0;
  for (const auto& ch : codes)
    for (const auto& w : ch) set.coefficients_kept += w.k();
  return set;
}

const Scheme& study_fft_scheme() { return the_scheme(); }

}  // namespace mocarc::detail
