// Mass-height relations: the linear relation against its formula, the cubic recovered from noisy
// pairs with coverage over many draws, numpy.polyfit as an independent fit, the monotonicity check,
// the CSV layouts and their defects, and the refusal to extrapolate.
#include "silo/calibration/mass_height.hpp"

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

// A soft packing: compressed at the bottom, h grows slightly faster than linearly at small m.
constexpr double c_true[4] = {0.005, 0.105, -0.0012, 0.00004};  // m, m/kg, m/kg^2, m/kg^3
constexpr double height_noise = 0.002;                          // m, reading the wall

double h_true(double m) { return c_true[0] + m * (c_true[1] + m * (c_true[2] + m * c_true[3])); }

// Two calibration sessions at 15 masses from 0.3 to 7.3 kg: 30 pairs.
MassHeightPairs synthetic_pairs(std::mt19937_64& rng, double noise = height_noise) {
  std::normal_distribution<double> gauss(0.0, noise);
  MassHeightPairs p;
  p.source = "synthetic";
  for (int session = 0; session < 2; ++session)
    for (int i = 0; i < 15; ++i) {
      const double m = 0.3 + 0.5 * i;
      p.pairs.push_back({m, h_true(m) + gauss(rng), 0});
    }
  return p;
}

CubicMassHeightOptions cubic_options() {
  CubicMassHeightOptions o;
  o.id = "hydrogel-mh";
  o.date = "2026-12-13";
  return o;
}

TEST(CubicMassHeight, RecoversNoiseFreeCubic) {
  std::mt19937_64 rng(1);
  const auto fit = fit_cubic_mass_height(synthetic_pairs(rng, 0.0), cubic_options());
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(fit.record.coefficients[k], c_true[k], 1e-12) << k;
  EXPECT_EQ(fit.record.kind, "cubic");
  EXPECT_EQ(fit.record.mass_min, 0.3);
  EXPECT_EQ(fit.record.mass_max, 7.3);
  EXPECT_EQ(fit.record.covariance.size(), 16u);
  EXPECT_GT(fit.min_slope, 0.0);
  EXPECT_LT(fit.record.residual_sd, 1e-12);
}

TEST(CubicMassHeight, CoverageOfHeightAndCoefficientsOverManyDraws) {
  std::mt19937_64 rng(424242);
  const int draws = 2000;
  const double probes[] = {0.5, 3.8, 7.0};
  int h1[3] = {0, 0, 0}, h2[3] = {0, 0, 0}, c1 = 0, c2 = 0;
  for (int d = 0; d < draws; ++d) {
    const auto fit = fit_cubic_mass_height(synthetic_pairs(rng), cubic_options());
    for (int i = 0; i < 3; ++i) {
      const Estimate h = fill_height_estimate(fit.record, probes[i]);
      const double z = std::abs(h.value - h_true(probes[i])) / h.sigma;
      h1[i] += z < 1;
      h2[i] += z < 2;
    }
    const double z = std::abs(fit.record.coefficients[3] - c_true[3]) / std::sqrt(fit.record.covariance[15]);
    c1 += z < 1;
    c2 += z < 2;
  }
  const double dof = 26;
  const double p1 = 1 - 2 * gsl_cdf_tdist_Q(1.0, dof), p2 = 1 - 2 * gsl_cdf_tdist_Q(2.0, dof);
  for (int i = 0; i < 4; ++i) {
    const int one = i < 3 ? h1[i] : c1, two = i < 3 ? h2[i] : c2;
    EXPECT_GT(one / double(draws), 0.64) << i;
    EXPECT_LT(one / double(draws), 0.71) << i;
    EXPECT_NEAR(one / double(draws), p1, 3 * std::sqrt(p1 * (1 - p1) / draws)) << i;  // 3 binomial sigma
    EXPECT_NEAR(two / double(draws), p2, 3 * std::sqrt(p2 * (1 - p2) / draws)) << i;
  }
}

