// mocarc_dct_test.cpp: the default scheme (spec/CODEC-mocarc-dct.md): the bound on every valid sample, partial
// decodes equal slices of the full decode, damaged segments are errors, error-rate targets, and the Python
// reference decoder agrees with the C++ one.
#include <algorithm>
#include <cstring>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "codec/mocarc_dct_format.hpp"
#include "codec/mocarc_dct_init.hpp"
#include "codec/mocarc_dct_rc.hpp"
#include "codec/schemes.hpp"
#include "mocarc/codec.hpp"
#include "mocarc/recording_io.hpp"
#include "mocarc/sha256.hpp"
#include "test_support.hpp"

namespace mocarc {
namespace {

const Scheme& dct_scheme() { return detail::mocarc_dct_scheme(); }

// Smooth motion + capture noise, with optional gaps, in mm.
ChannelSet make_channels(std::size_t frames, std::size_t channels, double noise_mm, double gap_fraction,
                         unsigned seed = 1, double offset = 0.0, double amplitude = 300.0) {
  ChannelSet cs;
  cs.n_frames = frames;
  cs.n_channels = channels;
  cs.rate_hz = 100;
  cs.x.resize(frames * channels);
  cs.valid.assign(frames * channels, 1);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::size_t c = 0; c < channels; ++c) {
    const double f1 = 0.3 + 0.1 * static_cast<double>(c), f2 = 1.7 + 0.05 * static_cast<double>(c);
    for (std::size_t f = 0; f < frames; ++f) {
      const double t = static_cast<double>(f) / cs.rate_hz;
      cs.x[c * frames + f] = offset + amplitude * std::sin(2 * M_PI * f1 * t) +
                             0.2 * amplitude * std::sin(2 * M_PI * f2 * t + 1.0) + noise_mm * noise(rng);
      if (u(rng) < gap_fraction) {
        cs.valid[c * frames + f] = 0;
        cs.x[c * frames + f] = std::nan("");
      }
    }
  }
  return cs;
}

// `frames` frames of the bundled dance sample (samples/cmu_85_02_dance.c3d: 41 markers, 810 frames, mm), played
// forwards and backwards in turn as far as needed: real markers of one body, which predict each other (spec §3.1:
// one or two references), over several blocks.
ChannelSet dance_channels(std::size_t frames) {
  auto rec = read_recording((std::filesystem::path(MOCARC_SOURCE_DIR) / "samples" / "cmu_85_02_dance.c3d").string());
  if (!rec.ok()) throw std::runtime_error(rec.error().message);
  const ChannelSet all = channels_from_recording(*rec);
  ChannelSet cs = all;
  cs.n_frames = frames;
  cs.x.assign(frames * all.n_channels, 0.0);
  cs.valid.assign(frames * all.n_channels, 0);
  const std::size_t m = all.n_frames;
  for (std::size_t c = 0; c < all.n_channels; ++c)
    for (std::size_t f = 0; f < frames; ++f) {
      const std::size_t i = f % (2 * m), g = i < m ? i : 2 * m - 1 - i;
      cs.x[c * frames + f] = all.x[c * m + g];
      cs.valid[c * frames + f] = all.valid[c * m + g];
    }
  return cs;
}

// Two markers over `frames` frames: marker 0 smooth, marker 1 the points of an unlabelled trajectory, which jumps
// to another place every 7 frames (btkdata/Gait.trc has such), with a gap every 11th frame.
ChannelSet jumpy_channels(std::size_t frames) {
  ChannelSet cs = make_channels(frames, 6, 0.2, 0.0, 5);
  for (std::size_t a = 0; a < 3; ++a)
    for (std::size_t f = 0; f < frames; ++f) {
      const std::size_t k = (f / 7) * 2654435761u % 1000;
      double& v = cs.x[(3 + a) * frames + f];
      v = static_cast<double>((k * (3 + 4 * a)) % 1000) * 3.1 + 0.2 * static_cast<double>(f);
      if (f % 11 == 5) cs.valid[(3 + a) * frames + f] = 0;
    }
  return cs;
}

// cs with one more marker: a copy of marker m (its three channels), with its own extra gaps every `gap_every`
// frames (0: none).
ChannelSet with_duplicate_marker(const ChannelSet& cs, std::size_t m, std::size_t gap_every = 0) {
  ChannelSet out = cs;
  out.n_channels = cs.n_channels + 3;
  for (std::size_t a = 0; a < 3; ++a) {
    const std::size_t c = 3 * m + a;
    out.x.insert(out.x.end(), cs.x.begin() + static_cast<std::ptrdiff_t>(c * cs.n_frames),
                 cs.x.begin() + static_cast<std::ptrdiff_t>((c + 1) * cs.n_frames));
    out.valid.insert(out.valid.end(), cs.valid.begin() + static_cast<std::ptrdiff_t>(c * cs.n_frames),
                     cs.valid.begin() + static_cast<std::ptrdiff_t>((c + 1) * cs.n_frames));
    if (gap_every)
      for (std::size_t f = 0; f < cs.n_frames; f += gap_every) out.valid[(out.n_channels - 3 + a) * cs.n_frames + f] = 0;
  }
  return out;
}

double max_valid_error(const ChannelSet& cs, const std::vector<double>& d) {
  double worst = 0;
  for (std::size_t i = 0; i < cs.x.size(); ++i)
    if (cs.valid[i]) worst = std::max(worst, std::fabs(d[i] - cs.x[i]));
  return worst;
}

void expect_bound(const ChannelSet& cs, double bound) {
  EncodeOptions o;
  o.target = {TargetKind::max_abs_error, bound};
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok()) << enc.error().message;
  auto dec = decode_all(dct_scheme(), *enc);
  ASSERT_TRUE(dec.ok()) << dec.error().message;
  EXPECT_LE(max_valid_error(cs, *dec), bound);
  for (double e : enc->max_abs_error) EXPECT_LE(e, bound);
}

// spec §7.1: the fast transforms (Makhoul real-FFT path for even N, REDFT for odd N, zero-tail inverse) agree
// with the defining sums.
TEST(MocarcDct, TransformsMatchTheDefiningSums) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 100.0);
  for (std::size_t N : {1u, 2u, 3u, 4u, 6u, 15u, 16u, 18u, 960u, 2048u}) {
    std::vector<double> x(N), X(N), y(N), ref(N);
    for (double& v : x) v = g(rng);
    detail::dct::forward_dct(x, X);
    for (std::size_t k = 0; k < N; ++k) {
      double sum = 0;
      for (std::size_t t = 0; t < N; ++t) sum += x[t] * std::cos(M_PI * double(k) * (2.0 * double(t) + 1) / (2.0 * double(N)));
      ref[k] = sum * std::sqrt((k == 0 ? 1.0 : 2.0) / double(N));
    }
    for (std::size_t k = 0; k < N; ++k) EXPECT_NEAR(X[k], ref[k], 1e-9 * 100 * double(N)) << "N " << N << " k " << k;
    detail::dct::inverse_dct(X, y);
    for (std::size_t t = 0; t < N; ++t) EXPECT_NEAR(y[t], x[t], 1e-9) << "N " << N << " t " << t;
    // Zero tail: only the first K coefficients are passed.
    const std::size_t K = (N + 2) / 3;
    std::vector<double> head(X.begin(), X.begin() + static_cast<std::ptrdiff_t>(K)), full(N, 0.0), a(N), b(N);
    std::copy(head.begin(), head.end(), full.begin());
    detail::dct::inverse_dct(head, K, a);
    detail::dct::inverse_dct(full, b);
    for (std::size_t t = 0; t < N; ++t) EXPECT_NEAR(a[t], b[t], 1e-9) << "N " << N << " t " << t;
  }
}

// The FFTW wisdom the build embeds (libarchive_fmt/gen/make_fftw_wisdom.cpp) holds the plans of the even
// transform lengths the encoder and decoder use, both directions: full blocks, last blocks, one-block layouts up
// to 8192 frames. Not beyond (10240 = 2^11 * 5 is planned when used): the check itself can say no.
TEST(MocarcDct, BuiltinWisdomHoldsTheTransformPlans) {
  for (std::size_t n : {2048u, 960u, 100u, 2u, 4500u, 5184u, 8192u})
    for (bool forward : {true, false}) EXPECT_TRUE(detail::dct::builtin_wisdom_has_plan(n, forward)) << n << " " << forward;
  EXPECT_FALSE(detail::dct::builtin_wisdom_has_plan(10240, true));
  EXPECT_FALSE(detail::dct::builtin_wisdom_has_plan(10240, false));
}

TEST(MocarcDct, BoundHoldsOnSmoothNoisyGappy) {
  for (double bound : {0.1, 0.5, 1.0}) {
    expect_bound(make_channels(5000, 6, 0.0, 0.0), bound);
    expect_bound(make_channels(3000, 6, 0.3, 0.0, 2), bound);
    expect_bound(make_channels(4500, 6, 0.2, 0.1, 3), bound);
    expect_bound(make_channels(700, 3, 2.0, 0.5, 4), bound);  // very noisy, half gaps
  }
}

TEST(MocarcDct, BoundHoldsOnEdgeCases) {
  ChannelSet constant = make_channels(1000, 3, 0, 0);
  for (double& v : constant.x) v = 1234.5;
  expect_bound(constant, 0.5);
  expect_bound(make_channels(1, 3, 0.1, 0), 0.5);          // single frame
  expect_bound(make_channels(2, 3, 0.1, 0), 0.5);          // two frames
  expect_bound(make_channels(2049, 3, 0.1, 0), 0.5);       // one frame into a second block
  ChannelSet all_gap = make_channels(3000, 3, 0.1, 1.1);  // no valid sample at all
  expect_bound(all_gap, 0.5);
  expect_bound(make_channels(1500, 3, 0.1, 0, 5, 1.0e6, 1.0e5), 0.5);  // huge values
  expect_bound(make_channels(1500, 3, 1e-6, 0, 6, 0.0, 1e-3), 1e-5);   // tiny values and bound
  ChannelSet empty;
  EncodeOptions o;
  auto enc = dct_scheme().encode(empty, o);
  ASSERT_TRUE(enc.ok());
}

TEST(MocarcDct, RejectsBoundsBelowPrecision) {
  ChannelSet cs = make_channels(100, 3, 0.1, 0, 7, 1.0e12, 1.0);
  EncodeOptions o;
  o.target = {TargetKind::max_abs_error, 1e-9};
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_FALSE(enc.ok());
  EXPECT_EQ(enc.error().kind, ErrorKind::input);
}

