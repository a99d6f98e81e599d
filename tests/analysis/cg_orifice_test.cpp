// Derived quantities on synthetic field sets with known answers, the K(D) fit, and the VTK export.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>

#include "silo/analysis/cg/orifice.hpp"
#include "silo/analysis/cg/vtk.hpp"
#include "silo/core/error.hpp"

namespace cg = silo::analysis::cg;
using std::numbers::pi;

namespace {

// rz field set with phi = 0.6 below h, p(z) = p0 + b z - c z^2 (maximum at z = b / 2c), sigma_zz = s0.
silo::results::FieldSet synthetic(const std::vector<double>& heights, double p0, double b, double c, double s0) {
  silo::results::FieldSet fs;
  fs.name = "cg";
  fs.geometry = "rz";
  std::vector<double> z, r;
  for (int k = 0; k <= 120; ++k) z.push_back(k * 0.001);
  for (int k = 0; k <= 40; ++k) r.push_back(k * 0.001);
  fs.axes = {{"z", "m", z}, {"r", "m", r}};
  const std::size_t np = z.size() * r.size();
  silo::results::Field phi{"packing_fraction", "1", {}}, p{"pressure", "Pa", {}}, szz{"stress_zz", "Pa", {}};
  for (std::size_t f = 0; f < heights.size(); ++f) {
    fs.frame_time.push_back(0.5 * static_cast<double>(f));
    fs.frame_fill_height.push_back(heights[f]);
    for (double zz : z)
      for (std::size_t ir = 0; ir < r.size(); ++ir) {
        const bool in = zz <= heights[f];
        phi.data.push_back(in ? 0.6 : 0.0);
        // The pressure grows with the column: scale by h.
        p.data.push_back(in ? heights[f] * (p0 + b * zz - c * zz * zz) : 0.0);
        szz.data.push_back(s0 * heights[f]);
      }
  }
  (void)np;
  fs.fields = {phi, p, szz};
  fs.attributes.set("mean_diameter", 0.004, "m");
  fs.attributes.set("particle_density", 1000.0, "kg/m^3");
  return fs;
}

}  // namespace

TEST(CgOrifice, PressureMaximumGradientAndStress) {
  const std::vector<double> h{0.1, 0.09, 0.08, 0.07};
  const double p0 = 1000, b = 2e5, c = 2e6;  // max at z = 0.05 m
  const auto fs = synthetic(h, p0, b, c, 50);
  cg::OrificeOptions o;
  o.orifice_diameter = 0.012;
  o.silo_diameter = 0.08;
  const auto res = cg::analyse_orifice(fs, o);
  const auto& t = res.orifice;
  ASSERT_EQ(t.rows(), 4u);
  for (std::size_t f = 0; f < h.size(); ++f) {
    const double L = b / (2 * c), pm = h[f] * (p0 + b * L - c * L * L);
    EXPECT_NEAR(t.at("pressure_max_height").values[f], L, 1e-4);
    EXPECT_NEAR(t.at("pressure_max").values[f], pm, 1e-6 * pm);
    EXPECT_NEAR(t.at("pressure_orifice").values[f], h[f] * p0, 1e-3 * pm);
    EXPECT_NEAR(t.at("pressure_gradient").values[f], (pm - h[f] * p0) / L, 0.01 * (pm - h[f] * p0) / L);
    EXPECT_NEAR(t.at("sigma_zz_orifice").values[f], 50 * h[f], 1e-9);
    EXPECT_NEAR(t.at("packing_fraction_orifice").values[f], 0.6, 1e-12);
  }
  // p_h = rho_p phi g D_silo with the mean phi of the first frame.
  EXPECT_NEAR(res.hydrostatic_pressure, 1000 * 0.6 * silo::standard_gravity * 0.08, 1e-9);
  EXPECT_NEAR(t.at("stress_zz_normalized").values[0], 5.0 / res.hydrostatic_pressure, 1e-12);
  EXPECT_EQ(res.axial_profile.rows(), 4u * 121u);
  EXPECT_FALSE(res.flow_rate_model.has_value());
  o.orifice_diameter = silo::not_given;
  EXPECT_THROW(cg::analyse_orifice(fs, o), silo::ConfigError);
}

