#include "silo/analysis/cg/orifice.hpp"

#include <ceres/ceres.h>
#include <gsl/gsl_fit.h>
#include <gsl/gsl_multifit.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "silo/analysis/discharge.hpp"
#include "silo/analysis/fits.hpp"
#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/core/numerics.hpp"

namespace silo::analysis::cg {

namespace {

constexpr double pi = std::numbers::pi;

// Volume weight of radial node R (spacing h) inside a cylinder of radius rmax: the annulus it stands for.
double annulus(double R, double h, double rmax) {
  const double lo = std::max(R - h / 2, 0.0), hi = std::min(R + h / 2, rmax);
  return hi > lo ? pi * (hi * hi - lo * lo) : 0.0;
}

const results::Field& need(const results::FieldSet& fs, const std::string& name) {
  const results::Field* f = fs.find(name);
  if (!f) throw InputError("field set '" + fs.name + "' has no field '" + name + "'");
  return *f;
}

struct LinearModel {
  double a, q;
  template <typename T>
  bool operator()(const T* kappa, T* residual) const {
    residual[0] = T(q) - kappa[0] * T(a);
    return true;
  }
};

}  // namespace

std::optional<std::string> OrificeOptions::validate() const {
  if (!(orifice_diameter > 0)) return "the orifice diameter D must be given and positive";
  if (!(silo_diameter > 0)) return "the silo diameter D_silo must be given and positive";
  if (is_given(grain_diameter) && !(grain_diameter > 0)) return "the grain diameter must be positive";
  if (is_given(particle_density) && !(particle_density > 0)) return "the particle density must be positive";
  if (!(gravity > 0)) return "gravity must be positive";
  if (is_given(cylinder_height) && !(cylinder_height > 0)) return "the cylinder height must be positive";
  if (is_given(profile_radius) && !(profile_radius > 0)) return "the profile radius must be positive";
  if (polynomial_order < 1 || polynomial_order > 12) return "the polynomial order must be in 1..12";
  if (is_given(fit_min_fill_height) && !(fit_min_fill_height >= 0)) return "the fit's minimum fill height must be >= 0";
  return std::nullopt;
}

double DrainingColumn::height(double time, double fill_height) {
  if (is_given(flow_end_) && time > flow_end_) {
    ++after_flow_;
    return not_given;
  }
  if (!is_given(fill_height)) return not_given;
  if (fill_height > lowest_) {
    ++held_;
    return lowest_;
  }
  lowest_ = fill_height;
  return fill_height;
}

double flow_end_time(const results::Table& d) {
  if (!d.has(names::time) || !d.has(names::flow_rate)) return not_given;
  const auto outside = outside_discharge(d);
  const auto& t = d.at(names::time).values;
  double end = not_given;
  for (std::size_t i = 0; i < d.rows(); ++i)
    if (!outside[i] && std::isfinite(t[i]) && !(t[i] <= end)) end = t[i];
  return end;
}

double flow_rate_at_height(const results::Table& d, double h) {
  if (!std::isfinite(h) || !d.has(names::fill_height) || !d.has(names::flow_rate)) return not_given;
  const auto outside = outside_discharge(d);
  const auto& fh = d.at(names::fill_height).values;
  const auto& q = d.at(names::flow_rate).values;
  std::vector<double> hs, qs;  // in time order, strictly falling h
  for (std::size_t i = 0; i < d.rows(); ++i) {
    if (outside[i] || !std::isfinite(fh[i]) || !std::isfinite(q[i])) continue;
    if (!hs.empty() && fh[i] >= hs.back()) continue;
    hs.push_back(fh[i]);
    qs.push_back(q[i]);
  }
  if (hs.size() < 2 || h > hs.front() || h < hs.back()) return not_given;
  // hs falls: find the first row at or below h.
  std::size_t k = 1;
  while (k + 1 < hs.size() && hs[k] > h) ++k;
  return qs[k - 1] + (qs[k] - qs[k - 1]) * (h - hs[k - 1]) / (hs[k] - hs[k - 1]);
}

std::optional<FrameFlowRates> frame_flow_rates(const results::FieldSet& fields,
                                               const std::vector<const results::Table*>& discharges, FrameFlowRate by) {
  for (const auto* d : discharges)
    if (!d || !d->has(names::time) || !d->has(names::flow_rate)) return std::nullopt;
  FrameFlowRates out;
  std::vector<double> at_frame;
  for (std::size_t f = 0; f < fields.frames(); ++f) {
    const double t = fields.frame_time[f];
    const double h = f < fields.frame_fill_height.size() ? fields.frame_fill_height[f] : not_given;
    at_frame.clear();
    for (const auto* d : discharges) {
      const double q = by == FrameFlowRate::by_fill_height
                           ? flow_rate_at_height(*d, h)
                           : numerics::interpolate(d->at(names::time).values, d->at(names::flow_rate).values, t,
                                                   numerics::Outside::nan);
      if (by == FrameFlowRate::by_fill_height && !std::isfinite(q)) continue;  // this run never was at h
      at_frame.push_back(q);
    }
    const numerics::MeanSpread m = numerics::mean_spread(at_frame);
    out.mean.push_back(m.n > 0 ? m.mean : not_given);
    out.sem.push_back(m.n > 1 ? m.sem : not_given);
  }
  return out;
}

results::FitRecord fit_hydraulic_coefficient(const std::vector<double>& fill_height,
                                             const std::vector<double>& flow_rate,
                                             const std::vector<double>& phi_orifice,
                                             const std::vector<double>& dp_over_L, double D, double rho_p, double g) {
  results::FitRecord fit;
  fit.name = "flow_rate_model";
  fit.model = "Q = rho_p phi(0,h) pi D^2/4 K(D) (dp/L(h) + rho_p phi(0,h) g)";
  fit.attributes.set("orifice_diameter", D, units::metre);
  fit.attributes.set("particle_density", rho_p, units::kg_per_m3);
  std::vector<double> h, q, a;
  for (std::size_t k = 0; k < flow_rate.size(); ++k) {
    const double ak = numerics::mass_per_height(rho_p, phi_orifice[k], D) * (dp_over_L[k] + rho_p * phi_orifice[k] * g);
    if (!std::isfinite(ak) || !std::isfinite(flow_rate[k])) continue;
    h.push_back(k < fill_height.size() ? fill_height[k] : not_given);
    q.push_back(flow_rate[k]);
    a.push_back(ak);
  }
  results::FitParameter K{"K", "m^3 s/kg"};
  fit.num_residuals = static_cast<int>(q.size());
  double sa = 0, sq = 0;
  for (std::size_t k = 0; k < q.size(); ++k) {
    sa += std::abs(a[k]);
    sq += std::abs(q[k]);
  }
  if (q.size() < 2 || !(sa > 0)) {
    fit.termination = results::Termination::failure;
    fit.message = "fewer than two frames with a flow rate, phi(0,h) and dp/L";
    fit.parameters.push_back(K);
    return fit;
  }
  // K = kappa * scale, so that Ceres works on a number of order one.
  const double scale = sq > 0 ? sq / sa : 1.0;
  double kappa = 1.0;
  ceres::Problem problem;
  for (std::size_t k = 0; k < q.size(); ++k)
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LinearModel, 1, 1>(new LinearModel{a[k] * scale, q[k]}),
                             nullptr, &kappa);
  ceres::Solver::Options opts;
  opts.linear_solver_type = ceres::DENSE_QR;
  opts.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(opts, &problem, &summary);
  fit.termination = termination_from_ceres(summary.termination_type);
  fit.message = summary.message;
  fit.iterations = static_cast<int>(summary.iterations.size());
  fit.initial_cost = summary.initial_cost;
  fit.final_cost = summary.final_cost;
  K.value = kappa * scale;
  // Ceres' covariance is (J^T J)^{-1}, unscaled: multiply by the residual variance 2 cost/(N - p).
  ceres::Covariance::Options copts;
  ceres::Covariance cov(copts);
  std::vector<std::pair<const double*, const double*>> blocks{{&kappa, &kappa}};
  double var = not_given;
  if (cov.Compute(blocks, &problem) && cov.GetCovarianceBlock(&kappa, &kappa, &var)) {
    const double dof = static_cast<double>(q.size()) - 1.0;
    K.std_error = std::sqrt(var * 2 * summary.final_cost / dof) * scale;
  }
  fit.parameters.push_back(K);
  fit.correlation = {1.0};
  std::vector<double> model(q.size()), resid(q.size());
  for (std::size_t k = 0; k < q.size(); ++k) {
    model[k] = K.value * a[k];
    resid[k] = q[k] - model[k];
  }
  fit.residuals.set("fill_height", units::metre, h);
  fit.residuals.set("data", units::kg_per_s, q);
  fit.residuals.set("model", units::kg_per_s, model);
  fit.residuals.set("residual", units::kg_per_s, resid);
  fit.residuals.attributes.set("abscissa", "fill_height");
  return fit;
}

