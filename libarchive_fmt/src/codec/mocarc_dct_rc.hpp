// mocarc_dct_rc.hpp (private): the binary adaptive range coders of mocarc-dct (spec/CODEC-mocarc-dct.md §5).
// Versions 5 and 6 (RangeEncoder, RangeDecoder): a range of 64 bits renormalised 32 bits at a time, so that a
// renormalisation, and its mispredicted branch, comes four times less often than with bytes; the direct
// (equiprobable) bits go to a raw bit stream of their own (RawBitWriter, RawBitReader), off the coder's dependency
// chain. Version 5 puts the raw part after the range-coded part, whose length precedes both; version 6 reads the
// raw part backwards from the segment's end and needs no length: the range-coded part ends on a byte-aligned
// interval, so that the decoder may read the raw bytes beyond it and still find where it ended (spec §5.1).
// Versions 3 and 4 (RangeDecoderV4, decode only): LZMA's coder (11-bit probabilities, 32-bit range, byte
// renormalisation, carries through a cached byte) without its always-zero first byte. All adapt by kAdaptShift.
// Written by hand because no Debian library exposes a bit-level adaptive coder with a specifiable bitstream
// (liblzma's range coder is internal to its LZMA2 format).
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <vector>

namespace mocarc::detail::dct {

inline constexpr unsigned kProbBits = 11;                      // spec §5.2: probabilities are 11-bit
inline constexpr std::uint16_t kProbInit = 1u << (kProbBits - 1);  // P(bit = 0) = 1/2 at the start of a segment
inline constexpr unsigned kAdaptShift = 4;                     // spec §5.2: p += (2048 - p) >> 4 after a 0
inline constexpr std::uint32_t kTop = 1u << 24;                // spec §9 (versions 3 and 4): renormalise below 2^24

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

// spec §5.1: one adaptive bit of a range decoder with registers of type U (v5: 64 bits, v3 and v4: 32), before its
// renormalisation. Selects code and range by the bit (cmov), without a branch.
template <class U>
[[gnu::always_inline]] inline bool decide(U& code, U& range, std::uint16_t& p) {
  const U bound = (range >> kProbBits) * p;
  const bool bit = code >= bound;
  code = bit ? code - bound : code;
  range = bit ? range - bound : bound;
  p = adapt(p, bit);
  return bit;
}

// spec §5.3 (v5): direct bits, most significant first, packed into bytes from their most significant bit; the
// last byte is padded with zero bits.
class RawBitWriter {
 public:
  explicit RawBitWriter(std::vector<std::uint8_t>& bytes) : bytes_(bytes) {}
  [[gnu::always_inline]] void put(std::uint64_t value, unsigned n_bits) {
    if (n_bits > 32) [[unlikely]] {
      put_short(value >> 32, n_bits - 32);
      n_bits = 32;
    }
    put_short(value, n_bits);
  }
  // The bytes, the last one padded.
  const std::vector<std::uint8_t>& finish() {
    for (; n_ >= 8; n_ -= 8) bytes_.push_back(static_cast<std::uint8_t>(acc_ >> (n_ - 8)));
    if (n_ > 0) bytes_.push_back(static_cast<std::uint8_t>(acc_ << (8 - n_)));
    acc_ = 0;
    n_ = 0;
    return bytes_;
  }

