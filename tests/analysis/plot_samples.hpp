#pragma once
// Synthetic results files for the figure tests and the gallery (docs/gallery.md). Shapes follow
// Pongo et al. (2021): hard grains discharge at constant Q with F_b dropping at the opening, flat,
// then falling; soft grains discharge with Q falling linearly with h and F_b near hydrostatic.
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "silo/core/names.hpp"
#include "silo/core/results.hpp"

namespace plot_samples {

using silo::results::Run;
using silo::results::Table;
namespace names = silo::names;

inline constexpr double silo_diameter = 0.144;  // m
inline constexpr double g = 9.80665;

struct Grains {
  std::string material;
  double d, rho_p, phi, youngs, restitution, friction;
  silo::results::Source source;
};
inline Grains peas() { return {"peas", 6.92e-3, 1230, 0.62, 1e9, 0.5, 0.4, silo::results::Source::average}; }
inline Grains hydrogel() { return {"hydrogel", 9.2e-3, 1030, 0.64, 5e4, 0.5, 0.02, silo::results::Source::average}; }
inline Grains dem(double youngs, double mu) {
  return {"", 9.2e-3, 1000, 0.6, youngs, youngs > 1e7 ? 0.9 : 0.5, mu, silo::results::Source::simulation};
}

inline void fill_metadata(Run& run, const Grains& gr, double orifice, double h0, int runs) {
  auto& m = run.metadata;
  m.source = gr.source;
  m.material = gr.material;
  m.grain_diameter = gr.d;
  m.particle_density = gr.rho_p;
  m.packing_fraction = gr.phi;
  m.unit_grain_mass = gr.rho_p * silo::pi * gr.d * gr.d * gr.d / 6;
  m.silo_diameter = silo_diameter;
  m.orifice_diameter = orifice;
  m.fill_height = h0;
  if (gr.source == silo::results::Source::simulation) {
    m.youngs_modulus = gr.youngs;
    m.restitution = gr.restitution;
    m.friction = gr.friction;
    m.poisson_ratio = 0.45;
  }
  for (int i = 0; i < runs; ++i) m.derived_from.push_back("run" + std::to_string(i));
}

inline double column_weight(const Grains& gr) {  // W(D_silo)
  return gr.rho_p * gr.phi * silo::pi * silo_diameter * silo_diameter / 4 * silo_diameter * g;
}

// A discharge on a time grid. q_of_h: grains/s as a function of h/D_silo; fb_of_h: F_b/W(D_silo).
template <class Q, class F>
Run discharge(const Grains& gr, double orifice, double h0_over, int rows, Q q_of_h, F fb_of_h, int runs, unsigned seed,
              double noise = 0.012) {
  Run run;
  const double h0 = h0_over * silo_diameter;
  fill_metadata(run, gr, orifice, h0, runs);
  const double mg = run.metadata.unit_grain_mass;
  const double area = silo::pi * silo_diameter * silo_diameter / 4;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0, 1);
  // Integrate h(t) with Q(h) until the silo is empty.
  std::vector<double> t, h, q, qs, fb, fbs;
  double hh = h0, tt = 0;
  const double dt_guess = [&] {
    const double q0 = q_of_h(h0_over) * mg / (gr.rho_p * gr.phi * area);  // dh/dt (m/s)
    return h0 / q0 / rows;
  }();
  while (hh > 0 && t.size() < static_cast<std::size_t>(4 * rows)) {
    const double x = hh / silo_diameter;
    const double qv = q_of_h(x), fv = fb_of_h(x, tt);
    t.push_back(tt);
    h.push_back(hh);
    q.push_back(qv * (1 + noise * n01(rng)));
    qs.push_back(qv * 2 * noise);
    fb.push_back(fv + noise * 0.5 * n01(rng) * (0.2 + fv));
    fbs.push_back(noise * (0.2 + fv));
    hh -= qv * mg / (gr.rho_p * gr.phi * area) * dt_guess;
    tt += dt_guess;
  }
  Table d;
  d.set(names::time, "s", t);
  d.set(names::fill_height, "m", h);
  std::vector<double> qkg(q);
  for (double& v : qkg) v *= mg;
  d.set(names::flow_rate, "kg/s", qkg);
  d.set(names::flow_rate_grains, "1/s", q);
  d.set(names::basal_force_normalized, "1", fb);
  if (runs > 1) {
    d.set(std::string(names::flow_rate_grains) + "_std", "1/s", qs);
    d.set(std::string(names::basal_force_normalized) + "_std", "1", fbs);
    d.attributes.set("abscissa", names::time);
  }
  d.attributes.set("weight_of_column", column_weight(gr), "N");
  run.discharge = d;
  return run;
}

