# libarchive_fmt: the mocarc library. Sources are grouped by stage (see ARCHITECTURE.md);
# each stage folder is globbed so that a new file in a stage needs no edit here.
file(GLOB_RECURSE MOCARC_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(archive_fmt STATIC ${MOCARC_LIB_SOURCES})
add_library(mocarc::archive_fmt ALIAS archive_fmt)
target_include_directories(archive_fmt
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(archive_fmt
  PRIVATE mocarc_warnings mocarc_deps)
target_compile_definitions(archive_fmt PRIVATE MOCARC_VERSION="${PROJECT_VERSION}" ${HDF5_DEFINITIONS})
target_compile_options(archive_fmt PRIVATE $<$<CONFIG:Release>:-falign-loops=32 -falign-functions=64> -g -ffp-contract=off)

# FFTW wisdom for mocarc-dct's even transform lengths, made at build time by the FFTW the library links and
# embedded in it (libarchive_fmt/gen/make_fftw_wisdom.cpp): planning cost 1-7 ms per length and direction.
add_executable(mocarc_make_fftw_wisdom gen/make_fftw_wisdom.cpp)
target_include_directories(mocarc_make_fftw_wisdom PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mocarc_make_fftw_wisdom PRIVATE mocarc_warnings mocarc_deps)
set(MOCARC_WISDOM_INC ${CMAKE_CURRENT_BINARY_DIR}/generated/mocarc_fftw_wisdom.inc)
add_custom_command(
  OUTPUT ${MOCARC_WISDOM_INC}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_CURRENT_BINARY_DIR}/generated
  COMMAND mocarc_make_fftw_wisdom ${MOCARC_WISDOM_INC}
  DEPENDS mocarc_make_fftw_wisdom
  COMMENT "FFTW wisdom for mocarc-dct's transform lengths"
  VERBATIM)
target_sources(archive_fmt PRIVATE ${MOCARC_WISDOM_INC})
target_include_directories(archive_fmt PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
