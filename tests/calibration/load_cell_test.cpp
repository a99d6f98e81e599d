// Load-cell calibration: recovery of a known line with coverage over many noise draws, the
// definitions of nonlinearity and hysteresis on hand-computable data, the defects of real
// calibration sheets, and an independent check against numpy.polyfit and closed-form sums.
#include "silo/calibration/load_cell.hpp"

#include <gsl/gsl_cdf.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <sstream>

#include "calibration_test_util.hpp"
#include "silo/calibration/uncertainty.hpp"
#include "silo/core/error.hpp"

namespace silo::calibration {
namespace {

using calibration_record::LoadCell;

LoadCellPoints parse(const std::string& text, const LoadCellReadOptions& options = {}) {
  std::istringstream in(text);
  return parse_load_cell_csv(in, "points.csv", options);
}

LoadCellFitOptions basal_options() {
  LoadCellFitOptions o;
  o.id = "basal-test";
  o.channel = "basal_force";
  o.date = "2026-12-13";
  return o;
}

// Two loading/unloading cycles, 0..5 kg in 0.5 kg steps: 42 readings. True line: F = gain*c + offset.
constexpr double true_gain = 2.5e-4;   // N per count
constexpr double true_offset = -1.75;  // N
constexpr double counts_noise = 12.0;  // counts, 1 sigma

LoadCellPoints synthetic_cycles(std::mt19937_64& rng, double noise = counts_noise) {
  std::normal_distribution<double> gauss(0.0, noise);
  LoadCellPoints pts;
  pts.source = "synthetic";
  for (int cycle = 0; cycle < 2; ++cycle) {
    std::vector<std::pair<int, Direction>> steps;
    for (int i = 0; i <= 10; ++i) steps.emplace_back(i, Direction::loading);
    for (int i = 9; i >= 0; --i) steps.emplace_back(i, Direction::unloading);
    for (auto [i, dir] : steps) {
      const double mass = 0.5 * i;
      const double force = mass * standard_gravity;
      pts.points.push_back({mass, (force - true_offset) / true_gain + gauss(rng), dir, 0});
    }
  }
  return pts;
}

TEST(LoadCellFit, RecoversNoiseFreeLineExactly) {
  std::mt19937_64 rng(1);
  const auto fit = fit_load_cell(synthetic_cycles(rng, 0.0), basal_options());
  EXPECT_NEAR(fit.record.gain, true_gain, 1e-12 * true_gain);
  EXPECT_NEAR(fit.record.offset, true_offset, 1e-9);
  EXPECT_LT(fit.record.residual_sd, 1e-9);
  EXPECT_LT(fit.record.nonlinearity_pct_fs, 1e-9);
  EXPECT_LT(fit.record.hysteresis_pct_fs, 1e-9);
  EXPECT_EQ(fit.record.points, 42);
  EXPECT_EQ(fit.record.unit, "N");
  EXPECT_EQ(fit.record.quantity, "force");
  EXPECT_NEAR(fit.record.full_scale, 5.0 * standard_gravity, 1e-12);
  EXPECT_NEAR(fit.zero_counts, -true_offset / true_gain, 1e-6);
  EXPECT_EQ(fit.levels.size(), 11u);
}

// The reported standard errors must be honest: over many noise draws the truth lies within 1 and 2
// reported sigma as often as Student's t with n - 2 degrees of freedom says (0.677 and 0.948 for 40).
TEST(LoadCellFit, CoverageOfGainOffsetAndAppliedValueOverManyDraws) {
  std::mt19937_64 rng(20261213);
  const int draws = 2000;
  int gain1 = 0, gain2 = 0, off1 = 0, off2 = 0, val1 = 0, val2 = 0;
  double sd_sum = 0.0;
  const double probe_counts = (30.0 - true_offset) / true_gain;  // a reading of 30 N
  for (int d = 0; d < draws; ++d) {
    const auto fit = fit_load_cell(synthetic_cycles(rng), basal_options());
    const auto& r = fit.record;
    const double zg = std::abs(r.gain - true_gain) / r.gain_se;
    const double zo = std::abs(r.offset - true_offset) / r.offset_se;
    const Estimate v = calibrated(r, probe_counts);
    const double zv = std::abs(v.value - 30.0) / v.sigma;
    gain1 += zg < 1;
    gain2 += zg < 2;
    off1 += zo < 1;
    off2 += zo < 2;
    val1 += zv < 1;
    val2 += zv < 2;
    sd_sum += r.residual_sd;
  }
  const double dof = 40;
  const double p1 = 1 - 2 * gsl_cdf_tdist_Q(1.0, dof), p2 = 1 - 2 * gsl_cdf_tdist_Q(2.0, dof);
  for (int hits : {gain1, off1, val1}) {
    EXPECT_GT(hits / double(draws), 0.65);
    EXPECT_LT(hits / double(draws), 0.71);
    EXPECT_NEAR(hits / double(draws), p1, 3 * std::sqrt(p1 * (1 - p1) / draws));  // 3 binomial sigma
  }
  for (int hits : {gain2, off2, val2}) {
    EXPECT_NEAR(hits / double(draws), 0.95, 0.015);
    EXPECT_NEAR(hits / double(draws), p2, 3 * std::sqrt(p2 * (1 - p2) / draws));
  }
  // The residual scatter estimates the noise in force units.
  EXPECT_NEAR(sd_sum / draws, counts_noise * true_gain, 0.02 * counts_noise * true_gain);
}

// Closed-form least squares from the sums, an implementation independent of GSL.
TEST(LoadCellFit, MatchesClosedFormSums) {
  std::mt19937_64 rng(7);
  const auto pts = synthetic_cycles(rng);
  const auto fit = fit_load_cell(pts, basal_options());
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const auto& p : pts.points) {
    const double x = p.counts, y = p.mass * standard_gravity;
    n += 1;
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double xbar = sx / n, ybar = sy / n;
  const double Sxx = sxx - n * xbar * xbar, Sxy = sxy - n * xbar * ybar;
  const double slope = Sxy / Sxx, intercept = ybar - slope * xbar;
  double ss = 0;
  for (const auto& p : pts.points) ss += std::pow(p.mass * standard_gravity - (intercept + slope * p.counts), 2);
  const double s2 = ss / (n - 2);
  EXPECT_NEAR(fit.record.gain, slope, 1e-9 * std::abs(slope));
  EXPECT_NEAR(fit.record.offset, intercept, 1e-6 * fit.record.offset_se);
  EXPECT_NEAR(fit.record.gain_se, std::sqrt(s2 / Sxx), 1e-6 * fit.record.gain_se);
  EXPECT_NEAR(fit.record.offset_se, std::sqrt(s2 * (1 / n + xbar * xbar / Sxx)), 1e-6 * fit.record.offset_se);
  EXPECT_NEAR(fit.record.gain_offset_cov, -xbar * s2 / Sxx, 1e-6 * std::abs(fit.record.gain_offset_cov));
}

// numpy.polyfit(deg=1, cov='unscaled') times s^2 = chi^2/(n-2) is the same estimator.
TEST(LoadCellFit, MatchesNumpyPolyfit) {
  std::mt19937_64 rng(99);
  const auto pts = synthetic_cycles(rng);
  std::ostringstream csv;
  csv.precision(17);
  csv << "mass_kg,counts\n";
  for (const auto& p : pts.points) csv << p.mass << "," << p.counts << "\n";
  const auto file = test::write_file("points.csv", csv.str());
  const std::string script = R"(
import sys, numpy as np
d = np.loadtxt(sys.argv[1], delimiter=',', skiprows=1)
x, y = d[:, 1], d[:, 0] * 9.80665
p, C = np.polyfit(x, y, 1, cov='unscaled')
s2 = np.sum((y - np.polyval(p, x))**2) / (len(x) - 2)
C = C * s2
print(repr(p[0]), repr(p[1]), repr(np.sqrt(C[0, 0])), repr(np.sqrt(C[1, 1])), repr(C[0, 1]))
)";
  const std::string out = test::run_python(script, file.string());
  if (out.empty()) GTEST_SKIP() << "no python3 with numpy";
  std::istringstream in(out);
  double gain, offset, gain_se, offset_se, cov;
  ASSERT_TRUE(in >> gain >> offset >> gain_se >> offset_se >> cov) << out;
  const auto fit = fit_load_cell(read_load_cell_csv(file), basal_options());
  EXPECT_NEAR(fit.record.gain, gain, 1e-9 * std::abs(gain));
  EXPECT_NEAR(fit.record.offset, offset, 1e-6 * offset_se);
  EXPECT_NEAR(fit.record.gain_se, gain_se, 1e-6 * gain_se);
  EXPECT_NEAR(fit.record.offset_se, offset_se, 1e-6 * offset_se);
  EXPECT_NEAR(fit.record.gain_offset_cov, cov, 1e-6 * std::abs(cov));
}

// Counts 0, 1000, 2000 at masses 0, 1 + delta, 2 (discharge scale, kg): the least-squares line has
// slope 1e-3 and intercept delta/3, the middle point deviates by -2 delta/3 and the ends by delta/3:
// nonlinearity = (2 delta / 3) / 2 kg.
TEST(LoadCellFit, NonlinearityIsMaxLevelDeviationOverFullScale) {
  const double delta = 0.03;
  std::ostringstream csv;
  csv << "mass_kg,counts,direction\n0,0,up\n" << 1 + delta << ",1000,up\n2,2000,up\n";
  auto o = basal_options();
  o.channel = "discharged_mass";
  const auto fit = fit_load_cell(parse(csv.str()), o);
  EXPECT_EQ(fit.record.unit, "kg");
  EXPECT_NEAR(fit.record.gain, 1e-3, 1e-15);
  EXPECT_NEAR(fit.record.offset, delta / 3, 1e-12);
  EXPECT_NEAR(fit.record.nonlinearity_pct_fs, 100 * (2 * delta / 3) / 2.0, 1e-9);
  EXPECT_NEAR(fit.residuals[1], -2 * delta / 3, 1e-12);
  bool warned = false;
  for (const auto& w : fit.warnings) warned |= w.find("nonlinearity") != std::string::npos;
  EXPECT_TRUE(warned);                                   // 1 % > the default 0.1 %
  EXPECT_FALSE(is_given(fit.record.hysteresis_pct_fs));  // loading only
}

// Unloading reads 8 counts higher than loading at the interior masses: the hysteresis is the
// indicated difference gain * 8 counts over full scale, wherever the line lies.
TEST(LoadCellFit, HysteresisIsUnloadingMinusLoadingOverFullScale) {
  std::ostringstream csv;
  csv << "mass_kg,counts,direction\n";
  for (int i = 0; i <= 4; ++i) csv << i << "," << 1000 * i + 50 << ",loading\n";
  for (int i = 3; i >= 0; --i) csv << i << "," << 1000 * i + 50 + (i > 0 ? 8 : 0) << ",unloading\n";
  auto o = basal_options();
  o.channel = "discharged_mass";
  const auto fit = fit_load_cell(parse(csv.str()), o);
  EXPECT_NEAR(fit.record.hysteresis_pct_fs, 100 * fit.record.gain * 8 / 4.0, 1e-9);
  EXPECT_NEAR(fit.record.gain, 1e-3, 2e-5);
}

TEST(LoadCellTare, ShiftsOffsetAndLeavesOnlyTheTareNoiseAtTheTarePoint) {
  std::mt19937_64 rng(3);
  const auto fit = fit_load_cell(synthetic_cycles(rng), basal_options());
  const LoadCell t = tare(fit.record, 12345.0, 2.0);
  EXPECT_EQ(t.gain, fit.record.gain);
  EXPECT_NEAR(t.gain * 12345.0 + t.offset, 0.0, 1e-12);
  // At the tare reading the gain's error does not act: sigma = gain * sigma(tare).
  EXPECT_NEAR(calibrated_sigma(t, 12345.0), t.gain * 2.0, 1e-9 * t.gain * 2.0);
  EXPECT_THROW(tare(fit.record, 1.0, -1.0), ConfigError);
}

TEST(LoadCellRead, InfersDirectionFromRowOrder) {
  const auto pts = parse("mass_kg,counts\n0,10\n1,1010\n2,2010\n2,2011\n1,1012\n0,12\n");
  ASSERT_EQ(pts.points.size(), 6u);
  const Direction want[] = {Direction::loading, Direction::loading,   Direction::loading,
                            Direction::loading, Direction::unloading, Direction::unloading};
  for (std::size_t i = 0; i < 6; ++i) EXPECT_EQ(pts.points[i].direction, want[i]) << i;
  EXPECT_EQ(pts.points[3].line, 5);
  ASSERT_FALSE(pts.warnings.empty());
  EXPECT_NE(pts.warnings.back().find("inferred"), std::string::npos);
}

TEST(LoadCellRead, ToleratesCommentsBlankLinesCrlfBomAndColumnOrder) {
  const auto pts = parse("\xEF\xBB\xBF# rig A\r\n\r\nCounts , Mass_kg,note\r\n100,0,empty pan\r\n1100, 1 ,\r\n,,\r\n");
  ASSERT_EQ(pts.points.size(), 2u);
  EXPECT_EQ(pts.points[1].mass, 1.0);
  EXPECT_EQ(pts.points[1].counts, 1100.0);
  EXPECT_EQ(pts.points[1].line, 5);
}

std::string error_of(const std::string& text, const LoadCellReadOptions& options = {}) {
  try {
    parse(text, options);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(LoadCellRead, RefusesDefectsNamingFileAndLine) {
  EXPECT_EQ(error_of("mass_kg,counts\n0,10\n-0.5,20\n"),
            "points.csv:3: mass_kg: negative mass -0.5 kg (the cells are calibrated in compression: a sign error, "
            "or a tare in the mass column? --allow-negative-masses accepts it)");
  EXPECT_NE(error_of("mass_kg,counts\n0,10\n0.5,\n").find("points.csv:3: counts: empty cell"), std::string::npos);
  EXPECT_NE(error_of("mass_kg,counts\n0,10\n,20\n").find("points.csv:3: mass_kg: empty cell"), std::string::npos);
  EXPECT_EQ(error_of("mass_kg,counts\n0,10\n1,12o4\n"), "points.csv:3: counts: '12o4' is not a number");
  EXPECT_EQ(error_of("mass_kg,counts\n0,10\n1,nan\n"), "points.csv:3: counts: 'nan' is not finite");
  EXPECT_EQ(error_of("mass_kg,counts\n0,10\n1,0\n"),
            "points.csv:3: counts: exactly 0 at mass 1 kg (a missing reading written as 0?)");
  EXPECT_NE(error_of("mass_kg,counts\n0,10,3\n").find("points.csv:2: 3 cells"), std::string::npos);
  EXPECT_NE(error_of("mass_kg,counts\n0,10\n1,20,sideways\n").find("points.csv:3: 3 cells"), std::string::npos);
  EXPECT_NE(error_of("mass_kg,counts,direction\n1,20,sideways\n").find("points.csv:2: direction: 'sideways'"),
            std::string::npos);
  EXPECT_NE(error_of("mass_g,counts\n").find("unknown column 'mass_g'"), std::string::npos);
  EXPECT_NE(error_of("0,10\n1,20\n").find("looks like data"), std::string::npos);
  EXPECT_NE(error_of("mass_kg;counts\n0;10\n").find("separator"), std::string::npos);
  EXPECT_NE(error_of("# only a comment\n").find("no header"), std::string::npos);
  EXPECT_NE(error_of("mass_kg,counts,counts\n").find("duplicate column"), std::string::npos);
  EXPECT_NE(error_of("\x7f"
                     "ELF\x02\x01\x01\n")
                .find("points.csv:1: not a text CSV file"),
            std::string::npos);
}

// Template rows "0,0" left at the end of a sheet, beside a real zero of ~7000 counts.
TEST(LoadCellRead, RefusesUnfilledZeroRowsButAcceptsATaredZero) {
  const std::string sheet = "mass_kg,counts\n0,7003\n1,47001\n2,87002\n0,7004\n0,0\n0,0\n";
  EXPECT_EQ(error_of(sheet),
            "points.csv:6: mass 0 and counts exactly 0, while the zero-load reading at line 2 is 7003 counts (an "
            "unfilled row? delete it, or skip incomplete rows with --skip-incomplete)");
  LoadCellReadOptions skip;
  skip.skip_incomplete_rows = true;
  const auto pts = parse(sheet, skip);
  EXPECT_EQ(pts.points.size(), 4u);
  EXPECT_NE(pts.warnings.at(1).find("points.csv:7: row skipped"), std::string::npos);
  // An amplifier tared to read 0 at no load: every zero-load reading is 0, and that is kept.
  EXPECT_EQ(parse("mass_kg,counts\n0,0\n1,40001\n2,80002\n0,0\n").points.size(), 4u);
}

TEST(LoadCellRead, OptionsAdmitNegativeMassesAndSkipIncompleteRows) {
  LoadCellReadOptions o;
  o.allow_negative_masses = true;
  EXPECT_EQ(parse("mass_kg,counts\n-1,10\n1,20\n", o).points.size(), 2u);
  o.skip_incomplete_rows = true;
  const auto pts = parse("mass_kg,counts\n0,10\n0.5,\n1,0\n1,1010\n", o);
  ASSERT_EQ(pts.points.size(), 2u);
  ASSERT_EQ(pts.warnings.size(), 3u);  // two skipped rows, inferred directions
  EXPECT_NE(pts.warnings[0].find("points.csv:3: row skipped"), std::string::npos);
  EXPECT_NE(pts.warnings[1].find("points.csv:4: row skipped"), std::string::npos);
  // Non-numeric cells are never skipped: they are typos, not missing readings.
  EXPECT_THROW(parse("mass_kg,counts\n0,abc\n", o), InputError);
}

TEST(LoadCellFit, RefusesTooFewMassesOrPointsAndDeadChannels) {
  auto o = basal_options();
  EXPECT_THROW(fit_load_cell(parse("mass_kg,counts\n1,10\n1,11\n1,12\n"), o), InputError);
  try {
    fit_load_cell(parse("mass_kg,counts\n0,10\n0,11\n0,12\n"), o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("at least two distinct masses"), std::string::npos) << e.what();
  }
  EXPECT_THROW(fit_load_cell(parse("mass_kg,counts\n0,10\n1,1010\n"), o), InputError);
  EXPECT_THROW(fit_load_cell(parse("mass_kg,counts\n0,10\n1,10\n2,10\n"), o), InputError);
  EXPECT_THROW(fit_load_cell(LoadCellPoints{}, o), InputError);
  o.id.clear();
  EXPECT_THROW(fit_load_cell(parse("mass_kg,counts\n0,10\n1,1010\n2,2010\n"), o), ConfigError);
  o = basal_options();
  o.channel = "basal";
  EXPECT_THROW(fit_load_cell(parse("mass_kg,counts\n0,10\n1,1010\n2,2010\n"), o), ConfigError);
}

TEST(LoadCellFit, WarnsOnRepeatedZerosZeroDriftAndCopiedRows) {
  // Zero read five times (between every step, drifting by 30 counts), one row copied.
  const auto pts = parse("mass_kg,counts\n0,100\n1,1100\n0,110\n2,2100\n2,2100\n0,120\n0,130\n0,130\n");
  auto o = basal_options();
  o.channel = "discharged_mass";
  const auto fit = fit_load_cell(pts, o);
  std::string all;
  for (const auto& w : fit.warnings) all += w + "\n";
  EXPECT_NE(all.find("zero dominates"), std::string::npos) << all;
  EXPECT_NE(all.find("zero-load readings spread"), std::string::npos) << all;
  EXPECT_NE(all.find("points.csv:6: repeats the previous row"), std::string::npos) << all;
  EXPECT_NE(all.find("points.csv:9: repeats the previous row"), std::string::npos) << all;
  EXPECT_NEAR(fit.zero_return, fit.record.gain * 30, 1e-9);
}

}  // namespace
}  // namespace silo::calibration
