# libFuzzer targets (MOCARC_FUZZ=ON, clang): scripts/fuzz.sh builds and runs them for a bounded time.
foreach(target trc csv c3d archive segment)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE mocarc::archive_fmt)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
# The segment target reads the codec's private headers.
target_include_directories(fuzz_segment PRIVATE ${PROJECT_SOURCE_DIR}/libarchive_fmt/src)
