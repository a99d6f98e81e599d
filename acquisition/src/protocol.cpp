#include "silo/acquisition/protocol.hpp"

#include <algorithm>
#include <charconv>

namespace silo::acquisition {

namespace {
// Table-driven CRC: one lookup per byte.
constexpr std::array<std::uint16_t, 256> make_crc_table() {
  std::array<std::uint16_t, 256> table{};
  for (unsigned i = 0; i < 256; ++i) {
    auto crc = static_cast<std::uint16_t>(i << 8);
    for (int bit = 0; bit < 8; ++bit) {
      crc = static_cast<std::uint16_t>((crc & 0x8000u) ? (crc << 1) ^ 0x1021u : crc << 1);
    }
    table[i] = crc;
  }
  return table;
}
constexpr auto crc_table = make_crc_table();

void put_u32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
}  // namespace

std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> bytes, std::uint16_t crc) {
  for (std::uint8_t b : bytes) {
    crc = static_cast<std::uint16_t>((crc << 8) ^ crc_table[((crc >> 8) ^ b) & 0xFFu]);
  }
  return crc;
}

void encode_frame(const Frame& frame, std::vector<std::uint8_t>& out, bool wide_samples) {
  const std::size_t n = std::min<std::size_t>(frame.channels, max_channels);
  const std::size_t start = out.size();
  out.push_back(sync0);
  out.push_back(sync1);
  out.push_back(static_cast<std::uint8_t>(n | (wide_samples ? 0x80u : 0u)));
  put_u32(out, frame.sequence);
  put_u32(out, frame.t_us);
  for (std::size_t c = 0; c < n; ++c) {
    std::int32_t v = frame.counts[c];
    if (wide_samples) {
      put_u32(out, static_cast<std::uint32_t>(v));
    } else {
      v = std::clamp<std::int32_t>(v, -(1 << 23), (1 << 23) - 1);
      const auto u = static_cast<std::uint32_t>(v);
      for (int i = 0; i < 3; ++i) out.push_back(static_cast<std::uint8_t>(u >> (8 * i)));
    }
  }
  out.push_back(frame.status);
  const std::uint16_t crc = crc16_ccitt_false(std::span<const std::uint8_t>(out).subspan(start + 2));
  out.push_back(static_cast<std::uint8_t>(crc & 0xFFu));
  out.push_back(static_cast<std::uint8_t>(crc >> 8));
}

void encode_line(const Frame& frame, std::vector<std::uint8_t>& out) {
  auto put = [&out](auto value) {
    char digits[24];
    const auto r = std::to_chars(digits, digits + sizeof digits, value);
    out.insert(out.end(), digits, r.ptr);
  };
  put(frame.sequence);
  out.push_back(',');
  put(frame.t_us);
  for (std::size_t c = 0; c < std::min<std::size_t>(frame.channels, max_channels); ++c) {
    out.push_back(',');
    put(frame.counts[c]);
  }
  if (frame.status != 0) {
    out.push_back(',');
    put(static_cast<unsigned>(frame.status));
  }
  out.push_back('\n');
}

}  // namespace silo::acquisition
