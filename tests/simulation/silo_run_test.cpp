// The silo run end to end on a tiny silo: filling, discharge, monitoring, packing reuse, restart,
// and the TOML configuration.
#include "silo/simulation/silo_run.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/core/results.hpp"

namespace sim = silo::simulation;
namespace fs = std::filesystem;

namespace {
fs::path temp_dir() {
  auto p = fs::temp_directory_path() / ("silo_sim_test_" + std::to_string(::getpid()));
  fs::create_directories(p);
  return p;
}

sim::SiloConfig tiny() {
  sim::SiloConfig c;
  c.silo_diameter = 0.06;
  c.orifice_diameter = 0.03;
  c.silo_height = 0.3;
  c.grain_diameter = 0.01;
  c.youngs_modulus = 1.25e5;
  c.restitution = 0.5;
  c.friction = 0.3;
  c.grains = 160;
  c.fill_batches = 2;
  c.settle_energy = 1e-5;
  c.max_discharge_time = 0.6;
  c.threads = 1;
  return c;
}

const std::vector<double>& col(const silo::results::Run& r, const char* name) { return r.discharge->at(name).values; }
}  // namespace

TEST(SiloRun, TerminationWordsRoundTripAndOthersAreRefused) {
  // The words results files carry (format version 1): the enum must keep them.
  const std::vector<std::pair<sim::RunTermination, std::string>> words = {
      {sim::RunTermination::filled, "filled"},
      {sim::RunTermination::max_time, "max_time"},
      {sim::RunTermination::empty, "empty"},
      {sim::RunTermination::flow_stopped, "flow_stopped"},
      {sim::RunTermination::interrupted, "interrupted"}};
  for (const auto& [t, word] : words) {
    EXPECT_EQ(sim::to_string(t), word);
    EXPECT_EQ(sim::parse_run_termination(word), t) << word;
  }
  EXPECT_FALSE(sim::parse_run_termination("Empty").has_value());
  EXPECT_FALSE(sim::parse_run_termination("").has_value());
  silo::results::Run run;
  EXPECT_FALSE(sim::run_termination(run).has_value());
  run.metadata.dem.set("termination", "flow_stopped");
  EXPECT_EQ(sim::run_termination(run), sim::RunTermination::flow_stopped);
}

TEST(SiloRun, FillsDischargesAndRestartsExactly) {
  const auto dir = temp_dir();
  auto c = tiny();
  sim::SiloControl fill;
  fill.fill_only = true;
  fill.packing_out = dir / "packing.bin";
  const auto filled = sim::run_silo(c, fill);
  ASSERT_TRUE(fs::exists(fill.packing_out));
  const auto& md = filled.metadata;
  EXPECT_EQ(md.source, silo::results::Source::simulation);
  EXPECT_GT(md.packing_fraction, 0.45);
  EXPECT_LT(md.packing_fraction, 0.68);
  EXPECT_GT(md.fill_height, 0.03);
  ASSERT_TRUE(filled.filling.has_value());
  ASSERT_EQ(filled.filling->rows(), 2u);
  // At rest the plate carries the weight minus what friction hangs on the side wall.
  const double weight = 160 * 1000 * M_PI / 6 * 1e-6 * c.gravity;
  const double fb = filled.filling->at(silo::names::basal_force).values.back();
  EXPECT_GT(fb, 0.5 * weight);
  EXPECT_LT(fb, 1.05 * weight);

  // Uninterrupted discharge from the packing, and one interrupted after 2 windows and resumed.
  sim::SiloControl whole;
  whole.packing_in = fill.packing_out;
  const auto a = sim::run_silo(c, whole);
  sim::SiloControl part = whole;
  part.checkpoint = dir / "run.ckpt";
  part.stop_after_windows = 2;
  const auto first = sim::run_silo(c, part);
  EXPECT_EQ(first.metadata.dem.get_text("termination"), "interrupted");
  sim::SiloControl rest;
  rest.checkpoint = part.checkpoint;
  rest.resume = true;
  const auto b = sim::run_silo(c, rest);

  ASSERT_TRUE(a.discharge && b.discharge);
  EXPECT_EQ(a.discharge->rows(), 6u);
  for (const char* name : {silo::names::time, silo::names::discharged_mass, silo::names::flow_rate,
                           silo::names::flow_rate_grains, silo::names::basal_force, silo::names::fill_height,
                           silo::names::grains_discharged, silo::names::basal_force_normalized})
    EXPECT_EQ(col(a, name), col(b, name)) << name;  // bit for bit
  // Grains came out, the flow rate integrates to the discharged mass, F_b drops below its rest value.
  const auto& q = col(a, silo::names::flow_rate);
  const double integral = std::accumulate(q.begin(), q.end(), 0.0) * c.sample_interval;
  EXPECT_GT(integral, 0.005);
  const double m_last = col(a, silo::names::discharged_mass).back();
  EXPECT_NEAR(integral, m_last + 0.5 * q.back() * c.sample_interval, 1e-12);
  EXPECT_NEAR(col(a, silo::names::flow_rate_grains)[1] * md.unit_grain_mass, q[1], 1e-9);
  EXPECT_LT(col(a, silo::names::basal_force).back(), fb);
  fs::remove_all(dir);
}