// Hard grains: constant Q, F_b from the Janssen value down to a plateau, falling for h < ~1.3 D_silo.
inline Run hard_discharge(double orifice, int rows = 400, unsigned seed = 1, int runs = 4) {
  const auto gr = peas();
  const double q = 180.0 * std::pow(orifice / 0.02, 2.5);  // Beverloo-like scaling with D
  return discharge(
      gr, orifice, 5.56, rows, [q](double) { return q; },
      [](double x, double t) {
        const double plateau = 0.78, start = 1.25;
        const double level = plateau + (start - plateau) * std::exp(-t / 0.4);
        return x > 1.3 ? level : level * std::pow(x / 1.3, 1.5);
      },
      runs, seed);
}

// Soft grains: Q falling linearly with h towards the bottom, F_b close to hydrostatic.
inline Run soft_discharge(double orifice, int rows = 400, unsigned seed = 2, int runs = 10) {
  const auto gr = hydrogel();
  return discharge(
      gr, orifice, 4.17, rows, [](double x) { return 40.0 + 14.0 * x; },
      [](double x, double) { return 0.93 * x * (1 - 0.02 * x); }, runs, seed);
}

// A DEM run of the friction sweep.
inline Run sweep_run(double youngs, double mu, int rows = 300) {
  const auto gr = dem(youngs, mu);
  const bool hard = youngs > 1e7;
  const double q0 = 260.0 / (1 + 1.2 * mu);
  const double slope = hard ? 0.0 : 22.0 / (1 + 8 * mu);  // grains/s per D_silo
  const double sat = 1.5 / (1 + 3 * mu) + 0.25;
  return discharge(
      gr, 6.5 * gr.d, 4.17, rows, [=](double x) { return q0 - slope * (4.17 - x); },
      [=](double x, double) { return hard ? sat * (1 - std::exp(-x / sat)) : 0.95 * x / (1 + 0.3 * mu * x); }, 4,
      static_cast<unsigned>(mu * 1000 + youngs / 1e5), 0.008);
}

// The filling curve with its Janssen fit: F_b = W(H) (lambda/H)(1 - exp(-h/lambda)).
inline Run filling(int rows = 200, double lambda_over = 0.55) {
  Run run;
  const auto gr = peas();
  const double h_full = 5.56 * silo_diameter, lambda = lambda_over * silo_diameter;
  fill_metadata(run, gr, 0.02, h_full, 1);
  run.metadata.source = silo::results::Source::experiment;
  const double w_full = column_weight(gr) * h_full / silo_diameter;
  std::mt19937 rng(3);
  std::normal_distribution<double> n01(0, 1);
  std::vector<double> h, fb, model, res;
  for (int i = 0; i < rows; ++i) {
    const double hh = h_full * (i + 0.5) / rows;
    const double m = w_full * lambda / h_full * (1 - std::exp(-hh / lambda));
    h.push_back(hh);
    model.push_back(m);
    fb.push_back(m * (1 + 0.02 * n01(rng)) + 0.05 * n01(rng));
    res.push_back(fb.back() - m);
  }
  Table t;
  t.set(names::fill_height, "m", h);
  t.set(names::basal_force, "N", fb);
  t.attributes.set("weight_full", w_full, "N");
  run.filling = t;
  silo::results::FitRecord fit;
  fit.name = "janssen";
  fit.model = "F_b = rho_b g A lambda (1 - exp(-h/lambda))";
  fit.termination = silo::results::Termination::converged;
  fit.iterations = 7;
  fit.num_residuals = rows;
  fit.final_cost = 0.4;
  fit.parameters.push_back({"janssen_length", "m", lambda, 0.004, 0, silo::not_given, false});
  fit.parameters.push_back({"bulk_density", "kg/m^3", gr.rho_p * gr.phi, 0, silo::not_given, silo::not_given, true});
  fit.residuals.set(names::fill_height, "m", h);
  fit.residuals.set("data", "N", fb);
  fit.residuals.set("model", "N", model);
  fit.residuals.set("residual", "N", res);
  run.fits.push_back(fit);
  return run;
}

