#include "core/fftw_planner.hpp"

namespace mocarc::detail {

std::mutex& fftw_planner_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace mocarc::detail
