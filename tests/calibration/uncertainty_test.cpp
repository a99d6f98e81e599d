// Propagation helpers against Monte Carlo and closed forms.
#include "silo/calibration/uncertainty.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "silo/calibration/mass_height.hpp"
#include "silo/core/error.hpp"

namespace silo::calibration {
namespace {

calibration_record::LoadCell cell() {
  calibration_record::LoadCell c;
  c.id = "c";
  c.gain = 2.5e-4;
  c.offset = -1.7;
  c.gain_se = 2e-7;
  c.offset_se = 4e-3;
  c.gain_offset_cov = -0.6 * 2e-7 * 4e-3;  // correlation -0.6
  return c;
}

// Draw (gain, offset) from their bivariate normal and compare the spread of the applied value.
TEST(Uncertainty, CalibratedSigmaMatchesMonteCarloOfTheCovariance) {
  const auto c = cell();
  std::mt19937_64 rng(8);
  std::normal_distribution<double> g(0.0, 1.0);
  const double rho = c.gain_offset_cov / (c.gain_se * c.offset_se);
  const double counts = 150000.0, counts_sigma = 5.0;
  const int n = 200000;
  double sum = 0, sum2 = 0;
  for (int i = 0; i < n; ++i) {
    const double z1 = g(rng), z2 = g(rng), z3 = g(rng);
    const double gain = c.gain + c.gain_se * z1;
    const double offset = c.offset + c.offset_se * (rho * z1 + std::sqrt(1 - rho * rho) * z2);
    const double v = gain * (counts + counts_sigma * z3) + offset;
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(calibrated_sigma(c, counts, counts_sigma), sd, 0.01 * sd);
  EXPECT_NEAR(calibrated(c, counts).value, c.gain * counts + c.offset, 1e-12);
  // core's LoadCell::apply_sigma is the same propagation without the reading's own noise.
  EXPECT_NEAR(calibrated_sigma(c, counts), c.apply_sigma(counts), 1e-15);
}

TEST(Uncertainty, CoverageFactorIsStudentT) {
  EXPECT_NEAR(coverage_factor(4), 2.776445, 1e-6);  // tables of Student's t
  EXPECT_NEAR(coverage_factor(40), 2.021075, 1e-6);
  EXPECT_NEAR(coverage_factor(1000000, 0.6826894921), 1.0, 1e-5);
  EXPECT_THROW(coverage_factor(0), ConfigError);
  EXPECT_THROW(coverage_factor(5, 1.0), ConfigError);
}

TEST(Uncertainty, RatesAndDifferencesCarryOnlyTheGain) {
  const auto c = cell();
  EXPECT_NEAR(rate_sigma(c, 0.2), 0.2 * 2e-7 / 2.5e-4, 1e-15);
  EXPECT_NEAR(rate_sigma(c, -0.2), 0.2 * 2e-7 / 2.5e-4, 1e-15);
  EXPECT_NEAR(difference_sigma(c, 1000, 41000), 40000 * 2e-7, 1e-15);
}

TEST(Uncertainty, GrainsPerSecondAddsRelativeErrors) {
  calibration_record::GrainMass gm;
  gm.id = "g";
  gm.mass = 1.75e-4;
  gm.sem = 1.75e-6;                                      // 1 %
  const Estimate q = grains_per_second(0.1, 0.002, gm);  // 2 %
  EXPECT_NEAR(q.value, 0.1 / 1.75e-4, 1e-9);
  EXPECT_NEAR(q.sigma, q.value * std::sqrt(0.02 * 0.02 + 0.01 * 0.01), 1e-9);
  EXPECT_NEAR(grains_per_second(0.0, 0.002, gm).sigma, 0.002 / 1.75e-4, 1e-9);
  gm.mass = 0;
  EXPECT_THROW(grains_per_second(0.1, 0.0, gm), ConfigError);
}

TEST(Uncertainty, CubicHeightSigmaIsJacobianSandwich) {
  calibration_record::MassHeight r;
  r.id = "mh";
  r.kind = "cubic";
  r.coefficients = {0.01, 0.1, -0.001, 0.00005};
  r.mass_min = 0;
  r.mass_max = 8;
  r.covariance.assign(16, 0.0);
  r.covariance[0] = 1e-6;                     // var c0
  r.covariance[5] = 4e-8;                     // var c1
  r.covariance[1] = r.covariance[4] = -1e-7;  // cov c0 c1
  const double m = 3.0;
  const double var = 1e-6 + m * m * 4e-8 + 2 * m * -1e-7;
  EXPECT_NEAR(fill_height_sigma(r, m), std::sqrt(var), 1e-15);
  const double slope = 0.1 - 2 * 0.001 * m + 3 * 0.00005 * m * m;
  EXPECT_NEAR(fill_height_sigma(r, m, 0.05), std::sqrt(var + slope * slope * 0.0025), 1e-15);
  r.covariance.resize(3);
  EXPECT_THROW(fill_height_sigma(r, m), ConfigError);
}

}  // namespace
}  // namespace silo::calibration
