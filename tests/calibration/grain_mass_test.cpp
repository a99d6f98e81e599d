// Unit grain mass: mean and standard error against hand computation, coverage over many draws
// against Student's t, and the defects of weighings.
#include "silo/calibration/grain_mass.hpp"

#include <gsl/gsl_cdf.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "silo/core/error.hpp"

namespace silo::calibration {
namespace {

GrainMassOptions options() {
  GrainMassOptions o;
  o.id = "hydrogel-2026-12-13";
  o.material = "hydrogel";
  o.date = "2026-12-13";
  return o;
}

TEST(GrainMass, MeanAndStandardErrorPerGrain) {
  const std::vector<double> w{0.0351, 0.0349, 0.0353};
  const auto r = estimate_grain_mass(w, options());
  EXPECT_NEAR(r.record.mass, 0.0351 / 200, 1e-15);
  // sd of (0.0351, 0.0349, 0.0353) = 0.0002; sem = 0.0002 / sqrt(3) / 200
  EXPECT_NEAR(r.weighing_sd, 0.0002, 1e-12);
  EXPECT_NEAR(r.record.sem, 0.0002 / std::sqrt(3.0) / 200, 1e-15);
  EXPECT_EQ(r.record.weighings, 3);
  EXPECT_EQ(r.record.grains_per_weighing, 200);
  EXPECT_EQ(r.record.material, "hydrogel");
  EXPECT_TRUE(r.warnings.empty());
}

TEST(GrainMass, SingleWeighingUsesTheBalanceSigma) {
  const std::vector<double> w{0.0351};
  auto o = options();
  const auto no_sigma = estimate_grain_mass(w, o);
  EXPECT_FALSE(is_given(no_sigma.record.sem));
  ASSERT_EQ(no_sigma.warnings.size(), 1u);
  o.balance_sigma = 1e-5;
  const auto with_sigma = estimate_grain_mass(w, o);
  EXPECT_NEAR(with_sigma.record.sem, 1e-5 / 200, 1e-18);
}

TEST(GrainMass, CoverageOverManyDrawsFollowsStudentT) {
  // Five weighings of 200 grains with a 1 % grain-to-grain spread in the sample mass.
  std::mt19937_64 rng(11);
  std::normal_distribution<double> gauss(0.035, 0.00035);
  const int draws = 2000;
  int one = 0, two = 0;
  for (int d = 0; d < draws; ++d) {
    std::vector<double> w(5);
    for (double& x : w) x = gauss(rng);
    const auto r = estimate_grain_mass(w, options());
    const double z = std::abs(r.record.mass - 0.035 / 200) / r.record.sem;
    one += z < 1;
    two += z < 2;
  }
  // With 4 degrees of freedom the 1-sigma interval covers 0.626, not 0.683 (docs/calibration.md).
  const double p1 = 1 - 2 * gsl_cdf_tdist_Q(1.0, 4), p2 = 1 - 2 * gsl_cdf_tdist_Q(2.0, 4);
  EXPECT_NEAR(one / double(draws), p1, 3 * std::sqrt(p1 * (1 - p1) / draws));  // 3 binomial sigma
  EXPECT_NEAR(two / double(draws), p2, 3 * std::sqrt(p2 * (1 - p2) / draws));
}

TEST(GrainMass, RefusesBadWeighingsAndWarnsOnGramsAndOutliers) {
  EXPECT_THROW(estimate_grain_mass(std::vector<double>{}, options()), InputError);
  EXPECT_THROW(estimate_grain_mass(std::vector<double>{0.035, 0.0}, options()), InputError);
  EXPECT_THROW(estimate_grain_mass(std::vector<double>{0.035, -0.035}, options()), InputError);
  EXPECT_THROW(estimate_grain_mass(std::vector<double>{0.035, NAN}, options()), InputError);
  auto o = options();
  o.grains_per_weighing = 0;
  EXPECT_THROW(estimate_grain_mass(std::vector<double>{0.035}, o), ConfigError);
  const auto grams = estimate_grain_mass(std::vector<double>{35.1, 34.9, 35.0}, options());
  ASSERT_FALSE(grams.warnings.empty());
  EXPECT_NE(grams.warnings.back().find("in kg?"), std::string::npos);
  const auto outlier = estimate_grain_mass(std::vector<double>{0.0351, 0.0349, 0.0350, 0.0330}, options());
  ASSERT_FALSE(outlier.warnings.empty());
  EXPECT_NE(outlier.warnings[0].find("weighing 4"), std::string::npos);
}

}  // namespace
}  // namespace silo::calibration
