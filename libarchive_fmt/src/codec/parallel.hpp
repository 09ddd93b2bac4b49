// parallel.hpp: the codec's one loop over threads (private to src/codec/).
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <thread>
#include <vector>

namespace mocarc::detail {

// Runs f(0) ... f(n - 1) on up to `threads` threads (the calling one included), each index exactly once;
// every f(i) must touch only its own outputs, so the results do not depend on the number of threads.
template <class F>
void parallel_for(std::size_t n, unsigned threads, F&& f) {
  const unsigned t = static_cast<unsigned>(std::min<std::size_t>(threads, n));
  if (t <= 1) {
    for (std::size_t i = 0; i < n; ++i) f(i);
    return;
  }
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t i = next++; i < n; i = next++) f(i);
  };
  std::vector<std::thread> pool;
  for (unsigned i = 1; i < t; ++i) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
}

}  // namespace mocarc::detail
