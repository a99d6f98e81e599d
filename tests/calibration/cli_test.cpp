// `silo calibrate ...` as a user runs it, on the samples in data_samples/calibration: the reports,
// the records they write (read back through core's reader), and the errors on bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "calibration_test_util.hpp"
#include "silo/calibration/load_cell.hpp"
#include "silo/calibration/mass_height.hpp"
#include "silo/calibration/uncertainty.hpp"
#include "silo/core/calibration_record.hpp"

namespace silo::calibration {
namespace {

namespace fs = std::filesystem;
const std::string samples = std::string(SILO_SOURCE_DIR) + "/data_samples/calibration/";

using Run = CommandRun;  // status and stdout + stderr

Run silo(const std::string& args) {
  if (!fs::exists(SILO_CLI)) return {};
  return run_shell(std::string(SILO_CLI) + " " + args);
}

#define REQUIRE_CLI() \
  if (!fs::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first"

TEST(CalibrateCli, LoadCellWritesARecordCoreReadsBack) {
  REQUIRE_CLI();
  const auto out = test::temp_path("basal.toml");
  const auto r = silo("calibrate load-cell " + samples + "basal_points.csv --channel basal_force --id basal-a " +
                      "--date 2026-12-13 -o " + out.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("gain    0.0002499999 +- 1e-08 N/count"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("wrote " + out.string()), std::string::npos) << r.output;
  const auto cell = calibration_record::read_load_cell(out);
  EXPECT_EQ(cell.id, "basal-a");
  EXPECT_EQ(cell.unit, "N");
  EXPECT_NEAR(cell.gain, 2.5e-4, 5 * cell.gain_se);  // the generator's gain
  EXPECT_NEAR(cell.apply(7000.0), 0.0, 5 * cell.apply_sigma(7000.0));
  EXPECT_EQ(cell.points, 26);
  // A second run refuses to overwrite the record.
  const auto again =
      silo("calibrate load-cell " + samples + "basal_points.csv --channel basal_force -o " + out.string());
  EXPECT_EQ(again.status, 1);
  EXPECT_NE(again.output.find("exists"), std::string::npos) << again.output;
}

TEST(CalibrateCli, LoadCellDefectsGiveOneLineErrors) {
  REQUIRE_CLI();
  const auto r = silo("calibrate load-cell " + samples + "points_with_defects.csv --channel basal_force -o x.toml");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("silo: error: " + samples + "points_with_defects.csv:4: counts: empty cell"),
            std::string::npos)
      << r.output;
  const auto skip =
      silo("calibrate load-cell " + samples + "points_with_defects.csv --channel basal_force --skip-incomplete");
  EXPECT_EQ(skip.status, 1);
  EXPECT_NE(skip.output.find("points_with_defects.csv:6: mass_kg: negative mass -1 kg"), std::string::npos)
      << skip.output;
  EXPECT_FALSE(fs::exists("x.toml"));
  EXPECT_EQ(silo("calibrate load-cell " + samples + "basal_points.csv").status, 2);  // --channel missing
}

TEST(CalibrateCli, GrainMassAndCubicMassHeight) {
  REQUIRE_CLI();
  const auto grain = test::temp_path("grain.toml");
  auto r = silo("calibrate grain-mass --grains 200 --weighing 0.0351 --weighing 0.0349 --weighing 0.0352 -o " +
                grain.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NEAR(calibration_record::read_grain_mass(grain).mass, 0.10520 / 3 / 200, 1e-12);

  const auto mh = test::temp_path("mh.toml");
  r = silo("calibrate mass-height " + samples + "mass_height_pairs.csv --cubic --total-mass 7.5 --at 3 -o " +
           mh.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("monotonic"), std::string::npos) << r.output;
  const auto rel = calibration_record::read_mass_height(mh);
  EXPECT_EQ(rel.kind, "cubic");
  EXPECT_EQ(rel.covariance.size(), 16u);
  EXPECT_EQ(rel.mass_min, 0.5);
  EXPECT_EQ(rel.mass_max, 7.5);
  // The generator's relation, within 4 reported sigma at a few masses.
  for (double m : {1.0, 4.0, 7.0}) {
    const double truth = 0.005 + 0.105 * m - 0.0012 * m * m + 4e-5 * m * m * m;
    EXPECT_NEAR(rel.height(m), truth, 4 * fill_height_sigma(rel, m) + 0.0005) << m;
    EXPECT_DOUBLE_EQ(rel.height(m), fill_height(rel, m));  // core's evaluation and ours agree
  }
  r = silo("calibrate mass-height " + samples + "mass_height_pairs.csv --cubic");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("--total-mass"), std::string::npos) << r.output;
  r = silo("calibrate mass-height --linear --silo-diameter 144 --density 2500 --packing-fraction 0.62");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("give it in metres"), std::string::npos) << r.output;
}

TEST(CalibrationRecords, FitsRoundTripThroughTomlExactly) {
  std::mt19937_64 rng(1);
  LoadCellPoints pts;
  std::normal_distribution<double> gauss(0.0, 10.0);
  for (int i = 0; i <= 10; ++i) pts.points.push_back({0.5 * i, 1000.0 + 4e4 * i + gauss(rng), Direction::loading, 0});
  LoadCellFitOptions o;
  o.id = "rt";
  o.channel = "basal_force";
  const auto fit = fit_load_cell(pts, o);
  const auto path = test::temp_path("rt.toml");
  calibration_record::write(path, fit.record);
  const auto back = calibration_record::read_load_cell(path);
  EXPECT_EQ(back.gain, fit.record.gain);
  EXPECT_EQ(back.offset, fit.record.offset);
  EXPECT_EQ(back.gain_offset_cov, fit.record.gain_offset_cov);
  EXPECT_EQ(back.nonlinearity_pct_fs, fit.record.nonlinearity_pct_fs);
  EXPECT_EQ(back.notes, fit.record.notes);
}

}  // namespace
}  // namespace silo::calibration
