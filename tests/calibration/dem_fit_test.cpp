// The DEM calibration: objective and bad input, the surrogate machinery on an analytic stand-in
// (recovery and coverage), a clogged design point, and the twin test with the DEM.
#include "silo/dem_fit/dem_fit.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <random>
#include <set>

#include "calibration_test_util.hpp"
#include "silo/analysis/discharge.hpp"
#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/dem_fit/detail/surrogate.hpp"
#include "silo/simulation/liggghts.hpp"

namespace cal = silo::dem_fit;
namespace res = silo::results;
using silo::InputError;

namespace {

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

// The analytic stand-in: Q(h) and F_b/W(h) as smooth functions of (log10 Y_m, e_n), the paper's
// trend (both stiffer and less elastic grains flow slower, Y_m the stronger effect).
double stand_in_q(double h, double u, double e) { return 0.05 * (1 + h) * std::exp(-0.25 * (u - 5)) * (1 + 0.15 * e); }
double stand_in_f(double h, double u, double e) {
  return (1 - std::exp(-3 * h)) * (1 + 0.1 * (u - 5)) * (1 - 0.2 * e * e);
}

res::Run curve_run(double u, double e, double h_lo, double h_hi, double sigma_q, double sigma_f,
                   std::mt19937_64* noise) {
  std::normal_distribution<double> g(0, 1);
  std::vector<double> h, q, f, qs, fs;
  for (int i = 0; i < 200; ++i) {
    const double hi = h_hi - (h_hi - h_lo) * i / 199.0;
    h.push_back(hi);
    q.push_back(stand_in_q(hi, u, e) + (noise ? sigma_q * g(*noise) : 0.0));
    f.push_back(stand_in_f(hi, u, e) + (noise ? sigma_f * g(*noise) : 0.0));
    qs.push_back(sigma_q);
    fs.push_back(sigma_f);
  }
  res::Run r;
  r.metadata.source = res::Source::simulation;
  r.discharge.emplace();
  r.discharge->set(silo::names::fill_height, "m", h);
  r.discharge->set(silo::names::flow_rate, "kg/s", q);
  r.discharge->set(silo::names::basal_force_normalized, "1", f);
  if (noise) {
    r.discharge->set(std::string(silo::names::flow_rate) + "_sem", "kg/s", qs);
    r.discharge->set(std::string(silo::names::basal_force_normalized) + "_sem", "1", fs);
  }
  return r;
}

cal::DemFitOptions two_parameter_options() {
  cal::DemFitOptions o;
  o.parameters = cal::parse_dem_parameters("youngs_modulus=5e4:5e5,restitution=0.2:0.8");
  o.objective.grid_points = 10;
  o.confirm = false;
  return o;
}

}  // namespace

TEST(DemFitInput, DesignAndOutputWordsRoundTrip) {
  for (auto d : {cal::Design::lhs, cal::Design::grid, cal::Design::levels})
    EXPECT_EQ(cal::parse_design(cal::to_string(d)), d);
  for (auto b : {cal::YoungsBasis::log10, cal::YoungsBasis::overlap})
    EXPECT_EQ(cal::parse_youngs_basis(cal::to_string(b)), b);
  EXPECT_EQ(cal::to_string(cal::Design::levels), "levels");
  EXPECT_FALSE(cal::parse_youngs_basis("log").has_value());
  for (auto o : {cal::SurrogateOutputs::summary, cal::SurrogateOutputs::bins})
    EXPECT_EQ(cal::parse_surrogate_outputs(cal::to_string(o)), o);
  EXPECT_EQ(cal::to_string(cal::Design::lhs), "lhs");
  EXPECT_EQ(cal::to_string(cal::SurrogateOutputs::summary), "summary");
  EXPECT_FALSE(cal::parse_design("latin").has_value());
  EXPECT_FALSE(cal::parse_surrogate_outputs("bin").has_value());
}

TEST(DemFitInput, ParametersByNameWithBounds) {
  const auto ps = cal::parse_dem_parameters("restitution,youngs_modulus=1e5:1e6");
  ASSERT_EQ(ps.size(), 2u);
  EXPECT_EQ(ps[0].name, "restitution");
  EXPECT_DOUBLE_EQ(ps[1].lower, 1e5);
  EXPECT_DOUBLE_EQ(ps[1].upper, 1e6);
  EXPECT_NEAR(cal::to_coordinate(ps[1], 1e5), 5.0, 1e-12);
  EXPECT_NEAR(cal::from_coordinate(ps[1], 5.5), std::pow(10, 5.5), 1e-6);
  EXPECT_NE(message_of([] { cal::parse_dem_parameters("stiffness"); }).find("unknown DEM parameter 'stiffness'"),
            std::string::npos);
  EXPECT_NE(message_of([] { cal::parse_dem_parameters("restitution=0.5:1.5"); }).find("not valid"), std::string::npos);
  EXPECT_NE(message_of([] { cal::parse_dem_parameters("friction,friction"); }).find("twice"), std::string::npos);
}

TEST(DemFitInput, ParameterOutsideItsBounds) {
  const auto ps = cal::parse_dem_parameters("youngs_modulus=1e5:1e6,restitution=0.2:0.8");
  silo::simulation::SiloConfig base;
  const auto c = cal::with_parameters(base, ps, {2e5, 0.3});
  EXPECT_DOUBLE_EQ(c.youngs_modulus, 2e5);
  EXPECT_DOUBLE_EQ(c.restitution, 0.3);
  const auto msg = message_of([&] { cal::with_parameters(base, ps, {2e5, 0.9}); });
  EXPECT_NE(msg.find("restitution = 0.9 is outside its bounds [0.2, 0.8]"), std::string::npos) << msg;
  // the direct path refuses a start outside the bounds before any DEM run
  auto o = two_parameter_options();
  o.parameters[0].start = 1e7;
  const auto exp = curve_run(5, 0.5, 0, 0.2, 1e-3, 1e-2, nullptr);
  const auto m2 = message_of([&] { cal::fit_dem_direct(exp, base, o); });
  EXPECT_NE(m2.find("youngs_modulus = 1e+07 is outside its bounds"), std::string::npos) << m2;
}

TEST(DemFitInput, NoOverlapInFillHeight) {
  const auto exp = curve_run(5, 0.5, 0.10, 0.20, 1e-3, 1e-2, nullptr);
  const auto sim = curve_run(5, 0.5, 0.25, 0.40, 0, 0, nullptr);
  const auto msg = message_of([&] { cal::DemObjective(exp, {&sim}); });
  EXPECT_NE(msg.find("do not overlap in h"), std::string::npos) << msg;
  EXPECT_NE(msg.find("experiment 0.1..0.2 m"), std::string::npos) << msg;
  EXPECT_NE(msg.find("simulation 0.25..0.4 m"), std::string::npos) << msg;
}

TEST(DemFitObjective, GridOverlapBandsAndFloor) {
  auto exp = curve_run(5, 0.5, 0.0, 0.30, 1e-3, 0.0, nullptr);
  exp.discharge->set(std::string(silo::names::flow_rate) + "_sem", "kg/s",
                     std::vector<double>(exp.discharge->rows(), 5e-3));
  const auto sim = curve_run(5.2, 0.5, 0.05, 0.40, 0, 0, nullptr);
  const cal::DemObjective obj(exp, {&sim});
  ASSERT_EQ(obj.grid().size(), 20u);
  const double w = (0.30 - 0.05) / 20;
  EXPECT_NEAR(obj.grid().front(), 0.05 + w / 2, 1e-12);
  EXPECT_NEAR(obj.grid().back(), 0.30 - w / 2, 1e-12);
  ASSERT_EQ(obj.size(), 40u);
  EXPECT_NEAR(obj.band()[0], 5e-3, 1e-12);  // the measured sem
  // no band for F_b/W: the floor, 1 % of the curve's rms
  double ss = 0;
  for (std::size_t k = 20; k < 40; ++k) ss += obj.measured()[k] * obj.measured()[k];
  EXPECT_NEAR(obj.band()[25], 0.01 * std::sqrt(ss / 20), 1e-12);
  // residuals: the bin mean of a line is the line at the centre
  const auto r = obj.residuals(sim);
  const double h = obj.grid()[3];
  EXPECT_NEAR(r[3], (stand_in_q(h, 5.2, 0.5) - stand_in_q(h, 5, 0.5)) / 5e-3, 0.01);
}

TEST(DemFitObjective, BasalForceOfTheRunIsNormalisedByTheExperimentsWeight) {
  // The rig divides F_b by the W(D_silo) of its mass-height record, the DEM by its own: the same
  // basal force in newtons must compare as equal.
  const double w_rig = 15.7, w_dem = 16.8;
  auto exp = curve_run(5, 0.5, 0.0, 0.30, 0, 0, nullptr);
  auto sim = curve_run(5, 0.5, 0.0, 0.30, 0, 0, nullptr);
  const auto fb_over_w = exp.discharge->at(silo::names::basal_force_normalized).values;
  std::vector<double> newtons, dem_normalised;
  for (double v : fb_over_w) newtons.push_back(v * w_rig), dem_normalised.push_back(v * w_rig / w_dem);
  exp.metadata.extra.set("column_weight", w_rig, "N");
  sim.discharge->set(silo::names::basal_force, "N", newtons);
  sim.discharge->set(silo::names::basal_force_normalized, "1", dem_normalised);
  const cal::DemObjective obj(exp, {&sim});
  EXPECT_DOUBLE_EQ(obj.experiment_weight(), w_rig);
  const auto r = obj.residuals(sim);
  for (std::size_t k = 0; k < r.size(); ++k) EXPECT_NEAR(r[k], 0.0, 1e-9) << k;
  // without the experiment's W each curve keeps its own: 7 % apart
  exp.metadata.extra.quantities.erase("column_weight");
  const cal::DemObjective own(exp, {&sim});
  EXPECT_TRUE(std::isnan(own.experiment_weight()));
  const auto y = own.simulated(sim);
  EXPECT_NEAR(y[25] / own.measured()[25], w_rig / w_dem, 1e-9);
}

