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

class RangeEncoder {
 public:
  explicit RangeEncoder(std::vector<std::uint8_t>& out) : out_(out) {}

  [[gnu::always_inline]] void encode_bit(std::uint16_t& p, unsigned bit) {
    const std::uint32_t bound = (range_ >> kProbBits) * p;
    if (bit == 0) {
      range_ = bound;
      p = static_cast<std::uint16_t>(p + (((1u << kProbBits) - p) >> kAdaptShift));
    } else {
      low_ += bound;
      range_ -= bound;
      p = static_cast<std::uint16_t>(p - (p >> kAdaptShift));
    }
    while (range_ < kTop) {
      range_ <<= 8;
      shift_low();
    }
  }
  // Equiprobable bits, most significant first (spec §5.1).
  void encode_direct(std::uint64_t value, unsigned n_bits) {
    while (n_bits > 0) {
      --n_bits;
      range_ >>= 1;
      if ((value >> n_bits) & 1u) low_ += range_;
      while (range_ < kTop) {
        range_ <<= 8;
        shift_low();
      }
    }
  }
  // Writes the final 4 bytes of low (spec §5.1): afterwards the decoder's code register is exactly 0.
  void finish() {
    for (int i = 0; i < 5; ++i) shift_low();
  }

 private:
  void shift_low() {
    if (static_cast<std::uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
      const std::uint8_t carry = static_cast<std::uint8_t>(low_ >> 32);
      if (!first_) out_.push_back(static_cast<std::uint8_t>(cache_ + carry));  // spec §5.1: LZMA's first byte is 0, dropped
      first_ = false;
      for (; pending_ff_ > 0; --pending_ff_) out_.push_back(static_cast<std::uint8_t>(0xFF + carry));
      cache_ = static_cast<std::uint8_t>(low_ >> 24);
    } else {
      ++pending_ff_;
    }
    low_ = (low_ & 0x00FFFFFFu) << 8;
  }

  std::vector<std::uint8_t>& out_;
  std::uint64_t low_ = 0;
  std::uint32_t range_ = 0xFFFFFFFFu;
  std::uint8_t cache_ = 0;
  std::uint64_t pending_ff_ = 0;
  bool first_ = true;
};

// Reads from [data, data + size); bytes past the end are an error (overrun()), never a memory read.
class RangeDecoder {
 public:
  RangeDecoder(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {
    for (int i = 0; i < 4; ++i) code_ = (code_ << 8) | next_byte();
  }

  [[gnu::always_inline]] unsigned decode_bit(std::uint16_t& p) {
    const std::uint32_t bound = (range_ >> kProbBits) * p;
    unsigned bit;
    if (code_ < bound) {
      range_ = bound;
      p = static_cast<std::uint16_t>(p + (((1u << kProbBits) - p) >> kAdaptShift));
      bit = 0;
    } else {
      code_ -= bound;
      range_ -= bound;
      p = static_cast<std::uint16_t>(p - (p >> kAdaptShift));
      bit = 1;
    }
    while (range_ < kTop) {
      range_ <<= 8;
      code_ = (code_ << 8) | next_byte();
    }
    return bit;
  }
  [[gnu::always_inline]] std::uint64_t decode_direct(unsigned n_bits) {
    std::uint64_t v = 0;
    while (n_bits > 0) {
      --n_bits;
      range_ >>= 1;
      unsigned bit = 0;
      if (code_ >= range_) {
        code_ -= range_;
        bit = 1;
      }
      v = (v << 1) | bit;
      while (range_ < kTop) {
        range_ <<= 8;
        code_ = (code_ << 8) | next_byte();
      }
    }
    return v;
  }
  // spec §5.1: a well-formed segment is consumed exactly and leaves code == 0.
  bool finished_cleanly() const { return !overrun_ && pos_ == size_ && code_ == 0; }
  bool overrun() const { return overrun_; }

 private:
  std::uint32_t next_byte() {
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
