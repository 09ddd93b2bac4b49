#include "mocarc/timing.hpp"

#include <cstdlib>
#include <cstring>
#include <mutex>

namespace mocarc::timing {

namespace {
std::mutex& lock() {
  static std::mutex m;
  return m;
}
std::vector<std::pair<std::string, double>>& store() {
  static std::vector<std::pair<std::string, double>> v;
  return v;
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
  store().emplace_back(phase, seconds);
}

std::vector<std::pair<std::string, double>> recorded() {
  std::lock_guard<std::mutex> g(lock());
  return store();
}

}  // namespace mocarc::timing