// Coarse-grained fields of a soft (or hard) discharge at several column heights, with the orifice
// table derived from them, as the coarse-graining module will write them.
inline Run fields(bool soft, int nr = 16, int nz = 80, std::vector<double> heights = {4.0, 3.0, 2.0, 1.2}) {
  Run run;
  auto gr = soft ? dem(1.25e5, 0.03) : dem(5e8, 0.03);
  const double orifice = (soft ? 3.04 : 6.5) * gr.d;
  fill_metadata(run, gr, orifice, heights.front() * silo_diameter, 4);
  silo::results::FieldSet fs;
  fs.name = "discharge_windows";
  fs.geometry = "rz";
  const double big_r = silo_diameter / 2, z_top = (heights.front() + 0.4) * silo_diameter;
  silo::results::Axis az{"z", "m", {}}, ar{"r", "m", {}};
  for (int i = 0; i < nz; ++i) az.values.push_back(z_top * (i + 0.5) / nz);
  for (int i = 0; i < nr; ++i) ar.values.push_back(big_r * (i + 0.5) / nr);
  fs.axes = {az, ar};
  std::vector<double> phi, vr, vz, p;
  const double ro = orifice / 2, rho = gr.rho_p;
  Table orifice_t;
  std::vector<double> th, tsig, tq, tpm, tl, tgrad, tphi;
  for (double hx : heights) {
    const double h = hx * silo_diameter;
    fs.frame_time.push_back((heights.front() - hx) * 12);
    fs.frame_fill_height.push_back(h);
    const double q = 40 + 14 * hx;                               // grains/s
    const double flow = q * run.metadata.unit_grain_mass / rho;  // m^3/s of grain volume
    double p_orifice_max = 0, z_max = 0;
    for (int iz = 0; iz < nz; ++iz)
      for (int ir = 0; ir < nr; ++ir) {
        const double z = az.values[iz], r = ar.values[ir];
        const double dist = std::hypot(r, z);
        const double surface = h - 0.15 * silo_diameter * (r / big_r) * (r / big_r);  // a shallow crater
        double ph = z < surface ? 0.6 : 0.0;
        if (ph > 0) ph -= (soft ? 0.12 : 0.2) * std::exp(-dist / (1.5 * ro));  // dilation near the orifice
        if (ph > 0 && !soft) ph += 0.03 * std::sin(r / gr.d * 6.28);           // layering of hard grains
        if (z < 0.5 * gr.d && r > ro) ph *= 0.9;
        phi.push_back(ph);
        const double speed = ph > 0 ? flow / (ph * (silo::pi * ro * ro + 2 * silo::pi * dist * dist)) : 0;
        vr.push_back(ph > 0 ? -speed * r / std::max(dist, 1e-9) : 0);
        vz.push_back(ph > 0 ? -speed * z / std::max(dist, 1e-9) : 0);
        const double depth = std::max(0.0, surface - z);
        const double lam = soft ? 3 * silo_diameter : 0.5 * silo_diameter;
        double pv = rho * 0.6 * g * lam * (1 - std::exp(-depth / lam));
        pv *= 1 - std::exp(-dist / (1.2 * ro + 0.3 * z));
        if (!soft) pv *= 1 + 0.8 * std::pow(r / big_r, 4);
        p.push_back(ph > 0 ? pv : 0);
        if (ir == 0 && ph > 0 && pv > p_orifice_max) p_orifice_max = pv, z_max = z;
      }
    const double ph_ref = rho * 0.6 * g * silo_diameter;  // p_h
    th.push_back(h);
    tsig.push_back(0.9 * (1 - std::exp(-hx / (soft ? 3.0 : 0.4))) + 0.05);
    tq.push_back(q * run.metadata.unit_grain_mass);
    tpm.push_back(p_orifice_max);
    tl.push_back(z_max);
    tgrad.push_back(p_orifice_max / std::max(z_max, 1e-3));
    tphi.push_back(0.5);
    (void)ph_ref;
  }
  fs.fields = {
      {"packing_fraction", "1", phi}, {"velocity_r", "m/s", vr}, {"velocity_z", "m/s", vz}, {"pressure", "Pa", p}};
  fs.attributes.set("kernel", "gaussian");
  fs.attributes.set("cg_width", gr.d / 2, "m");
  run.fields.push_back(fs);
  orifice_t.set(names::fill_height, "m", th);
  orifice_t.set("stress_zz_normalized", "1", tsig);
  orifice_t.set(names::flow_rate, "kg/s", tq);
  orifice_t.set("pressure_max", "Pa", tpm);
  orifice_t.set("pressure_max_height", "m", tl);
  orifice_t.set("pressure_gradient", "Pa/m", tgrad);
  orifice_t.set("packing_fraction_orifice", "1", tphi);
  run.tables["orifice"] = orifice_t;
  return run;
}