TEST(SiloRun, SnapshotsCarryContactsWithWallNumbers) {
  auto c = tiny();
  c.grains = 60;
  c.fill_batches = 1;
  c.snapshot_interval = 0.2;
  c.max_discharge_time = 0.3;
  const auto run = sim::run_silo(c);
  ASSERT_EQ(run.snapshots.size(), 2u);
  const auto& s = run.snapshots.front();
  EXPECT_EQ(s.particles(), 60u);
  EXPECT_NO_THROW(s.validate("snapshot"));
  bool plate = false;
  for (std::size_t k = 0; k < s.contacts(); ++k) {
    if (s.contact_j[k] == -2) plate = true;  // wall 1, the bottom plate
    if (s.contact_j[k] >= 0) {
      // branch vector r_i - r_j, overlap = R_i + R_j - |branch|
      const auto i = static_cast<std::size_t>(s.contact_i[k]), j = static_cast<std::size_t>(s.contact_j[k]);
      double b2 = 0;
      for (std::size_t a = 0; a < 3; ++a) {
        const double b = s.position[3 * i + a] - s.position[3 * j + a];
        EXPECT_DOUBLE_EQ(s.branch_vector[3 * k + a], b);
        b2 += b * b;
      }
      EXPECT_NEAR(s.contact_overlap[k], s.radius[i] + s.radius[j] - std::sqrt(b2), 1e-12);
    }
  }
  EXPECT_TRUE(plate);
  // Later snapshots (grains removed in between) still list the grain-grain contacts.
  std::size_t pairs_last = 0;
  for (auto j : run.snapshots.back().contact_j) pairs_last += j >= 0;
  EXPECT_GT(pairs_last, 20u);
  // Newton's third law over the snapshot: contact forces on grains balance gravity at rest.
  double fz = 0;
  for (std::size_t k = 0; k < s.contacts(); ++k)
    if (s.contact_j[k] < 0) fz += s.contact_force[3 * k + 2];
  double mg = 0;
  for (double m : s.mass) mg += m * c.gravity;
  EXPECT_NEAR(fz / mg, 1.0, 1e-3);
}

namespace {
void expect_same_snapshot(const silo::results::Snapshot& a, const silo::results::Snapshot& b) {
  EXPECT_EQ(a.time, b.time);
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.fill_height, b.fill_height);
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.velocity, b.velocity);
  EXPECT_EQ(a.angular_velocity, b.angular_velocity);
  EXPECT_EQ(a.radius, b.radius);
  EXPECT_EQ(a.mass, b.mass);
  EXPECT_EQ(a.contact_i, b.contact_i);
  EXPECT_EQ(a.contact_j, b.contact_j);
  EXPECT_EQ(a.contact_force, b.contact_force);
  EXPECT_EQ(a.branch_vector, b.branch_vector);
  EXPECT_EQ(a.contact_point, b.contact_point);
  EXPECT_EQ(a.contact_overlap, b.contact_overlap);
}
}  // namespace

