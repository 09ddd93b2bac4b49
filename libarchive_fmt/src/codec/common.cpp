// Codec helpers shared by every scheme: measuring errors, decoding a whole set, reading parameters.
#include <algorithm>
#include <cmath>

#include "codec/parallel.hpp"
#include "mocarc/codec.hpp"

namespace mocarc {

// Both conversions transpose frame-major (frame, marker, axis) to channel-major (channel, frame) and back in
// tiles of 64 frames, so that reads and writes stay within a few cache lines per channel (a straight loop
// wrote 123 interleaved streams: 25 ms for choreonet/14's 621k coordinates under load).
constexpr std::size_t kTileFrames = 64;

ChannelSet channels_from_recording(const Recording& rec) {
  ChannelSet cs;
  cs.n_frames = rec.n_frames;
  cs.n_channels = rec.n_channels();
  cs.rate_hz = rec.rate_hz;
  const std::size_t nf = cs.n_frames, nm = rec.n_markers(), nc = cs.n_channels;
  cs.x.resize(nf * nc);
  cs.valid.resize(nf * nc);
  for (std::size_t f0 = 0; f0 < nf; f0 += kTileFrames) {
    const std::size_t f1 = std::min(nf, f0 + kTileFrames);
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t m = c / 3;
      double* x = cs.x.data() + c * nf;
      std::uint8_t* v = cs.valid.data() + c * nf;
      for (std::size_t f = f0; f < f1; ++f) {
        x[f] = rec.xyz[f * nc + c];
        v[f] = rec.valid[f * nm + m];
      }
    }
  }
  return cs;
}

void store_channels(Recording& rec, std::span<const double> decoded) {
  const std::size_t nm = rec.n_markers(), nf = rec.n_frames, nc = 3 * nm;
  const double nan = std::nan("");
  for (std::size_t f0 = 0; f0 < nf; f0 += kTileFrames) {
    const std::size_t f1 = std::min(nf, f0 + kTileFrames);
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t m = c / 3;
      const double* d = decoded.data() + c * nf;
      for (std::size_t f = f0; f < f1; ++f) rec.xyz[f * nc + c] = rec.valid[f * nm + m] ? d[f] : nan;
    }
  }
}

Result<std::vector<double>> decode_all(const Scheme& scheme, const EncodedSet& set, unsigned threads) {
  std::vector<double> out(set.layout.n_channels * set.layout.n_frames);
  MOCARC_TRY(decode_all(scheme, set, out, threads));
  return out;
}

Status decode_all(const Scheme& scheme, const EncodedSet& set, std::span<double> out, unsigned threads) {
  const EncodedLayout& L = set.layout;
  SegmentFetcher fetch = [&](std::size_t c, std::size_t b) -> Result<std::vector<std::uint8_t>> {
    if (c >= L.n_channels || b >= L.n_blocks) return verification_error("segment index out of range");
    return set.segments[c * L.n_blocks + b];
  };
  DecodeRequest req;
  req.channels.resize(L.n_channels);
  for (std::size_t c = 0; c < L.n_channels; ++c) req.channels[c] = c;
  req.frame_begin = 0;
  req.frame_end = L.n_frames;
  return decode_parallel(scheme, L, fetch, req, out, threads);
}

Status decode_parallel(const Scheme& scheme, const EncodedLayout& L, const SegmentFetcher& fetch,
                       const DecodeRequest& req, std::span<double> out, unsigned threads) {
  const std::size_t len = req.frame_end > req.frame_begin ? req.frame_end - req.frame_begin : 0;
  if (out.size() < req.channels.size() * len) return usage_error("decode: output buffer is too small");
  // One thread: the one call, which writes the blocks straight into `out`, instead of parts decoded into a
  // buffer and copied (the same values; mocarc_bench's decode, bench/README.md).
  if (threads <= 1) return scheme.decode(L, fetch, req, out);
  return decode_parallel(scheme, L, fetch, req,
                         [&](std::span<const std::size_t> index, std::size_t f0, std::size_t f1, std::span<const double> v) {
                           const std::size_t n = f1 - f0;
                           for (std::size_t j = 0; j < index.size(); ++j)
                             std::copy(v.begin() + static_cast<std::ptrdiff_t>(j * n), v.begin() + static_cast<std::ptrdiff_t>((j + 1) * n),
                                       out.begin() + static_cast<std::ptrdiff_t>(index[j] * len + (f0 - req.frame_begin)));
                         },
                         threads);
}

