// mocarc_dct_plan.hpp (private): how mocarc-dct makes the FFTW plans of its even-length transforms, shared by
// the library (mocarc_dct_transform.cpp) and the build-time wisdom generator (libarchive_fmt/gen), so that the
// wisdom it embeds is for exactly these problems. Header-only (FFTW and mocarc_dct_format.hpp's inline
// functions): the generator links FFTW alone.
#pragma once

#include <fftw3.h>

#include <cstddef>

#include "codec/mocarc_dct_format.hpp"

namespace mocarc::detail::dct {

// A real-to-complex (forward) or complex-to-real plan of length n, made on fftw_malloc'ed arrays (FFTW's
// alignment rule for executing it on other fftw_malloc'ed arrays). FFTW_ESTIMATE: no timing, the same plan in
// every run. extra_flags: FFTW_WISDOM_ONLY to ask whether wisdom has the plan (a null plan if not).
inline fftw_plan make_dft_plan(std::size_t n, bool forward, unsigned extra_flags = 0) {
  double* a = static_cast<double*>(fftw_malloc(sizeof(double) * (n + 2)));
  fftw_complex* b = static_cast<fftw_complex*>(fftw_malloc(sizeof(fftw_complex) * (n / 2 + 1)));
  fftw_plan p = forward ? fftw_plan_dft_r2c_1d(static_cast<int>(n), a, b, FFTW_ESTIMATE | extra_flags)
                        : fftw_plan_dft_c2r_1d(static_cast<int>(n), b, a, FFTW_ESTIMATE | FFTW_DESTROY_INPUT | extra_flags);
  fftw_free(a);
  fftw_free(b);
  return p;
}

// The lengths whose plans the build embeds as wisdom: every even transform length (spec §7.1: 2^a 3^b 5^c) up
// to 8192, the longest block the encoder writes (encoder_block_frames). Others are planned when first used.
inline constexpr std::size_t kWisdomMaxLength = 8192;
inline bool is_wisdom_length(std::size_t n) { return n % 2 == 0 && n <= kWisdomMaxLength && is_transform_length(n); }

}  // namespace mocarc::detail::dct