TEST(MocarcDct, PartialDecodeEqualsSliceOfFullDecode) {
  const ChannelSet cs = dance_channels(5000);
  ASSERT_EQ(cs.n_frames, 5000u);
  EncodeOptions o;
  o.target.value = 0.5;  // the sample is in mm
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok());
  auto full = decode_all(dct_scheme(), *enc);
  ASSERT_TRUE(full.ok());
  const EncodedLayout& L = enc->layout;
  std::vector<std::pair<std::size_t, std::size_t>> fetched;
  SegmentFetcher fetch = [&](std::size_t c, std::size_t b) -> Result<std::vector<std::uint8_t>> {
    fetched.emplace_back(c, b);
    return enc->segments[c * L.n_blocks + b];
  };
  std::size_t predicted = 0, predicted2 = 0;  // segments with a reference, with a second one (spec §3.1)
  for (auto [f0, f1] : {std::pair<std::size_t, std::size_t>{0, 5000}, {100, 200}, {2040, 2060}, {4095, 5000}, {4999, 5000}}) {
    DecodeRequest req;
    req.channels = {7, 2, 4};
    req.frame_begin = f0;
    req.frame_end = f1;
    std::vector<double> out(req.channels.size() * (f1 - f0));
    fetched.clear();
    ASSERT_TRUE(dct_scheme().decode(L, fetch, req, out).ok());
    // Reads only what it needs, each segment once: the requested ones and their chains of references (spec §3.1).
    const auto [b0, b1] = dct_scheme().blocks_needed(L, f0, f1);
    std::vector<std::pair<std::size_t, std::size_t>> want;
    for (std::size_t b = b0; b <= b1; ++b)
      for (std::size_t c : req.channels) {
        // The references of (c, b), theirs, and so on (spec §3.1: one or two per segment).
        std::vector<std::size_t> todo = {c};
        while (!todo.empty()) {
          const std::size_t x = todo.back();
          todo.pop_back();
          want.emplace_back(x, b);
          detail::dct::SegmentSymbols s;
          bool all_gap = false;
          ASSERT_TRUE(detail::dct::read_segment_references(enc->segments[x * L.n_blocks + b], s, all_gap).ok());
          if (s.reference != detail::dct::kNoReference) {
            ++predicted;
            todo.push_back(s.reference);
          }
          if (s.reference2 != detail::dct::kNoReference) {
            ++predicted2;
            todo.push_back(s.reference2);
          }
        }
      }
    std::sort(want.begin(), want.end());
    want.erase(std::unique(want.begin(), want.end()), want.end());
    std::sort(fetched.begin(), fetched.end());
    EXPECT_EQ(fetched, want);
    for (std::size_t i = 0; i < req.channels.size(); ++i)
      for (std::size_t f = f0; f < f1; ++f)
        ASSERT_EQ(out[i * (f1 - f0) + (f - f0)], (*full)[req.channels[i] * cs.n_frames + f]);
  }
  EXPECT_GT(predicted, 0u);  // the test channels are similar enough that some segments are predicted
  EXPECT_GT(predicted2, 0u);  // and some from two references
}

// decode_all into a caller's buffer writes every value (gaps, an all-gap channel, a short last block whose
// transform is longer than its frames): the same values as the decode that allocates, none of the NaNs left.
TEST(MocarcDct, DecodeIntoABufferWritesEveryValue) {
  ChannelSet cs = make_channels(4771, 6, 0.2, 0.05, 3);
  for (std::size_t f = 0; f < cs.n_frames; ++f) cs.valid[4 * cs.n_frames + f] = 0;
  EncodeOptions o;
  o.target.value = 0.5;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok());
  auto dec = decode_all(dct_scheme(), *enc);
  ASSERT_TRUE(dec.ok());
  for (unsigned threads : {1u, 2u}) {
    std::vector<double> into(cs.x.size(), std::nan(""));
    ASSERT_TRUE(decode_all(dct_scheme(), *enc, into, threads).ok());
    for (std::size_t i = 0; i < into.size(); ++i) ASSERT_EQ(into[i], (*dec)[i]) << i;
  }
  std::vector<double> small(cs.x.size() - 1);
  auto st = decode_all(dct_scheme(), *enc, small);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().kind, ErrorKind::usage);
}

TEST(MocarcDct, DamagedSegmentsAreErrors) {
  const ChannelSet cs = make_channels(3000, 3, 0.2, 0.0, 9);
  EncodeOptions o;
  o.target.value = 0.5;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok());
  std::mt19937 rng(11);
  std::size_t flips_detected = 0, flips = 0, cuts_detected = 0, cuts = 0;
  auto detected = [&](const EncodedSet& bad) {
    auto d = decode_all(dct_scheme(), bad);
    if (!d.ok()) {
      EXPECT_EQ(d.error().kind, ErrorKind::verification);
    }
    return !d.ok();
  };
  for (std::size_t s = 0; s < enc->segments.size(); ++s) {
    const std::vector<std::uint8_t> good = enc->segments[s];
    // The raw part is the segment's last bytes (spec §3.2, version 6); the rest is the header and the range-coded part.
    std::size_t raw_at = good.size();
    if (good.size() > 1) {
      const EncodedLayout& L = enc->layout;
      const std::size_t b = s % L.n_blocks, n = std::min<std::size_t>(L.block_frames, cs.n_frames - b * L.block_frames);
      std::vector<detail::dct::SegmentSymbols> sym;
      std::vector<std::vector<std::int64_t>> q;
      std::vector<char> all_gap;
      ASSERT_TRUE(detail::dct::read_block_segments(
                      [&](std::size_t c) { return std::span<const std::uint8_t>(enc->segments[c * L.n_blocks + b]); },
                      L.n_channels, n, detail::dct::kFormatVersion, sym, q, all_gap)
                      .ok());
      raw_at = good.size() - (detail::dct::direct_bits(sym[s / L.n_blocks]) + 7) / 8;
    }
    // Truncations and extensions: almost all detected (the raw part is read from the end, so a cut or an added byte
    // moves every direct bit, and the range-coded part must end where the raw part begins, spec §4 step 7).
    for (std::size_t len = 0; len < good.size(); ++len) {
      EncodedSet bad = *enc;
      bad.segments[s].resize(len);
      ++cuts;
      cuts_detected += detected(bad);
    }
    for (unsigned extra : {0x00u, 0x5Au, 0xFFu}) {
      EncodedSet bad = *enc;
      bad.segments[s].push_back(static_cast<std::uint8_t>(extra));
      ++cuts;
      cuts_detected += detected(bad);
    }
    // Bit flips never crash. Those before the raw part (header, reference, the range-coded part) are almost all
    // detected; the raw bits carry no redundancy: a flip there changes a sign or a low magnitude bit, and only the
    // container's checksums see it.
    for (int t = 0; t < 300; ++t) {
      EncodedSet bad = *enc;
      std::uniform_int_distribution<std::size_t> pos(0, good.size() * 8 - 1);
      const std::size_t p = pos(rng);
      bad.segments[s][p / 8] ^= static_cast<std::uint8_t>(1u << (p % 8));
      const bool d = detected(bad);
      if (p / 8 >= raw_at) continue;
      ++flips;
      flips_detected += d;
    }
  }
  EXPECT_GE(static_cast<double>(flips_detected), 0.95 * static_cast<double>(flips));
  EXPECT_GE(static_cast<double>(cuts_detected), 0.99 * static_cast<double>(cuts));
  std::printf("flips before the raw part detected %zu of %zu; truncations and extensions %zu of %zu\n", flips_detected,
              flips, cuts_detected, cuts);
}

// spec §2: the encoder's layout. 2048-frame blocks, except one block for a recording of at most 8192 frames whose
// last block would be shorter than 512 frames; either decodes within the bound.
TEST(MocarcDct, ShortLastBlockJoinsOneBlock) {
  using detail::dct::encoder_block_frames;
  EXPECT_EQ(encoder_block_frames(100), 2048u);
  EXPECT_EQ(encoder_block_frames(2048), 2048u);
  EXPECT_EQ(encoder_block_frames(2049), 2049u);
  EXPECT_EQ(encoder_block_frames(2559), 2559u);
  EXPECT_EQ(encoder_block_frames(2560), 2048u);
  EXPECT_EQ(encoder_block_frames(4096), 2048u);
  EXPECT_EQ(encoder_block_frames(4499), 4499u);
  EXPECT_EQ(encoder_block_frames(5051), 2048u);
  EXPECT_EQ(encoder_block_frames(8192), 2048u);
  EXPECT_EQ(encoder_block_frames(8193), 2048u);  // longer recordings keep 2048-frame blocks
  EXPECT_EQ(encoder_block_frames(6500), 6500u);
  EXPECT_EQ(encoder_block_frames(10500), 2048u);
  for (std::size_t frames : {2300u, 4771u}) {
    const ChannelSet cs = make_channels(frames, 6, 0.2, 0.02, 21);
    EncodeOptions o;
    o.target.value = 0.5;
    auto enc = dct_scheme().encode(cs, o);
    ASSERT_TRUE(enc.ok()) << enc.error().message;
    EXPECT_EQ(enc->layout.block_frames, frames == 2300 ? 2300u : 2048u);
    EXPECT_EQ(enc->layout.n_blocks, frames == 2300 ? 1u : 3u);
    auto dec = decode_all(dct_scheme(), *enc);
    ASSERT_TRUE(dec.ok()) << dec.error().message;
    EXPECT_LE(max_valid_error(cs, *dec), 0.5);
  }
}

