// schemes.hpp (private): the schemes compiled into the library. registry.cpp lists them.
#pragma once

#include "mocarc/codec.hpp"

namespace mocarc::detail {

// The study's method: windowed FFT, side by side or overlapping, coefficients kept by power or frequency.
const Scheme& study_fft_scheme();

}  // namespace mocarc::detail