 private:
  // The bits go out 32 at a time, not a byte at a time (a branch per byte less; bench/README.md, seventeenth
  // session); n_ < 32 between calls, so n_ + n_bits < 64.
  [[gnu::always_inline]] void put_short(std::uint64_t value, unsigned n_bits) {  // n_bits <= 32
    acc_ = (acc_ << n_bits) | (value & ((std::uint64_t{1} << n_bits) - 1));
    n_ += n_bits;
    if (n_ >= 32) {
      n_ -= 32;
      const auto w = static_cast<std::uint32_t>(acc_ >> n_);
      const std::uint8_t b[4] = {static_cast<std::uint8_t>(w >> 24), static_cast<std::uint8_t>(w >> 16),
                                 static_cast<std::uint8_t>(w >> 8), static_cast<std::uint8_t>(w)};
      bytes_.insert(bytes_.end(), b, b + 4);
      acc_ &= (std::uint64_t{1} << n_) - 1;
    }
  }
  std::vector<std::uint8_t>& bytes_;
  std::uint64_t acc_ = 0;  // the n_ < 32 bits not yet written
  unsigned n_ = 0;
};

// spec §5.3: reads [data, data + size) from the first byte's most significant bit (version 5), or (Backward,
// version 6) from the most significant bit of the last byte, byte by byte towards the first; reading past the end
// is an error (overrun()) and yields zeros.
template <bool Backward>
class BasicRawBitReader {
 public:
  BasicRawBitReader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size), left_(size) {}
  [[gnu::always_inline]] std::uint64_t get(unsigned n_bits) {
    if (n_bits == 0) return 0;
    if (n_bits > 56) [[unlikely]] {
      const std::uint64_t hi = take(n_bits - 32);
      return (hi << 32) | take(32);
    }
    return take(n_bits);
  }
  // The same for 0 <= n_bits <= 56 without a branch on n_bits (version 8's coefficients: a sign bit or none, then
  // 0 to 5 bits below the leading two).
  [[gnu::always_inline]] std::uint64_t get_short(unsigned n_bits) {
    if (have_ < n_bits) refill(n_bits);
    const std::uint64_t v = (buf_ >> 1) >> (63 - n_bits);
    buf_ <<= n_bits;
    have_ -= n_bits;
    return v;
  }
  // The bytes holding the bits read: ceil(bits read / 8).
  std::size_t bytes_used() const { return size_ - left_ - (have_ >> 3); }
  // The bits of the last byte used after the last bit read (the padding) are zero.
  bool padding_is_zero() const {
    const unsigned pad = have_ & 7;
    return pad == 0 || (buf_ >> (64 - pad)) == 0;
  }
  // Every byte read, and the padding zero (version 5: the raw part is the segment's tail).
  bool consumed_exactly() const { return !overrun_ && bytes_used() == size_ && padding_is_zero(); }
  bool overrun() const { return overrun_; }

 private:
  [[gnu::always_inline]] std::uint64_t take(unsigned n_bits) {  // 1 <= n_bits <= 56
    if (have_ < n_bits) refill(n_bits);
    const std::uint64_t v = buf_ >> (64 - n_bits);
    buf_ <<= n_bits;
    have_ -= n_bits;
    return v;
  }
  [[gnu::always_inline]] void refill(unsigned n_bits) {
    if (left_ >= 8) [[likely]] {
      // 8 bytes at once: the whole bytes that fit go in; the bits below them are those of the next byte, which the
      // next refill ORs in again at the same place.
      std::uint64_t w;
      if constexpr (Backward) {
        std::memcpy(&w, data_ + left_ - 8, 8);  // the byte at left_ - 1 first: a little-endian load
        if constexpr (std::endian::native == std::endian::big) w = __builtin_bswap64(w);
      } else {
        std::memcpy(&w, data_ + (size_ - left_), 8);
        if constexpr (std::endian::native == std::endian::little) w = __builtin_bswap64(w);
      }
      buf_ |= w >> have_;
      const unsigned bytes = (64 - have_) >> 3;
      left_ -= bytes;
      have_ += 8 * bytes;
      return;
    }
    while (have_ <= 56 && left_ > 0) {
      --left_;
      buf_ |= std::uint64_t{data_[Backward ? left_ : size_ - 1 - left_]} << (56 - have_);
      have_ += 8;
    }
    if (have_ < n_bits) {
      overrun_ = true;  // damaged: the zeros below stand for the missing bits
      have_ = n_bits;
    }
  }
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t left_;       // bytes not yet loaded
  std::uint64_t buf_ = 0;  // the next have_ bits, from the most significant one; the bits below them are zero or
                           // those of the next byte to load
  unsigned have_ = 0;
  bool overrun_ = false;
};
using RawBitReader = BasicRawBitReader<false>;          // version 5
using BackwardRawBitReader = BasicRawBitReader<true>;   // version 6

inline constexpr std::uint64_t kTop64 = std::uint64_t{1} << 32;  // spec §5.1 (v5): renormalise below 2^32

