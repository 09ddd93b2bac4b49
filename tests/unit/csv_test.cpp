#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <string_view>
#include <vector>

#include "mocarc/csv.hpp"
#include "mocarc/trc.hpp"
#include "test_support.hpp"
#include "text_test_support.hpp"

namespace mocarc {

namespace {

const char* k_plain =
    "# mocarc plain CSV\n"
    "# rate_hz: 50\n"
    "# units: CM\n"
    "# first_frame: 4\n"
    "# trc.CameraRate: 200\n"
    "frame,time,A_X,A_Y,A_Z,\"Sub:B,1_X\",\"Sub:B,1_Y\",\"Sub:B,1_Z\"\n"
    "4,0,1,2,3,,,\n"
    "5,0.02,1.5,NaN,3.5,4,5,6\n"
    "6,0.04,0,0,0,4.5,5.5,6.5\n";

// A Vicon Nexus export with two markers, a gap, and a Model Outputs section after the blank line.
const char* k_nexus =
    "Trajectories,,,,,,,\r\n"
    "100,,,,,,,\r\n"
    ",,Bob:LASI,,,Bob:RASI,,\r\n"
    "Frame,Sub Frame,X,Y,Z,X,Y,Z\r\n"
    ",,mm,mm,mm,mm,mm,mm\r\n"
    "10,0,1.5,2.5,3.5,,,\r\n"
    "11,0,1.25,2.25,3.25,4,5,6\r\n"
    "\r\n"
    "Model Outputs,,,\r\n"
    "100,,,\r\n";

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
  return s;
}

std::string rejection(const std::string& text, const std::string& name = "bad.csv") {
  auto r = parse_csv(text, name);
  EXPECT_FALSE(r.ok()) << "accepted: " << text.substr(0, 200);
  if (r.ok()) return {};
  EXPECT_EQ(r.error().kind, ErrorKind::input);
  EXPECT_EQ(r.error().message.rfind(name + ": ", 0), 0u) << r.error().message;
  return r.error().message;
}

void expect_nexus_markers_facts(const std::string& path) {
  auto r = parse_csv(test::read_text(path), path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  // README: 51 markers, 580 frames, 100 Hz, mm, 305 missing samples (the same trial as ezc3d/Vicon.c3d).
  EXPECT_EQ(r->n_markers(), 51u);
  EXPECT_EQ(r->n_frames, 580u);
  EXPECT_EQ(r->rate_hz, 100.0);
  EXPECT_EQ(r->units, "mm");
  EXPECT_EQ(test::count_gaps(*r), 305u);
  EXPECT_EQ(r->first_frame, 1);
  EXPECT_EQ(r->marker_names.front(), "boite:gauche_ext");
  EXPECT_EQ(r->marker_names.back(), "Daphnee:LATH");
  EXPECT_EQ(r->at(0, 0, 0), 44.1628);
  EXPECT_EQ(r->at(0, 0, 1), -276.862);
  ASSERT_NE(r->find_property("nexus.subjects"), nullptr);
  EXPECT_EQ(*r->find_property("nexus.subjects"), "boite,Daphnee");
  EXPECT_EQ(r->source.format, "csv-nexus");
  EXPECT_TRUE(r->warnings.empty()) << r->warnings.front();
  std::string why;
  EXPECT_TRUE(recording_is_consistent(*r, &why)) << why;
}

}  // namespace

TEST(Csv, ParsesPlainDialect) {
  auto r = parse_csv(k_plain, "p.csv");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->marker_names, (std::vector<std::string>{"A", "Sub:B,1"}));
  EXPECT_EQ(r->rate_hz, 50.0);
  EXPECT_EQ(r->units, "cm");
  EXPECT_EQ(r->first_frame, 4);
  EXPECT_EQ(r->n_frames, 3u);
  EXPECT_EQ(r->valid, (std::vector<std::uint8_t>{1, 0, 0, 1, 0, 1}));  // blank, NaN, 0,0,0 are gaps
  EXPECT_EQ(r->at(2, 1, 2), 6.5);
  ASSERT_NE(r->find_property("trc.CameraRate"), nullptr);
  EXPECT_EQ(*r->find_property("trc.CameraRate"), "200");
  EXPECT_EQ(r->source.format, "csv-plain");
  ReadOptions keep;
  keep.zero_is_gap = false;
  auto z = parse_csv(k_plain, "p.csv", keep);
  ASSERT_TRUE(z.ok());
  EXPECT_TRUE(z->is_valid(2, 0));
}

TEST(Csv, PlainWithoutFrameAndTimeColumns) {
  auto r = parse_csv("# rate_hz: 25\n# units: m\nA_X,A_Y,A_Z\n1,2,3\n4,5,6\n", "nf.csv");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->n_frames, 2u);
  EXPECT_EQ(r->first_frame, 1);
  EXPECT_EQ(r->rate_hz, 25.0);
  EXPECT_EQ(r->at(1, 0, 0), 4.0);
}