// A run with the hydraulic-coefficient fit of the flow-rate model, for K(D).
inline Run hydraulic(double d_over, double k, double k_err) {
  Run run;
  const auto gr = dem(1.25e5, 0.03);
  fill_metadata(run, gr, d_over * gr.d, 4.17 * silo_diameter, 4);
  silo::results::FitRecord fit;
  fit.name = "hydraulic_coefficient";
  fit.model = "Q = K phi(0,h) rho_p (D/2)^2 pi dp/L";
  fit.termination = silo::results::Termination::converged;
  fit.parameters.push_back({"hydraulic_coefficient", "m^3 s/kg", k, k_err, 0, silo::not_given, false});
  fit.residuals.set(names::fill_height, "m", {0.2, 0.3, 0.4});
  fit.residuals.set("data", "kg/s", {1, 1.1, 1.2});
  fit.residuals.set("model", "kg/s", {1, 1.1, 1.2});
  run.fits.push_back(fit);
  return run;
}

// Beverloo's law fitted to steady flow rates at several orifice sizes, for the fit report.
// A DEM fit record as `silo fit dem` writes it: Q and F_b/W residual curves, a design of 8 runs in
// (log10 Y_m, e_n) with one excluded, and the surrogate's chi2 map, a known quadratic with its
// minimum at (5.2, 0.55).
inline Run dem_fit_record() {
  Run run;
  const auto gr = peas();
  fill_metadata(run, gr, silo::not_given, 0.8, 1);
  silo::results::FitRecord fit;
  fit.name = "dem";
  fit.model = "DEM Q(h) and F_b/W(D_silo)(h) against the measured curves (surrogate)";
  fit.termination = silo::results::Termination::converged;
  fit.num_residuals = 4;
  fit.parameters.push_back(
      {"youngs_modulus", "Pa", std::pow(10.0, 5.2), std::pow(10.0, 5.2) * std::log(10.0) * 0.08, 4e4, 5e5, false});
  fit.parameters.push_back({"restitution", "1", 0.55, 0.06, 0.2, 0.85, false});
  fit.correlation = {1, -0.6, -0.6, 1};
  fit.attributes.set("log10_youngs_modulus", 5.2, "1");
  fit.attributes.set("log10_youngs_modulus_std_error", 0.08, "1");
  fit.attributes.set("path", "surrogate");
  fit.attributes.set("curve_0", "flow_rate");
  fit.attributes.set("curve_1", "basal_force_normalized");
  std::vector<double> h, curve, data, model, band, res;
  for (int c = 0; c < 2; ++c)
    for (int k = 0; k < 10; ++k) {
      h.push_back(0.1 + 0.035 * k);
      curve.push_back(c);
      model.push_back(c == 0 ? 1.0 + 0.5 * h.back() : 1.1);
      data.push_back(model.back() + 0.01 * ((k % 3) - 1));
      band.push_back(0.02);
      res.push_back((model.back() - data.back()) / band.back());
    }
  fit.residuals.set("fill_height", "m", h);
  fit.residuals.set("curve", "1", curve);
  fit.residuals.set("data", "mixed", data);
  fit.residuals.set("model", "mixed", model);
  fit.residuals.set("band", "mixed", band);
  fit.residuals.set("residual", "1", res);
  silo::results::Table design;
  design.set("point", "1", {0, 1, 2, 3, 4, 5, 6, 7});
  design.set("log10_youngs_modulus", "1", {4.7, 4.9, 5.0, 5.2, 5.3, 5.5, 5.6, 4.8});
  design.set("restitution", "1", {0.5, 0.8, 0.3, 0.6, 0.25, 0.7, 0.4, 0.35});
  design.set("used", "1", {1, 1, 1, 1, 0, 1, 1, 1});
  design.set("chi2", "1", {9, 12, 7, 2, std::nan(""), 6, 5, 8});
  fit.tables.emplace_back("design", design);
  silo::results::Table surface;
  std::vector<double> a, b, chi2;
  const double lo0 = std::log10(4e4), hi0 = std::log10(5e5);
  for (int j = 0; j < 41; ++j)
    for (int i = 0; i < 41; ++i) {
      a.push_back(lo0 + (hi0 - lo0) * i / 40.0);
      b.push_back(0.2 + 0.65 * j / 40.0);
      chi2.push_back(1.5 + std::pow((a.back() - 5.2) / 0.1, 2) + std::pow((b.back() - 0.55) / 0.05, 2));
    }
  surface.set("log10_youngs_modulus", "1", a);
  surface.set("restitution", "1", b);
  surface.set("chi2", "1", chi2);
  surface.attributes.set("nx", 41, "1");
  surface.attributes.set("ny", 41, "1");
  fit.tables.emplace_back("surface", surface);
  run.fits.push_back(fit);
  return run;
}

