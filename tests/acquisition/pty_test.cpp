// The real serial path end to end: a pseudo-terminal pair, an emitter thread on the master side,
// `silo acquire --port <slave>` as a separate process on the other, and the file checked frame by
// frame. Faults: garbage, bit flips, truncated frames, a skipped range, the emitter vanishing
// mid-run, and the recorder killed with SIGKILL (the .partial file must hold everything flushed).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <pty.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include "pty_pair.hpp"
#include "silo/acquisition/parser.hpp"
#include "silo/acquisition/protocol.hpp"
#include "silo/acquisition/simulated_device.hpp"
#include "silo/core/calibration_record.hpp"
#include "silo/core/results.hpp"
#include "test_util.hpp"

extern char** environ;

namespace fs = std::filesystem;
namespace sa = silo::acquisition;
namespace sr = silo::results;
using namespace std::chrono_literals;

namespace {

sa::Frame make_frame(std::uint32_t seq, double rate_hz) {
  sa::Frame f;
  f.sequence = seq;
  f.t_us = static_cast<std::uint32_t>(std::llround(seq * 1e6 / rate_hz));
  f.channels = 2;
  f.counts[0] = static_cast<std::int32_t>((seq * 2654435761u) % 16000000u) - 8000000;
  f.counts[1] = static_cast<std::int32_t>(seq) * 3 - 100000;
  return f;
}

using Pty = PtyPair;

struct Child {
  pid_t pid = -1;
  fs::path out, err;
};

Child spawn_acquire(const fs::path& dir, const std::vector<std::string>& args) {
  Child c;
  c.out = dir / "stdout.txt";
  c.err = dir / "stderr.txt";
  std::vector<std::string> argv_s = {SILO_CLI, "acquire"};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, c.out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, c.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (posix_spawn(&c.pid, SILO_CLI, &fa, nullptr, argv.data(), environ) != 0) c.pid = -1;
  posix_spawn_file_actions_destroy(&fa);
  return c;
}

// Exit code, or 128 + signal; -1 on timeout (the child is then killed).
int wait_child(const Child& c, std::chrono::milliseconds timeout = 20s) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    int status = 0;
    const pid_t r = ::waitpid(c.pid, &status, WNOHANG);
    if (r == c.pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(10ms);
  }
  ::kill(c.pid, SIGKILL);
  ::waitpid(c.pid, nullptr, 0);
  return -1;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The recorder opens the port before it creates the .partial file; only then may frames flow
// (opening flushes what the line discipline held).
bool wait_for_file(const fs::path& p, std::chrono::milliseconds timeout = 10s) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    if (fs::exists(p)) return true;
    std::this_thread::sleep_for(5ms);
  }
  return false;
}

// Emits frames [0, n) at `rate_hz` (paced in 1 ms slots), through `faults`.
void emit(const Pty& pty, std::uint32_t n, double rate_hz, sa::FaultInjector& faults, std::vector<std::uint8_t>* sent,
          std::size_t cut_last_frame_at = 0, std::uint32_t first = 0) {
  const auto start = std::chrono::steady_clock::now() - std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                            std::chrono::duration<double>(first / rate_hz));
  std::vector<std::uint8_t> bytes;
  std::uint32_t next = first;
  while (next < n) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const auto due = std::min<std::uint32_t>(n, static_cast<std::uint32_t>(elapsed * rate_hz) + 1);
    bytes.clear();
    for (; next < due; ++next) faults.emit(make_frame(next, rate_hz), bytes);
    if (!pty.write_all(bytes)) return;
    if (sent) sent->insert(sent->end(), bytes.begin(), bytes.end());
    std::this_thread::sleep_for(1ms);
  }
  if (cut_last_frame_at > 0) {
    // Half of one more frame, as when the cable is pulled mid-frame.
    bytes.clear();
    sa::encode_frame(make_frame(n, rate_hz), bytes);
    bytes.resize(cut_last_frame_at);
    pty.write_all(bytes);
    if (sent) sent->insert(sent->end(), bytes.begin(), bytes.end());
  }
}

const sr::RawChannel& channel(const sr::Run& run, const char* name) {
  const auto* c = run.raw->find(name);
  if (!c) throw std::runtime_error(std::string("no channel ") + name);
  return *c;
}

