// libFuzzer target: the C3D reader on arbitrary bytes (scripts/fuzz.sh).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "mocarc/c3d.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::vector<std::uint8_t> bytes(data, data + size);
  auto r = mocarc::parse_c3d(bytes, "fuzz.c3d");
  (void)r;
  return 0;
}
