#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>

#include "mocarc/trc.hpp"
#include "test_support.hpp"
#include "text_test_support.hpp"

namespace mocarc {

namespace {

// A small valid TRC: 2 markers, 3 frames, tab-separated, LF endings.
const char* k_small_trc =
    "PathFileType\t4\t(X/Y/Z)\tsmall.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
    "100\t100\t3\t2\tmm\t100\t1\t3\n"
    "Frame#\tTime\tA\t\t\tB\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
    "\n"
    "1\t0\t1\t2\t3\t4\t5\t6\n"
    "2\t0.01\t1.5\t2.5\t3.5\t4.5\t5.5\t6.5\n"
    "3\t0.02\t1.25\t2.25\t3.25\t4.25\t5.25\t6.25\n";

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
  return s;
}

// Parses text that must be rejected; checks the kind, that the message names the file, and returns the message.
std::string rejection(const std::string& text, const std::string& name = "bad.trc") {
  auto r = parse_trc(text, name);
  EXPECT_FALSE(r.ok()) << "accepted: " << text.substr(0, 200);
  if (r.ok()) return {};
  EXPECT_EQ(r.error().kind, ErrorKind::input);
  EXPECT_EQ(r.error().message.rfind(name + ": ", 0), 0u) << r.error().message;
  return r.error().message;
}

}  // namespace

TEST(Trc, ParsesSmallFile) {
  auto r = parse_trc(k_small_trc, "small.trc");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->marker_names, (std::vector<std::string>{"A", "B"}));
  EXPECT_EQ(r->n_frames, 3u);
  EXPECT_EQ(r->rate_hz, 100.0);
  EXPECT_EQ(r->units, "mm");
  EXPECT_EQ(r->first_frame, 1);
  EXPECT_EQ(r->at(1, 1, 2), 6.5);
  EXPECT_EQ(r->at(2, 0, 0), 1.25);
  EXPECT_TRUE(r->warnings.empty()) << r->warnings.front();
  ASSERT_NE(r->find_property("trc.CameraRate"), nullptr);
  EXPECT_EQ(*r->find_property("trc.CameraRate"), "100");
  EXPECT_EQ(*r->find_property("trc.OrigDataStartFrame"), "1");
  EXPECT_EQ(*r->find_property("trc.FileName"), "small.trc");
  EXPECT_EQ(r->source.format, "trc");
  std::string why;
  EXPECT_TRUE(recording_is_consistent(*r, &why)) << why;
}

TEST(Trc, RoundTripIsBitExact) {
  Recording rec = test::synthetic_recording(40, 5);
  rec.first_frame = 7;
  rec.rate_hz = 119.88;
  rec.units = "m";
  rec.marker_names = {"R Knee", "dup", "dup", "Ünïcode", "last"};
  rec.properties = {{"trc.CameraRate", "240"}, {"trc.OrigDataStartFrame", "3"}};
  const std::string text = format_trc(rec);
  auto back = parse_trc(text, "rt.trc");
  ASSERT_TRUE(back.ok()) << back.error().message;
  test::expect_same_recording(rec, *back);
  EXPECT_EQ(*back->find_property("trc.CameraRate"), "240");
  EXPECT_EQ(*back->find_property("trc.OrigDataStartFrame"), "3");
  EXPECT_EQ(*back->find_property("trc.NumFrames"), "40");
  EXPECT_EQ(test::count_never_valid(*back), 1u);
  EXPECT_TRUE(test::has_warning_containing(*back, "'dup' is used by 2 markers"));
}

TEST(Trc, WriterFollowsOpenSimLayout) {
  Recording rec = test::synthetic_recording(2, 2);
  rec.marker_names = {"A\tB", "C"};  // a tab cannot be stored in TRC: it becomes a space
  rec.valid = {1, 0, 1, 1};
  rec.at(0, 0, 0) = 1.5, rec.at(0, 0, 1) = -2, rec.at(0, 0, 2) = 0.1;
  rec.rate_hz = 50;
  rec.source.file_name = "walk.c3d";
  const std::string text = format_trc(rec);
  const std::string expected_head =
      "PathFileType\t4\t(X/Y/Z)\twalk.c3d\n"
      "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
      "50\t50\t2\t2\tmm\t50\t1\t2\n"
      "Frame#\tTime\tA B\t\t\tC\n"
      "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
      "\n"
      "1\t0\t1.5\t-2\t0.1\t\t\t\n"
      "2\t0.02\t";
  EXPECT_EQ(text.substr(0, expected_head.size()), expected_head);
  auto back = parse_trc(text, "w.trc");
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->marker_names[0], "A B");
}