TEST(Csv, PlainRateFromTimeColumn) {
  auto r = parse_csv("frame,time,A_X,A_Y,A_Z\n1,0.000,1,2,3\n2,0.017,1,2,3\n3,0.033,1,2,3\n", "t.csv");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->rate_hz, 60.0);
  EXPECT_TRUE(test::has_warning_containing(*r, "derived from the time column"));
  EXPECT_TRUE(test::has_warning_containing(*r, "no units comment"));
}

TEST(Csv, RoundTripIsBitExact) {
  Recording rec = test::synthetic_recording(30, 4);
  rec.first_frame = -2;
  rec.rate_hz = 65.04;
  rec.units = "m";
  rec.marker_names = {"plain", "with,comma", "with \"quote\"", " spaced "};
  rec.properties = {{"trc.CameraRate", "130"}, {"nexus.subjects", "Bob,Ann"}};
  const std::string text = format_csv(rec);
  EXPECT_EQ(text.find("# rate_hz: 65.04\n# units: m\n# first_frame: -2\n"), text.find("# rate_hz"));
  EXPECT_NE(text.find("\"with,comma_X\""), std::string::npos);
  EXPECT_NE(text.find("\"with \"\"quote\"\"_Y\""), std::string::npos);
  auto back = parse_csv(text, "rt.csv");
  ASSERT_TRUE(back.ok()) << back.error().message;
  test::expect_same_recording(rec, *back);
  EXPECT_EQ(back->properties, rec.properties);
}

TEST(Csv, TrcToCsvToTrcKeepsHeaderFields) {
  Recording rec = test::synthetic_recording(5, 2);
  rec.properties = {{"trc.CameraRate", "480"}, {"trc.OrigDataStartFrame", "12"}};
  auto via_csv = parse_csv(format_csv(rec), "x.csv");
  ASSERT_TRUE(via_csv.ok()) << via_csv.error().message;
  const std::string trc = format_trc(*via_csv);
  EXPECT_NE(trc.find("\n120\t480\t5\t2\tmm\t120\t12\t5\n"), std::string::npos) << trc.substr(0, 300);
}

TEST(Csv, ParsesNexusExport) {
  auto r = parse_csv(k_nexus, "n.csv");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->marker_names, (std::vector<std::string>{"Bob:LASI", "Bob:RASI"}));
  EXPECT_EQ(r->first_frame, 10);
  EXPECT_EQ(r->n_frames, 2u);
  EXPECT_EQ(r->valid, (std::vector<std::uint8_t>{1, 0, 1, 1}));
  EXPECT_EQ(r->at(1, 0, 1), 2.25);
  EXPECT_EQ(*r->find_property("nexus.subjects"), "Bob");
  EXPECT_TRUE(test::has_warning_containing(*r, "other sections"));
  // Units in capitals are normalized; a Devices section before Trajectories is skipped.
  auto d = parse_csv("Devices,,\r\n1000,,\r\n,,Plate\r\nFrame,Sub Frame,Fx\r\n,,N\r\n1,0,3\r\n\r\n" +
                         replace_all(k_nexus, ",,mm,mm,mm,mm,mm,mm", ",,MM,MM,MM,MM,MM,MM"),
                     "d.csv");
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_EQ(d->n_markers(), 2u);
  EXPECT_EQ(d->units, "mm");
}

TEST(Csv, RejectsBadInput) {
  EXPECT_NE(rejection("").find("empty"), std::string::npos);
  EXPECT_NE(rejection(std::string("frame,time\0\0", 12)).find("NUL"), std::string::npos);
  EXPECT_NE(rejection("hello,world\n1,2\n").find("not a recognised CSV"), std::string::npos);
  // Plain dialect.
  EXPECT_NE(rejection("frame,A_X,A_Y,A_Z\n1,1,2,3\n").find("no '# rate_hz"), std::string::npos);
  EXPECT_NE(rejection(replace_all(k_plain, "# rate_hz: 50", "# rate_hz: -5")).find("line 2: rate_hz '-5'"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_plain, "# units: CM", "# units: ft")).find("line 3: unknown units 'ft'"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_plain, "A_X,A_Y,A_Z", "A_X,B_Y,A_Z")).find("line 6: columns 3 to 5"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_plain, "A_X,A_Y,A_Z", "A_X,A_Y,A_W")).find("should be <name>_Z"),
            std::string::npos);
  EXPECT_NE(rejection("# rate_hz: 10\nframe,time\n1,0\n").find("no marker columns"), std::string::npos);
  EXPECT_NE(rejection("# rate_hz: 10\nframe,time,A_X,A_Y,A_Z\n").find("no data rows"), std::string::npos);
  std::string cut(k_plain);
  cut = cut.substr(0, cut.rfind(",5.5,6.5"));
  EXPECT_NE(rejection(cut).find("line 9: expected 8 fields, found 6"), std::string::npos);
  EXPECT_NE(rejection(replace_all(k_plain, "4,5,6\n", "4,5,6,7\n")).find("line 8: expected 8 fields, found 9"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_plain, "1.5,NaN", "1.5,x1")).find("line 8: field 4 'x1' is not a number"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_plain, "\"Sub:B,1_Z\"", "\"Sub:B,1_Z")).find("unterminated quote"),
            std::string::npos);
  // Nexus dialect.
  EXPECT_NE(rejection(replace_all(k_nexus, "100,,,,,,,", "0,,,,,,,")).find("line 2: the frame rate '0'"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_nexus, ",,mm,mm,mm,mm,mm,mm", ",,mm,mm,mm,in,in,in")).find("unknown units 'in'"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_nexus, "11,0,1.25,2.25,3.25,4,5,6", "11,0,1.25,2.25")).find("line 7: expected 8"),
            std::string::npos);
  EXPECT_NE(rejection(replace_all(k_nexus, "1.25,2.25", "1.25,abc")).find("line 7: field 4 'abc'"), std::string::npos);
  EXPECT_NE(rejection("Trajectories\r\n100\r\n,,A,,\r\nFrame,Sub Frame,X,Y,Z\r\n,,mm,mm,mm\r\n\r\n").find("no data rows"),
            std::string::npos);
  EXPECT_NE(rejection("Devices,,\r\n1000,,\r\n").find("no 'Trajectories' section"), std::string::npos);
  EXPECT_NE(rejection("Trajectories\r\n100\r\n,,,,\r\nFrame,Sub Frame\r\n,,\r\n1,0\r\n").find("no markers"),
            std::string::npos);
}

