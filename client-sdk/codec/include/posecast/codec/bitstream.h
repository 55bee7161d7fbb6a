// Bit writer and reader. Bits are packed LSB-first: the first bit written is bit 0 of byte 0
// (docs/stream-format.md §Bit order). A multi-bit field is written least significant bit first.
// The reader never reads past its span: a read beyond the end sets failed() and returns 0.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace posecast::codec {

class BitWriter {
 public:
  explicit BitWriter(std::vector<std::uint8_t>& out) : out_(out) {}
  void write(std::uint64_t value, unsigned bits);  // bits <= 64; value's higher bits are ignored
  void write_bit(bool b) { write(b ? 1u : 0u, 1); }
  void write_rice(std::uint64_t value, unsigned k);  // Rice code with an escape (stream-format.md §Codes)
  void write_exp_golomb(std::uint64_t value);         // order-0 Exp-Golomb
  void write_float(float f);                           // IEEE-754 binary32, 32 bits
  // Bits written so far; the output always holds ceil(bits / 8) bytes, the unused high bits of
  // the last byte zero.
  std::size_t bit_count() const { return bits_; }

 private:
  std::vector<std::uint8_t>& out_;
  std::size_t bits_ = 0;
};

class BitReader {
 public:
  explicit BitReader(std::span<const std::uint8_t> in) : in_(in) {}
  std::uint64_t read(unsigned bits);
  bool read_bit() { return read(1) != 0; }
  std::uint64_t read_rice(unsigned k);
  std::uint64_t read_exp_golomb();
  float read_float();
  bool failed() const { return failed_; }
  std::size_t bit_position() const { return pos_; }
  std::size_t bit_size() const { return in_.size() * 8; }
  // True when the unread bits are fewer than 8 and all zero (a well-formed end of a packet).
  bool at_clean_end() const;

 private:
  std::span<const std::uint8_t> in_;
  std::size_t pos_ = 0;
  bool failed_ = false;
};

// Binary adaptive range coder (LZMA's), used by MODEL / LOCAL packets (stream-format.md §2.2).
// Adaptive bits carry an 11-bit probability of a zero that moves by 1/32 of the distance after
// each bit; direct bits have probability 1/2. finish() ends on a code value whose last three
// bytes are zero and drops them: the decoder reads zeros past the end, exactly three.
inline constexpr unsigned kProbBits = 11;
inline constexpr std::uint16_t kProbInit = 1u << (kProbBits - 1);
inline constexpr unsigned kProbShift = 5;

class RangeEncoder {
 public:
  explicit RangeEncoder(std::vector<std::uint8_t>& out) : out_(out) {}
  void encode_bit(std::uint16_t& prob, unsigned bit);
  void write(std::uint64_t value, unsigned bits);  // direct bits, most significant first
  void write_rice(std::uint64_t value, unsigned k);  // Rice with escape, as BitWriter, in direct bits
  void write_exp_golomb(std::uint64_t value);
  void finish();
  // Information written so far in bits (for statistics; finish() adds at most a byte or two).
  double bits() const;

 private:
  void shift_low();
  std::vector<std::uint8_t>& out_;
  std::uint64_t low_ = 0;
  std::uint32_t range_ = 0xFFFFFFFFu;
  std::uint8_t cache_ = 0;
  std::uint64_t cache_size_ = 1;
  bool first_ = true;  // the first byte the coder produces is always 0 and is not written
  std::uint64_t shifts_ = 0;
};

class RangeDecoder {
 public:
  explicit RangeDecoder(std::span<const std::uint8_t> in);
  unsigned decode_bit(std::uint16_t& prob);
  std::uint64_t read(unsigned bits);
  std::uint64_t read_rice(unsigned k);
  std::uint64_t read_exp_golomb();
  bool failed() const { return failed_; }
  void fail() { failed_ = true; }
  // A well-formed packet: the decoder has read exactly 3 bytes past its end (the ones the
  // encoder drops), so a cut or extended packet is rejected.
  bool at_clean_end() const;

 private:
  std::uint8_t next();
  void normalize();
  std::span<const std::uint8_t> in_;
  std::size_t pos_ = 0;
  std::uint32_t range_ = 0xFFFFFFFFu;
  std::uint32_t code_ = 0;
  bool failed_ = false;
};

// Zigzag map of signed to unsigned: 0, -1, 1, -2, 2 ... -> 0, 1, 2, 3, 4 ...
inline std::uint64_t zigzag(std::int64_t v) {
  return (static_cast<std::uint64_t>(v) << 1) ^ static_cast<std::uint64_t>(v >> 63);
}
inline std::int64_t unzigzag(std::uint64_t u) {
  return static_cast<std::int64_t>(u >> 1) ^ -static_cast<std::int64_t>(u & 1u);
}

// Rice escape: a unary prefix of kRiceEscape ones is followed by a 6-bit length n and the value
// in n bits (no k-bit suffix).
inline constexpr unsigned kRiceEscape = 20;

}  // namespace posecast::codec
