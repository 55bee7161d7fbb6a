#include "posecast/codec/bitstream.h"

#include <bit>
#include <cmath>
#include <cstring>

namespace posecast::codec {

void BitWriter::write(std::uint64_t value, unsigned bits) {
  if (bits < 64) value &= (std::uint64_t{1} << bits) - 1u;
  while (bits > 0) {
    const unsigned used = static_cast<unsigned>(bits_ & 7u);
    if (used == 0) out_.push_back(0);
    const unsigned room = 8u - used;
    const unsigned n = bits < room ? bits : room;
    const auto chunk = static_cast<std::uint8_t>((value & ((1u << n) - 1u)) << used);
    out_.back() = static_cast<std::uint8_t>(out_.back() | chunk);
    value >>= n;
    bits -= n;
    bits_ += n;
  }
}

void BitWriter::write_rice(std::uint64_t value, unsigned k) {
  const std::uint64_t q = k >= 64 ? 0 : value >> k;
  if (q < kRiceEscape) {
    for (std::uint64_t i = 0; i < q; ++i) write(1, 1);
    write(0, 1);
    write(value, k);
    return;
  }
  for (unsigned i = 0; i < kRiceEscape; ++i) write(1, 1);
  const auto n = static_cast<unsigned>(64 - std::countl_zero(value));  // value > 0 here
  write(n, 6);                                                        // n <= 63 (callers keep values < 2^63)
  write(value, n);
}

void BitWriter::write_exp_golomb(std::uint64_t value) {
  const std::uint64_t v = value + 1u;
  const auto n = static_cast<unsigned>(64 - std::countl_zero(v));  // bits of v
  write(0, n - 1);
  // v is written most significant bit first so that the leading 1 ends the zero prefix.
  for (unsigned i = n; i-- > 0;) write((v >> i) & 1u, 1);
}

void BitWriter::write_float(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, 4);
  write(u, 32);
}

std::uint64_t BitReader::read(unsigned bits) {
  if (failed_ || bits > 64 || pos_ + bits > in_.size() * 8) {
    failed_ = true;
    return 0;
  }
  std::uint64_t v = 0;
  unsigned got = 0;
  while (got < bits) {
    const unsigned used = static_cast<unsigned>(pos_ & 7u);
    const unsigned avail = 8u - used;
    const unsigned n = (bits - got) < avail ? (bits - got) : avail;
    const std::uint64_t chunk = (static_cast<unsigned>(in_[pos_ >> 3]) >> used) & ((1u << n) - 1u);
    v |= chunk << got;
    got += n;
    pos_ += n;
  }
  return v;
}

std::uint64_t BitReader::read_rice(unsigned k) {
  unsigned q = 0;
  while (q < kRiceEscape && read(1) == 1) ++q;
  if (failed_) return 0;
  if (q < kRiceEscape) {
    const std::uint64_t low = read(k);
    return (static_cast<std::uint64_t>(q) << k) | low;
  }
  const auto n = static_cast<unsigned>(read(6));
  return read(n);
}

std::uint64_t BitReader::read_exp_golomb() {
  unsigned zeros = 0;
  while (read(1) == 0) {
    if (failed_ || ++zeros > 63) {
      failed_ = true;
      return 0;
    }
  }
  std::uint64_t v = 1;
  for (unsigned i = 0; i < zeros; ++i) v = (v << 1) | read(1);
  return failed_ ? 0 : v - 1u;
}

