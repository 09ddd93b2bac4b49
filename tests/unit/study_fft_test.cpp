// Tests of the `study-fft` scheme (spec/CODEC-study-fft.md): the target holds on every valid sample, gaps are
// excluded, partial decodes are exact slices, the study's seam effect, damaged segments, and the reference decoder.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <iostream>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "codec/schemes.hpp"
#include "codec/study_fft.hpp"
#include "mocarc/codec.hpp"
#include "test_support.hpp"

namespace mocarc {
namespace {

const Scheme& scheme() { return detail::study_fft_scheme(); }

// Signals in mm around a non-zero origin (the study's eq. 2 divides by the coordinate).
enum class Sig { sine, walk, piecewise };

ChannelSet make_set(std::size_t n_frames, std::size_t n_channels, Sig sig, unsigned seed, double gap_fraction = 0) {
  ChannelSet cs;
  cs.n_frames = n_frames;
  cs.n_channels = n_channels;
  cs.rate_hz = 120;
  cs.x.resize(n_frames * n_channels);
  cs.valid.assign(n_frames * n_channels, 1);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  for (std::size_t c = 0; c < n_channels; ++c) {
    double walk = 800.0 + 100.0 * static_cast<double>(c), level = 600.0 + 50.0 * static_cast<double>(c), slope = 0;
    const double freq = 0.5 + 0.3 * static_cast<double>(c);
    for (std::size_t f = 0; f < n_frames; ++f) {
      const double t = static_cast<double>(f) / 120.0;
      double v = 0;
      switch (sig) {
        case Sig::sine: v = 1000.0 + 80.0 * std::sin(2 * M_PI * freq * t) + 20.0 * std::sin(2 * M_PI * 3.1 * t); break;
        case Sig::walk:
          walk += noise(rng) * 0.8;
          v = walk + noise(rng) * 0.3;
          break;
        case Sig::piecewise:
          if (f % 700 == 0) {
            level += (uni(rng) - 0.5) * 200.0;
            slope = (uni(rng) - 0.5) * 0.5;
          }
          level += slope;
          v = level + noise(rng) * 0.2;
          break;
      }
      cs.x[c * n_frames + f] = v;
    }
    // Gap runs of 1..60 frames; gap values are garbage that must never matter.
    if (gap_fraction > 0) {
      for (std::size_t f = 0; f < n_frames;) {
        if (uni(rng) < gap_fraction / 30.0) {
          const std::size_t len = 1 + static_cast<std::size_t>(uni(rng) * 60);
          for (std::size_t t = f; t < std::min(n_frames, f + len); ++t) {
            cs.valid[c * n_frames + t] = 0;
            cs.x[c * n_frames + t] = (t % 2) ? std::nan("") : 1e30;
          }
          f += len;
        } else {
          ++f;
        }
      }
    }
  }
  return cs;
}

// Independent check of the target on every valid sample of the real decode.
void expect_target_holds(const ChannelSet& cs, const EncodedSet& set, const Target& target, const std::string& what) {
  auto dec = decode_all(scheme(), set);
  ASSERT_TRUE(dec.ok()) << what << ": " << dec.error().message;
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    double worst = 0, rate = 0;
    std::size_t n = 0;
    for (std::size_t f = 0; f < cs.n_frames; ++f) {
      if (!cs.is_valid(c, f)) continue;
      const double e = std::fabs((*dec)[c * cs.n_frames + f] - cs.value(c, f));
      ASSERT_TRUE(std::isfinite(e)) << what;
      worst = std::max(worst, e);
      rate += e / std::fabs(cs.value(c, f));
      ++n;
      if (target.kind == TargetKind::max_abs_error) {
        ASSERT_LE(e, target.value) << what << " channel " << c << " frame " << f;
      }
    }
    if (n) rate /= static_cast<double>(n);
    if (target.kind == TargetKind::max_error_rate) {
      EXPECT_LE(rate, target.value) << what << " channel " << c;
    }
    EXPECT_DOUBLE_EQ(set.max_abs_error[c], worst) << what;
    EXPECT_NEAR(set.error_rate[c], rate, 1e-12 + 1e-9 * rate) << what;
  }
}

TEST(StudyFft, RegisteredUnderItsName) {
  ASSERT_NE(find_scheme("study-fft"), nullptr);
  EXPECT_EQ(find_scheme("study-fft")->name(), "study-fft");
}

TEST(StudyFft, BoundHoldsOnEveryValidSampleAcrossModes) {
  const Sig sigs[] = {Sig::sine, Sig::walk, Sig::piecewise};
  const std::size_t windows[] = {128, 1024, 100};
  for (Sig sig : sigs)
    for (std::size_t N : windows)
      for (bool overlapped : {false, true})
        for (Selection sel : {Selection::frequency, Selection::power})
          for (TargetKind kind : {TargetKind::max_abs_error, TargetKind::max_error_rate}) {
            const ChannelSet cs = make_set(2500, 2, sig, static_cast<unsigned>(N) + 7, 0.05);
            EncodeOptions o;
            o.window = N;
            o.overlap = overlapped ? N / 4 : 0;
            o.select = sel;
            o.target = {kind, kind == TargetKind::max_abs_error ? 0.5 : 1e-4};
            o.threads = 2;
            const std::string what = "sig " + std::to_string(static_cast<int>(sig)) + " N " + std::to_string(N) +
                                     (overlapped ? " overlapped" : " side-by-side") +
                                     (sel == Selection::power ? " power" : " frequency") +
                                     (kind == TargetKind::max_abs_error ? " abs" : " rate");
            auto set = scheme().encode(cs, o);
            ASSERT_TRUE(set.ok()) << what << ": " << set.error().message;
            EXPECT_GT(set->coefficients_kept, 0u) << what;
            expect_target_holds(cs, *set, o.target, what);
          }
}

TEST(StudyFft, ShortSeriesAndOddLengths) {
  // A series shorter than the window uses one window of its own length; lengths 300 and 100 work too.
  for (std::size_t n : {1u, 2u, 37u, 300u, 1023u, 1025u, 3001u})
    for (std::size_t N : {1024u, 300u, 100u}) {
      const ChannelSet cs = make_set(n, 2, Sig::walk, 3);
      EncodeOptions o;
      o.window = N;
      o.overlap = N / 3;
      o.target = {TargetKind::max_abs_error, 0.2};
      auto set = scheme().encode(cs, o);
      ASSERT_TRUE(set.ok()) << n << " " << N << ": " << set.error().message;
      expect_target_holds(cs, *set, o.target, "n " + std::to_string(n) + " N " + std::to_string(N));
      if (n <= N) {
        EXPECT_EQ(std::get<std::int64_t>(set->layout.params[0].second), static_cast<std::int64_t>(n));
      }
    }
}

TEST(StudyFft, GapsAreExcludedAndAllGapChannelStoresNothing) {
  ChannelSet cs = make_set(3000, 3, Sig::walk, 11, 0.2);
  for (std::size_t f = 0; f < cs.n_frames; ++f) {  // channel 2: all gaps
    cs.valid[2 * cs.n_frames + f] = 0;
    cs.x[2 * cs.n_frames + f] = std::nan("");
  }
  EncodeOptions o;
  o.window = 128;
  o.overlap = 32;
  o.target = {TargetKind::max_abs_error, 0.3};
  auto set = scheme().encode(cs, o);
  ASSERT_TRUE(set.ok()) << set.error().message;
  expect_target_holds(cs, *set, o.target, "gaps");
  EXPECT_EQ(set->max_abs_error[2], 0.0);
  auto dec = decode_all(scheme(), *set);
  ASSERT_TRUE(dec.ok());
  for (std::size_t f = 0; f < cs.n_frames; ++f) ASSERT_EQ((*dec)[2 * cs.n_frames + f], 0.0);
  // Into a caller's buffer: every value written (none of the NaNs it held survives), the same values.
  std::vector<double> into(cs.x.size(), std::nan(""));
  ASSERT_TRUE(decode_all(scheme(), *set, into).ok());
  for (std::size_t i = 0; i < into.size(); ++i) ASSERT_EQ(into[i], (*dec)[i]) << i;
  std::vector<double> small(cs.x.size() - 1);
  EXPECT_FALSE(decode_all(scheme(), *set, small).ok());

  // The same channels with only channel 2 removed keep the same count: channel 2 contributed nothing.
  ChannelSet two = cs;
  two.n_channels = 2;
  two.x.resize(2 * cs.n_frames);
  two.valid.resize(2 * cs.n_frames);
  auto set2 = scheme().encode(two, o);
  ASSERT_TRUE(set2.ok());
  EXPECT_EQ(set2->coefficients_kept, set->coefficients_kept);

  // Gap values do not influence the result beyond the fill: changing the garbage changes nothing.
  ChannelSet other = cs;
  for (std::size_t i = 0; i < other.x.size(); ++i)
    if (!other.valid[i]) other.x[i] = -12345.0;
  auto set3 = scheme().encode(other, o);
  ASSERT_TRUE(set3.ok());
  EXPECT_EQ(set3->segments, set->segments);
}

TEST(StudyFft, PartialDecodeIsTheExactSliceAndReadsOnlyNeededBlocks) {
  const ChannelSet cs = make_set(9000, 4, Sig::walk, 5, 0.05);
  for (std::size_t overlap : {0u, 300u}) {
    EncodeOptions o;
    o.window = 1024;
    o.overlap = overlap;
    o.select = Selection::power;
    o.target = {TargetKind::max_abs_error, 0.4};
    auto set = scheme().encode(cs, o);
    ASSERT_TRUE(set.ok()) << set.error().message;
    auto full = decode_all(scheme(), *set);
    ASSERT_TRUE(full.ok());
    const EncodedLayout& L = set->layout;
    std::mt19937 rng(1);
    for (int trial = 0; trial < 40; ++trial) {
      std::size_t a = rng() % cs.n_frames, b = rng() % cs.n_frames;
      if (a > b) std::swap(a, b);
      if (trial == 0) a = 0, b = cs.n_frames;
      if (trial == 1) a = L.block_frames, b = L.block_frames + 1;  // first frame of a block: needs the previous one
      ++b;
      b = std::min(b, cs.n_frames);
      const auto [b0, b1] = scheme().blocks_needed(L, a, b);
      std::set<std::size_t> fetched;
      SegmentFetcher fetch = [&](std::size_t c, std::size_t blk) -> Result<std::vector<std::uint8_t>> {
        fetched.insert(blk);
        return set->segments[c * L.n_blocks + blk];
      };
      DecodeRequest req;
      req.channels = {3, 1};
      req.frame_begin = a;
      req.frame_end = b;
      std::vector<double> out(2 * (b - a));
      ASSERT_TRUE(scheme().decode(L, fetch, req, out).ok());
      for (std::size_t blk : fetched) {
        EXPECT_GE(blk, b0);
        EXPECT_LE(blk, b1);
      }
      for (std::size_t i = 0; i < 2; ++i)
        ASSERT_EQ(std::memcmp(&out[i * (b - a)], &(*full)[req.channels[i] * cs.n_frames + a], (b - a) * sizeof(double)),
                  0)
            << "range [" << a << ", " << b << ") overlap " << overlap;
    }
    if (overlap) {  // a range starting at a block edge needs the previous block when windows overlap into it
      EXPECT_EQ(scheme().blocks_needed(L, L.block_frames, L.block_frames + 1).first, 0u);
    }
  }
}

// The study's seam effect (STUDY.md "Window placement"): with the same k, side-by-side windows have error peaks at
// the window edges, and overlapping windows with the crossfade lower them.
TEST(StudyFft, OverlapRemovesSeamPeaksAtSameK) {
  const ChannelSet cs = make_set(128 * 40, 1, Sig::walk, 21);
  auto errors_for = [&](std::size_t overlap) {
    EncodeOptions o;
    o.window = 128;
    o.overlap = overlap;
    o.select = Selection::frequency;
    detail::StudyFftTuning tune;
    tune.fixed_k = 6;
    auto set = detail::study_fft_encode(cs, o, tune);
    EXPECT_TRUE(set.ok());
    auto dec = decode_all(scheme(), *set);
    EXPECT_TRUE(dec.ok());
    std::vector<double> e(cs.n_frames);
    for (std::size_t f = 0; f < cs.n_frames; ++f) e[f] = std::fabs((*dec)[f] - cs.value(0, f));
    return e;
  };
  // Mean error within 3 frames of the side-by-side seams (multiples of 128) and elsewhere.
  auto seam_and_interior = [&](const std::vector<double>& e) {
    double seam = 0, interior = 0;
    std::size_t ns = 0, ni = 0;
    for (std::size_t f = 128; f + 128 < e.size(); ++f) {
      const std::size_t d = std::min(f % 128, 128 - f % 128);
      if (d <= 3) seam += e[f], ++ns;
      else if (d >= 20) interior += e[f], ++ni;
    }
    return std::pair{seam / static_cast<double>(ns), interior / static_cast<double>(ni)};
  };
  const auto [seam_sbs, interior_sbs] = seam_and_interior(errors_for(0));
  const auto [seam_ovl, interior_ovl] = seam_and_interior(errors_for(32));
  std::cout << "[seam] k=6 N=128: side-by-side seam " << seam_sbs << " interior " << interior_sbs
            << "; overlap 32 at the same frames " << seam_ovl << " interior " << interior_ovl << "\n";
  EXPECT_GT(seam_sbs, 2.0 * interior_sbs);  // error peaks at the window edges
  EXPECT_LT(seam_ovl, 0.5 * seam_sbs);      // overlapping removes them
}

TEST(StudyFft, DamagedSegmentIsAVerificationErrorNotACrash) {
  const ChannelSet cs = make_set(5000, 1, Sig::sine, 2);
  for (Selection sel : {Selection::power, Selection::frequency}) {
    EncodeOptions o;
    o.window = 128;
    o.overlap = 16;
    o.select = sel;
    o.target = {TargetKind::max_abs_error, 0.1};
    auto set = scheme().encode(cs, o);
    ASSERT_TRUE(set.ok());
    const std::vector<std::uint8_t> good = set->segments[0];
    ASSERT_GT(good.size(), 16u);
    std::vector<std::vector<std::uint8_t>> damaged;
    damaged.push_back({});
    damaged.emplace_back(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(good.size() / 2));
    damaged.emplace_back(good.begin(), good.end() - 1);
    for (std::size_t pos = 0; pos < good.size(); pos += std::max<std::size_t>(1, good.size() / 97)) {
      auto d = good;
      d[pos] ^= 0x5a;
      damaged.push_back(d);
    }
    std::vector<std::uint8_t> garbage(64, 0xff);
    damaged.push_back(garbage);
    for (const auto& d : damaged) {
      EncodedSet bad = *set;
      bad.segments[0] = d;
      auto dec = decode_all(scheme(), bad);
      if (dec.ok()) {
        // A flip that zstd cannot see (e.g. in an unused header bit) must at least decode identically.
        auto ref = decode_all(scheme(), *set);
        ASSERT_TRUE(ref.ok());
        EXPECT_EQ(*dec, *ref);
      } else {
        EXPECT_EQ(dec.error().kind, ErrorKind::verification) << dec.error().message;
      }
    }
    // Damaged parameters are caught too.
    EncodedSet bad = *set;
    bad.layout.params[0].second = std::int64_t{7};
    auto dec = decode_all(scheme(), bad);
    ASSERT_FALSE(dec.ok());
    EXPECT_EQ(dec.error().kind, ErrorKind::verification);
  }
}

TEST(StudyFft, KeptCoefficientsFallAsTheBoundLoosens) {
  const ChannelSet cs = make_set(6000, 3, Sig::walk, 9, 0.02);
  for (TargetKind kind : {TargetKind::max_abs_error, TargetKind::max_error_rate}) {
    const std::vector<double> bounds = kind == TargetKind::max_abs_error ? std::vector<double>{0.05, 0.2, 1, 5, 25}
                                                                         : std::vector<double>{1e-5, 1e-4, 1e-3, 1e-2};
    std::uint64_t prev = UINT64_MAX, first = 0, last = 0;
    for (double v : bounds) {
      EncodeOptions o;
      o.window = 1024;
      o.overlap = 256;
      o.target = {kind, v};
      auto set = scheme().encode(cs, o);
      ASSERT_TRUE(set.ok()) << set.error().message;
      expect_target_holds(cs, *set, o.target, "bound " + std::to_string(v));
      EXPECT_LE(set->coefficients_kept, prev) << "bound " << v;
      prev = set->coefficients_kept;
      if (!first) first = prev;
      last = prev;
    }
    EXPECT_LT(last * 4, first);
  }
}

TEST(StudyFft, TinyBoundUsesFloat64AndImpossibleTargetFailsCleanly) {
  const ChannelSet cs = make_set(2000, 1, Sig::walk, 4);
  EncodeOptions o;
  o.window = 128;
  o.target = {TargetKind::max_abs_error, 1e-9};  // far below float32 rounding of coefficients ~1e5
  auto set = scheme().encode(cs, o);
  ASSERT_TRUE(set.ok()) << set.error().message;
  expect_target_holds(cs, *set, o.target, "tiny");
  EncodeOptions o32 = o;
  o32.target.value = 1e-2;
  auto set32 = scheme().encode(cs, o32);
  ASSERT_TRUE(set32.ok());
  EXPECT_GT(set->segments[0].size(), set32->segments[0].size());

  // Study eq. 2 is undefined at a coordinate of exactly 0: that sample is left out of the rate, and the
  // rest of the channel still meets it.
  ChannelSet zero = make_set(500, 1, Sig::sine, 4);
  zero.x[100] = 0.0;
  EncodeOptions r;
  r.window = 128;
  r.target = {TargetKind::max_error_rate, 0.1};
  auto with_zero = scheme().encode(zero, r);
  ASSERT_TRUE(with_zero.ok()) << with_zero.error().message;
  EXPECT_LE(with_zero->error_rate[0], 0.1);

  EncodeOptions u;
  u.window = 128;
  u.overlap = 128;
  EXPECT_FALSE(scheme().encode(cs, u).ok());
}

// Deterministic across runs and thread counts.
TEST(StudyFft, SameBytesWithOneOrTwoThreads) {
  const ChannelSet cs = make_set(7000, 6, Sig::piecewise, 8, 0.05);
  EncodeOptions o;
  o.window = 1024;
  o.overlap = 128;
  o.select = Selection::power;
  o.target = {TargetKind::max_error_rate, 1e-4};
  o.threads = 1;
  auto a = scheme().encode(cs, o);
  o.threads = 2;
  auto b = scheme().encode(cs, o);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->segments, b->segments);
  EXPECT_EQ(a->coefficients_kept, b->coefficients_kept);
}

