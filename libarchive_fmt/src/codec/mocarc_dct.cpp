// mocarc-dct: the default scheme (spec/CODEC-mocarc-dct.md). Per channel and block of frames: orthonormal
// DCT-II, uniform quantisation with a small deadzone, then a sparse correction layer with step 2*bound that
// guarantees |decoded - x| <= bound on every valid sample, all entropy-coded with an adaptive binary range coder.
// Channels are coded independently (no inter-channel prediction: measured to gain < 0.5 %, see bench/README.md),
// so decoding a marker subset reads only that marker's segments.
#include <algorithm>
#include <numeric>
#include <bit>
#include <cmath>
#include <limits>
#include <thread>

#include "codec/mocarc_dct_format.hpp"
#include "codec/schemes.hpp"

namespace mocarc::detail {

namespace {

using namespace dct;

// Encoder choices (not part of the format: any values decode).
constexpr unsigned kStepCodeDefault = kStepCodeBias + 16;  // step = 2 * bound: measured best of 1.5/2/2.5/3 x bound
constexpr double kDeadzone = 0.15;                         // rounding offset towards zero for k >= 1 (0.1-0.2 best)

// Cost model of the cutoff choice (choose_cutoff): estimated bits of a quantized coefficient k >= 1 and of one
// correction. Rough fits to the range coder on the dance files; only the choice of the cutoff depends on them.
constexpr double kBitsZero = 0.5, kBitsOne = 4.5, kBitsLarger = 6.0;
constexpr double kCorrBitsFixed = 2.5, kCorrBitsPerLog = 1.0;

// Chooses the cutoff Kmax (coefficients >= Kmax are coded as zero) that minimises the estimated size of a
// block: coefficient bits below the cutoff + bits of the corrections the dropped and quantized parts cause.
// The L-infinity bound only needs the decoded curve inside the +-bound tube: isolated small high-frequency
// coefficients spread over all n frames move no sample far, yet cost several bits each, so cutting them and
// correcting the few samples that leave the tube is cheaper. The error is modelled as Gaussian with the
// variance of the dropped energy plus the quantization error (orthonormal DCT: energies add), so
// P(|e| > bound) = erfc(bound / sqrt(2 var)). Measured over the dance files (0.5 mm): 2.12 -> 2.04 bits per
// coordinate; an exhaustive search over 7 cutoffs with the real coder reached 2.02 at 7x the encode time.
std::size_t choose_cutoff(std::span<const double> coef, std::span<const std::int64_t> q, double step, double bound,
                          std::size_t n) {
  const std::size_t N = coef.size();
  thread_local std::vector<double> bits, qerr, tail;
  bits.assign(N + 1, 0.0);
  qerr.assign(N + 1, 0.0);
  tail.assign(N + 1, 0.0);
  for (std::size_t k = 0; k < N; ++k) {
    const std::uint64_t a = static_cast<std::uint64_t>(q[k] < 0 ? -q[k] : q[k]);
    const double b = a == 0 ? kBitsZero : a == 1 ? kBitsOne : kBitsLarger + 2.0 * std::log2(static_cast<double>(a));
    const double e = std::fabs(coef[k]) - static_cast<double>(a) * step;
    bits[k + 1] = bits[k] + b;
    qerr[k + 1] = qerr[k] + e * e;
  }
  for (std::size_t k = N; k-- > 0;) tail[k] = tail[k + 1] + coef[k] * coef[k];
  double best = std::numeric_limits<double>::infinity();
  std::size_t best_k = N;
  const double nn = static_cast<double>(n), inv_n = 1.0 / static_cast<double>(N);
  for (std::size_t K = 0;; K += (K < 64 ? 4 : 16)) {
    K = std::min(K, N);
    const double var = (qerr[K] + tail[K]) * inv_n;
    double p = var > 0 ? std::erfc(bound / std::sqrt(2.0 * var)) : 0.0;
    p = std::max(p, 1e-9);
    const double per_corr = kCorrBitsFixed + kCorrBitsPerLog * -std::log2(p) +
                            2.0 * std::max(0.0, std::log2(std::sqrt(var) / (2.0 * bound)));
    const double cost = bits[K] + nn * p * per_corr;
    if (cost < best) {
      best = cost;
      best_k = K;
    }
    if (K == N) break;
  }
  return best_k;
}

// Fills gaps by linear interpolation between valid neighbours (constant before the first / after the last):
// a smooth fill keeps the DCT spectrum compact; the decoder's values there are discarded (spec §8).
void fill_gaps(std::span<double> x, std::span<const std::uint8_t> valid) {
  const std::size_t n = x.size();
  std::size_t prev = n;  // index of the last valid sample, n = none yet
  for (std::size_t i = 0; i < n; ++i) {
    if (!valid[i]) continue;
    if (prev == n) {
      for (std::size_t j = 0; j < i; ++j) x[j] = x[i];
    } else if (i > prev + 1) {
      const double a = x[prev], b = x[i];
      for (std::size_t j = prev + 1; j < i; ++j)
        x[j] = a + (b - a) * static_cast<double>(j - prev) / static_cast<double>(i - prev);
    }
    prev = i;
  }
  if (prev == n) {
    std::fill(x.begin(), x.end(), 0.0);
  } else {
    for (std::size_t j = prev + 1; j < n; ++j) x[j] = x[prev];
  }
}

// Encodes one block: x (gaps filled), valid mask, into bytes whose decode is within `bound_seg` of x on
// valid samples. base_bound and bound_shift give bound_seg exactly as the decoder computes it (spec §3).
// Returns the number of non-zero coefficients kept (the study's count; corrections are not coefficients).
std::size_t encode_block(std::span<const double> x, std::span<const std::uint8_t> valid, double base_bound,
                  unsigned bound_shift, unsigned step_code, std::vector<std::uint8_t>& out) {
  const std::size_t n = x.size();
  if (std::none_of(valid.begin(), valid.end(), [](std::uint8_t v) { return v != 0; })) {
    out.push_back(kAllGapSegment);
    return 0;
  }
  SegmentSymbols s;
  s.bound_shift = bound_shift;
  s.step_code = step_code;
  const double bound = segment_bound(base_bound, bound_shift);
  const double step = segment_step(bound, step_code);
  // spec §7.1: the transform runs over N >= n values; frames n..N-1 continue the last value (discarded).
  const std::size_t N = transform_length(n);
  std::vector<double> xp(x.begin(), x.end()), coef(N), rec(N);
  xp.resize(N, x[n - 1]);
  forward_dct(xp, coef);
  s.coefficients.resize(N);
  for (std::size_t k = 0; k < N; ++k) {
    const double t = std::fabs(coef[k]) / step + (k == 0 ? 0.5 : 0.5 - kDeadzone);
    const double m = std::floor(std::min(t, 4.0e18));
    const std::int64_t q = static_cast<std::int64_t>(m);
    s.coefficients[k] = coef[k] < 0 ? -q : q;
  }
  const std::size_t cutoff = choose_cutoff(coef, s.coefficients, step, bound, n);
  std::size_t K = 0;
  for (std::size_t k = 0; k < cutoff; ++k)
    if (s.coefficients[k] != 0) K = k + 1;
  s.coefficients.resize(K);
  reconstruct(s, base_bound, n, rec);  // the decoder's routine, corrections still empty
  const double corr_step = 2.0 * bound;
  for (std::size_t i = 0; i < n; ++i) {
    if (!valid[i]) continue;
    const double r = x[i] - rec[i];
    if (std::fabs(r) <= bound) continue;
    const double v = std::nearbyint(std::clamp(r / corr_step, -4.0e18, 4.0e18));
    if (v != 0) s.corrections.emplace_back(static_cast<std::uint32_t>(i), static_cast<std::int64_t>(v));
  }
  write_segment(s, n, out);
  return static_cast<std::size_t>(
      std::count_if(s.coefficients.begin(), s.coefficients.end(), [](std::int64_t q) { return q != 0; }));
}

struct ChannelPlan {
  unsigned bound_shift = 0;
  unsigned step_code = kStepCodeDefault;
};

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
  void encode_channel(const ChannelSet& cs, std::size_t c, const EncodedLayout& L, double base_bound,
                      const ChannelPlan& plan, EncodedSet& set, std::vector<std::size_t>& kept) const {
    std::vector<double> x(cs.x.begin() + static_cast<std::ptrdiff_t>(c * cs.n_frames),
                          cs.x.begin() + static_cast<std::ptrdiff_t>((c + 1) * cs.n_frames));
    const std::span<const std::uint8_t> valid(cs.valid.data() + c * cs.n_frames, cs.n_frames);
    for (std::size_t b = 0; b < L.n_blocks; ++b) {
      const std::size_t f0 = b * L.block_frames, f1 = std::min(cs.n_frames, f0 + L.block_frames);
      const std::span<double> xb(x.data() + f0, f1 - f0);
      fill_gaps(xb, valid.subspan(f0, f1 - f0));
      std::vector<std::uint8_t>& seg = set.segments[c * L.n_blocks + b];
      seg.clear();
      kept[c * L.n_blocks + b] =
          encode_block(xb, valid.subspan(f0, f1 - f0), base_bound, plan.bound_shift, plan.step_code, seg);
    }
  }
};

struct LayoutCheck {
  double base_bound = 0;
};

Result<LayoutCheck> check_layout(const EncodedLayout& L) {
  if (L.scheme != kDefaultScheme) return verification_error("codec layout is not mocarc-dct: '" + L.scheme + "'");
  auto version = param_int(L.params, "version");
  if (!version) return version.error();
  if (*version != kFormatVersion)
    return verification_error("mocarc-dct bitstream version " + std::to_string(*version) +
                              " is not supported (this decoder reads version " + std::to_string(kFormatVersion) + " only)");
  auto bound = param_double(L.params, "bound");
  if (!bound) return bound.error();
  if (!(std::isfinite(*bound) && *bound > 0)) return verification_error("mocarc-dct parameter 'bound' is not > 0");
  if (L.block_frames == 0 || L.block_frames > kMaxBlockFrames)
    return verification_error("mocarc-dct block_frames is out of range");
  const std::size_t want = (L.n_frames + L.block_frames - 1) / L.block_frames;
  if (L.n_blocks != want) return verification_error("mocarc-dct n_blocks does not match n_frames / block_frames");
  return LayoutCheck{*bound};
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
  L.block_frames = kDefaultBlockFrames;
  L.n_blocks = (cs.n_frames + L.block_frames - 1) / L.block_frames;
  set.segments.resize(L.n_channels * L.n_blocks);
  std::vector<std::size_t> kept(L.n_channels * L.n_blocks, 0);  // non-zero coefficients per segment

  // Per channel: the largest |x| (float32 margin) and, for error-rate targets, mean(1/|x|).
  std::vector<double> max_abs(cs.n_channels, 0.0), mean_inv(cs.n_channels, 0.0);
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    std::size_t nv = 0;
    for (std::size_t f = 0; f < cs.n_frames; ++f) {
      if (!cs.is_valid(c, f)) continue;
      const double v = cs.value(c, f);
      if (!std::isfinite(v)) return input_error("mocarc-dct: channel " + std::to_string(c) + " has a non-finite valid value");
      max_abs[c] = std::max(max_abs[c], std::fabs(v));
      // Eq. 2 leaves out coordinates of exactly 0, where it is undefined (spec/FORMAT.md §3.6).
      if (v == 0) continue;
      mean_inv[c] += 1.0 / std::fabs(v);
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

  auto run = [&](const std::vector<std::size_t>& chans) {
    const unsigned threads = std::max(1u, std::min<unsigned>(options.threads, static_cast<unsigned>(chans.size())));
    if (threads == 1) {
      for (std::size_t c : chans) encode_channel(cs, c, L, base_bound, plans[c], set, kept);
      return;
    }
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < threads; ++t)
      pool.emplace_back([&, t] {
        for (std::size_t i = t; i < chans.size(); i += threads) encode_channel(cs, chans[i], L, base_bound, plans[chans[i]], set, kept);
      });
    for (auto& th : pool) th.join();
  };
  std::vector<std::size_t> todo(cs.n_channels);
  for (std::size_t c = 0; c < cs.n_channels; ++c) todo[c] = c;
  run(todo);

  // The guarantee (issue: "checked after decoding with exactly the decoder unpack uses"): decode everything
  // through the public decode(), measure, and re-encode offending channels with a finer step.
  for (int attempt = 0;; ++attempt) {
    auto decoded = decode_all(*this, set);
    if (!decoded) return decoded.error();
    ChannelErrors e = measure_errors(cs, *decoded);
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
    for (std::size_t c : todo) plans[c].step_code = plans[c].step_code > 32 ? plans[c].step_code - 32 : 0;
    run(todo);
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
  const auto [b0, b1] = blocks_needed(L, req.frame_begin, req.frame_end);
  std::vector<double> block(transform_length(L.block_frames));
  for (std::size_t i = 0; i < req.channels.size(); ++i) {
    const std::size_t c = req.channels[i];
    if (c >= L.n_channels) return usage_error("mocarc-dct: channel " + std::to_string(c) + " does not exist");
    for (std::size_t b = b0; b <= b1; ++b) {
      const std::size_t f0 = b * L.block_frames, f1 = std::min(L.n_frames, f0 + L.block_frames);
      auto bytes = fetch(c, b);
      if (!bytes) return bytes.error();
      if (block.size() < transform_length(f1 - f0)) block.resize(transform_length(f1 - f0));
      Status st = decode_block(*bytes, chk->base_bound, f1 - f0, block);
      if (!st) {
        return verification_error("mocarc-dct: segment (channel " + std::to_string(c) + ", block " +
                                  std::to_string(b) + "): " + st.error().message);
      }
      const std::size_t a = std::max(f0, req.frame_begin), z = std::min(f1, req.frame_end);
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

}  // namespace mocarc::detail