TEST(Trc, TimeOffsetIsKept) {
  std::string text = replace_all(k_small_trc, "1\t0\t1\t2", "1\t0.5\t1\t2");
  text = replace_all(text, "2\t0.01\t", "2\t0.51\t");
  text = replace_all(text, "3\t0.02\t", "3\t0.52\t");
  auto r = parse_trc(text, "offset.trc");
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_NE(r->find_property("trc.first_time"), nullptr);
  EXPECT_EQ(*r->find_property("trc.first_time"), "0.5");
  EXPECT_NE(format_trc(*r).find("\n1\t0.5\t"), std::string::npos);
}

TEST(Trc, ToleratesRealFilePitfalls) {
  // CRLF, trailing tabs, padded header values, MM units, Frame# from 10, NaN spellings, blank and zero gaps,
  // several blank lines before the data and after it, a header NumFrames that lies.
  const std::string text =
      "PathFileType  4\t(X/Y/Z) C:\\dir with space\\x.trc\t\r\n"
      "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\t\r\n"
      "  60\t\t60\t\t999999999\t\t2\t\tMM\t60\t10\t999999999\t\r\n"
      "Frame#\tTime\tLeft Knee\t\t\tB\t\t\t\r\n"
      "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\t\r\n"
      "\r\n\r\n"
      "10\t0.000\t1\t2\t3\tnan\tNaN\tNAN\t\r\n"
      "11\t0.017\t0\t0\t0\t4\t\t6\t\r\n"
      "12\t0.033\t1\t0\t0\t 4 \t5\t6 \r\n"
      "\r\n\r\n";
  auto r = parse_trc(text, "pit.trc");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->marker_names, (std::vector<std::string>{"Left Knee", "B"}));
  EXPECT_EQ(r->units, "mm");
  EXPECT_EQ(r->rate_hz, 60.0);
  EXPECT_EQ(r->first_frame, 10);
  EXPECT_EQ(r->n_frames, 3u);
  EXPECT_EQ(r->valid, (std::vector<std::uint8_t>{1, 0, 0, 0, 1, 1}));
  EXPECT_EQ(r->at(2, 0, 0), 1.0);
  EXPECT_EQ(r->at(2, 1, 0), 4.0);
  EXPECT_TRUE(std::isnan(r->at(0, 1, 0)));
  EXPECT_EQ(*r->find_property("trc.FileName"), "C:\\dir with space\\x.trc");
  EXPECT_EQ(*r->find_property("trc.OrigDataStartFrame"), "10");
  EXPECT_TRUE(test::has_warning_containing(*r, "NumFrames 999999999"));
  EXPECT_TRUE(test::has_warning_containing(*r, "1 samples had only some of X, Y, Z"));
}

TEST(Trc, ZeroIsDataWhenAsked) {
  std::string text = replace_all(k_small_trc, "2\t0.01\t1.5\t2.5\t3.5", "2\t0.01\t0\t0\t0");
  auto gap = parse_trc(text, "z.trc");
  ASSERT_TRUE(gap.ok());
  EXPECT_FALSE(gap->is_valid(1, 0));
  ReadOptions keep;
  keep.zero_is_gap = false;
  auto data = parse_trc(text, "z.trc", keep);
  ASSERT_TRUE(data.ok());
  EXPECT_TRUE(data->is_valid(1, 0));
  EXPECT_EQ(data->at(1, 0, 2), 0.0);
}

TEST(Trc, EmptyLineEndsTheData) {
  std::string text = replace_all(k_small_trc, "3\t0.02", "\n3\t0.02");
  auto r = parse_trc(text, "cut.trc");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->n_frames, 2u);
  EXPECT_TRUE(test::has_warning_containing(*r, "ends the data"));
  EXPECT_TRUE(test::has_warning_containing(*r, "NumFrames 3"));
}