inline Run beverloo(int points = 12) {
  Run run;
  const auto gr = peas();
  fill_metadata(run, gr, silo::not_given, 0.8, 1);
  const double c = 0.58, k = 1.5, rho_b = gr.rho_p * gr.phi;
  std::mt19937 rng(5);
  std::normal_distribution<double> n01(0, 1);
  std::vector<double> dd, data, model, res;
  for (int i = 0; i < points; ++i) {
    const double orifice = gr.d * (2.5 + 6.0 * i / (points - 1));
    const double m = c * rho_b * std::sqrt(g) * std::pow(orifice - k * gr.d, 2.5);
    dd.push_back(orifice);
    model.push_back(m);
    data.push_back(m * (1 + 0.04 * n01(rng)));
    res.push_back(data.back() - m);
  }
  silo::results::FitRecord fit;
  fit.name = "beverloo";
  fit.model = "Q = C rho_b sqrt(g) (D - k d)^(5/2)";
  fit.termination = silo::results::Termination::converged;
  fit.iterations = 9;
  fit.num_residuals = points;
  fit.final_cost = 2.1e-4;
  fit.parameters.push_back({"beverloo_c", "1", c, 0.021, 0, silo::not_given, false});
  fit.parameters.push_back({"beverloo_k", "1", k, 0.09, 0, silo::not_given, false});
  fit.residuals.set("orifice_diameter", "m", dd);
  fit.residuals.set("data", "kg/s", data);
  fit.residuals.set("model", "kg/s", model);
  fit.residuals.set("residual", "kg/s", res);
  run.fits.push_back(fit);
  return run;
}

}  // namespace plot_samples