TEST(DemFitSurrogate, RecoversAnalyticStandInWithHonestCoverage) {
  auto o = two_parameter_options();
  o.design_points = 16;
  o.objective.relative_floor = 1e-4;  // the bands given are the truth: no floor
  const auto design = cal::make_design(o);
  ASSERT_EQ(design.size(), 16u);
  // Latin hypercube: one point in each of the 16 strata of every coordinate
  for (std::size_t i = 0; i < 2; ++i) {
    std::vector<int> seen(16, 0);
    for (const auto& pt : design) {
      const double u = (cal::to_coordinate(o.parameters[i], pt.values[i]) -
                        cal::to_coordinate(o.parameters[i], o.parameters[i].lower)) /
                       (cal::to_coordinate(o.parameters[i], o.parameters[i].upper) -
                        cal::to_coordinate(o.parameters[i], o.parameters[i].lower));
      ++seen[static_cast<std::size_t>(u * 16)];
    }
    for (int s : seen) EXPECT_EQ(s, 1);
  }
  const double u_true = std::log10(1.6e5), e_true = 0.45;
  std::mt19937_64 rng(7);
  int covered_u = 0, covered_e = 0, converged = 0;
  const int trials = 200;
  double mean_u = 0, mean_e = 0;
  const auto noiseless = curve_run(u_true, e_true, 0.02, 0.3, 0, 0, nullptr);
  // the surrogate from the (noise-free) design
  std::vector<std::vector<double>> x, y;
  const auto exp0 = curve_run(u_true, e_true, 0.02, 0.3, 2e-4, 2e-3, &rng);
  std::vector<res::Run> runs;
  for (const auto& pt : design)
    runs.push_back(curve_run(std::log10(pt.values[0]), pt.values[1], 0.0, 0.35, 0, 0, nullptr));
  std::vector<const res::Run*> ptrs;
  for (const auto& r : runs) ptrs.push_back(&r);
  const cal::DemObjective obj0(exp0, ptrs, o.objective);
  for (std::size_t k = 0; k < design.size(); ++k) {
    x.push_back({std::log10(design[k].values[0]), design[k].values[1]});
    y.push_back(obj0.simulated(runs[k]));
  }
  const cal::detail::ResponseSurface surface(x, y);
  for (int t = 0; t < trials; ++t) {
    const auto exp = curve_run(u_true, e_true, 0.02, 0.3, 2e-4, 2e-3, &rng);
    const cal::DemObjective obj(exp, ptrs, o.objective);
    const auto f = cal::detail::fit_surface(surface, obj.measured(), obj.band(), {std::log10(5e4), 0.2},
                                            {std::log10(5e5), 0.8}, {5.0, 0.5});
    converged += f.termination == silo::results::Termination::converged;
    ASSERT_EQ(f.covariance.size(), 4u);
    mean_u += f.x[0] / trials;
    mean_e += f.x[1] / trials;
    covered_u += std::fabs(f.x[0] - u_true) < std::sqrt(f.covariance[0]);
    covered_e += std::fabs(f.x[1] - e_true) < std::sqrt(f.covariance[3]);
  }
  std::printf("coverage of +-1 se: log10 Y_m %d/%d, e_n %d/%d\n", covered_u, trials, covered_e, trials);
  EXPECT_EQ(converged, trials);
  EXPECT_NEAR(mean_u, u_true, 0.01);
  EXPECT_NEAR(mean_e, e_true, 0.02);
  // 1-sigma coverage 68.3 %; 200 trials: +-3.3 % binomial
  EXPECT_GT(covered_u, 0.58 * trials);
  EXPECT_LT(covered_u, 0.78 * trials);
  EXPECT_GT(covered_e, 0.58 * trials);
  EXPECT_LT(covered_e, 0.78 * trials);
  (void)noiseless;
}

namespace {

// A noisy stand-in of the DEM: every "run" (design point or experiment) has a random offset and tilt
// common to all h (as a DEM run's packing shifts its whole curve) plus independent noise per sample.
res::Run noisy_run(double u, double e, double h_lo, double h_hi, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0, 1);
  auto r = curve_run(u, e, h_lo, h_hi, 0, 0, nullptr);
  auto q = r.discharge->at(silo::names::flow_rate).values;
  auto f = r.discharge->at(silo::names::basal_force_normalized).values;
  const auto& h = r.discharge->at(silo::names::fill_height).values;
  const double q0 = 1.5e-3 * g(rng), q1 = 4e-3 * g(rng), f0 = 0.02 * g(rng);
  for (std::size_t i = 0; i < h.size(); ++i) {
    q[i] += q0 + q1 * (h[i] - 0.15) + 1e-3 * g(rng);
    f[i] += f0 + 0.01 * g(rng);
  }
  r.discharge->set(silo::names::flow_rate, "kg/s", q);
  r.discharge->set(silo::names::basal_force_normalized, "1", f);
  return r;
}

// One trial of the stand-in: the design's runs and an experiment drawn afresh, their objective and
// the surface's points. The objective points into the runs, so a trial stays where it was made.
struct StandInTrial {
  std::vector<res::Run> runs;
  res::Run experiment;
  std::unique_ptr<cal::DemObjective> objective;
  std::vector<std::vector<double>> x, y;
};

std::unique_ptr<StandInTrial> stand_in_trial(const std::vector<cal::DesignPoint>& design,
                                             const cal::DemObjectiveOptions& options, double u_true, double e_true,
                                             std::mt19937_64& rng) {
  auto t = std::make_unique<StandInTrial>();
  for (const auto& pt : design) t->runs.push_back(noisy_run(std::log10(pt.values[0]), pt.values[1], 0.0, 0.35, rng));
  std::vector<const res::Run*> ptrs;
  for (const auto& r : t->runs) ptrs.push_back(&r);
  t->experiment = noisy_run(u_true, e_true, 0.02, 0.3, rng);
  t->objective = std::make_unique<cal::DemObjective>(t->experiment, ptrs, options);
  for (std::size_t k = 0; k < design.size(); ++k) {
    t->x.push_back({std::log10(design[k].values[0]), design[k].values[1]});
    t->y.push_back(t->objective->simulated(t->runs[k]));
  }
  return t;
}

struct Coverage {
  int u = 0, e = 0, converged = 0, trials = 0;
  double median_se_e = 0;
};

// 1-sigma coverage of the surrogate fit over fresh noisy designs and experiments.
Coverage stand_in_coverage(bool correlated, int trials) {
  auto o = two_parameter_options();
  o.objective.relative_floor = 1e-4;  // a single "run" as the experiment: no bands of its own
  const auto design = cal::make_design(o);
  const double u_true = std::log10(1.6e5), e_true = 0.45;
  const std::vector<double> lo{std::log10(5e4), 0.2}, hi{std::log10(5e5), 0.8};
  std::mt19937_64 rng(11);
  Coverage c;
  c.trials = trials;
  std::vector<double> se_e;
  for (int t = 0; t < trials; ++t) {
    const auto trial = stand_in_trial(design, o.objective, u_true, e_true, rng);
    const auto& obj = *trial->objective;
    const auto& x = trial->x;
    const auto& y = trial->y;
    const cal::detail::ResponseSurface surface(x, y);
    cal::detail::CoordinateFit f;
    if (correlated) {
      f = cal::detail::fit_surface_correlated(surface, obj.measured(), obj.band(), o.noise, lo, hi, {5.0, 0.5});
    } else {  // independent bins: the rms scatter in quadrature with the band
      auto band = obj.band();
      for (std::size_t k = 0; k < band.size(); ++k) band[k] = std::hypot(band[k], surface.rms_residual(k));
      f = cal::detail::fit_surface(surface, obj.measured(), band, lo, hi, {5.0, 0.5});
    }
    c.converged += f.termination == silo::results::Termination::converged;
    if (f.covariance.size() != 4) continue;
    c.u += std::fabs(f.x[0] - u_true) < std::sqrt(f.covariance[0]);
    c.e += std::fabs(f.x[1] - e_true) < std::sqrt(f.covariance[3]);
    se_e.push_back(std::sqrt(f.covariance[3]));
  }
  std::sort(se_e.begin(), se_e.end());
  if (!se_e.empty()) c.median_se_e = se_e[se_e.size() / 2];
  return c;
}

}  // namespace

// The path fit_dem_surrogate takes by default (summary features, parametric bootstrap, t factor)
// on the correlated-noise stand-in: fresh design and experiment in each trial, the reported errors
// must cover the truth as often as a Gaussian would allow (6 dof: t distribution).
TEST(DemFitSurrogate, SummaryFeaturesWithBootstrapGiveHonestCoverage) {
  auto o = two_parameter_options();
  o.objective.relative_floor = 1e-4;
  o.bootstrap = 100;
  const auto design = cal::make_design(o);
  const double u_true = std::log10(1.6e5), e_true = 0.45;
  std::mt19937_64 rng(23);
  const int trials = 100;
  int u1 = 0, e1 = 0, u2 = 0, e2 = 0, boot = 0;
  double mean_pull_u = 0, mean_pull_e = 0;
  for (int t = 0; t < trials; ++t) {
    const auto trial = stand_in_trial(design, o.objective, u_true, e_true, rng);
    const auto& obj = *trial->objective;
    const auto& x = trial->x;
    const auto& y = trial->y;
    const auto sf = cal::detail::fit_surrogate(x, y, obj, o, {5.0, 0.5});
    ASSERT_EQ(sf.outputs, 4u);
    ASSERT_EQ(sf.fit.covariance.size(), 4u);
    boot += sf.bootstrap.has_value();
    const double pu = (sf.fit.x[0] - u_true) / std::sqrt(sf.fit.covariance[0]);
    const double pe = (sf.fit.x[1] - e_true) / std::sqrt(sf.fit.covariance[3]);
    u1 += std::fabs(pu) < 1, e1 += std::fabs(pe) < 1, u2 += std::fabs(pu) < 2, e2 += std::fabs(pe) < 2;
    mean_pull_u += pu / trials, mean_pull_e += pe / trials;
  }
  std::printf(
      "summary + bootstrap: within 1 sigma log10 Y_m %d/%d, e_n %d/%d; within 2 sigma %d/%d, %d/%d; "
      "mean pulls %.2f, %.2f\n",
      u1, trials, e1, trials, u2, trials, e2, trials, mean_pull_u, mean_pull_e);
  EXPECT_EQ(boot, trials);
  for (int c : {u1, e1}) {
    EXPECT_GE(c, 55);
    EXPECT_LE(c, 90);
  }
  EXPECT_GE(u2, 88);
  EXPECT_GE(e2, 88);
  EXPECT_LT(std::fabs(mean_pull_u), 0.3);  // unbiased
  EXPECT_LT(std::fabs(mean_pull_e), 0.3);
}

TEST(DemFitSurrogate, SurfaceScatterCovarianceAndLeverage) {
  // y = 1 + 2 x + noise on 8 points: the scatter covariance is the residual variance of the
  // quadratic fit, the leverage the textbook phi^T (A^T A)^-1 phi (numpy-free: solved by hand)
  std::vector<std::vector<double>> x, y;
  const double xs[] = {0, 1, 2, 3, 4, 5, 6, 7}, noise[] = {0.1, -0.2, 0.05, 0.15, -0.1, 0.0, 0.2, -0.15};
  for (int i = 0; i < 8; ++i) {
    x.push_back({xs[i]});
    y.push_back({1 + 2 * xs[i] + noise[i], 3 - xs[i] - noise[i]});
  }
  const cal::detail::ResponseSurface s(x, y);
  EXPECT_EQ(s.scatter_dof(), 5u);
  const auto& c = s.scatter_covariance();
  ASSERT_EQ(c.size(), 4u);
  EXPECT_NEAR(c[0], s.rms_residual(0) * s.rms_residual(0), 1e-12);
  EXPECT_NEAR(c[1], -c[0], 1e-12);  // the second output's noise is minus the first's
  EXPECT_NEAR(c[3], c[0], 1e-12);
  // sum of the leverages over the design points = number of terms (trace of the hat matrix)
  double trace = 0;
  for (const auto& xi : x) trace += s.leverage(xi);
  EXPECT_NEAR(trace, 3.0, 1e-9);
  // the quadratic's prediction variance grows away from the design centre
  EXPECT_GT(s.leverage({10.0}), s.leverage({3.5}));
  cal::SurfaceNoise n;
  n.run_noise = 1;
  n.shrinkage = 0.5;
  const auto cov = cal::detail::residual_covariance(s, {0.1, 0.2}, {3.5}, n);
  const double k = 1 + s.leverage({3.5});
  EXPECT_NEAR(cov[0], 0.01 + k * c[0], 1e-12);
  EXPECT_NEAR(cov[1], 0.5 * k * c[1], 1e-12);
  EXPECT_NEAR(cov[3], 0.04 + k * c[3], 1e-12);
  n.shrinkage = 1.5;
  EXPECT_NE(message_of([&] {
              cal::detail::residual_covariance(s, {0.1, 0.2}, {3.5}, n);
            }).find("shrinkage"),
            std::string::npos);
}

