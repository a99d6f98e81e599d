#pragma once
// The recorder behind `silo acquire`: a reader thread takes bytes from a source and parses them;
// the recording loop applies the load-cell calibrations, runs the trigger, the stop conditions and
// the watchdog, and appends to a results::StreamWriter (HDF5 SWMR, `<out>.partial` until closed),
// flushing at least every `flush_interval_s`. Defects of the stream become events in the file.
// docs/acquisition.md describes the options.
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "silo/acquisition/live_feed.hpp"
#include "silo/acquisition/parser.hpp"
#include "silo/acquisition/source.hpp"
#include "silo/core/calibration_record.hpp"
#include "silo/core/results.hpp"

namespace silo::acquisition {

struct TriggerOptions {
  enum class Mode {
    immediate,  // record from the first frame (start on command)
    threshold,  // record when the discharged mass rises by `threshold` above its baseline
    external,   // record when the `start` flag passed to run() is set (the operator's command)
  };
  Mode mode = Mode::immediate;
  std::size_t channel = 1;   // the discharged-mass channel
  double threshold = 0.02;   // kg when that channel is calibrated, else counts
  double baseline_s = 0.5;   // device time averaged for the baseline
  double pre_trigger_s = 2;  // seconds kept from before the trigger
};

struct StopOptions {
  double duration_s = 0;  // device time after the trigger; 0: no limit
  // End of flow: the smoothed discharged mass stays within `end_of_flow_tolerance` for
  // `end_of_flow_s` seconds, after it has risen by at least 2 x tolerance. Soft grains can pause
  // and restart, so choose end_of_flow_s longer than their pauses. 0 disables it.
  double end_of_flow_s = 0;
  double end_of_flow_tolerance = 0.005;  // kg (or counts when uncalibrated)
  std::size_t channel = 1;
};

struct RecorderOptions {
  std::filesystem::path output;  // the final file; `<output>.partial` while recording
  results::Metadata metadata;    // source, material, geometry, operator, notes ...
  ParserOptions parser;
  std::vector<std::string> channel_names{"basal_force", "discharged_mass"};
  std::vector<std::string> channel_quantities{"force", "mass"};
  // Per channel (same order as channel_names): the load-cell record applied, if any.
  std::vector<std::optional<calibration_record::LoadCell>> calibrations;
  std::vector<std::filesystem::path> calibration_files;  // where each record came from (may be empty)
  TriggerOptions trigger;
  StopOptions stop;
  double silence_timeout_s = 2.0;  // no valid frame for this long: the device is gone
  double flush_interval_s = 0.5;   // <= 1 s: a crash loses at most this much
  double status_interval_s = 0.5;
  std::filesystem::path raw_log;  // if set, every byte received is also written here (for replay)
  bool overwrite = false;         // replace an existing output (and its .partial); else refuse
  // If set, every frame (pre-trigger ones too) and the counters go here for a display, from the
  // recording loop, without waiting (acquisition/live_feed.hpp); the last state once the file is closed.
  std::shared_ptr<LiveFeed> live_feed;

  std::optional<std::string> validate() const;
};

enum class StopReason {
  duration,       // the requested duration was recorded
  interrupted,    // the stop flag (Ctrl-C)
  end_of_flow,    // the discharged mass is steady
  end_of_input,   // a finite source ended (replay, closed TCP stream, simulation)
  device_silent,  // the watchdog: no valid frame within silence_timeout_s
  device_error,   // the source reported an I/O error
};
std::string to_string(StopReason reason);

struct LiveStatus {
  double elapsed_s = 0;      // wall clock since start
  std::uint64_t frames = 0;  // frames written (or buffered before the trigger)
  double rate_hz = 0;        // measured over the last status interval (device frames per wall second)
  double nominal_rate_hz = 0;
  std::uint64_t drops = 0;  // frames missing + truncated + CRC failures
  std::uint64_t crc_errors = 0;
  double basal_force = not_given;  // latest value (N, or counts when uncalibrated)
  double mass = not_given;         // latest discharged mass (kg, or counts)
  bool calibrated = false;
  bool triggered = false;
};
// "  12.3 s | 12301 frames | 1000.1/1000 Hz | drops 0 | crc 0 | F_b 12.3 N | m 0.532 kg"
std::string format_status(const LiveStatus& status);

struct RecordSummary {
  StopReason reason = StopReason::end_of_input;
  std::string message;  // one line: why it stopped
  bool triggered = false;
  std::uint64_t frames_written = 0;
  double device_time_s = 0;     // span of the written frames
  double elapsed_s = 0;         // wall clock
  double measured_rate_hz = 0;  // frames / device time
  ParserCounters counters;
  std::filesystem::path file;  // final file, or the .partial when closing failed; empty: none
};

class Recorder {
 public:
  explicit Recorder(RecorderOptions options);  // throws ConfigError for invalid options
  // Records until a stop condition; never throws for device trouble (see the summary), throws
  // FormatError when the file cannot be written. `stop` is polled (set it from a signal handler).
  // With TriggerOptions::Mode::external, recording starts at the first frame after `start` is set.
  RecordSummary run(ByteSource& source, const std::atomic<bool>& stop,
                    const std::function<void(const LiveStatus&)>& on_status = {},
                    const std::atomic<bool>* start = nullptr);

 private:
  RecorderOptions options_;
};

}  // namespace silo::acquisition
