// libFuzzer target: the mocarc-dct segment parser and reconstruction (spec/CODEC-mocarc-dct.md §3-§7) on arbitrary
// bytes, for bitstream versions 3 to 6 (scripts/fuzz.sh). The archive target rarely gets this far: the
// container's Fletcher32 rejects a mutated payload before any segment is parsed.
// Input: byte 0 picks the version (3 + byte % 4) and one of four block lengths; the rest is the segment.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "codec/mocarc_dct_format.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace mocarc::detail::dct;
  if (size < 1) return 0;
  static constexpr std::size_t kLengths[4] = {240, 400, 450, 2048};  // the golden archives' blocks, and a full one
  const std::int64_t version = 3 + data[0] % 4;
  const std::size_t n = kLengths[(data[0] / 4) % 4];
  const std::span<const std::uint8_t> segment(data + 1, size - 1);
  SegmentSymbols s;
  bool all_gap = false;
  if (!read_segment(segment, n, s, all_gap, version) || all_gap) return 0;
  // A reference's coefficients: the segment's own, as a stand-in of the same shape (spec §3.1).
  std::vector<std::int64_t> q;
  const std::vector<std::int64_t> ref = s.coefficients;
  if (!segment_coefficients(s, s.reference == kNoReference ? std::span<const std::int64_t>() : ref, q)) return 0;
  std::vector<double> out(transform_length(n));
  reconstruct(s, q, 0.5, n, out);
  return 0;
}