TEST(CgOrifice, FitMinimumHeightLeavesLateFramesOutOfTheFit) {
  const std::vector<double> h{0.1, 0.09, 0.08, 0.07};
  const auto fs = synthetic(h, 1000, 2e5, 2e6, 50);
  cg::OrificeOptions o;
  o.orifice_diameter = 0.012;
  o.silo_diameter = 0.08;
  const std::vector<double> q{0.02, 0.019, 0.018, 1.0};  // the last frame is far off
  const auto all = cg::analyse_orifice(fs, o, q);
  o.fit_min_fill_height = 0.075;
  const auto tall = cg::analyse_orifice(fs, o, q);
  ASSERT_TRUE(all.flow_rate_model && tall.flow_rate_model);
  EXPECT_EQ(all.flow_rate_model->num_residuals, 4);
  EXPECT_EQ(tall.flow_rate_model->num_residuals, 3);
  EXPECT_NEAR(*tall.flow_rate_model->attributes.get("min_fill_height"), 0.075, 1e-15);
  // Without the outlier K is smaller, and the model column is still filled for every frame.
  EXPECT_LT(tall.flow_rate_model->parameters[0].value, all.flow_rate_model->parameters[0].value);
  for (double m : tall.orifice.at("flow_rate_model").values) EXPECT_TRUE(std::isfinite(m));
  o.fit_min_fill_height = -1;
  EXPECT_THROW(cg::analyse_orifice(fs, o, q), silo::ConfigError);
}

TEST(CgOrifice, HydraulicCoefficientFitRecoversK) {
  const double D = 0.012, rho_p = 1000, g = 9.81, K_true = 3e-6;
  std::mt19937 gen(1);
  std::normal_distribution<double> noise(0, 1);
  std::vector<double> h, q, phi, grad;
  for (int k = 0; k < 30; ++k) {
    h.push_back(0.1 - 0.002 * k);
    phi.push_back(0.55 + 0.001 * k);
    grad.push_back(2e4 - 300.0 * k);
    const double a = rho_p * phi.back() * pi * D * D / 4 * (grad.back() + rho_p * phi.back() * g);
    q.push_back(K_true * a * (1 + 0.01 * noise(gen)));
  }
  const auto fit = cg::fit_hydraulic_coefficient(h, q, phi, grad, D, rho_p, g);
  EXPECT_EQ(fit.termination, silo::results::Termination::converged);
  ASSERT_EQ(fit.parameters.size(), 1u);
  const auto& K = fit.parameters[0];
  EXPECT_NEAR(K.value, K_true, 3 * K.std_error);
  // 1 % noise on 30 points: the standard error of K is about 0.01 K / sqrt(30).
  EXPECT_GT(K.std_error, 0.3 * 0.01 * K_true / std::sqrt(30.0));
  EXPECT_LT(K.std_error, 3.0 * 0.01 * K_true / std::sqrt(30.0));
  EXPECT_EQ(fit.residuals.rows(), 30u);
  const auto none = cg::fit_hydraulic_coefficient({0.1}, {1.0}, {0.6}, {1e4}, D, rho_p, g);
  EXPECT_EQ(none.termination, silo::results::Termination::failure);
}

TEST(CgVtk, WritesLegacyFilesParaViewReads) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("cg_vtk_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto set = synthetic({0.1}, 1000, 2e5, 2e6, 50);
  cg::write_vtk_fields(dir / "f.vtk", set, 0);
  std::ifstream in(dir / "f.vtk");
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "# vtk DataFile Version 3.0");
  std::stringstream all;
  all << in.rdbuf();
  EXPECT_NE(all.str().find("DIMENSIONS 41 1 121"), std::string::npos);
  EXPECT_NE(all.str().find("POINT_DATA 4961"), std::string::npos);
  EXPECT_NE(all.str().find("SCALARS pressure double 1"), std::string::npos);
  EXPECT_THROW(cg::write_vtk_fields(dir / "g.vtk", set, 3), silo::ConfigError);
  silo::results::Snapshot s;
  s.position = {0, 0, 0, 1, 1, 1};
  s.velocity = {0, 0, 1, 0, 0, 2};
  s.radius = {0.5, 0.5};
  s.mass = {1, 1};
  cg::write_vtk_particles(dir / "p.vtk", s);
  std::ifstream pin(dir / "p.vtk");
  std::stringstream p;
  p << pin.rdbuf();
  EXPECT_NE(p.str().find("POINTS 2 double"), std::string::npos);
  EXPECT_NE(p.str().find("VECTORS velocity double"), std::string::npos);
  fs::remove_all(dir);
}

