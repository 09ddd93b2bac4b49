// Damaged archives, checked from outside: an archive of a real recording truncated at ~200 offsets and with
// one byte flipped at ~300 offsets. open/verify/decode never crash or hang (each case runs in a forked child
// with an alarm), verify rejects at least 95%, and an accepted file decodes exactly as the original.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include "cli_support.hpp"
#include "mocarc/files.hpp"
#include "mocarc/pipeline.hpp"
#include "mocarc/recording_io.hpp"
#include "mocarc/sha256.hpp"

namespace mocarc {
namespace {

// Everything a reader shows of an archive, as one digest: summary facts and every decoded coordinate.
std::string content_digest(const ArchiveReader& r, const Recording& rec) {
  const ArchiveSummary& s = r.summary();
  std::string text = s.format_version + "|" + s.writer + "|" + s.created_utc + "|" + s.units + "|" + s.layout.scheme;
  for (const auto& n : s.marker_names) text += "|" + n;
  for (const auto& [k, v] : s.metadata) text += "|" + k + "=" + v;
  text += "|" + std::to_string(s.rate_hz) + "|" + std::to_string(s.n_frames) + "|" + std::to_string(s.first_frame);
  text += "|" + s.source.sha256 + "|" + std::to_string(s.target.value);
  for (const auto& e : s.errors)
    for (int a = 0; a < 3; ++a) text += "|" + std::to_string(e.max_abs_error_mm[a]);
  text.append(reinterpret_cast<const char*>(rec.valid.data()), rec.valid.size());
  for (std::size_t i = 0; i < rec.xyz.size(); ++i)
    if (rec.valid[i / 3]) text.append(reinterpret_cast<const char*>(&rec.xyz[i]), sizeof(double));
  for (const auto& a : rec.attachments) text += "|" + a.name + sha256_hex(a.bytes);
  return sha256_hex(text);
}

enum Verdict { rejected = 0, accepted_same = 1, accepted_different = 2 };

// In a child process: open, check_all, decode. Exit status is the verdict; a signal is a crash or a hang.
int judge_in_child(const std::string& path, const std::string& expected) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::alarm(30);
    auto r = ArchiveReader::open(path);
    int v = rejected;
    if (r) {
      bool ok = true;
      for (const auto& c : r->check_all()) ok = ok && c.ok;
      auto rec = r->decode();
      (void)r->decode({{0}, 0, std::nullopt});  // a partial decode must not crash either
      if (ok) v = rec && content_digest(*r, *rec) == expected ? accepted_same : accepted_different;
    } else {
      (void)ArchiveReader::check_file_digests(path);  // what verify runs on a refused HDF5 file
    }
    ::_exit(v);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 100 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

TEST(Damage, TruncatedAndFlippedArchivesAreRejectedWithoutCrash) {
  test::TempDir dir;
  auto rec = read_recording(test::sample("Eb015pi.c3d"));
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const std::string good = dir.file("good.mocarc");
  PackSettings s;
  s.threads = 1;
  auto packed = pack_recording(*rec, good, s);
  ASSERT_TRUE(packed.ok()) << packed.error().message;
  std::string expected;
  {
    auto r = ArchiveReader::open(good);
    ASSERT_TRUE(r.ok());
    auto d = r->decode();
    ASSERT_TRUE(d.ok());
    expected = content_digest(*r, *d);
  }
  ASSERT_EQ(judge_in_child(good, expected), accepted_same);
  const std::string bytes = test::slurp(good);
  const std::size_t size = bytes.size();
  const std::string bad = dir.file("bad.mocarc");

  auto run = [&](const std::string& what, int cases, auto&& mutate) {
    int counts[3] = {0, 0, 0};
    std::vector<std::string> crashes, accepted_changed;
    for (int i = 0; i < cases; ++i) {
      std::string b = bytes;
      const std::size_t at = mutate(b, i);
      test::write_text(bad, b);
      const int v = judge_in_child(bad, expected);
      if (v >= 100) crashes.push_back(std::to_string(at) + " (signal " + std::to_string(v - 100) + ")");
      else counts[v]++;
      if (v == accepted_different) accepted_changed.push_back(std::to_string(at));
    }
    const double pct = 100.0 * counts[rejected] / cases;
    std::printf("[damage] %s: %d cases over %zu bytes: rejected %d (%.1f%%), accepted unchanged %d, accepted changed %d, crashed/hung %zu\n",
                what.c_str(), cases, size, counts[rejected], pct, counts[accepted_same], counts[accepted_different], crashes.size());
    for (const auto& c : crashes) ADD_FAILURE() << what << " at offset " << c << " crashed or hung";
    for (const auto& c : accepted_changed) ADD_FAILURE() << what << " at offset " << c << " was accepted but reads differently";
    EXPECT_GE(pct, 95.0) << what;
  };
  // Truncations at ~200 offsets spread over the whole file (and the very start and end).
  run("truncated", 200, [&](std::string& b, int i) {
    const std::size_t at = i == 0 ? 0 : i == 199 ? size - 1 : static_cast<std::size_t>(static_cast<double>(size) * i / 200.0);
    b.resize(at);
    return at;
  });
  // Single-byte flips at ~300 offsets: the first 2 KiB (superblock, root and group headers) densely, then
  // spread evenly; the flipped bits vary.
  run("byte flipped", 300, [&](std::string& b, int i) {
    std::size_t at = i < 100 ? static_cast<std::size_t>(i) * std::min<std::size_t>(size, 2048) / 100
                             : static_cast<std::size_t>(static_cast<double>(size) * (i - 100) / 200.0);
    at = std::min(at, size - 1);
    b[at] = static_cast<char>(b[at] ^ (1u << (i % 8)) ^ (i % 3 == 0 ? 0xff : 0));
    return at;
  });
}

// The decoded-content sums (spec §8.2) see what a decoder regression would do that a plain sum and sum of
// squares per channel could not: frames in another order, swapped axes. And the float32 error figures,
// rounded up, still honour a bound that float32 cannot represent (0.05 mm).
TEST(Damage, DecodedSumsCatchReorderedFramesAndSwappedAxes) {
  test::TempDir dir;
  auto rec = read_recording(test::sample("Eb015pi.c3d"));
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const std::string path = dir.file("a.mocarc");
  PackSettings s;
  s.target = {TargetKind::max_abs_error, 0.05};
  auto packed = pack_recording(*rec, path, s);
  ASSERT_TRUE(packed.ok()) << packed.error().message;
  auto r = ArchiveReader::open(path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  for (const auto& c : r->check_all()) EXPECT_TRUE(c.ok) << c.part << " " << c.check << ": " << c.message;
  auto d = r->decode();
  ASSERT_TRUE(d.ok());
  auto failing = [&](const Recording& x) {
    std::vector<std::string> parts;
    for (const auto& c : r->check_decoded(x))
      if (!c.ok) parts.push_back(c.part);
    return parts;
  };
  EXPECT_TRUE(failing(*d).empty());
  // Two present frames of marker 0 exchanged (all axes): the plain sums of every channel are unchanged.
  std::size_t f1 = d->n_frames, f2 = d->n_frames;
  for (std::size_t f = 0; f < d->n_frames; ++f)
    if (d->is_valid(f, 0)) {
      if (f1 == d->n_frames) f1 = f;
      else if (std::fabs(d->at(f, 0, 0) - d->at(f1, 0, 0)) > 1.0) { f2 = f; break; }
    }
  ASSERT_LT(f2, d->n_frames);
  Recording swapped = *d;
  for (int a = 0; a < 3; ++a) std::swap(swapped.at(f1, 0, a), swapped.at(f2, 0, a));
  EXPECT_EQ(failing(swapped), std::vector<std::string>{"marker " + d->marker_names[0]});
  // X and Y of marker 1 exchanged everywhere: its sum of squares over the marker is unchanged.
  Recording axes = *d;
  for (std::size_t f = 0; f < axes.n_frames; ++f) std::swap(axes.at(f, 1, 0), axes.at(f, 1, 1));
  EXPECT_EQ(failing(axes), std::vector<std::string>{"marker " + d->marker_names[1]});
  // A change of one coordinate by 1 mm.
  Recording moved = *d;
  const std::size_t m2 = moved.n_markers() > 2 ? 2 : 0;
  for (std::size_t f = 0; f < moved.n_frames; ++f)
    if (moved.is_valid(f, m2)) {
      moved.at(f, m2, 2) += 1.0;
      break;
    }
  EXPECT_EQ(failing(moved), std::vector<std::string>{"marker " + d->marker_names[m2]});
}

// A handful of the same through the CLI binary: exit 1 (or 3), one line, never a crash.
TEST(Damage, CliOnDamagedArchives) {
  test::TempDir dir;
  const std::string good = dir.file("good.mocarc");
  auto r = test::run_mocarc("pack " + test::q(test::sample("Eb015pi.c3d")) + " -o " + test::q(good));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string bytes = test::slurp(good);
  const std::string good_csv = dir.file("good.csv");
  ASSERT_EQ(test::run_mocarc("unpack " + test::q(good) + " -o " + test::q(good_csv)).exit_code, 0);
  for (int i = 1; i <= 6; ++i) {
    for (bool flip : {false, true}) {
      std::string b = bytes;
      const std::size_t at = bytes.size() * i / 7;
      if (flip) b[at] = static_cast<char>(b[at] ^ 0x10);
      else b.resize(at);
      const std::string bad = dir.file("bad" + std::to_string(i) + (flip ? "f" : "t") + ".mocarc");
      test::write_text(bad, b);
      auto v = test::run_mocarc("verify " + test::q(bad));
      // A flipped byte may fall in space HDF5 leaves unused (alignment, free space): then verify is right to
      // accept the file, and it must read exactly as the good one (checked below).
      const bool unused_byte = flip && v.exit_code == 0;
      EXPECT_TRUE(v.exit_code == 1 || v.exit_code == 3 || unused_byte) << bad << ": " << v.exit_code << v.out << v.err;
      auto in = test::run_mocarc("inspect " + test::q(bad));
      EXPECT_TRUE(in.exit_code == 0 || in.exit_code == 1 || in.exit_code == 3) << in.exit_code << in.err;
      const std::string out = dir.file("out" + std::to_string(i) + ".csv");
      auto u = test::run_mocarc("unpack " + test::q(bad) + " -o " + test::q(out));
      EXPECT_TRUE(u.exit_code == 1 || u.exit_code == 3 || (u.exit_code == 0 && flip)) << u.exit_code << u.err;
      if (u.exit_code != 0) {
        EXPECT_FALSE(std::filesystem::exists(out));
      }
      if (unused_byte) {
        EXPECT_EQ(u.exit_code, 0) << bad;
        EXPECT_EQ(test::slurp(out), test::slurp(good_csv)) << bad << ": accepted by verify but reads differently";
      }
      std::filesystem::remove(out);
    }
  }
}

}  // namespace
}  // namespace mocarc