// A 10-minute recording: 41 markers at 120 Hz (72000 frames), window 1024. Reports speed and counts.
TEST(StudyFft, LongRecordingTiming) {
  const ChannelSet cs = make_set(72000, 123, Sig::walk, 17, 0.01);
  for (std::size_t overlap : {0u, 256u}) {
    EncodeOptions o;
    o.window = 1024;
    o.overlap = overlap;
    o.select = Selection::frequency;
    o.target = {TargetKind::max_abs_error, 0.5};
    o.threads = 2;
    const auto t0 = std::chrono::steady_clock::now();
    auto set = scheme().encode(cs, o);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(set.ok()) << set.error().message;
    std::size_t bytes = 0, valid = 0;
    for (const auto& s : set->segments) bytes += s.size();
    for (auto v : cs.valid) valid += v;
    double worst = 0;
    for (double e : set->max_abs_error) worst = std::max(worst, e);
    std::cout << "[long] 123 ch x 72000 frames, N=1024 overlap " << overlap << ", abs 0.5: " << secs << " s, kept "
              << set->coefficients_kept << " (compression rate "
              << static_cast<double>(set->coefficients_kept) / static_cast<double>(valid) << "), " << bytes
              << " bytes, worst error " << worst << "\n";
    EXPECT_LE(worst, 0.5);
    EXPECT_LT(secs, 60.0);
  }
}