// Every frame in the file is the frame that was sent with that sequence number, at its time.
void expect_frames_match(const sr::Run& run, double rate_hz) {
  const auto& fb = channel(run, "basal_force");
  const auto& m = channel(run, "discharged_mass");
  ASSERT_FALSE(run.raw->sequence.empty());
  const double t0 = make_frame(run.raw->sequence.front(), rate_hz).t_us * 1e-6;
  for (std::size_t i = 0; i < run.raw->frames(); ++i) {
    const auto ref = make_frame(run.raw->sequence[i], rate_hz);
    ASSERT_EQ(fb.counts[i], ref.counts[0]) << "frame " << i;
    ASSERT_EQ(m.counts[i], ref.counts[1]) << "frame " << i;
    ASSERT_NEAR(run.raw->time[i], ref.t_us * 1e-6 - t0, 1e-9) << "frame " << i;
  }
}

std::size_t count_kind(const sr::Run& run, const std::string& kind) {
  std::size_t n = 0;
  for (const auto& e : run.events) n += e.kind == kind;
  return n;
}

}  // namespace

TEST(Pty, OneKilohertzEndToEndFrameByFrame) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  const fs::path out = dir / "run.h5";
  Pty pty;
  auto child = spawn_acquire(
      dir, {"--port", pty.name, "-o", out.string(), "--silence-timeout", "2", "--quiet", "--material", "peas"});
  ASSERT_GT(child.pid, 0);
  ASSERT_TRUE(wait_for_file(sr::partial_path_for(out))) << slurp(child.err);
  sa::FaultInjector clean;
  emit(pty, 1000, 1000, clean, nullptr);
  // Another process (this one) reads the growing file meanwhile (SWMR): flushed every 0.5 s.
  std::this_thread::sleep_for(700ms);
  {
    const auto live = sr::read(sr::partial_path_for(out));
    EXPECT_EQ(live.raw->frames(), 1000u);
    expect_frames_match(live, 1000);
  }
  emit(pty, 2000, 1000, clean, nullptr, 0, 1000);
  std::this_thread::sleep_for(300ms);
  ::kill(child.pid, SIGINT);  // Ctrl-C: a clean stop
  EXPECT_EQ(wait_child(child), 0) << slurp(child.err);
  ASSERT_TRUE(fs::exists(out));
  EXPECT_FALSE(fs::exists(sr::partial_path_for(out)));
  const auto run = sr::read(out);
  ASSERT_EQ(run.raw->frames(), 2000u);
  for (std::uint32_t i = 0; i < 2000; ++i) ASSERT_EQ(run.raw->sequence[i], i);
  expect_frames_match(run, 1000);
  EXPECT_EQ(count_kind(run, "sequence_gap") + count_kind(run, "crc_error"), 0u);
  EXPECT_EQ(run.metadata.material, "peas");
  EXPECT_NE(run.raw->device.find(pty.name), std::string::npos);
}

TEST(Pty, InjectedFaultsAreCountedAndNothingElseIsLost) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  const fs::path out = dir / "run.h5";
  Pty pty;
  auto child = spawn_acquire(dir, {"--port", pty.name, "-o", out.string(), "--rate", "5000", "--quiet"});
  ASSERT_TRUE(wait_for_file(sr::partial_path_for(out))) << slurp(child.err);
  sa::FaultOptions fo;
  fo.garbage_probability = 0.003;
  fo.bitflip_probability = 0.003;
  fo.truncate_probability = 0.003;
  fo.skip_from = 4000;
  fo.skip_count = 321;
  sa::FaultInjector faults(fo);
  std::vector<std::uint8_t> sent;
  emit(pty, 10000, 5000, faults, &sent);
  // One clean frame after the last, so that the last one is known to be complete.
  std::vector<std::uint8_t> tail;
  sa::encode_frame(make_frame(10000, 5000), tail);
  ASSERT_TRUE(pty.write_all(tail));
  sent.insert(sent.end(), tail.begin(), tail.end());
  std::this_thread::sleep_for(300ms);
  ::kill(child.pid, SIGINT);
  EXPECT_EQ(wait_child(child), 0) << slurp(child.err);
  const auto run = sr::read(out);

  // The same bytes through the parser in one piece: what the file must hold, exactly.
  sa::ParserOptions po;
  po.expected_channels = 2;
  po.nominal_rate_hz = 5000;
  const auto ref = sa::parse_bytes(sent, po);
  ASSERT_EQ(run.raw->frames(), ref.samples.size());
  for (std::size_t i = 0; i < ref.samples.size(); ++i) ASSERT_EQ(run.raw->sequence[i], ref.samples[i].frame.sequence);
  expect_frames_match(run, 5000);
  const auto& t = faults.tally();
  EXPECT_GT(t.bitflips, 10u);
  EXPECT_GT(t.truncations, 10u);
  EXPECT_GT(t.garbage_bursts, 10u);
  EXPECT_EQ(t.skipped, 321u);
  EXPECT_EQ(count_kind(run, "crc_error"), ref.counters.crc_errors);
  EXPECT_EQ(count_kind(run, "truncated_frame"), ref.counters.truncated_frames);
  EXPECT_EQ(count_kind(run, "resync"), ref.counters.resyncs);
  EXPECT_EQ(count_kind(run, "sequence_gap"), ref.counters.sequence_gaps);
  // Lost frames: exactly the damaged and skipped ones (a garbage burst may rarely swallow one more).
  const double lost = 10001.0 - static_cast<double>(run.raw->frames());
  EXPECT_NEAR(lost, static_cast<double>(t.bitflips + t.truncations + t.skipped), 3.0);
  bool skipped_logged = false;
  for (const auto& e : run.events) skipped_logged |= e.kind == "sequence_gap" && e.count >= 321;
  EXPECT_TRUE(skipped_logged);
}

