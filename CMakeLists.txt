cmake_minimum_required(VERSION 3.20)
project(mocarc VERSION 0.1.0 DESCRIPTION "Archive format and tools for optical motion capture" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MOCARC_BUILD_TESTS "Build the mocarc test suite" ON)
option(MOCARC_BUILD_BENCH "Build the mocarc benchmark" ON)
option(MOCARC_WERROR "Treat compiler warnings as errors" OFF)
option(MOCARC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MOCARC_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(MOCARC_STATIC_DEPS "Link HDF5, FFTW, zstd, libcrypto and cairo from their static archives (process start-up ~30 -> ~8 ms)" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

add_library(mocarc_warnings INTERFACE)
target_compile_options(mocarc_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
if(MOCARC_WERROR)
  target_compile_options(mocarc_warnings INTERFACE -Werror)
endif()
if(MOCARC_FUZZ)
  # Every object gets fuzzer coverage instrumentation; the targets add the libFuzzer main (fuzz/).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
elseif(MOCARC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
find_package(zstd CONFIG REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_package(nlohmann_json CONFIG REQUIRED)

# mocarc_deps: the libraries libarchive_fmt's stages call (ARCHITECTURE.md). Static by default: the shared
# Debian libhdf5 alone loads curl, gnutls, krb5 and ldap (ros3 driver) and costs ~20 ms per process start,
# which a batch of small packs/unpacks pays every time; the static archive pulls in only what mocarc calls.
add_library(mocarc_deps INTERFACE)
if(MOCARC_STATIC_DEPS AND NOT MOCARC_SANITIZE AND NOT MOCARC_FUZZ)  # checked builds keep the shared libraries
  get_filename_component(_hdf5_dir "${HDF5_C_LIBRARY_hdf5}" DIRECTORY)
  find_library(MOCARC_HDF5_STATIC NAMES libhdf5.a libhdf5_serial.a HINTS "${_hdf5_dir}" NO_DEFAULT_PATH)
  find_library(MOCARC_FFTW3_STATIC NAMES libfftw3.a HINTS ${FFTW3_LIBRARY_DIRS})
  find_library(MOCARC_CRYPTO_STATIC NAMES libcrypto.a)
  find_library(MOCARC_SZ_STATIC NAMES libsz.a)
  find_library(MOCARC_AEC_STATIC NAMES libaec.a)
  find_library(MOCARC_Z_STATIC NAMES libz.a)
    find_library(MOCARC_CAIRO_STATIC NAMES libcairo.a HINTS ${CAIRO_LIBRARY_DIRS})
  foreach(_v MOCARC_HDF5_STATIC MOCARC_FFTW3_STATIC MOCARC_CRYPTO_STATIC MOCARC_SZ_STATIC MOCARC_AEC_STATIC MOCARC_Z_STATIC MOCARC_CAIRO_STATIC)
    if(NOT ${_v})
      message(FATAL_ERROR "MOCARC_STATIC_DEPS: ${_v} not found (install the -dev packages of scripts/install-deps.sh, or configure with -DMOCARC_STATIC_DEPS=OFF)")
    endif()
  endforeach()
  # cairo's own static dependencies (pixman, fontconfig, freetype, png, xcb, X11 ...) as pkg-config lists
  # them, each taken from its .a where one exists.
  set(_cairo_static_libs)
  foreach(_l ${CAIRO_STATIC_LIBRARIES})
    if(_l MATCHES "^(cairo|m|pthread|dl|rt|c)$")  # cairo itself above; glibc's stay shared
      if(NOT _l STREQUAL "cairo")
        list(APPEND _cairo_static_libs "${_l}")
      endif()
      continue()
    endif()
    find_library(_lib_${_l} NAMES lib${_l}.a)
    if(_lib_${_l})
      list(APPEND _cairo_static_libs "${_lib_${_l}}")
    else()
      list(APPEND _cairo_static_libs "${_l}")
    endif()
  endforeach()
  target_include_directories(mocarc_deps SYSTEM INTERFACE ${HDF5_INCLUDE_DIRS} ${FFTW3_INCLUDE_DIRS} ${CAIRO_INCLUDE_DIRS})
  target_link_libraries(mocarc_deps INTERFACE
    "${MOCARC_HDF5_STATIC}" "${MOCARC_SZ_STATIC}" "${MOCARC_AEC_STATIC}"
    "${MOCARC_FFTW3_STATIC}" zstd::libzstd_static "${MOCARC_CRYPTO_STATIC}"
    "${MOCARC_CAIRO_STATIC}" ${_cairo_static_libs} "${MOCARC_Z_STATIC}" Threads::Threads ${CMAKE_DL_LIBS} m)
  # A position-dependent executable with its own copy of libstdc++ has almost nothing left for the dynamic
  # loader to relocate: `mocarc --version` 33 -> 7 ms of CPU (perf stat), which every file of a batch pays.
  set(CMAKE_POSITION_INDEPENDENT_CODE OFF)
  add_link_options(-no-pie -static-libstdc++ -static-libgcc)
else()
  target_include_directories(mocarc_deps SYSTEM INTERFACE ${HDF5_INCLUDE_DIRS})
  target_link_libraries(mocarc_deps INTERFACE PkgConfig::FFTW3 PkgConfig::CAIRO zstd::libzstd_shared ${HDF5_C_LIBRARIES} OpenSSL::Crypto)
endif()

add_subdirectory(libarchive_fmt)
add_subdirectory(tools)
if(MOCARC_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(MOCARC_FUZZ)
  add_subdirectory(fuzz)
endif()
if(MOCARC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
