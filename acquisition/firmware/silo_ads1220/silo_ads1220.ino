// silo_ads1220: the rig's two load cells on two TI ADS1220 24-bit delta-sigma ADCs, 1000 samples/s
// each, streamed to the host as silo binary frames (docs/acquisition-protocol.md).
//
// Wiring: both ADCs on the board's SPI bus (SCLK, MOSI, MISO), chip selects on PIN_CS, data-ready
// lines on PIN_DRDY. Each bridge between AIN0/AIN1 (signal) and REFP0/REFN0 (excitation, for a
// ratiometric measurement). Cell 0 is the basal force, cell 1 the discharge scale.
// Link: a board with native USB (Teensy 4.x, RP2040, SAMD21/51, ESP32-S3; the baud rate is then
// ignored) or a UART at >= 921600 baud. A frame of two 24-bit channels is 20 bytes, 20 kB/s at
// 1 kHz: 22 % of a 921600-baud line (10 bits per byte on the wire).
// Why not an HX711: it tops out at 80 samples/s. The ADS1220 does 1000 SPS in normal mode (2000 in
// turbo); the NAU7802 tops out at 320 SPS; an ADS1256 (30 kSPS, multiplexed) also works.
//
// The frame clock is cell 0's DRDY; cell 1 converts at the same nominal rate from its own clock
// and its latest value is sent with every frame (status bit 1 marks a repeated, stale value).
#include <Arduino.h>
#include <SPI.h>

namespace silo_fw {

constexpr uint8_t PIN_CS[2] = {10, 9};
constexpr uint8_t PIN_DRDY[2] = {8, 7};
constexpr unsigned long BAUD = 921600;
constexpr uint32_t SPI_HZ = 2000000;  // ADS1220: SCLK up to 4.3 MHz; SPI mode 1

// ADS1220 commands and configuration (datasheet SBAS501, "Commands" and "Register Map").
constexpr uint8_t CMD_RESET = 0x06;
constexpr uint8_t CMD_START = 0x08;
constexpr uint8_t CMD_WREG = 0x40;  // | (first register << 2) | (count - 1)
constexpr uint8_t CONFIG[4] = {
    0x0E,  // REG0: MUX = AIN0-AIN1, GAIN = 128, PGA on
    0xC4,  // REG1: DR = 1000 SPS (normal mode), continuous conversion
    0x40,  // REG2: external reference REFP0/REFN0 (ratiometric), no 50/60 Hz filter (20 SPS only)
    0x00,  // REG3: IDACs off, DRDY on its own pin
};

// Protocol v1 (docs/acquisition-protocol.md).
constexpr uint8_t SYNC0 = 0xA5, SYNC1 = 0x5A;
constexpr uint8_t CHANNELS = 2;
constexpr size_t FRAME_BYTES = 11 + 3 * CHANNELS + 3;
constexpr uint8_t STATUS_STALE1 = 0x02;    // channel 1 value repeated
constexpr uint8_t STATUS_OVERFLOW = 0x80;  // frames were dropped before this one (TX full)

uint32_t sequence = 0;
int32_t latest[CHANNELS] = {0, 0};
bool fresh1 = false;
bool dropped = false;

// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), bitwise: small, and ~20 us per frame on an M0.
uint16_t crc16(const uint8_t* p, size_t n) {
  uint16_t crc = 0xFFFF;
  while (n--) {
    crc = static_cast<uint16_t>(crc ^ (*p++ << 8));
    for (int b = 0; b < 8; ++b) crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x1021) : static_cast<uint16_t>(crc << 1);
  }
  return crc;
}

void chip_select(uint8_t cell, bool on) { digitalWrite(PIN_CS[cell], on ? LOW : HIGH); }

void configure(uint8_t cell) {
  SPI.beginTransaction(SPISettings(SPI_HZ, MSBFIRST, SPI_MODE1));
  chip_select(cell, true);
  SPI.transfer(CMD_RESET);
  chip_select(cell, false);
  delayMicroseconds(100);  // reset time (> 50 us + 32 t_CLK)
  chip_select(cell, true);
  SPI.transfer(CMD_WREG | (0 << 2) | 3);
  for (uint8_t r = 0; r < 4; ++r) SPI.transfer(CONFIG[r]);
  SPI.transfer(CMD_START);
  chip_select(cell, false);
  SPI.endTransaction();
}

// In continuous mode the 24-bit result is clocked out directly after DRDY falls, MSB first.
int32_t read_counts(uint8_t cell) {
  SPI.beginTransaction(SPISettings(SPI_HZ, MSBFIRST, SPI_MODE1));
  chip_select(cell, true);
  uint32_t v = static_cast<uint32_t>(SPI.transfer(0)) << 16;
  v |= static_cast<uint32_t>(SPI.transfer(0)) << 8;
  v |= SPI.transfer(0);
  chip_select(cell, false);
  SPI.endTransaction();
  return static_cast<int32_t>(v ^ 0x800000u) - 0x800000;  // sign-extend bit 23
}

void put_u32(uint8_t* p, uint32_t v) {
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
  p[2] = static_cast<uint8_t>(v >> 16);
  p[3] = static_cast<uint8_t>(v >> 24);
}

void send_frame(uint32_t t_us, uint8_t status) {
  uint8_t f[FRAME_BYTES];
  f[0] = SYNC0;
  f[1] = SYNC1;
  f[2] = CHANNELS;  // 24-bit samples, protocol version 0
  put_u32(f + 3, sequence);
  put_u32(f + 7, t_us);
  for (uint8_t c = 0; c < CHANNELS; ++c) {
    const uint32_t u = static_cast<uint32_t>(latest[c]);
    f[11 + 3 * c] = static_cast<uint8_t>(u);
    f[12 + 3 * c] = static_cast<uint8_t>(u >> 8);
    f[13 + 3 * c] = static_cast<uint8_t>(u >> 16);
  }
  f[FRAME_BYTES - 3] = status;
  const uint16_t crc = crc16(f + 2, FRAME_BYTES - 4);
  f[FRAME_BYTES - 2] = static_cast<uint8_t>(crc);
  f[FRAME_BYTES - 1] = static_cast<uint8_t>(crc >> 8);
  // Never block the sampling loop: if the host does not keep up, drop the frame. Its sequence
  // number is used anyway, so the host counts the gap, and the next frame carries the overflow bit.
  if (Serial.availableForWrite() < static_cast<int>(FRAME_BYTES)) {
    dropped = true;
    return;
  }
  Serial.write(f, FRAME_BYTES);
  dropped = false;
}

}  // namespace silo_fw

void setup() {
  using namespace silo_fw;
  Serial.begin(BAUD);
  SPI.begin();
  for (uint8_t c = 0; c < CHANNELS; ++c) {
    pinMode(PIN_CS[c], OUTPUT);
    digitalWrite(PIN_CS[c], HIGH);
    pinMode(PIN_DRDY[c], INPUT_PULLUP);
  }
  for (uint8_t c = 0; c < CHANNELS; ++c) configure(c);
}

void loop() {
  using namespace silo_fw;
  if (digitalRead(PIN_DRDY[1]) == LOW) {
    latest[1] = read_counts(1);
    fresh1 = true;
  }
  if (digitalRead(PIN_DRDY[0]) != LOW) return;
  const uint32_t t_us = micros();  // sample time: when cell 0's conversion became ready
  latest[0] = read_counts(0);
  uint8_t status = 0;
  if (!fresh1) status |= STATUS_STALE1;
  if (dropped) status |= STATUS_OVERFLOW;
  send_frame(t_us, status);
  ++sequence;
  fresh1 = false;
}
