// Load-cell calibration read live: the settle detection and averaging on a simulated bench with a
// known gain and offset, through a pseudo-terminal (the serial path), and `silo calibrate load-cell
// --simulate` end to end, whose record must equal the CSV path's fit of the points it saved.
#include "silo/calibration/live_load_cell.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <pty.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <thread>

#include "calibration_test_util.hpp"
#include "silo/calibration/load_cell.hpp"
#include "silo/core/calibration_record.hpp"
#include "silo/core/error.hpp"

namespace silo::calibration {
namespace {

namespace fs = std::filesystem;
namespace acq = silo::acquisition;
using namespace std::chrono_literals;

const std::vector<double> cycle = {0, 0.2, 0.5, 1, 0.5, 0.2, 0};

SettleOptions quick_settle() {
  SettleOptions s;
  s.window_s = 0.3;
  s.samples = 500;
  s.timeout_s = 10;
  return s;
}

BenchOptions bench_options() {
  BenchOptions b;
  b.gain = 2.5e-5;  // N/count
  b.offset = -0.2;  // N
  b.speed = 25;     // paced, 25 times faster than real time
  return b;
}

LoadCellFitOptions fit_options() {
  LoadCellFitOptions o;
  o.id = "live";
  o.channel = "basal_force";
  o.date = "2026-12-13";
  return o;
}

// The simulated operator places each mass on the go-ahead.
GoAhead placing(SimulatedBench& bench, std::vector<std::string>* prompts = nullptr) {
  return [&bench, prompts](double m, const std::string& prompt) {
    if (prompts) prompts->push_back(prompt);
    bench.place(m);
    return true;
  };
}

TEST(LiveLoadCell, RecoversTheBenchGainAndOffsetWithinTheReportedUncertainty) {
  // Several seeds: the true line within 3 reported sigma every time (Student t, 5 dof: 97 %), and the
  // settled readings within a few counts of the bench's noise-free level.
  int within_1sigma = 0;
  const int draws = 4;
  for (int seed = 1; seed <= draws; ++seed) {
    auto bo = bench_options();
    bo.seed = static_cast<std::uint64_t>(seed);
    SimulatedBench bench(bo);
    SettledReader reader(bench, {}, quick_settle());
    std::vector<std::string> prompts;
    LiveLoadCellOptions lo{cycle, "basal", quick_settle()};
    const auto pts = read_live_points(reader, lo, placing(bench, &prompts));
    ASSERT_EQ(pts.points.size(), cycle.size());
    EXPECT_EQ(prompts[2], "place 0.500 kg on the basal cell and press Enter");
    EXPECT_EQ(prompts[0], "unload the basal cell (0 kg) and press Enter");
    EXPECT_EQ(pts.points[4].direction, Direction::unloading);
    EXPECT_EQ(pts.points[3].direction, Direction::loading);
    for (const auto& p : pts.points) EXPECT_NEAR(p.counts, bench.counts_at(p.mass), 8.0) << p.mass;
    const auto fit = fit_load_cell(pts, fit_options());
    const auto& r = fit.record;
    EXPECT_NEAR(r.gain, bo.gain, 3 * r.gain_se) << seed;
    EXPECT_NEAR(r.offset, bo.offset, 3 * r.offset_se) << seed;
    within_1sigma += std::abs(r.gain - bo.gain) < r.gain_se;
    // The uncertainty is that of averaged readings (a few counts), not of single samples (30 counts).
    EXPECT_LT(r.gain_se / r.gain, 2e-5);
  }
  EXPECT_GE(within_1sigma, 1);
}

TEST(LiveLoadCell, GarbledFramesAreSkippedAndAGarbledStreamIsAOneLineError) {
  auto bo = bench_options();
  bo.faults.garbage_probability = 0.05;
  bo.faults.bitflip_probability = 0.05;
  SimulatedBench bench(bo);
  SettledReader reader(bench, {}, quick_settle());
  const auto pts = read_live_points(reader, {{0, 1, 0.5}, "basal", quick_settle()}, placing(bench));
  for (const auto& p : pts.points) EXPECT_NEAR(p.counts, bench.counts_at(p.mass), 10.0);
  EXPECT_GT(reader.counters().crc_errors, 0u);

  // Binary frames read as ASCII lines: nothing valid arrives.
  SimulatedBench other(bench_options());
  acq::ParserOptions ascii;
  ascii.format = acq::WireFormat::ascii;
  auto s = quick_settle();
  s.silence_timeout_s = 0.3;
  SettledReader wrong(other, ascii, s);
  try {
    (void)read_live_points(wrong, {cycle, "basal", s}, placing(other));
    FAIL() << "no error";
  } catch (const DeviceError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no valid frame for 0.3 s while reading 0.000 kg (reading 1 of 7)"), std::string::npos) << m;
    EXPECT_NE(m.find("garbled stream"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
}

TEST(LiveLoadCell, AReadingThatNeverSettlesTimesOutWithTheMeasuredScatter) {
  auto bo = bench_options();
  bo.vibration_counts = 400;
  SimulatedBench bench(bo);
  auto s = quick_settle();
  s.timeout_s = 2;
  SettledReader reader(bench, {}, s);
  try {
    (void)read_live_points(reader, {cycle, "basal", s}, placing(bench));
    FAIL() << "no error";
  } catch (const DeviceError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("the reading at 0.000 kg (reading 1 of 7) did not settle within 2 s"), std::string::npos) << m;
    EXPECT_NE(m.find("threshold 100 counts"), std::string::npos) << m;
  }
  // The same bench settles with a threshold above its scatter.
  s.max_sd_counts = 1000;
  SimulatedBench calm(bo);
  SettledReader ok(calm, {}, s);
  EXPECT_EQ(read_live_points(ok, {{0, 1, 0}, "basal", s}, placing(calm)).points.size(), 3u);
}

TEST(LiveLoadCell, RefusesProceduresThatCannotGiveAFit) {
  SettleOptions s;
  EXPECT_TRUE(LiveLoadCellOptions({{0, 0, 0}, "basal", s}).validate());
  EXPECT_TRUE(LiveLoadCellOptions({{0, 1}, "basal", s}).validate());
  EXPECT_TRUE(LiveLoadCellOptions({{0, -0.5, 1}, "basal", s}).validate());
  EXPECT_TRUE(LiveLoadCellOptions({{0, 500, 1000, 2000}, "basal", s}).validate());
  EXPECT_FALSE(LiveLoadCellOptions({cycle, "basal", s}).validate());
  s.window_s = 0;
  EXPECT_TRUE(LiveLoadCellOptions({cycle, "basal", s}).validate());
}

// ---------------------------------------------------------------------------------------------
// Through a pseudo-terminal: the bench's bytes are written to the master by a thread; the reader
// opens the slave as a serial port, like /dev/ttyUSB0.
struct PtyBench {
  int master = -1, slave = -1;
  std::string name;
  std::mutex mutex;
  SimulatedBench bench;
  std::atomic<bool> stop{false};
  std::thread writer;

  explicit PtyBench(const BenchOptions& bo) : bench(bo) {
    char buf[128];
    if (::openpty(&master, &slave, buf, nullptr, nullptr) != 0) throw std::runtime_error("openpty failed");
    name = buf;
    termios t{};
    ::tcgetattr(slave, &t);
    ::cfmakeraw(&t);
    ::tcsetattr(slave, TCSANOW, &t);
    writer = std::thread([this] {
      std::vector<std::uint8_t> chunk(512);
      while (!stop) {
        acq::ReadResult r;
        {
          std::lock_guard lock(mutex);
          r = bench.read(chunk, 0ms);
        }
        if (r.status != acq::ReadStatus::data) {
          std::this_thread::sleep_for(1ms);
          continue;
        }
        std::size_t done = 0;
        while (done < r.bytes && !stop) {
          const ssize_t n = ::write(master, chunk.data() + done, r.bytes - done);
          if (n <= 0) return;  // the master was closed: unplugged
          done += static_cast<std::size_t>(n);
        }
      }
    });
  }
  void place(double m) {
    std::lock_guard lock(mutex);
    bench.place(m);
  }
  void unplug() {
    stop = true;
    if (writer.joinable()) writer.join();
    ::close(master);
    master = -1;
  }
  ~PtyBench() {
    stop = true;
    if (writer.joinable()) writer.join();
    if (master >= 0) ::close(master);
    if (slave >= 0) ::close(slave);
  }
};

TEST(LiveLoadCellPty, RecoversTheLineThroughASerialPortAndReportsAnUnpluggedCable) {
  auto bo = bench_options();
  bo.speed = 4;  // a pty carries 1 kHz frames easily; faster runs only cost CPU
  PtyBench pty(bo);
  auto port = acq::open_serial({pty.name, 921600});
  auto s = quick_settle();
  s.samples = 300;
  SettledReader reader(*port, {}, s);
  const std::vector<double> masses = {0, 0.5, 1, 0.5, 0};
  const auto pts = read_live_points(reader, {masses, "basal", s}, [&](double m, const std::string&) {
    pty.place(m);
    return true;
  });
  // Through a pty on a loaded machine the writer thread delivers frames in bursts, and a reading can
  // settle on the last few counts of the plate's ringing: each reading is held to the settle
  // criterion's own tolerance (the same 8 counts as the direct test) and the gain to 2e-5 relative,
  // not to the fit's statistical error alone (3 sigma failed 5 in 20 runs under full load, by 3.6 counts).
  for (const auto& p : pts.points) EXPECT_NEAR(p.counts, pty.bench.counts_at(p.mass), 8.0) << p.mass;
  const auto fit = fit_load_cell(pts, fit_options());
  EXPECT_NEAR(fit.record.gain, bo.gain, 2e-5 * bo.gain);
  EXPECT_NEAR(fit.record.offset, bo.offset, 8.0 * bo.gain + 3 * fit.record.offset_se);

  // The cable is pulled before the third reading: a one-line DeviceError, within the silence timeout.
  s.silence_timeout_s = 0.5;
  SettledReader again(*port, {}, s);
  int step = 0;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (void)read_live_points(again, {masses, "basal", s}, [&](double m, const std::string&) {
      if (++step == 3)
        pty.unplug();
      else
        pty.place(m);
      return true;
    });
    FAIL() << "no error";
  } catch (const DeviceError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(pty.name), std::string::npos) << m;
    EXPECT_NE(m.find("while reading 1.000 kg (reading 3 of 5)"), std::string::npos) << m;
  }
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 10s);
}

// ---------------------------------------------------------------------------------------------
using Run = CommandRun;

// A shell command line, stdout and stderr of its last command collected.
Run shell(const std::string& command) { return run_shell(command); }
Run silo(const std::string& args) { return shell(std::string(SILO_CLI) + " " + args); }

#define REQUIRE_CLI() \
  if (!fs::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first"

const std::string live_args =
    " calibrate load-cell --simulate --sim-speed 25 --channel basal --masses 0,0.2,0.5,1,0.5,0.2,0 --samples 500 "
    "--settle-window 0.3 --id live-a --date 2026-12-13 ";

TEST(LiveLoadCellCli, ScriptedSessionWritesTheRecordAndPointsTheCsvPathRefitsIdentically) {
  REQUIRE_CLI();
  const auto rec = test::temp_path("basal.toml");
  const auto r = shell("printf '\\n\\n\\n\\n\\n\\n\\n' | " + std::string(SILO_CLI) + live_args + "-o " + rec.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("place 0.500 kg on the basal cell and press Enter"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("7 readings at 4 masses (0 to 1 kg) from simulated calibration bench"), std::string::npos)
      << r.output;
  const auto points = rec.parent_path() / "basal.points.csv";
  ASSERT_TRUE(fs::exists(points)) << r.output;
  const auto live = calibration_record::read_load_cell(rec);
  EXPECT_EQ(live.id, "live-a");
  EXPECT_EQ(live.channel, "basal_force");
  EXPECT_EQ(live.points, 7);
  EXPECT_NEAR(live.gain, 2.5e-5, 3 * live.gain_se);  // --sim-gain default
  EXPECT_NEAR(live.offset, -0.2, 3 * live.offset_se);
  EXPECT_NE(live.notes.find("read live from simulated calibration bench"), std::string::npos) << live.notes;

  const auto refit = test::temp_path("refit.toml");
  const auto c = silo("calibrate load-cell " + points.string() +
                      " --channel basal_force --id live-a --date 2026-12-13 -o " + refit.string());
  ASSERT_EQ(c.status, 0) << c.output;
  const auto csv = calibration_record::read_load_cell(refit);
  EXPECT_DOUBLE_EQ(csv.gain, live.gain);
  EXPECT_DOUBLE_EQ(csv.offset, live.offset);
  EXPECT_DOUBLE_EQ(csv.gain_se, live.gain_se);
  EXPECT_DOUBLE_EQ(csv.residual_sd, live.residual_sd);
  EXPECT_DOUBLE_EQ(csv.hysteresis_pct_fs, live.hysteresis_pct_fs);
}

TEST(LiveLoadCellCli, FailuresAreOneLineAndWriteNothing) {
  REQUIRE_CLI();
  const auto dir = test::temp_path("x").parent_path();
  const std::string rec = (dir / "r.toml").string();
  // Unplugged adapter: a device error (exit code 3, as for silo acquire).
  auto r = silo("calibrate load-cell --device /dev/ttyUSB-not-there --channel basal --masses 0,1,0 -o " + rec +
                " </dev/null");
  EXPECT_EQ(r.status, 3) << r.output;
  EXPECT_NE(r.output.find("silo: error: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("/dev/ttyUSB-not-there"), std::string::npos) << r.output;
  // Input ends after three of seven go-aheads: an input error (exit code 1).
  r = shell("printf '\\n\\n\\n' | " + std::string(SILO_CLI) + live_args + "-o " + rec);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("silo: error: calibration aborted before the reading at 1.000 kg (reading 4 of 7); nothing "
                          "written"),
            std::string::npos)
      << r.output;
  // A reading that never settles.
  r = shell("yes '' | " + std::string(SILO_CLI) + live_args + "--sim-vibration 500 --settle-timeout 1 -o " + rec);
  EXPECT_EQ(r.status, 3) << r.output;
  EXPECT_NE(r.output.find("did not settle within 1 s"), std::string::npos) << r.output;
  // Neither the record nor the points, nor a temporary.
  EXPECT_TRUE(fs::is_empty(dir)) << fs::directory_iterator(dir)->path();
  // Both a CSV and a device; --masses missing.
  r = silo("calibrate load-cell x.csv --simulate --channel basal --masses 0,1,0");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("not both"), std::string::npos) << r.output;
  r = silo("calibrate load-cell --simulate --channel basal");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("--masses is required"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace silo::calibration