TEST(Pty, EmitterKilledMidRunLeavesACompleteFileAndExitCode3) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  const fs::path out = dir / "run.h5";
  Pty pty;
  auto child = spawn_acquire(dir, {"--port", pty.name, "-o", out.string(), "--silence-timeout", "0.5", "--quiet"});
  ASSERT_TRUE(wait_for_file(sr::partial_path_for(out))) << slurp(child.err);
  sa::FaultInjector clean;
  emit(pty, 1500, 1000, clean, nullptr, 9);  // ...and the cable is pulled 9 bytes into frame 1500
  // Let the recorder drain the pty first: a hangup flushes the kernel's unread input queue, which
  // would lose the last frames at random (a real device's bytes are on the wire long before).
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  pty.close_master();
  const int code = wait_child(child);
  EXPECT_EQ(code, 3) << slurp(child.err);
  const std::string err = slurp(child.err);
  EXPECT_NE(err.find("silo: error: no valid frame from serial " + pty.name), std::string::npos) << err;
  EXPECT_NE(err.find("hung up"), std::string::npos) << err;
  ASSERT_TRUE(fs::exists(out)) << "closed cleanly under its final name";
  const auto run = sr::read(out);
  ASSERT_EQ(run.raw->frames(), 1500u);  // everything received
  EXPECT_EQ(run.raw->sequence.back(), 1499u);
  expect_frames_match(run, 1000);
  bool stop_logged = false;
  for (const auto& e : run.events) stop_logged |= e.kind == "stop" && e.detail.find("device_silent") == 0;
  EXPECT_TRUE(stop_logged);
}

TEST(Pty, RecorderKilledWithSigkillLeavesAReadablePartialFile) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  const fs::path out = dir / "run.h5";
  Pty pty;
  auto child = spawn_acquire(dir, {"--port", pty.name, "-o", out.string(), "--flush-interval", "0.2", "--quiet"});
  ASSERT_TRUE(wait_for_file(sr::partial_path_for(out))) << slurp(child.err);
  sa::FaultInjector clean;
  emit(pty, 1500, 1000, clean, nullptr);
  std::this_thread::sleep_for(500ms);  // more than two flush intervals after the last frame
  ::kill(child.pid, SIGKILL);
  EXPECT_EQ(wait_child(child), 128 + SIGKILL);
  EXPECT_FALSE(fs::exists(out));
  const fs::path partial = sr::partial_path_for(out);
  ASSERT_TRUE(fs::exists(partial));
  const auto summary = sr::summarize(partial);
  EXPECT_TRUE(summary.partial);
  const auto run = sr::read(partial);
  // Flushed 0.5 s after the last frame: all of them are in.
  ASSERT_EQ(run.raw->frames(), 1500u);
  for (std::uint32_t i = 0; i < 1500; ++i) ASSERT_EQ(run.raw->sequence[i], i);
  expect_frames_match(run, 1000);
}

