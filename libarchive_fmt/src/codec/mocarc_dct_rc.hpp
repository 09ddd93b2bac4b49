// mocarc_dct_rc.hpp (private): the binary adaptive range coder of mocarc-dct (spec/CODEC-mocarc-dct.md §5).
// It is the LZMA range coder (11-bit probabilities, 32-bit range, carry propagation through a cached byte)
// with two documented changes: the leading zero byte LZMA always emits is not written (§5.1), and the
// adaptation shift is kAdaptShift. Written by hand because no Debian library exposes a bit-level adaptive
// coder with a specifiable bitstream (liblzma's range coder is internal to its LZMA2 format).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace mocarc::detail::dct {

inline constexpr unsigned kProbBits = 11;                      // spec §5.2: probabilities are 11-bit
inline constexpr std::uint16_t kProbInit = 1u << (kProbBits - 1);  // P(bit = 0) = 1/2 at the start of a segment
inline constexpr unsigned kAdaptShift = 4;                     // spec §5.2: p += (2048 - p) >> 4 after a 0
inline constexpr std::uint32_t kTop = 1u << 24;                // spec §5.1: renormalise below 2^24

// spec §5.2's adaptation, p += (2048 - p) >> 4 after a 0 and p -= p >> 4 after a 1, as one step towards a target:
// p + ((t - p) >> 4) (arithmetic shift, i.e. floor) with t = 2048 after a 0 and t = 15 after a 1, since
// floor((15 - p) / 16) = -floor(p / 16) for every integer p. No branch on the bit, and fewer instructions than the
// two masked terms it replaces (with the decoder's selects below: its decode 92.7 -> 78.9 M, bench/README.md).
[[gnu::always_inline]] constexpr std::uint16_t adapt(std::uint16_t p, bool bit) {
  const std::int32_t target = bit ? (1 << kAdaptShift) - 1 : 1 << kProbBits;
  return static_cast<std::uint16_t>(p + ((target - static_cast<std::int32_t>(p)) >> kAdaptShift));
}
constexpr bool adapt_is_the_spec_rule() {
  for (unsigned p = 0; p <= (1u << kProbBits); ++p) {
    const auto q = static_cast<std::uint16_t>(p);
    if (adapt(q, false) != p + (((1u << kProbBits) - p) >> kAdaptShift)) return false;
    if (adapt(q, true) != p - (p >> kAdaptShift)) return false;
  }
  return true;
}
static_assert(adapt_is_the_spec_rule(), "adapt() must be spec §5.2's update for every probability");

// The encoder's low register and its bytes (spec §5.1): LZMA's carry propagation through a cached byte and a
// count of pending 0xFF bytes; the first byte, always 0, is not written. RangeEncoder's, and the multi-symbol
// coder's of bench/mocarc_msym_probe.cpp.
class CarryLow {
 public:
  explicit CarryLow(std::vector<std::uint8_t>& out) : out_(out) {}
  [[gnu::always_inline]] void add(std::uint64_t v) { low_ += v; }
  // Moves low's top byte out (after range <<= 8). Inlined, so that a coder's state can stay in registers (an
  // out-of-line call takes its address); the rare carry runs are not.
  [[gnu::always_inline]] void shift() {
    if (static_cast<std::uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
      const std::uint8_t carry = static_cast<std::uint8_t>(low_ >> 32);
      if (pending_ff_ == 0 && !first_) {
        out_.push_back(static_cast<std::uint8_t>(cache_ + carry));
      } else {
        emit_run(out_, first_, static_cast<std::uint8_t>(cache_ + carry), static_cast<std::uint8_t>(0xFF + carry), pending_ff_);
        first_ = false;
        pending_ff_ = 0;
      }
      cache_ = static_cast<std::uint8_t>(low_ >> 24);
    } else {
      ++pending_ff_;
    }
    low_ = (low_ & 0x00FFFFFFu) << 8;
  }
  // Writes the final 4 bytes of low (spec §5.1): afterwards the decoder's code register is exactly 0.
  void finish() {
    for (int i = 0; i < 5; ++i) shift();
  }