namespace {

// The (z, r) grid of an rz field set and the orifice analysis' lengths on it.
struct OrificeGrid {
  const std::vector<double>& Z;
  const std::vector<double>& R;
  double hz = 0, hr = 0;
  std::size_t nz = 0, nr = 0, z0_node = 0;
  double orifice_z = 0, D = 0, cylinder_height = 0, profile_radius = 0;
  std::size_t at(std::size_t frame, std::size_t iz, std::size_t ir) const { return (frame * nz + iz) * nr + ir; }
};

// sigma_zz, volume average over the cylinder r < D/2, z0 <= z <= z0 + cylinder_height.
double cylinder_stress(const OrificeGrid& g, const std::vector<double>& szz, std::size_t f) {
  double sw = 0, ss = 0;
  for (std::size_t iz = 0; iz < g.nz; ++iz) {
    if (g.Z[iz] < g.orifice_z - 1e-12 || g.Z[iz] > g.orifice_z + g.cylinder_height + 1e-12) continue;
    for (std::size_t ir = 0; ir < g.nr; ++ir) {
      const double w = annulus(g.R[ir], g.hr, g.D / 2);
      const double v = szz[g.at(f, iz, ir)];
      if (w > 0 && std::isfinite(v)) {
        sw += w;
        ss += w * v;
      }
    }
  }
  return sw > 0 ? ss / sw : not_given;
}

// Axial profiles of phi and p, averaged over r < profile_radius.
struct AxialProfile {
  std::vector<double> phi, p;
};
AxialProfile axial_profile(const OrificeGrid& g, const std::vector<double>& phi, const std::vector<double>& p,
                           std::size_t f) {
  AxialProfile a{std::vector<double>(g.nz, not_given), std::vector<double>(g.nz, not_given)};
  for (std::size_t iz = 0; iz < g.nz; ++iz) {
    double w_sum = 0, f_sum = 0, p_sum = 0;
    for (std::size_t ir = 0; ir < g.nr; ++ir) {
      const double w = annulus(g.R[ir], g.hr, g.profile_radius);
      if (w <= 0) continue;
      w_sum += w;
      f_sum += w * phi[g.at(f, iz, ir)];
      p_sum += w * p[g.at(f, iz, ir)];
    }
    if (w_sum > 0) {
      a.phi[iz] = f_sum / w_sum;
      a.p[iz] = p_sum / w_sum;
    }
  }
  return a;
}

// Top of the column: the frame's fill height, else where the axial phi falls below half its maximum.
double column_top(const OrificeGrid& g, const results::FieldSet& fs, std::size_t f, const std::vector<double>& aphi) {
  double top = fs.frame_fill_height.size() > f ? fs.frame_fill_height[f] : not_given;
  if (is_given(top)) return top;
  double pmax = 0;
  for (double v : aphi)
    if (std::isfinite(v)) pmax = std::max(pmax, v);
  for (std::size_t iz = g.z0_node; iz < g.nz; ++iz)
    if (std::isfinite(aphi[iz]) && aphi[iz] > 0.5 * pmax) top = g.Z[iz];
  return top;
}

// The polynomial p(x) of the axial pressure in x = (z - z0) / (top - z0), its maximum p_m at the
// height L above the orifice, and its value p_0 at the orifice.
struct PressureFit {
  std::vector<double> coefficients;  // empty: no fit this frame
  double span = 0, p_max = not_given, L = not_given, p_orifice = not_given;
  double at(double z, double orifice_z) const {
    const double x = span > 0 ? (z - orifice_z) / span : not_given;
    return !coefficients.empty() && x >= 0 && x <= 1 + 1e-9 ? numerics::polynomial_value(coefficients, x) : not_given;
  }
};
PressureFit fit_pressure(const OrificeGrid& g, const std::vector<double>& ap, double top, int order) {
  PressureFit pf;
  pf.span = top - g.orifice_z;
  std::vector<double> xs, ys;
  for (std::size_t iz = g.z0_node; iz < g.nz && pf.span > 0; ++iz)
    if (g.Z[iz] <= top + 1e-12 && std::isfinite(ap[iz])) {
      xs.push_back((g.Z[iz] - g.orifice_z) / pf.span);
      ys.push_back(ap[iz]);
    }
  // The profile needs one point more than the polynomial has coefficients; else no fit this frame.
  if (xs.size() > static_cast<std::size_t>(order) + 1) try {
      pf.coefficients = numerics::fit_polynomial(xs, ys, order).coefficients;
    } catch (const NumericalError&) {
    }
  if (pf.coefficients.empty()) return pf;
  double best = -1e300, xbest = 0;
  for (int k = 0; k <= 4000; ++k) {
    const double x = k / 4000.0, v = numerics::polynomial_value(pf.coefficients, x);
    if (v > best) {
      best = v;
      xbest = x;
    }
  }
  pf.p_max = best;
  pf.L = xbest * pf.span;
  pf.p_orifice = numerics::polynomial_value(pf.coefficients, 0.0);
  return pf;
}

// phi of the first frame's column over the silo's cross-section, for p_h when none is given.
double column_packing_fraction(const OrificeGrid& g, const std::vector<double>& phi, double top, double silo_diameter) {
  double w_sum = 0, f_sum = 0;
  for (std::size_t iz = g.z0_node; iz < g.nz; ++iz) {
    if (g.Z[iz] > top) break;
    for (std::size_t ir = 0; ir < g.nr; ++ir) {
      const double w = annulus(g.R[ir], g.hr, silo_diameter / 2);
      w_sum += w;
      f_sum += w * phi[g.at(0, iz, ir)];
    }
  }
  return w_sum > 0 ? f_sum / w_sum : not_given;
}

// The slope <dQ/d sigma~_zz> of a straight line through (sigma~_zz, Q); NaN below two points.
double flow_rate_per_normalized_stress(const std::vector<double>& stress, const std::vector<double>& flow_rate) {
  std::vector<double> xs, ys;
  for (std::size_t f = 0; f < stress.size(); ++f)
    if (std::isfinite(stress[f]) && std::isfinite(flow_rate[f])) {
      xs.push_back(stress[f]);
      ys.push_back(flow_rate[f]);
    }
  if (xs.size() < 2) return not_given;
  double c0 = 0, c1 = 0, c00 = 0, c01 = 0, c11 = 0, sumsq = 0;
  gsl_fit_linear(xs.data(), 1, ys.data(), 1, xs.size(), &c0, &c1, &c00, &c01, &c11, &sumsq);
  return c1;
}

// K(D) fitted to Q of each frame, the model's Q per frame, and <dQ/d sigma~_zz>, into the table.
results::FitRecord add_flow_rate_model(results::Table& t, const OrificeOptions& o, const std::vector<double>& flow_rate,
                                       const std::vector<double>& col_h, const std::vector<double>& col_phi0,
                                       const std::vector<double>& col_grad, const std::vector<double>& col_sn,
                                       double rho_p) {
  const std::size_t nf = flow_rate.size();
  const double D = o.orifice_diameter;
  std::vector<double> fit_q = flow_rate;
  if (is_given(o.fit_min_fill_height))
    for (std::size_t f = 0; f < nf; ++f)
      if (!(col_h[f] >= o.fit_min_fill_height)) fit_q[f] = not_given;
  results::FitRecord fit = fit_hydraulic_coefficient(col_h, fit_q, col_phi0, col_grad, D, rho_p, o.gravity);
  if (is_given(o.fit_min_fill_height)) fit.attributes.set("min_fill_height", o.fit_min_fill_height, units::metre);
  const double K = fit.parameters.empty() ? not_given : fit.parameters[0].value;
  std::vector<double> model(nf);
  for (std::size_t f = 0; f < nf; ++f)
    model[f] = numerics::mass_per_height(rho_p, col_phi0[f], D) * K * (col_grad[f] + rho_p * col_phi0[f] * o.gravity);
  t.set("flow_rate", units::kg_per_s, flow_rate);
  t.set("flow_rate_model", units::kg_per_s, model);
  if (const double slope = flow_rate_per_normalized_stress(col_sn, flow_rate); is_given(slope))
    t.attributes.set("flow_rate_per_normalized_stress", slope, units::kg_per_s);
  return fit;
}

}  // namespace

