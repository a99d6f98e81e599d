// The example firmware (acquisition/firmware/silo_ads1220) compiled against a host stub of the
// Arduino API and run: its frames, encoded by its own CRC code, must parse with the host parser.
#include <gtest/gtest.h>

#include "silo/acquisition/parser.hpp"

// The sketch itself, unchanged.
#include "../../acquisition/firmware/silo_ads1220/silo_ads1220.ino"

namespace sa = silo::acquisition;

namespace {
void reset_stub() {
  stub::now_us = 0;
  stub::pin_level.clear();
  stub::pin_input.clear();
  stub::serial_out.clear();
  stub::serial_room = 1 << 20;
  for (int c = 0; c < 2; ++c) {
    stub::adc[c] = {};
    stub::adc[c].cs_pin = silo_fw::PIN_CS[c];
    stub::adc[c].drdy_pin = silo_fw::PIN_DRDY[c];
    stub::pin_input[silo_fw::PIN_DRDY[c]] = HIGH;
    stub::pin_level[silo_fw::PIN_CS[c]] = HIGH;
  }
  silo_fw::sequence = 0;
  silo_fw::fresh1 = false;
  silo_fw::dropped = false;
}

// One conversion period of both ADCs: results ready, then a few passes of loop().
void conversion(std::int32_t a, std::int32_t b, bool second_ready = true) {
  stub::now_us += 1000;
  stub::adc[0].result = a;
  stub::adc[1].result = b;
  stub::pin_input[silo_fw::PIN_DRDY[0]] = LOW;
  if (second_ready) stub::pin_input[silo_fw::PIN_DRDY[1]] = LOW;
  for (int i = 0; i < 3; ++i) loop();
}
}  // namespace

TEST(Firmware, ConfiguresBothAdcsForThousandSamplesPerSecond) {
  reset_stub();
  setup();
  EXPECT_EQ(stub::serial_baud, 921600u);
  for (int c = 0; c < 2; ++c) {
    // RESET, WREG 0..3, the four registers, START (datasheet SBAS501).
    const std::vector<std::uint8_t> expected = {0x06, 0x43, 0x0E, 0xC4, 0x40, 0x00, 0x08};
    EXPECT_EQ(stub::adc[c].received, expected) << "ADC " << c;
    EXPECT_EQ(stub::adc[c].last_mode, SPI_MODE1);
  }
  EXPECT_TRUE(stub::serial_out.empty());
}

TEST(Firmware, EmitsFramesTheHostParses) {
  reset_stub();
  setup();
  for (int i = 0; i < 500; ++i) conversion(i * 1000 - 8388608 + 17, -i * 7, i % 100 != 50);
  sa::ParserOptions opt;
  opt.expected_channels = 2;
  auto r = sa::parse_bytes(stub::serial_out, opt);
  ASSERT_EQ(r.samples.size(), 500u);
  EXPECT_EQ(r.counters.losses(), 0u);
  EXPECT_EQ(r.counters.timestamp_jumps, 0u);
  for (int i = 0; i < 500; ++i) {
    const auto& f = r.samples[static_cast<std::size_t>(i)].frame;
    ASSERT_EQ(f.sequence, static_cast<std::uint32_t>(i));
    ASSERT_EQ(f.t_us, static_cast<std::uint32_t>((i + 1) * 1000 + 100 * 2));  // after setup's two resets
    ASSERT_EQ(f.counts[0], i * 1000 - 8388608 + 17);
    if (i % 100 == 50) {
      ASSERT_EQ(f.status, silo_fw::STATUS_STALE1);  // cell 1 was not ready: previous value repeated
      ASSERT_EQ(f.counts[1], -(i - 1) * 7);
    } else {
      ASSERT_EQ(f.status, 0);
      ASSERT_EQ(f.counts[1], -i * 7);
    }
  }
}

TEST(Firmware, DropsFramesInsteadOfBlockingAndSaysSo) {
  reset_stub();
  setup();
  for (int i = 0; i < 10; ++i) {
    stub::serial_room = (i == 4 || i == 5) ? 5 : 1 << 20;  // TX buffer full for two frames
    conversion(i, i);
  }
  auto r = sa::parse_bytes(stub::serial_out);
  ASSERT_EQ(r.samples.size(), 8u);
  EXPECT_EQ(r.counters.sequence_gaps, 1u);
  EXPECT_EQ(r.counters.frames_missing, 2u);
  EXPECT_EQ(r.counters.device_overflows, 1u);
  EXPECT_EQ(r.samples[4].frame.sequence, 6u);
  EXPECT_EQ(r.samples[4].frame.status & silo_fw::STATUS_OVERFLOW, silo_fw::STATUS_OVERFLOW);
}