TEST(Trc, EmptyNamesAreGeneratedAndWarned) {
  std::string text = replace_all(k_small_trc, "Frame#\tTime\tA\t\t\tB", "Frame#\tTime\t\t\t\tB");
  auto r = parse_trc(text, "noname.trc");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->marker_names, (std::vector<std::string>{"unnamed_1", "B"}));
  EXPECT_TRUE(test::has_warning_containing(*r, "unnamed_<k>"));
}

TEST(Trc, NumMarkersDisagreeingWithLabelsIsWarned) {
  std::string text = replace_all(k_small_trc, "100\t100\t3\t2\t", "100\t100\t3\t5\t");
  auto r = parse_trc(text, "nm.trc");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->n_markers(), 2u);
  EXPECT_TRUE(test::has_warning_containing(*r, "NumMarkers 5"));
}

TEST(Trc, UnlabelledTrailingMarkersAreRead) {
  // Rows longer than the labels by whole X/Y/Z triples (as in BTKData Gait.trc) carry unlabelled markers.
  std::string text = replace_all(k_small_trc, "2\t0.01\t1.5\t2.5\t3.5\t4.5\t5.5\t6.5",
                                 "2\t0.01\t1.5\t2.5\t3.5\t4.5\t5.5\t6.5\t7\t8\t9\t");
  auto r = parse_trc(text, "extra.trc");
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->n_markers(), 3u);
  EXPECT_EQ(r->marker_names[2], "unnamed_3");
  EXPECT_TRUE(r->is_valid(1, 2));
  EXPECT_FALSE(r->is_valid(0, 2));
  EXPECT_EQ(r->at(1, 2, 2), 9.0);
}

TEST(Trc, RateFromTimeColumnWhenDataRateIsMissing) {
  const std::string text =
      "PathFileType\t4\t(X/Y/Z)\tx.trc\n"
      "NumFrames\tNumMarkers\tUnits\n"
      "3\t1\tm\n"
      "Frame#\tTime\tA\n"
      "\t\tX1\tY1\tZ1\n"
      "\n"
      "1\t0.000\t1\t2\t3\n"
      "2\t0.017\t1\t2\t3\n"
      "3\t0.033\t1\t2\t3\n";
  auto r = parse_trc(text, "norate.trc");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->rate_hz, 60.0);
  EXPECT_EQ(r->units, "m");
  EXPECT_TRUE(test::has_warning_containing(*r, "no DataRate"));
}

TEST(Trc, RejectsBadInput) {
  EXPECT_NE(rejection("").find("empty"), std::string::npos);
  EXPECT_NE(rejection("\n \r\n").find("empty"), std::string::npos);
  EXPECT_NE(rejection(std::string("PathFileType\0\x01\x02", 15)).find("NUL"), std::string::npos);
  EXPECT_NE(rejection("\x89PNG\r\n\x1a\nrubbish").find("not a TRC"), std::string::npos);
  EXPECT_NE(rejection("PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\n100\n").find("inside the header"), std::string::npos);
  EXPECT_NE(rejection("PathFileType\t4\t(X/Y/Z)\tx\nhello\tworld\n1\t2\nFrame#\tTime\tA\n\t\tX1\tY1\tZ1\n\n1\t0\t1\t2\t3\n")
                .find("line 2: expected the TRC header keys"),
            std::string::npos);

  // A TRC cut off in the middle of the last row.
  std::string cut(k_small_trc);
  cut = cut.substr(0, cut.rfind("\t3.25"));
  EXPECT_NE(rejection(cut).find("line 9: expected 8 fields, found 4"), std::string::npos) << rejection(cut);
  // A middle row missing a column, and one with a stray extra value.
  EXPECT_NE(rejection(replace_all(k_small_trc, "\t5.5\t6.5\n", "\t5.5\n")).find("line 8: expected 8 fields, found 7"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_small_trc, "\t5.5\t6.5\n", "\t5.5\t6.5\t9\n")).find("line 8: expected 8 fields"),
            std::string::npos);
  // Non-numeric fields.
  EXPECT_NE(rejection(replace_all(k_small_trc, "2.5\t3.5", "abc\t3.5")).find("line 8: field 4 'abc' is not a number"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_small_trc, "2\t0.01\t", "two\t0.01\t")).find("line 8: frame number"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_small_trc, "2\t0.01\t", "2\tx\t")).find("line 8: time"), std::string::npos);
  EXPECT_NE(rejection(replace_all(k_small_trc, "2.5\t3.5", "inf\t3.5")).find("not a number"), std::string::npos);
  // Rates.
  for (const char* bad : {"0", "-100", "nan", "inf", "fast"})
    EXPECT_NE(rejection(replace_all(k_small_trc, "100\t100\t3", std::string(bad) + "\t100\t3")).find("line 3: DataRate"),
              std::string::npos)
        << bad;
  // Units.
  EXPECT_NE(rejection(replace_all(k_small_trc, "\tmm\t", "\tinches\t")).find("unknown units 'inches'"),
            std::string::npos);
  // Zero markers, zero frames.
  const std::string no_markers =
      "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tNumFrames\tNumMarkers\tUnits\n100\t1\t0\tmm\nFrame#\tTime\n\t\n\n"
      "1\t0\n";
  EXPECT_NE(rejection(no_markers).find("no markers"), std::string::npos);
  std::string no_frames(k_small_trc);
  no_frames = no_frames.substr(0, no_frames.find("1\t0\t1"));
  EXPECT_NE(rejection(no_frames).find("no data rows"), std::string::npos);
  // The message names the file as given.
  EXPECT_NE(rejection("", "/data/session 3/walk.trc").find("/data/session 3/walk.trc: "), std::string::npos);
}