// The failure of independent-bin weights reproduced, and fixed, on a stand-in whose runs scatter like DEM runs
// (an offset common to all h bins): independent weights from the rms scatter make the errors too
// small; the correlated noise model with the surface's own error gives honest 1-sigma coverage.
TEST(DemFitSurrogate, CorrelatedRunNoiseGivesHonestCoverage) {
  const int trials = 200;
  const auto old = stand_in_coverage(false, trials);
  const auto now = stand_in_coverage(true, trials);
  std::printf("1-sigma coverage, independent bins: log10 Y_m %d/%d, e_n %d/%d (median se(e_n) %.3f)\n", old.u, trials,
              old.e, trials, old.median_se_e);
  std::printf("1-sigma coverage, correlated noise: log10 Y_m %d/%d, e_n %d/%d (median se(e_n) %.3f)\n", now.u, trials,
              now.e, trials, now.median_se_e);
  EXPECT_GE(now.converged, trials - 2);
  // 68.3 % expected; 200 trials: binomial sd 3.3 %. Allow for the noise estimated from 6 dof.
  EXPECT_GT(now.u, 0.58 * trials);
  EXPECT_LT(now.u, 0.85 * trials);
  EXPECT_GT(now.e, 0.58 * trials);
  EXPECT_LT(now.e, 0.85 * trials);
  EXPECT_LT(old.e, now.e);  // the independent-bin errors undercover
}

TEST(DemFitSurrogate, ClampedDesignFilesMergedAndClogReported) {
  // the design files written as another machine would, one of them a clogged run
  auto o = two_parameter_options();
  o.work_dir = silo::calibration::test::temp_path("design");
  std::filesystem::create_directories(o.work_dir);
  const auto design = cal::make_design(o);
  for (const auto& pt : design) {
    auto r = curve_run(std::log10(pt.values[0]), pt.values[1], 0.0, 0.35, 0, 0, nullptr);
    if (pt.index == 3) {
      r.discharge->set(silo::names::flow_rate, "kg/s", std::vector<double>(r.discharge->rows(), 0.0));
      r.metadata.dem.set("termination", "flow_stopped");
    }
    res::write(pt.file, r);
  }
  std::mt19937_64 rng(3);
  const auto exp = curve_run(std::log10(2e5), 0.6, 0.02, 0.3, 2e-4, 2e-3, &rng);
  std::vector<std::string> messages;
  o.on_message = [&](const std::string& m) { messages.push_back(m); };
  const auto r = cal::fit_dem_surrogate(exp, {}, o);
  ASSERT_EQ(r.excluded.size(), 1u);
  EXPECT_EQ(r.excluded[0].index, 3u);
  EXPECT_NE(r.excluded[0].reason.find("clogged: no outflow"), std::string::npos);
  EXPECT_EQ(r.runs_used, design.size() - 1);
  const auto text = cal::summarize(r);
  EXPECT_NE(text.find("excluded run 3"), std::string::npos) << text;
  EXPECT_NE(text.find("point_0003.h5"), std::string::npos) << text;
  EXPECT_EQ(r.fit.termination, silo::results::Termination::converged);
  EXPECT_NEAR(r.fit.parameters[0].value, 2e5, 3 * r.fit.parameters[0].std_error);
  EXPECT_NEAR(r.fit.parameters[1].value, 0.6, 3 * r.fit.parameters[1].std_error);
  // the record keeps the design (every point, the clogged one marked unused) and the surrogate's
  // chi2 map over the box, whose smallest value is next to the optimum
  const auto* dt = r.fit.table("design");
  ASSERT_NE(dt, nullptr);
  ASSERT_EQ(dt->rows(), design.size());
  for (std::size_t k = 0; k < design.size(); ++k) {
    EXPECT_NEAR(dt->at("log10_youngs_modulus").values[k], std::log10(design[k].values[0]), 1e-12);
    EXPECT_EQ(dt->at("used").values[k], k == 3 ? 0.0 : 1.0);
    EXPECT_EQ(std::isnan(dt->at("chi2").values[k]), k == 3);
  }
  const auto* map = r.fit.table("surface");
  ASSERT_NE(map, nullptr);
  ASSERT_EQ(map->rows(), 41u * 41u);
  const auto& chi2 = map->at("chi2").values;
  const auto k_min = static_cast<std::size_t>(std::min_element(chi2.begin(), chi2.end()) - chi2.begin());
  const double ly = std::log10(r.fit.parameters[0].value), e = r.fit.parameters[1].value;
  const double lo0 = std::log10(o.parameters[0].lower), hi0 = std::log10(o.parameters[0].upper);
  EXPECT_NEAR(map->at("log10_youngs_modulus").values[k_min], ly, 1.5 * (hi0 - lo0) / 40);
  EXPECT_NEAR(map->at("restitution").values[k_min], e, 1.5 * (o.parameters[1].upper - o.parameters[1].lower) / 40);
  EXPECT_NEAR(*std::min_element(chi2.begin(), chi2.end()), *r.fit.attributes.get("surrogate_chi2"),
              0.5 + 0.5 * *r.fit.attributes.get("surrogate_chi2"));
  // a missing design file is named
  std::filesystem::remove(design[5].file);
  const auto msg = message_of([&] { cal::fit_dem_surrogate(exp, {}, o); });
  EXPECT_NE(msg.find("design points missing: 5"), std::string::npos) << msg;
}

// A levels design: Y_m on its levels (the box's ends included, equally spaced in log10), each level
// the whole e_n range, every e_n value once, one packing file per level; bad shapes are refused.
TEST(DemFitDesign, LevelsShareYoungsModulusAndSpanRestitution) {
  auto o = two_parameter_options();
  o.design = cal::Design::levels;
  o.design_levels = 4;
  o.design_points = 20;
  o.work_dir = "w";
  const auto d = cal::make_design(o);
  ASSERT_EQ(d.size(), 20u);
  std::set<double> restitutions;
  for (std::size_t level = 0; level < 4; ++level) {
    const double log_y = std::log10(5e4) + static_cast<double>(level) / 3.0;
    double e_lo = 1, e_hi = 0;
    for (std::size_t j = 0; j < 5; ++j) {
      const auto& pt = d[level * 5 + j];
      EXPECT_EQ(pt.level, level);
      EXPECT_NEAR(std::log10(pt.values[0]), log_y, 1e-12);
      EXPECT_EQ(pt.packing, std::filesystem::path("w") / ("level_0" + std::to_string(level) + ".packing"));
      e_lo = std::min(e_lo, pt.values[1]);
      e_hi = std::max(e_hi, pt.values[1]);
      restitutions.insert(pt.values[1]);
    }
    EXPECT_GT(e_hi - e_lo, 0.75 * 0.6) << "level " << level << " spans e_n";
  }
  EXPECT_EQ(restitutions.size(), 20u);
  EXPECT_GT(*restitutions.begin(), 0.2);
  EXPECT_LT(*restitutions.rbegin(), 0.8);
  auto bad = o;
  bad.design_points = 18;
  EXPECT_NE(bad.validate().value_or("").find("multiple of the levels"), std::string::npos);
  bad = o;
  bad.design_levels = 2;
  EXPECT_NE(bad.validate().value_or("").find("at least 3 levels"), std::string::npos);
  bad = o;
  bad.packing = "p.bin";
  EXPECT_NE(bad.validate().value_or("").find("no shared packing"), std::string::npos);
}

// The overlap basis: a response linear and quadratic in u = (Y_m / Y_c)^(-2/3) is one the surface
// represents exactly (the log10 basis does not), and its Jacobian in log10 Y_m is the chain rule's.
namespace {
// A surface's Jacobian at `at` against central differences of its evaluation (two outputs).
void expect_jacobian_matches_differences(const cal::detail::ResponseSurface& surface, const std::vector<double>& at) {
  const auto jac = surface.jacobian(at);
  for (std::size_t i = 0; i < at.size(); ++i) {
    auto up = at, down = at;
    up[i] += 1e-6;
    down[i] -= 1e-6;
    const auto a = surface.evaluate(up), b = surface.evaluate(down);
    for (std::size_t k = 0; k < a.size(); ++k)
      EXPECT_NEAR(jac[k * at.size() + i], (a[k] - b[k]) / 2e-6, 1e-6) << "output " << k << ", coordinate " << i;
  }
}
}  // namespace

// --surface-order 3: a response cubic in both coordinates (the mean flow rate's bend at the stiff
// end of a wide box) is fitted exactly by the cubic surface and not by the quadratic; 10 terms in
// two parameters; the Jacobian matches central differences.
TEST(DemFitSurrogate, CubicSurfaceFollowsACubicResponse) {
  auto response = [](double log_y, double e) {
    const double v = log_y - 5;
    return std::vector<double>{1.1 - 0.7 * v + 0.3 * v * v - 0.4 * v * v * v + 0.15 * e - 0.05 * v * e * e,
                               1.7 + 0.1 * v + 0.02 * e * e * e + 0.03 * v * v * e};
  };
  std::vector<std::vector<double>> x, y;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 5; ++j) {
      x.push_back({4.6 + 0.37 * i, 0.2 + 0.13 * j + 0.02 * i});
      y.push_back(response(x.back()[0], x.back()[1]));
    }
  EXPECT_EQ(cal::detail::ResponseSurface::terms_of(2, 3), 10u);
  const cal::detail::ResponseSurface cubic(x, y, 3), quadratic(x, y, 2);
  EXPECT_EQ(cubic.scatter_dof(), 10u);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_LT(cubic.rms_residual(k), 1e-9) << k;
    EXPECT_GT(quadratic.rms_residual(k), 1e-4) << k;
  }
  const std::vector<double> at{5.2, 0.45};
  expect_jacobian_matches_differences(cubic, at);
  EXPECT_NEAR(cubic.evaluate(at)[0], response(at[0], at[1])[0], 1e-9);
  auto o = two_parameter_options();
  o.surface_order = 4;
  EXPECT_NE(o.validate().value_or("").find("1, 2 or 3"), std::string::npos);
}

TEST(DemFitSurrogate, OverlapAxisRepresentsHertzScaling) {
  const double centre = 5.0;
  auto response = [&](double log_y, double e) {
    const double u = std::pow(10.0, -2.0 / 3.0 * (log_y - centre));
    return std::vector<double>{1.1 + 0.4 * u - 0.05 * u * u + 0.06 * e, 1.7 - 0.1 * u + 0.02 * u * e};
  };
  std::vector<std::vector<double>> x, y;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 3; ++j) {
      x.push_back({4.6 + 0.37 * i, 0.2 + 0.3 * j});
      y.push_back(response(x.back()[0], x.back()[1]));
    }
  const std::vector<cal::detail::SurfaceAxis> axes{{.overlap = true, .centre = centre}, {}};
  const cal::detail::ResponseSurface overlap(x, y, 2, axes), log10(x, y, 2);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_LT(overlap.rms_residual(k), 1e-12);
    EXPECT_GT(log10.rms_residual(k), 1e-4);
  }
  const std::vector<double> at{5.2, 0.45};
  expect_jacobian_matches_differences(overlap, at);
  EXPECT_NEAR(overlap.evaluate(at)[0], response(at[0], at[1])[0], 1e-12);
}

// A second orifice (DemFitOptions::extra_orifice_diameters): through one orifice the stand-in's
// curves depend on (log10 Y_m, e_n) nearly through one combination (a softer and a more elastic
// grain flow alike, as the full-size DEM does), so e_n is barely pinned down and strongly
// correlated with Y_m; through a second orifice the ratio differs. The joint fit of both
// experiments (one surface, one noise covariance) must shrink se(e_n) by at least half and still
// cover the truth.
namespace {
// The stand-ins' fit: 20 design points, sandwich errors, an experiment of 2 discharges.
cal::DemFitOptions stand_in_options() {
  auto o = two_parameter_options();
  o.design_points = 20;
  o.bootstrap = 0;
  o.noise.run_noise = 0.5;
  return o;
}

res::Run orifice_run(double u, double e, double ratio, std::mt19937_64* noise, double sigma) {
  std::normal_distribution<double> g(0, 1);
  const double s = -0.25 * (u - 5) + 0.25 * e / ratio;  // ratio: d/du over d/de, in the Q exponent
  std::vector<double> h, q, f, qs, fs;
  const double offset_q = noise ? sigma * g(*noise) : 0.0, offset_f = noise ? sigma * g(*noise) : 0.0;
  for (int i = 0; i < 100; ++i) {
    const double hi = 0.3 - 0.3 * i / 99.0;
    h.push_back(hi);
    q.push_back(0.05 * (1 + h.back()) * std::exp(s) * (1 + offset_q));
    f.push_back((1 - std::exp(-3 * hi)) * (1 + 0.4 * s) * (1 + offset_f));
    qs.push_back(sigma * 0.05);
    fs.push_back(sigma);
  }
  res::Run r;
  r.discharge.emplace();
  r.discharge->set(silo::names::fill_height, "m", h);
  r.discharge->set(silo::names::flow_rate, "kg/s", q);
  r.discharge->set(silo::names::basal_force_normalized, "1", f);
  return r;
}
}  // namespace

