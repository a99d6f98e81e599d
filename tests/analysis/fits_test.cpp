// Fits recover known parameters, and their 1-sigma errors are honest: over many noise draws the
// true value lies within one standard error in about 68 % of the fits (binomial sd ~2.6 % for 300).
#include "silo/analysis/fits.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "silo/analysis/discharge.hpp"
#include "silo/core/error.hpp"
#include "silo/core/names.hpp"

namespace sa = silo::analysis;

namespace {
const silo::results::FitParameter& param(const silo::results::FitRecord& r, const std::string& name) {
  for (const auto& p : r.parameters)
    if (p.name == name) return p;
  throw std::runtime_error("no parameter " + name);
}
double beverloo(double C, double k, double rho_b, double d, double D) {
  return C * rho_b * std::sqrt(silo::standard_gravity) * std::pow(D - k * d, 2.5);
}
}  // namespace

TEST(Beverloo, RecoversParametersWithHonestCoverage) {
  const double C = 0.58, k = 1.4, rho_b = 700, d = 6.92e-3;
  const std::vector<double> D{0.025, 0.03, 0.035, 0.04, 0.05, 0.06};
  std::mt19937_64 rng(42);
  std::normal_distribution<double> noise(0, 1);
  int inside_C = 0, inside_k = 0;
  const int draws = 300;
  for (int t = 0; t < draws; ++t) {
    sa::BeverlooData data;
    data.bulk_density = rho_b;
    data.grain_diameter = d;
    data.orifice_diameter = D;
    for (double Di : D) {
      const double q = beverloo(C, k, rho_b, d, Di);
      data.flow_rate.push_back(q * (1 + 0.02 * noise(rng)));
      data.flow_rate_err.push_back(0.02 * q);
    }
    const auto r = sa::fit_beverloo(data);
    ASSERT_EQ(r.termination, silo::results::Termination::converged) << r.message;
    inside_C += std::fabs(param(r, "C").value - C) < param(r, "C").std_error;
    inside_k += std::fabs(param(r, "k").value - k) < param(r, "k").std_error;
    if (t == 0) {
      EXPECT_NEAR(param(r, "C").value, C, 5 * param(r, "C").std_error);
      EXPECT_EQ(r.residuals.rows(), D.size());
      EXPECT_EQ(r.correlation.size(), 4u);
    }
  }
  // With N - p = 4 degrees of freedom the scaled errors follow Student's t: P(|t_4| < 1) = 0.63.
  std::printf("beverloo coverage: C %.3f, k %.3f\n", inside_C / double(draws), inside_k / double(draws));
  EXPECT_NEAR(inside_C / double(draws), 0.63, 0.08);
  EXPECT_NEAR(inside_k / double(draws), 0.63, 0.08);
}

TEST(Beverloo, BadInput) {
  sa::BeverlooData data;
  data.orifice_diameter = {0.02, 0.03};
  data.flow_rate = {0.1, 0.2};
  data.bulk_density = 700;
  data.grain_diameter = 0.007;
  EXPECT_THROW(sa::fit_beverloo(data), silo::InputError);
  data.bulk_density = silo::not_given;
  EXPECT_THROW(sa::fit_beverloo(data), silo::ConfigError);
}

TEST(Janssen, RecoversSaturationLengthWithHonestCoverage) {
  const double a = 120.0, h1 = 0.05, lambda = 0.12;  // N/m, m, m
  auto F = [&](double h) { return h <= h1 ? a * h : a * (h1 + lambda * (1 - std::exp(-(h - h1) / lambda))); };
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0, 0.1);
  int inside_l = 0, inside_h1 = 0;
  const int draws = 300;
  for (int t = 0; t < draws; ++t) {
    sa::JanssenData data;
    for (int i = 1; i <= 80; ++i) {
      const double h = 0.008 * i;
      data.fill_height.push_back(h);
      data.basal_force.push_back(F(h) + noise(rng));
    }
    const auto r = sa::fit_janssen(data);
    ASSERT_EQ(r.termination, silo::results::Termination::converged) << r.message;
    inside_l += std::fabs(param(r, "saturation_length").value - lambda) < param(r, "saturation_length").std_error;
    inside_h1 += std::fabs(param(r, "hydrostatic_height").value - h1) < param(r, "hydrostatic_height").std_error;
    if (t == 0) {
      EXPECT_NEAR(param(r, "saturation_length").value, lambda, 0.01);
      EXPECT_NEAR(param(r, "hydrostatic_slope").value, a, 5);
      EXPECT_NEAR(*r.attributes.get("saturation_force"), a * (h1 + lambda), 1.0);
    }
  }
  std::printf("janssen coverage: lambda %.3f, h1 %.3f\n", inside_l / double(draws), inside_h1 / double(draws));
  EXPECT_NEAR(inside_l / double(draws), 0.68, 0.08);
  EXPECT_NEAR(inside_h1 / double(draws), 0.68, 0.10);
}