TEST(Trc, LyingHeaderDoesNotAllocate) {
  // NumFrames and NumMarkers claim billions; the reader sizes from the rows.
  std::string text = replace_all(k_small_trc, "100\t100\t3\t2\tmm\t100\t1\t3", "100\t100\t4000000000\t2000000000\tmm\t100\t1\t3");
  auto r = parse_trc(text, "lie.trc");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->n_frames, 3u);
  EXPECT_EQ(r->n_markers(), 2u);
  EXPECT_EQ(r->xyz.size(), 18u);
}

TEST(Trc, ParsesFiveMegabytesQuickly) {
  Recording rec = test::synthetic_recording(2500, 60);
  const std::string text = format_trc(rec);
  ASSERT_GT(text.size(), 5u * 1000 * 1000);
  const auto t0 = std::chrono::steady_clock::now();
  auto back = parse_trc(text, "big.trc");
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->n_frames, 2500u);
  // Well under a second on an idle core; the bound is loose because the build machine is shared.
  EXPECT_LT(s, 2.0) << text.size() << " bytes took " << s << " s";
}

// ---- the real recordings in ../shared/data (FORMATS.md §2.4 pitfalls come from files like these) ----

TEST(TrcShared, EveryFileParsesAndRoundTrips) {
  MOCARC_REQUIRE_SHARED_DATA();
  const auto files = test::shared_files(".trc");
  ASSERT_FALSE(files.empty());
  for (const auto& path : files) {
    SCOPED_TRACE(path);
    auto r = parse_trc(test::read_text(path), path);
    ASSERT_TRUE(r.ok()) << r.error().message;
    std::string why;
    EXPECT_TRUE(recording_is_consistent(*r, &why)) << why;
    EXPECT_GT(r->n_frames, 0u);
    for (const auto& n : r->marker_names) EXPECT_FALSE(n.empty());
    auto back = parse_trc(format_trc(*r), "rewritten.trc");
    ASSERT_TRUE(back.ok()) << back.error().message;
    test::expect_same_recording(*r, *back);
    for (const char* key : {"trc.CameraRate", "trc.OrigDataRate", "trc.OrigDataStartFrame", "trc.OrigNumFrames"})
      if (r->find_property(key)) {
        ASSERT_NE(back->find_property(key), nullptr) << key;
        EXPECT_EQ(*back->find_property(key), *r->find_property(key)) << key;
      }
  }
}

TEST(TrcShared, ReadmeFacts) {
  MOCARC_REQUIRE_SHARED_DATA();
  const std::string dir = test::shared_data_dir();
  struct Fact {
    const char* file;
    std::size_t markers, frames;
    double rate;
  };
  for (const Fact& f : {Fact{"btkdata/ballet_reduced.trc", 41, 100, 30}, Fact{"btkdata/SprintMotion.trc", 59, 788, 250},
                        Fact{"opensim/subject01_walk1.trc", 41, 151, 60},
                        Fact{"opensim/motion_capture_walk.trc", 41, 238, 100}}) {
    SCOPED_TRACE(f.file);
    auto r = parse_trc(test::read_text(dir + "/" + f.file), f.file);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ(r->n_markers(), f.markers);
    EXPECT_EQ(r->n_frames, f.frames);
    EXPECT_EQ(r->rate_hz, f.rate);
    EXPECT_EQ(r->units, "mm");
    EXPECT_EQ(test::count_gaps(*r), 0u);  // README: no gaps
    EXPECT_EQ(r->first_frame, 1);
  }
}