// spec §3.1: a reference to the segment's own channel, to a channel that does not exist, or a cycle of
// references is damaged.
TEST(MocarcDct, BadReferencesAreErrors) {
  const ChannelSet cs = make_channels(3000, 9, 0.2, 0.0, 12);
  EncodeOptions o;
  o.target.value = 0.5;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok());
  const std::size_t nb = enc->layout.n_blocks;
  // Segment indices of block 0 with a reference and the default step: the header byte has a weight code, the
  // reference channel is byte 1 (spec §3, version 6).
  std::vector<std::size_t> predicted;
  for (std::size_t i = 0; i < enc->segments.size(); ++i) {
    const std::uint8_t h = enc->segments[i][0];
    if (i % nb == 0 && h != 0xFF && (h & 0x80) == 0 && (h & 0x07) != 0) predicted.push_back(i);
  }
  ASSERT_GE(predicted.size(), 2u);
  const std::size_t i = predicted[0], j = predicted[1];
  auto expect_damaged = [&](const EncodedSet& bad, const char* what) {
    auto d = decode_all(dct_scheme(), bad);
    ASSERT_FALSE(d.ok()) << what;
    EXPECT_EQ(d.error().kind, ErrorKind::verification);
  };
  EncodedSet bad = *enc;
  bad.segments[i][1] = static_cast<std::uint8_t>(i / nb);
  expect_damaged(bad, "reference to itself");
  bad = *enc;
  bad.segments[i][1] = 99;
  expect_damaged(bad, "reference to channel 99 of 9");
  bad = *enc;
  bad.segments[i][1] = static_cast<std::uint8_t>(j / nb);
  bad.segments[j][1] = static_cast<std::uint8_t>(i / nb);
  expect_damaged(bad, "cycle of two references");
  // The reserved header bits and weight code 7 (spec §3; bit 4 is version 9's dependent quantization).
  for (const unsigned bit : {0x20u, 0x40u}) {
    bad = *enc;
    bad.segments[i][0] = static_cast<std::uint8_t>(bad.segments[i][0] | bit);
    expect_damaged(bad, "a reserved header bit");
  }
  bad = *enc;
  bad.segments[i][0] |= 0x07;
  expect_damaged(bad, "weight code 7");
}

// spec §3, §3.1 (version 7): a second reference that is the segment's own channel, its first reference, a channel
// that does not exist, has weight 0, closes a cycle, or comes without a first reference is damaged.
TEST(MocarcDct, BadSecondReferencesAreErrors) {
  const ChannelSet cs = dance_channels(3000);
  EncodeOptions o;
  o.target.value = 0.5;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok());
  const std::size_t nb = enc->layout.n_blocks, C = enc->layout.n_channels;
  ASSERT_LT(C, 128u);  // every channel field is one byte
  auto expect_damaged = [&](const EncodedSet& bad, const char* what) {
    auto d = decode_all(dct_scheme(), bad);
    ASSERT_FALSE(d.ok()) << what;
    EXPECT_EQ(d.error().kind, ErrorKind::verification) << what;
  };
  // Block 0's segments with two references, the default step and a coded weight: header byte, first reference
  // (byte 1), second reference (byte 2), its weight (byte 3); and one without a reference.
  std::size_t two = enc->segments.size(), root = enc->segments.size();
  for (std::size_t i = 0; i < enc->segments.size(); i += nb) {
    const std::uint8_t h = enc->segments[i][0];
    if (h == 0xFF || (h & 0x80) != 0) continue;
    const unsigned wc = h & 0x07;
    if ((h & 0x08) != 0 && wc >= 1 && wc <= 5) {
      const std::size_t r2 = enc->segments[i][2];
      const std::uint8_t h2 = enc->segments[r2 * nb][0];
      if (two == enc->segments.size() && h2 != 0xFF && (h2 & 0x80) == 0 && (h2 & 0x07) != 0) two = i;  // r2 is predicted
    }
    if (wc == 0 && root == enc->segments.size()) root = i;
  }
  ASSERT_LT(two, enc->segments.size());
  ASSERT_LT(root, enc->segments.size());
  const std::size_t c = two / nb, r1 = enc->segments[two][1], r2 = enc->segments[two][2];
  EncodedSet bad = *enc;
  bad.segments[two][2] = static_cast<std::uint8_t>(c);
  expect_damaged(bad, "second reference to itself");
  bad = *enc;
  bad.segments[two][2] = static_cast<std::uint8_t>(r1);
  expect_damaged(bad, "both references the same");
  bad = *enc;
  bad.segments[two][2] = 127;
  expect_damaged(bad, "second reference to a channel that does not exist");
  bad = *enc;
  bad.segments[two][3] = 0;
  expect_damaged(bad, "second weight 0");
  bad = *enc;
  bad.segments[r2 * nb][1] = static_cast<std::uint8_t>(c);  // r2 now references c, which references r2
  expect_damaged(bad, "cycle through the second reference");
  bad = *enc;
  bad.segments[root][0] |= 0x08;
  expect_damaged(bad, "a second reference without a first");
}

// The encoder's AVX2 loops and their scalar forms (the quantization, the cutoff search's sums, the search for
// corrections: mocarc_dct.cpp) make the same segments on the bundled dance recording at the three bounds of the
// benchmark, with and without gaps (where a sample is missing, NaN or a value far off: neither may count).
TEST(MocarcDct, VectorLoopsMakeTheScalarBytes) {
  if (!detail::dct::vector_loops_available()) GTEST_SKIP() << "this CPU has no AVX2: only the scalar loops run";
  const ChannelSet whole = dance_channels(3000);
  ChannelSet gappy = whole;
  for (std::size_t i = 0; i < gappy.x.size(); ++i)
    if ((i / 7) % 11 == 3 || i % 13 == 5) {
      gappy.valid[i] = 0;
      gappy.x[i] = i % 2 ? std::numeric_limits<double>::quiet_NaN() : gappy.x[i] + 1000.0;
    } else if (i % 17 == 2) {
      gappy.x[i] = 0;  // valid zeros: left out of the error rate (spec/FORMAT.md §3.6)
    }
  struct Case {
    const ChannelSet& cs;
    double bound;
    const char* what;
  };
  for (const Case& t : {Case{whole, 0.1, ""}, Case{whole, 0.5, ""}, Case{whole, 1.0, ""}, Case{gappy, 0.1, ", with gaps"},
                        Case{gappy, 0.5, ", with gaps"}, Case{gappy, 1.0, ", with gaps"}}) {
    const ChannelSet& cs = t.cs;
    EncodeOptions o;
    o.target.value = t.bound;
    auto vector = dct_scheme().encode(cs, o);
    detail::dct::set_vector_loops(false);
    auto scalar = dct_scheme().encode(cs, o);
    detail::dct::set_vector_loops(true);
    ASSERT_TRUE(vector.ok() && scalar.ok());
    ASSERT_EQ(vector->segments.size(), scalar->segments.size());
    std::size_t differ = 0;
    for (std::size_t i = 0; i < vector->segments.size(); ++i) differ += vector->segments[i] != scalar->segments[i];
    EXPECT_EQ(differ, 0u) << "segments that differ at " << t.bound << " mm" << t.what;
    // The encoder's own measure (pack's: not by decoding, only the decoded sums kept) in the same bits.
    o.check_by_decoding = false;
    o.keep_decoded = false;
    auto vector_own = dct_scheme().encode(cs, o);
    detail::dct::set_vector_loops(false);
    auto scalar_own = dct_scheme().encode(cs, o);
    detail::dct::set_vector_loops(true);
    ASSERT_TRUE(vector_own.ok() && scalar_own.ok());
    EXPECT_EQ(vector_own->segments, vector->segments);
    auto bits = [](const std::vector<double>& v) {
      std::vector<std::uint64_t> b(v.size());
      std::memcpy(b.data(), v.data(), v.size() * sizeof(double));
      return b;
    };
    EXPECT_EQ(bits(vector_own->max_abs_error), bits(scalar_own->max_abs_error)) << t.bound << " mm" << t.what;
    EXPECT_EQ(bits(vector_own->error_rate), bits(scalar_own->error_rate)) << t.bound << " mm" << t.what;
    EXPECT_EQ(bits(vector_own->decoded_channel_sums), bits(scalar_own->decoded_channel_sums)) << t.bound << " mm" << t.what;
    // And the same measure as by decoding, up to the order of the sums.
    ASSERT_EQ(vector_own->error_rate.size(), vector->error_rate.size());
    for (std::size_t c = 0; c < vector->error_rate.size(); ++c) {
      EXPECT_EQ(vector_own->max_abs_error[c], vector->max_abs_error[c]) << "channel " << c;
      EXPECT_NEAR(vector_own->error_rate[c], vector->error_rate[c], 1e-12 * vector->error_rate[c]) << "channel " << c;
    }
  }
}

// The encoder's bytes on a real recording, pinned: whatever machine or build runs this (the x86-64 and x86-64-v3
// copies of the hot functions, codec/clones.hpp; with or without AVX2; any -march) must write these. A deliberate
// change of the encoder's choices changes them: re-pin with the hashes this prints, and say so in the commit.
TEST(MocarcDct, EncoderBytesArePinned) {
  auto rec = read_recording((std::filesystem::path(MOCARC_SOURCE_DIR) / "samples" / "cmu_85_02_dance.c3d").string());
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const ChannelSet cs = channels_from_recording(*rec);
  const std::pair<double, const char*> pins[] = {{0.1, "62128dfa4cb49f077c5ca9739bf4ea3c741a51dcd8ce78f3bd17e02b86470342"},
                                                {0.5, "1cae95e92cf11d97f691621f97da81772310d3b73b6556e471268a9f010ae740"},
                                                {1.0, "47d69e174ee9af20c10a9c17cd62474d5d24c02f45044e3dfddc974506c0e8d4"}};
  for (const auto& [bound, pin] : pins) {
    EncodeOptions o;
    o.target.value = bound;
    auto enc = dct_scheme().encode(cs, o);
    ASSERT_TRUE(enc.ok()) << enc.error().message;
    std::vector<std::uint8_t> all;
    for (const auto& seg : enc->segments) {
      const auto size = static_cast<std::uint32_t>(seg.size());
      for (int i = 0; i < 4; ++i) all.push_back(static_cast<std::uint8_t>(size >> (8 * i)));
      all.insert(all.end(), seg.begin(), seg.end());
    }
    EXPECT_EQ(sha256_hex(all), pin) << bound << " mm: " << all.size() << " bytes";
  }
}