// spec §5.1. The low register has 64 bits and a carry (its bit 64, held apart); its 32-bit words go out through a
// cached word and a count of pending 0xFFFFFFFF words, as LZMA's bytes do; the first word, always 0, is not written.
// finish() (version 6) ends the stream on the first byte-aligned interval inside the final one, with as few bytes as
// possible. (Version 5 ended on the value of [low, low + range) with the most trailing zero bits, without its
// trailing zero bytes; mocarc writes version 6 only.)
class RangeEncoder {
 public:
  // The two parts are built in buffers of this thread, kept from segment to segment (no allocation per segment).
  RangeEncoder() : raw_(raw_buffer()), bytes_(range_buffer()) {
    raw_buffer().clear();
    bytes_.clear();
  }
  [[gnu::always_inline]] void encode_bit(std::uint16_t& p, unsigned bit) {
    const std::uint64_t bound = (range_ >> kProbBits) * p;
    const std::uint64_t mask = bit ? ~std::uint64_t{0} : 0;
    const std::uint64_t add = bound & mask;
    low_ += add;
    carry_ |= low_ < add;  // bit 64 of low (low < 2^65 between words: see shift())
    range_ = ((range_ - bound) & mask) | (bound & ~mask);
    p = adapt(p, bit != 0);
    if (range_ < kTop64) {  // at most once (see RangeDecoder)
      range_ <<= 32;
      shift();
    }
  }
  // Equiprobable bits, most significant first, into the raw stream (spec §5.3).
  [[gnu::always_inline]] void encode_direct(std::uint64_t value, unsigned n_bits) { raw_.put(value, n_bits); }
  // Ends the stream (spec §5.1, version 6): with m the fewest bytes, 1 <= m <= 8, and z = 64 - 8 m, such that the
  // first multiple V of 2^z at or above low has [V, V + 2^z) inside [low, low + range), the stream ends on V's first
  // m bytes of the window: whatever bytes follow them, the decoder's value stays in the final interval. Since
  // range >= 2^32, m <= 5 (an interval of 2^32 holds an aligned 2^24-block), so V's lowest word is not 0xFFFFFFFF
  // and the three word shifts write everything. Returns the range-coded part; raw() is the raw part, its last byte
  // padded (spec §5.3). Both live until the next RangeEncoder on this thread.
  const std::vector<std::uint8_t>& finish() {
    const U128 low = (U128{carry_} << 64) | low_;
    const U128 end = low + range_;  // one past the interval
    unsigned m = 8;
    for (unsigned k = 1; k < 8; ++k) {
      const U128 block = U128{1} << (64 - 8 * k);
      const U128 v = (low + block - 1) & ~(block - 1);
      if (v + block <= end) {
        m = k;
        low_ = static_cast<std::uint64_t>(v);
        carry_ = static_cast<std::uint64_t>(v >> 64);
        break;
      }
    }
    for (int i = 0; i < 3; ++i) shift();
    bytes_.resize(bytes_.size() - 8 + m);  // the window's last 8 - m bytes are V's zeros
    return bytes_;
  }
  const std::vector<std::uint8_t>& raw() { return raw_.finish(); }

 private:
  __extension__ using U128 = unsigned __int128;  // GCC and clang
  static std::vector<std::uint8_t>& raw_buffer() {
    thread_local std::vector<std::uint8_t> b;
    return b;
  }
  static std::vector<std::uint8_t>& range_buffer() {
    thread_local std::vector<std::uint8_t> b;
    return b;
  }
  [[gnu::always_inline]] void shift() {
    const auto word = static_cast<std::uint32_t>(low_ >> 32);
    const auto carry = static_cast<std::uint32_t>(carry_);
    if (word != 0xFFFFFFFFu || carry != 0) [[likely]] {
      if (pending_ == 0 && !first_) {
        put_word(cache_ + carry);
      } else {
        emit_run(carry);
      }
      cache_ = word;
    } else {
      ++pending_;
    }
    low_ = (low_ & 0xFFFFFFFFu) << 32;
    carry_ = 0;
  }
  [[gnu::noinline]] void emit_run(std::uint32_t carry) {
    if (!first_) put_word(cache_ + carry);
    for (; pending_ > 0; --pending_) put_word(0xFFFFFFFFu + carry);
    first_ = false;
  }
  void put_word(std::uint32_t w) {
    const std::uint8_t b[4] = {static_cast<std::uint8_t>(w >> 24), static_cast<std::uint8_t>(w >> 16),
                               static_cast<std::uint8_t>(w >> 8), static_cast<std::uint8_t>(w)};
    bytes_.insert(bytes_.end(), b, b + 4);
  }
  RawBitWriter raw_;
  std::vector<std::uint8_t>& bytes_;  // the range-coded words
  // low, 65 bits, as its low 64 bits and its bit 64 (a 128-bit register took more instructions per bit, and GCC
  // kept it in memory; bench/README.md, seventeenth session). After a word goes out low < 2^64 and range < 2^64,
  // and low + range never grows, so low < 2^65 until the next word.
  std::uint64_t low_ = 0;
  std::uint64_t carry_ = 0;
  std::uint64_t range_ = ~std::uint64_t{0};
  std::uint32_t cache_ = 0;
  std::uint64_t pending_ = 0;
  bool first_ = true;
};

