// fftw_planner.hpp (private): the one lock for FFTW's planner, shared by every stage that uses FFTW.
// FFTW's planner (plan creation and destruction) is not thread-safe (FFTW manual, "Thread safety");
// executing an existing plan on new arrays is.
#pragma once

#include <mutex>

namespace mocarc::detail {

std::mutex& fftw_planner_mutex();

}  // namespace mocarc::detail
