// silo analyze as a user runs it: a raw results file in (counts + load-cell records, or values),
// /discharge out with the shared column names, the metadata and the repair events.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include "silo/analysis/analyze_run.hpp"
#include "silo/core/calibration_record.hpp"
#include "silo/core/names.hpp"
#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace {

// 60 s at 1 kHz: 4 kg at 0.1 kg/s from t = 5 s; counts through gain 1e-5 kg/count, 1e-3 N/count.
silo::results::Run synthetic_raw(bool counts, unsigned seed = 2) {
  silo::results::Run run;
  run.metadata.title = "synthetic discharge";
  run.metadata.silo_diameter = 0.144;
  run.metadata.particle_density = 1040;
  run.metadata.packing_fraction = 0.62;
  run.metadata.unit_grain_mass = 2.2e-4;
  silo::results::RawRecording raw;
  raw.nominal_rate_hz = 1000;
  raw.device = "synthetic";
  silo::results::RawChannel m{silo::names::discharged_mass_channel, "mass", counts ? "count" : "kg", {}, {}, {}};
  silo::results::RawChannel f{silo::names::basal_force_channel, "force", counts ? "count" : "N", {}, {}, {}};
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, 1);
  for (std::size_t i = 0; i < 60000; ++i) {
    const double t = static_cast<double>(i) * 1e-3;
    const double mass = std::clamp(0.1 * (t - 5), 0.0, 4.0) + 1e-3 * noise(rng);
    const double force = 0.4 * 9.81 * (4.0 - std::clamp(0.1 * (t - 5), 0.0, 4.0)) + 0.02 * noise(rng);
    raw.time.push_back(t);
    if (counts) {
      m.counts.push_back(static_cast<std::int32_t>(std::lround(mass / 1e-5)));
      f.counts.push_back(static_cast<std::int32_t>(std::lround(force / 1e-3)));
    } else {
      m.values.push_back(mass);
      f.values.push_back(force);
    }
  }
  m.unit = counts ? "count" : "kg";
  f.unit = counts ? "count" : "N";
  raw.channels = {m, f};
  run.raw = raw;
  return run;
}

void write_load_cells(const std::filesystem::path& dir) {
  silo::calibration_record::LoadCell mc;
  mc.id = "mass-cell";
  mc.channel = silo::names::discharged_mass_channel;
  mc.date = "2026-12-13";
  mc.quantity = "mass";
  mc.unit = "kg";
  mc.gain = 1e-5;
  mc.offset = 0;
  mc.gain_se = 1e-8;
  mc.offset_se = 1e-4;
  mc.points = 5;
  silo::calibration_record::write(dir / "mass.toml", mc);
  auto fc = mc;
  fc.id = "force-cell";
  fc.channel = silo::names::basal_force_channel;
  fc.quantity = "force";
  fc.unit = "N";
  fc.gain = 1e-3;
  fc.gain_se = 2e-6;
  fc.offset_se = 1e-3;
  silo::calibration_record::write(dir / "force.toml", fc);
}

}  // namespace

