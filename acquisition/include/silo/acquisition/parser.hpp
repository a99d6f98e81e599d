#pragma once
// Streaming parser of the wire protocol (docs/acquisition-protocol.md). Feed it bytes in any
// chunking; it returns the good frames and counts every defect. It never throws per frame: defects
// are counters plus events (with the frame index they concern), so the 1 kHz path stays cheap.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "silo/acquisition/protocol.hpp"

namespace silo::acquisition {

enum class WireFormat { binary, ascii };

struct ParserOptions {
  WireFormat format = WireFormat::binary;
  std::size_t expected_channels = 0;  // 0: accept any 1..8; else other layouts are not frames
  double nominal_rate_hz = 1000;      // for timestamp checks; 0 disables them
  double timestamp_tolerance = 0.5;   // a jump is |dt - dseq / rate| > tolerance / rate
  std::size_t max_events = 100000;    // events kept between take_events(); beyond: counters only

  std::optional<std::string> validate() const;
};

struct ParserCounters {
  std::uint64_t bytes = 0;             // bytes fed
  std::uint64_t frames = 0;            // good frames delivered
  std::uint64_t bytes_discarded = 0;   // bytes that were not part of a delivered frame
  std::uint64_t resyncs = 0;           // sync regained after hunting through unframed bytes
  std::uint64_t crc_errors = 0;        // complete frames whose CRC failed
  std::uint64_t truncated_frames = 0;  // frames cut short by the next sync or by the end of stream
  std::uint64_t malformed_lines = 0;   // ASCII lines that do not parse
  std::uint64_t sequence_gaps = 0;     // number of forward jumps of the sequence number
  std::uint64_t frames_missing = 0;    // frames lost in those jumps
  std::uint64_t duplicates = 0;        // repeated sequence numbers (the repeat is dropped)
  std::uint64_t sequence_resets = 0;   // the sequence went backwards (device restart)
  std::uint64_t timestamp_jumps = 0;   // device time disagrees with sequence / nominal rate
  std::uint64_t device_overflows = 0;  // frames whose status has the overflow bit
  std::uint64_t events_dropped = 0;    // events not kept because of max_events

  // Defects that lose or damage data (excludes timestamp jumps and overflow flags).
  std::uint64_t losses() const { return frames_missing + crc_errors + truncated_frames + malformed_lines; }
};

// A good frame with its device time unwrapped (microseconds since the first frame).
struct Sample {
  Frame frame;
  std::int64_t time_us = 0;
};

struct ParserEvent {
  const char* kind = "";          // "sequence_gap", "crc_error", "resync", "truncated_frame", ...
  std::uint64_t frame_index = 0;  // index of the next delivered frame at the time of the event
  std::int64_t time_us = -1;      // device time of the last good frame, -1 before the first
  std::int64_t count = 1;         // frames (gap) or bytes (resync) concerned
  std::string detail;             // one line for humans
};

class FrameParser {
 public:
  explicit FrameParser(ParserOptions options = {});

  // Parses `bytes`, appending good frames to `out`. Returns the number appended.
  std::size_t feed(std::span<const std::uint8_t> bytes, std::vector<Sample>& out);
  // End of stream: a frame or line still incomplete is counted as truncated.
  void finish();

  const ParserCounters& counters() const { return counters_; }
  std::vector<ParserEvent> take_events();
  const ParserOptions& options() const { return options_; }
  // Bytes waiting for the rest of their frame.
  std::size_t pending_bytes() const { return buffer_.size() - head_; }

 private:
  void parse_binary(std::vector<Sample>& out, bool at_end);
  void parse_ascii(std::vector<Sample>& out, bool at_end);
  void parse_line(std::span<const std::uint8_t> line, std::vector<Sample>& out);
  bool plausible_header(std::size_t at) const;
  void deliver(const Frame& frame, std::vector<Sample>& out);
  void event(const char* kind, std::int64_t count, std::string detail);
  void end_hunt();

  ParserOptions options_;
  ParserCounters counters_;
  std::vector<ParserEvent> events_;
  std::vector<std::uint8_t> buffer_;
  std::size_t head_ = 0;
  bool hunting_ = false;          // discarding bytes until the next good frame
  bool skipping_line_ = false;    // ASCII: discarding the rest of an overlong line, up to its newline
  std::uint64_t hunt_bytes_ = 0;  // bytes discarded in the current hunt
  bool have_last_ = false;
  std::uint32_t last_sequence_ = 0;
  std::uint32_t last_t_us_ = 0;
  std::int64_t last_time_us_ = -1;
};

// Fuzz-friendly entry point: the whole stream at once.
struct ParseResult {
  std::vector<Sample> samples;
  ParserCounters counters;
  std::vector<ParserEvent> events;
};
ParseResult parse_bytes(std::span<const std::uint8_t> bytes, const ParserOptions& options = {});

}  // namespace silo::acquisition
