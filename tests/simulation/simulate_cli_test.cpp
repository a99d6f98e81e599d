// `silo simulate` as a user runs it: a tiny silo to a results file, read back with silo::results.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "../support/test_util.hpp"
#include "silo/core/names.hpp"
#include "silo/core/results.hpp"

namespace {
const char* tiny_toml =
    "[silo]\ndiameter = 0.06\nheight = 0.3\norifice_diameter = 0.03\n"
    "[grains]\ndiameter = 0.01\nyoungs_modulus = 1.25e5\nrestitution = 0.5\nfriction = 0.3\n"
    "[filling]\ngrains = 60\nbatches = 1\nprotocol = \"slow\"\n"
    "[run]\nmax_time = 0.3\nsnapshot_interval = 0.2\nthreads = 1\n";
}

TEST(SimulateCli, WritesAResultsFile) {
  TempDir dir;
  const auto cfg = dir.path / "tiny.toml";
  std::ofstream(cfg) << tiny_toml;
  const auto out = dir.path / "tiny.h5";
  int code = -1;
  run_command(std::string(SILO_CLI) + " simulate " + cfg.string() + " -o " + out.string() + " -q 2>&1", &code);
  ASSERT_EQ(code, 0);
  const auto run = silo::results::read(out);
  EXPECT_EQ(run.metadata.source, silo::results::Source::simulation);
  EXPECT_EQ(run.metadata.fill_protocol, "slow");
  EXPECT_DOUBLE_EQ(run.metadata.filling_friction, 0.0);
  EXPECT_DOUBLE_EQ(run.metadata.youngs_modulus, 1.25e5);
  EXPECT_TRUE(run.metadata.dem.get("time_step").has_value());
  EXPECT_TRUE(run.metadata.dem.get_text("walls").has_value());
  ASSERT_TRUE(run.discharge.has_value());
  EXPECT_EQ(run.discharge->rows(), 3u);
  for (const char* c : {silo::names::time, silo::names::discharged_mass, silo::names::flow_rate,
                        silo::names::flow_rate_grains, silo::names::basal_force, silo::names::basal_force_normalized,
                        silo::names::fill_height, silo::names::grains_discharged})
    EXPECT_TRUE(run.discharge->has(c)) << c;
  ASSERT_TRUE(run.filling.has_value());
  ASSERT_EQ(run.snapshots.size(), 2u);
  EXPECT_EQ(run.snapshots[0].particles(), 60u);
  EXPECT_GT(run.snapshots[0].contacts(), 60u);
}

TEST(SimulateCli, BadInputIsOneLineError) {
  TempDir dir;
  const auto cfg = dir.path / "bad.toml";
  std::ofstream(cfg) << "[silo]\ndiameter = 0.06\n[grains]\nyoung = 3\n";
  int code = -1;
  const auto msg = run_command(
      std::string(SILO_CLI) + " simulate " + cfg.string() + " -o " + (dir.path / "x.h5").string() + " 2>&1", &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(msg.find("silo: error: " + cfg.string() + ":4: grains.young"), std::string::npos) << msg;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "x.h5"));
  std::ofstream(cfg) << tiny_toml;
  run_command(std::string(SILO_CLI) + " simulate " + cfg.string() + " --resume -o x.h5 2>&1", &code);
  EXPECT_EQ(code, 1);
}