// Snapshots streamed to the file as they are taken (bounded memory) read back equal to those the
// in-memory run keeps, also across an interruption and a resume; the overlaps of the filling and
// of the discharge are reported apart.
TEST(SiloRun, StreamedSnapshotsReadBackEqualAcrossAResume) {
  const auto dir = temp_dir() / "stream";
  fs::create_directories(dir);
  auto c = tiny();
  c.grains = 60;
  c.fill_batches = 1;
  c.snapshot_interval = 0.1;
  c.max_discharge_time = 0.5;
  sim::SiloControl fill;
  fill.fill_only = true;
  fill.packing_out = dir / "packing.bin";
  sim::run_silo(c, fill);
  sim::SiloControl whole;
  whole.packing_in = fill.packing_out;
  const auto memory = sim::run_silo(c, whole);
  const std::size_t n = memory.snapshots.size();  // t = 0, 0.1, ..., 0.5
  ASSERT_EQ(n, 6u);

  const auto out = dir / "streamed.h5";
  const auto streamed = sim::run_silo_streaming(c, whole, out);
  EXPECT_TRUE(streamed.snapshots.empty());
  EXPECT_EQ(streamed.metadata.dem.get("snapshots_written"), static_cast<double>(n));
  ASSERT_EQ(silo::results::snapshot_count(out), n);
  for (std::size_t k = 0; k < n; ++k) expect_same_snapshot(silo::results::read_snapshot(out, k), memory.snapshots[k]);
  const auto back = silo::results::read(out);
  ASSERT_TRUE(back.discharge.has_value());
  EXPECT_EQ(back.discharge->at(silo::names::flow_rate).values, col(memory, silo::names::flow_rate));

  // Interrupted after 2 windows with a checkpoint: the file holds the run so far; the resume
  // continues it and the result equals the uninterrupted run.
  const auto out2 = dir / "resumed.h5";
  sim::SiloControl part = whole;
  part.checkpoint = dir / "run.ckpt";
  part.stop_after_windows = 2;
  const auto first = sim::run_silo_streaming(c, part, out2);
  EXPECT_EQ(first.metadata.dem.get_text("termination"), "interrupted");
  ASSERT_TRUE(fs::exists(out2));
  EXPECT_EQ(silo::results::snapshot_count(out2), 3u);  // t = 0, 0.1, 0.2
  sim::SiloControl rest;
  rest.checkpoint = part.checkpoint;
  rest.resume = true;
  sim::run_silo_streaming(c, rest, out2);
  ASSERT_EQ(silo::results::snapshot_count(out2), n);
  for (std::size_t k = 0; k < n; ++k) expect_same_snapshot(silo::results::read_snapshot(out2, k), memory.snapshots[k]);

  const auto& dm = memory.metadata.dem;
  for (const char* key : {"max_relative_overlap_filling", "max_relative_overlap_discharge",
                          "mean_relative_overlap_at_opening", "max_relative_overlap_at_opening"})
    EXPECT_TRUE(dm.get(key).has_value()) << key;
  EXPECT_GT(*dm.get("max_relative_overlap_at_opening"), *dm.get("mean_relative_overlap_at_opening"));
  EXPECT_GE(*dm.get("max_relative_overlap_filling"), *dm.get("max_relative_overlap_at_opening"));
  EXPECT_EQ(*dm.get("max_relative_overlap_seen"),
            std::max(*dm.get("max_relative_overlap_filling"), *dm.get("max_relative_overlap_discharge")));
  fs::remove_all(dir);
}

