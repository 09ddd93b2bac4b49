// mocarc: one binary, subcommands (CLI11). Exit codes are documented in README.md.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <iterator>
#include <cstring>
#include <string>

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>
#include <csignal>
#include <iostream>

#include "cli.hpp"
#include "mocarc/files.hpp"
#include "mocarc/timing.hpp"

namespace {

// Page faults are what a pack or unpack of a few MB mostly waits on: every first touch of a 4 KiB page costs
// ~12 us on this project's machine (a VM; 50 MB first touch 150 ms, second pass 2.5 ms). Transparent huge
// pages (2 MiB, one fault each) are given, where the kernel's policy is "madvise", to memory advised with
// MADV_HUGEPAGE. glibc's malloc does that only through the tunable glibc.malloc.hugetlb, read at process start
// (mocarc used to re-execute itself with it set: 3.5 ms per run). Instead, malloc is told to serve every block
// from its main heap and keep freed memory; the heap is grown once by kHeapReserve of address space (not memory:
// pages are allocated when first touched) and that range is advised. perf stat, 15 runs, re-exec -> this:
// unpack choreonet/14 51.2 -> 43.5 ms, c3dorg/Dance1 30.9 -> 23.2 ms; pack choreonet/14 111.9 -> 108.2 ms.
// MOCARC_NO_THP=1 turns the advice off. Threads share the main heap (M_ARENA_MAX 1), so their blocks get huge
// pages too: with two arenas unpack of choreonet/14 took 46.0 ms instead of 41.0 (medians of 48 alternated runs).
constexpr std::size_t kHeapReserve = std::size_t{512} << 20;
constexpr std::uintptr_t kHugePage = std::uintptr_t{2} << 20;

void configure_heap() {
  // Keep freed memory for reuse instead of returning every large buffer to the kernel: a pack allocates and
  // frees several recording-sized arrays, and each fresh mmap costs a page fault per 4 KiB. Measured on
  // choreonet/14.c3d (perf stat, 5 runs): 12866 -> 8638 page faults, 377 -> 210 ms CPU.
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 64 << 20);
  if (std::getenv("MOCARC_NO_THP")) return;
  mallopt(M_ARENA_MAX, 1);
  void* block = std::malloc(kHeapReserve);  // from the heap (below the mmap threshold); freed, it stays there
  if (!block) return;
  const auto lo = (reinterpret_cast<std::uintptr_t>(block) + kHugePage - 1) & ~(kHugePage - 1);
  const auto hi = reinterpret_cast<std::uintptr_t>(::sbrk(0)) & ~(kHugePage - 1);
  std::free(block);
  if (hi > lo) ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // advice only: failure is harmless
}

// An interrupted command (Ctrl-C, kill, a closed terminal) removes the temporary files it was writing, pack's
// archive, unpack's output, study's archives, then dies of the signal as it would have (exit 130 for SIGINT in a
// shell). A kill -9 cannot be caught: its temporary file stays, under its own name, never under the final one.
extern "C" void remove_temporaries_and_reraise(int sig) {
  mocarc::remove_temporary_files();
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

}  // namespace

int main(int argc, char** argv) {
  configure_heap();
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) std::signal(sig, remove_temporaries_and_reraise);
  CLI::App app{"mocarc: archive optical motion-capture recordings under a guaranteed error bound"};
  app.set_version_flag("--version", "mocarc " MOCARC_VERSION);
  app.require_subcommand(1);
  int rc = 0;
  mocarc::cli::add_pack(app, rc);
  mocarc::cli::add_unpack(app, rc);
  mocarc::cli::add_inspect(app, rc);
  mocarc::cli::add_verify(app, rc);
  mocarc::cli::add_report(app, rc);
  mocarc::cli::add_plot(app, rc);
  mocarc::cli::add_study(app, rc);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 returns 0 for --help/--version; every real parse error is a usage error (exit 2).
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (mocarc::timing::enabled()) {
    for (const auto& p : mocarc::timing::recorded())
      std::fprintf(stderr, "timing %-28s %9.3f ms  resident %5.1f MB, malloc %5.1f MB\n", p.name.c_str(), p.seconds * 1e3,
                   static_cast<double>(p.resident_bytes) / 1e6, static_cast<double>(p.in_use_bytes) / 1e6);
  }
  return rc;
}
