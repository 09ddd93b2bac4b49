// clones.hpp (private): MOCARC_CLONES compiles a hot codec function twice, for the x86-64 baseline and for
// x86-64-v3 (AVX2, BMI1/2, FMA, LZCNT, MOVBE: Intel since 2013, AMD since 2015), and the program takes the copy its
// CPU can run when it loads (GCC's target_clones: an ifunc resolved once). The copies compute the same values:
// the library is built with -ffp-contract=off (libarchive_fmt/CMakeLists.txt), so the v3 copy fuses no
// multiplication into an addition, and both write the same bytes (bench/README.md, eighteenth session: the 27
// archives' payloads hash the same). Left out where target_clones is not available (Debian 12's clang 14 rejects it
// on templates; other architectures have no such levels) or with -DMOCARC_NO_CLONES: then one baseline copy.
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(MOCARC_NO_CLONES)
#define MOCARC_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define MOCARC_CLONES
#endif
