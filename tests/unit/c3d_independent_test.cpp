// C3D files written by `mocarc unpack`, read by an independent reader (tests/python/c3d_independent.py,
// written from FORMATS.md alone): every valid coordinate within the bound, gaps, labels, frames and rate
// unchanged; also for DEC- and MIPS-float variants in metres made from real Intel files.
#include <gtest/gtest.h>

#include <cmath>

#include "cli_support.hpp"
#include "mocarc/recording_io.hpp"

namespace mocarc {
namespace {

using test::q;

bool python_with_numpy() {
  return std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0;
}

std::string script() { return std::string(MOCARC_SOURCE_DIR) + "/tests/python/c3d_independent.py"; }

// pack at 0.5 mm, unpack to .c3d and .trc; the independent reader compares the .c3d with the original,
// and mocarc's reader checks that the .trc holds the same coordinates as the .c3d.
void check_file(const std::string& original, const test::TempDir& dir) {
  SCOPED_TRACE(original);
  const std::string a = dir.file("a.mocarc"), c = dir.file("out.c3d"), t = dir.file("out.trc");
  auto r = test::run_mocarc("pack " + q(original) + " -o " + q(a) + " --max-error 0.5 --force");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(test::run_mocarc("unpack " + q(a) + " -o " + q(c) + " --force").exit_code, 0);
  ASSERT_EQ(test::run_mocarc("unpack " + q(a) + " -o " + q(t) + " --force").exit_code, 0);
  const std::string cmd = "/usr/bin/python3 " + q(script()) + " compare " + q(original) + " " + q(c) + " 0.5 >" +
                          dir.file("cmp.txt") + " 2>&1";
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << test::slurp(dir.file("cmp.txt"));
  auto rc3d = read_recording(c), rtrc = read_recording(t);
  ASSERT_TRUE(rc3d.ok() && rtrc.ok());
  ASSERT_EQ(rc3d->valid, rtrc->valid);
  ASSERT_EQ(rc3d->marker_names, rtrc->marker_names);
  const double mm_c = millimetres_per_unit(rc3d->units), mm_t = millimetres_per_unit(rtrc->units);
  double worst = 0;
  for (std::size_t i = 0; i < rc3d->valid.size(); ++i) {
    if (!rc3d->valid[i]) continue;
    for (int k = 0; k < 3; ++k)
      worst = std::max(worst, std::fabs(rc3d->xyz[i * 3 + k] * mm_c - rtrc->xyz[i * 3 + k] * mm_t));
  }
  // The C3D holds float32 (or the file's int16 grid); the TRC holds the decoded doubles.
  EXPECT_LE(worst, 0.5) << "TRC and C3D from one archive differ by " << worst << " mm";
}

TEST(C3dIndependent, UnpackedC3dReadsBackWithinBoundForEveryRealFile) {
  MOCARC_REQUIRE_SHARED_DATA();
  if (!python_with_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy is absent";
  test::TempDir dir;
  for (const auto& f : test::shared_files(".c3d")) {
    if (f.find("Dance.c3d") != std::string::npos) continue;  // POINT:DATA_START is 0: the simple reader cannot

    check_file(f, dir);
  }
}

TEST(C3dIndependent, DecAndMipsFloatInMetres) {
  if (!python_with_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy is absent";
  test::TempDir dir;
  const std::string src = test::sample("cmu_85_02_dance.c3d");
  for (const char* proc : {"dec", "mips"}) {
    const std::string conv = dir.file(std::string(proc) + "_m.c3d");
    const std::string cmd = "/usr/bin/python3 " + q(script()) + " convert " + q(src) + " " + q(conv) + " " + proc + " --metres";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    auto rec = read_recording(conv);
    ASSERT_TRUE(rec.ok()) << rec.error().message;
    EXPECT_EQ(rec->units, "m");
    EXPECT_EQ(rec->find_property("c3d.processor") ? *rec->find_property("c3d.processor") : "", proc);
    EXPECT_TRUE(rec->warnings.empty()) << rec->warnings.front();
    check_file(conv, dir);
  }
}

}  // namespace
}  // namespace mocarc