TEST(CsvShared, NexusMarkersFacts) {
  MOCARC_REQUIRE_SHARED_DATA();
  expect_nexus_markers_facts(test::shared_data_dir() + "/pyomeca/markers.csv");
}

TEST(CsvShared, ShippedSampleMatchesFacts) {
  // samples/vicon_nexus_markers.csv is a verbatim copy of pyomeca/markers.csv (samples/NOTICE.md).
  expect_nexus_markers_facts(std::string(MOCARC_SOURCE_DIR) + "/samples/vicon_nexus_markers.csv");
}

// The text writers hand their output on in pieces of about a mebibyte (unpack streams them into the file), and
// the pieces joined read back as the recording: a take several mebibytes long as CSV and as TRC.
TEST(Csv, LongTextComesInBoundedPiecesThatJoinToTheText) {
  const Recording rec = test::synthetic_recording(6000, 41);
  for (const bool csv : {true, false}) {
    SCOPED_TRACE(csv ? "csv" : "trc");
    std::vector<std::size_t> sizes;
    std::string joined;
    const auto write = [&](std::string_view piece) {
      sizes.push_back(piece.size());
      joined.append(piece);
    };
    if (csv) format_csv(rec, write); else format_trc(rec, write);
    ASSERT_GE(sizes.size(), 3u) << joined.size() << " bytes in one piece";
    for (std::size_t i = 0; i + 1 < sizes.size(); ++i) {
      EXPECT_GE(sizes[i], std::size_t{1} << 20);
      EXPECT_LT(sizes[i], (std::size_t{1} << 20) + 8192) << "piece " << i;  // a piece ends after the row that fills it
    }
    auto back = csv ? parse_csv(joined, "long.csv") : parse_trc(joined, "long.trc");
    ASSERT_TRUE(back.ok()) << back.error().message;
    test::expect_same_recording(rec, *back);
  }
}

TEST(CsvShared, EveryCsvAndTrcRoundTripsThroughPlainCsv) {
  MOCARC_REQUIRE_SHARED_DATA();
  auto files = test::shared_files(".csv");
  ASSERT_FALSE(files.empty());
  for (const auto& path : files) {
    SCOPED_TRACE(path);
    auto r = parse_csv(test::read_text(path), path);
    ASSERT_TRUE(r.ok()) << r.error().message;
    auto back = parse_csv(format_csv(*r), "rewritten.csv");
    ASSERT_TRUE(back.ok()) << back.error().message;
    test::expect_same_recording(*r, *back);
    EXPECT_EQ(back->properties, r->properties);
    // And through TRC.
    auto trc = parse_trc(format_trc(*r), "rewritten.trc");
    ASSERT_TRUE(trc.ok()) << trc.error().message;
    test::expect_same_recording(*r, *trc);
  }
  for (const auto& path : test::shared_files(".trc")) {
    SCOPED_TRACE(path);
    auto r = parse_trc(test::read_text(path), path);
    ASSERT_TRUE(r.ok()) << r.error().message;
    auto back = parse_csv(format_csv(*r), "from_trc.csv");
    ASSERT_TRUE(back.ok()) << back.error().message;
    test::expect_same_recording(*r, *back);
    EXPECT_EQ(back->properties, r->properties);
  }
}

TEST(CsvRobustness, TruncationsAndByteFlipsNeverCrash) {
  // Every prefix, and every position overwritten with a few nasty bytes: an error value or a consistent recording.
  const std::string good = std::string(k_nexus) + format_csv(test::synthetic_recording(6, 3));
  std::size_t accepted = 0;
  auto check = [&](const std::string& t) {
    auto r = parse_csv(t, "f");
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