TEST(SiloConfig, ReadsTomlAndNamesBadKeys) {
  const auto dir = temp_dir();
  const auto good = dir / "silo.toml";
  std::ofstream(good) << "[silo]\ndiameter = 0.1\nheight = 0.5\norifice_diameter = 0.045\n"
                         "[grains]\ndiameter = 0.01\nyoungs_modulus = 5e8\nfriction = 0.3\npolydispersity = 0.1\n"
                         "[filling]\nfill_height = 0.3\nprotocol = \"slow\"\nseed = 4\n"
                         "[run]\nthreads = 2\ndt_factor = 0.02\nskin_factor = 0.15\n";
  const auto c = sim::load_silo_config(good);
  EXPECT_DOUBLE_EQ(c.skin_factor, 0.15);
  auto no_skin = c;
  no_skin.skin_factor = 0;
  EXPECT_TRUE(no_skin.validate().has_value());
  EXPECT_DOUBLE_EQ(c.youngs_modulus, 5e8);
  EXPECT_DOUBLE_EQ(c.fill_height, 0.3);
  EXPECT_DOUBLE_EQ(c.filling_friction, 0.0);
  EXPECT_EQ(c.seed, 4u);
  EXPECT_EQ(c.threads, 2);
  const auto ts = sim::time_step(c);
  EXPECT_LE(ts.dt, 0.02 * ts.contact_time);
  EXPECT_GT(ts.dt, 0.0199 * ts.contact_time);

  const auto bad = dir / "bad.toml";
  std::ofstream(bad) << "[silo]\ndiameter = 0.1\n[grains]\nfriciton = 0.3\n";
  try {
    sim::load_silo_config(bad);
    ADD_FAILURE() << "no error";
  } catch (const silo::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.toml:4: grains.friciton"), std::string::npos) << e.what();
  }
  std::ofstream(bad) << "[silo]\ndiameter = 0.1\n[filling]\ngrains = 100\nfill_height = 0.2\n";
  EXPECT_THROW(sim::load_silo_config(bad), silo::ConfigError);
  std::ofstream(bad) << "[silo\n";
  EXPECT_THROW(sim::load_silo_config(bad), silo::ConfigError);
  // A float where an integer belongs (the fuzzer's 5.5e21 was undefined behaviour inside toml++).
  for (const char* grains : {"5.5e21", "300.0", "-1e300"}) {
    std::ofstream(bad) << "[filling]\ngrains = " << grains << "\n";
    try {
      sim::load_silo_config(bad);
      ADD_FAILURE() << "accepted grains = " << grains;
    } catch (const silo::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("bad.toml:2: filling.grains must be an integer"), std::string::npos)
          << e.what();
    }
  }
  fs::remove_all(dir);
}

// The column height: the highest grain centre per radial bin by default (the paper's "highest particle
// locations"), the highest top z + R as an option; the definition does not touch the dynamics, so for
// monodisperse grains the two runs' heights differ by R in every row, and the metadata names it.
TEST(SiloRun, ColumnHeightIsOfGrainCentresUnlessToldTops) {
  auto c = tiny();
  c.max_discharge_time = 0.3;
  const auto centres = sim::run_silo(c);
  c.column_height = sim::ColumnHeight::grain_tops;
  const auto tops = sim::run_silo(c);
  EXPECT_EQ(centres.metadata.dem.get_text("column_height").value_or(""), "grain_centres");
  EXPECT_EQ(tops.metadata.dem.get_text("column_height").value_or(""), "grain_tops");
  const double R = c.grain_diameter / 2;
  EXPECT_NEAR(tops.metadata.fill_height - centres.metadata.fill_height, R, 1e-12);
  EXPECT_NEAR(tops.metadata.packing_fraction / centres.metadata.packing_fraction,
              centres.metadata.fill_height / tops.metadata.fill_height, 1e-12);
  const auto& hc = col(centres, silo::names::fill_height);
  const auto& ht = col(tops, silo::names::fill_height);
  ASSERT_EQ(hc.size(), ht.size());
  ASSERT_GE(hc.size(), 3u);
  for (std::size_t k = 0; k < hc.size(); ++k) EXPECT_NEAR(ht[k] - hc[k], R, 1e-12) << "row " << k;
  const auto& fc = centres.filling->at(silo::names::fill_height).values;
  const auto& ft = tops.filling->at(silo::names::fill_height).values;
  ASSERT_EQ(fc.size(), ft.size());
  for (std::size_t k = 0; k < fc.size(); ++k) EXPECT_NEAR(ft[k] - fc[k], R, 1e-12);
  // The TOML key, and a bad value named in one line.
  const auto dir = temp_dir();
  const auto f = dir / "h.toml";
  std::ofstream(f) << "[filling]\ngrains = 100\n[run]\ncolumn_height = \"grain_tops\"\n";
  EXPECT_EQ(sim::load_silo_config(f).column_height, sim::ColumnHeight::grain_tops);
  std::ofstream(f) << "[filling]\ngrains = 100\n[run]\ncolumn_height = \"tops\"\n";
  try {
    sim::load_silo_config(f);
    ADD_FAILURE() << "accepted column_height = tops";
  } catch (const silo::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("h.toml:4: run.column_height must be \"grain_centres\" or \"grain_tops\""),
              std::string::npos)
        << e.what();
  }
  fs::remove_all(dir);
}