float BitReader::read_float() {
  const auto u = static_cast<std::uint32_t>(read(32));
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

bool BitReader::at_clean_end() const {
  const std::size_t total = in_.size() * 8;
  if (failed_ || total - pos_ >= 8) return false;
  for (std::size_t p = pos_; p < total; ++p)
    if ((in_[p >> 3] >> (p & 7u)) & 1u) return false;
  return true;
}

// ---------------------------------------------------------------------------------------------
// Range coder
// ---------------------------------------------------------------------------------------------
namespace {
constexpr std::uint32_t kTop = 1u << 24;
}

void RangeEncoder::shift_low() {
  ++shifts_;
  if (static_cast<std::uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
    const auto carry = static_cast<std::uint8_t>(low_ >> 32);
    std::uint8_t temp = cache_;
    do {
      if (first_) {
        first_ = false;  // always 0 (the code value stays below 1): not written
      } else {
        out_.push_back(static_cast<std::uint8_t>(temp + carry));
      }
      temp = 0xFF;
    } while (--cache_size_ != 0);
    cache_ = static_cast<std::uint8_t>(low_ >> 24);
  }
  ++cache_size_;
  low_ = (low_ & 0x00FFFFFFu) << 8;
}

void RangeEncoder::encode_bit(std::uint16_t& prob, unsigned bit) {
  const std::uint32_t bound = (range_ >> kProbBits) * prob;
  if (bit == 0) {
    range_ = bound;
    prob = static_cast<std::uint16_t>(prob + (((1u << kProbBits) - prob) >> kProbShift));
  } else {
    low_ += bound;
    range_ -= bound;
    prob = static_cast<std::uint16_t>(prob - (prob >> kProbShift));
  }
  while (range_ < kTop) {
    range_ <<= 8;
    shift_low();
  }
}

void RangeEncoder::write(std::uint64_t value, unsigned bits) {
  for (unsigned i = bits; i-- > 0;) {
    range_ >>= 1;
    if ((value >> i) & 1u) low_ += range_;
    while (range_ < kTop) {
      range_ <<= 8;
      shift_low();
    }
  }
}

void RangeEncoder::write_rice(std::uint64_t value, unsigned k) {
  const std::uint64_t q = k >= 64 ? 0 : value >> k;
  if (q < kRiceEscape) {
    for (std::uint64_t i = 0; i < q; ++i) write(1, 1);
    write(0, 1);
    write(value, k);
    return;
  }
  for (unsigned i = 0; i < kRiceEscape; ++i) write(1, 1);
  const auto n = static_cast<unsigned>(64 - std::countl_zero(value));
  write(n, 6);
  write(value, n);
}

void RangeEncoder::write_exp_golomb(std::uint64_t value) {
  const std::uint64_t v = value + 1u;
  const auto n = static_cast<unsigned>(64 - std::countl_zero(v));
  write(0, n - 1);
  write(v, n);
}

void RangeEncoder::finish() {
  // The code value may be any number in [low, low + range): take a multiple of 2^24 (one lies in
  // it, as range >= 2^24). Its last three bytes are zero; they are not sent (the decoder reads
  // zeros past the end), which also pins the length: the decoder reads exactly 3 bytes past it.
  const std::uint64_t m = std::uint64_t{1} << 24;
  low_ = (low_ + m - 1) & ~(m - 1);
  for (int i = 0; i < 5; ++i) shift_low();
  for (int i = 0; i < 3; ++i) out_.pop_back();  // at least 4 bytes were written (the 5 shifts)
}

double RangeEncoder::bits() const {
  return 8.0 * static_cast<double>(shifts_) + 32.0 - std::log2(static_cast<double>(range_));
}

RangeDecoder::RangeDecoder(std::span<const std::uint8_t> in) : in_(in) {
  for (int i = 0; i < 4; ++i) code_ = (code_ << 8) | next();
}

std::uint8_t RangeDecoder::next() {
  const std::uint8_t b = pos_ < in_.size() ? in_[pos_] : 0;
  ++pos_;
  return b;
}

void RangeDecoder::normalize() {
  while (range_ < kTop) {
    range_ <<= 8;
    code_ = (code_ << 8) | next();
  }
}

unsigned RangeDecoder::decode_bit(std::uint16_t& prob) {
  const std::uint32_t bound = (range_ >> kProbBits) * prob;
  unsigned bit;
  if (code_ < bound) {
    range_ = bound;
    prob = static_cast<std::uint16_t>(prob + (((1u << kProbBits) - prob) >> kProbShift));
    bit = 0;
  } else {
    code_ -= bound;
    range_ -= bound;
    prob = static_cast<std::uint16_t>(prob - (prob >> kProbShift));
    bit = 1;
  }
  normalize();
  return bit;
}

std::uint64_t RangeDecoder::read(unsigned bits) {
  std::uint64_t v = 0;
  for (unsigned i = 0; i < bits; ++i) {
    range_ >>= 1;
    unsigned bit = 0;
    if (code_ >= range_) {
      code_ -= range_;
      bit = 1;
    }
    v = (v << 1) | bit;
    normalize();
  }
  return failed_ ? 0 : v;
}

std::uint64_t RangeDecoder::read_rice(unsigned k) {
  unsigned q = 0;
  while (q < kRiceEscape && read(1) == 1) ++q;
  if (failed_) return 0;
  if (q < kRiceEscape) {
    const std::uint64_t low = read(k);
    return (static_cast<std::uint64_t>(q) << k) | low;
  }
  const auto n = static_cast<unsigned>(read(6));
  return read(n);
}

std::uint64_t RangeDecoder::read_exp_golomb() {
  unsigned zeros = 0;
  while (read(1) == 0) {
    if (failed_ || ++zeros > 63) {
      failed_ = true;
      return 0;
    }
  }
  const std::uint64_t rest = read(zeros);
  return failed_ ? 0 : ((std::uint64_t{1} << zeros) | rest) - 1u;
}

// The encoder ended on the first multiple of 2^24 at or above low, so code = value - low < 2^24.
bool RangeDecoder::at_clean_end() const { return !failed_ && pos_ == in_.size() + 3 && code_ < kTop; }

}  // namespace posecast::codec