TEST(DemFitSurrogate, SecondOrificeSeparatesStiffnessFromRestitution) {
  const auto o = stand_in_options();
  const double u_true = std::log10(1.6e5), e_true = 0.45, sigma = 0.003;
  const double ratio_a = 5.0, ratio_b = 1.2;  // the orifices' d/dlog10 Y_m : d/de_n
  std::mt19937_64 rng(11);
  const auto design = cal::make_design(o);
  std::vector<res::Run> runs_a, runs_b;
  std::vector<std::vector<double>> x;
  for (const auto& pt : design) {
    const double u = std::log10(pt.values[0]), e = pt.values[1];
    x.push_back({u, e});
    runs_a.push_back(orifice_run(u, e, ratio_a, &rng, sigma));
    runs_b.push_back(orifice_run(u, e, ratio_b, &rng, sigma));
  }
  std::vector<const res::Run*> pa, pb;
  for (std::size_t k = 0; k < design.size(); ++k) pa.push_back(&runs_a[k]), pb.push_back(&runs_b[k]);
  int covered = 0, trials = 40;
  double se_single = 0, se_joint = 0, corr_single = 0, corr_joint = 0;
  for (int t = 0; t < trials; ++t) {
    const auto exp_a = orifice_run(u_true, e_true, ratio_a, &rng, sigma * std::sqrt(0.5));
    const auto exp_b = orifice_run(u_true, e_true, ratio_b, &rng, sigma * std::sqrt(0.5));
    const cal::DemObjective a(exp_a, pa, o.objective), b(exp_b, pb, o.objective);
    std::vector<std::vector<double>> ya, yab;
    for (std::size_t k = 0; k < design.size(); ++k) {
      ya.push_back(a.simulated(runs_a[k]));
      auto both = ya.back();
      const auto yb = b.simulated(runs_b[k]);
      both.insert(both.end(), yb.begin(), yb.end());
      yab.push_back(both);
    }
    const auto single = cal::detail::fit_surrogate(x, ya, a, o, {5.0, 0.5});
    const auto joint = cal::detail::fit_surrogate(x, yab, {&a, &b}, o, {5.0, 0.5});
    ASSERT_EQ(single.outputs, 4u);
    ASSERT_EQ(joint.outputs, 8u);  // the mean and rise of two curves through each orifice
    const auto& cs = single.fit.covariance;
    const auto& cj = joint.fit.covariance;
    ASSERT_EQ(cj.size(), 4u);
    se_single += std::sqrt(cs[3]) / trials;
    se_joint += std::sqrt(cj[3]) / trials;
    corr_single += cs[1] / std::sqrt(cs[0] * cs[3]) / trials;
    corr_joint += cj[1] / std::sqrt(cj[0] * cj[3]) / trials;
    covered += std::fabs(joint.fit.x[1] - e_true) < 2 * std::sqrt(cj[3]);
  }
  std::printf("se(e_n): one orifice %.3f, two %.3f; correlation %.2f, %.2f; joint 2-sigma coverage %d/%d\n", se_single,
              se_joint, corr_single, corr_joint, covered, trials);
  EXPECT_GT(se_single, 0.15);  // one orifice: e_n to +-0.15 at best over a box of 0.6
  EXPECT_LT(se_joint, 0.5 * se_single);
  EXPECT_GE(covered, 34);  // 95 % of 40 is 38; binomial 3 sigma below
}

// The filling as a measurement: the curves respond to (log10 Y_m, e_n) in one ratio (5 : 1, as Q
// does at full size, here exactly), the packing fraction after filling to log10 Y_m alone (-0.2 a
// decade, as the paper-size levels design measures). The curves alone leave the pair undetermined;
// phi beside them must pin log10 Y_m down and with it e_n, and still cover the truth.
TEST(DemFitSurrogate, PackingFractionSeparatesStiffnessFromRestitution) {
  const auto o = stand_in_options();
  const double u_true = std::log10(1.6e5), e_true = 0.45, sigma = 0.003, phi_sigma = 0.002;
  const auto phi_of = [](double u) { return 0.73 - 0.2 * (u - 5.1) + 0.05 * (u - 5.1) * (u - 5.1); };
  std::mt19937_64 rng(12);
  std::normal_distribution<double> g(0, 1);
  const auto design = cal::make_design(o);
  std::vector<res::Run> runs;
  std::vector<double> design_phi;
  std::vector<std::vector<double>> x;
  for (const auto& pt : design) {
    const double u = std::log10(pt.values[0]), e = pt.values[1];
    x.push_back({u, e});
    runs.push_back(orifice_run(u, e, 5.0, &rng, sigma));
    design_phi.push_back(phi_of(u) + 5e-4 * g(rng));  // a filling's own scatter
  }
  std::vector<const res::Run*> ptrs;
  for (const auto& r : runs) ptrs.push_back(&r);
  int covered_u = 0, covered_e = 0;
  const int trials = 40;
  double se_u_curves = 0, se_u_both = 0, se_e_curves = 0, se_e_both = 0;
  for (int t = 0; t < trials; ++t) {
    const auto experiment = orifice_run(u_true, e_true, 5.0, &rng, sigma * std::sqrt(0.5));
    const double measured_phi = phi_of(u_true) + phi_sigma * g(rng);
    const cal::DemObjective obj(experiment, ptrs, o.objective);
    std::vector<std::vector<double>> y, y_phi;
    for (std::size_t k = 0; k < runs.size(); ++k) {
      y.push_back(obj.simulated(runs[k]));
      y_phi.push_back(y.back());
      y_phi.back().push_back(design_phi[k]);
    }
    const auto curves = cal::detail::fit_surrogate(x, y, obj, o, {5.0, 0.5});
    const auto both =
        cal::detail::fit_surrogate(x, y_phi, {&obj}, o, {5.0, 0.5}, {{"packing_fraction", measured_phi, phi_sigma}});
    ASSERT_EQ(curves.outputs, 4u);
    ASSERT_EQ(both.outputs, 5u);  // the mean and rise of two curves, and phi
    const auto& cc = curves.fit.covariance;
    const auto& cb = both.fit.covariance;
    ASSERT_EQ(cb.size(), 4u);
    se_u_curves += std::sqrt(cc[0]) / trials, se_e_curves += std::sqrt(cc[3]) / trials;
    se_u_both += std::sqrt(cb[0]) / trials, se_e_both += std::sqrt(cb[3]) / trials;
    covered_u += std::fabs(both.fit.x[0] - u_true) < 2 * std::sqrt(cb[0]);
    covered_e += std::fabs(both.fit.x[1] - e_true) < 2 * std::sqrt(cb[3]);
  }
  std::printf("se(log10 Y_m): curves %.4f, with phi %.4f; se(e_n): %.3f, %.3f; 2-sigma coverage %d/%d, %d/%d\n",
              se_u_curves, se_u_both, se_e_curves, se_e_both, covered_u, trials, covered_e, trials);
  EXPECT_GT(se_e_curves, 0.15);  // the curves alone cannot tell the two apart
  EXPECT_LT(se_u_both, 0.02);    // phi: 0.002 on a slope of 0.2 a decade, 0.01
  EXPECT_LT(se_e_both, 0.1);
  EXPECT_GE(covered_u, 34);  // 95 % of 40 is 38; binomial 3 sigma below
  EXPECT_GE(covered_e, 34);
  // a design row without the scalar is a programming error, said so
  std::vector<std::vector<double>> short_rows(x.size(), std::vector<double>(20, 0.0));
  const cal::DemObjective obj(runs[0], ptrs, o.objective);
  EXPECT_THROW(cal::detail::fit_surrogate(x, short_rows, {&obj}, o, {5.0, 0.5}, {{"packing_fraction", 0.7, 0.01}}),
               std::logic_error);
}

// A drop test's e_n beside the curves of two orifices (the stand-in above, where the curves alone
// pin both parameters): the fitted errors are those of two independent Gaussian measurements
// combined, (Sigma_curves^-1 + P)^-1 with P = diag(0, 1 / sigma_drop^2), and the truth stays within
// 2 sigma.
TEST(DemFitSurrogate, PriorCombinesWithTheCurvesAsAnIndependentMeasurement) {
  const auto o = stand_in_options();
  const double u_true = std::log10(1.6e5), e_true = 0.45, sigma = 0.003, drop_sigma = 0.05;
  const double ratio_a = 5.0, ratio_b = 1.2;
  std::mt19937_64 rng(21);
  std::normal_distribution<double> g(0, 1);
  std::vector<res::Run> runs_a, runs_b;
  std::vector<std::vector<double>> x;
  for (const auto& pt : cal::make_design(o)) {
    x.push_back({std::log10(pt.values[0]), pt.values[1]});
    runs_a.push_back(orifice_run(x.back()[0], x.back()[1], ratio_a, &rng, sigma));
    runs_b.push_back(orifice_run(x.back()[0], x.back()[1], ratio_b, &rng, sigma));
  }
  std::vector<const res::Run*> pa, pb;
  for (std::size_t k = 0; k < x.size(); ++k) pa.push_back(&runs_a[k]), pb.push_back(&runs_b[k]);
  const auto& restitution = o.parameters[1];
  int covered_u = 0, covered_e = 0;
  const int trials = 40;
  double se_e_curves = 0, se_e_prior = 0, se_e_combined = 0, se_u_prior = 0, se_u_combined = 0;
  for (int t = 0; t < trials; ++t) {
    const auto exp_a = orifice_run(u_true, e_true, ratio_a, &rng, sigma * std::sqrt(0.5));
    const auto exp_b = orifice_run(u_true, e_true, ratio_b, &rng, sigma * std::sqrt(0.5));
    const double drop = e_true + drop_sigma * g(rng);
    const cal::DemObjective a(exp_a, pa, o.objective), b(exp_b, pb, o.objective);
    std::vector<std::vector<double>> y, y_prior;
    for (std::size_t k = 0; k < x.size(); ++k) {
      y.push_back(a.simulated(runs_a[k]));
      const auto yb = b.simulated(runs_b[k]);
      y.back().insert(y.back().end(), yb.begin(), yb.end());
      y_prior.push_back(y.back());
      y_prior.back().push_back(x[k][1]);  // the surface's output is the point's own e_n
    }
    const auto prior = cal::detail::prior_output(restitution, {"restitution", drop, drop_sigma});
    const auto curves = cal::detail::fit_surrogate(x, y, {&a, &b}, o, {5.0, 0.5});
    const auto both = cal::detail::fit_surrogate(x, y_prior, {&a, &b}, o, {5.0, 0.5}, {prior});
    ASSERT_EQ(both.outputs, 9u);  // the mean and rise of two curves through two orifices, and e_n
    const auto& cc = curves.fit.covariance;
    const auto& cb = both.fit.covariance;
    ASSERT_EQ(cc.size(), 4u);
    ASSERT_EQ(cb.size(), 4u);
    // the independent combination: invert the curves' covariance, add the prior's information
    const double det = cc[0] * cc[3] - cc[1] * cc[2];
    const double i00 = cc[3] / det, i01 = -cc[1] / det, i11 = cc[0] / det + 1 / (drop_sigma * drop_sigma);
    const double det2 = i00 * i11 - i01 * i01;
    se_u_combined += std::sqrt(i11 / det2) / trials, se_e_combined += std::sqrt(i00 / det2) / trials;
    se_e_curves += std::sqrt(cc[3]) / trials;
    se_u_prior += std::sqrt(cb[0]) / trials, se_e_prior += std::sqrt(cb[3]) / trials;
    covered_u += std::fabs(both.fit.x[0] - u_true) < 2 * std::sqrt(cb[0]);
    covered_e += std::fabs(both.fit.x[1] - e_true) < 2 * std::sqrt(cb[3]);
  }
  std::printf(
      "se(e_n): curves %.3f, with the drop test %.3f (combined by hand %.3f); se(log10 Y_m) %.4f (by hand %.4f); "
      "2-sigma coverage %d/%d, %d/%d\n",
      se_e_curves, se_e_prior, se_e_combined, se_u_prior, se_u_combined, covered_u, trials, covered_e, trials);
  EXPECT_LT(se_e_prior, std::min(se_e_curves, drop_sigma));  // better than either alone
  EXPECT_NEAR(se_e_prior, se_e_combined, 0.1 * se_e_combined);
  EXPECT_NEAR(se_u_prior, se_u_combined, 0.1 * se_u_combined);  // Y_m better too, through the correlation
  EXPECT_GE(covered_u, 34);                                     // 95 % of 40 is 38; binomial 3 sigma below
  EXPECT_GE(covered_e, 34);
  // Y_m's prior is given in Pa and fitted in log10 Y_m
  const auto yp = cal::detail::prior_output(o.parameters[0], {"youngs_modulus", 2e5, 2e4});
  EXPECT_NEAR(yp.measured, std::log10(2e5), 1e-12);
  EXPECT_NEAR(yp.band, 0.1 / std::log(10.0), 1e-12);
}

