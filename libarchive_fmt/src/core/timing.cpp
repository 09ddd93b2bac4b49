#include "mocarc/timing.hpp"

#include <cstdlib>
#include <cstring>
#include <malloc.h>
#include <unistd.h>

#include <cstdio>
#include <mutex>

namespace mocarc::timing {

namespace {
std::mutex& lock() {
  static std::mutex m;
  return m;
}
std::vector<Phase>& store() {
  static std::vector<Phase> v;
  return v;
}
std::size_t resident_bytes() {
  std::size_t pages = 0, resident = 0;
  if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%zu %zu", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  return resident * static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
}
}  // namespace

bool enabled() {
  static const bool on = [] {
    const char* v = std::getenv("MOCARC_TIMINGS");
    return v && *v && std::strcmp(v, "0") != 0;
  }();
  return on;
}

void record(const char* phase, double seconds) {
  std::lock_guard<std::mutex> g(lock());
  // The resident memory (every first touch of a page is a fault, which this project's VM makes costly) and
  // malloc's bytes in use, at the end of the phase.
  const struct mallinfo2 mi = mallinfo2();
  store().push_back({phase, seconds, resident_bytes(), mi.uordblks + mi.hblkhd});
}

std::vector<Phase> recorded() {
  std::lock_guard<std::mutex> g(lock());
  return store();
}

}  // namespace mocarc::timing
