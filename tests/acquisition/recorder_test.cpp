// The recorder on the simulated rig and on replays: every frame in the file is compared with an
// independent regeneration of the rig (same seed); trigger, stops, watchdog and events.
#include "silo/acquisition/recorder.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <thread>

#include "silo/acquisition/simulated_device.hpp"
#include "silo/core/error.hpp"
#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
namespace sa = silo::acquisition;
namespace sr = silo::results;

namespace {
// One folder for the whole test program, removed at exit.
fs::path temp_dir() {
  static TempDir dir;
  return dir.path;
}

sa::SimulationOptions fast_sim(double duration_s) {
  sa::SimulationOptions s;
  s.realtime = false;
  s.duration_s = duration_s;
  s.seed = 42;
  return s;
}

sa::RecorderOptions recorder_options(const fs::path& out, const sa::SimulationOptions& sim) {
  sa::RecorderOptions o;
  o.output = out;
  o.metadata.material = "peas";
  o.metadata.operator_name = "test";
  sa::SimulatedRig rig(sim);
  o.calibrations = {rig.basal_calibration(), rig.scale_calibration()};
  return o;
}

std::size_t count_kind(const sr::Run& run, const std::string& kind) {
  std::size_t n = 0;
  for (const auto& e : run.events) n += e.kind == kind;
  return n;
}
}  // namespace

TEST(Recorder, SimulatedDischargeFrameByFrame) {
  const auto sim = fast_sim(6.0);
  const fs::path out = temp_dir() / "sim.h5";
  sa::Recorder rec(recorder_options(out, sim));
  auto src = sa::open_simulated(sim);
  std::atomic<bool> stop{false};
  const auto summary = rec.run(*src, stop);
  EXPECT_EQ(summary.reason, sa::StopReason::end_of_input);
  EXPECT_EQ(summary.frames_written, 6000u);
  EXPECT_EQ(summary.counters.losses(), 0u);
  ASSERT_TRUE(fs::exists(out));
  EXPECT_FALSE(fs::exists(sr::partial_path_for(out)));

  const sr::Run run = sr::read(out);
  ASSERT_TRUE(run.raw);
  const auto& raw = *run.raw;
  ASSERT_EQ(raw.frames(), 6000u);
  const auto* fb = raw.find("basal_force");
  const auto* m = raw.find("discharged_mass");
  ASSERT_TRUE(fb && m);
  EXPECT_EQ(m->calibration_id, "simulated-discharged_mass");
  sa::SimulatedRig rig(sim);  // independent regeneration
  const auto cal = rig.scale_calibration();
  for (std::size_t i = 0; i < 6000; ++i) {
    const sa::Frame f = rig.next();
    ASSERT_EQ(raw.sequence[i], f.sequence);
    ASSERT_EQ(fb->counts[i], f.counts[0]) << i;
    ASSERT_EQ(m->counts[i], f.counts[1]) << i;
    ASSERT_NEAR(raw.time[i], static_cast<double>(i) * 1e-3, 1e-9);
    ASSERT_DOUBLE_EQ(m->values[i], cal.apply(f.counts[1]));
  }
  // Physics of the simulation: 0.25 kg/s from t_open = 2 s, landing v/g = 0.2 s later, plus the
  // momentum flux of the impacts W v / g. Tolerance: 3 sd of the Poisson count of landed grains.
  double late = 0;
  for (std::size_t i = 5900; i < 6000; ++i) late += m->values[i] / 100.0;
  EXPECT_NEAR(late, 0.25 * (5.95 - 2.0 - 2.0 / 9.80665) + 0.25 * 2.0 / 9.80665, 0.045);
  EXPECT_EQ(run.metadata.material, "peas");
  ASSERT_EQ(run.metadata.calibrations.size(), 2u);
  EXPECT_EQ(count_kind(run, "stop"), 1u);
}

