# mocarc_bench: codec size/speed comparison on ../shared/data (bench/README.md). Not a test: ctest never runs it.
find_package(zfp CONFIG REQUIRED)  # Debian libzfp-dev: /usr/lib/x86_64-linux-gnu/cmake/zfp
add_executable(mocarc_bench mocarc_bench.cpp)
target_link_libraries(mocarc_bench PRIVATE mocarc::archive_fmt zfp::zfp mocarc_deps mocarc_warnings)
target_compile_definitions(mocarc_bench PRIVATE MOCARC_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
# mocarc_train_init: the initial probabilities of mocarc-dct's models from the encoder's decisions (bench/train_init.sh).
add_executable(mocarc_train_init mocarc_train_init.cpp)
target_include_directories(mocarc_train_init PRIVATE ${PROJECT_SOURCE_DIR}/libarchive_fmt/src)
target_link_libraries(mocarc_train_init PRIVATE mocarc::archive_fmt mocarc_deps mocarc_warnings)
# mocarc_msym_probe: an experiment: bitstream v4's symbols through a multi-symbol adaptive range coder (bench/README.md).
add_executable(mocarc_msym_probe mocarc_msym_probe.cpp)
target_include_directories(mocarc_msym_probe PRIVATE ${PROJECT_SOURCE_DIR}/libarchive_fmt/src)
target_link_libraries(mocarc_msym_probe PRIVATE mocarc::archive_fmt mocarc_deps mocarc_warnings)
# mocarc_context_probe: an experiment: v4's coefficient decisions with other contexts or another rest prefix (bench/README.md).
add_executable(mocarc_context_probe mocarc_context_probe.cpp)
target_include_directories(mocarc_context_probe PRIVATE ${PROJECT_SOURCE_DIR}/libarchive_fmt/src)
target_link_libraries(mocarc_context_probe PRIVATE mocarc::archive_fmt mocarc_deps mocarc_warnings)
# mocarc_tree_probe: an experiment: the coefficients as 5-bit symbols of a binary tree, decoded without branches (bench/README.md).
add_executable(mocarc_tree_probe mocarc_tree_probe.cpp)
target_include_directories(mocarc_tree_probe PRIVATE ${PROJECT_SOURCE_DIR}/libarchive_fmt/src)
target_link_libraries(mocarc_tree_probe PRIVATE mocarc::archive_fmt mocarc_deps mocarc_warnings)
