// timing.hpp: wall-clock times of the pipeline's phases, recorded only when the environment variable
// MOCARC_TIMINGS is set (to anything but "0"). The library records; the CLI prints them to stderr at exit.
// Used to find where an end-to-end pack or unpack spends its time (bench/e2e.sh, bench/README.md).
#pragma once

#include <chrono>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace mocarc::timing {

bool enabled();
struct Phase {
  std::string name;
  double seconds = 0;
  std::size_t resident_bytes = 0;  // the process's resident memory when the phase ended (/proc/self/statm)
  std::size_t in_use_bytes = 0;    // malloc's bytes allocated then (glibc mallinfo2)
};
// Appends the phase with its duration and the memory in use now. Thread-safe.
void record(const char* phase, double seconds);
// The phases recorded so far, in order.
std::vector<Phase> recorded();

// Times a scope: records (phase, elapsed) when destroyed or when stop() is called, if timing is enabled.
class Scope {
 public:
  explicit Scope(const char* phase) : phase_(phase), t0_(std::chrono::steady_clock::now()) {}
  ~Scope() { stop(); }
  Scope(const Scope&) = delete;
  Scope& operator=(const Scope&) = delete;
  void stop() {
    if (!phase_) return;
    if (enabled()) record(phase_, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count());
    phase_ = nullptr;
  }

 private:
  const char* phase_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace mocarc::timing