 private:
  // The cached byte (none before the first: spec §5.1, LZMA's first byte is 0 and dropped), then the pending
  // 0xFFs. Static and by value: the coder's own state never has its address taken.
  [[gnu::noinline]] static void emit_run(std::vector<std::uint8_t>& out, bool first, std::uint8_t byte, std::uint8_t ff,
                                         std::uint64_t pending) {
    if (!first) out.push_back(byte);
    for (; pending > 0; --pending) out.push_back(ff);
  }
  std::vector<std::uint8_t>& out_;
  std::uint64_t low_ = 0;
  std::uint8_t cache_ = 0;
  std::uint64_t pending_ff_ = 0;
  bool first_ = true;
};

class RangeEncoder {
 public:
  explicit RangeEncoder(std::vector<std::uint8_t>& out) : low_(out) {}

  [[gnu::always_inline]] void encode_bit(std::uint16_t& p, unsigned bit) {
    const std::uint32_t bound = (range_ >> kProbBits) * p;
    const std::uint32_t mask = bit ? ~0u : 0u;
    low_.add(bound & mask);
    range_ = ((range_ - bound) & mask) | (bound & ~mask);
    p = adapt(p, bit != 0);
    if (range_ < kTop) {  // at most once (see RangeDecoder::normalize)
      range_ <<= 8;
      low_.shift();
    }
  }
  // Equiprobable bits, most significant first (spec §5.1).
  void encode_direct(std::uint64_t value, unsigned n_bits) {
    while (n_bits > 0) {
      --n_bits;
      range_ >>= 1;
      // Without a branch on the bit: signs and low magnitude bits are coin flips, a branch on them mispredicts
      // half the time.
      low_.add(range_ & (0u - static_cast<std::uint32_t>((value >> n_bits) & 1u)));
      while (range_ < kTop) {
        range_ <<= 8;
        low_.shift();
      }
    }
  }
  void finish() { low_.finish(); }

 private:
  CarryLow low_;
  std::uint32_t range_ = 0xFFFFFFFFu;
};

// Reads from [data, data + size); bytes past the end are an error (overrun()), never a memory read.
class RangeDecoder {
 public:
  RangeDecoder(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {
    for (int i = 0; i < 4; ++i) code_ = (code_ << 8) | next_byte();
  }

  // Branch-free on the bit (the caller branches on it anyway): the mispredicted branch is the caller's only.
  [[gnu::always_inline]] unsigned decode_bit(std::uint16_t& p) {
    const std::uint32_t bound = (range_ >> kProbBits) * p;
    const bool bit = code_ >= bound;
    code_ = bit ? code_ - bound : code_;
    range_ = bit ? range_ - bound : bound;
    p = adapt(p, bit);
    normalize();
    return bit ? 1u : 0u;
  }
  [[gnu::always_inline]] std::uint64_t decode_direct(unsigned n_bits) {
    std::uint64_t v = 0;
    while (n_bits > 0) {
      --n_bits;
      range_ >>= 1;
      const std::uint32_t bit = code_ >= range_ ? 1u : 0u;
      code_ -= range_ & (0u - bit);
      v = (v << 1) | bit;
      normalize();
    }
    return v;
  }
  // spec §5.1: a well-formed segment is consumed exactly and leaves code == 0.
  bool finished_cleanly() const { return !overrun_ && pos_ == size_ && code_ == 0; }
  bool overrun() const { return overrun_; }

 private:
  // One byte restores range >= 2^24 (spec §5.1 renormalises while range < 2^24; here that is at most once):
  // probabilities stay in [15, 2033] (Appendix A's values are in [31, 2017]; p -= p >> 4 stops at 15 and
  // p += (2048 - p) >> 4 at 2033), so a bit leaves range >= (2^24 >> 11) * 15 > 2^16, and a direct bit >= 2^23.
  [[gnu::always_inline]] void normalize() {
    if (range_ < kTop) {
      range_ <<= 8;
      code_ = (code_ << 8) | next_byte();
    }
  }
  [[gnu::always_inline]] std::uint32_t next_byte() {
    if (pos_ < size_) return data_[pos_++];
    overrun_ = true;  // damaged (truncated) segment: feed zeros, the caller reports the error
    return 0;
  }
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  std::uint32_t code_ = 0;
  std::uint32_t range_ = 0xFFFFFFFFu;
  bool overrun_ = false;
};

}  // namespace mocarc::detail::dct