// The encoder's gap fill (spec §8): the valid samples stay as they are, and the free ones (gaps, and the frames a
// transform length adds) are where the second difference's energy ||L x||^2 is smallest, L with the DCT-II's
// reflecting ends: its gradient L^T L x vanishes at every free sample. A wrong band entry or solve step breaks that.
TEST(MocarcDct, GapFillMinimisesTheSecondDifference) {
  using detail::dct::fill_gaps;
  auto second_difference = [](const std::vector<double>& v) {  // L v, x[-1] = x[0], x[N] = x[N - 1]
    const std::size_t N = v.size();
    std::vector<double> out(N);
    for (std::size_t r = 0; r < N; ++r)
      out[r] = (r > 0 ? v[r - 1] : v[r]) - 2 * v[r] + (r + 1 < N ? v[r + 1] : v[r]);
    return out;
  };
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 40; ++trial) {
    const std::size_t n = 50 + static_cast<std::size_t>(u(rng) * 900), N = detail::dct::transform_length(n);
    std::vector<double> x(n);
    std::vector<std::uint8_t> valid(n, 1);
    for (std::size_t t = 0; t < n; ++t)
      x[t] = 1500.0 + 9.0 * static_cast<double>(t) + 80.0 * std::sin(0.03 * static_cast<double>(t)) + u(rng);
    // Gaps of every kind: at the start, at the end, long, one frame, every other frame.
    const double rate = trial % 4 == 0 ? 0.0 : 0.6 * u(rng);
    for (std::size_t t = 0; t < n;) {
      const std::size_t len = 1 + static_cast<std::size_t>(u(rng) * (trial % 3 == 0 ? 200 : 8));
      const bool gap = u(rng) < rate;
      for (std::size_t j = t; j < std::min(n, t + len); ++j) valid[j] = gap ? 0 : 1;
      t += len;
    }
    if (std::none_of(valid.begin(), valid.end(), [](std::uint8_t v) { return v != 0; })) valid[n / 2] = 1;
    const std::vector<double> before = x;
    fill_gaps(x, valid, N);
    ASSERT_EQ(x.size(), N);
    for (std::size_t t = 0; t < n; ++t) {
      if (valid[t]) {
        ASSERT_EQ(x[t], before[t]) << "trial " << trial << " frame " << t;
      }
    }
    const std::vector<double> g = second_difference(second_difference(x));  // L^T L x (L is symmetric)
    double worst = 0.0;
    for (std::size_t t = 0; t < N; ++t)
      if (t >= n || !valid[t]) worst = std::max(worst, std::fabs(g[t]));
    EXPECT_LT(worst, 1e-6) << "trial " << trial << ": n " << n << ", N " << N;
  }
  // A ramp with a gap inside is filled with the ramp (no kink); a lone valid sample with its value everywhere.
  std::vector<double> ramp(100);
  std::vector<std::uint8_t> valid(100, 1);
  for (std::size_t t = 0; t < 100; ++t) ramp[t] = 3.0 * static_cast<double>(t);
  for (std::size_t t = 40; t < 60; ++t) valid[t] = 0;
  std::vector<double> x = ramp;
  for (std::size_t t = 40; t < 60; ++t) x[t] = -1e4;
  fill_gaps(x, valid, 100);
  for (std::size_t t = 40; t < 60; ++t) EXPECT_NEAR(x[t], ramp[t], 1e-8) << t;
  std::vector<std::uint8_t> one(30, 0);
  one[7] = 1;
  x.assign(30, 0.0);
  x[7] = 42.0;
  fill_gaps(x, one, 30);
  for (double v : x) EXPECT_NEAR(v, 42.0, 1e-9);
  std::vector<std::uint8_t> none(30, 0);
  x.assign(30, 5.0);
  fill_gaps(x, none, 32);
  EXPECT_EQ(x, std::vector<double>(32, 0.0));
}

// spec §3.4 (version 10): a marker held twice is coded once. The copy's segments are the header byte 0x20 and the
// source channel; it decodes exactly as its source; a channel that differs in one sample, or is valid where the
// source is not, is coded itself. Copies of themselves, of copies, of all-gap segments, with trailing bytes or other
// header bits, and a copy in version 9, are damaged; a reference may name a copy (it has the source's coefficients).
TEST(MocarcDct, CopySegments) {
  using detail::dct::kFormatVersion;
  using detail::dct::kNoReference;
  ChannelSet base = make_channels(2600, 9, 0.2, 0.0, 21);  // markers 0, 1, 2 (two blocks)
  for (std::size_t f = 300; f < 340; ++f) base.valid[0 * base.n_frames + f] = base.valid[1 * base.n_frames + f] = base.valid[2 * base.n_frames + f] = 0;
  ChannelSet cs = with_duplicate_marker(base, 0, 11);  // marker 3: marker 0 with more gaps: copies
  cs = with_duplicate_marker(cs, 1);                   // marker 4: marker 1, but one sample differs
  cs.x[(3 * 4 + 1) * cs.n_frames + 1234] += 1e-9;
  cs = with_duplicate_marker(cs, 2);                   // marker 5: marker 2, valid in marker 2's gap
  for (std::size_t a = 0; a < 3; ++a) cs.valid[(15 + a) * cs.n_frames + 310] = 1, cs.x[(15 + a) * cs.n_frames + 310] = 5.0;
  for (std::size_t f = 0; f < cs.n_frames; ++f) cs.valid[8 * cs.n_frames + f] = 0;  // channel 8: all gap
  EncodeOptions o;
  o.target.value = 0.5;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok()) << enc.error().message;
  const EncodedLayout& L = enc->layout;
  ASSERT_EQ(L.n_blocks, 2u);
  EXPECT_EQ(std::get<std::int64_t>(L.params[0].second), kFormatVersion);
  // Channel by channel and block by block: 9-11 copy 0-2; 12 and 14 copy 3 and 5, 13 copies 4 in block 1 only (its
  // difference is at frame 1234); 15 and 16 copy 6 and 7 in block 1 only (valid at frame 310); 17 never (8 is all-gap).
  auto source = [](std::size_t c, std::size_t b) -> int {
    if (c >= 9 && c < 15 && (c != 13 || b == 1)) return static_cast<int>(c - 9);
    if ((c == 15 || c == 16) && b == 1) return static_cast<int>(c - 9);
    return -1;
  };
  for (std::size_t b = 0; b < L.n_blocks; ++b)
    for (std::size_t c = 0; c < cs.n_channels; ++c) {
      const std::vector<std::uint8_t>& g = enc->segments[c * L.n_blocks + b];
      if (const int r = source(c, b); r >= 0) {
        EXPECT_EQ(g, (std::vector<std::uint8_t>{0x20, static_cast<std::uint8_t>(r)})) << "channel " << c << " block " << b;
      } else {
        EXPECT_NE(g[0], 0x20) << "channel " << c << " block " << b;
      }
    }
  auto dec = decode_all(dct_scheme(), *enc);
  ASSERT_TRUE(dec.ok()) << dec.error().message;
  for (std::size_t b = 0; b < L.n_blocks; ++b)
    for (std::size_t c = 9; c < cs.n_channels; ++c) {
      const int r = source(c, b);
      if (r < 0) continue;
      for (std::size_t f = b * L.block_frames; f < std::min(cs.n_frames, (b + 1) * L.block_frames); ++f) {
        ASSERT_EQ((*dec)[c * cs.n_frames + f], (*dec)[static_cast<std::size_t>(r) * cs.n_frames + f]) << "channel " << c << " frame " << f;
      }
    }
  const ChannelErrors e = measure_errors(cs, *dec);
  for (std::size_t c = 0; c < cs.n_channels; ++c) EXPECT_LE(e.max_abs_error[c], 0.5) << "channel " << c;
  EXPECT_EQ(enc->max_abs_error, e.max_abs_error);  // the encoder's own measure of the copies is the decoder's

  auto damaged = [&](std::size_t c, std::vector<std::uint8_t> bytes, std::int64_t version = kFormatVersion) {
    EncodedSet bad = *enc;
    bad.segments[c * L.n_blocks + 0] = std::move(bytes);
    bad.layout.params[0].second = version;
    return !decode_all(dct_scheme(), bad).ok();
  };
  EXPECT_TRUE(damaged(9, {0x20, 9}));         // itself
  EXPECT_TRUE(damaged(9, {0x20, 0x80, 0x01}));  // channel 128: none
  EXPECT_TRUE(damaged(9, {0x20, 0x00, 0x00}));  // trailing byte
  EXPECT_TRUE(damaged(9, {0x20}));            // no channel
  EXPECT_TRUE(damaged(9, {0x21, 0x00}));      // other bits with bit 5
  EXPECT_TRUE(damaged(9, {0x20, 10}));        // channel 10 is a copy (of 1)
  EXPECT_TRUE(damaged(9, {0x20, 8}));         // channel 8 is all-gap
  EXPECT_TRUE(damaged(9, {0x20, 0x00}, 9));   // version 9: bit 5 is reserved
  EXPECT_FALSE(damaged(9, {0x20, 0x03}));     // another channel: fine
  // A reference through a copy: a predicted segment (one byte of reference channel) now names a copy of its
  // reference instead, and decodes the same.
  std::size_t who = kNoReference, ref = kNoReference;
  for (std::size_t c = 0; c < 9 && who == kNoReference; ++c) {
    const std::vector<std::uint8_t>& g = enc->segments[c * L.n_blocks];
    if (g[0] != 0xFF && (g[0] & 0x87) != 0 && (g[0] & 0x80) == 0 && g.size() > 2 && g[1] < 0x80) who = c, ref = g[1];
  }
  ASSERT_NE(who, kNoReference) << "no predicted segment with a one-byte reference";
  EncodedSet through = *enc;
  const std::size_t spare = 17;  // marker 5's z, coded itself and referenced by none: becomes a copy of the reference
  through.segments[spare * L.n_blocks] = {0x20, static_cast<std::uint8_t>(ref)};
  through.segments[who * L.n_blocks][1] = static_cast<std::uint8_t>(spare);
  DecodeRequest req;
  req.channels = {who};
  req.frame_begin = 0;
  req.frame_end = L.block_frames;
  std::vector<double> got(L.block_frames);
  const SegmentFetcher fetch = [&](std::size_t c, std::size_t b) -> Result<std::vector<std::uint8_t>> {
    return through.segments[c * L.n_blocks + b];
  };
  ASSERT_TRUE(dct_scheme().decode(through.layout, fetch, req, got).ok());
  for (std::size_t f = 0; f < L.block_frames; ++f) ASSERT_EQ(got[f], (*dec)[who * cs.n_frames + f]) << f;
}