TEST(DemFitInput, PriorsReadAndRefused) {
  const auto p = cal::parse_parameter_prior("restitution=0.62:0.08");
  EXPECT_EQ(p.name, "restitution");
  EXPECT_DOUBLE_EQ(p.value, 0.62);
  EXPECT_DOUBLE_EQ(p.sigma, 0.08);
  const auto msg = [](const std::string& text) { return message_of([&] { cal::parse_parameter_prior(text); }); };
  EXPECT_NE(msg("stiffness=1:2").find("unknown DEM parameter 'stiffness'"), std::string::npos);
  EXPECT_NE(msg("restitution=0.6").find("must read name=value:sigma, got 'restitution=0.6'"), std::string::npos);
  EXPECT_NE(msg("restitution=0.6:0.1x").find("must read name=value:sigma"), std::string::npos);
  EXPECT_NE(msg("restitution=1.2:0.1").find("restitution = 1.2 is not a value it can take"), std::string::npos);
  EXPECT_NE(msg("restitution=0.6:0").find("must be positive"), std::string::npos);
  auto o = two_parameter_options();
  o.priors = {cal::parse_parameter_prior("friction=0.3:0.05")};
  EXPECT_NE(o.validate().value_or("").find("a prior on friction, which is not fitted"), std::string::npos);
  o.priors = {p, p};
  EXPECT_NE(o.validate().value_or("").find("two priors on restitution"), std::string::npos);
  o.priors = {{"restitution", 1.5, 0.1}};  // made in code, not parsed: validate() says so too
  EXPECT_NE(o.validate().value_or("").find("needs a value it can take"), std::string::npos);
  o.priors = {p};
  EXPECT_FALSE(o.validate().has_value());
}

// locate_by_packing's arithmetic: phi linear in Y_m^(-2/3) through the box's two fillings, read
// off at the experiment's phi; the box about it keeps its width inside the fit's box.
TEST(DemFitLocate, ReadsYoungsModulusOffBetweenTheFillings) {
  const std::vector<double> ends{4e4, 5e5}, phi{0.89165, 0.63605};  // the paper-size levels' fillings
  const auto u = [](double y) { return std::pow(y, -2.0 / 3.0); };
  const auto chord = [&](double y) {
    return phi[0] + (phi[1] - phi[0]) * (u(y) - u(ends[0])) / (u(ends[1]) - u(ends[0]));
  };
  const auto mid = cal::detail::locate_between(ends, phi, chord(1.25e5), 4e4, 5e5, 0.3);
  EXPECT_NEAR(mid.youngs_modulus, 1.25e5, 1e-6 * 1.25e5);
  EXPECT_NEAR(std::log10(mid.lower), std::log10(1.25e5) - 0.3, 1e-12);
  EXPECT_NEAR(std::log10(mid.upper), std::log10(1.25e5) + 0.3, 1e-12);
  const auto soft = cal::detail::locate_between(ends, phi, chord(5e4), 4e4, 5e5, 0.3);  // near the box's end
  EXPECT_NEAR(soft.lower, 4e4, 1e-6);
  EXPECT_NEAR(std::log10(soft.upper / soft.lower), 0.6, 1e-12) << "shifted, not narrowed";
  const auto wide = cal::detail::locate_between(ends, phi, chord(2e5), 4e4, 5e5, 1.0);  // wider than the box
  EXPECT_NEAR(wide.lower, 4e4, 1e-6);
  EXPECT_NEAR(wide.upper, 5e5, 1e-6);
  const auto m = message_of([&] { cal::detail::locate_between(ends, phi, 0.95, 4e4, 5e5, 0.3); });
  EXPECT_NE(m.find("the experiment's packing fraction 0.95 lies outside what the box's ends fill"), std::string::npos)
      << m;
}

namespace {
silo::simulation::SiloConfig tiny_silo() {
  silo::simulation::SiloConfig c;
  c.silo_diameter = 0.08;
  c.orifice_diameter = 0.04;
  c.silo_height = 0.3;
  c.grain_diameter = 0.01;
  c.youngs_modulus = 1.25e5;
  c.restitution = 0.5;
  c.friction = 0.3;
  c.grains = 400;
  c.fill_batches = 2;
  c.settle_energy = 1e-5;
  c.max_discharge_time = 1.5;
  c.sample_interval = 0.05;
  c.clog_time = 0.3;
  c.threads = 1;
  return c;
}
}  // namespace

// The twin test: a DEM run at (2e5 Pa, 0.5) plays the experiment, filled with another seed (a real
// experiment is not the DEM's packing); every design point has its own seed, so the design's
// scatter about the surface is the packing-to-packing noise the experiment has. The surface models
// the summary features (mean and rise of Q and F_b/W over the h window) and the errors come from
// the parametric bootstrap of the whole fit (docs/dem-calibration.md, "Uncertainty"). Asserted: both
// Y_m (in log10, where its error is symmetric) and e_n within 2 reported sigma. The experiment seed
// is 2, the one per-bin sandwich errors failed on (pull -17 for Y_m), not chosen after the fact; the bench's
// coverage at this size over 6 experiment seeds is in bench/README-demfit.md (within 2 sigma: 6/6 for
// both). Measured 2026-12-23: Y_m = 5.0e4 +- 4.0e4 at the box's lower bound (pull of log10 Y_m
// -1.72, se 0.35), e_n = 0.49 +- 0.18 (pull -0.04); about a minute on 2 threads.
TEST(DemFitTwin, RecoversYoungsModulusAndRestitution) {
  const auto t0 = std::chrono::steady_clock::now();
  auto base = tiny_silo();
  const double y_true = 2e5, e_true = 0.5;
  auto truth = base;
  truth.youngs_modulus = y_true;
  truth.restitution = e_true;
  truth.seed = 2;
  const auto experiment = silo::simulation::run_silo(truth);
  auto o = two_parameter_options();
  o.parameters = cal::parse_dem_parameters("youngs_modulus=5e4:8e5,restitution=0.2:0.8");
  o.work_dir = silo::calibration::test::temp_path("twin");
  o.confirm = true;
  o.jobs = 2;
  o.objective.grid_points = 8;
  EXPECT_GT(cal::run_design(base, o, 0, 1000), 0u);
  const auto r = cal::fit_dem_surrogate(experiment, base, o);
  std::printf("%s", cal::summarize(r).c_str());
  for (const auto& x : r.excluded)  // a clogged design point may happen; it must say so
    EXPECT_TRUE(x.reason.starts_with("clogged") || x.reason.starts_with("stalled")) << x.reason;
  EXPECT_GE(r.runs_used, 6u);
  const auto& y = r.fit.parameters[0];
  const auto& e = r.fit.parameters[1];
  EXPECT_TRUE(std::isfinite(y.std_error) && std::isfinite(e.std_error));
  EXPECT_EQ(r.fit.termination, silo::results::Termination::converged);
  // The errors are what the fit achieves at this size over the bench's experiment seeds 2..6
  // (bench/README-demfit.md): se(log10 Y_m) 0.31..0.42, se(e_n) 0.17..0.19. Too small an error is a
  // failure too (the independent-bin weights gave se(e_n) 0.04 with a pull of -17 for Y_m).
  EXPECT_GT(e.std_error, 0.1);
  EXPECT_LT(e.std_error, 0.25);
  EXPECT_NEAR(e.value, e_true, 2 * e.std_error);
  const double l = *r.fit.attributes.get("log10_youngs_modulus");
  const double sl = *r.fit.attributes.get("log10_youngs_modulus_std_error");
  EXPECT_NEAR(l, std::log10(y_true), 2 * sl);
  EXPECT_GT(sl, 0.25);
  EXPECT_LT(sl, 0.45);  // 2 sigma = 0.9 decades, within a factor 8 of the truth
  std::printf("pulls: log10 Y_m %.2f (se %.3f), e_n %.2f (se %.3f)\n", (l - std::log10(y_true)) / sl, sl,
              (e.value - e_true) / e.std_error, e.std_error);
  ASSERT_TRUE(r.best.discharge.has_value());
  ASSERT_EQ(r.best.fits.size(), 1u);
  EXPECT_EQ(r.best.fits[0].name, "dem");
  std::printf("twin test wall time %.1f s\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}

namespace {
std::string config_error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const silo::ConfigError& e) {
    return e.what();
  }
  return "(no ConfigError)";
}
}  // namespace

// A packing filled with other Y_m, e_n is a starting point once re-settled with the new ones (the
// design's common random numbers); other grains or another silo are refused.
TEST(DemFitPacking, OtherContactParametersResettledOtherGrainsRefused) {
  auto c = tiny_silo();
  c.grains = 120;
  c.fill_batches = 1;
  c.max_discharge_time = 0.3;
  const auto packing = silo::calibration::test::temp_path("packing.bin");
  silo::simulation::SiloControl fill;
  fill.fill_only = true;
  fill.packing_out = packing;
  const auto filled = silo::simulation::run_silo(c, fill);
  auto stiff = c;
  stiff.youngs_modulus = 4e5;
  stiff.restitution = 0.3;
  silo::simulation::SiloControl reuse;
  reuse.packing_in = packing;
  const auto refused = config_error_of([&] { silo::simulation::run_silo(stiff, reuse); });
  EXPECT_NE(refused.find("other contact parameters"), std::string::npos) << refused;
  reuse.resettle_packing = true;
  const auto run = silo::simulation::run_silo(stiff, reuse);
  EXPECT_EQ(run.metadata.dem.get_text("packing_resettled"), packing.string());
  // the stiffer grains' own time step (shorter: t_c ~ Y^-2/5), not the packing's
  const double dt_new = silo::simulation::time_step(stiff).dt, dt_old = silo::simulation::time_step(c).dt;
  EXPECT_LT(dt_new, dt_old);
  EXPECT_DOUBLE_EQ(*run.metadata.dem.get("time_step"), dt_new);
  EXPECT_DOUBLE_EQ(run.metadata.youngs_modulus, 4e5);
  // settled again: the stiffer packing stands a little higher (smaller overlaps), within a grain
  EXPECT_NEAR(run.metadata.fill_height, filled.metadata.fill_height, c.grain_diameter);
  double out = 0;
  for (double q : run.discharge->at(silo::names::flow_rate).values) out += q;
  EXPECT_GT(out, 0);
  // the same contact parameters need no re-settling and keep the packing as it is
  reuse.resettle_packing = false;
  const auto same = silo::simulation::run_silo(c, reuse);
  EXPECT_FALSE(same.metadata.dem.get_text("packing_resettled").has_value());
  EXPECT_DOUBLE_EQ(same.metadata.fill_height, filled.metadata.fill_height);
  // other grains, another silo: refused even with re-settling
  reuse.resettle_packing = true;
  auto bigger = stiff;
  bigger.grain_diameter = 0.012;
  const auto m1 = config_error_of([&] { silo::simulation::run_silo(bigger, reuse); });
  EXPECT_NE(m1.find("grain diameters"), std::string::npos) << m1;
  auto wider = stiff;
  wider.silo_diameter = 0.1;
  const auto m2 = config_error_of([&] { silo::simulation::run_silo(wider, reuse); });
  EXPECT_NE(m2.find("another silo"), std::string::npos) << m2;
}

