// c3d_test.cpp: the C3D reader and writer (FORMATS.md §1) on the real files of ../shared/data.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <optional>
#include <random>

#include "io/c3d_detail.hpp"
#include "mocarc/c3d.hpp"
#include "mocarc/files.hpp"
#include "mocarc/recording_io.hpp"
#include "test_support.hpp"

namespace mocarc {
namespace {

std::string data_file(const std::string& rel) { return test::shared_data_dir() + "/" + rel; }

std::vector<std::uint8_t> load(const std::string& path) {
  auto b = read_file_bytes(path);
  EXPECT_TRUE(b.ok()) << path;
  return b.ok() ? *b : std::vector<std::uint8_t>{};
}

Recording parse_ok(const std::string& rel) {
  const std::string path = data_file(rel);
  auto r = parse_c3d(load(path), path);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  return r.ok() ? *r : Recording{};
}

std::size_t gap_count(const Recording& r) {
  std::size_t n = 0;
  for (auto v : r.valid) n += v == 0;
  return n;
}

double gap_percent(const Recording& r) {
  return r.valid.empty() ? 0.0 : 100.0 * static_cast<double>(gap_count(r)) / static_cast<double>(r.valid.size());
}

std::string prop(const Recording& r, const std::string& k) {
  const std::string* v = r.find_property(k);
  return v ? *v : std::string();
}

bool has_warning(const Recording& r, const std::string& part) {
  for (const auto& w : r.warnings)
    if (w.find(part) != std::string::npos) return true;
  return false;
}

}  // namespace

TEST(C3d, EveryFileParsesAndIsConsistent) {
  MOCARC_REQUIRE_SHARED_DATA();
  const auto files = test::shared_files(".c3d");
  ASSERT_GE(files.size(), 20u);
  for (const auto& f : files) {
    SCOPED_TRACE(f);
    auto r = parse_c3d(load(f), f);
    ASSERT_TRUE(r.ok()) << r.error().message;
    std::string why;
    EXPECT_TRUE(recording_is_consistent(*r, &why)) << why;
    EXPECT_GT(r->n_markers(), 0u);
    EXPECT_GT(r->n_frames, 0u);
    for (const auto& n : r->marker_names) EXPECT_FALSE(n.empty());
    for (std::size_t s = 0; s < r->valid.size(); ++s)
      if (!r->valid[s]) {
        EXPECT_TRUE(std::isnan(r->xyz[s * 3]));
      }
    EXPECT_EQ(r->source.format, "c3d");
    EXPECT_NE(r->find_attachment("c3d.header"), nullptr);
    EXPECT_NE(r->find_attachment("c3d.parameters"), nullptr);
  }
}

// The README facts: markers, frames, rate, units, gap percentages.
TEST(C3d, ReadmeFacts) {
  MOCARC_REQUIRE_SHARED_DATA();
  struct Fact {
    const char* file;
    std::size_t markers, frames;
    double rate;
    const char* units;
    double gap_pct;
  };
  const Fact facts[] = {
      {"c3dorg/Eb015pi.c3d", 26, 450, 50, "mm", 1.9},       {"c3dorg/Eb015pr.c3d", 26, 450, 50, "mm", 1.9},
      {"c3dorg/Eb015vi.c3d", 26, 450, 50, "mm", 1.9},       {"c3dorg/Eb015si.c3d", 26, 450, 50, "mm", 1.9},
      {"c3dorg/gait-raw.c3d", 27, 142, 50, "mm", 54.5},     {"c3dorg/MACsample.c3d", 33, 180, 60, "mm", 60.0},
      {"c3dorg/Walk1.c3d", 49, 151, 60, "mm", 16.3},        {"c3dorg/Sample_Jump2.c3d", 51, 264, 120, "mm", 0.0},
      {"c3dorg/Walking_Hybrid_2.c3d", 73, 541, 240, "mm", 9.0}, {"c3dorg/Dance1.c3d", 40, 498, 65.04, "mm", 0.0},
      {"mocaprecovery/85_12.c3d", 41, 4499, 120, "mm", 0.0}, {"mocaprecovery/03_rolling.c3d", 68, 2305, 175, "mm", 22.9},
      {"ezc3d/Vicon.c3d", 51, 580, 100, "mm", 1.0},          {"ezc3d/BTS.c3d", 22, 675, 100, "mm", 51.6},
      {"choreonet/mm_tg_03_1.c3d", 41, 574, 80, "mm", 0.3},  {"choreonet/14.c3d", 41, 5051, 80, "mm", 0.0},
      {"kineticstoolkit/kinematics_tennis_serve.c3d", 39, 1092, 50, "m", 0.0},
      {"kineticstoolkit/kinematics_tennis_serve_nan.c3d", 39, 1092, 50, "m", 0.3},
  };
  for (const auto& f : facts) {
    SCOPED_TRACE(f.file);
    const Recording r = parse_ok(f.file);
    EXPECT_EQ(r.n_markers(), f.markers);
    EXPECT_EQ(r.n_frames, f.frames);
    EXPECT_NEAR(r.rate_hz, f.rate, 0.006);
    EXPECT_EQ(r.units, f.units);
    EXPECT_NEAR(gap_percent(r), f.gap_pct, 0.051);
  }
  const Recording pi = parse_ok("c3dorg/Eb015pi.c3d");
  EXPECT_EQ(prop(pi, "c3d.processor"), "intel");
  EXPECT_EQ(prop(pi, "c3d.storage"), "integer");
  EXPECT_EQ(pi.marker_names.front(), "RFT1");
  EXPECT_EQ(prop(parse_ok("c3dorg/Eb015vi.c3d"), "c3d.processor"), "dec");
  EXPECT_EQ(prop(parse_ok("c3dorg/Eb015si.c3d"), "c3d.processor"), "mips");
  EXPECT_EQ(prop(parse_ok("c3dorg/Eb015pr.c3d"), "c3d.storage"), "float");
  EXPECT_EQ(parse_ok("c3dorg/Walking_Hybrid_2.c3d").first_frame, 330);
  // Motion Analysis: labels from POINT:DESCRIPTIONS (§1.7).
  const Recording walk = parse_ok("c3dorg/Walk1.c3d");
  EXPECT_EQ(prop(walk, "c3d.manufacturer"), "Motion Analysis Corp.");
  EXPECT_EQ(walk.marker_names.front(), "Top.Head");
  EXPECT_EQ(walk.events.size(), 8u);
}

TEST(C3d, ViconHas305MissingSamples) {
  MOCARC_REQUIRE_SHARED_DATA();
  const Recording r = parse_ok("ezc3d/Vicon.c3d");
  EXPECT_EQ(r.n_markers(), 51u);
  EXPECT_EQ(r.n_frames, 580u);
  EXPECT_EQ(gap_count(r), 305u);
}

// c3dorg/Dance.c3d is the malformed original of Dance1.c3d: it is read, with warnings naming its faults.
TEST(C3d, MalformedDanceIsReadWithWarnings) {
  MOCARC_REQUIRE_SHARED_DATA();
  const Recording r = parse_ok("c3dorg/Dance.c3d");
  EXPECT_EQ(r.n_markers(), 40u);
  EXPECT_EQ(r.n_frames, 499u);
  EXPECT_TRUE(has_warning(r, "POINT:DATA_START 0 is not a usable block")) << r.warnings.size();
  EXPECT_TRUE(has_warning(r, "POINT:FRAMES says 500 frames but the data section holds only 499"));
  EXPECT_EQ(r.marker_names.front(), "Channel101");
}

// Sample01 in four encodings decodes to the same coordinates and the same gaps (FORMATS.md §1.2).
TEST(C3d, Sample01EncodingsAgree) {
  MOCARC_REQUIRE_SHARED_DATA();
  const Recording ref = parse_ok("c3dorg/Eb015pi.c3d");
  const double scale = std::fabs(std::stod(prop(ref, "c3d.point_scale")));
  EXPECT_NEAR(scale, 0.0833333, 1e-6);
  for (const char* f : {"c3dorg/Eb015pr.c3d", "c3dorg/Eb015vi.c3d", "c3dorg/Eb015si.c3d"}) {
    SCOPED_TRACE(f);
    const Recording r = parse_ok(f);
    ASSERT_EQ(r.n_frames, ref.n_frames);
    ASSERT_EQ(r.marker_names, ref.marker_names);
    EXPECT_EQ(r.valid, ref.valid);
    double worst = 0;
    for (std::size_t s = 0; s < ref.valid.size(); ++s)
      if (ref.valid[s] && r.valid[s])
        for (int a = 0; a < 3; ++a) worst = std::max(worst, std::fabs(r.xyz[s * 3 + a] - ref.xyz[s * 3 + a]));
    EXPECT_LE(worst, scale);
    // integer twins are bit-identical; the float one is within the int16 quantum
    if (prop(r, "c3d.storage") == "integer") {
      EXPECT_EQ(worst, 0.0);
    }
    ASSERT_EQ(r.events.size(), ref.events.size());
    for (std::size_t i = 0; i < r.events.size(); ++i) {
      EXPECT_EQ(r.events[i].label, ref.events[i].label);
      EXPECT_NEAR(r.events[i].time_s, ref.events[i].time_s, 1e-6);
    }
  }
}

// parse -> format -> identical bytes, for every C3D in ../shared/data.
TEST(C3d, RebuildIsByteIdentical) {
  MOCARC_REQUIRE_SHARED_DATA();
  int n = 0;
  for (const auto& f : test::shared_files(".c3d")) {
    SCOPED_TRACE(f);
    const auto bytes = load(f);
    auto r = parse_c3d(bytes, f);
    ASSERT_TRUE(r.ok()) << r.error().message;
    auto out = format_c3d(*r);
    ASSERT_TRUE(out.ok()) << out.error().message;
    ASSERT_EQ(out->size(), bytes.size());
    std::size_t first_diff = bytes.size();
    for (std::size_t i = 0; i < bytes.size(); ++i)
      if ((*out)[i] != bytes[i]) {
        first_diff = i;
        break;
      }
    EXPECT_EQ(first_diff, bytes.size()) << "first differing byte";
    ++n;
  }
  EXPECT_GE(n, 20);
}

// Changing a sample into a gap writes the spec's gap (0,0,0 with word -1), which reads back as a gap.
TEST(C3d, RebuildWritesNewGapsAsFlagged) {
  MOCARC_REQUIRE_SHARED_DATA();
  for (const char* f : {"c3dorg/Eb015pi.c3d", "c3dorg/Eb015vi.c3d", "c3dorg/Eb015si.c3d", "c3dorg/Eb015pr.c3d",
                        "c3dorg/Walking_Hybrid_2.c3d"}) {
    SCOPED_TRACE(f);
    Recording r = parse_ok(f);
    std::size_t s = 0;
    while (!r.valid[s]) ++s;
    r.valid[s] = 0;
    for (int a = 0; a < 3; ++a) r.xyz[s * 3 + a] = std::nan("");
    ReadOptions keep_zero;
    keep_zero.zero_is_gap = false;
    auto out = format_c3d(r);
    ASSERT_TRUE(out.ok());
    auto back = parse_c3d(*out, f, keep_zero);
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_FALSE(back->valid[s]);  // by the negative word, not by the zero rule
    EXPECT_TRUE(back->valid[s + 1] == r.valid[s + 1]);
  }
}

TEST(C3d, WriteRounding) {
  MOCARC_REQUIRE_SHARED_DATA();
  const Recording pi = parse_ok("c3dorg/Eb015pi.c3d");
  EXPECT_NEAR(c3d_write_rounding(pi), 0.0833333358168602 / 2, 1e-12);
  EXPECT_EQ(c3d_write_rounding(parse_ok("c3dorg/Eb015pr.c3d")), 0.0);
  Recording plain;
  plain.marker_names = {"A"};
  plain.rate_hz = 100;
  plain.resize(2, 1);
  EXPECT_EQ(c3d_write_rounding(plain), 0.0);

  // Integer rebuild of perturbed coordinates: error at most |scale|/2, and clamped to the int16 range.
  Recording r = pi;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.2, 0.2);
  for (std::size_t s = 0; s < r.valid.size(); ++s)
    if (r.valid[s])
      for (int a = 0; a < 3; ++a) r.xyz[s * 3 + a] += jitter(rng);
  std::size_t big = 0;
  while (!r.valid[big]) ++big;
  r.xyz[big * 3] = 1e9;
  auto out = format_c3d(r);
  ASSERT_TRUE(out.ok());
  auto back = parse_c3d(*out, "perturbed");
  ASSERT_TRUE(back.ok());
  const double bound = c3d_write_rounding(pi) * (1 + 1e-9);
  for (std::size_t s = 0; s < r.valid.size(); ++s) {
    ASSERT_EQ(back->valid[s], r.valid[s]);
    if (!r.valid[s] || s == big) continue;
    for (int a = 0; a < 3; ++a) ASSERT_LE(std::fabs(back->xyz[s * 3 + a] - r.xyz[s * 3 + a]), bound);
  }
  EXPECT_NEAR(back->xyz[big * 3], 32767 * 0.0833333358168602, 1e-6);
}

