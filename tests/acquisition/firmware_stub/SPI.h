#pragma once
// Host stub of Arduino's SPI for the firmware test: two ADS1220 chips, selected by their chip-select
// pin going LOW. Each records what is written to it and shifts out a programmed 24-bit result.
#include <cstdint>
#include <vector>

#include "Arduino.h"

inline constexpr int MSBFIRST = 1;
inline constexpr int SPI_MODE1 = 1;

struct SPISettings {
  SPISettings(std::uint32_t clock, int order, int mode) : clock_hz(clock), bit_order(order), data_mode(mode) {}
  std::uint32_t clock_hz;
  int bit_order, data_mode;
};

namespace stub {
struct Ads1220 {
  int cs_pin = -1, drdy_pin = -1;
  std::vector<std::uint8_t> received;  // command and register bytes
  std::int32_t result = 0;             // next conversion result (24-bit)
  int shifted = 0;                     // bytes of the result already clocked out
  int last_mode = -1;
  int register_bytes = 0;  // data bytes still expected after a WREG command
};
inline Ads1220 adc[2];
}  // namespace stub

class SPIClassStub {
 public:
  void begin() {}
  void beginTransaction(const SPISettings& s) { mode_ = s.data_mode; }
  void endTransaction() {}
  std::uint8_t transfer(std::uint8_t out) {
    for (auto& a : stub::adc) {
      if (stub::pin_level[a.cs_pin] != LOW) continue;
      a.last_mode = mode_;
      if (a.register_bytes > 0) {
        --a.register_bytes;
        a.received.push_back(out);
        return 0;
      }
      if (out != 0) {
        a.received.push_back(out);
        if ((out & 0xF0) == 0x40) a.register_bytes = (out & 0x03) + 1;  // WREG rr nn
        return 0;
      }
      // Reading: MSB first; after the third byte DRDY returns high.
      const auto u = static_cast<std::uint32_t>(a.result) & 0xFFFFFFu;
      const auto b = static_cast<std::uint8_t>(u >> (8 * (2 - a.shifted)));
      if (++a.shifted == 3) {
        a.shifted = 0;
        stub::pin_input[a.drdy_pin] = HIGH;
      }
      return b;
    }
    return 0xFF;  // nothing selected: the bus floats high
  }

 private:
  int mode_ = 0;
};
inline SPIClassStub SPI;
