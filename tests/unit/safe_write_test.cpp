// Safe writes, checked from outside: a pack killed with SIGKILL part-way through a 15-minute recording leaves
// nothing broken under the output name and the input unchanged; a full disk gives exit 4 and no output.
#include <signal.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <thread>

#include "cli_support.hpp"
#include "mocarc/archive.hpp"
#include "mocarc/recording_io.hpp"
#include "mocarc/sha256.hpp"

namespace mocarc {
namespace {

namespace fs = std::filesystem;

// 15 minutes, 41 markers, 120 Hz of smooth motion with a few gaps, as C3D (float storage).
Recording long_recording() {
  Recording rec;
  rec.rate_hz = 120;
  rec.units = "mm";
  rec.first_frame = 1;
  const std::size_t nm = 41, nf = 15 * 60 * 120;
  for (std::size_t m = 0; m < nm; ++m) rec.marker_names.push_back("M" + std::to_string(m));
  rec.n_frames = nf;
  rec.xyz.assign(nf * nm * 3, 0.0);
  rec.valid.assign(nf * nm, 1);
  for (std::size_t f = 0; f < nf; ++f) {
    const double t = static_cast<double>(f) / 120.0;
    for (std::size_t m = 0; m < nm; ++m) {
      const double k = static_cast<double>(m);
      rec.at(f, m, 0) = 500 + 300 * std::sin(0.3 * t + k) + 20 * std::sin(3.1 * t * (1 + k / 50));
      rec.at(f, m, 1) = 800 + 200 * std::cos(0.2 * t + 2 * k) + 15 * std::sin(2.3 * t);
      rec.at(f, m, 2) = 1000 + 50 * k + 30 * std::sin(1.7 * t + k);
      if (m % 7 == 3 && f % 5000 < 40) {
        rec.valid[f * nm + m] = 0;
        for (int a = 0; a < 3; ++a) rec.at(f, m, a) = std::nan("");
      }
    }
  }
  return rec;
}

pid_t spawn_mocarc(const std::vector<std::string>& args) {
  std::fflush(stdout);  // else the child's freopen writes out what the parent had buffered
  std::fflush(stderr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<char*> argv;
    static std::string tool = MOCARC_TOOL;
    argv.push_back(tool.data());
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    std::freopen("/dev/null", "w", stdout);
    std::freopen("/dev/null", "w", stderr);
    ::execv(tool.c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

// Runs mocarc with args; if it is still running after `delay` seconds, sends it `sig` and waits. Returns whether it
// had exited by itself; status is its wait status either way.
bool run_or_signal_after(const std::vector<std::string>& args, double delay, int sig, int& status) {
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = spawn_mocarc(args);
  EXPECT_GT(pid, 0);
  if (pid <= 0) return false;
  status = 0;
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < delay) {
    if (::waitpid(pid, &status, WNOHANG) == pid) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ::kill(pid, sig);
  ::waitpid(pid, &status, 0);
  return false;
}

std::vector<fs::path> temporaries(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) out.push_back(e.path());
  return out;
}

TEST(SafeWrite, KillDashNineDuringPackLeavesNothingBroken) {
  test::TempDir dir;
  const std::string input = dir.file("long.c3d"), output = dir.file("long.mocarc");
  ASSERT_TRUE(write_recording(long_recording(), input).ok());
  const std::string input_sha = sha256_hex(test::slurp(input));
  std::printf("[kill-9] input %s: %ju bytes\n", input.c_str(), static_cast<std::uintmax_t>(fs::file_size(input)));
  bool completed = false;
  for (double delay : {0.3, 1.0, 2.5, 5.0, 10.0, 20.0}) {
    fs::remove(output);
    int status = 0;
    const bool exited = run_or_signal_after({"pack", input, "-o", output, "--threads", "2"}, delay, SIGKILL, status);
    const auto tmps = temporaries(dir.path());
    const bool final_exists = fs::exists(output);
    std::printf("[kill-9] after %.1f s: %s; final name %s; %zu temporary file(s) left\n", delay,
                exited ? "pack had finished" : "killed", final_exists ? "exists" : "absent", tmps.size());
    EXPECT_EQ(sha256_hex(test::slurp(input)), input_sha) << "the input changed";
    if (final_exists) {
      auto r = ArchiveReader::open(output);
      ASSERT_TRUE(r.ok()) << r.error().message;
      EXPECT_TRUE(r->check_integrity().ok()) << r->check_integrity().error().message;
    }
    if (exited) {
      EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
      EXPECT_TRUE(final_exists);
      EXPECT_TRUE(tmps.empty());
      completed = true;
      break;
    }
    for (const auto& t : tmps) fs::remove(t);  // a kill -9 cannot be caught; the leftover has its own name
  }
  if (!completed) std::printf("[kill-9] the pack never finished within 20 s (slow machine); every kill was checked\n");
}

TEST(SafeWrite, FullDiskGivesExit4AndNoOutput) {
  test::TempDir dir;
  const fs::path mnt = dir.path() / "small";
  fs::create_directories(mnt);
  // A file system with room for half the archive.
  const std::string probe = dir.file("probe.mocarc");
  ASSERT_EQ(test::run_mocarc("pack " + test::q(test::sample("cmu_85_02_dance.c3d")) + " -o " + test::q(probe)).exit_code, 0);
  const std::uintmax_t room = std::max<std::uintmax_t>(4096, fs::file_size(probe) / 2 / 4096 * 4096);
  const std::string opts = "size=" + std::to_string(room);
  if (::geteuid() != 0 || ::mount("tmpfs", mnt.c_str(), "tmpfs", 0, opts.c_str()) != 0)
    GTEST_SKIP() << "cannot mount a small tmpfs here (needs root); full-disk test skipped";
  const std::string out = (mnt / "dance.mocarc").string();
  auto r = test::run_mocarc("pack " + test::q(test::sample("cmu_85_02_dance.c3d")) + " -o " + test::q(out));
  std::printf("[full-disk] pack of a %ju-byte archive into %ju bytes: exit %d: %s", static_cast<std::uintmax_t>(fs::file_size(probe)),
              room, r.exit_code, r.err.c_str());
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(test::count_files(mnt), 0);
  ::umount(mnt.c_str());
}

// unpack writes a text output piece by piece: a disk that fills up in the middle of it gives exit 4 and leaves
// neither the output nor its temporary file.
TEST(SafeWrite, FullDiskDuringUnpackGivesExit4AndNoOutput) {
  test::TempDir dir;
  const std::string archive = dir.file("dance.mocarc");
  ASSERT_EQ(test::run_mocarc("pack " + test::q(test::sample("cmu_85_02_dance.c3d")) + " -o " + test::q(archive)).exit_code, 0);
  const fs::path mnt = dir.path() / "small";
  fs::create_directories(mnt);
  // Room for 256 KiB: the TRC of the sample's 810 frames is about 2 MB, two pieces and more.
  if (::geteuid() != 0 || ::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=262144") != 0)
    GTEST_SKIP() << "cannot mount a small tmpfs here (needs root); full-disk test skipped";
  const std::string out = (mnt / "dance.trc").string();
  auto r = test::run_mocarc("unpack " + test::q(archive) + " -o " + test::q(out));
  std::printf("[full-disk] unpack to a 256 KiB file system: exit %d: %s", r.exit_code, r.err.c_str());
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("dance.trc"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(test::count_files(mnt), 0);
  ::umount(mnt.c_str());
}

// An unpack interrupted (SIGTERM, SIGINT, SIGHUP) while it writes a long output removes its temporary file and
// dies of the signal: neither the output nor a temporary is left. The kill comes later and later until the unpack
// finishes first; at least one kill must land before it has finished (the 15-minute take's CSV is about 250 MB).
TEST(SafeWrite, InterruptedUnpackLeavesNothing) {
  test::TempDir dir;
  const std::string input = dir.file("long.c3d"), archive = dir.file("long.mocarc"), output = dir.file("long.csv");
  ASSERT_TRUE(write_recording(long_recording(), input).ok());
  ASSERT_EQ(test::run_mocarc("pack " + test::q(input) + " -o " + test::q(archive)).exit_code, 0);
  fs::remove(input);
  int landed = 0;
  const int signals[] = {SIGTERM, SIGINT, SIGHUP};
  int round = 0;
  for (double delay : {0.05, 0.1, 0.2, 0.3, 0.5, 0.8, 1.2, 2.0, 4.0}) {
    const int sig = signals[round++ % 3];
    fs::remove(output);
    int status = 0;
    run_or_signal_after({"unpack", archive, "-o", output}, delay, sig, status);
    const bool killed = WIFSIGNALED(status) && WTERMSIG(status) == sig;
    const auto tmps = temporaries(dir.path());
    std::printf("[interrupt] signal %d after %.2f s: %s; output %s; %zu temporary file(s) left\n", sig, delay,
                killed ? "killed by it" : "unpack had finished", fs::exists(output) ? "exists" : "absent", tmps.size());
    EXPECT_TRUE(tmps.empty()) << "after " << delay << " s";
    if (killed) {
      EXPECT_FALSE(fs::exists(output));
      ++landed;
      continue;
    }
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    EXPECT_TRUE(fs::exists(output));
    break;
  }
  EXPECT_GE(landed, 1) << "no signal came while unpack was writing";
}

}  // namespace
}  // namespace mocarc