// A recording that did not come from a C3D (or a subset of one) becomes a fresh Intel float file.
TEST(C3d, FreshFileRoundTrips) {
  MOCARC_REQUIRE_SHARED_DATA();
  for (const char* f : {"ezc3d/Vicon.c3d", "c3dorg/Eb015si.c3d", "kineticstoolkit/kinematics_tennis_serve_nan.c3d",
                        "c3dorg/Walk1.c3d"}) {
    SCOPED_TRACE(f);
    Recording r = parse_ok(f);
    r.attachments.clear();
    r.properties.clear();
    auto out = format_c3d(r);
    ASSERT_TRUE(out.ok()) << out.error().message;
    EXPECT_EQ(out->size() % 512, 0u);
    auto back = parse_c3d(*out, "fresh.c3d");
    ASSERT_TRUE(back.ok()) << back.error().message;
    for (const auto& w : back->warnings) ADD_FAILURE() << "warning: " << w;
    EXPECT_EQ(back->marker_names, r.marker_names);
    EXPECT_EQ(back->valid, r.valid);
    EXPECT_EQ(back->n_frames, r.n_frames);
    EXPECT_EQ(back->units, r.units);
    EXPECT_EQ(back->first_frame, r.first_frame);
    EXPECT_NEAR(back->rate_hz, r.rate_hz, 1e-4);
    EXPECT_EQ(prop(*back, "c3d.storage"), "float");
    for (std::size_t s = 0; s < r.valid.size(); ++s) {
      if (!r.valid[s]) continue;
      for (int a = 0; a < 3; ++a)
        ASSERT_EQ(back->xyz[s * 3 + a], static_cast<double>(static_cast<float>(r.xyz[s * 3 + a])));
    }
    ASSERT_EQ(back->events.size(), r.events.size());
    for (std::size_t i = 0; i < r.events.size(); ++i) {
      EXPECT_EQ(back->events[i].label, r.events[i].label);
      EXPECT_EQ(back->events[i].context, r.events[i].context);
      EXPECT_NEAR(back->events[i].time_s, r.events[i].time_s, 1e-5);
    }
  }
}

