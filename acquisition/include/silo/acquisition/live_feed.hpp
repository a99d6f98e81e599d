#pragma once
// The recorder's window for a display (`silo acquire --serve`): every frame's values and the link's
// counters, handed over without ever blocking the recording loop. publish() only try-locks: when
// the display side holds the lock, the frames wait in the recorder's own buffer until the next
// publish. A display that stops taking data loses display frames (the oldest, counted in
// LiveState::display_frames_dropped), never recorded ones.
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "silo/acquisition/parser.hpp"
#include "silo/core/units.hpp"

namespace silo::acquisition {

// What the recorder knows; whether the grains flow is the display's inference from Q.
enum class RecordingPhase { armed, recording, ended };
std::string to_string(RecordingPhase phase);

struct LiveState {
  RecordingPhase phase = RecordingPhase::armed;
  std::string trigger;  // "immediate" | "threshold" | "command"
  std::string device;   // the source's description
  std::string file;     // `<out>.partial` while recording, the final name once closed
  std::vector<std::string> channel_names;
  std::vector<std::string> channel_units;  // unit of the published values ("count" when uncalibrated)
  double nominal_rate_hz = 0;
  double rate_hz = 0;                     // frames received per wall second, over the last second
  std::uint64_t frames_received = 0;      // frames handed to the display (pre-trigger ones included)
  std::uint64_t frames_written = 0;       // frames in the file
  double file_time_offset_s = not_given;  // display time of the file's t = 0 (NaN before the trigger)
  ParserCounters counters;
  std::uint64_t display_frames_dropped = 0;
  std::string stop_reason, stop_message;  // once ended
};

struct LiveBatch {
  std::vector<double> time;    // s, device time since the first frame received
  std::vector<double> values;  // [frame][channel] row-major: calibrated values, else counts
  std::size_t channels = 0;
  LiveState state;
  bool state_changed = false;
};

class LiveFeed {
 public:
  // At most `capacity_frames` frames wait for a display that does not take them.
  explicit LiveFeed(std::size_t capacity_frames = 1 << 20);
  LiveFeed(const LiveFeed&) = delete;
  LiveFeed& operator=(const LiveFeed&) = delete;

  // Recorder side (one thread): appends frames ([frame][channels] values) and replaces the state.
  // Never waits for the display side, except with `wait` (the last state, once the file is closed).
  void publish(std::span<const double> time, std::span<const double> values, std::size_t channels,
               const LiveState& state, bool wait = false);
  // Display side: appends what was published since the last take to `out`, replaces out.state.
  // Returns false when nothing new arrived.
  bool take(LiveBatch& out);

 private:
  void trim(std::vector<double>& time, std::vector<double>& values, std::size_t channels);

  std::size_t capacity_;
  std::uint64_t dropped_ = 0;  // recorder side, copied into the state under the lock
  // Recorder-owned: frames that could not be handed over yet.
  std::vector<double> pending_time_, pending_values_;
  std::mutex mutex_;
  // Shared under mutex_.
  std::vector<double> time_, values_;
  std::size_t channels_ = 0;
  LiveState state_;
  bool fresh_ = false;
};

}  // namespace silo::acquisition
