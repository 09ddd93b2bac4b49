find_package(GTest REQUIRED)
include(GoogleTest)

# One test binary; each module has its own *_test.cpp in tests/unit/.
file(GLOB MOCARC_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(mocarc_tests ${MOCARC_TEST_SOURCES})
target_include_directories(mocarc_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/libarchive_fmt/src)
target_include_directories(mocarc_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(mocarc_tests PRIVATE mocarc::archive_fmt GTest::gtest_main mocarc_deps mocarc_warnings)
# GCC 12 reports -Wmaybe-uninitialized inside libstdc++'s <regex> (std::function's copy in its NFA) when these two
# tests are built with the sanitizers: a false positive in the library's header, 28 lines of noise in every CI log.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(unit/report_test.cpp unit/cli_views_test.cpp PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
endif()
target_compile_definitions(mocarc_tests PRIVATE
  MOCARC_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
  MOCARC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  MOCARC_TOOL="$<TARGET_FILE:mocarc>")
add_dependencies(mocarc_tests mocarc)
gtest_discover_tests(mocarc_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