TEST(C3d, SubsetWritesFreshFile) {
  MOCARC_REQUIRE_SHARED_DATA();
  Recording r = parse_ok("c3dorg/Eb015pi.c3d");
  Recording sub = r;
  const std::size_t frames = 100, markers = 5;
  sub.marker_names.resize(markers);
  sub.resize(frames, markers);
  for (std::size_t f = 0; f < frames; ++f)
    for (std::size_t m = 0; m < markers; ++m) {
      sub.valid[f * markers + m] = r.valid[f * r.n_markers() + m];
      for (int a = 0; a < 3; ++a) sub.at(f, m, a) = r.at(f, m, a);
    }
  EXPECT_EQ(c3d_write_rounding(sub), 0.0);
  auto out = format_c3d(sub);
  ASSERT_TRUE(out.ok());
  auto back = parse_c3d(*out, "subset.c3d");
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->marker_names, sub.marker_names);
  EXPECT_EQ(back->n_frames, frames);
  EXPECT_EQ(back->valid, sub.valid);
  EXPECT_EQ(back->rate_hz, 50.0);
}

Recording synthetic(std::size_t frames, std::size_t markers) {
  Recording r;
  for (std::size_t m = 0; m < markers; ++m) r.marker_names.push_back("M" + std::to_string(m));
  r.rate_hz = 200;
  r.units = "m";
  r.first_frame = 70;
  r.resize(frames, markers);
  for (std::size_t s = 0; s < frames * markers; ++s) {
    if (s % 97 == 0) continue;
    r.valid[s] = 1;
    for (int a = 0; a < 3; ++a) r.xyz[s * 3 + a] = 0.001 * static_cast<double>((s * 7 + a) % 3001) - 1.5;
  }
  return r;
}