// spec §3.5 (versions 11 and 12): the points of an unlabelled trajectory are coded in the time domain, within the
// bound; the values a time-domain segment holds are the ones written, in both codings of its body; bit 6 with other
// bits, a Rice-coded body before version 12, a value past 2^62, a truncated body, trailing bytes or padding, a
// needless escape, a reference to or a copy of a time-domain segment, and one in version 10, are damaged.
TEST(MocarcDct, TimeDomainSegments) {
  using namespace detail::dct;
  const ChannelSet cs = jumpy_channels(1500);
  EncodeOptions o;
  o.target.value = 0.5;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok()) << enc.error().message;
  const EncodedLayout& L = enc->layout;
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    const std::uint8_t h = enc->segments[c * L.n_blocks][0];
    EXPECT_EQ(h == 0x40 || h == 0x60, c >= 3) << "channel " << c << ": " << int{h};
  }
  auto dec = decode_all(dct_scheme(), *enc);
  ASSERT_TRUE(dec.ok()) << dec.error().message;
  const ChannelErrors e = measure_errors(cs, *dec);
  for (std::size_t c = 0; c < cs.n_channels; ++c) EXPECT_LE(e.max_abs_error[c], 0.5) << "channel " << c;
  EXPECT_EQ(enc->max_abs_error, e.max_abs_error);  // the encoder's own measure is the decoder's

  // The values, and the range check on Q[t] = 2 Q[t-1] - Q[t-2] + r[t], in both codings; escapes of the Rice codes
  // (residuals of 2^60 and 2^61 - 7 after small ones).
  const std::int64_t big = std::int64_t{1} << 60;
  SegmentSymbols s;
  bool all_gap = false;
  for (const bool rice : {false, true}) {
    SCOPED_TRACE(rice ? "Rice-coded" : "range-coded");
    std::vector<std::uint8_t> bytes;
    write_time_segment(3, std::vector<std::int64_t>{-5, big, 2 * big, 2 * big - 7}, rice, bytes);
    EXPECT_EQ(bytes[0], rice ? 0xE0 : 0xC0);
    EXPECT_EQ(bytes[1], 3);
    ASSERT_TRUE(read_segment(bytes, 4, s, all_gap).ok());
    EXPECT_TRUE(s.time_domain);
    EXPECT_EQ(s.rice, rice);
    EXPECT_EQ(s.bound_shift, 3u);
    EXPECT_EQ(s.coefficients, (std::vector<std::int64_t>{-5, big, 2 * big, 2 * big - 7}));
    EXPECT_EQ(read_segment(bytes, 4, s, all_gap, 11).ok(), !rice);  // version 11: bit 5 with bit 6 is damaged
    EXPECT_FALSE(read_segment(bytes, 4, s, all_gap, 10).ok());      // version 10: bit 6 is reserved
    bytes.clear();
    write_time_segment(0, std::vector<std::int64_t>{0, 3 * big, 6 * big}, rice, bytes);  // |Q[2]| = 6 2^60 >= 2^62
    EXPECT_FALSE(read_segment(bytes, 3, s, all_gap).ok());
    bytes.clear();
    write_time_segment(0, std::vector<std::int64_t>{1, 2, 3, 40, 5}, rice, bytes);
    ASSERT_TRUE(read_segment(bytes, 5, s, all_gap).ok());
    std::vector<std::uint8_t> other = bytes;
    other[0] = static_cast<std::uint8_t>(other[0] | 0x01);
    EXPECT_FALSE(read_segment(other, 5, s, all_gap).ok());
    other.assign(bytes.begin(), bytes.end() - 1);
    EXPECT_FALSE(read_segment(other, 5, s, all_gap).ok());
    other = bytes;
    other.push_back(0);
    EXPECT_FALSE(read_segment(other, 5, s, all_gap).ok());
  }
  // The encoder's count of a Rice body's bits (first_value_bits, rice_code_bits: what it chooses the body by) is
  // the body written, escapes included.
  auto rice_bits = [](const std::vector<std::int64_t>& Q) {
    std::uint64_t bits = first_value_bits(Q[0]), p1 = 0, p2 = 0, p3 = 0, p4 = 0;
    for (std::size_t t = 1; t < Q.size(); ++t) {
      const std::int64_t r = time_residual(Q, t);
      bits += rice_code_bits(zigzag(r), rest_row(context_sum(p1, p2, p3, p4)));
      p4 = p3;
      p3 = p2;
      p2 = p1;
      p1 = std::min<std::uint64_t>(r < 0 ? static_cast<std::uint64_t>(-(r + 1)) + 1 : static_cast<std::uint64_t>(r), 1u << 20);
    }
    return bits;
  };
  for (const std::vector<std::int64_t>& Q :
       {std::vector<std::int64_t>{-5, big, 2 * big, 2 * big - 7}, std::vector<std::int64_t>{0}, std::vector<std::int64_t>{1, 2, 3, 40, 5},
        std::vector<std::int64_t>{-big, 7, 7, 8, 6, 100000, 9, 9, 10, 11}}) {
    std::vector<std::uint8_t> bytes;
    write_time_segment(0, Q, true, bytes);
    EXPECT_EQ((rice_bits(Q) + 7) / 8, bytes.size() - 1) << Q.size() << " values";
    const Status st = read_segment(bytes, Q.size(), s, all_gap);
    ASSERT_TRUE(st.ok()) << Q.size() << " values: " << st.error().message;
    EXPECT_EQ(s.coefficients, Q);
  }
  // spec §3.5.2's bits, by hand. Q = {2, 3, 3}: Q[0] = 2, zz 4, 5 = 101 after two zeros: 00101; r[1] = 1, zz 2,
  // k = 0: 001; r[2] = -1, zz 1, s = 1, k = 0: 01. 00101001 01(000000): 0x29 0x40.
  const std::vector<std::uint8_t> hand = {0x60, 0x29, 0x40};
  ASSERT_TRUE(read_segment(hand, 3, s, all_gap).ok());
  EXPECT_EQ(s.coefficients, (std::vector<std::int64_t>{2, 3, 3}));
  std::vector<std::uint8_t> written;
  write_time_segment(0, std::vector<std::int64_t>{2, 3, 3}, true, written);
  EXPECT_EQ(written, hand);
  EXPECT_FALSE(read_segment(std::vector<std::uint8_t>{0x60, 0x29, 0x41}, 3, s, all_gap).ok());  // padding bit set
  EXPECT_FALSE(read_segment(std::vector<std::uint8_t>{0x60, 0x29}, 3, s, all_gap).ok());        // truncated
  // An escape where the plain code would do: r[1] = 1 (zz 2) as 20 zeros, L = 2 in 6 bits, then bit 0.
  // 00101 then 20 zeros, 000010, 0: 00101000 00000000 00000000 00000100 (0x28 0x00 0x00 0x04), padding 0.
  EXPECT_FALSE(read_segment(std::vector<std::uint8_t>{0x60, 0x28, 0x00, 0x00, 0x04}, 2, s, all_gap).ok());

  // A reference to, or a copy of, a time-domain segment (channel 3) is damaged, and says so.
  auto damage = [&](std::size_t c, std::vector<std::uint8_t> seg) {
    EncodedSet bad = *enc;
    bad.segments[c * L.n_blocks] = std::move(seg);
    auto d = decode_all(dct_scheme(), bad);
    return d.ok() ? std::string() : d.error().message;
  };
  EXPECT_NE(damage(0, {0x20, 3}).find("time-domain"), std::string::npos) << damage(0, {0x20, 3});
  std::vector<std::uint8_t> predicted = enc->segments[0];  // channel 0's body, now predicted from channel 3
  predicted.insert(predicted.begin() + 1, 3);
  predicted[0] = static_cast<std::uint8_t>(predicted[0] | 1);
  EXPECT_NE(damage(0, predicted).find("time-domain"), std::string::npos) << damage(0, predicted);
}

// Time-first segments (encode_block): at 0.1 mm the shipped c3d.org dance's noise makes many segments cheaper in
// the time domain, chosen by estimate without a DCT coding; some of those candidates the block's DCT ratio sends
// back to the DCT, coded after the others, some without the reference they had (when it went to the time domain).
// Every sample is within the bound by the decoder, the encoder's measure is the decoder's, and two threads write
// the same bytes as one (the ratio is the block's own).
TEST(MocarcDct, TimeFirstSegments) {
  auto rec = read_recording((std::filesystem::path(MOCARC_SOURCE_DIR) / "samples" / "c3dorg_dance1.c3d").string());
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const ChannelSet cs = channels_from_recording(*rec);
  EncodeOptions o;
  o.target.value = 0.1;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok()) << enc.error().message;
  std::size_t time = 0, dct = 0;
  for (const auto& seg : enc->segments) {
    if (seg.empty()) continue;
    if (seg[0] != 0xFF && (seg[0] & 0x40)) ++time;
    else if (seg[0] != 0x20) ++dct;
  }
  EXPECT_GT(time, 0u);
  EXPECT_GT(dct, 0u);
  auto dec = decode_all(dct_scheme(), *enc);
  ASSERT_TRUE(dec.ok()) << dec.error().message;
  const ChannelErrors e = measure_errors(cs, *dec);
  for (std::size_t c = 0; c < cs.n_channels; ++c) EXPECT_LE(e.max_abs_error[c], 0.1) << "channel " << c;
  EXPECT_EQ(enc->max_abs_error, e.max_abs_error);
  o.threads = 2;
  auto two = dct_scheme().encode(cs, o);
  ASSERT_TRUE(two.ok()) << two.error().message;
  EXPECT_EQ(two->segments, enc->segments);
}

TEST(MocarcDct, RejectsBadLayouts) {
  const ChannelSet cs = make_channels(100, 3, 0.2, 0.0, 10);
  EncodeOptions o;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok());
  EncodedSet bad = *enc;
  bad.layout.params = {{"version", std::int64_t{1}}};
  EXPECT_FALSE(decode_all(dct_scheme(), bad).ok());
  bad = *enc;
  bad.layout.params = {{"version", std::int64_t{99}}, {"bound", 0.5}};
  EXPECT_FALSE(decode_all(dct_scheme(), bad).ok());
  // Version 1 (unreleased, superseded by v2's correction contexts) is rejected by name, not misdecoded.
  bad = *enc;
  bad.layout.params = {{"version", std::int64_t{1}}, {"bound", 0.5}};
  auto v1 = decode_all(dct_scheme(), bad);
  ASSERT_FALSE(v1.ok());
  EXPECT_NE(v1.error().message.find("version 1 is not supported"), std::string::npos) << v1.error().message;
  bad = *enc;
  bad.layout.block_frames = 0;
  EXPECT_FALSE(decode_all(dct_scheme(), bad).ok());
}

TEST(MocarcDct, ErrorRateTargetHolds) {
  const ChannelSet cs = make_channels(3000, 6, 0.3, 0.02, 12, 800.0, 300.0);
  for (double rate : {1e-3, 1e-4}) {
    EncodeOptions o;
    o.target = {TargetKind::max_error_rate, rate};
    auto enc = dct_scheme().encode(cs, o);
    ASSERT_TRUE(enc.ok()) << enc.error().message;
    auto dec = decode_all(dct_scheme(), *enc);
    ASSERT_TRUE(dec.ok());
    const ChannelErrors e = measure_errors(cs, *dec);
    for (double r : e.error_rate) EXPECT_LE(r, rate);
  }
}

