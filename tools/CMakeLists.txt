file(GLOB MOCARC_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mocarc/*.cpp)
add_executable(mocarc ${MOCARC_TOOL_SOURCES})
target_link_libraries(mocarc PRIVATE mocarc::archive_fmt CLI11::CLI11 nlohmann_json::nlohmann_json mocarc_warnings)
target_compile_definitions(mocarc PRIVATE MOCARC_VERSION="${PROJECT_VERSION}")
