// Codec helpers shared by every scheme: measuring errors, decoding a whole set, reading parameters.
#include <cmath>

#include "mocarc/codec.hpp"

namespace mocarc {

ChannelSet channels_from_recording(const Recording& rec) {
  ChannelSet cs;
  cs.n_frames = rec.n_frames;
  cs.n_channels = rec.n_channels();
  cs.rate_hz = rec.rate_hz;
  cs.x.resize(cs.n_frames * cs.n_channels);
  cs.valid.resize(cs.n_frames * cs.n_channels);
  const std::size_t nm = rec.n_markers();
  for (std::size_t f = 0; f < rec.n_frames; ++f)
    for (std::size_t m = 0; m < nm; ++m)
      for (int a = 0; a < 3; ++a) {
        const std::size_t c = m * 3 + static_cast<std::size_t>(a);
        cs.x[c * cs.n_frames + f] = rec.at(f, m, a);
        cs.valid[c * cs.n_frames + f] = rec.valid[f * nm + m];
      }
  return cs;
}

void store_channels(Recording& rec, std::span<const double> decoded) {
  const std::size_t nm = rec.n_markers(), nf = rec.n_frames;
  for (std::size_t m = 0; m < nm; ++m)
    for (int a = 0; a < 3; ++a) {
      const std::size_t c = m * 3 + static_cast<std::size_t>(a);
      for (std::size_t f = 0; f < nf; ++f)
        rec.at(f, m, a) = rec.valid[f * nm + m] ? decoded[c * nf + f] : std::nan("");
    }
}

Result<std::vector<double>> decode_all(const Scheme& scheme, const EncodedSet& set) {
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
  std::vector<double> out(L.n_channels * L.n_frames);
  MOCARC_TRY(scheme.decode(L, fetch, req, out));
  return out;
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