OrificeAnalysis analyse_orifice(const results::FieldSet& fs, const OrificeOptions& o,
                                const std::vector<double>& flow_rate) {
  if (auto e = o.validate()) throw ConfigError(*e);
  if (fs.geometry != "rz" || fs.axes.size() != 2 || fs.axes[0].name != "z" || fs.axes[1].name != "r")
    throw InputError("field set '" + fs.name + "' is not an (z, r) azimuthal average");
  const auto& Z = fs.axes[0].values;
  const auto& R = fs.axes[1].values;
  if (Z.size() < 2 || R.size() < 2) throw InputError("field set '" + fs.name + "' has a degenerate grid");
  const auto& phi = need(fs, "packing_fraction").data;
  const auto& p = need(fs, "pressure").data;
  const auto& szz = need(fs, "stress_zz").data;
  const double d =
      is_given(o.grain_diameter) ? o.grain_diameter : fs.attributes.get("mean_diameter").value_or(not_given);
  const double rho_p =
      is_given(o.particle_density) ? o.particle_density : fs.attributes.get("particle_density").value_or(not_given);
  if (!(d > 0)) throw ConfigError("the grain diameter is unknown: give it");
  if (!(rho_p > 0)) throw ConfigError("the particle density is unknown: give it");
  OrificeGrid g{Z, R};
  g.hz = Z[1] - Z[0];
  g.hr = R[1] - R[0];
  g.nz = Z.size();
  g.nr = R.size();
  g.z0_node =
      static_cast<std::size_t>(std::clamp(std::lround((o.orifice_z - Z[0]) / g.hz), 0L, static_cast<long>(g.nz) - 1));
  g.orifice_z = o.orifice_z;
  g.D = o.orifice_diameter;
  g.cylinder_height = is_given(o.cylinder_height) ? o.cylinder_height : g.D;
  g.profile_radius = is_given(o.profile_radius) ? o.profile_radius : d / 2;
  const std::size_t nf = fs.frames();

  OrificeAnalysis out;
  std::vector<double> col_t, col_h, col_s, col_sn, col_phi0, col_p0, col_p0d, col_pm, col_L, col_grad;
  std::vector<double> pf_frame, pf_z, pf_phi, pf_p, pf_fit;
  for (std::size_t f = 0; f < nf; ++f) {
    const AxialProfile a = axial_profile(g, phi, p, f);
    const double top = column_top(g, fs, f, a.phi);
    const PressureFit fit = fit_pressure(g, a.p, top, o.polynomial_order);
    col_t.push_back(fs.frame_time.size() > f ? fs.frame_time[f] : not_given);
    col_h.push_back(top);
    col_s.push_back(cylinder_stress(g, szz, f));
    col_phi0.push_back(a.phi[g.z0_node]);
    col_p0.push_back(fit.p_orifice);
    col_p0d.push_back(a.p[g.z0_node]);
    col_pm.push_back(fit.p_max);
    col_L.push_back(fit.L);
    col_grad.push_back(fit.L > 0 ? (fit.p_max - fit.p_orifice) / fit.L : not_given);
    for (std::size_t iz = 0; iz < g.nz; ++iz) {
      pf_frame.push_back(static_cast<double>(f));
      pf_z.push_back(Z[iz]);
      pf_phi.push_back(a.phi[iz]);
      pf_p.push_back(a.p[iz]);
      pf_fit.push_back(fit.at(Z[iz], o.orifice_z));
    }
  }
  // p_h = 4 W(D_silo) / (pi D_silo^2) = rho_p phi g D_silo.
  double phi_ref = o.reference_packing_fraction;
  if (!is_given(phi_ref) && nf > 0) phi_ref = column_packing_fraction(g, phi, col_h[0], o.silo_diameter);
  const double p_h = rho_p * phi_ref * o.gravity * o.silo_diameter;
  out.hydrostatic_pressure = p_h;
  for (double s : col_s) col_sn.push_back(s / p_h);

  auto& t = out.orifice;
  t.set("time", units::second, col_t);
  t.set("fill_height", units::metre, col_h);
  t.set("sigma_zz_orifice", units::pascal, col_s);
  t.set("stress_zz_normalized", units::dimensionless, col_sn);  // sigma~_zz (docs/notation.md)
  t.set("packing_fraction_orifice", units::dimensionless, col_phi0);
  t.set("pressure_orifice", units::pascal, col_p0);
  t.set("pressure_orifice_data", units::pascal, col_p0d);
  t.set("pressure_max", units::pascal, col_pm);
  t.set("pressure_max_height", units::metre, col_L);
  t.set("pressure_gradient", units::pa_per_m, col_grad);
  t.attributes.set("hydrostatic_pressure", p_h, units::pascal);
  t.attributes.set("reference_packing_fraction", phi_ref, units::dimensionless);
  t.attributes.set("orifice_diameter", g.D, units::metre);
  t.attributes.set("silo_diameter", o.silo_diameter, units::metre);
  t.attributes.set("cylinder_radius", g.D / 2, units::metre);
  t.attributes.set("cylinder_height", g.cylinder_height, units::metre);
  t.attributes.set("profile_radius", g.profile_radius, units::metre);
  t.attributes.set("polynomial_order", o.polynomial_order, units::dimensionless);
  t.attributes.set("abscissa", "fill_height");

  if (!flow_rate.empty()) {
    if (flow_rate.size() != nf) throw ConfigError("flow rates must be given per frame");
    out.flow_rate_model = add_flow_rate_model(t, o, flow_rate, col_h, col_phi0, col_grad, col_sn, rho_p);
  }

  auto& ap_t = out.axial_profile;
  ap_t.set("frame", units::dimensionless, pf_frame);
  ap_t.set("z", units::metre, pf_z);
  ap_t.set("packing_fraction", units::dimensionless, pf_phi);
  ap_t.set("pressure", units::pascal, pf_p);
  ap_t.set("pressure_fit", units::pascal, pf_fit);
  ap_t.attributes.set("profile_radius", g.profile_radius, units::metre);
  return out;
}

}  // namespace silo::analysis::cg