TEST(Recorder, ThresholdTriggerKeepsPreTriggerFrames) {
  const auto sim = fast_sim(4.0);
  const fs::path out = temp_dir() / "trig.h5";
  auto o = recorder_options(out, sim);
  o.trigger.mode = sa::TriggerOptions::Mode::threshold;
  o.trigger.threshold = 0.01;  // kg
  o.trigger.pre_trigger_s = 0.5;
  sa::Recorder rec(o);
  auto src = sa::open_simulated(sim);
  std::atomic<bool> stop{false};
  const auto summary = rec.run(*src, stop);
  ASSERT_TRUE(summary.triggered);
  const sr::Run run = sr::read(out);
  ASSERT_EQ(count_kind(run, "trigger"), 1u);
  const sr::Event* trig = nullptr;
  for (const auto& e : run.events)
    if (e.kind == "trigger") trig = &e;
  EXPECT_EQ(trig->sample_index, 500);  // 0.5 s of pre-trigger frames at 1 kHz
  const std::uint32_t trigger_seq = run.raw->sequence[500];
  // The grains reach the scale at t_open + v/g = 2.204 s; 10 g need a further ~40 ms + smoothing.
  EXPECT_GT(trigger_seq, 2204u);
  EXPECT_LT(trigger_seq, 2350u);
  EXPECT_EQ(run.raw->sequence.front(), trigger_seq - 500);
  EXPECT_EQ(run.raw->sequence.back(), 3999u);
  EXPECT_NEAR(trig->time, 0.5, 1e-9);
}

TEST(Recorder, EndOfFlowAndDuration) {
  auto sim = fast_sim(20.0);
  sim.discharge.silo_mass = 0.5;  // empty at t = 2 + 2 s
  const fs::path out = temp_dir() / "eof.h5";
  auto o = recorder_options(out, sim);
  o.stop.end_of_flow_s = 1.0;
  o.stop.end_of_flow_tolerance = 0.005;
  {
    sa::Recorder rec(o);
    auto src = sa::open_simulated(sim);
    std::atomic<bool> stop{false};
    const auto s = rec.run(*src, stop);
    EXPECT_EQ(s.reason, sa::StopReason::end_of_flow) << s.message;
    // Empty at 4.0 s, landed by 4.2 s, then 1 s steady (+0.1 s smoothing and window steps).
    EXPECT_GT(s.device_time_s, 5.0);
    EXPECT_LT(s.device_time_s, 5.8);
  }
  o.stop = {};
  o.stop.duration_s = 1.5;
  EXPECT_THROW(sa::Recorder{o}, silo::ConfigError);  // the first run is not replaced silently
  o.overwrite = true;
  {
    sa::Recorder rec(o);
    auto src = sa::open_simulated(sim);
    std::atomic<bool> stop{false};
    const auto s = rec.run(*src, stop);
    EXPECT_EQ(s.reason, sa::StopReason::duration);
    EXPECT_EQ(s.frames_written, 1500u);
  }
}

TEST(Recorder, WatchdogClosesTheFileWhenTheDeviceGoesSilent) {
  auto sim = fast_sim(1.0);
  sim.silent_after_duration = true;
  const fs::path out = temp_dir() / "silent.h5";
  auto o = recorder_options(out, sim);
  o.silence_timeout_s = 0.3;
  sa::Recorder rec(o);
  auto src = sa::open_simulated(sim);
  std::atomic<bool> stop{false};
  const auto s = rec.run(*src, stop);
  EXPECT_EQ(s.reason, sa::StopReason::device_silent);
  EXPECT_NE(s.message.find("no valid frame"), std::string::npos) << s.message;
  const sr::Run run = sr::read(out);
  EXPECT_EQ(run.raw->frames(), 1000u);
}

TEST(Recorder, FaultsBecomeEventsWithFramePositions) {
  const auto sim = fast_sim(5.0);
  sa::FaultOptions faults;
  faults.bitflip_probability = 0.002;
  faults.garbage_probability = 0.002;
  faults.skip_from = 3000;
  faults.skip_count = 250;
  const fs::path out = temp_dir() / "faults.h5";
  sa::Recorder rec(recorder_options(out, sim));
  auto src = sa::open_simulated(sim, faults);
  std::atomic<bool> stop{false};
  const auto s = rec.run(*src, stop);
  const sr::Run run = sr::read(out);
  EXPECT_EQ(count_kind(run, "sequence_gap"), s.counters.sequence_gaps);
  EXPECT_EQ(count_kind(run, "crc_error"), s.counters.crc_errors);
  EXPECT_EQ(count_kind(run, "resync"), s.counters.resyncs);
  EXPECT_GT(s.counters.crc_errors, 0u);
  EXPECT_EQ(run.raw->frames() + s.counters.frames_missing, 5000u);
  // The skipped range is logged where it happened.
  bool found = false;
  for (const auto& e : run.events) {
    if (e.kind == "sequence_gap" && e.count == 250) {
      found = true;
      EXPECT_EQ(run.raw->sequence[static_cast<std::size_t>(e.sample_index)], 3250u);
      EXPECT_EQ(run.raw->sequence[static_cast<std::size_t>(e.sample_index) - 1], 2999u);
    }
  }
  EXPECT_TRUE(found);
}

