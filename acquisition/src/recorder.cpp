#include "silo/acquisition/recorder.hpp"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <mutex>
#include <thread>

#include "silo/core/error.hpp"
#include "silo/core/units.hpp"

namespace silo::acquisition {

namespace {
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

// What the reader thread hands to the recording loop.
struct Shared {
  std::mutex mutex;
  std::condition_variable wake;
  std::vector<Sample> samples;
  std::vector<ParserEvent> events;
  ParserCounters counters;
  std::uint64_t bytes = 0;
  Clock::time_point last_frame;
  bool any_frame = false;
  bool hangup = false;
  bool ended = false;
  // External trigger: the parser index of the first frame read after the start flag was seen.
  std::uint64_t start_at = UINT64_MAX;
  ReadStatus end_status = ReadStatus::end;
  std::string end_message;
};

void reader_loop(ByteSource& source, const RecorderOptions& options, Shared& shared, const std::atomic<bool>& quit,
                 const std::atomic<bool>* start) {
  bool start_seen = false;
  FrameParser parser(options.parser);
  std::vector<std::uint8_t> buffer(1 << 16);
  std::vector<Sample> local;
  std::FILE* raw_log = nullptr;
  if (!options.raw_log.empty()) raw_log = std::fopen(options.raw_log.c_str(), "wb");
  auto last_log_flush = Clock::now();
  while (!quit.load(std::memory_order_relaxed)) {
    const ReadResult r = source.read(buffer, std::chrono::milliseconds(20));
    if (r.status == ReadStatus::data) {
      if (raw_log) {
        std::fwrite(buffer.data(), 1, r.bytes, raw_log);
        if (seconds_since(last_log_flush) > 0.5) {
          std::fflush(raw_log);
          last_log_flush = Clock::now();
        }
      }
      // The start command applies from the first frame read after it (not to frames already queued).
      const bool start_now = !start_seen && start != nullptr && start->load();
      const std::uint64_t frames_before = parser.counters().frames;
      local.clear();
      parser.feed(std::span<const std::uint8_t>(buffer.data(), r.bytes), local);
      auto events = parser.take_events();
      {
        std::lock_guard lock(shared.mutex);
        if (start_now) {
          start_seen = true;
          shared.start_at = frames_before;
        }
        shared.samples.insert(shared.samples.end(), local.begin(), local.end());
        shared.events.insert(shared.events.end(), std::make_move_iterator(events.begin()),
                             std::make_move_iterator(events.end()));
        shared.counters = parser.counters();
        shared.bytes += r.bytes;
        if (!local.empty()) {
          shared.last_frame = Clock::now();
          shared.any_frame = true;
        }
      }
      // A trickle (1 kHz): let a few frames gather instead of waking per frame.
      if (r.bytes < buffer.size() / 64) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      continue;
    }
    if (r.status == ReadStatus::hangup) {
      std::lock_guard lock(shared.mutex);
      shared.hangup = true;
      continue;
    }
    if (r.status == ReadStatus::end || r.status == ReadStatus::error) {
      parser.finish();
      auto events = parser.take_events();
      std::lock_guard lock(shared.mutex);
      shared.events.insert(shared.events.end(), std::make_move_iterator(events.begin()),
                           std::make_move_iterator(events.end()));
      shared.counters = parser.counters();
      shared.ended = true;
      shared.end_status = r.status;
      shared.end_message = r.message;
      shared.wake.notify_all();
      break;
    }
  }
  if (raw_log) std::fclose(raw_log);
}
}  // namespace

std::string to_string(StopReason reason) {
  switch (reason) {
    case StopReason::duration: return "duration";
    case StopReason::interrupted: return "interrupted";
    case StopReason::end_of_flow: return "end_of_flow";
    case StopReason::end_of_input: return "end_of_input";
    case StopReason::device_silent: return "device_silent";
    case StopReason::device_error: return "device_error";
  }
  return "unknown";
}

std::optional<std::string> RecorderOptions::validate() const {
  if (output.empty()) return "an output file is required";
  if (channel_names.empty() || channel_names.size() > max_channels) return "1 to 8 channels are required";
  if (channel_quantities.size() != channel_names.size()) return "every channel needs a quantity";
  if (!calibrations.empty() && calibrations.size() != channel_names.size()) {
    return "calibrations must be given per channel (or not at all)";
  }
  for (std::size_t c = 0; c < calibrations.size(); ++c) {
    if (calibrations[c] && !(std::isfinite(calibrations[c]->gain) && std::isfinite(calibrations[c]->offset))) {
      return "calibration of channel '" + channel_names[c] + "' has no gain/offset";
    }
  }
  if (auto e = parser.validate()) return "parser: " + *e;
  if (trigger.mode == TriggerOptions::Mode::threshold) {
    if (trigger.channel >= channel_names.size()) return "trigger channel out of range";
    if (!(trigger.threshold > 0)) return "trigger threshold must be > 0";
    if (!(trigger.baseline_s > 0)) return "trigger baseline must be > 0 s";
  }
  if (!(trigger.pre_trigger_s >= 0)) return "pre-trigger time must be >= 0 s";
  if (!(stop.duration_s >= 0)) return "duration must be >= 0 s";
  if (!(stop.end_of_flow_s >= 0)) return "end-of-flow time must be >= 0 s";
  if (stop.end_of_flow_s > 0 && (stop.channel >= channel_names.size() || !(stop.end_of_flow_tolerance > 0))) {
    return "end of flow needs a valid channel and a tolerance > 0";
  }
  if (!(silence_timeout_s > 0)) return "silence timeout must be > 0 s";
  if (!(flush_interval_s > 0 && flush_interval_s <= 1)) return "flush interval must be in (0, 1] s";
  if (!(status_interval_s > 0)) return "status interval must be > 0 s";
  return std::nullopt;
}

std::string format_status(const LiveStatus& s) {
  std::string out = fixed(s.elapsed_s, 1) + " s | " + std::to_string(s.frames) + " frames | " + fixed(s.rate_hz, 1) +
                    "/" + fixed(s.nominal_rate_hz, 0) + " Hz | drops " + std::to_string(s.drops) + " | crc " +
                    std::to_string(s.crc_errors);
  auto value = [&](const char* name, double v, const char* unit, int decimals) {
    out += std::string(" | ") + name + " " + (std::isnan(v) ? std::string("-") : fixed(v, decimals)) + " " +
           (s.calibrated ? unit : "counts");
  };
  value("F_b", s.basal_force, "N", s.calibrated ? 2 : 0);
  value("m", s.mass, "kg", s.calibrated ? 3 : 0);
  if (!s.triggered) out += " | waiting for trigger";
  return out;
}

Recorder::Recorder(RecorderOptions options) : options_(std::move(options)) {
  if (options_.parser.expected_channels == 0) options_.parser.expected_channels = options_.channel_names.size();
  if (options_.calibrations.empty()) options_.calibrations.resize(options_.channel_names.size());
  if (auto e = options_.validate()) throw ConfigError("acquire: " + *e);
  // A previous run, or the .partial of an interrupted one, is data: never replace it silently.
  if (!options_.overwrite) {
    for (const auto& p : {options_.output, results::partial_path_for(options_.output)}) {
      if (std::filesystem::exists(p)) {
        throw ConfigError("acquire: " + p.string() +
                          " exists (a previous or interrupted recording); choose another "
                          "name, move it away, or pass --overwrite");
      }
    }
  }
  if (options_.parser.expected_channels != options_.channel_names.size()) {
    throw ConfigError("acquire: the parser expects " + std::to_string(options_.parser.expected_channels) +
                      " channels, the recording names " + std::to_string(options_.channel_names.size()));
  }
}

RecordSummary Recorder::run(ByteSource& source, const std::atomic<bool>& stop,
                            const std::function<void(const LiveStatus&)>& on_status, const std::atomic<bool>* start) {
  if (options_.trigger.mode == TriggerOptions::Mode::external && start == nullptr) {
    throw ConfigError("acquire: an external trigger needs a start flag");
  }
  const RecorderOptions& o = options_;
  const std::size_t nch = o.channel_names.size();
  const double nominal = o.parser.nominal_rate_hz > 0 ? o.parser.nominal_rate_hz : 1000.0;
  const auto t_start = Clock::now();
  bool any_calibrated = false;
  for (const auto& c : o.calibrations) any_calibrated = any_calibrated || c.has_value();

  // The writer's layout and metadata, fixed before the first frame.
  results::StreamLayout layout;
  layout.nominal_rate_hz = nominal;
  layout.device = source.describe();
  layout.channel_names = o.channel_names;
  layout.channel_quantities = o.channel_quantities;
  results::Metadata metadata = o.metadata;
  for (std::size_t c = 0; c < nch; ++c) {
    const auto& cal = o.calibrations[c];
    layout.channel_units.push_back(cal ? cal->unit : units::count);
    layout.calibrated.push_back(cal.has_value());
    layout.calibration_ids.push_back(cal ? cal->id : "");
    if (cal) {
      const std::filesystem::path file =
          c < o.calibration_files.size() ? o.calibration_files[c] : std::filesystem::path{};
      auto ref = calibration_record::to_ref(*cal, file);
      ref.channel = o.channel_names[c];
      metadata.calibrations.push_back(std::move(ref));
    }
  }
  metadata.extra.set("trigger", o.trigger.mode == TriggerOptions::Mode::threshold  ? "threshold"
                                : o.trigger.mode == TriggerOptions::Mode::external ? "command"
                                                                                   : "immediate");

  Shared shared;
  shared.last_frame = t_start;
  std::atomic<bool> quit{false};
  std::thread reader([&] { reader_loop(source, o, shared, quit, start); });
  struct Joiner {
    std::thread& t;
    std::atomic<bool>& q;
    ~Joiner() {
      q = true;
      if (t.joinable()) t.join();
    }
  } joiner{reader, quit};

  std::unique_ptr<results::StreamWriter> writer;
  RecordSummary summary;
  bool triggered = false;
  std::int64_t first_time_us = 0;  // device time of the first written frame
  std::uint64_t first_index = 0;   // parser index of the first written frame
  std::int64_t trigger_time_us = 0;
  std::uint64_t received = 0;  // frames received so far (parser index of the next)
  std::uint64_t written = 0;
  std::int64_t last_time_us = 0;
  std::deque<Sample> pre;                // pre-trigger ring
  std::vector<ParserEvent> held_events;  // events before the trigger
  const auto pre_capacity = static_cast<std::size_t>(std::llround(o.trigger.pre_trigger_s * nominal));
  // Threshold trigger state.
  bool have_t0 = false;
  std::int64_t t0_us = 0;
  double baseline_sum = 0;
  std::uint64_t baseline_n = 0;
  bool baseline_done = false;
  double smooth_trigger = 0;
  // End-of-flow state: the smoothed mass sampled every 0.1 s over end_of_flow_s.
  double smooth_mass = not_given, mass_at_start = not_given;
  bool mass_has_risen = false;
  std::deque<std::pair<std::int64_t, double>> flow_window;
  std::int64_t next_window_us = 0;
  // Batch buffers.
  std::vector<double> b_time, b_values;
  std::vector<std::uint32_t> b_seq;
  std::vector<std::uint8_t> b_status;
  std::vector<std::int32_t> b_counts;
  LiveStatus status;
  status.nominal_rate_hz = nominal;
  status.calibrated = any_calibrated;
  auto last_flush = Clock::now(), last_status = Clock::now();
  std::uint64_t frames_at_last_status = 0;
  // The display's copy (options.live_feed): every frame handed to the loop, in device time since the
  // first one, and the state, published once per pass of the loop.
  std::vector<double> live_time, live_values;
  bool live_t0_set = false;
  std::int64_t live_t0_us = 0;
  LiveState live;
  auto last_rate = Clock::now();
  std::uint64_t frames_at_last_rate = 0;
  if (o.live_feed) {
    live.trigger = metadata.extra.get_text("trigger").value_or("");
    live.device = layout.device;
    live.file = results::partial_path_for(o.output).string();
    live.channel_names = o.channel_names;
    live.channel_units = layout.channel_units;
    live.nominal_rate_hz = nominal;
  }
  auto publish_live = [&](bool final) {
    if (!o.live_feed) return;
    live.phase = final ? RecordingPhase::ended : triggered ? RecordingPhase::recording : RecordingPhase::armed;
    live.frames_written = written;
    live.counters = summary.counters;
    if (const double dt = seconds_since(last_rate); dt >= 1.0) {
      live.rate_hz = static_cast<double>(summary.counters.frames - frames_at_last_rate) / dt;
      frames_at_last_rate = summary.counters.frames;
      last_rate = Clock::now();
    }
    if (triggered && written > 0) live.file_time_offset_s = static_cast<double>(first_time_us - live_t0_us) * 1e-6;
    o.live_feed->publish(live_time, live_values, nch, live, final);
    live_time.clear();
    live_values.clear();
  };
  std::optional<StopReason> reason;
  bool frames_done = false;  // duration or end of flow: later frames are not part of the run
  std::string message;

  auto value_of = [&](const Sample& s, std::size_t c) {
    const auto& cal = o.calibrations[c];
    return cal ? cal->apply(static_cast<double>(s.frame.counts[c])) : static_cast<double>(s.frame.counts[c]);
  };
  auto open_writer = [&] { writer = std::make_unique<results::StreamWriter>(o.output, metadata, layout); };
  auto to_event = [&](const ParserEvent& e) {
    results::Event ev;
    const auto index = static_cast<std::int64_t>(e.frame_index) - static_cast<std::int64_t>(first_index);
    ev.sample_index = index >= 0 ? index : -1;
    ev.time = e.time_us >= 0 ? static_cast<double>(e.time_us - first_time_us) * 1e-6 : not_given;
    ev.kind = e.kind;
    ev.count = e.count;
    ev.detail = index >= 0 ? e.detail : "(before the recorded window) " + e.detail;
    return ev;
  };
  auto write_sample = [&](const Sample& s) {
    if (written == 0) {
      first_time_us = s.time_us;
    }
    b_time.push_back(static_cast<double>(s.time_us - first_time_us) * 1e-6);
    b_seq.push_back(s.frame.sequence);
    b_status.push_back(s.frame.status);
    for (std::size_t c = 0; c < nch; ++c) {
      b_counts.push_back(s.frame.counts[c]);
      if (any_calibrated) b_values.push_back(o.calibrations[c] ? value_of(s, c) : not_given);
    }
    ++written;
  };
  auto push_batch = [&] {
    if (!writer || b_time.empty()) return;
    writer->append(b_time, b_seq, b_status, b_counts, b_values);
    b_time.clear();
    b_seq.clear();
    b_status.clear();
    b_counts.clear();
    b_values.clear();
  };
  auto fire_trigger = [&](const Sample& at, const std::string& why) {
    triggered = true;
    trigger_time_us = at.time_us;
    open_writer();
    first_index = received - pre.size();
    for (const auto& s : pre) write_sample(s);
    pre.clear();
    for (const auto& e : held_events) writer->append_event(to_event(e));
    held_events.clear();
    results::Event ev;
    ev.time = static_cast<double>(at.time_us - first_time_us) * 1e-6;
    ev.sample_index = static_cast<std::int64_t>(received - first_index);
    ev.kind = "trigger";
    ev.detail = why;
    writer->append_event(ev);
  };

  if (o.trigger.mode == TriggerOptions::Mode::immediate) {
    open_writer();
    triggered = true;
  }

  std::vector<Sample> samples;
  std::vector<ParserEvent> events;
  bool draining = false;
  while (true) {
    ParserCounters counters;
    bool ended = false, hangup = false, any_frame = false;
    ReadStatus end_status = ReadStatus::end;
    std::string end_message;
    Clock::time_point last_frame;
    std::uint64_t start_at = UINT64_MAX;
    {
      std::unique_lock lock(shared.mutex);
      if (!draining && shared.samples.empty() && !shared.ended) {
        shared.wake.wait_for(lock, std::chrono::milliseconds(20));
      }
      samples.swap(shared.samples);
      events.swap(shared.events);
      counters = shared.counters;
      ended = shared.ended;
      end_status = shared.end_status;
      end_message = shared.end_message;
      hangup = shared.hangup;
      last_frame = shared.last_frame;
      any_frame = shared.any_frame;
      start_at = shared.start_at;
    }
    summary.counters = counters;
    for (auto& e : events) {
      if (triggered) {
        writer->append_event(to_event(e));
      } else {
        held_events.push_back(std::move(e));
      }
    }
    events.clear();

    for (const Sample& s : samples) {
      if (frames_done) break;
      if (o.live_feed) {
        if (!live_t0_set) {
          live_t0_set = true;
          live_t0_us = s.time_us;
        }
        live_time.push_back(static_cast<double>(s.time_us - live_t0_us) * 1e-6);
        for (std::size_t c = 0; c < nch; ++c) live_values.push_back(value_of(s, c));
        ++live.frames_received;
      }
      last_time_us = s.time_us;
      status.basal_force = value_of(s, 0);
      if (nch > 1) status.mass = value_of(s, std::min<std::size_t>(o.stop.channel, nch - 1));
      if (!triggered) {
        const double m = value_of(s, o.trigger.channel);
        if (!have_t0) {
          have_t0 = true;
          t0_us = s.time_us;
        }
        bool fire = false;
        if (o.trigger.mode == TriggerOptions::Mode::external) {
          if (received >= start_at) {
            fire_trigger(s, "started on command");
            write_sample(s);
            ++received;
            continue;
          }
        } else if (!baseline_done) {
          baseline_sum += m;
          ++baseline_n;
          if (static_cast<double>(s.time_us - t0_us) * 1e-6 >= o.trigger.baseline_s) {
            baseline_done = true;
            smooth_trigger = baseline_sum / static_cast<double>(baseline_n);
          }
        } else {
          // 20 ms exponential smoothing: single grain impacts do not trigger.
          const double a = 1.0 - std::exp(-1.0 / (0.02 * nominal));
          smooth_trigger += a * (m - smooth_trigger);
          fire = smooth_trigger - baseline_sum / static_cast<double>(baseline_n) > o.trigger.threshold;
        }
        if (fire) {
          fire_trigger(s, "discharged mass rose " +
                              fixed(smooth_trigger - baseline_sum / static_cast<double>(baseline_n), 4) +
                              " above its baseline");
          write_sample(s);
        } else {
          pre.push_back(s);
          if (pre.size() > pre_capacity) pre.pop_front();
        }
        ++received;
        continue;
      }
      if (o.stop.duration_s > 0 &&
          static_cast<double>(s.time_us - trigger_time_us) * 1e-6 >= o.stop.duration_s - 0.5 / nominal) {
        reason = StopReason::duration;
        frames_done = true;
        if (o.live_feed) {  // not part of the run: not on the display either
          live_time.pop_back();
          live_values.resize(live_values.size() - nch);
          --live.frames_received;
        }
        message = "recorded " + fixed(o.stop.duration_s, 3) + " s";
        break;
      }
      write_sample(s);
      ++received;
      if (o.stop.end_of_flow_s > 0) {
        const double m = value_of(s, o.stop.channel);
        const double a = 1.0 - std::exp(-1.0 / (0.1 * nominal));  // 0.1 s smoothing
        smooth_mass = std::isnan(smooth_mass) ? m : smooth_mass + a * (m - smooth_mass);
        if (std::isnan(mass_at_start)) mass_at_start = m;
        if (std::abs(smooth_mass - mass_at_start) > 2 * o.stop.end_of_flow_tolerance) mass_has_risen = true;
        if (s.time_us >= next_window_us) {
          next_window_us = s.time_us + 100000;
          flow_window.emplace_back(s.time_us, smooth_mass);
          while (!flow_window.empty() &&
                 static_cast<double>(s.time_us - flow_window.front().first) * 1e-6 > o.stop.end_of_flow_s) {
            flow_window.pop_front();
          }
          if (mass_has_risen && flow_window.size() >= 2 &&
              static_cast<double>(s.time_us - flow_window.front().first) * 1e-6 >= o.stop.end_of_flow_s - 0.1) {
            double lo = flow_window.front().second, hi = lo;
            for (const auto& [t, v] : flow_window) {
              lo = std::min(lo, v);
              hi = std::max(hi, v);
            }
            if (hi - lo < o.stop.end_of_flow_tolerance) {
              reason = StopReason::end_of_flow;
              frames_done = true;
              message = "discharged mass steady within " + fixed(o.stop.end_of_flow_tolerance, 4) + " for " +
                        fixed(o.stop.end_of_flow_s, 1) + " s";
            }
          }
        }
      }
    }
    samples.clear();
    push_batch();
    publish_live(false);
    if (draining) break;

    if (!reason) {
      if (stop.load()) {
        reason = StopReason::interrupted;
        message = "stopped on request";
      } else if (ended) {
        reason = end_status == ReadStatus::error ? StopReason::device_error : StopReason::end_of_input;
        message = end_message.empty() ? "end of input" : end_message;
      } else {
        const double silent = seconds_since(any_frame ? last_frame : t_start);
        if (silent > o.silence_timeout_s) {
          reason = StopReason::device_silent;
          std::uint64_t bytes;
          {
            std::lock_guard lock(shared.mutex);
            bytes = shared.bytes;
          }
          message = "no valid frame from " + layout.device + " for " + fixed(silent, 1) + " s" +
                    (hangup      ? " (the line hung up: unplugged?)"
                     : any_frame ? " (unplugged or powered off?)"
                     : bytes > 0 ? " (" + std::to_string(bytes) + " bytes but no frame: wrong baud rate or format?)"
                                 : " (nothing received: wrong port, or the device is off?)");
        }
      }
    }
    if (writer && seconds_since(last_flush) >= o.flush_interval_s) {
      writer->flush();
      last_flush = Clock::now();
    }
    if (on_status && seconds_since(last_status) >= o.status_interval_s) {
      const double dt = seconds_since(last_status);
      status.elapsed_s = seconds_since(t_start);
      status.frames = triggered ? written : pre.size();
      status.rate_hz = static_cast<double>(counters.frames - frames_at_last_status) / dt;
      frames_at_last_status = counters.frames;
      status.drops = counters.frames_missing + counters.truncated_frames + counters.crc_errors;
      status.crc_errors = counters.crc_errors;
      status.triggered = triggered;
      on_status(status);
      last_status = Clock::now();
    }
    if (reason) {
      if (*reason == StopReason::interrupted || *reason == StopReason::end_of_input) {
        // Keep what the reader already holds: one more pass after it stops.
        quit = true;
        if (reader.joinable()) reader.join();
        draining = true;
        continue;
      }
      break;
    }
  }
  quit = true;
  if (reader.joinable()) reader.join();
  {
    std::lock_guard lock(shared.mutex);
    summary.counters = shared.counters;
    if (writer) {
      for (const auto& e : shared.events) writer->append_event(to_event(e));
    }
  }

  summary.reason = *reason;
  summary.message = message;
  summary.triggered = triggered;
  summary.frames_written = written;
  summary.elapsed_s = seconds_since(t_start);
  summary.device_time_s = written > 0 ? static_cast<double>(last_time_us - first_time_us) * 1e-6 : 0;
  summary.measured_rate_hz = summary.device_time_s > 0 ? static_cast<double>(written - 1) / summary.device_time_s : 0;
  if (writer) {
    results::Event ev;
    ev.time = summary.device_time_s;
    ev.sample_index = static_cast<std::int64_t>(written);
    ev.kind = "stop";
    ev.count = 0;
    ev.detail = to_string(*reason) + ": " + message;
    writer->append_event(ev);
    writer->close();
    summary.file = o.output;
  } else {
    summary.message += " (not triggered: nothing recorded)";
  }
  if (o.live_feed) {
    live.file = summary.file.string();
    live.stop_reason = to_string(summary.reason);
    live.stop_message = summary.message;
    publish_live(true);
  }
  return summary;
}

}  // namespace silo::acquisition