// Where grains leave: d_max/2 without snapshots, 3 w + d_max/2 with them (w = run.cg_width, default
// d/2), or run.removal_depth; values that would remove grains still touching the plate are refused.
TEST(SiloConfig, RemovalDepthFollowsTheCoarseGrainingWidth) {
  sim::SiloConfig c;
  c.grains = 100;
  c.grain_diameter = 0.01;
  c.polydispersity = 0.1;  // d_max = 0.011 m
  EXPECT_DOUBLE_EQ(sim::removal_depth_of(c).depth, 0.0055);
  EXPECT_EQ(sim::removal_depth_of(c).rule, "d_max/2");
  c.snapshot_interval = 0.1;
  EXPECT_DOUBLE_EQ(sim::removal_depth_of(c).depth, 3 * 0.005 + 0.0055);
  EXPECT_EQ(sim::removal_depth_of(c).rule, "3 cg_width + d_max/2");
  c.cg_width = 0.0075;
  EXPECT_DOUBLE_EQ(sim::removal_depth_of(c).depth, 3 * 0.0075 + 0.0055);
  c.removal_depth = 0.05;
  EXPECT_DOUBLE_EQ(sim::removal_depth_of(c).depth, 0.05);
  EXPECT_EQ(sim::removal_depth_of(c).rule, "configured");
  const auto dir = temp_dir();
  const auto bad = dir / "bad.toml";
  const std::string base = "[filling]\ngrains = 100\n[grains]\ndiameter = 0.01\n[run]\n";
  for (const auto& [line, message] : std::vector<std::pair<std::string, std::string>>{
           {"removal_depth = 0.004", "run.removal_depth must be at least d_max/2"},
           {"cg_width = -1", "run.cg_width must be positive"}}) {
    std::ofstream(bad) << base << line << "\n";
    try {
      sim::load_silo_config(bad);
      ADD_FAILURE() << "accepted " << line;
    } catch (const silo::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << "one line";
    }
  }
  fs::remove_all(dir);
}

// A stop asked for while the silo fills ends the run within one settling chunk (not after the
// whole settling), and the streaming run leaves no results file and no checkpoint behind.
TEST(SiloRun, StopWhileFillingEndsAtOnceAndLeavesNoFile) {
  const auto dir = temp_dir() / "stop_filling";
  fs::create_directories(dir);
  auto c = tiny();
  int asked = 0;
  sim::SiloControl control;
  control.checkpoint = dir / "run.ckpt";
  control.should_stop = [&] { return ++asked > 3; };  // the fourth question: mid-way through batch 1
  const auto out = dir / "stopped.h5";
  const auto run = sim::run_silo_streaming(c, control, out);
  EXPECT_EQ(run.metadata.dem.get_text("termination"), "interrupted");
  EXPECT_EQ(run.metadata.dem.get_text("interrupted_in"), "filling");
  EXPECT_EQ(asked, 4);  // asked before each settling chunk, and not once more after the stop
  EXPECT_FALSE(run.discharge.has_value());
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(control.checkpoint));
  for (const auto& e : fs::directory_iterator(dir)) ADD_FAILURE() << "left behind: " << e.path();
}
