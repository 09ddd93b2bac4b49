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
target_compile_options(archive_fmt PRIVATE $<$<CONFIG:Release>:-falign-loops=32 -falign-functions=64> -g)