TEST(CubicMassHeight, MatchesNumpyPolyfit) {
  std::mt19937_64 rng(5);
  const auto pairs = synthetic_pairs(rng);
  std::ostringstream csv;
  csv.precision(17);
  csv << "mass_in_silo_kg,fill_height_m\n";
  for (const auto& p : pairs.pairs) csv << p.mass << "," << p.height << "\n";
  const auto file = test::write_file("pairs.csv", csv.str());
  const std::string script = R"(
import sys, numpy as np
d = np.loadtxt(sys.argv[1], delimiter=',', skiprows=1)
x, y = d[:, 0], d[:, 1]
p, C = np.polyfit(x, y, 3, cov='unscaled')
C = C * np.sum((y - np.polyval(p, x))**2) / (len(x) - 4)
# polyfit orders from the highest power; reverse to c0..c3
p = p[::-1]; C = C[::-1, ::-1]
print(' '.join(repr(v) for v in p), ' '.join(repr(v) for v in C.ravel()))
)";
  const std::string out = test::run_python(script, file.string());
  if (out.empty()) GTEST_SKIP() << "no python3 with numpy";
  std::istringstream in(out);
  double c[4], cov[16];
  for (double& v : c) ASSERT_TRUE(in >> v) << out;
  for (double& v : cov) ASSERT_TRUE(in >> v) << out;
  const auto fit = fit_cubic_mass_height(read_mass_height_csv(file), cubic_options());
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(fit.record.coefficients[k], c[k], 1e-8 * std::sqrt(cov[5 * k])) << k;
  for (int k = 0; k < 16; ++k) EXPECT_NEAR(fit.record.covariance[k], cov[k], 1e-7 * std::abs(cov[k])) << k;
}

MassHeightPairs pairs_of(std::initializer_list<std::pair<double, double>> mh) {
  MassHeightPairs p;
  p.source = "pairs.csv";
  for (auto [m, h] : mh) p.pairs.push_back({m, h, 0});
  return p;
}

TEST(CubicMassHeight, RefusesNonMonotonicFitsWithAHint) {
  // h = m - 0.3 m^2 turns over at m = 1.67 kg.
  MassHeightPairs bent;
  bent.source = "pairs.csv";
  for (int i = 0; i <= 10; ++i) bent.pairs.push_back({0.3 * i, 0.3 * i - 0.3 * 0.09 * i * i, 0});
  try {
    fit_cubic_mass_height(bent, cubic_options());
    FAIL();
  } catch (const NumericalError& e) {
    EXPECT_NE(
        std::string(e.what()).find("pairs.csv: the fitted cubic is not monotonic over the calibrated range [0, 3]"),
        std::string::npos)
        << e.what();
  }
  // Discharged masses given as masses in the silo: the height falls everywhere.
  try {
    fit_cubic_mass_height(pairs_of({{0, 0.8}, {1, 0.7}, {2, 0.6}, {3, 0.5}, {4, 0.4}}), cubic_options());
    FAIL();
  } catch (const NumericalError& e) {
    EXPECT_NE(std::string(e.what()).find("are these discharged masses?"), std::string::npos) << e.what();
  }
}

TEST(CubicMassHeight, RefusesTooFewPairs) {
  EXPECT_THROW(fit_cubic_mass_height(pairs_of({{0, 0}, {1, 0.1}, {2, 0.2}, {3, 0.3}}), cubic_options()), InputError);
  EXPECT_THROW(fit_cubic_mass_height(pairs_of({{0, 0}, {1, 0.1}, {2, 0.2}, {2, 0.2}, {0, 0.0}}), cubic_options()),
               InputError);
  auto o = cubic_options();
  o.id.clear();
  EXPECT_THROW(fit_cubic_mass_height(pairs_of({{0, 0}, {1, .1}, {2, .2}, {3, .3}, {4, .4}}), o), ConfigError);
}

TEST(CubicMassHeight, RefusesExtrapolationUnlessAllowed) {
  std::mt19937_64 rng(2);
  const auto fit = fit_cubic_mass_height(synthetic_pairs(rng, 0.0), cubic_options());
  EXPECT_NEAR(fill_height(fit.record, 0.3), h_true(0.3), 1e-12);
  EXPECT_NEAR(fill_height(fit.record, 7.3), h_true(7.3), 1e-12);
  EXPECT_THROW(fill_height(fit.record, 0.29), ConfigError);
  EXPECT_THROW(fill_height(fit.record, 8.0), ConfigError);
  EXPECT_THROW(fill_height_sigma(fit.record, 8.0), ConfigError);
  EXPECT_NEAR(fill_height(fit.record, 8.0, true), h_true(8.0), 1e-12);
  EXPECT_FALSE(in_calibrated_range(fit.record, 8.0));
  EXPECT_TRUE(in_calibrated_range(fit.record, 1.0));
}