TEST(Janssen, FixedHydrostaticSlope) {
  sa::JanssenData data;
  for (int i = 1; i <= 50; ++i) {
    const double h = 0.01 * i;
    data.fill_height.push_back(h);
    data.basal_force.push_back(100 * 0.1 * (1 - std::exp(-h / 0.1)));  // pure Janssen, h1 = 0
  }
  data.hydrostatic_slope = 100;
  const auto r = sa::fit_janssen(data);
  EXPECT_EQ(r.termination, silo::results::Termination::converged);
  EXPECT_TRUE(param(r, "hydrostatic_slope").fixed);
  EXPECT_DOUBLE_EQ(param(r, "hydrostatic_slope").value, 100);
  EXPECT_NEAR(param(r, "saturation_length").value, 0.1, 1e-6);
  EXPECT_NEAR(param(r, "hydrostatic_height").value, 0.0, 1e-6);
}

TEST(Janssen, AHydrostaticCurveLeavesTheSaturationUndetermined) {
  // Soft grains on a low-friction wall (the paper's hydrogel, mu = 0.03): the Janssen length is
  // several silo heights, F_b = a h over the whole filling, and neither h1 nor lambda is constrained.
  sa::JanssenData data;
  for (int i = 1; i <= 16; ++i) {
    const double h = 0.0375 * i;
    data.fill_height.push_back(h);
    data.basal_force.push_back(116.6 * h * (1 + 0.01 * ((i % 3) - 1)));
  }
  const auto r = sa::fit_janssen(data);
  EXPECT_NEAR(param(r, "hydrostatic_slope").value, 116.6, 2.0);
  EXPECT_GT(param(r, "hydrostatic_slope").std_error, 0.0);
  // Either the direction is degenerate (no error: "not determined", never a zero error) or its
  // error is as large as the filling itself.
  const double h_max = data.fill_height.back();
  for (const char* name : {"hydrostatic_height", "saturation_length"}) {
    const double se = param(r, name).std_error;
    if (std::isnan(se))
      EXPECT_NE(r.message.find(std::string(name) + " is not determined by the data"), std::string::npos) << r.message;
    else
      EXPECT_GT(se, 0.5 * h_max) << name;
  }
  // The same curve ending exactly at the top of a hydrostatic fill (h1 at its bound): degenerate.
  for (auto& f : data.basal_force) f = 116.6 * data.fill_height[static_cast<std::size_t>(&f - data.basal_force.data())];
  const auto exact = sa::fit_janssen(data);
  for (const char* name : {"hydrostatic_height", "saturation_length"}) {
    const double se = param(exact, name).std_error;
    EXPECT_TRUE(std::isnan(se) || se > 0.5 * h_max) << name << " +- " << se;
    EXPECT_NE(se, 0.0) << name;
  }
}

TEST(IntegratedAutocorrelation, MovingAverageOfWhiteNoise) {
  // A box average of width w has tau = w exactly (sum of rho_k = (w - k)/w over |k| < w).
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0, 1);
  std::vector<double> white(200000), r;
  for (auto& v : white) v = noise(rng);
  const std::size_t w = 20;
  for (std::size_t i = 0; i + w < white.size(); ++i) {
    double s = 0;
    for (std::size_t k = 0; k < w; ++k) s += white[i + k];
    r.push_back(s / static_cast<double>(w));
  }
  EXPECT_NEAR(sa::integrated_autocorrelation(r), 20.0, 1.5);
}