// Synthetic: more than 255 markers (LABELS2, LABELS3), events in the header and the EVENT group.
TEST(C3d, FreshFileWithManyMarkers) {
  Recording r = synthetic(20, 600);
  r.events.push_back({"Foot Strike", "Left", 1.25, "EVENT"});
  r.events.push_back({"GEN", "", 0.5, "header"});
  r.events.push_back({"Foot Off", "Right", 125.75, "EVENT"});
  auto out = format_c3d(r);
  ASSERT_TRUE(out.ok()) << out.error().message;
  auto back = parse_c3d(*out, "many.c3d");
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_TRUE(back->warnings.empty());
  EXPECT_EQ(back->marker_names, r.marker_names);
  EXPECT_EQ(back->first_frame, 70);
  EXPECT_EQ(back->units, "m");
  EXPECT_EQ(back->valid, r.valid);
  ASSERT_EQ(back->events.size(), 3u);
  EXPECT_EQ(back->events[0].source, "header");
  EXPECT_EQ(back->events[0].label, "GEN");
  EXPECT_EQ(back->events[1].label, "Foot Strike");
  EXPECT_EQ(back->events[1].context, "Left");
  EXPECT_NEAR(back->events[1].time_s, 1.25, 1e-6);
  EXPECT_NEAR(back->events[2].time_s, 125.75, 1e-5);
}

