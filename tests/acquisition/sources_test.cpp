// Sources other than the pty (TCP, the simulated rig's physics), run metadata from TOML, and the
// `silo acquire` / `silo import` command lines as a user runs them.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "silo/acquisition/recorder.hpp"
#include "silo/acquisition/run_metadata.hpp"
#include "silo/acquisition/simulated_device.hpp"
#include "silo/core/error.hpp"
#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
namespace sa = silo::acquisition;
namespace sr = silo::results;

namespace {
struct Cli {
  int code = 0;
  std::string out, err;
};

Cli silo_cli(const std::string& args, const fs::path& dir) {
  const fs::path out = dir / "out.txt", err = dir / "err.txt";
  const std::string cmd =
      "cd '" + dir.string() + "' && " + SILO_CLI + " " + args + " >" + out.string() + " 2>" + err.string();
  const int status = std::system(cmd.c_str());
  Cli r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}
}  // namespace

TEST(Sources, TcpStreamIntoTheRecorder) {
  // A listening socket on an ephemeral port; the "device" sends 3000 frames and closes.
  const int server = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(server, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  ASSERT_EQ(::listen(server, 1), 0);
  socklen_t len = sizeof addr;
  ::getsockname(server, reinterpret_cast<sockaddr*>(&addr), &len);
  const unsigned port = ntohs(addr.sin_port);
  std::thread device([&] {
    const int c = ::accept(server, nullptr, nullptr);
    std::vector<std::uint8_t> bytes;
    for (std::uint32_t i = 0; i < 3000; ++i) {
      sa::Frame f;
      f.sequence = i;
      f.t_us = i * 1000;
      f.channels = 2;
      f.counts[0] = static_cast<std::int32_t>(i);
      f.counts[1] = -static_cast<std::int32_t>(i);
      sa::encode_frame(f, bytes);
    }
    std::size_t done = 0;
    while (done < bytes.size()) done += static_cast<std::size_t>(::write(c, bytes.data() + done, bytes.size() - done));
    ::close(c);
  });
  TempDir tmp;
  const fs::path out = tmp.path / "tcp.h5";
  sa::RecorderOptions o;
  o.output = out;
  sa::Recorder rec(o);
  auto src = sa::open_tcp("127.0.0.1", port);
  std::atomic<bool> stop{false};
  const auto s = rec.run(*src, stop);
  device.join();
  ::close(server);
  EXPECT_EQ(s.reason, sa::StopReason::end_of_input);
  const auto run = sr::read(out);
  ASSERT_EQ(run.raw->frames(), 3000u);
  EXPECT_EQ(run.raw->channels[1].counts[2999], -2999);
  EXPECT_TRUE(run.raw->channels[0].values.empty());                  // uncalibrated: counts only
  EXPECT_THROW(sa::open_tcp("127.0.0.1", port), silo::DeviceError);  // nobody listens any more
}

TEST(Sources, SerialOpenErrorsAreDeviceErrors) {
  EXPECT_THROW(sa::open_serial({"/dev/no-such-port", 921600}), silo::DeviceError);
  EXPECT_THROW(sa::open_serial({"/dev/null", 921600}), silo::DeviceError);  // not a tty
}

TEST(Sources, MalformedTcpEndpointsAreUsageErrorsInBothCommands) {
  for (const char* text : {"localhost", "localhost:", ":5000", "host:0", "host:70000", "host:12ab", "host:-1"}) {
    try {
      sa::open_tcp(text);
      ADD_FAILURE() << text << " opened";
    } catch (const silo::ConfigError& e) {
      EXPECT_EQ(std::string(e.what()), std::string("--tcp wants HOST:PORT, got '") + text + "'");
    }
  }
  EXPECT_THROW(sa::open_tcp("127.0.0.1:1"), silo::DeviceError);  // well formed; nobody listens there
  TempDir tmp;
  for (const char* cmd : {"acquire --tcp localhost -o run.h5",
                          "calibrate load-cell --tcp localhost:99999 "
                          "--channel basal_force --masses 0,1,2 -o cell.toml"}) {
    const auto r = silo_cli(cmd, tmp.path);
    EXPECT_EQ(r.code, 1) << cmd;
    EXPECT_NE(r.err.find("--tcp wants HOST:PORT"), std::string::npos) << cmd << ": " << r.err;
  }
  EXPECT_FALSE(fs::exists(tmp.path / "run.h5") || fs::exists(tmp.path / "run.h5.partial"));
}

TEST(SimulatedRig, BasalForceAndFlowRateFollowTheModel) {
  sa::SimulationOptions sim;
  sim.discharge.silo_mass = 3.0;
  sim.discharge.flow_rate = 0.3;
  sim.discharge.flow_rate_end = 0.1;  // soft grains: slower as the silo empties
  sim.discharge.basal_fluctuation = 0;
  sa::SimulatedRig rig(sim);
  // Janssen saturation before the orifice opens.
  rig.next();
  EXPECT_NEAR(rig.basal_force(), 9.80665 * 1.2 * (1 - std::exp(-3.0 / 1.2)), 1e-9);
  // dm/dt = -(W_end + (W_0 - W_end) m / m0): m(t) = m0 ((W_0 e^{-kt} - W_end)/(W_0 - W_end))... check
  // the rate directly at two fill levels instead.
  double last = rig.silo_mass();
  std::vector<double> rates;
  for (int i = 1; i < 20000; ++i) {
    rig.next();
    const double m = rig.silo_mass();
    if (i == 2500 || i == 15000) rates.push_back((last - m) * 1000);
    last = m;
  }
  ASSERT_EQ(rates.size(), 2u);
  const double expect_early = 0.1 + 0.2 * 2.85 / 3.0;  // just after opening, m ~ 2.85 kg
  EXPECT_NEAR(rates[0], expect_early, 0.01);
  EXPECT_LT(rates[1], rates[0]);
  EXPECT_GE(rates[1], 0.1 - 1e-12);
}

TEST(SimulatedRig, CountsAre24BitAndCarryMainsPickup) {
  sa::SimulationOptions sim;
  sim.basal.noise_counts = 0;
  sim.basal.drift_counts_per_s = 0;
  sim.basal.mains_counts = 100;
  sim.discharge.open_time = 100;  // nothing moves
  sa::SimulatedRig rig(sim);
  std::vector<double> c;
  for (int i = 0; i < 1000; ++i) c.push_back(rig.next().counts[0]);
  // One second of a 50 Hz sine of amplitude 100 counts: its DFT bin 50 has magnitude 100 * N / 2.
  double re = 0, im = 0, mean = 0;
  for (double v : c) mean += v / 1000.0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    re += (c[i] - mean) * std::cos(2 * M_PI * 50 * static_cast<double>(i) / 1000.0);
    im += (c[i] - mean) * std::sin(2 * M_PI * 50 * static_cast<double>(i) / 1000.0);
  }
  EXPECT_NEAR(std::hypot(re, im) / 500.0, 100.0, 1.0);
  for (double v : c) EXPECT_EQ(v, std::round(v));
}

