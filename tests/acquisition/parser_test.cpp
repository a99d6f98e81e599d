// The wire protocol and its streaming parser: CRC check value, round trips in any chunking, and
// every injected defect counted exactly.
#include "silo/acquisition/parser.hpp"

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "silo/acquisition/protocol.hpp"
#include "silo/acquisition/simulated_device.hpp"

namespace sa = silo::acquisition;

namespace {
sa::Frame make_frame(std::uint32_t seq, std::size_t channels = 2) {
  sa::Frame f;
  f.sequence = seq;
  f.t_us = seq * 1000u;
  f.channels = static_cast<std::uint8_t>(channels);
  for (std::size_t c = 0; c < channels; ++c) {
    f.counts[c] = static_cast<std::int32_t>((seq * 7919u + c * 104729u) % 16777216u) - 8388608;
  }
  return f;
}

std::vector<std::uint8_t> stream(std::uint32_t n, std::size_t channels = 2) {
  std::vector<std::uint8_t> out;
  for (std::uint32_t i = 0; i < n; ++i) sa::encode_frame(make_frame(i, channels), out);
  return out;
}
}  // namespace

TEST(Protocol, CrcCheckValue) {
  const std::string check = "123456789";
  const auto* p = reinterpret_cast<const std::uint8_t*>(check.data());
  EXPECT_EQ(sa::crc16_ccitt_false({p, check.size()}), 0x29B1);
}

TEST(Protocol, FrameLayoutIsAsDocumented) {
  std::vector<std::uint8_t> out;
  sa::Frame f = make_frame(0x01020304u);
  f.t_us = 0xA0B0C0D0u;
  f.counts[0] = -2;  // 0xFFFFFE in 24 bits
  f.counts[1] = 0x123456;
  f.status = 0x81;
  sa::encode_frame(f, out);
  ASSERT_EQ(out.size(), 20u);
  EXPECT_EQ(out[0], 0xA5);
  EXPECT_EQ(out[1], 0x5A);
  EXPECT_EQ(out[2], 2);
  EXPECT_EQ(out[3], 0x04);
  EXPECT_EQ(out[6], 0x01);
  EXPECT_EQ(out[7], 0xD0);
  EXPECT_EQ(out[11], 0xFE);
  EXPECT_EQ(out[12], 0xFF);
  EXPECT_EQ(out[13], 0xFF);
  EXPECT_EQ(out[14], 0x56);
  EXPECT_EQ(out[16], 0x12);
  EXPECT_EQ(out[17], 0x81);
  // CRC over bytes 2..17, little-endian; an independent bitwise implementation.
  std::uint16_t crc = 0xFFFF;
  for (std::size_t i = 2; i < 18; ++i) {
    crc = static_cast<std::uint16_t>(crc ^ (out[i] << 8));
    for (int b = 0; b < 8; ++b) crc = static_cast<std::uint16_t>((crc & 0x8000) ? (crc << 1) ^ 0x1021 : crc << 1);
  }
  EXPECT_EQ(out[18] | (out[19] << 8), crc);
}

TEST(Parser, RoundTripAnyChunking) {
  const auto bytes = stream(2000);
  for (std::size_t chunk : {1u, 3u, 19u, 20u, 21u, 4096u}) {
    sa::FrameParser parser;
    std::vector<sa::Sample> out;
    for (std::size_t i = 0; i < bytes.size(); i += chunk) {
      parser.feed(std::span(bytes).subspan(i, std::min(chunk, bytes.size() - i)), out);
    }
    parser.finish();
    ASSERT_EQ(out.size(), 2000u) << "chunk " << chunk;
    for (std::uint32_t i = 0; i < 2000; ++i) {
      const auto ref = make_frame(i);
      ASSERT_EQ(out[i].frame.sequence, i);
      ASSERT_EQ(out[i].frame.counts[0], ref.counts[0]);
      ASSERT_EQ(out[i].frame.counts[1], ref.counts[1]);
      ASSERT_EQ(out[i].time_us, static_cast<std::int64_t>(i) * 1000);
    }
    EXPECT_EQ(parser.counters().losses(), 0u);
    EXPECT_EQ(parser.counters().bytes_discarded, 0u);
    EXPECT_EQ(parser.counters().timestamp_jumps, 0u);
  }
}