TEST(Pty, SigkillMidStreamKeepsAPrefixUpToTheLastFlush) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  const fs::path out = dir / "run.h5";
  Pty pty;
  auto child = spawn_acquire(dir, {"--port", pty.name, "-o", out.string(), "--flush-interval", "0.25", "--quiet"});
  ASSERT_TRUE(wait_for_file(sr::partial_path_for(out))) << slurp(child.err);
  std::atomic<bool> done{false};
  std::thread emitter([&] {
    sa::FaultInjector clean;
    emit(pty, 3000, 1000, clean, nullptr);
    done = true;
  });
  std::this_thread::sleep_for(1500ms);
  ::kill(child.pid, SIGKILL);  // while frames are still flowing
  wait_child(child);
  // Nobody reads the slave any more: drain it so that the emitter is not blocked.
  ::fcntl(pty.slave, F_SETFL, O_NONBLOCK);
  std::uint8_t sink[4096];
  while (!done) {
    if (::read(pty.slave, sink, sizeof sink) <= 0) std::this_thread::sleep_for(1ms);
  }
  emitter.join();
  const auto run = sr::read(sr::partial_path_for(out));
  // Killed 1.5 s in with a flush every 0.25 s: at least ~1.1 s of frames, all of them a clean prefix.
  EXPECT_GT(run.raw->frames(), 1000u);
  EXPECT_LT(run.raw->frames(), 1600u);
  for (std::uint32_t i = 0; i < run.raw->frames(); ++i) ASSERT_EQ(run.raw->sequence[i], i);
  expect_frames_match(run, 1000);
}

TEST(Pty, AsciiLinesWithCalibrationFiles) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  // Two load-cell records, as `silo calibrate` would write them.
  silo::calibration_record::LoadCell basal;
  basal.id = "basal-test-a";
  basal.channel = "basal_force";
  basal.date = "2026-12-13";
  basal.quantity = "force";
  basal.unit = "N";
  basal.gain = 2.5e-5;
  basal.offset = -0.125;
  basal.gain_se = 1e-8;
  basal.offset_se = 1e-3;
  basal.points = 5;
  auto scale = basal;
  scale.id = "scale-test-b";
  scale.channel = "discharged_mass";
  scale.quantity = "mass";
  scale.unit = "kg";
  scale.gain = 1e-6;
  scale.offset = 0.01;
  silo::calibration_record::write(dir / "basal.toml", basal);
  silo::calibration_record::write(dir / "scale.toml", scale);

  const fs::path out = dir / "ascii.h5";
  Pty pty;
  auto child =
      spawn_acquire(dir, {"--port", pty.name, "--format", "ascii", "-o", out.string(), "--quiet", "--calibration",
                          (dir / "basal.toml").string(), "--calibration", (dir / "scale.toml").string()});
  ASSERT_TRUE(wait_for_file(sr::partial_path_for(out))) << slurp(child.err);
  std::vector<std::uint8_t> bytes;
  const std::string banner = "# silo_ads1220 ascii mode\r\n";
  bytes.insert(bytes.end(), banner.begin(), banner.end());
  for (std::uint32_t i = 0; i < 500; ++i) {
    if (i == 250) {
      const std::string junk = "251,2510X0,1,2\n";  // a corrupted line
      bytes.insert(bytes.end(), junk.begin(), junk.end());
      continue;
    }
    sa::encode_line(make_frame(i, 1000), bytes);
  }
  ASSERT_TRUE(pty.write_all(bytes));
  std::this_thread::sleep_for(300ms);
  ::kill(child.pid, SIGINT);
  ASSERT_EQ(wait_child(child), 0) << slurp(child.err);
  const auto run = sr::read(out);
  ASSERT_EQ(run.raw->frames(), 499u);
  expect_frames_match(run, 1000);
  EXPECT_EQ(count_kind(run, "malformed_line"), 1u);
  EXPECT_EQ(count_kind(run, "sequence_gap"), 1u);
  const auto& fb = channel(run, "basal_force");
  const auto& m = channel(run, "discharged_mass");
  EXPECT_EQ(fb.calibration_id, "basal-test-a");
  EXPECT_EQ(m.calibration_id, "scale-test-b");
  EXPECT_EQ(fb.unit, "N");
  for (std::size_t i = 0; i < run.raw->frames(); ++i) {
    ASSERT_DOUBLE_EQ(fb.values[i], 2.5e-5 * fb.counts[i] - 0.125);
    ASSERT_DOUBLE_EQ(m.values[i], 1e-6 * m.counts[i] + 0.01);
  }
  ASSERT_EQ(run.metadata.calibrations.size(), 2u);
  EXPECT_EQ(run.metadata.calibrations[0].id, "basal-test-a");
}