TEST(CubicMassHeight, MassAtHeightInvertsTheCubic) {
  std::mt19937_64 rng(3);
  const auto fit = fit_cubic_mass_height(synthetic_pairs(rng), cubic_options());
  for (double m : {0.3, 0.31, 2.0, 5.5, 7.3})
    EXPECT_NEAR(mass_at_height(fit.record, fill_height(fit.record, m)), m, 1e-12);
  EXPECT_THROW(mass_at_height(fit.record, 2.0), ConfigError);
  const double h_out = fill_height(fit.record, 7.6, true);
  EXPECT_NEAR(mass_at_height(fit.record, h_out, true), 7.6, 1e-12);
  LinearMassHeightOptions o;
  o.id = "lin";
  o.silo_diameter = 0.144;
  o.particle_density = 1000;
  o.packing_fraction = 0.6;
  const auto lin = linear_mass_height(o);
  EXPECT_NEAR(mass_at_height(lin, 0.144), 1000 * 0.6 * pi * 0.144 * 0.144 / 4 * 0.144, 1e-14);
}

TEST(LinearMassHeight, HeightIsMassOverDensityPackingAndCrossSection) {
  LinearMassHeightOptions o;
  o.id = "glass-mh";
  o.silo_diameter = 0.144;
  o.particle_density = 2500;
  o.packing_fraction = 0.62;
  const auto r = linear_mass_height(o);
  EXPECT_EQ(r.kind, "linear");
  const double per_metre = 2500 * 0.62 * pi * 0.144 * 0.144 / 4;  // kg per metre of fill
  EXPECT_NEAR(fill_height(r, per_metre * 0.5), 0.5, 1e-12);
  EXPECT_NEAR(fill_height_slope(r, 1.0), 1 / per_metre, 1e-15);
  EXPECT_TRUE(in_calibrated_range(r, 1e3));
  // sigma: 1 % on rho, 2 % on phi, 0.5 % on D (counts twice) and 10 g on m.
  const double m = 10.0, h = m / per_metre;
  const double s = fill_height_sigma(r, m, 0.01, {0.005 * 0.144, 0.01 * 2500, 0.02 * 0.62});
  EXPECT_NEAR(s, h * std::sqrt(1e-6 + 1e-4 + 4e-4 + 4 * 0.25e-4), 1e-12);
}

TEST(LinearMassHeight, ValidatesUnits) {
  LinearMassHeightOptions o;
  o.id = "x";
  o.silo_diameter = 144;  // mm by mistake
  o.particle_density = 1000;
  o.packing_fraction = 0.6;
  EXPECT_NE(o.validate().value_or("").find("metres"), std::string::npos);
  o.silo_diameter = 0.144;
  o.particle_density = 1.05;  // g/cm^3
  EXPECT_NE(o.validate().value_or("").find("kg/m^3"), std::string::npos);
  o.particle_density = 1050;
  o.packing_fraction = 60;
  EXPECT_THROW(linear_mass_height(o), ConfigError);
}

std::string read_error(const std::string& text, double total = not_given) {
  std::istringstream in(text);
  try {
    parse_mass_height_csv(in, "pairs.csv", total);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(MassHeightRead, LayoutsAndDefects) {
  std::istringstream a("discharged_mass_kg,fill_height_mm\n0,700\n2.5,450\n");
  const auto p = parse_mass_height_csv(a, "pairs.csv", 7.0);
  ASSERT_EQ(p.pairs.size(), 2u);
  EXPECT_DOUBLE_EQ(p.pairs[1].mass, 4.5);
  EXPECT_DOUBLE_EQ(p.pairs[1].height, 0.45);
  EXPECT_NE(read_error("discharged_mass_kg,fill_height_m\n0,0.7\n").find("--total-mass"), std::string::npos);
  EXPECT_NE(read_error("mass_in_silo_kg,fill_height_m\n1,0.1\n", 7.0).find("use discharged_mass_kg"),
            std::string::npos);
  EXPECT_NE(read_error("mass_in_silo_kg,discharged_mass_kg,fill_height_m\n").find("exactly one mass column"),
            std::string::npos);
  EXPECT_NE(read_error("mass_in_silo_kg,height\n").find("unknown column 'height'"), std::string::npos);
  EXPECT_EQ(read_error("mass_in_silo_kg,fill_height_m\n1,0.1\n2,\n"), "pairs.csv:3: fill_height_m: empty cell");
  EXPECT_EQ(read_error("mass_in_silo_kg,fill_height_m\n1,0.1\n2,-0.2\n"),
            "pairs.csv:3: fill_height_m: negative height -0.2");
  EXPECT_NE(
      read_error("discharged_mass_kg,fill_height_m\n8,0.1\n", 7.0).find("pairs.csv:2: discharged mass 8 kg exceeds"),
      std::string::npos);
  // A decimal comma splits the row into too many cells.
  EXPECT_NE(read_error("mass_in_silo_kg,fill_height_m\n1,0.1\n2,0,2\n").find("pairs.csv:3: 3 cells"),
            std::string::npos);
}

}  // namespace
}  // namespace silo::calibration