TEST(Parser, WideSamplesAndEightChannels) {
  std::vector<std::uint8_t> bytes;
  sa::Frame f = make_frame(5, 8);
  f.counts[3] = -2000000000;
  sa::encode_frame(f, bytes, true);
  auto r = sa::parse_bytes(bytes);
  ASSERT_EQ(r.samples.size(), 1u);
  EXPECT_EQ(r.samples[0].frame.channels, 8);
  EXPECT_EQ(r.samples[0].frame.counts[3], -2000000000);
  EXPECT_EQ(r.samples[0].frame.counts[7], f.counts[7]);
}

TEST(Parser, GarbageBurstResyncsWithinOneFrame) {
  std::vector<std::uint8_t> bytes;
  std::mt19937 rng(3);
  for (std::uint32_t i = 0; i < 100; ++i) {
    if (i == 50) {
      // Garbage full of sync bytes, the worst case for a hunter.
      for (int k = 0; k < 300; ++k) bytes.push_back(k % 3 == 0 ? 0xA5 : static_cast<std::uint8_t>(rng()));
    }
    sa::encode_frame(make_frame(i), bytes);
  }
  auto r = sa::parse_bytes(bytes);
  ASSERT_EQ(r.samples.size(), 100u);  // frame 50, right after the garbage, is delivered
  EXPECT_EQ(r.samples[50].frame.sequence, 50u);
  EXPECT_EQ(r.counters.resyncs, 1u);
  EXPECT_EQ(r.counters.bytes_discarded, 300u);
  EXPECT_EQ(r.counters.frames_missing, 0u);
  ASSERT_FALSE(r.events.empty());
  EXPECT_STREQ(r.events[0].kind, "resync");
  EXPECT_EQ(r.events[0].frame_index, 50u);
}

TEST(Parser, BitFlipsAreCrcErrorsAndGaps) {
  std::vector<std::uint8_t> bytes;
  const std::vector<std::uint32_t> hit = {10, 11, 200, 555};
  for (std::uint32_t i = 0; i < 1000; ++i) {
    const std::size_t start = bytes.size();
    sa::encode_frame(make_frame(i), bytes);
    // Flip a payload bit (sequence, time, counts, status or CRC: never the sync or layout).
    if (std::find(hit.begin(), hit.end(), i) != hit.end()) bytes[start + 3 + (i * 13) % 17] ^= 0x10;
  }
  auto r = sa::parse_bytes(bytes);
  EXPECT_EQ(r.samples.size(), 1000u - hit.size());
  EXPECT_EQ(r.counters.crc_errors, hit.size());
  EXPECT_EQ(r.counters.sequence_gaps, 3u);  // 10-11 is one gap of two frames
  EXPECT_EQ(r.counters.frames_missing, hit.size());
  EXPECT_EQ(r.counters.resyncs, 0u);
}