TEST(Recorder, ReplayOfARawLogGivesTheSameFrames) {
  const auto sim = fast_sim(2.0);
  const fs::path dir = temp_dir();
  auto o = recorder_options(dir / "live.h5", sim);
  o.raw_log = dir / "live.bin";
  std::atomic<bool> stop{false};
  {
    sa::Recorder rec(o);
    auto src = sa::open_simulated(sim);
    rec.run(*src, stop);
  }
  auto o2 = recorder_options(dir / "replay.h5", sim);
  sa::Recorder rec2(o2);
  auto replay = sa::open_replay(o.raw_log);
  const auto s = rec2.run(*replay, stop);
  EXPECT_EQ(s.reason, sa::StopReason::end_of_input);
  const auto a = sr::read(dir / "live.h5"), b = sr::read(dir / "replay.h5");
  EXPECT_EQ(a.raw->sequence, b.raw->sequence);
  EXPECT_EQ(a.raw->channels[1].counts, b.raw->channels[1].counts);
  EXPECT_EQ(b.raw->frames(), 2000u);
}

TEST(Recorder, InvalidOptionsAreConfigErrors) {
  sa::RecorderOptions o;
  EXPECT_THROW(sa::Recorder{o}, silo::ConfigError);  // no output
  o.output = "x.h5";
  o.flush_interval_s = 5;
  EXPECT_THROW(sa::Recorder{o}, silo::ConfigError);
}

TEST(Recorder, StatusLine) {
  sa::LiveStatus s;
  s.elapsed_s = 12.34;
  s.frames = 12301;
  s.rate_hz = 1000.1;
  s.nominal_rate_hz = 1000;
  s.basal_force = 12.345;
  s.mass = 0.5321;
  s.calibrated = true;
  s.triggered = true;
  EXPECT_EQ(sa::format_status(s),
            "12.3 s | 12301 frames | 1000.1/1000 Hz | drops 0 | crc 0 | F_b 12.35 N | m 0.532 kg");
}

namespace {
// Hands out a byte stream in small pieces and raises `start` once `at` bytes have gone out.
class StartingSource : public sa::ByteSource {
 public:
  StartingSource(std::vector<std::uint8_t> bytes, std::size_t at, std::atomic<bool>& start)
      : bytes_(std::move(bytes)), at_(at), start_(start) {}
  sa::ReadResult read(std::span<std::uint8_t> buf, std::chrono::milliseconds) override {
    if (pos_ >= bytes_.size()) return {sa::ReadStatus::end, 0, "end"};
    if (pos_ >= at_ && !start_) start_ = true;  // the operator presses Enter now
    const std::size_t n = std::min<std::size_t>({buf.size(), 200, bytes_.size() - pos_});
    std::copy_n(bytes_.begin() + static_cast<std::ptrdiff_t>(pos_), n, buf.begin());
    pos_ += n;
    return {sa::ReadStatus::data, n, {}};
  }
  std::string describe() const override { return "test stream"; }

 private:
  std::vector<std::uint8_t> bytes_;
  std::size_t pos_ = 0, at_;
  std::atomic<bool>& start_;
};
}  // namespace

TEST(Recorder, StartOnCommandKeepsThePreTriggerBuffer) {
  std::vector<std::uint8_t> bytes;
  sa::SimulatedRig rig(fast_sim(3.0));
  for (int i = 0; i < 3000; ++i) sa::encode_frame(rig.next(), bytes);
  std::atomic<bool> start{false}, stop{false};
  StartingSource src(bytes, 1500 * 20, start);
  const fs::path out = temp_dir() / "command.h5";
  auto o = recorder_options(out, fast_sim(3.0));
  o.trigger.mode = sa::TriggerOptions::Mode::external;
  o.trigger.pre_trigger_s = 0.25;
  sa::Recorder rec(o);
  EXPECT_THROW(rec.run(src, stop), silo::ConfigError);  // no start flag
  const auto s = rec.run(src, stop, {}, &start);
  ASSERT_TRUE(s.triggered);
  const auto run = sr::read(out);
  const sr::Event* trig = nullptr;
  for (const auto& e : run.events)
    if (e.kind == "trigger") trig = &e;
  ASSERT_TRUE(trig);
  EXPECT_EQ(trig->sample_index, 250);
  const std::uint32_t at = run.raw->sequence[250];
  EXPECT_EQ(at, 1500u);  // the flag went up as frame 1500 was handed out: not earlier frames already queued
  EXPECT_EQ(run.raw->sequence.front(), at - 250);
  EXPECT_EQ(run.raw->sequence.back(), 2999u);
}