// spec §5.1: reads the range-coded bytes [data, data + size) as 32-bit big-endian words, zeros past the end, and
// the direct bits from their own stream. Version 5 (RawBitReader): the range-coded part alone, the raw part after
// it. Version 6 (BackwardRawBitReader): the whole body, whose raw part the reader reads from its end; the range
// decoder may read into it, and finished_cleanly() works out where the range-coded part ended.
template <class Raw>
class BasicRangeDecoder {
 public:
  BasicRangeDecoder(const std::uint8_t* data, std::size_t size, Raw raw) : data_(data), size_(size), raw_(raw) {
    code_ = std::uint64_t{next_word()} << 32;
    code_ |= next_word();
  }

  // Branch-free on the bit (the caller branches on it anyway). One renormalisation restores range >= 2^32:
  // probabilities stay in [15, 2033] (see RangeDecoderV4), so a bit leaves range >= (2^32 >> 11) * 15 > 2^24.
  [[gnu::always_inline]] unsigned decode_bit(std::uint16_t& p) {
    const bool bit = decide(code_, range_, p);
    if (range_ < kTop64) {
      range_ <<= 32;
      code_ = (code_ << 32) | next_word();
    }
    return bit ? 1u : 0u;
  }
  // decode_bit for a bit used as data, not branched on: one decision of decode_tree (code and range selected by
  // cmov; GCC compiles decode_bit's selects into a branch on the bit). A correction's sign, relative to the previous
  // one's (spec §4 step 6): decode 236.1 -> 248.2 MB/s at 0.1 mm (bench/README.md, twenty-first session).
  [[gnu::always_inline]] unsigned decode_bit_select(std::uint16_t& p) {
    unsigned node = 0;
    std::uint16_t pv = p;
    tree_decision<false>(&p, node, pv);
    return node - 1;
  }
  [[gnu::always_inline]] std::uint64_t decode_direct(unsigned n_bits) { return raw_.get(n_bits); }
  [[gnu::always_inline]] std::uint64_t decode_direct_short(unsigned n_bits) { return raw_.get_short(n_bits); }
  // spec §6.2 (version 8): the kLevels decisions of a tree symbol whose node i has its model at tm[i] and its
  // children at 2i + 1 and 2i + 2; returns the leaf, 0 .. 2^kLevels - 1. No branch on a decoded bit: the two
  // children's models are loaded before the bit is known, and the bit selects code, range and the next model
  // (cmov). Measured against version 7's branchy binarisation in bench/mocarc_tree_probe.cpp.
  template <unsigned kLevels>
  [[gnu::always_inline]] unsigned decode_tree(std::uint16_t* tm) {
    unsigned node = 0;
    std::uint16_t pv = tm[0];
    for (unsigned level = 0; level + 1 < kLevels; ++level) tree_decision<true>(tm, node, pv);
    tree_decision<false>(tm, node, pv);
    return node - ((1u << kLevels) - 1);
  }
  // spec §4 step 7.
  bool finished_cleanly() const {
    if (raw_.overrun() || code_ >= range_) return false;
    std::uint64_t w = 0;  // the last 8 bytes read, zeros past the end
    for (std::size_t i = pos_ - 8; i < pos_; ++i) w = (w << 8) | (i < size_ ? data_[i] : 0u);
    if constexpr (std::is_same_v<Raw, RawBitReader>) {
      // Version 5: every raw byte read and its padding zero; the range-coded bytes end in a non-zero byte (or are
      // none); and the stream's value is the canonical end. With t the trailing zero bits of w, the value V is an
      // odd multiple of 2^t in [low, low + range), where code = V - low; it is the one with the most trailing zeros
      // iff neither V - 2^t nor V + 2^t is in the range: code < 2^t and range - code <= 2^t.
      if (!raw_.consumed_exactly()) return false;
      if (size_ > 0 && data_[size_ - 1] == 0) return false;
      if (w == 0) return true;
      const std::uint64_t half = std::uint64_t{1} << std::countr_zero(w);
      return code_ < half && range_ - code_ <= half;
    } else {
      // Version 6: the range-coded part is R = pos - 8 + m bytes, m the fewest of 1..8 for which the block of 2^z
      // values (z = 64 - 8 m) that w's first m bytes begin lies inside the final interval: relative to low, it
      // starts at off = code - (w mod 2^z). The encoder took the first such block (off < 2^z), and the raw part
      // fills the rest of the body exactly, its padding zero.
      for (unsigned m = 1; m <= 8; ++m) {
        const unsigned z = 64 - 8 * m;
        const std::uint64_t block = std::uint64_t{1} << z;  // z <= 56
        const std::uint64_t below = w & (block - 1);
        if (below > code_ || range_ < block || code_ - below > range_ - block) continue;
        const std::size_t range_bytes = pos_ - 8 + m;
        return code_ - below < block && range_bytes <= size_ && raw_.bytes_used() == size_ - range_bytes &&
               raw_.padding_is_zero();
      }
      return false;
    }
  }
  bool overrun() const { return raw_.overrun(); }