// A levels design runs each level's filling once: every point of a level starts from its level's
// packing (re-settled with its own e_n), with the level's grains and column.
namespace {
// A levels design of 3 levels x 2 points on 150 grains discharged for 0.2 s, in work dir `name`.
struct LevelsCase {
  silo::simulation::SiloConfig base;
  cal::DemFitOptions o;
};
LevelsCase small_levels(const std::string& name) {
  LevelsCase c{tiny_silo(), two_parameter_options()};
  c.base.grains = 150;
  c.base.fill_batches = 1;
  c.base.max_discharge_time = 0.2;
  c.o.design = cal::Design::levels;
  c.o.design_levels = 3;
  c.o.design_points = 6;
  c.o.jobs = 2;
  c.o.work_dir = silo::calibration::test::temp_path(name);
  return c;
}
}  // namespace

TEST(DemFitDesign, LevelsRunFromOneFillingPerLevel) {
  auto [base, o] = small_levels("levels");
  EXPECT_EQ(cal::run_design(base, o, 0, 1000), 6u);
  const auto d = cal::make_design(o);
  std::vector<double> h0;
  for (const auto& pt : d) {
    ASSERT_TRUE(std::filesystem::exists(pt.packing)) << pt.packing;
    const auto r = res::read(pt.file);
    EXPECT_EQ(r.metadata.dem.get_text("packing_resettled").value_or(""), pt.packing.string()) << pt.index;
    EXPECT_DOUBLE_EQ(r.metadata.youngs_modulus, pt.values[0]);
    EXPECT_DOUBLE_EQ(r.metadata.restitution, pt.values[1]);
    if (pt.index % 2 == 1) {  // the level's second point: its first one's packing
      EXPECT_NEAR(r.metadata.fill_height, h0.back(), 0.01 * base.grain_diameter) << pt.index;
      EXPECT_EQ(r.metadata.dem.get("grains_total"), res::read(d[pt.index - 1].file).metadata.dem.get("grains_total"));
    } else {
      h0.push_back(r.metadata.fill_height);
    }
  }
  EXPECT_EQ(cal::run_design(base, o, 0, 1000), 0u) << "a rerun reuses the points and the packings";
}

// A second orifice: every point of a levels design discharged again through it from the same level
// packing (into work_dir/orifice_30.0mm), the same column; the fit wants one experiment per
// orifice, each recording its own.
TEST(DemFitDesign, SecondOrificeRunsFromTheSameFillings) {
  auto [base, o] = small_levels("orifices");
  o.extra_orifice_diameters = {0.03};
  EXPECT_EQ(cal::run_design(base, o, 0, 1000), 12u);
  const auto d = cal::make_design(o);
  const auto dir = cal::orifice_directory(o, 0.03);
  EXPECT_EQ(dir.filename(), "orifice_30.0mm");
  for (const auto& pt : d) {
    ASSERT_EQ(pt.orifice_files.size(), 1u);
    EXPECT_EQ(pt.orifice_files[0], dir / pt.file.filename());
    const auto first = res::read(pt.file), second = res::read(pt.orifice_files[0]);
    EXPECT_DOUBLE_EQ(first.metadata.orifice_diameter, base.orifice_diameter);
    EXPECT_DOUBLE_EQ(second.metadata.orifice_diameter, 0.03);
    EXPECT_EQ(second.metadata.dem.get_text("packing_resettled").value_or(""), pt.packing.string()) << pt.index;
    EXPECT_DOUBLE_EQ(second.metadata.restitution, pt.values[1]);
    EXPECT_NEAR(second.metadata.fill_height, first.metadata.fill_height, 0.01 * base.grain_diameter) << pt.index;
  }
  EXPECT_EQ(cal::run_design(base, o, 0, 1000), 0u) << "a rerun reuses both orifices' runs";
  const auto one = res::read(d[0].file), other = res::read(d[0].orifice_files[0]);
  EXPECT_NE(message_of([&] { (void)cal::fit_dem_surrogate(one, base, o); }).find("1 experiments for 2 orifices"),
            std::string::npos);
  const auto swapped = message_of([&] { (void)cal::fit_dem_surrogate({&other, &one}, base, o); });
  EXPECT_NE(swapped.find("experiment 1 records the orifice D = 30 mm, its design runs have D = 40 mm"),
            std::string::npos)
      << swapped;
  auto bad = o;
  bad.extra_orifice_diameters = {0.03, 0.03};
  EXPECT_NE(bad.validate().value_or("").find("given twice"), std::string::npos);
  bad.extra_orifice_diameters = {-0.03};
  EXPECT_NE(bad.validate().value_or("").find("must be positive"), std::string::npos);
}

// A real DEM run through an orifice of 1.5 d clogs: clog_reason names it (the surrogate then
// excludes and reports such a design point, DemFitSurrogate.ClampedDesignFilesMergedAndClogReported).
TEST(DemFitInput, DemRunThatClogsIsNamed) {
  auto c = tiny_silo();
  c.grains = 120;
  c.fill_batches = 1;
  c.orifice_diameter = 0.015;
  c.clog_time = 0.2;
  c.max_discharge_time = 1.0;
  const auto run = silo::simulation::run_silo(c);
  const auto why = cal::clog_reason(run, 0.01);
  ASSERT_TRUE(why.has_value());
  EXPECT_TRUE(why->starts_with("clogged")) << *why;
}

namespace {
CommandRun silo_cli(const std::string& args) { return run_shell(std::string(SILO_CLI) + " " + args); }
}  // namespace