// The reference decoder (spec/reference_decoder/study_fft.py) decodes segments dumped from C++ to within 1e-9.
TEST(StudyFft, ReferenceDecoderAgrees) {
  if (std::system("/usr/bin/python3 -c 'import numpy, zstandard' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 lacks numpy or zstandard: skipping the reference decoder test";
  int case_no = 0;
  for (Selection sel : {Selection::power, Selection::frequency})
    for (std::size_t overlap : {0u, 40u}) {
      test::TempDir dir;
      const ChannelSet cs = make_set(1500, 2, Sig::walk, 30 + static_cast<unsigned>(case_no++), 0.05);
      EncodeOptions o;
      o.window = 100;
      o.overlap = overlap;
      o.select = sel;
      o.target = {TargetKind::max_abs_error, sel == Selection::power ? 0.3 : 1e-9};  // 1e-9 forces float64 windows
      auto set = scheme().encode(cs, o);
      ASSERT_TRUE(set.ok()) << set.error().message;
      auto full = decode_all(scheme(), *set);
      ASSERT_TRUE(full.ok());
      const EncodedLayout& L = set->layout;
      {
        std::ofstream p(dir.file("params.txt"));
        p << "n_frames " << L.n_frames << "\nn_channels " << L.n_channels << "\nblock_frames " << L.block_frames
          << "\nn_blocks " << L.n_blocks << "\n";
        for (const auto& [k, v] : L.params) {
          p << k << " ";
          std::visit([&](const auto& x) { p << x; }, v);
          p << "\n";
        }
      }
      for (std::size_t c = 0; c < L.n_channels; ++c) {
        for (std::size_t b = 0; b < L.n_blocks; ++b) {
          std::ofstream s(dir.file("segment_" + std::to_string(c) + "_" + std::to_string(b) + ".zst"),
                          std::ios::binary);
          const auto& seg = set->segments[c * L.n_blocks + b];
          s.write(reinterpret_cast<const char*>(seg.data()), static_cast<std::streamsize>(seg.size()));
        }
        std::ofstream e(dir.file("expected_" + std::to_string(c) + ".f64"), std::ios::binary);
        e.write(reinterpret_cast<const char*>(&(*full)[c * L.n_frames]),
                static_cast<std::streamsize>(L.n_frames * sizeof(double)));
      }
      const std::string cmd = "/usr/bin/python3 " MOCARC_SOURCE_DIR "/spec/reference_decoder/study_fft.py --selftest " +
                              dir.path().string() + " 2>&1";
      FILE* pipe = popen(cmd.c_str(), "r");
      ASSERT_NE(pipe, nullptr);
      std::string text;
      char buf[512];
      while (fgets(buf, sizeof buf, pipe)) text += buf;
      const int rc = pclose(pipe);
      EXPECT_EQ(rc, 0) << text;
      std::cout << "[reference] " << text;
    }
}

}  // namespace
}  // namespace mocarc