TEST(TrcShared, SubjectTwoRunningHasZeroGaps) {
  MOCARC_REQUIRE_SHARED_DATA();
  const std::string path = test::shared_data_dir() + "/opensim/subject02_running.trc";
  const std::string text = test::read_text(path);
  auto r = parse_trc(text, path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->n_markers(), 41u);
  EXPECT_EQ(r->n_frames, 600u);
  EXPECT_EQ(r->rate_hz, 60.0);
  // README: 2.4% gaps, all written as (0,0,0); one marker never valid.
  const std::size_t gaps = test::count_gaps(*r);
  EXPECT_NEAR(static_cast<double>(gaps) / (41.0 * 600.0), 0.024, 0.0005);
  EXPECT_EQ(test::count_never_valid(*r), 1u);
  ReadOptions keep;
  keep.zero_is_gap = false;
  auto z = parse_trc(text, path, keep);
  ASSERT_TRUE(z.ok());
  EXPECT_EQ(test::count_gaps(*z), 0u);  // the gaps are zeros, not blanks
}

TEST(TrcShared, GaitHasUnlabelledMarkersBeyondTheHeaderCount) {
  MOCARC_REQUIRE_SHARED_DATA();
  const std::string path = test::shared_data_dir() + "/btkdata/Gait.trc";
  auto r = parse_trc(test::read_text(path), path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  // The header says NumMarkers 66; line 4 names 33; the rows hold coordinates for 105 markers (markers 67-105
  // unlabelled, present in 217 of the 487 rows). All are kept: dropping them would lose data.
  EXPECT_EQ(r->n_markers(), 105u);
  EXPECT_EQ(r->n_frames, 487u);
  EXPECT_EQ(r->rate_hz, 100.0);
  EXPECT_EQ(r->marker_names[0], "R.Shoulder");
  EXPECT_EQ(r->marker_names[32], "PX");
  EXPECT_EQ(r->marker_names[33], "unnamed_34");
  EXPECT_TRUE(test::has_warning_containing(*r, "NumMarkers 66"));
  EXPECT_EQ(test::count_never_valid(*r), 13u);  // README: 13 never valid
  // README facts were counted over the header's 66 markers: 72.7% gaps there.
  std::size_t gaps66 = 0;
  for (std::size_t f = 0; f < r->n_frames; ++f)
    for (std::size_t m = 0; m < 66; ++m) gaps66 += r->is_valid(f, m) ? 0 : 1;
  EXPECT_NEAR(static_cast<double>(gaps66) / (66.0 * 487.0), 0.727, 0.0005);
  std::size_t beyond = 0;
  for (std::size_t f = 0; f < r->n_frames; ++f) beyond += r->is_valid(f, 104) ? 1 : 0;
  EXPECT_EQ(beyond, 2u);
}

TEST(TrcRobustness, TruncationsAndByteFlipsNeverCrash) {
  // Every prefix, and every position overwritten with a few nasty bytes: an error value or a consistent recording.
  const std::string good = format_trc(test::synthetic_recording(6, 3));
  std::size_t accepted = 0;
  auto check = [&](const std::string& t) {
    auto r = parse_trc(t, "f");
    if (!r.ok()) {
      EXPECT_EQ(r.error().kind, ErrorKind::input);
      EXPECT_EQ(r.error().message.rfind("f: ", 0), 0u);
      return;
    }
    ++accepted;
    std::string why;
    EXPECT_TRUE(recording_is_consistent(*r, &why)) << why;
  };
  for (std::size_t n = 0; n <= good.size(); ++n) check(good.substr(0, n));
  for (std::size_t i = 0; i < good.size(); ++i)
    for (char c : {'\t', '\n', ',', 'x', '-', '"', '\0'}) {
      std::string t = good;
      t[i] = c;
      check(t);
    }
  EXPECT_GT(accepted, 0u);
}

}  // namespace mocarc