namespace {

// A /discharge table: rows every 0.1 s from 0 to t_end, h(t) and Q(t) given.
template <typename H, typename Q>
silo::results::Table discharge_table(double t_end, H h, Q q) {
  std::vector<double> t, hs, qs;
  for (int k = 0; k * 0.1 <= t_end + 1e-9; ++k) {
    t.push_back(0.1 * k);
    hs.push_back(h(0.1 * k));
    qs.push_back(q(0.1 * k));
  }
  silo::results::Table d;
  d.set("time", "s", t);
  d.set("fill_height", "m", hs);
  d.set("flow_rate", "kg/s", qs);
  return d;
}

}  // namespace

// Q at a column height: linear in h on the draining rows, NaN where the run never was; the rows after the
// flow stopped (Q = 0 while the grains left at the wall read a mid-column height of 0.12 m) and the
// rows where the height rises again do not count.
TEST(CgRunHeight, FlowRateAtHeightFollowsTheDrainingRows) {
  // Drains h = 0.16 - 0.04 t with Q = 0.1 h until t = 1 (h = 0.12), then stops; the 8-bin height of
  // the remnant reads 0.15.
  const auto d = discharge_table(
      3.0, [](double t) { return t <= 1.0 + 1e-9 ? 0.16 - 0.04 * t : 0.15; },
      [](double t) { return t <= 1.0 + 1e-9 ? 0.1 * (0.16 - 0.04 * t) : 0.0; });
  EXPECT_NEAR(cg::flow_rate_at_height(d, 0.136), 0.0136, 1e-12);
  EXPECT_NEAR(cg::flow_rate_at_height(d, 0.15), 0.015, 1e-12);  // not the remnant's Q = 0 at h = 0.15
  EXPECT_NEAR(cg::flow_rate_at_height(d, 0.16), 0.016, 1e-12);
  EXPECT_TRUE(std::isnan(cg::flow_rate_at_height(d, 0.11)));  // never drained that far
  EXPECT_TRUE(std::isnan(cg::flow_rate_at_height(d, 0.17)));
  EXPECT_NEAR(cg::flow_end_time(d), 1.0, 1e-12);
  // A height that jumps up during the flow (a crater) is skipped; Q interpolates between the rows around it.
  auto j = discharge_table(
      1.0, [](double t) { return std::abs(t - 0.5) < 1e-9 ? 0.155 : 0.16 - 0.04 * t; },
      [](double t) { return 0.1 * (0.16 - 0.04 * t); });
  EXPECT_NEAR(cg::flow_rate_at_height(j, 0.14), 0.014, 1e-12);
}

// DrainingColumn: the lowest height so far, held while the recorded height rises again (a crater),
// none after the flow stopped.
TEST(CgRunHeight, DrainingColumnHoldsTheLowestHeightAndEndsWithTheFlow) {
  cg::DrainingColumn c(1.0);
  EXPECT_DOUBLE_EQ(c.height(0.0, 0.16), 0.16);
  EXPECT_DOUBLE_EQ(c.height(0.3, 0.148), 0.148);
  EXPECT_DOUBLE_EQ(c.height(0.6, 0.155), 0.148);  // rose again: held
  EXPECT_DOUBLE_EQ(c.height(0.9, 0.13), 0.13);
  EXPECT_TRUE(std::isnan(c.height(0.95, silo::not_given)));
  EXPECT_TRUE(std::isnan(c.height(2.0, 0.147)));  // after the flow stopped
  EXPECT_EQ(c.held(), 1u);
  EXPECT_EQ(c.after_flow(), 1u);
  cg::DrainingColumn open;  // the flow never stops in the data
  EXPECT_DOUBLE_EQ(open.height(5.0, 0.1), 0.1);
  EXPECT_EQ(open.after_flow(), 0u);
}
