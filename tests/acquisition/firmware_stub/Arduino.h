#pragma once
// A host stub of the few Arduino calls the firmware sketch uses, so that the sketch compiles and
// runs in a test: a simulated clock, pins, two ADS1220 behind SPI (SPI.h) and a Serial that records.
#include <cstddef>
#include <cstdint>
#include <map>
#include <vector>

inline constexpr int LOW = 0;
inline constexpr int HIGH = 1;
inline constexpr int INPUT = 0;
inline constexpr int OUTPUT = 1;
inline constexpr int INPUT_PULLUP = 2;

namespace stub {
inline std::uint32_t now_us = 0;
inline std::map<int, int> pin_level;  // pins driven by the sketch (chip selects)
inline std::map<int, int> pin_input;  // pins driven by the "hardware" (DRDY)
inline std::vector<std::uint8_t> serial_out;
inline int serial_room = 1 << 20;  // availableForWrite()
inline unsigned long serial_baud = 0;
}  // namespace stub

inline std::uint32_t micros() { return stub::now_us; }
inline void delayMicroseconds(unsigned us) { stub::now_us += us; }
inline void delay(unsigned long ms) { stub::now_us += static_cast<std::uint32_t>(ms * 1000); }
inline void pinMode(int, int) {}
inline void digitalWrite(int pin, int level) { stub::pin_level[pin] = level; }
inline int digitalRead(int pin) {
  auto it = stub::pin_input.find(pin);
  return it == stub::pin_input.end() ? HIGH : it->second;
}

class HardwareSerialStub {
 public:
  void begin(unsigned long baud) { stub::serial_baud = baud; }
  int availableForWrite() const { return stub::serial_room; }
  std::size_t write(const std::uint8_t* p, std::size_t n) {
    stub::serial_out.insert(stub::serial_out.end(), p, p + n);
    return n;
  }
  explicit operator bool() const { return true; }
};
inline HardwareSerialStub Serial;
