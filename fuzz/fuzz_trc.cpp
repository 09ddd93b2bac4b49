// libFuzzer target: the TRC reader on arbitrary text (scripts/fuzz.sh).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "mocarc/trc.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto r = mocarc::parse_trc(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.trc");
  (void)r;
  return 0;
}