TEST(RunMetadata, FromTomlWithUnknownKeysRefused) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  std::ofstream(dir / "run.toml") << "material = \"peas\"\ngrain_diameter = 6.92e-3\noperator = \"me\"\n";
  const auto m = sa::read_run_metadata(dir / "run.toml");
  EXPECT_EQ(m.material, "peas");
  EXPECT_DOUBLE_EQ(m.grain_diameter, 6.92e-3);
  EXPECT_EQ(m.operator_name, "me");
  std::ofstream(dir / "bad.toml") << "material = \"peas\"\norifice_diameterr = 0.03\n";
  try {
    sa::read_run_metadata(dir / "bad.toml");
    FAIL() << "accepted a typo";
  } catch (const silo::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.toml:2: unknown key 'orifice_diameterr'"), std::string::npos) << e.what();
  }
}

TEST(Cli, AcquireSimulatedWithThresholdTriggerAndMetadata) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  std::ofstream(dir / "run.toml") << "material = \"peas\"\norifice_diameter = 0.03\n";
  const auto r = silo_cli(
      "acquire --simulate --sim-fast --sim-duration 5 --trigger threshold --pre-trigger 1 "
      "--metadata run.toml --operator tester -o run.h5 --status",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("stop: end_of_input"), std::string::npos) << r.out;
  const auto run = sr::read(dir / "run.h5");
  EXPECT_EQ(run.metadata.material, "peas");
  EXPECT_DOUBLE_EQ(run.metadata.orifice_diameter, 0.03);
  EXPECT_EQ(run.metadata.operator_name, "tester");
  ASSERT_TRUE(run.raw);
  EXPECT_GT(run.raw->frames(), 3500u);  // 1 s before the trigger at ~2.2 s, until 5 s
  EXPECT_LT(run.raw->frames(), 3900u);
  EXPECT_EQ(run.raw->find("discharged_mass")->calibration_id, "simulated-discharged_mass");
}

TEST(Cli, AcquireRefusesBadOptionsWithOneLine) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  auto r = silo_cli("acquire -o x.h5", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "silo: error: acquire: give exactly one of --port, --tcp, --replay, --simulate\n");
  r = silo_cli("acquire --port /dev/no-such-tty -o x.h5", dir);
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.err.find("cannot open serial port /dev/no-such-tty"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "x.h5.partial"));
  r = silo_cli("acquire --simulate --flush-interval 3 -o x.h5", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("flush interval"), std::string::npos) << r.err;
}

TEST(Cli, ImportRealFileWritesAnImportRun) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  const fs::path in = fs::path(SILO_IMPORTS_DIR) / "dropletdetective/example_load_cell_data.csv";
  const auto r = silo_cli("import '" + in.string() + "' --map discharged_mass=Load:kg -o drop.h5", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("measured rate 41.667 Hz"), std::string::npos) << r.out;
  const auto run = sr::read(dir / "drop.h5");
  EXPECT_EQ(run.metadata.source, sr::Source::import);
  ASSERT_EQ(run.raw->channels.size(), 1u);
  EXPECT_TRUE(run.raw->channels[0].counts.empty());
  EXPECT_DOUBLE_EQ(run.raw->channels[0].values[0], 6.59799051);
  ASSERT_EQ(run.metadata.derived_from.size(), 1u);
  const auto refused =
      silo_cli("import '" + (fs::path(SILO_IMPORTS_DIR) / "dem_engine_digitized/LICENSE.md").string() + "' -n", dir);
  EXPECT_EQ(refused.code, 1);
  EXPECT_NE(refused.err.find("not a delimited table"), std::string::npos) << refused.err;
}