 private:
  // One decision of decode_tree at node with model pv; kChildren: load the children's models (not at the leaves).
  template <bool kChildren>
  [[gnu::always_inline]] void tree_decision(std::uint16_t* tm, unsigned& node, std::uint16_t& pv) {
    const std::uint64_t bound = (range_ >> kProbBits) * pv;
    std::uint64_t r = range_ - bound, c = code_;
    const std::uint64_t nc = code_ - bound;
    std::uint16_t next = 0, next1 = 0;
    if constexpr (kChildren) {
      next = tm[2 * node + 1];
      next1 = tm[2 * node + 2];
    }
    unsigned bit = 0;
#if defined(__x86_64__) && defined(__GNUC__)
    // GCC compiles the portable selects below into a branch on the bit (measured in the probe: 0.86x); cmov by hand.
    asm("cmp %[b], %[c]\n\t"
        "cmovb %[b], %[r]\n\t"
        "cmovae %[nc], %[c]\n\t"
        "cmovae %[n1], %w[n]\n\t"
        "setae %b[bit]"
        : [r] "+r"(r), [c] "+r"(c), [n] "+r"(next), [bit] "+q"(bit)
        : [b] "r"(bound), [nc] "r"(nc), [n1] "r"(next1)
        : "cc");
#else
    bit = code_ >= bound ? 1u : 0u;
    r = bit ? r : bound;
    c = bit ? nc : c;
    next = bit ? next1 : next;
#endif
    code_ = c;
    range_ = r;
    tm[node] = adapt(pv, bit != 0);
    node = 2 * node + 1 + bit;
    pv = next;
    if (range_ < kTop64) {
      range_ <<= 32;
      code_ = (code_ << 32) | next_word();
    }
  }
  [[gnu::always_inline]] std::uint32_t next_word() {
    if (pos_ + 4 <= size_) [[likely]] {
      const std::uint8_t* d = data_ + pos_;
      pos_ += 4;
      return (std::uint32_t{d[0]} << 24) | (std::uint32_t{d[1]} << 16) | (std::uint32_t{d[2]} << 8) | d[3];
    }
    return tail_word();
  }
  std::uint32_t tail_word() {
    std::uint32_t w = 0;
    for (int i = 0; i < 4; ++i, ++pos_) w = (w << 8) | (pos_ < size_ ? data_[pos_] : 0u);
    return w;
  }
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  std::uint64_t code_ = 0;
  std::uint64_t range_ = ~std::uint64_t{0};
  Raw raw_;
};
using RangeDecoderV5 = BasicRangeDecoder<RawBitReader>;
using RangeDecoder = BasicRangeDecoder<BackwardRawBitReader>;  // version 6

// Versions 3 and 4 (spec §9): reads from [data, data + size); bytes past the end are an error (overrun()), never a
// memory read. Direct bits are range-coded.
class RangeDecoderV4 {
 public:
  RangeDecoderV4(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {
    for (int i = 0; i < 4; ++i) code_ = (code_ << 8) | next_byte();
  }

  // Branch-free on the bit (the caller branches on it anyway): the mispredicted branch is the caller's only.
  [[gnu::always_inline]] unsigned decode_bit(std::uint16_t& p) {
    const bool bit = decide(code_, range_, p);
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
  // spec §9 (v4 §5.1): a well-formed segment is consumed exactly and leaves code == 0.
  bool finished_cleanly() const { return !overrun_ && pos_ == size_ && code_ == 0; }
  bool overrun() const { return overrun_; }

 private:
  // One byte restores range >= 2^24 (the spec renormalises while range < 2^24; here that is at most once):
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