namespace {
// A discharge table with Q = q0 + g h + correlated noise (a box average of white noise).
silo::results::Table gradient_table(double q0, double g, std::mt19937_64& rng) {
  std::normal_distribution<double> noise(0, 1e-3);
  const std::size_t n = 20000, w = 25;
  std::vector<double> white(n + w);
  for (auto& v : white) v = noise(rng);
  std::vector<double> h(n), q(n), fl(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    h[i] = 0.8 * (1 - static_cast<double>(i) / static_cast<double>(n));
    double s = 0;
    for (std::size_t k = 0; k < w; ++k) s += white[i + k];
    q[i] = q0 + g * h[i] + s / static_cast<double>(w);
  }
  silo::results::Table t;
  t.set(silo::names::fill_height, "m", h);
  t.set(silo::names::flow_rate, "kg/s", q);
  t.set(silo::names::flags, "1", fl);
  return t;
}
}  // namespace

TEST(NetGradient, RecoversSlopeWithHonestCoverageOnCorrelatedNoise) {
  std::mt19937_64 rng(11);
  const double D = 0.144, q0 = 0.08, g = 0.02;
  int inside = 0;
  const int draws = 200;
  for (int t = 0; t < draws; ++t) {
    const auto tab = gradient_table(q0, g, rng);
    const auto r = sa::net_gradient(tab, D);
    const auto& p = param(r, "net_gradient");
    inside += std::fabs(p.value - g * D) < p.std_error;
  }
  std::printf("net gradient coverage: %.3f\n", inside / double(draws));
  EXPECT_NEAR(inside / double(draws), 0.68, 0.09);
}

TEST(SteadyFlowRate, OfAnAnalysedDischargeWithHonestCoverage) {
  // The full chain: constant Q, white noise on the mass; the mean Q over D_silo < h < h0.
  silo::calibration_record::MassHeight mh;
  mh.kind = "linear";
  mh.silo_diameter = 0.144;
  mh.particle_density = 1000;
  mh.packing_fraction = 0.6;
  sa::DischargeOptions o;
  o.mass_height = mh;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0, 1);
  int inside = 0;
  const int draws = 40;
  for (int t = 0; t < draws; ++t) {
    std::vector<double> tt, m;
    tt.reserve(45000);
    for (std::size_t i = 0; i < 45000; ++i) {
      const double ti = static_cast<double>(i) * 1e-3;
      tt.push_back(ti);
      m.push_back(std::clamp(0.1 * (ti - 2), 0.0, 4.0) + 2e-3 * noise(rng));
    }
    const auto r = sa::analyze_discharge(tt, m, {}, o);
    const auto s = sa::steady_flow_rate(r.table, 0.144);
    inside += std::fabs(param(s, "Q").value - 0.1) < param(s, "Q").std_error;
  }
  std::printf("steady flow rate coverage: %.3f\n", inside / double(draws));
  EXPECT_NEAR(inside / double(draws), 0.68, 0.16);  // 40 draws: binomial sd 7 %
}

// An average on an h grid has h increasing along the rows and time running backwards; the opening
// margin must be measured from the earliest sample, not the first row (regression).
TEST(NetGradient, OnAnAverageWhoseTimeRunsBackwards) {
  std::mt19937_64 rng(5);
  auto tab = gradient_table(0.08, 0.02, rng);
  auto h = tab.at(silo::names::fill_height).values;
  std::reverse(h.begin(), h.end());
  auto q = tab.at(silo::names::flow_rate).values;
  std::reverse(q.begin(), q.end());
  std::vector<double> t(h.size());
  for (std::size_t i = 0; i < h.size(); ++i) t[i] = 100.0 * (1 - h[i] / 0.8);  // h falls with time
  silo::results::Table avg;
  avg.set(silo::names::fill_height, "m", h);
  avg.set(silo::names::time, "s", t);
  avg.set(silo::names::flow_rate, "kg/s", q);
  const auto r = sa::net_gradient(avg, 0.144);
  const auto& p = param(r, "net_gradient");
  EXPECT_NEAR(p.value, 0.02 * 0.144, 4 * p.std_error);
}