TEST(Parser, EveryFlippedBitIsCaught) {
  // Flip each bit of one frame in turn: no corrupted frame is ever delivered.
  std::vector<std::uint8_t> clean;
  for (std::uint32_t i = 0; i < 3; ++i) sa::encode_frame(make_frame(i), clean);
  for (std::size_t bit = 0; bit < 20 * 8; ++bit) {
    auto bytes = clean;
    bytes[20 + bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    auto r = sa::parse_bytes(bytes);
    ASSERT_EQ(r.samples.size(), 2u) << "bit " << bit;
    EXPECT_EQ(r.samples[1].frame.sequence, 2u);
    EXPECT_EQ(r.counters.frames_missing, 1u);
    EXPECT_GE(r.counters.crc_errors + r.counters.resyncs + r.counters.truncated_frames, 1u);
  }
}

TEST(Parser, TruncatedFramesAreCountedAsSuch) {
  std::vector<std::uint8_t> bytes;
  for (std::uint32_t i = 0; i < 100; ++i) {
    std::vector<std::uint8_t> f;
    sa::encode_frame(make_frame(i), f);
    if (i % 10 == 5) f.resize(3 + i % 15);  // cut inside the frame
    bytes.insert(bytes.end(), f.begin(), f.end());
  }
  bytes.resize(bytes.size() - 7);  // and the stream ends inside the last frame
  auto r = sa::parse_bytes(bytes);
  EXPECT_EQ(r.samples.size(), 89u);
  EXPECT_EQ(r.counters.truncated_frames, 11u);
  EXPECT_EQ(r.counters.crc_errors, 0u);
  EXPECT_EQ(r.counters.frames_missing, 10u);  // the last frame is not known to be missing
}

TEST(Parser, SequenceGapsDuplicatesResetsAndTimestampJumps) {
  std::vector<std::uint8_t> bytes;
  for (std::uint32_t i = 0; i < 100; ++i) {
    if (i >= 40 && i < 60) continue;  // a skipped range
    sa::Frame f = make_frame(i);
    if (i >= 80) f.t_us += 5000;  // the device clock jumps by 5 ms at frame 80
    sa::encode_frame(f, bytes);
    if (i == 70) sa::encode_frame(f, bytes);  // sent twice
  }
  sa::encode_frame(make_frame(0), bytes);  // device restarted
  auto r = sa::parse_bytes(bytes);
  EXPECT_EQ(r.samples.size(), 81u);
  EXPECT_EQ(r.counters.sequence_gaps, 1u);
  EXPECT_EQ(r.counters.frames_missing, 20u);
  EXPECT_EQ(r.counters.duplicates, 1u);
  EXPECT_EQ(r.counters.sequence_resets, 1u);
  EXPECT_EQ(r.counters.timestamp_jumps, 1u);
  bool found = false;
  for (const auto& e : r.events) {
    if (std::string(e.kind) == "sequence_gap") {
      found = true;
      EXPECT_EQ(e.count, 20);
      EXPECT_EQ(e.frame_index, 40u);
      EXPECT_NE(e.detail.find("40..59"), std::string::npos) << e.detail;
    }
  }
  EXPECT_TRUE(found);
}

TEST(Parser, DeviceTimeUnwrapsAcross32Bits) {
  std::vector<std::uint8_t> bytes;
  for (std::uint32_t i = 0; i < 10; ++i) {
    sa::Frame f = make_frame(i);
    f.t_us = 0xFFFFF000u + i * 1000u;  // wraps after frame 4
    sa::encode_frame(f, bytes);
  }
  auto r = sa::parse_bytes(bytes);
  ASSERT_EQ(r.samples.size(), 10u);
  EXPECT_EQ(r.samples[9].time_us, 9000);
  EXPECT_EQ(r.counters.timestamp_jumps, 0u);
}

TEST(Parser, AsciiLines) {
  const std::string text =
      "# banner from the sketch\r\n0,0,100,-200\r\n1,1000,101,-201\n2,2000,oops\n3,3000,103,-203,128\n"
      "5,5000,105,-205\n6,60";
  sa::ParserOptions opt;
  opt.format = sa::WireFormat::ascii;
  opt.expected_channels = 2;
  auto r = sa::parse_bytes({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}, opt);
  ASSERT_EQ(r.samples.size(), 4u);
  EXPECT_EQ(r.samples[1].frame.counts[1], -201);
  EXPECT_EQ(r.samples[2].frame.status, 128);
  EXPECT_EQ(r.counters.malformed_lines, 1u);
  EXPECT_EQ(r.counters.truncated_frames, 1u);
  EXPECT_EQ(r.counters.device_overflows, 1u);
  EXPECT_EQ(r.counters.frames_missing, 2u);  // 2 (malformed) and 4
}

TEST(Parser, AnOverlongLineIsRefusedWholeHoweverItIsChunked) {
  // 300 bytes of garbage ending in a valid-looking tail, then a good line: the tail belongs to the
  // overlong line and is no sample, whether the line arrives at once or in pieces (the line_parser
  // fuzzer found chunked parsing taking the tail for a line of its own).
  const std::string text = std::string(300, '\xa9') + "0,7000,-3000\n1,1000,5,6\n";
  sa::ParserOptions opt;
  opt.format = sa::WireFormat::ascii;
  const std::span<const std::uint8_t> bytes(reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
  const auto whole = sa::parse_bytes(bytes, opt);
  ASSERT_EQ(whole.samples.size(), 1u);
  EXPECT_EQ(whole.samples[0].frame.sequence, 1u);
  EXPECT_EQ(whole.counters.malformed_lines, 1u);
  for (std::size_t chunk : {1u, 4u, 100u, 257u}) {
    sa::FrameParser parser(opt);
    std::vector<sa::Sample> samples;
    for (std::size_t at = 0; at < bytes.size(); at += chunk)
      parser.feed(bytes.subspan(at, std::min(chunk, bytes.size() - at)), samples);
    parser.finish();
    ASSERT_EQ(samples.size(), 1u) << "chunk " << chunk;
    EXPECT_EQ(samples[0].frame.sequence, 1u);
    EXPECT_EQ(parser.counters().malformed_lines, 1u) << "chunk " << chunk;
    EXPECT_EQ(parser.counters().bytes_discarded, whole.counters.bytes_discarded) << "chunk " << chunk;
  }
}

TEST(Parser, FuzzNeverCrashesAndDeliversOnlyValidFrames) {
  // Random byte soup mixed with valid frames: every delivered frame must be one that was sent.
  std::mt19937_64 rng(11);
  for (int round = 0; round < 200; ++round) {
    std::vector<std::uint8_t> bytes;
    std::uint32_t seq = 0;
    while (bytes.size() < 4000) {
      const auto what = rng() % 4;
      if (what == 0) {
        for (auto n = rng() % 40; n > 0; --n) bytes.push_back(static_cast<std::uint8_t>(rng()));
      } else {
        sa::encode_frame(make_frame(seq++, 1 + rng() % 8), bytes, rng() % 5 == 0);
        if (what == 1) bytes[bytes.size() - 1 - rng() % 10] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
      }
    }
    for (auto format : {sa::WireFormat::binary, sa::WireFormat::ascii}) {
      sa::ParserOptions opt;
      opt.format = format;
      auto r = sa::parse_bytes(bytes, opt);
      EXPECT_EQ(r.counters.bytes, bytes.size());
      if (format == sa::WireFormat::binary) {
        for (const auto& s : r.samples) {
          const auto ref = make_frame(s.frame.sequence, s.frame.channels);
          ASSERT_EQ(s.frame.counts[0], ref.counts[0]);
        }
      }
    }
  }
}

TEST(FaultInjector, TallyMatchesParserCounters) {
  sa::FaultOptions fo;
  fo.garbage_probability = 0.01;
  fo.bitflip_probability = 0.01;
  fo.truncate_probability = 0.01;
  fo.skip_from = 5000;
  fo.skip_count = 100;
  sa::FaultInjector inj(fo);
  std::vector<std::uint8_t> bytes;
  for (std::uint32_t i = 0; i < 20000; ++i) inj.emit(make_frame(i), bytes);
  bytes.push_back(0xA5);  // so the last frame is not mistaken for a truncated one
  bytes.push_back(0x5A);
  auto r = sa::parse_bytes(bytes);
  const auto& t = inj.tally();
  EXPECT_GT(t.bitflips, 100u);
  EXPECT_GT(t.truncations, 100u);
  EXPECT_GT(t.garbage_bursts, 100u);
  // Every frame that was sent intact arrives; the others are exactly the missing ones.
  const std::uint64_t damaged = t.bitflips + t.truncations;
  // A garbage burst can run into the next frame's sync: then that frame is lost too (rare).
  EXPECT_NEAR(static_cast<double>(r.samples.size()), static_cast<double>(20000 - 100 - damaged), 5.0);
  ASSERT_EQ(r.samples.front().frame.sequence, 0u);
  EXPECT_EQ(r.counters.frames_missing + r.samples.size(), r.samples.back().frame.sequence + 1u);
  EXPECT_EQ(r.counters.duplicates, 0u);
}
