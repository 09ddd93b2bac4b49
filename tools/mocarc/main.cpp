// mocarc: one binary, subcommands (CLI11). Exit codes are documented in README.md.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <cstring>
#include <string>

#include <malloc.h>
#include <unistd.h>
#include <iostream>

#include "cli.hpp"
#include "mocarc/timing.hpp"

namespace {

// Page faults are what a pack or unpack of a few MB mostly waits on: every first touch of a 4 KiB page costs
// ~12 us on this project's machine (a VM; 50 MB first touch 150 ms, second pass 2.5 ms). glibc's malloc can
// ask for transparent huge pages (2 MiB, one fault each) but only through the tunable glibc.malloc.hugetlb,
// which is read at process start; so mocarc re-executes itself once with it set. choreonet/14.c3d, perf stat,
// 5 runs: pack 8598 -> 413 faults, 261 -> 132 ms CPU; unpack 3524 -> 825 faults, 126 -> 54 ms CPU.
// MOCARC_NO_THP=1 turns this off; where exec fails, mocarc simply runs on.
void reexec_with_huge_pages(int argc, char** argv) {
  // Only the commands that move a whole recording through memory; --version, --help and inspect stay one exec.
  static const char* heavy[] = {"pack", "unpack", "verify", "report", "plot", "study"};
  if (argc < 2 || std::getenv("MOCARC_NO_THP")) return;
  if (std::none_of(std::begin(heavy), std::end(heavy), [&](const char* c) { return std::strcmp(argv[1], c) == 0; })) return;
  const char* t = std::getenv("GLIBC_TUNABLES");
  if (t && std::strstr(t, "glibc.malloc.hugetlb")) return;  // already set (by us or the user): never loops
  const std::string v = (t && *t) ? std::string(t) + ":glibc.malloc.hugetlb=1" : std::string("glibc.malloc.hugetlb=1");
  if (::setenv("GLIBC_TUNABLES", v.c_str(), 1) != 0) return;
  ::execv("/proc/self/exe", argv);
}

}  // namespace

int main(int argc, char** argv) {
  reexec_with_huge_pages(argc, argv);
  // Keep freed memory for reuse instead of returning every large buffer to the kernel: a pack allocates and
  // frees several recording-sized arrays, and each fresh mmap costs a page fault per 4 KiB. Measured on
  // choreonet/14.c3d (perf stat, 5 runs): 12866 -> 8638 page faults, 377 -> 210 ms CPU.
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 64 << 20);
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
    for (const auto& [phase, seconds] : mocarc::timing::recorded())
      std::fprintf(stderr, "timing %-28s %9.3f ms\n", phase.c_str(), seconds * 1e3);
  }
  return rc;
}