TEST(AnalyzeCli, CountsWithLoadCellRecordsGiveTheSharedColumns) {
  TempDir dir;
  silo::results::write(dir.path / "raw.h5", synthetic_raw(true));
  write_load_cells(dir.path);
  int rc = -1;
  const auto out = run_command(std::string(SILO_CLI) + " analyze " + (dir.path / "raw.h5").string() + " -o " +
                                   (dir.path / "curves.h5").string() + " -c " + (dir.path / "mass.toml").string() +
                                   " -c " + (dir.path / "force.toml").string() + " 2>&1",
                               &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto run = silo::results::read(dir.path / "curves.h5");
  ASSERT_TRUE(run.discharge.has_value());
  const auto& d = *run.discharge;
  for (const char* c : {silo::names::time, silo::names::discharged_mass, silo::names::flow_rate,
                        silo::names::flow_rate_grains, silo::names::basal_force, silo::names::basal_force_normalized,
                        silo::names::fill_height, silo::names::flags, "flow_rate_err", "basal_force_err"})
    EXPECT_TRUE(d.has(c)) << c;
  const auto& q = d.at(silo::names::flow_rate).values;
  EXPECT_NEAR(q[30000], 0.1, 5e-4);
  EXPECT_NEAR(d.at(silo::names::flow_rate_grains).values[30000], 0.1 / 2.2e-4, 3);
  EXPECT_NEAR(d.at("flow_rate_err").values[30000], 0.1 * 1e-3, 1e-5);
  const double area_density = 1040 * 0.62 * silo::pi * 0.144 * 0.144 / 4;
  EXPECT_NEAR(d.at(silo::names::fill_height).values[0], 4.0 / area_density, 2e-3);
  EXPECT_NEAR(*run.metadata.extra.get("discharge_start"), 5.0, 0.02);
  EXPECT_TRUE(run.metadata.extra.get_text("smoothing").has_value());
  EXPECT_EQ(run.metadata.calibrations.size(), 2u);
  bool start_event = false;
  for (const auto& e : run.events) start_event |= e.kind == "discharge_start";
  EXPECT_TRUE(start_event);
}

TEST(AnalyzeCli, CountsWithoutRecordIsAOneLineError) {
  TempDir dir;
  silo::results::write(dir.path / "raw.h5", synthetic_raw(true));
  int rc = -1;
  const auto out = run_command(std::string(SILO_CLI) + " analyze " + (dir.path / "raw.h5").string() + " -o " +
                                   (dir.path / "curves.h5").string() + " 2>&1",
                               &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_NE(out.find("silo: error: raw channel 'discharged_mass' holds only counts"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "curves.h5"));
}

TEST(AnalyzeRun, RepairsAreInTheEventLog) {
  auto raw = synthetic_raw(false);
  auto& r = *raw.raw;
  r.channels[0].values[20000] = std::nan("");
  silo::analysis::AnalyzeOptions o;
  const auto out = silo::analysis::analyze_run(raw, o);
  bool nan_event = false;
  for (const auto& e : out.events) nan_event |= e.kind == "nan_value" && e.sample_index == 20000;
  EXPECT_TRUE(nan_event);
  EXPECT_TRUE(out.discharge->has(silo::names::fill_height));  // linear relation from the metadata
  EXPECT_EQ(*out.metadata.extra.get_text("mass_height"), "linear, from the run metadata (rho_p, phi, D_silo)");
}

TEST(AnalyzeRun, MissingCountsAreRepairedAndARecordRecalibratesStoredValues) {
  auto raw = synthetic_raw(true);
  raw.raw->channels.resize(1);  // the scale only
  auto& mass = raw.raw->channels[0];
  for (std::size_t i = 30000; i < 30005; ++i) mass.counts[i] = silo::results::missing_count;  // an import's empty cells
  // Values from an earlier, wrong calibration: the record given now converts the counts instead.
  mass.values.assign(mass.counts.size(), 123.0);
  mass.unit = "kg";
  silo::calibration_record::LoadCell cell;
  cell.id = "mass-cell";
  cell.channel = silo::names::discharged_mass_channel;
  cell.quantity = "mass";
  cell.unit = "kg";
  cell.gain = 1e-5;
  cell.offset = 0;
  silo::analysis::AnalyzeOptions o;
  o.calibrations.emplace_back(cell, "mass.toml");
  o.discharge.silo_diameter = 0.15;  // an explicit option overrides the metadata's 0.144 ...
  const auto out = silo::analysis::analyze_run(raw, o);
  bool repaired = false;
  for (const auto& e : out.events) repaired |= e.kind == "nan_value" && e.sample_index == 30000 && e.count == 5;
  EXPECT_TRUE(repaired);
  EXPECT_NEAR(out.discharge->at(silo::names::flow_rate).values[30002], 0.1, 5e-3);  // not 123 kg
  EXPECT_DOUBLE_EQ(out.metadata.silo_diameter, 0.15);  // ... and is what the output says it used
  EXPECT_DOUBLE_EQ(out.metadata.unit_grain_mass, 2.2e-4);
}

TEST(InspectCli, ShowsRateGapsAndThe50HzLine) {
  TempDir dir;
  auto run = synthetic_raw(false);
  auto& raw = *run.raw;
  for (std::size_t i = 0; i < raw.frames(); ++i)
    raw.channels[1].values[i] += 0.5 * std::sin(2 * silo::pi * 50 * raw.time[i]);
  // a 10-frame gap
  raw.time.erase(raw.time.begin() + 1000, raw.time.begin() + 1010);
  for (auto& c : raw.channels) c.values.erase(c.values.begin() + 1000, c.values.begin() + 1010);
  silo::results::write(dir.path / "raw.h5", run);
  int rc = -1;
  const auto out = run_command(std::string(SILO_CLI) + " inspect " + (dir.path / "raw.h5").string() + " --csv " +
                                   (dir.path / "psd.csv").string() + " 2>&1",
                               &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("measured 1000 Hz"), std::string::npos) << out;
  EXPECT_NE(out.find("gaps: 1 (longest 0.011 s)"), std::string::npos) << out;
  EXPECT_NE(out.find("50.049 Hz"), std::string::npos) << out;  // the 4096-point bin nearest 50 Hz
  EXPECT_TRUE(std::filesystem::exists(dir.path / "psd.csv"));
}