Status decode_parallel(const Scheme& scheme, const EncodedLayout& L, const SegmentFetcher& fetch,
                       const DecodeRequest& req, const DecodeSink& sink, unsigned threads) {
  const std::size_t len = req.frame_end > req.frame_begin ? req.frame_end - req.frame_begin : 0;
  if (len == 0) return {};
  if (req.channels.size() < 2 || L.block_frames == 0) {
    std::vector<double> all(req.channels.size() * len);
    MOCARC_TRY(scheme.decode(L, fetch, req, all));
    std::vector<std::size_t> index(req.channels.size());
    for (std::size_t i = 0; i < index.size(); ++i) index[i] = i;
    sink(index, req.frame_begin, req.frame_end, all);
    return {};
  }
  // Parts: (axis, block), run one after the other on one thread. Positions i of req.channels per axis, so that
  // each part's values go back in place.
  struct Part {
    std::vector<std::size_t> index;  // positions in req.channels
    std::size_t f0 = 0, f1 = 0;      // frames [f0, f1) of the request within this block
  };
  std::vector<Part> parts;
  const std::size_t b0 = req.frame_begin / L.block_frames, b1 = (req.frame_end - 1) / L.block_frames;
  for (std::size_t axis = 0; axis < 3; ++axis) {
    std::vector<std::size_t> index;
    for (std::size_t i = 0; i < req.channels.size(); ++i)
      if (req.channels[i] % 3 == axis) index.push_back(i);
    if (index.empty()) continue;
    for (std::size_t b = b0; b <= b1; ++b) {
      Part p;
      p.index = index;
      p.f0 = std::max(req.frame_begin, b * L.block_frames);
      p.f1 = std::min(req.frame_end, (b + 1) * L.block_frames);
      if (p.f0 < p.f1) parts.push_back(std::move(p));
    }
  }
  std::vector<Status> status(parts.size());
  detail::parallel_for(parts.size(), std::max(1u, threads), [&](std::size_t k) {
    thread_local std::vector<double> buf;
    const Part& p = parts[k];
    DecodeRequest sub;
    sub.frame_begin = p.f0;
    sub.frame_end = p.f1;
    for (std::size_t i : p.index) sub.channels.push_back(req.channels[i]);
    buf.resize(sub.channels.size() * (p.f1 - p.f0));
    status[k] = scheme.decode(L, fetch, sub, buf);
    if (status[k]) sink(p.index, p.f0, p.f1, buf);
  });
  for (auto& st : status)
    if (!st) return st;
  return {};
}

ChannelErrors measure_errors(const ChannelSet& channels, std::span<const double> decoded) {
  ChannelErrors e;
  e.max_abs_error.assign(channels.n_channels, 0.0);
  e.error_rate.assign(channels.n_channels, 0.0);
  for (std::size_t c = 0; c < channels.n_channels; ++c) {
    double worst = 0, sum_rate = 0;
    std::size_t n = 0;
    for (std::size_t f = 0; f < channels.n_frames; ++f) {
      if (!channels.is_valid(c, f)) continue;
      const double x = channels.value(c, f), d = decoded[c * channels.n_frames + f];
      const double err = std::fabs(d - x);
      worst = std::max(worst, std::isfinite(err) ? err : INFINITY);
      // Study eq. 2 divides by the coordinate: it is undefined where the coordinate is exactly 0, and such
      // samples are left out of the mean (spec/FORMAT.md §3.6).
      if (x == 0) continue;
      sum_rate += err / std::fabs(x);
      ++n;
    }
    e.max_abs_error[c] = worst;
    e.error_rate[c] = n ? sum_rate / static_cast<double>(n) : 0.0;
  }
  return e;
}

namespace {
const ParamValue* find_param(const Params& params, std::string_view key) {
  for (const auto& [k, v] : params)
    if (k == key) return &v;
  return nullptr;
}
template <class T>
Result<T> param_as(const Params& params, std::string_view key, const char* type) {
  const ParamValue* v = find_param(params, key);
  if (!v) return verification_error("codec parameter '" + std::string(key) + "' is missing");
  if (const T* t = std::get_if<T>(v)) return *t;
  return verification_error("codec parameter '" + std::string(key) + "' is not " + type);
}
}  // namespace

Result<std::int64_t> param_int(const Params& p, std::string_view k) { return param_as<std::int64_t>(p, k, "an integer"); }
Result<double> param_double(const Params& p, std::string_view k) { return param_as<double>(p, k, "a number"); }
Result<std::string> param_string(const Params& p, std::string_view k) { return param_as<std::string>(p, k, "a string"); }

}  // namespace mocarc
