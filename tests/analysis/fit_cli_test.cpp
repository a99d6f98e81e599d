// silo fit end to end: runs discharging at Beverloo rates through four orifices are analysed,
// `silo fit steady` and `silo fit beverloo` recover Q and (C, k); `silo fit janssen` on /filling.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "silo/analysis/analyze_run.hpp"
#include "silo/core/names.hpp"
#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace {

constexpr double rho_p = 1040, phi = 0.62, d = 7e-3, C = 0.58, k = 1.5, total = 8.0;

double beverloo_q(double D) { return C * rho_p * phi * std::sqrt(silo::standard_gravity) * std::pow(D - k * d, 2.5); }

silo::results::Run analysed_run(double D, unsigned seed) {
  silo::results::Run run;
  char id[32];
  std::snprintf(id, sizeof id, "D%.3f", D);
  run.metadata.run_id = id;
  run.metadata.silo_diameter = 0.144;
  run.metadata.particle_density = rho_p;
  run.metadata.packing_fraction = phi;
  run.metadata.grain_diameter = d;
  run.metadata.orifice_diameter = D;
  const double q = beverloo_q(D), t_end = 2.0 + total / q;
  silo::results::RawRecording raw;
  raw.nominal_rate_hz = 1000;
  silo::results::RawChannel m{silo::names::discharged_mass_channel, "mass", "kg", {}, {}, {}};
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, 1e-3);
  for (std::size_t i = 0; static_cast<double>(i) * 1e-3 < t_end + 4; ++i) {
    const double t = static_cast<double>(i) * 1e-3;
    raw.time.push_back(t);
    m.values.push_back(std::clamp(q * (t - 2.0), 0.0, total) + noise(rng));
  }
  raw.channels = {m};
  run.raw = raw;
  silo::analysis::AnalyzeOptions o;
  o.keep_raw = false;
  return silo::analysis::analyze_run(run, o);
}

}  // namespace

TEST(FitCli, SteadyAndBeverlooRecoverTheInput) {
  TempDir dir;
  std::string files;
  const std::vector<double> D{0.04, 0.05, 0.06, 0.07};
  for (std::size_t i = 0; i < D.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "run%zu.h5", i);
    const auto f = dir.path / name;
    silo::results::write(f, analysed_run(D[i], static_cast<unsigned>(i) + 1));
    files += " " + f.string();
  }
  int rc = -1;
  auto log = run_command(std::string(SILO_CLI) + " fit steady " + (dir.path / "run0.h5").string() + " 2>&1", &rc);
  ASSERT_EQ(rc, 0) << log;
  const auto run0 = silo::results::read(dir.path / "run0.h5");
  ASSERT_EQ(run0.fits.size(), 1u);
  EXPECT_EQ(run0.fits[0].name, "steady_flow_rate");
  EXPECT_NEAR(run0.fits[0].parameters[0].value, beverloo_q(0.04), 1e-4 * beverloo_q(0.04));
  EXPECT_NEAR(*run0.discharge->attributes.get("steady_flow_rate"), beverloo_q(0.04), 1e-4 * beverloo_q(0.04));

  log = run_command(std::string(SILO_CLI) + " fit beverloo" + files + " -o " + (dir.path / "bev.h5").string() + " 2>&1",
                    &rc);
  ASSERT_EQ(rc, 0) << log;
  const auto bev = silo::results::read(dir.path / "bev.h5");
  ASSERT_EQ(bev.fits.size(), 1u);
  EXPECT_EQ(bev.fits[0].termination, silo::results::Termination::converged);
  EXPECT_NEAR(bev.fits[0].parameters[0].value, C, 0.01);
  EXPECT_NEAR(bev.fits[0].parameters[1].value, k, 0.05);
  EXPECT_EQ(bev.metadata.derived_from.size(), 4u);

  log = run_command(std::string(SILO_CLI) + " fit gradient " + (dir.path / "run1.h5").string() + " 2>&1", &rc);
  ASSERT_EQ(rc, 0) << log;
  const auto run1 = silo::results::read(dir.path / "run1.h5");
  const auto& g = run1.fits[0].parameters[0];
  EXPECT_LT(std::fabs(g.value), 4 * g.std_error + 1e-6);  // constant Q: no height dependence
}

TEST(FitCli, JanssenFromFilling) {
  TempDir dir;
  silo::results::Run run;
  std::vector<double> h, F;
  for (int i = 1; i <= 60; ++i) {
    h.push_back(0.01 * i);
    F.push_back(100 * (h.back() <= 0.03 ? h.back() : 0.03 + 0.1 * (1 - std::exp(-(h.back() - 0.03) / 0.1))));
  }
  silo::results::Table fill;
  fill.set(silo::names::fill_height, "m", h);
  fill.set(silo::names::basal_force, "N", F);
  run.filling = fill;
  silo::results::write(dir.path / "fill.h5", run);
  int rc = -1;
  const auto log =
      run_command(std::string(SILO_CLI) + " fit janssen " + (dir.path / "fill.h5").string() + " 2>&1", &rc);
  ASSERT_EQ(rc, 0) << log;
  const auto out = silo::results::read(dir.path / "fill.h5");
  ASSERT_EQ(out.fits.size(), 1u);
  EXPECT_NEAR(out.fits[0].parameters[2].value, 0.1, 1e-4);
  EXPECT_NE(log.find("saturation_length"), std::string::npos);
}