// Synthetic: more than 65535 frames (POINT:FRAMES 65535 + TRIAL + LONG_FRAMES, FORMATS.md §1.5).
TEST(C3d, FreshLongFile) {
  const Recording r = synthetic(70000, 3);
  auto out = format_c3d(r);
  ASSERT_TRUE(out.ok()) << out.error().message;
  auto back = parse_c3d(*out, "long.c3d");
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->n_frames, 70000u);
  EXPECT_EQ(back->first_frame, 70);
  EXPECT_EQ(prop(*back, "c3d.frame_count_source"), "TRIAL:ACTUAL_START_FIELD/ACTUAL_END_FIELD");
  EXPECT_EQ(back->valid, r.valid);
}

// A C3D larger than a mebibyte goes to its writer in pieces of at most a mebibyte, every one but the last more
// than a mebibyte less one frame: a fresh file (70000 frames) that reads back, and the rebuild of a real take
// whose pieces join to the original's bytes.
TEST(C3d, LongFileComesInBoundedPieces) {
  constexpr std::size_t kMiB = std::size_t{1} << 20;
  auto pieces_of = [](const Recording& r, std::vector<std::size_t>& sizes) {
    std::vector<std::uint8_t> joined;
    const Status st = format_c3d(r, [&](std::string_view p) {
      sizes.push_back(p.size());
      joined.insert(joined.end(), p.begin(), p.end());
    });
    EXPECT_TRUE(st.ok()) << (st.ok() ? "" : st.error().message);
    return joined;
  };
  auto check_sizes = [&](const std::vector<std::size_t>& sizes, std::size_t frame_bytes) {
    ASSERT_GE(sizes.size(), 3u);
    for (std::size_t i = 0; i < sizes.size(); ++i) {
      EXPECT_LE(sizes[i], kMiB) << "piece " << i;
      if (i + 1 < sizes.size()) {
        EXPECT_GT(sizes[i], kMiB - frame_bytes) << "piece " << i;
      }
    }
  };
  const Recording fresh = synthetic(70000, 3);
  std::vector<std::size_t> sizes;
  const std::vector<std::uint8_t> bytes = pieces_of(fresh, sizes);
  check_sizes(sizes, 3 * 16);
  auto back = parse_c3d(bytes, "long.c3d");
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->valid, fresh.valid);
  for (std::size_t i = 0; i < fresh.xyz.size(); ++i)
    if (fresh.valid[i / 3]) {
      ASSERT_EQ(back->xyz[i], static_cast<double>(static_cast<float>(fresh.xyz[i]))) << i;
    }

  if (test::shared_data_dir().empty()) return;  // the rebuild of a real take needs ../shared/data
  const std::string path = data_file("choreonet/14.c3d");
  const auto original = load(path);
  auto take = parse_c3d(original, path);
  ASSERT_TRUE(take.ok()) << take.error().message;
  sizes.clear();
  EXPECT_TRUE(pieces_of(*take, sizes) == original);
  check_sizes(sizes, take->n_markers() * 16);
}