TEST(MocarcDct, DecodeIsDeterministic) {
  // 4000 frames: two blocks, encoded in parallel with 2 threads; 1500 frames: one block, its channels in parallel.
  for (std::size_t frames : {1500, 4000}) {
    const ChannelSet c = make_channels(frames, 6, 0.2, 0.0, 13);
    EncodeOptions one, two;
    two.threads = 2;
    auto e1 = dct_scheme().encode(c, one), e2 = dct_scheme().encode(c, two);
    ASSERT_TRUE(e1.ok() && e2.ok());
    EXPECT_EQ(e1->segments, e2->segments) << frames << " frames";
  }
  const ChannelSet cs = make_channels(4000, 3, 0.2, 0.0, 13);
  EncodeOptions o;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok());
  auto a = decode_all(dct_scheme(), *enc), b = decode_all(dct_scheme(), *enc);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b);
}

// Without check_by_decoding the encoder reports its own reconstruction: it must be, bit for bit, what the
// decoder makes of the bytes (all-gap, gapped and predicted segments, several blocks, a short last block).
TEST(MocarcDct, OwnReconstructionIsTheDecode) {
  ChannelSet cs = make_channels(4500, 12, 0.3, 0.05, 21, 500.0);
  for (std::size_t f = 0; f < cs.n_frames; ++f) cs.valid[7 * cs.n_frames + f] = 0;  // an all-gap channel
  for (unsigned threads : {1u, 2u}) {
    EncodeOptions o;
    o.target.value = 0.5;
    o.threads = threads;
    o.check_by_decoding = false;
    auto enc = dct_scheme().encode(cs, o);
    ASSERT_TRUE(enc.ok()) << enc.error().message;
    std::size_t predicted = 0;
    for (const auto& seg : enc->segments) predicted += seg.size() > 2 && seg[2] != 0;  // reference field (spec §3.1)
    EXPECT_GT(predicted, 0u) << "no predicted segment: the test would not cover references";
    auto dec = decode_all(dct_scheme(), *enc);
    ASSERT_TRUE(dec.ok());
    ASSERT_EQ(enc->decoded.size(), dec->size());
    for (std::size_t i = 0; i < dec->size(); ++i)
      ASSERT_EQ(std::bit_cast<std::uint64_t>(enc->decoded[i]), std::bit_cast<std::uint64_t>((*dec)[i])) << "value " << i;
    o.check_by_decoding = true;
    auto enc2 = dct_scheme().encode(cs, o);
    ASSERT_TRUE(enc2.ok());
    EXPECT_EQ(enc->segments, enc2->segments);
    EXPECT_EQ(enc->max_abs_error, enc2->max_abs_error);
  }
}

// Without keep_decoded the encoder keeps no recording-sized array: its per-channel sums (spec/FORMAT.md §8.2)
// and errors, measured block by block on its own reconstruction, must be those of the decode.
TEST(MocarcDct, DecodedSumsWithoutTheValues) {
  ChannelSet cs = make_channels(4500, 9, 0.3, 0.05, 33, 500.0);
  for (std::size_t f = 0; f < cs.n_frames; ++f) cs.valid[4 * cs.n_frames + f] = 0;  // an all-gap channel
  EncodeOptions o;
  o.target.value = 0.5;
  o.check_by_decoding = false;
  o.keep_decoded = false;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok()) << enc.error().message;
  EXPECT_TRUE(enc->decoded.empty());
  ASSERT_EQ(enc->decoded_channel_sums.size(), cs.n_channels);
  auto dec = decode_all(dct_scheme(), *enc);
  ASSERT_TRUE(dec.ok());
  const ChannelErrors e = measure_errors(cs, *dec);
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    double sum = 0, weighted_abs = 0;
    for (std::size_t f = 0; f < cs.n_frames; ++f) {
      if (!cs.is_valid(c, f)) continue;
      const double w = decoded_sum_weight(3 * f + c % 3), x = (*dec)[c * cs.n_frames + f];
      sum += w * x;
      weighted_abs += w * std::fabs(x);
    }
    EXPECT_LE(std::fabs(enc->decoded_channel_sums[c] - sum), 1e-12 * weighted_abs) << "channel " << c;
    EXPECT_EQ(enc->max_abs_error[c], e.max_abs_error[c]) << "channel " << c;
    EXPECT_NEAR(enc->error_rate[c], e.error_rate[c], 1e-12 * e.error_rate[c]) << "channel " << c;
  }
  EXPECT_EQ(enc->decoded_channel_sums[4], 0.0);  // no valid sample
  // The same bytes as with the values kept.
  o.keep_decoded = true;
  auto kept = dct_scheme().encode(cs, o);
  ASSERT_TRUE(kept.ok());
  EXPECT_EQ(kept->segments, enc->segments);
  EXPECT_EQ(kept->decoded.size(), cs.x.size());
}

// Dumps segments and the C++ decode, then runs tests/python/check_mocarc_dct.py (spec/reference_decoder), for an
// absolute bound (default headers, references) and an error-rate target (a bound_shift per channel: headers with
// their step fields, spec §3).
TEST(MocarcDct, PythonReferenceDecoderAgrees) {
  if (std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 with numpy is absent: skipping the reference-decoder check";
  // 4771 frames: blocks of 2048, 2048 and 675 (an odd transform length, spec §7.1), with references; then the
  // dance sample (41 markers, 4771 frames), with second references (spec §3.1, version 7).
  ChannelSet synthetic = make_channels(4771, 6, 0.3, 0.05, 14, 500.0);
  for (std::size_t f = 0; f < synthetic.n_frames; ++f) synthetic.valid[5 * synthetic.n_frames + f] = 0;  // an all-gap channel
  const ChannelSet dance = dance_channels(4771);
  const ChannelSet twice = with_duplicate_marker(synthetic, 0, 7);  // copy segments (spec §3.4, version 10)
  const ChannelSet jumpy = jumpy_channels(3000);                    // time-domain segments (spec §3.5, version 11)
  const ChannelSet fine = dance_channels(1200);                     // at 0.1 mm, Rice-coded ones (§3.5.2, version 12)
  for (const int run : {0, 1, 2, 3, 4, 5}) {
    const bool rate = run == 1;
    const ChannelSet& cs = run == 2 ? dance : run == 3 ? twice : run == 4 ? jumpy : run == 5 ? fine : synthetic;
    test::TempDir dir;
    EncodeOptions o;
    o.target = rate ? Target{TargetKind::max_error_rate, 1e-3} : Target{TargetKind::max_abs_error, run == 5 ? 0.1 : 0.5};
    auto enc = dct_scheme().encode(cs, o);
    ASSERT_TRUE(enc.ok());
    auto dec = decode_all(dct_scheme(), *enc);
    ASSERT_TRUE(dec.ok());
    const EncodedLayout& L = enc->layout;
    std::size_t explicit_steps = 0, predicted = 0, predicted2 = 0, copies = 0, time_domain = 0, rice = 0;
    {
      std::ofstream meta(dir.file("meta.txt"));
      meta.precision(17);
      meta << "bound " << std::get<double>(L.params[1].second) << "\n"
           << "n_frames " << L.n_frames << "\nn_channels " << L.n_channels << "\nblock_frames " << L.block_frames
           << "\nn_blocks " << L.n_blocks << "\n";
      for (std::size_t i = 0; i < enc->segments.size(); ++i) {
        const std::vector<std::uint8_t>& g = enc->segments[i];
        copies += g[0] == 0x20;
        time_domain += g[0] != 0xFF && (g[0] & 0x40) != 0;
        rice += g[0] != 0xFF && (g[0] & 0x60) == 0x60;
        explicit_steps += g[0] != 0xFF && (g[0] & 0x80) != 0;
        predicted += g[0] != 0xFF && (g[0] & 0x07) != 0;
        predicted2 += g[0] != 0xFF && (g[0] & 0x08) != 0;
        std::ofstream seg(dir.file("seg_" + std::to_string(i) + ".bin"), std::ios::binary);
        seg.write(reinterpret_cast<const char*>(g.data()), static_cast<std::streamsize>(g.size()));
      }
      std::ofstream exp(dir.file("expected.f64"), std::ios::binary);
      exp.write(reinterpret_cast<const char*>(dec->data()), static_cast<std::streamsize>(dec->size() * sizeof(double)));
    }
    if (run != 4) {
      EXPECT_GT(predicted, 0u);
    }
    EXPECT_EQ(time_domain > 0, run >= 4) << "run " << run << ": " << time_domain;
    EXPECT_EQ(rice > 0, run == 5) << "run " << run << ": " << rice;
    if (run == 2) {
      EXPECT_GT(predicted2, 0u);
    }
    EXPECT_EQ(copies, run == 3 ? 3 * L.n_blocks : 0u) << "run " << run;
    if (rate) EXPECT_GT(explicit_steps, 0u);
    else EXPECT_EQ(explicit_steps, 0u);
    const std::string cmd = std::string("/usr/bin/python3 ") + MOCARC_SOURCE_DIR + "/tests/python/check_mocarc_dct.py " +
                            dir.path().string();
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  }
}

// spec §6.2 (version 8): the tree symbol covers every magnitude: each bit length 0 to 62 (with the bit below the
// leading one 0 and 1, both signs; lengths from 8 escape) reads back as written.
TEST(MocarcDct, TreeSymbolsCoverEveryMagnitude) {
  using namespace detail::dct;
  SegmentSymbols s;
  s.coefficients.push_back(-12345);
  for (unsigned L = 0; L <= 62; ++L)
    for (std::uint64_t msb : {0u, 1u})
      for (int sign : {1, -1}) {
        if (L < 2 && (msb == 1 || (L == 0 && sign < 0))) continue;
        const std::uint64_t a = L == 0 ? 0 : L == 1 ? 1 : (std::uint64_t{1} << (L - 1)) | (msb << (L - 2)) | ((std::uint64_t{1} << (L - 2)) - 1) / 3;
        s.coefficients.push_back(sign * static_cast<std::int64_t>(a));
      }
  s.coefficients.push_back(1);
  s.corrections = {{3, -1}, {4, 7}};
  std::vector<std::uint8_t> bytes;
  write_segment(s, 400, bytes);
  SegmentSymbols r;
  bool all_gap = true;
  const Status st = read_segment(bytes, 400, r, all_gap);
  ASSERT_TRUE(st.ok()) << st.error().message;
  EXPECT_EQ(r.coefficients, s.coefficients);
  EXPECT_EQ(r.corrections, s.corrections);
}

// spec §3.3 (version 9): the dependent quantizers' values, for even, odd, zero and negative coded values; and
// segment_coefficients' walk of the states (by XOR, not by the table) against the spec's table on random coded
// values (small, so that runs of zeros, ones and twos come often).
TEST(MocarcDct, DependentQuantizersFollowTheSpec) {
  using namespace detail::dct;
  const unsigned next[4][2] = {{0, 2}, {2, 0}, {1, 3}, {3, 1}};  // spec §3.3: (even d, odd d)
  for (unsigned st = 0; st < 4; ++st)
    for (std::int64_t d : {0, 1, 2, 3, -1, -2, -3, -4, 1000001, -1000001}) {
      const std::int64_t sgn = (d > 0) - (d < 0);
      EXPECT_EQ(dependent_value(st, d), st < 2 ? 2 * d : 2 * d - sgn) << st << " " << d;
    }
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 200; ++trial) {
    SegmentSymbols s;
    s.half_steps = true;
    s.dependent = true;
    const std::size_t K = 1 + rng() % 300;
    for (std::size_t k = 0; k < K; ++k) s.coefficients.push_back(static_cast<std::int64_t>(rng() % 7) - 3);
    std::vector<std::int64_t> expect(K), q;
    unsigned st = 0;
    for (std::size_t k = 0; k < K; ++k) {
      expect[k] = dependent_value(k == 0 ? 0u : st, s.coefficients[k]);
      st = k == 0 ? 0u : next[st][s.coefficients[k] & 1];
    }
    for (const bool vector : {true, false}) {
      detail::dct::set_vector_loops(vector);
      ASSERT_TRUE(segment_coefficients(s, {}, q).ok());
      ASSERT_EQ(q, expect) << "trial " << trial << (vector ? "" : ", scalar");
    }
    detail::dct::set_vector_loops(true);
  }
}

