// The simulated rig's basal-force models, its end of the recording once the silo is empty, and the
// playback of a discharge from a results file (a DEM run), against the analytic curves played in.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>

#include "silo/acquisition/recorder.hpp"
#include "silo/acquisition/simulated_device.hpp"
#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
namespace sa = silo::acquisition;
namespace sr = silo::results;

namespace {
constexpr double g = 9.80665;

// Reads the device to its end and counts the frames.
std::size_t frames_until_end(sa::ByteSource& src) {
  std::vector<std::uint8_t> buf(4096);
  std::size_t bytes = 0;
  for (int guard = 0; guard < 1000000; ++guard) {
    const auto r = src.read(buf, std::chrono::milliseconds(10));
    if (r.status == sa::ReadStatus::end) return bytes / sa::frame_size(2, 3);
    if (r.status == sa::ReadStatus::data) bytes += r.bytes;
  }
  ADD_FAILURE() << "the simulated device did not end";
  return 0;
}

// A DEM-like discharge: window averages every 0.1 s, Q = 0.3 kg/s for 2 s, F_b = 6 - 2 t.
sr::Run dem_like_run() {
  sr::Run run;
  run.metadata.source = sr::Source::simulation;
  run.metadata.unit_grain_mass = 5e-4;
  run.metadata.dem.set("grains_total", 1400.0, "1");  // 0.7 kg filled: 0.1 kg stays in (a clog)
  sr::Table t;
  std::vector<double> time, q, fb, m;
  for (int i = 0; i < 20; ++i) {
    const double tc = 0.05 + 0.1 * i;
    time.push_back(tc);
    q.push_back(0.3);
    fb.push_back(6 - 2 * tc);
    m.push_back(0.3 * tc);
  }
  t.set(silo::names::time, "s", time);
  t.set(silo::names::discharged_mass, "kg", m);
  t.set(silo::names::flow_rate, "kg/s", q);
  t.set(silo::names::basal_force, "N", fb);
  run.discharge = t;
  sr::Table filling;
  filling.set(silo::names::time, "s", {0.0, 1.0});
  filling.set(silo::names::fill_height, "m", {0.0, 0.1});
  filling.set(silo::names::basal_force, "N", {0.0, 6.5});
  run.filling = filling;
  return run;
}
}  // namespace

TEST(SimulatedRig, HydrostaticBasalForceIsTheWholeWeight) {
  sa::SimulationOptions sim;
  sim.discharge.basal_model = sa::BasalModel::hydrostatic;
  sim.discharge.silo_mass = 7.5;
  sim.discharge.basal_fluctuation = 0;
  sim.discharge.dynamic_factor = 1;
  sa::SimulatedRig rig(sim);
  rig.next();
  EXPECT_NEAR(rig.basal_force(), g * 7.5, 1e-9);  // not the Janssen saturation g M_J = 11.8 N
  for (int i = 0; i < 5000; ++i) rig.next();      // 3 s of flow at 0.25 kg/s
  EXPECT_NEAR(rig.basal_force(), g * rig.silo_mass(), 1e-9);
  EXPECT_NEAR(rig.silo_mass(), 7.5 - 0.25 * 3.0, 0.01);
}

TEST(SimulatedRig, EndsByItselfOnceTheSiloIsEmptyPlusATail) {
  sa::SimulationOptions sim;
  sim.realtime = false;
  sim.duration_s = 0;             // no duration: the device must still end
  sim.discharge.silo_mass = 0.5;  // 0.25 kg/s from t = 2 s: empty at 4.0 s, landed 0.2 s later
  sim.end_tail_s = 1.0;
  auto src = sa::open_simulated(sim);
  const std::size_t n = frames_until_end(*src);
  EXPECT_GE(n, 5195u);
  EXPECT_LE(n, 5210u);
}

