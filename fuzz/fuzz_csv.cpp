// libFuzzer target: the CSV reader on arbitrary text (scripts/fuzz.sh).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "mocarc/csv.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto r = mocarc::parse_csv(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.csv");
  (void)r;
  return 0;
}