// spec §3.3: a version-9 segment's values in half steps: 2 d without header bit 4, the dependent quantizers'
// values with it, the DC always 2 d; the flag survives a write and a read, and flipping it changes the values
// (it is read, not ignored) without making the segment damaged.
TEST(MocarcDct, DependentFlagSelectsTheValues) {
  using namespace detail::dct;
  SegmentSymbols s;
  s.half_steps = true;
  s.dependent = true;
  s.coefficients = {7, 3, -2, 0, 5, -1, 4, 1};
  std::vector<std::uint8_t> bytes;
  write_segment(s, 400, bytes);
  ASSERT_NE(bytes[0] & kHeaderDependent, 0);
  SegmentSymbols r;
  bool all_gap = true;
  ASSERT_TRUE(read_segment(bytes, 400, r, all_gap).ok());
  EXPECT_TRUE(r.half_steps);
  EXPECT_TRUE(r.dependent);
  EXPECT_EQ(r.coefficients, s.coefficients);
  std::vector<std::int64_t> q;
  ASSERT_TRUE(segment_coefficients(r, {}, q).ok());
  // states along d = 3, -2, 0, 5, -1, 4: 0 -> 2 (odd) -> 1 (even, Q1) -> 2 (even, Q0) -> 3 (odd, Q1) -> 1 -> 2
  const std::vector<std::int64_t> dependent = {14, 6, -3, 0, 9, -1, 8, 1};
  EXPECT_EQ(q, dependent);
  std::vector<std::uint8_t> flipped = bytes;
  flipped[0] = static_cast<std::uint8_t>(flipped[0] & ~kHeaderDependent);
  ASSERT_TRUE(read_segment(flipped, 400, r, all_gap).ok());
  EXPECT_FALSE(r.dependent);
  ASSERT_TRUE(segment_coefficients(r, {}, q).ok());
  const std::vector<std::int64_t> doubled = {14, 6, -4, 0, 10, -2, 8, 2};
  EXPECT_EQ(q, doubled);
  // Version 8 reads the same bytes with bit 4 reserved: damaged.
  EXPECT_FALSE(read_segment(bytes, 400, r, all_gap, 8).ok());
}

// spec §3.3: |value| >= 2^62 in half steps is damaged (a coded value of 2^61 doubles to 2^62).
TEST(MocarcDct, HalfStepValuesOutOfRangeAreDamaged) {
  using namespace detail::dct;
  SegmentSymbols s;
  s.half_steps = true;
  s.coefficients = {1, std::int64_t{1} << 61};
  std::vector<std::int64_t> q;
  EXPECT_FALSE(segment_coefficients(s, {}, q).ok());
  s.coefficients = {1, (std::int64_t{1} << 61) - 1};
  ASSERT_TRUE(segment_coefficients(s, {}, q).ok());
  EXPECT_EQ(q[1], (std::int64_t{1} << 62) - 2);
  // The same inside the 64-value blocks of the AVX2 walk, at their seams and in the tail after them, with the
  // vector loops on and off, dependent or not (a negative value too: 2^62 - 2 and -(2^62 - 1) are in range).
  for (const bool vector : {true, false}) {
    detail::dct::set_vector_loops(vector);
    for (const bool dependent : {false, true})
      for (const std::size_t at : {std::size_t{1}, std::size_t{40}, std::size_t{64}, std::size_t{65}, std::size_t{100},
                                   std::size_t{128}, std::size_t{129}, std::size_t{140}}) {
        SegmentSymbols big;
        big.half_steps = true;
        big.dependent = dependent;
        big.coefficients.assign(141, 1);
        big.coefficients[at] = std::int64_t{1} << 61;
        EXPECT_FALSE(segment_coefficients(big, {}, q).ok()) << at << " " << dependent << " " << vector;
        big.coefficients[at] = -(std::int64_t{1} << 61);
        EXPECT_FALSE(segment_coefficients(big, {}, q).ok()) << at << " " << dependent << " " << vector;
        big.coefficients[at] = (std::int64_t{1} << 61) - 1;
        EXPECT_TRUE(segment_coefficients(big, {}, q).ok()) << at << " " << dependent << " " << vector;
      }
  }
  detail::dct::set_vector_loops(true);
}

// The encoder codes dance motion with the dependent quantizers (spec §8), and the decode is within the bound.
TEST(MocarcDct, EncoderQuantizesDependently) {
  const ChannelSet cs = dance_channels(3000);
  EncodeOptions o;
  o.target.value = 0.5;
  auto enc = dct_scheme().encode(cs, o);
  ASSERT_TRUE(enc.ok()) << enc.error().message;
  std::size_t dependent = 0, coded = 0;
  for (const auto& seg : enc->segments) {
    if (seg.empty() || seg[0] == detail::dct::kAllGapSegment) continue;
    ++coded;
    if ((seg[0] & detail::dct::kHeaderDependent) != 0) ++dependent;
  }
  EXPECT_GT(coded, 0u);
  EXPECT_EQ(dependent, coded);
  auto dec = decode_all(dct_scheme(), *enc);
  ASSERT_TRUE(dec.ok()) << dec.error().message;
  EXPECT_LE(max_valid_error(cs, *dec), 0.5);
}

// spec §6.1 (version 8): the decoder's walk of the band groups is the defining division, for block lengths below,
// at and above 2048 (the one-block layout goes to 8192 frames).
TEST(MocarcDct, TreeBandWalkIsTheDivision) {
  using namespace detail::dct;
  for (std::size_t N : {1u, 2u, 6u, 240u, 400u, 960u, 2048u, 2050u, 5184u, 8192u}) {
    TreeBandWalk walk(N);
    for (std::size_t k = 1; k < N; ++k) ASSERT_EQ(walk.at(k), tree_band_group(k, N)) << "N " << N << " k " << k;
  }
  EXPECT_EQ(tree_band_group(2, 2048), 0u);
  EXPECT_EQ(tree_band_group(3, 2048), 1u);
  EXPECT_EQ(tree_band_group(191, 2048), 6u);
  EXPECT_EQ(tree_band_group(192, 2048), 7u);
  EXPECT_EQ(tree_band_group(24, 256), 7u);  // f = 192
  EXPECT_EQ(tree_band_group(5, 8192), 0u);  // f = 1
}

// spec §7.1: the transform length is the smallest 2^a 3^b 5^c >= n; checked against the definition by trial
// division for every block length up to 2^14 and a few far beyond.
TEST(MocarcDct, TransformLengthIsTheSmallestTwoThreeFiveNumber) {
  using namespace detail::dct;
  auto smooth = [](std::size_t m) {  // every prime factor at most 5
    for (std::size_t f = 2; f <= m; ++f)
      for (; m % f == 0; m /= f)
        if (f > 5) return false;
    return true;
  };
  EXPECT_FALSE(is_transform_length(0));
  std::size_t expect = 1;
  for (std::size_t n = 1; n <= (1u << 14); ++n) {
    ASSERT_EQ(is_transform_length(n), smooth(n)) << n;
    if (expect < n) expect = n;
    while (!smooth(expect)) ++expect;
    ASSERT_EQ(transform_length(n), expect) << n;
  }
  EXPECT_EQ(transform_length(2049), 2160u);
  EXPECT_EQ(transform_length((std::size_t{1} << 20) + 1), 1049760u);  // 2^5 3^8 5
  EXPECT_TRUE(is_transform_length(std::size_t{1} << 62));
  EXPECT_FALSE(is_transform_length((std::size_t{1} << 62) * 3 / 2 + 7));
}

