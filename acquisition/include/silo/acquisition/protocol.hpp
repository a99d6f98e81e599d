#pragma once
// The wire protocol between a load-cell ADC board and the host (docs/acquisition-protocol.md).
//
// Binary frame, all integers little-endian:
//   offset 0  sync      2 bytes  0xA5 0x5A
//   offset 2  layout    1 byte   bits 0-3: channel count N (1..8); bit 7: 32-bit samples (else 24-bit);
//                                bits 4-6: protocol version, 0 for v1
//   offset 3  sequence  4 bytes  uint32, +1 per sample, wraps at 2^32
//   offset 7  t_us      4 bytes  uint32 device sample time in microseconds, wraps after 71.6 min
//   offset 11 counts    N x 3 or N x 4 bytes, signed two's complement
//   then      status    1 byte   device flags (bits 0..6: channel c stale, bit 7: overflow)
//   then      crc       2 bytes  CRC-16/CCITT-FALSE over layout..status (sync excluded)
// ASCII form, one sample per line: "seq,t_us,ch0,ch1[,status]\n" (decimal; '#' starts a comment).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace silo::acquisition {

inline constexpr std::uint8_t sync0 = 0xA5;
inline constexpr std::uint8_t sync1 = 0x5A;
inline constexpr std::size_t max_channels = 8;
inline constexpr std::size_t frame_header_bytes = 11;  // sync, layout, sequence, t_us
inline constexpr std::size_t frame_trailer_bytes = 3;  // status, crc

// Status bit set by the device when it had to drop samples (its TX buffer was full).
inline constexpr std::uint8_t status_overflow = 0x80;

// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor;
// check value crc("123456789") = 0x29B1.
std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> bytes, std::uint16_t crc = 0xFFFF);

// One sample of all channels as the device sent it.
struct Frame {
  std::uint32_t sequence = 0;
  std::uint32_t t_us = 0;  // device clock, wrapping
  std::uint8_t status = 0;
  std::uint8_t channels = 0;
  std::array<std::int32_t, max_channels> counts{};
};

// Bytes in a binary frame with `channels` channels of 3 (24-bit) or 4 bytes each.
constexpr std::size_t frame_size(std::size_t channels, std::size_t bytes_per_sample) {
  return frame_header_bytes + channels * bytes_per_sample + frame_trailer_bytes;
}

// Appends the binary frame of `frame` to `out`. 24-bit samples are clamped to [-2^23, 2^23 - 1].
void encode_frame(const Frame& frame, std::vector<std::uint8_t>& out, bool wide_samples = false);
// Appends the ASCII line of `frame` ("seq,t_us,ch0,...\n"); the status field only when non-zero.
void encode_line(const Frame& frame, std::vector<std::uint8_t>& out);

}  // namespace silo::acquisition