// A recording that cannot be a C3D file is an error before any byte is handed on, and write_recording leaves
// nothing in the folder, neither the file nor a temporary one.
TEST(C3d, UnwritableRecordingWritesNothing) {
  Recording r = synthetic(10, 1);
  r.marker_names.clear();
  r.resize(10, 0);
  std::size_t pieces = 0;
  const Status st = format_c3d(r, [&](std::string_view) { ++pieces; });
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("at least one marker"), std::string::npos) << st.error().message;
  EXPECT_EQ(pieces, 0u);
  test::TempDir dir;
  const std::string out = (dir.path() / "none.c3d").string();
  const Status w = write_recording(r, out, false);
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), std::filesystem::directory_iterator()), 0);
}

// Random truncations and byte flips of real files: never a crash; ok, or an input error naming the file.
TEST(C3d, TruncationsAndFlipsNeverCrash) {
  MOCARC_REQUIRE_SHARED_DATA();
  std::mt19937 rng(12345);
  int ok = 0, rejected = 0;
  for (const char* f : {"c3dorg/Eb015pi.c3d", "c3dorg/Eb015vi.c3d", "c3dorg/Eb015si.c3d", "c3dorg/Dance.c3d",
                        "c3dorg/Walk1.c3d", "kineticstoolkit/kinematics_tennis_serve_nan.c3d"}) {
    const auto orig = load(data_file(f));
    ASSERT_FALSE(orig.empty());
    std::uniform_int_distribution<std::size_t> pos(0, orig.size() - 1);
    for (int trial = 0; trial < 120; ++trial) {
      std::vector<std::uint8_t> b = orig;
      if (trial % 3 == 0) {
        b.resize(trial < 30 ? pos(rng) % 13000 : pos(rng));
      } else {
        const int flips = 1 + trial % 8;
        for (int k = 0; k < flips; ++k) {
          // favour the header and parameter section, where the counts and pointers live
          const std::size_t at = (k % 2 == 0) ? pos(rng) % std::min<std::size_t>(orig.size(), 12000) : pos(rng);
          b[at] = static_cast<std::uint8_t>(rng());
        }
      }
      auto r = parse_c3d(b, "damaged.c3d");
      if (r.ok()) {
        ++ok;
        std::string why;
        EXPECT_TRUE(recording_is_consistent(*r, &why)) << why;
        auto out = format_c3d(*r);  // writing what was read must not crash either
        (void)out;
      } else {
        ++rejected;
        EXPECT_EQ(r.error().kind, ErrorKind::input);
        EXPECT_EQ(r.error().message.rfind("damaged.c3d: ", 0), 0u) << r.error().message;
      }
    }
  }
  EXPECT_GT(ok, 0);
  EXPECT_GT(rejected, 0);
  std::cout << "[ info ] damaged inputs: " << ok << " read, " << rejected << " rejected\n";
}

