// schemes.hpp (private): the schemes compiled into the library. registry.cpp lists them.
#pragma once

#include "mocarc/codec.hpp"

namespace mocarc::detail {

// The default: per channel and block, orthonormal DCT-II + quantisation + a correction layer that bounds the
// error, coded with an adaptive binary range coder (spec/CODEC-mocarc-dct.md).
const Scheme& mocarc_dct_scheme();

// The study's method: windowed FFT, side by side or overlapping, coefficients kept by power or frequency.
const Scheme& study_fft_scheme();

}  // namespace mocarc::detail