// spec §5.1: the range coder round trip over long random runs of adaptive bits (probabilities driven to both
// extremes, so that low often passes 2^64 and carries into the word before it) mixed with direct bits; the decoder
// finds where the range-coded part ends (§4 step 7), whatever the raw part's bytes after it.
TEST(MocarcDct, RangeCoderRoundTripsWithCarries) {
  using namespace detail::dct;
  std::mt19937_64 rng(5);
  for (int round = 0; round < 40; ++round) {
    const int n = 1 + static_cast<int>(rng() % 20000);
    std::vector<std::uint16_t> models(8, kProbInit);
    std::vector<std::pair<unsigned, unsigned>> bits;  // (model, bit)
    std::vector<std::pair<std::uint64_t, unsigned>> direct;
    RangeEncoder rc;
    for (int i = 0; i < n; ++i) {
      const unsigned m = static_cast<unsigned>(rng() % models.size());
      // model m's bits are 1 with probability m / 7: models 0 and 7 are driven to the extremes
      const unsigned bit = rng() % 7 < m ? 1u : 0u;
      rc.encode_bit(models[m], bit);
      bits.emplace_back(m, bit);
      if (rng() % 5 == 0) {
        const unsigned k = static_cast<unsigned>(rng() % 12);
        const std::uint64_t v = rng() & ((std::uint64_t{1} << k) - 1);
        rc.encode_direct(v, k);
        direct.emplace_back(v, k);
      }
    }
    std::vector<std::uint8_t> body = rc.finish();
    const std::vector<std::uint8_t>& raw = rc.raw();
    body.insert(body.end(), raw.rbegin(), raw.rend());
    std::fill(models.begin(), models.end(), kProbInit);
    RangeDecoder rd(body.data(), body.size(), BackwardRawBitReader(body.data(), body.size()));
    for (const auto& [m, bit] : bits) ASSERT_EQ(rd.decode_bit(models[m]), bit) << "round " << round;
    // the direct bits went to their own part: read after the adaptive ones, in the order they were written
    for (const auto& [v, k] : direct) ASSERT_EQ(rd.decode_direct(k), v) << "round " << round;
    EXPECT_TRUE(rd.finished_cleanly()) << "round " << round;
  }
}

// spec §5.3: direct values of 0 to 64 bits, most significant bit first, packed from each byte's most significant
// bit, the last byte padded with zeros, read back as written and exactly to the end.
TEST(MocarcDct, DirectBitsReadBackAsWritten) {
  using namespace detail::dct;
  std::mt19937_64 rng(17);
  for (int round = 0; round < 200; ++round) {
    std::vector<std::uint8_t> bytes;
    RawBitWriter w(bytes);
    std::vector<std::pair<std::uint64_t, unsigned>> put;
    std::size_t bits = 0;
    const int count = static_cast<int>(rng() % 300);
    for (int i = 0; i < count; ++i) {
      const unsigned n = rng() % 8 == 0 ? static_cast<unsigned>(rng() % 65) : static_cast<unsigned>(rng() % 7);
      const std::uint64_t v = rng();
      w.put(v, n);
      put.emplace_back(n == 64 ? v : v & ((std::uint64_t{1} << n) - 1), n);  // the value's low n bits
      bits += n;
    }
    w.finish();
    ASSERT_EQ(bytes.size(), (bits + 7) / 8);
    RawBitReader r(bytes.data(), bytes.size());
    for (const auto& [v, n] : put) ASSERT_EQ(r.get(n), v) << n << " bits";
    EXPECT_TRUE(r.consumed_exactly());
  }
}

// spec §6.2 (version 8): an escape whose bit length would exceed 62 (|q| >= 2^62) is damaged.
TEST(MocarcDct, TreeEscapeBeyondTheLimitIsDamaged) {
  using namespace detail::dct;
  for (unsigned L : {62u, 63u}) {
    ModelsV8 m;
    m.reset();
    RangeEncoder rc;
    const auto gamma = [&](std::uint16_t* models, std::uint64_t v) {  // spec §5.4
      const unsigned len = static_cast<unsigned>(std::bit_width(v));
      for (unsigned i = 0; i + 1 < len; ++i) rc.encode_bit(models[i], 1);
      if (len < kGammaLen) rc.encode_bit(models[len - 1], 0);
      rc.encode_direct(v, len - 1);
    };
    gamma(m.count, 3);          // K = 2
    rc.encode_bit(m.dc_zero[0], 0);
    std::uint16_t* tm = m.tree[tree_context(tree_band_group(1, 400), 0)];
    unsigned node = 0;
    for (unsigned i = kTreeLevels; i-- > 0;) {  // S = 15: an escape, the bit below the leading one 1
      rc.encode_bit(tm[node], 1);
      node = 2 * node + 2;
    }
    gamma(m.esc[0], L - (kTreeEscapeLength - 1));
    rc.encode_direct(0, 1);                         // the sign
    rc.encode_direct(~std::uint64_t{0}, L - 2);     // the bits below
    gamma(m.ncorr, 1);
    std::vector<std::uint8_t> bytes{0x00};
    const std::vector<std::uint8_t>& range_part = rc.finish();
    const std::vector<std::uint8_t>& raw_part = rc.raw();
    bytes.insert(bytes.end(), range_part.begin(), range_part.end());
    bytes.insert(bytes.end(), raw_part.rbegin(), raw_part.rend());
    SegmentSymbols r;
    bool all_gap = true;
    const Status st = read_segment(bytes, 400, r, all_gap);
    if (L == 62) {
      ASSERT_TRUE(st.ok()) << st.error().message;
      EXPECT_EQ(r.coefficients.at(1), static_cast<std::int64_t>((std::uint64_t{1} << 62) - 1));
    } else {
      ASSERT_FALSE(st.ok());
      EXPECT_NE(st.error().message.find("coefficient out of range"), std::string::npos) << st.error().message;
    }
  }
}

// spec §3 (version 7): every header form reads back as written: the default step in the header byte alone, the
// step fields, a coded weight, a weight byte, and a second reference with its signed weight byte. A predicted
// segment's correction models start from the ones given (its reference's final ones, spec §5.2).
TEST(MocarcDct, SegmentHeadersReadBack) {
  using namespace detail::dct;
  Models start;
  start.reset();
  start.gap[0] = 300;  // not the table's: a predicted segment must be read with the models it was written with
  start.csign[1] = 1900;
  CorrectionModels init;
  init.save(start);
  for (unsigned shift : {0u, 3u})
    for (unsigned step : {kDefaultStepCode, 140u})
      for (std::size_t ref : {kNoReference, std::size_t{4}, std::size_t{300}})
        for (unsigned weight : {16u, 12u, 18u, 5u, 255u})
          for (std::size_t ref2 : {kNoReference, std::size_t{9}, std::size_t{200}})
            for (int weight2 : {-128, 3, 127}) {
              if ((ref == kNoReference && (weight != 16 || ref2 != kNoReference)) || (ref2 == kNoReference && weight2 != 3)) continue;
              SegmentSymbols s;
              s.bound_shift = shift;
              s.step_code = step;
              s.reference = ref;
              s.weight = ref == kNoReference ? kWeightOne : weight;
              s.reference2 = ref2;
              s.weight2 = ref2 == kNoReference ? 0 : weight2;
              s.coefficients = {-4000, 0, 12, -1, 0, 0, 3};
              s.corrections = {{7, 1}, {8, -2}, {100, 1}};
              const CorrectionModels* models = ref == kNoReference ? nullptr : &init;
              std::vector<std::uint8_t> bytes;
              CorrectionModels written;
              write_segment(s, 400, bytes, models, &written);
              const bool coded = weight == 16 || weight == 12 || weight == 18;
              const std::size_t header = 1 + (shift != 0 || step != kDefaultStepCode ? 2 : 0) +
                                         (ref == kNoReference ? 0 : (ref < 128 ? 1 : 2) + (coded ? 0 : 1)) +
                                         (ref2 == kNoReference ? 0 : (ref2 < 128 ? 1 : 2) + 1);
              SegmentSymbols r;
              bool all_gap = true;
              CorrectionModels read;
              ASSERT_TRUE(read_segment(bytes, 400, r, all_gap, kFormatVersion, models, &read).ok());
              EXPECT_FALSE(all_gap);
              EXPECT_EQ(r.bound_shift, shift);
              EXPECT_EQ(r.step_code, step);
              EXPECT_EQ(r.reference, ref);
              EXPECT_EQ(r.weight, s.weight);
              EXPECT_EQ(r.reference2, ref2);
              EXPECT_EQ(r.weight2, s.weight2);
              EXPECT_EQ(r.coefficients, s.coefficients);
              EXPECT_EQ(r.corrections, s.corrections);
              EXPECT_EQ(std::memcmp(&read, &written, sizeof read), 0);
              SegmentSymbols h;
              ASSERT_TRUE(read_segment_references(bytes, h, all_gap).ok());
              EXPECT_EQ(h.reference, ref);
              EXPECT_EQ(h.reference2, ref2);
              // The body is the range-coded part and the raw part (the direct bits, whole bytes): no length field.
              SegmentSymbols body_only = s;
              body_only.bound_shift = 0;
              body_only.step_code = kDefaultStepCode;
              body_only.reference = kNoReference;
              std::vector<std::uint8_t> plain;
              write_segment(body_only, 400, plain, models);
              EXPECT_EQ(bytes.size(), header + plain.size() - 1);
              EXPECT_EQ(plain[0], 0u);
              if (ref != kNoReference) {
                // Without its reference's models it is not read; with the table's its corrections differ.
                EXPECT_FALSE(read_segment(bytes, 400, r, all_gap).ok());
                std::vector<std::uint8_t> from_table;
                write_segment(s, 400, from_table);
                EXPECT_NE(from_table, bytes);
              }
            }
}

}  // namespace
// The spec's tables of initial probabilities are the code's: Appendix A (version 4) and Appendix B (version 3),
// so that a decoder written from the spec alone starts its models where mocarc does.
std::vector<long> spec_appendix(const std::string& heading) {
  std::ifstream f(std::filesystem::path(MOCARC_SOURCE_DIR) / "spec" / "CODEC-mocarc-dct.md");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str();
  const std::size_t at = text.find(heading);
  if (at == std::string::npos) return {};
  const std::size_t open = text.find("```\n", at), close = text.find("```", open + 4);
  std::vector<long> values;
  std::string body = text.substr(open + 4, close - open - 4);
  for (char& ch : body)
    if (ch == ',') ch = ' ';
  std::istringstream in(body);
  for (long v; in >> v;) values.push_back(v);
  return values;
}

TEST(MocarcDct, SpecTablesAreTheCodes) {
  const std::vector<long> a = spec_appendix("## Appendix A"), b = spec_appendix("## Appendix B"), c = spec_appendix("## Appendix C");
  ASSERT_EQ(a.size(), std::size(detail::dct::kInitProbsV8));
  ASSERT_EQ(b.size(), std::size(detail::dct::kInitProbsV3));
  ASSERT_EQ(c.size(), std::size(detail::dct::kInitProbs));
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], detail::dct::kInitProbsV8[i]) << "Appendix A value " << i;
  for (std::size_t i = 0; i < b.size(); ++i) EXPECT_EQ(b[i], detail::dct::kInitProbsV3[i]) << "Appendix B value " << i;
  for (std::size_t i = 0; i < c.size(); ++i) EXPECT_EQ(c[i], detail::dct::kInitProbs[i]) << "Appendix C value " << i;
}

}  // namespace mocarc