// The bundled sample (samples/Eb015pi.c3d, no ../shared needed) reads and rebuilds byte-identically.
TEST(C3d, BundledSampleRoundTrips) {
  const std::string path = std::string(MOCARC_SOURCE_DIR) + "/samples/Eb015pi.c3d";
  const auto bytes = load(path);
  ASSERT_EQ(bytes.size(), 156672u);
  auto r = parse_c3d(bytes, path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->n_markers(), 26u);
  EXPECT_EQ(r->n_frames, 450u);
  EXPECT_EQ(gap_count(*r), 226u);
  EXPECT_TRUE(r->warnings.empty());
  ASSERT_EQ(r->events.size(), 3u);
  EXPECT_EQ(r->events[0].source, "header");
  auto out = format_c3d(*r);
  ASSERT_TRUE(out.ok());
  EXPECT_TRUE(*out == bytes);
}

TEST(C3d, RejectsNonC3d) {
  std::vector<std::uint8_t> junk(2048, 0x41);
  auto r = parse_c3d(junk, "junk.c3d");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().message.rfind("junk.c3d: ", 0), 0u);
  auto e = parse_c3d({}, "empty.c3d");
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.error().kind, ErrorKind::input);
}

TEST(C3d, DecScaleAndRateDecode) {
  // The DEC header/parameter floats (VAX F-float, §1.2) decode to the same values as the Intel twin's.
  MOCARC_REQUIRE_SHARED_DATA();
  const Recording vi = parse_ok("c3dorg/Eb015vi.c3d");
  const Recording pi = parse_ok("c3dorg/Eb015pi.c3d");
  EXPECT_EQ(static_cast<float>(std::stod(prop(vi, "c3d.point_scale"))), 0.0833333358168602f);
  EXPECT_EQ(prop(vi, "c3d.point_scale"), prop(pi, "c3d.point_scale"));
  EXPECT_EQ(prop(vi, "c3d.point_rate"), "50");
  EXPECT_EQ(prop(vi, "c3d.analog_rate"), prop(pi, "c3d.analog_rate"));
}

}  // namespace mocarc

// A float parameter used as a count can hold anything; converting NaN, a negative or 4.7e22 to an integer is
// undefined behaviour (fuzz_c3d found POINT:USED = 4.66726e+22). as_count turns those into "not a count".
TEST(C3d, ParameterCountsOutOfRangeAreNotCounts) {
  using mocarc::c3d_detail::as_count;
  const double inf = std::numeric_limits<double>::infinity();
  for (double bad : {std::nan(""), -3.0, -0.5, 4.66726e22, 1e300, inf, -inf, 9007199254740994.0})
    EXPECT_FALSE(as_count(bad).has_value()) << bad;
  EXPECT_FALSE(as_count(std::nullopt).has_value());
  EXPECT_EQ(as_count(41.0), std::optional<std::size_t>(41));
  EXPECT_EQ(as_count(0.0), std::optional<std::size_t>(0));
  EXPECT_EQ(as_count(3.7), std::optional<std::size_t>(3));  // truncated, as the reader always did
  EXPECT_EQ(as_count(9007199254740992.0), std::optional<std::size_t>(9007199254740992ull));
}