// `silo fit dem` as a user calls it (the old `fit-dem` is gone): one-line errors for bad input.
TEST(DemFitCli, SubcommandOfFitWithClearErrors) {
  if (!std::filesystem::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first";
  const auto help = silo_cli("fit dem --help");
  EXPECT_EQ(help.status, 0) << help.output;
  for (const char* opt : {"--experiment", "--config", "--fit", "--work-dir", "--design-only", "--merge", "--direct",
                          "--packing", "--no-confirm"})
    EXPECT_NE(help.output.find(opt), std::string::npos) << opt;
  EXPECT_EQ(silo_cli("fit-dem --config c.toml").status, 2);  // a usage error: no such subcommand
  const auto config = silo::calibration::test::write_file(
      "c.toml",
      "[silo]\ndiameter = 0.08\nheight = 0.3\norifice_diameter = 0.04\n[grains]\ndiameter = 0.01\n"
      "[filling]\ngrains = 100\nbatches = 1\n[run]\nmax_time = 0.5\n");
  const auto exp = silo::calibration::test::temp_path("exp.h5");
  res::write(exp, curve_run(5, 0.5, 0.5, 0.9, 1e-3, 1e-2, nullptr));
  const std::string common = " --experiment " + exp.string() + " --config " + config.string();
  // A negative count for an unsigned option would wrap to 2^64 (a bootstrap that never ends): a
  // usage error before any DEM run, as every other count.
  for (const char* bad : {" --bootstrap -5", " --design-points -1", " --grid-points 0", " -j -2"}) {
    const auto r = silo_cli("fit dem" + common + " --fit restitution=0.3:0.7" + bad);
    EXPECT_EQ(r.status, 2) << bad << ": " << r.output;
    EXPECT_EQ(r.output.find("design point"), std::string::npos) << bad << ": " << r.output;
  }
  const auto bounds = silo_cli("fit dem" + common + " --fit restitution=0.5:1.5");
  EXPECT_EQ(bounds.status, 1);
  EXPECT_NE(bounds.output.find("silo: error: bounds of restitution are not valid"), std::string::npos) << bounds.output;
  // the experiment's h (0.5..0.9 m) is far above what 100 grains fill: no overlap, named; the
  // design runs (3 levels of e_n) are made first and kept
  const auto work = silo::calibration::test::temp_path("work");
  const auto none =
      silo_cli("fit dem" + common + " --fit restitution=0.3:0.7 --design grid -j 2 --work-dir " + work.string());
  EXPECT_EQ(none.status, 1);
  EXPECT_NE(none.output.find("do not overlap in h: experiment 0.5..0.9 m"), std::string::npos) << none.output;
  const auto last = none.output.substr(none.output.rfind("silo: error:"));
  EXPECT_EQ(last.find('\n'), last.size() - 1) << none.output;  // one line
}

// `silo fit dem --slurm DIR` on a cluster: a job array of the design (one point per task) and the
// merge after it. Played here as Slurm would run it (each task's script with its
// SLURM_ARRAY_TASK_ID, then the merge's), it gives the same fit as the one-shot `silo fit dem`.
// A 250-grain silo that empties in a second, and an experiment made with e_n = 0.6 and its own seed:
// the fit's command line in a few seconds (the test is about the plumbing, not the accuracy).
struct ToyFit {
  std::filesystem::path config, experiment;
};
ToyFit toy_fit(const std::string& name) {
  ToyFit t;
  t.config = silo::calibration::test::write_file(
      name + ".toml",
      "[silo]\ndiameter = 0.08\nheight = 0.3\norifice_diameter = 0.04\n[grains]\ndiameter = 0.01\n"
      "youngs_modulus = 1.25e5\nrestitution = 0.5\nfriction = 0.3\n"
      "[filling]\ngrains = 250\nbatches = 1\nsettle_energy = 1e-5\n[run]\nmax_time = 1.0\nsample_interval = 0.05\n"
      "clog_time = 0.3\nthreads = 1\n");
  auto truth = silo::simulation::load_silo_config(t.config);
  truth.restitution = 0.6;
  truth.seed = 2;
  t.experiment = silo::calibration::test::temp_path(name + "_exp.h5");
  res::write(t.experiment, silo::simulation::run_silo(truth));
  return t;
}

TEST(DemFitCli, SlurmArrayAndMergeGiveTheOneShotFit) {
  if (!std::filesystem::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first";
  namespace fs = std::filesystem;
  const auto [config, exp] = toy_fit("slurm");
  const auto dir = silo::calibration::test::temp_path("slurm");
  const std::string opts = " --config " + config.string() + " --experiment " + exp.string() +
                           " --fit restitution=0.3:0.8 --design grid --design-points 3 --bootstrap 0 --grid-points 6";
  const auto w =
      silo_cli("fit dem" + opts + " --work-dir " + (dir / "runs").string() + " -o " + (dir / "fit.h5").string() +
               " --slurm " + (dir / "jobs").string() + " --slurm-time 01:00:00 --slurm-partition short");
  ASSERT_EQ(w.status, 0) << w.output;
  EXPECT_NE(w.output.find("Slurm scripts for 3 design points"), std::string::npos) << w.output;
  EXPECT_FALSE(fs::exists(dir / "runs")) << "writing the scripts runs no DEM";
  for (const char* f : {"design.sbatch", "merge.sbatch", "submit.sh"}) {
    ASSERT_TRUE(fs::exists(dir / "jobs" / f)) << f;
    const auto syntax = run_shell("bash -n " + (dir / "jobs" / f).string());
    EXPECT_EQ(syntax.status, 0) << f << ": " << syntax.output;
  }
  const std::string design = silo::calibration::test::slurp(dir / "jobs/design.sbatch");
  for (const char* line : {"#SBATCH --array=0-2\n", "#SBATCH --cpus-per-task=1\n", "#SBATCH --time=01:00:00\n",
                           "#SBATCH --partition=short\n", "/logs/point_%a.out\n"})
    EXPECT_NE(design.find(line), std::string::npos) << line << design;
  const std::string submit = silo::calibration::test::slurp(dir / "jobs/submit.sh");
  EXPECT_NE(submit.find("--dependency=afterok:${design} merge.sbatch"), std::string::npos) << submit;
  // Slurm's part: the array's tasks (in any order), then the merge.
  for (int task : {2, 0, 1}) {
    const auto r = run_shell("SLURM_ARRAY_TASK_ID=" + std::to_string(task) + " SILO=" + SILO_CLI + " bash " +
                             (dir / "jobs/design.sbatch").string());
    ASSERT_EQ(r.status, 0) << r.output;
  }
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(fs::exists(dir / "runs" / ("point_000" + std::to_string(k) + ".h5"))) << k;
  const auto m = run_shell(std::string("SILO=") + SILO_CLI + " bash " + (dir / "jobs/merge.sbatch").string());
  ASSERT_EQ(m.status, 0) << m.output;
  // The one-shot fit with the same options.
  const auto one = silo_cli("fit dem" + opts + " -j 2 --work-dir " + (dir / "one_runs").string() + " -o " +
                            (dir / "one.h5").string());
  ASSERT_EQ(one.status, 0) << one.output;
  const auto split = res::read(dir / "fit.h5"), whole = res::read(dir / "one.h5");
  ASSERT_EQ(split.fits.size(), 1u);
  ASSERT_EQ(whole.fits.size(), 1u);
  const auto& a = split.fits[0].parameters[0];
  const auto& b = whole.fits[0].parameters[0];
  EXPECT_EQ(a.name, "restitution");
  EXPECT_EQ(a.value, b.value) << "the split design is the same design, run for run";
  EXPECT_EQ(a.std_error, b.std_error);
  EXPECT_EQ(split.fits[0].termination, whole.fits[0].termination);
  EXPECT_EQ(split.fits[0].final_cost, whole.fits[0].final_cost);
  // (250 grains pin e_n down poorly: the value may sit at a bound; the test is about the split.)
  EXPECT_GE(a.value, 0.3);
  EXPECT_LE(a.value, 0.8);
}

// A levels design on Slurm: an array of one task per level (its packing and its first point) before
// the design array; the tasks leave the packings and every point, and the merge fits them.
TEST(DemFitCli, SlurmLevelsFillEachLevelBeforeTheArray) {
  if (!std::filesystem::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first";
  namespace fs = std::filesystem;
  const auto [config, exp] = toy_fit("slurm_levels");
  const auto dir = silo::calibration::test::temp_path("slurm_levels");
  const auto w =
      silo_cli("fit dem --config " + config.string() + " --experiment " + exp.string() +
               " --fit youngs_modulus=5e4:5e5,restitution=0.3:0.8 --design levels --design-levels 3"
               " --design-points 6 --bootstrap 0 --grid-points 6 --youngs-basis overlap --work-dir " +
               (dir / "runs").string() + " -o " + (dir / "fit.h5").string() + " --slurm " + (dir / "jobs").string());
  ASSERT_EQ(w.status, 0) << w.output;
  const std::string levels = silo::calibration::test::slurp(dir / "jobs/levels.sbatch");
  EXPECT_NE(levels.find("#SBATCH --array=0-2\n"), std::string::npos) << levels;
  const std::string submit = silo::calibration::test::slurp(dir / "jobs/submit.sh");
  EXPECT_NE(submit.find("--dependency=afterok:${packing} design.sbatch"), std::string::npos) << submit;
  for (const char* f : {"levels.sbatch", "design.sbatch", "merge.sbatch", "submit.sh"})
    EXPECT_EQ(run_shell("bash -n " + (dir / "jobs" / f).string()).status, 0) << f;
  for (int task : {1, 0, 2}) {
    const auto r = run_shell("SLURM_ARRAY_TASK_ID=" + std::to_string(task) + " SILO=" + SILO_CLI + " bash " +
                             (dir / "jobs/levels.sbatch").string());
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_TRUE(fs::exists(dir / "runs" / ("level_0" + std::to_string(task) + ".packing"))) << task;
    EXPECT_TRUE(fs::exists(dir / "runs" / ("point_000" + std::to_string(2 * task) + ".h5"))) << task;
  }
  for (int task = 0; task < 6; ++task)
    ASSERT_EQ(run_shell("SLURM_ARRAY_TASK_ID=" + std::to_string(task) + " SILO=" + SILO_CLI + " bash " +
                        (dir / "jobs/design.sbatch").string())
                  .status,
              0)
        << task;
  const auto m = run_shell(std::string("SILO=") + SILO_CLI + " bash " + (dir / "jobs/merge.sbatch").string());
  ASSERT_EQ(m.status, 0) << m.output;
  EXPECT_EQ(res::read(dir / "fit.h5").fits.at(0).attributes.get_text("youngs_basis"), "overlap");
}

// Two experiments through two orifices on the command line: the design runs through both, the
// confirming run fills once and discharges through each, both are written, and the record names
// the orifice of every curve; the Slurm tasks carry both experiments (they fix the orifices).
TEST(DemFitCli, SecondOrificeFitsBothExperiments) {
  if (!std::filesystem::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first";
  namespace fs = std::filesystem;
  const auto [config, exp] = toy_fit("orifice2");
  auto truth = silo::simulation::load_silo_config(config);
  truth.restitution = 0.6;
  truth.seed = 3;
  truth.orifice_diameter = 0.05;
  const auto exp2 = silo::calibration::test::temp_path("orifice2_exp_d50.h5");
  res::write(exp2, silo::simulation::run_silo(truth));
  const auto dir = silo::calibration::test::temp_path("orifice2");
  const std::string opts = " --config " + config.string() + " --experiment " + exp.string() + " --experiment " +
                           exp2.string() + " --fit restitution=0.3:0.8 --design grid --design-points 3 --bootstrap 0" +
                           " --grid-points 6 --work-dir " + (dir / "runs").string();
  const auto swapped =
      silo_cli("fit dem --config " + config.string() + " --experiment " + exp2.string() + " --experiment " +
               exp.string() + " --fit restitution=0.3:0.8 --work-dir " + (dir / "never").string());
  EXPECT_EQ(swapped.status, 1);
  EXPECT_NE(swapped.output.find("recorded through D = 50.0 mm"), std::string::npos) << swapped.output;
  EXPECT_FALSE(fs::exists(dir / "never")) << "refused before any DEM run";
  const auto r = silo_cli("fit dem" + opts + " -j 2 -o " + (dir / "fit.h5").string());
  ASSERT_EQ(r.status, 0) << r.output;
  for (int k = 0; k < 3; ++k) {
    EXPECT_TRUE(fs::exists(dir / "runs" / ("point_000" + std::to_string(k) + ".h5"))) << k;
    EXPECT_TRUE(fs::exists(dir / "runs/orifice_50.0mm" / ("point_000" + std::to_string(k) + ".h5"))) << k;
  }
  EXPECT_FALSE(fs::exists(dir / "runs/confirm.packing")) << "the confirming runs' shared filling is removed";
  const auto fit = res::read(dir / "fit.h5");
  const auto other = res::read(dir / "fit_orifice_50.0mm.h5");
  EXPECT_DOUBLE_EQ(fit.metadata.orifice_diameter, 0.04);
  EXPECT_DOUBLE_EQ(other.metadata.orifice_diameter, 0.05);
  EXPECT_EQ(fit.metadata.dem.get("grains_total"), other.metadata.dem.get("grains_total")) << "one filling";
  ASSERT_EQ(fit.fits.size(), 1u);
  const auto& rec = fit.fits[0];
  EXPECT_EQ(rec.num_residuals, 8);  // 2 curves x (mean, rise) x 2 orifices
  EXPECT_NE(rec.attributes.get_text("curve_3").value_or("").find("(D = 50 mm)"), std::string::npos);
  EXPECT_NE(r.output.find("fit_orifice_50.0mm.h5"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("experiments through the orifices D = 0.04, 0.05 m"), std::string::npos) << r.output;
  const auto w =
      silo_cli("fit dem" + opts + " -o " + (dir / "slurm_fit.h5").string() + " --slurm " + (dir / "jobs").string());
  ASSERT_EQ(w.status, 0) << w.output;
  const std::string design = silo::calibration::test::slurp(dir / "jobs/design.sbatch");
  EXPECT_NE(design.find(exp2.string()), std::string::npos) << design;
  EXPECT_EQ(run_shell("bash -n " + (dir / "jobs/design.sbatch").string()).status, 0);
}

// --packing-fraction-sigma on the command line: the experiment's phi after filling is one more
// output beside the curves' features, named in the summary and the record, carried to the Slurm
// merge job; an experiment without phi, phi without its error and the direct path are refused with
// one line before any DEM run.
TEST(DemFitCli, PackingFractionIsFittedBesideTheCurves) {
  if (!std::filesystem::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first";
  namespace fs = std::filesystem;
  const auto [config, exp] = toy_fit("packing");
  const auto dir = silo::calibration::test::temp_path("packing");
  const double phi = res::read(exp).metadata.packing_fraction;
  ASSERT_TRUE(phi > 0.4 && phi < 0.8) << phi;  // the DEM writes its filling's phi
  auto bare = res::read(exp);
  bare.metadata.packing_fraction = silo::not_given;
  const auto no_phi = silo::calibration::test::temp_path("packing_no_phi.h5");
  res::write(no_phi, bare);
  const std::string opts = " --config " + config.string() +
                           " --fit restitution=0.3:0.8 --design grid --design-points 3 --bootstrap 0 --grid-points 6";
  const auto refused = [&](const std::string& args, const std::string& words) {
    const auto r = silo_cli("fit dem" + opts + args + " --work-dir " + (dir / "never").string());
    EXPECT_EQ(r.status, 1) << args << ": " << r.output;
    EXPECT_NE(r.output.find(words), std::string::npos) << args << ": " << r.output;
    const auto last = r.output.substr(r.output.rfind("silo: error:"));
    EXPECT_EQ(last.find('\n'), last.size() - 1) << r.output;  // one line
    EXPECT_FALSE(fs::exists(dir / "never")) << args << ": refused before any DEM run";
  };
  refused(" --experiment " + no_phi.string() + " --packing-fraction-sigma 0.01",
          no_phi.string() + ": no metadata packing_fraction");
  refused(" --experiment " + exp.string() + " --packing-fraction 0.6", "fitted only with its error");
  refused(" --experiment " + exp.string() + " --packing-fraction-sigma 0.01 --direct", "needs the surrogate");
  const auto r = silo_cli("fit dem" + opts + " --experiment " + no_phi.string() +
                          " --packing-fraction 0.61 --packing-fraction-sigma 0.01 -j 2 --work-dir " +
                          (dir / "runs").string() + " -o " + (dir / "fit.h5").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("packing fraction after filling: measured 0.61 +- 0.01, surface at the optimum"),
            std::string::npos)
      << r.output;
  const auto rec = res::read(dir / "fit.h5").fits.at(0);
  EXPECT_EQ(rec.num_residuals, 5);  // 2 curves x (mean, rise), and phi
  EXPECT_DOUBLE_EQ(rec.attributes.get("packing_fraction_measured").value_or(0), 0.61);
  // the surface's phi at the optimum is the design runs' (one parameter, e_n: a filling's phi barely
  // depends on it), and the confirming run's is its own filling's
  const double surface = rec.attributes.get("packing_fraction_surface").value_or(0);
  double lo = 1, hi = 0;
  for (int k = 0; k < 3; ++k) {
    const double v = res::read(dir / "runs" / ("point_000" + std::to_string(k) + ".h5")).metadata.packing_fraction;
    lo = std::min(lo, v), hi = std::max(hi, v);
  }
  EXPECT_GE(surface, lo - 0.02);
  EXPECT_LE(surface, hi + 0.02);
  EXPECT_TRUE(rec.attributes.get("packing_fraction_confirm").has_value());
  const auto w = silo_cli("fit dem" + opts + " --experiment " + exp.string() +
                          " --packing-fraction-sigma 0.01 --work-dir " + (dir / "runs").string() + " -o " +
                          (dir / "slurm_fit.h5").string() + " --slurm " + (dir / "jobs").string());
  ASSERT_EQ(w.status, 0) << w.output;
  const std::string merge = silo::calibration::test::slurp(dir / "jobs/merge.sbatch");
  EXPECT_NE(merge.find("--packing-fraction-sigma 0.01"), std::string::npos) << merge;
  // a drop test's e_n beside the curves and phi: refused where it cannot apply, else one more output
  refused(" --experiment " + exp.string() + " --prior youngs_modulus=1e5:1e4",
          "a prior on youngs_modulus, which is not fitted");
  refused(" --experiment " + exp.string() + " --prior restitution=0.5", "must read name=value:sigma");
  refused(" --experiment " + exp.string() + " --prior restitution=0.5:0.1 --direct", "--prior needs the surrogate");
  const auto p = silo_cli("fit dem" + opts + " --experiment " + no_phi.string() +
                          " --packing-fraction 0.61 --packing-fraction-sigma 0.01 --prior restitution=0.55:0.05"
                          " --merge --no-confirm --work-dir " +
                          (dir / "runs").string() + " -o " + (dir / "prior.h5").string());
  ASSERT_EQ(p.status, 0) << p.output;
  EXPECT_NE(p.output.find("restitution measured apart (prior): 0.55 +- 0.05"), std::string::npos) << p.output;
  const auto prec = res::read(dir / "prior.h5").fits.at(0);
  EXPECT_EQ(prec.num_residuals, 6);  // 2 curves x (mean, rise), phi and e_n
  EXPECT_DOUBLE_EQ(prec.attributes.get("prior_restitution").value_or(0), 0.55);
  EXPECT_DOUBLE_EQ(prec.attributes.get("packing_fraction_measured").value_or(0), 0.61);  // still phi's
  EXPECT_LT(prec.parameters.at(0).std_error, 0.05);  // no worse than the drop test alone
  const auto ws = silo_cli("fit dem" + opts + " --experiment " + exp.string() +
                           " --prior restitution=0.55:0.05 --work-dir " + (dir / "runs").string() + " -o " +
                           (dir / "slurm_prior.h5").string() + " --slurm " + (dir / "jobs_prior").string());
  ASSERT_EQ(ws.status, 0) << ws.output;
  const std::string merge_prior = silo::calibration::test::slurp(dir / "jobs_prior/merge.sbatch");
  EXPECT_NE(merge_prior.find("--prior 'restitution=0.55:0.05'"), std::string::npos) << merge_prior;
}

// --locate-by-packing on the command line: the box's ends filled once (kept), an experiment's phi
// outside them refused with one line, the design made in the located box (its own folder), the
// record and summary saying where; --merge fits it again without a DEM run; the refusals.
TEST(DemFitCli, LocateByPackingMakesTheDesignWhereTheFillingSays) {
  if (!std::filesystem::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first";
  namespace fs = std::filesystem;
  const auto [config, exp] = toy_fit("locate");
  const auto dir = silo::calibration::test::temp_path("locate");
  const std::string opts = " --config " + config.string() + " --experiment " + exp.string() +
                           " --fit youngs_modulus=5e4:5e5,restitution=0.3:0.8 --design levels --design-levels 3"
                           " --design-points 9 --bootstrap 0 --grid-points 6 --no-confirm -j 2 --work-dir " +
                           (dir / "runs").string() + " -o " + (dir / "fit.h5").string();
  for (const char* bad : {" --locate-by-packing 0.2",  // no phi error
                          " --locate-by-packing 0.2 --packing-fraction-sigma 0.01 --direct",
                          " --locate-by-packing 0.2 --packing-fraction-sigma 0.01 --slurm jobs"}) {
    const auto r = silo_cli("fit dem" + opts + bad);
    EXPECT_EQ(r.status, 1) << bad << ": " << r.output;
    EXPECT_FALSE(fs::exists(dir / "runs")) << bad << ": refused before any DEM run";
  }
  const auto outside =
      silo_cli("fit dem" + opts + " --locate-by-packing 0.2 --packing-fraction-sigma 0.01 --packing-fraction 0.99");
  EXPECT_EQ(outside.status, 1) << outside.output;
  EXPECT_NE(outside.output.find("silo: error: the experiment's packing fraction 0.99 lies outside"), std::string::npos)
      << outside.output;
  double phi[2];
  for (int k = 0; k < 2; ++k) {
    const auto f = dir / "runs/locate" / ("fill_" + std::to_string(k) + ".h5");
    ASSERT_TRUE(fs::exists(f)) << "the locating fillings are kept";
    phi[k] = res::read(f).metadata.packing_fraction;
  }
  const double between = 0.5 * (phi[0] + phi[1]);
  char given[64];
  std::snprintf(given, sizeof given, " --packing-fraction %.6f", between);
  const auto r = silo_cli("fit dem" + opts + " --locate-by-packing 0.2 --packing-fraction-sigma 0.01" + given);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.find("locating filling at"), std::string::npos) << "the fillings were reused: " << r.output;
  EXPECT_NE(r.output.find("Y_m located by the filling at"), std::string::npos) << r.output;
  const auto rec = res::read(dir / "fit.h5").fits.at(0);
  const double lo = rec.attributes.get("located_lower").value_or(0),
               hi = rec.attributes.get("located_upper").value_or(0);
  EXPECT_NEAR(std::log10(hi / lo), 0.4, 1e-9);
  EXPECT_GE(lo, 5e4 * (1 - 1e-12));
  EXPECT_LE(hi, 5e5 * (1 + 1e-12));
  EXPECT_GE(rec.parameters[0].value, lo * (1 - 1e-9)) << "the fit's box is the located one";
  EXPECT_LE(rec.parameters[0].value, hi * (1 + 1e-9));
  std::size_t points = 0;
  for (const auto& e : fs::directory_iterator(dir / "runs"))
    if (e.path().filename().string().rfind("located_", 0) == 0)
      for (const auto& f : fs::directory_iterator(e.path()))
        points += f.path().filename().string().rfind("point_", 0) == 0;
  EXPECT_EQ(points, 9u);
  const auto again =
      silo_cli("fit dem" + opts + " --locate-by-packing 0.2 --packing-fraction-sigma 0.01 --merge" + given);
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_EQ(again.output.find("design point"), std::string::npos) << "no DEM run: " << again.output;
  EXPECT_DOUBLE_EQ(res::read(dir / "fit.h5").fits.at(0).parameters[0].value, rec.parameters[0].value);
}

// --engine liggghts: every DEM run of the fit is a LIGGGHTS deck, written, run and read back; its
// flow rates are the built-in DEM's within the noise of 250 grains.
TEST(DemFitCli, LiggghtsEngineRunsTheDesignAsDecks) {
  if (!std::filesystem::exists(SILO_CLI)) GTEST_SKIP() << "build the silo target first";
  if (!silo::simulation::liggghts::available())
    GTEST_SKIP() << "liggghts is not installed (scripts/setup.sh --with-liggghts installs it)";
  namespace fs = std::filesystem;
  const auto [config, exp] = toy_fit("engine");
  const auto dir = silo::calibration::test::temp_path("engine");
  const std::string opts = " --config " + config.string() + " --experiment " + exp.string() +
                           " --fit restitution=0.3:0.8 --design grid --design-points 3 --bootstrap 0 --grid-points 6"
                           " -j 2";
  const auto refused = silo_cli("fit dem" + opts + " --engine liggghts --packing " + (dir / "p.h5").string() +
                                " --work-dir " + (dir / "x").string() + " -o " + (dir / "x.h5").string());
  EXPECT_NE(refused.status, 0);
  EXPECT_NE(refused.output.find("a shared packing is the built-in DEM's"), std::string::npos) << refused.output;

  const auto missing = silo_cli("fit dem" + opts + " --engine liggghts --liggghts no-such-liggghts --work-dir " +
                                (dir / "m").string() + " -o " + (dir / "m.h5").string());
  EXPECT_NE(missing.status, 0);
  EXPECT_NE(missing.output.find("no-such-liggghts not found on PATH"), std::string::npos) << missing.output;
  EXPECT_FALSE(fs::exists(dir / "m")) << "nothing is written before the engine is found";

  const auto lig = silo_cli("fit dem" + opts + " --engine liggghts --work-dir " + (dir / "lig").string() + " -o " +
                            (dir / "lig.h5").string());
  ASSERT_EQ(lig.status, 0) << lig.output;
  const auto fit = res::read(dir / "lig.h5");
  ASSERT_EQ(fit.fits.size(), 1u);
  EXPECT_EQ(fit.fits[0].attributes.get_text("engine").value_or(""), "liggghts");
  const auto builtin = silo_cli("fit dem" + opts + " --design-only --work-dir " + (dir / "builtin").string() + " -o " +
                                (dir / "builtin.h5").string());
  ASSERT_EQ(builtin.status, 0) << builtin.output;
  double q_lig = 0, q_builtin = 0;
  for (int k = 0; k < 3; ++k) {
    const std::string name = "point_000" + std::to_string(k);
    const auto deck = dir / "lig" / (name + ".deck");
    EXPECT_TRUE(fs::exists(deck / "log.liggghts")) << "design point " << k << " ran as a LIGGGHTS deck";
    const auto run = res::read(dir / "lig" / (name + ".h5"));
    EXPECT_EQ(run.metadata.title, "LIGGGHTS silo discharge") << k;
    ASSERT_TRUE(run.discharge && run.discharge->has(silo::names::flow_rate)) << k;
    q_lig += silo::analysis::median_flowing_rate(run.discharge->at(silo::names::flow_rate).values);
    const auto own = res::read(dir / "builtin" / (name + ".h5"));
    q_builtin += silo::analysis::median_flowing_rate(own.discharge->at(silo::names::flow_rate).values);
  }
  EXPECT_TRUE(fs::exists(dir / "lig" / "confirm.deck" / "log.liggghts")) << "the confirming run is LIGGGHTS' too";
  // The same silo in both engines: the mean of the three runs' flowing Q agrees to the toy's noise.
  EXPECT_NEAR(q_lig / q_builtin, 1.0, 0.25) << q_lig / 3 << " kg/s (LIGGGHTS) vs " << q_builtin / 3 << " kg/s";

  // The Slurm tasks carry the engine.
  const auto s = silo_cli("fit dem" + opts + " --engine liggghts --work-dir " + (dir / "s").string() + " -o " +
                          (dir / "s.h5").string() + " --slurm " + (dir / "jobs").string());
  ASSERT_EQ(s.status, 0) << s.output;
  EXPECT_NE(silo::calibration::test::slurp(dir / "jobs/design.sbatch").find("--engine liggghts"), std::string::npos);
}