TEST(SimulatedRig, SimFastWithoutDurationEndsTheRecording) {
  TempDir tmp;
  sa::SimulationOptions sim;
  sim.realtime = false;
  sim.discharge.silo_mass = 0.5;
  sa::RecorderOptions o;
  o.output = tmp.path / "auto_end.h5";
  sa::SimulatedRig rig(sim);
  o.calibrations = {rig.basal_calibration(), rig.scale_calibration()};
  sa::Recorder rec(o);
  auto src = sa::open_simulated(sim);
  std::atomic<bool> stop{false};
  const auto s = rec.run(*src, stop);
  EXPECT_EQ(s.reason, sa::StopReason::end_of_input) << s.message;
  EXPECT_NEAR(s.device_time_s, 4.2 + 2.0, 0.02);  // the default tail is 2 s
  const auto run = sr::read(o.output);
  EXPECT_NEAR(run.raw->find("discharged_mass")->values.back(), 0.5, 0.02);
}

TEST(Playback, ReadsAWindowedDischargeAsCumulativeMass) {
  TempDir tmp;
  sr::write(tmp.path / "dem.h5", dem_like_run());
  const auto p = sa::read_playback(tmp.path / "dem.h5");
  ASSERT_EQ(p.mass_time.size(), 21u);  // window edges 0, 0.1, ..., 2.0
  EXPECT_NEAR(p.mass_time.front(), 0.0, 1e-12);
  EXPECT_NEAR(p.mass_time.back(), 2.0, 1e-12);
  for (std::size_t i = 0; i < p.mass_time.size(); ++i) EXPECT_NEAR(p.discharged_mass[i], 0.3 * p.mass_time[i], 1e-12);
  EXPECT_NEAR(p.initial_mass, 0.7, 1e-12);        // grains_total x unit grain mass
  EXPECT_NEAR(p.static_basal_force, 6.5, 1e-12);  // the last row of /filling
  EXPECT_NEAR(p.unit_grain_mass, 5e-4, 1e-15);
  // Missing columns are named.
  auto bad = dem_like_run();
  bad.discharge->columns.erase(bad.discharge->columns.begin() + 3);  // basal_force
  sr::write(tmp.path / "bad.h5", bad);
  try {
    sa::read_playback(tmp.path / "bad.h5");
    FAIL() << "read a discharge without basal_force";
  } catch (const silo::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("basal_force"), std::string::npos) << e.what();
  }
}

TEST(Playback, TheRigFollowsThePlayedMassAndForce) {
  TempDir tmp;
  sr::write(tmp.path / "dem.h5", dem_like_run());
  sa::SimulationOptions sim;
  sim.realtime = false;
  sim.playback = sa::read_playback(tmp.path / "dem.h5");
  sim.discharge.grain_mass = sim.playback->unit_grain_mass;
  sim.discharge.open_time = 1.0;
  sim.end_tail_s = 0.5;
  ASSERT_FALSE(sim.validate());
  sa::SimulatedRig rig(sim);
  rig.next();
  EXPECT_NEAR(rig.silo_mass(), 0.7, 1e-12);
  EXPECT_NEAR(rig.basal_force(), 6.5, 1e-12);  // static, before the opening
  double mass_at_2s = 0, force_at_2s = 0, scale_sum = 0;
  int scale_n = 0;
  for (int i = 1; i < 3800; ++i) {
    rig.next();
    const double t = static_cast<double>(i) / 1000.0;  // time of this frame
    if (i == 2000) {
      mass_at_2s = rig.silo_mass();
      force_at_2s = rig.basal_force();
    }
    if (t >= 3.5) {  // everything has landed: the scale reads the mass that left, plus impacts
      scale_sum += rig.scale_mass();
      ++scale_n;
    }
    EXPECT_FALSE(rig.discharge_over() && t < 3.0 + 0.2) << t;
  }
  EXPECT_NEAR(mass_at_2s, 0.7 - 0.3 * 1.0, 1e-9);  // 1 s after the opening
  EXPECT_NEAR(force_at_2s, 6 - 2 * 1.0, 1e-9);
  EXPECT_NEAR(rig.silo_mass(), 0.1, 1e-9);            // the played run kept 0.1 kg
  EXPECT_NEAR(scale_sum / scale_n, 0.6, 0.6 * 0.12);  // 1200 Poisson grains: within 4 sigma
  EXPECT_TRUE(rig.discharge_over());
  // The device ends by itself after the played discharge: 3.0 s + fall 0.2 s + tail 0.5 s.
  const std::size_t n = frames_until_end(*sa::open_simulated(sim));
  EXPECT_NEAR(static_cast<double>(n), 3705, 8);
}
