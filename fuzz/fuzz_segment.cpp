// libFuzzer target: the mocarc-dct segment parser and reconstruction (spec/CODEC-mocarc-dct.md §3-§7) on arbitrary
// bytes, for bitstream versions 3 to 12 (scripts/fuzz.sh). The archive target rarely gets this far: the
// container's Fletcher32 rejects a mutated payload before any segment is parsed.
// Input: byte 0 picks the version (3 + byte % 10) and one of four block lengths; the rest is the segment. A version
// 7 to 12 segment with a reference starts its correction models from its version's table (a stand-in of its
// reference's, spec §5.2). A copy (version 10, spec §3.4) has nothing more to decode; a time-domain segment
// (versions 11 and 12, §3.5) is reconstructed from its values.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "codec/mocarc_dct_format.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace mocarc::detail::dct;
  if (size < 1) return 0;
  static constexpr std::size_t kLengths[4] = {240, 400, 450, 2048};  // the golden archives' blocks, and a full one
  const std::int64_t version = 3 + data[0] % 10;
  const std::size_t n = kLengths[(data[0] / 10) % 4];
  const std::span<const std::uint8_t> segment(data + 1, size - 1);
  const auto table_of = []<class M>(M m) {
    m.reset();
    CorrectionModels c;
    c.save(m);
    return c;
  };
  static const CorrectionModels table_v7 = table_of(Models{}), table_v8 = table_of(ModelsV8{});
  const CorrectionModels& table = version >= 8 ? table_v8 : table_v7;
  SegmentSymbols s;
  bool all_gap = false;
  CorrectionModels final_models;
  if (!read_segment(segment, n, s, all_gap, version, &table, &final_models) || all_gap) return 0;
  if (s.copy_of != kNoReference) return 0;
  std::vector<double> out(transform_length(n));
  if (s.time_domain) {
    reconstruct(s, {}, 0.5, n, out);
    return 0;
  }
  // The references' coefficients: the segment's own, as stand-ins of the same shape (spec §3.1).
  std::vector<std::int64_t> q;
  const std::vector<std::int64_t> ref = s.coefficients;
  if (!segment_coefficients(s, s.reference == kNoReference ? std::span<const std::int64_t>() : ref,
                            s.reference2 == kNoReference ? std::span<const std::int64_t>() : ref, q))
    return 0;
  reconstruct(s, q, 0.5, n, out);
  return 0;
}
