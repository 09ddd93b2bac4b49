// mocarc_train_init: trains the initial probabilities of the mocarc-dct models (spec/CODEC-mocarc-dct.md
// Appendix A, libarchive_fmt/src/codec/mocarc_dct_init.hpp) from the encoder's binary decisions. Not a test.
//
// Usage: mocarc_train_init FILE...   (bench/train_init.sh runs it on the training recordings and writes the table)
// Encodes each recording with mocarc-dct at 0.1, 0.5 and 1.0 mm, counts every adaptive decision of every
// segment per model (n0 zeros, n1 ones: count_model_bits, the encoder's own symbol order), and prints one value
// per model, in the flat order of spec §5.2: p = clamp(round(2048 (n0 + 1) / (n0 + n1 + 2)), 31, 2017), 1024 for a
// model never used. The segment models start from these values at every segment, so they matter most for
// short segments (recordings of a few seconds).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <vector>

#include "codec/mocarc_dct_format.hpp"
#include "mocarc/codec.hpp"
#include "mocarc/recording_io.hpp"

int main(int argc, char** argv) {
  using namespace mocarc;
  if (argc < 2) {
    std::fprintf(stderr, "usage: mocarc_train_init FILE...\n");
    return 2;
  }
  const Scheme* dct = find_scheme("mocarc-dct");
  if (!dct) return 1;
  std::vector<std::array<std::uint64_t, 2>> counts(sizeof(detail::dct::ModelsV8) / sizeof(std::uint16_t), {0, 0});
  for (int a = 1; a < argc; ++a) {
    auto rec = read_recording(argv[a]);
    if (!rec) {
      std::fprintf(stderr, "mocarc_train_init: %s\n", rec.error().message.c_str());
      return 1;
    }
    const ChannelSet cs = channels_from_recording(*rec);
    const double mm = millimetres_per_unit(rec->units);
    if (mm <= 0) return 1;
    for (double bound_mm : {0.1, 0.5, 1.0}) {
      EncodeOptions o;
      o.target = {TargetKind::max_abs_error, bound_mm / mm};
      auto enc = dct->encode(cs, o);
      if (!enc) {
        std::fprintf(stderr, "mocarc_train_init: %s: %s\n", argv[a], enc.error().message.c_str());
        return 1;
      }
      const EncodedLayout& L = enc->layout;
      for (std::size_t b = 0; b < L.n_blocks; ++b) {
        const std::size_t n = std::min(L.block_frames, L.n_frames - b * L.block_frames);
        std::vector<detail::dct::SegmentSymbols> s;
        std::vector<std::vector<std::int64_t>> q;
        std::vector<char> all_gap;
        if (!detail::dct::read_block_segments(
                [&](std::size_t c) { return std::span<const std::uint8_t>(enc->segments[c * L.n_blocks + b]); }, L.n_channels,
                n, detail::dct::kFormatVersion, s, q, all_gap))
          return 1;
        // A predicted segment's correction models start from its reference's (spec §5.2), not from the table.
        for (std::size_t c = 0; c < L.n_channels; ++c)
          if (!all_gap[c]) detail::dct::count_model_bits(s[c], n, counts, s[c].reference == detail::dct::kNoReference);
      }
    }
  }
  for (std::size_t i = 0; i < counts.size(); ++i) {
    const auto [n0, n1] = counts[i];
    const long p = n0 + n1 == 0 ? 1024
                                : std::clamp(std::lround(2048.0 * static_cast<double>(n0 + 1) / static_cast<double>(n0 + n1 + 2)), 31L, 2017L);
    std::printf("%ld\n", p);
  }
  return 0;
}
