// The DEM-calibration objective, the response surface and its Ceres fit (docs/dem-calibration.md).
#include "silo/dem_fit/dem_fit.hpp"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>
#include <sstream>

#include "detail/dem_fit.hpp"
#include "silo/analysis/discharge.hpp"
#include "silo/analysis/fits.hpp"
#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/core/numerics.hpp"

namespace silo::dem_fit {
namespace {

std::string num(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

struct Known {
  const char* name;
  double lower, upper;
};
constexpr Known known_parameters[] = {
    {"youngs_modulus", 1e4, 1e9}, {"restitution", 0.05, 0.95}, {"friction", 0.005, 1.0}};

// (h, y) samples of one curve, finite, sorted by h.
struct Curve {
  std::vector<double> h, y, band;
};

Curve curve_of(const results::Table& t, const std::string& column, bool with_band, const std::string& what) {
  if (!t.has(names::fill_height)) throw InputError(what + ": no fill_height column in /discharge");
  if (!t.has(column)) throw InputError(what + ": no " + column + " column in /discharge");
  const auto& h = t.at(names::fill_height).values;
  const auto& y = t.at(column).values;
  const results::Column* b = nullptr;
  if (with_band) {
    b = t.find(column + "_sem");
    if (!b) b = t.find(column + "_std");
  }
  // Only the discharge itself: after the flow has stopped a DEM run keeps sampling the top of the
  // grains left (h jitters at Q = 0), and those rows would pull the lowest bins toward zero.
  const auto outside = analysis::outside_discharge(t);
  std::vector<std::size_t> idx;
  for (std::size_t i = 0; i < h.size(); ++i)
    if (!outside[i] && std::isfinite(h[i]) && std::isfinite(y[i])) idx.push_back(i);
  std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t c) { return h[a] < h[c]; });
  Curve c;
  for (auto i : idx) {
    c.h.push_back(h[i]);
    c.y.push_back(y[i]);
    const double bi = b ? b->values[i] : 0.0;
    c.band.push_back(std::isfinite(bi) ? std::fabs(bi) : 0.0);
  }
  if (c.h.size() < 2) throw InputError(what + ": fewer than two samples of " + column + " with a fill height");
  return c;
}

// Each bin [edges[i], edges[i+1]) by a straight line through its samples, taken at the bin centre:
// it averages the noise like a bin mean but is not biased by where in the bin the samples lie (the
// experiment and the DEM sample h differently). One sample: its value; none: the interpolation at
// the centre (outside the range: the nearest sample).
std::vector<double> bin_means(const std::vector<double>& x, const std::vector<double>& y,
                              const std::vector<double>& edges) {
  const std::size_t n = edges.size() - 1;
  std::vector<double> sx(n, 0.0), sy(n, 0.0), sxx(n, 0.0), sxy(n, 0.0), out(n);
  std::vector<std::size_t> count(n, 0);
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i] < edges.front() || x[i] >= edges.back()) continue;
    auto k = static_cast<std::size_t>(std::upper_bound(edges.begin(), edges.end(), x[i]) - edges.begin()) - 1;
    k = std::min(k, n - 1);
    const double c = 0.5 * (edges[k] + edges[k + 1]), dx = x[i] - c;
    sx[k] += dx, sy[k] += y[i], sxx[k] += dx * dx, sxy[k] += dx * y[i];
    ++count[k];
  }
  for (std::size_t k = 0; k < n; ++k) {
    const double m = static_cast<double>(count[k]);
    if (count[k] == 0) {
      out[k] = numerics::interpolate(x, y, 0.5 * (edges[k] + edges[k + 1]));
      continue;
    }
    const double xbar = sx[k] / m, ybar = sy[k] / m, var = sxx[k] / m - xbar * xbar;
    const double w = edges[k + 1] - edges[k];
    // a line needs samples spread over the bin; else the mean
    out[k] = count[k] >= 3 && var > 1e-4 * w * w ? ybar - (sxy[k] / m - xbar * ybar) / var * xbar : ybar;
  }
  return out;
}

std::vector<std::string> curve_columns(const DemObjectiveOptions& o) {
  std::vector<std::string> c;
  if (o.use_flow_rate) c.emplace_back(names::flow_rate);
  if (o.use_basal_force) c.emplace_back(names::basal_force_normalized);
  return c;
}

std::vector<double> edges_of(const std::vector<double>& grid) {
  // grid points are bin centres of equal bins
  const double w = grid.size() > 1 ? grid[1] - grid[0] : 0.0;
  std::vector<double> e;
  e.reserve(grid.size() + 1);
  for (double g : grid) e.push_back(g - w / 2);
  e.push_back(grid.back() + w / 2);
  return e;
}

}  // namespace

std::vector<DemParameter> parse_dem_parameters(const std::string& list) {
  std::vector<DemParameter> out;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    DemParameter p;
    std::string bounds;
    if (const auto eq = item.find('='); eq != std::string::npos) {
      p.name = item.substr(0, eq);
      bounds = item.substr(eq + 1);
    } else {
      p.name = item;
    }
    const Known* k = nullptr;
    for (const auto& kp : known_parameters)
      if (p.name == kp.name) k = &kp;
    if (!k) throw InputError("unknown DEM parameter '" + p.name + "' (known: youngs_modulus, restitution, friction)");
    for (const auto& q : out)
      if (q.name == p.name) throw InputError("DEM parameter '" + p.name + "' given twice");
    p.lower = k->lower;
    p.upper = k->upper;
    if (!bounds.empty()) {
      const auto colon = bounds.find(':');
      try {
        if (colon == std::string::npos) throw std::invalid_argument("no colon");
        std::size_t used = 0;
        p.lower = std::stod(bounds.substr(0, colon), &used);
        p.upper = std::stod(bounds.substr(colon + 1));
      } catch (const std::exception&) {
        throw InputError("bounds of " + p.name + " must read lo:hi, got '" + bounds + "'");
      }
    }
    const bool ok =
        p.lower < p.upper && detail::admissible_value(p.name, p.lower) && detail::admissible_value(p.name, p.upper);
    if (!ok) throw InputError("bounds of " + p.name + " are not valid: " + num(p.lower) + ":" + num(p.upper));
    out.push_back(p);
  }
  if (out.empty()) throw InputError("no DEM parameter to fit (youngs_modulus, restitution, friction)");
  return out;
}

ParameterPrior parse_parameter_prior(const std::string& text) {
  ParameterPrior p;
  const auto eq = text.find('=');
  p.name = text.substr(0, eq);
  bool known = false;
  for (const auto& kp : known_parameters) known = known || p.name == kp.name;
  if (!known) throw InputError("unknown DEM parameter '" + p.name + "' in the prior '" + text + "'");
  const auto rest = eq == std::string::npos ? std::string() : text.substr(eq + 1);
  const auto colon = rest.find(':');
  try {
    if (colon == std::string::npos) throw std::invalid_argument("no colon");
    std::size_t used = 0;
    p.value = std::stod(rest.substr(0, colon), &used);
    if (used != colon) throw std::invalid_argument("trailing text");
    const auto tail = rest.substr(colon + 1);
    p.sigma = std::stod(tail, &used);
    if (used != tail.size()) throw std::invalid_argument("trailing text");
  } catch (const std::exception&) {
    throw InputError("a prior must read name=value:sigma, got '" + text + "'");
  }
  if (!detail::admissible_value(p.name, p.value))
    throw InputError("the prior's " + p.name + " = " + num(p.value) + " is not a value it can take");
  if (!(p.sigma > 0) || !std::isfinite(p.sigma))
    throw InputError("the prior's error on " + p.name + " must be positive, got " + num(p.sigma));
  return p;
}

simulation::SiloConfig with_parameters(const simulation::SiloConfig& base, const std::vector<DemParameter>& parameters,
                                       const std::vector<double>& values) {
  if (values.size() != parameters.size()) throw InputError("DEM fit: parameter count and value count differ");
  auto c = base;
  for (std::size_t i = 0; i < parameters.size(); ++i) {
    const auto& p = parameters[i];
    const double v = values[i];
    // a tiny tolerance: the optimiser's bounds are the same numbers after log10 and back
    const double tol = 1e-9 * std::max(std::fabs(p.lower), std::fabs(p.upper));
    if (!(v >= p.lower - tol && v <= p.upper + tol))
      throw InputError(p.name + " = " + num(v) + " is outside its bounds [" + num(p.lower) + ", " + num(p.upper) + "]");
    if (p.name == "youngs_modulus")
      c.youngs_modulus = v;
    else if (p.name == "restitution")
      c.restitution = v;
    else if (p.name == "friction")
      c.friction = v;
    else
      throw InputError("unknown DEM parameter '" + p.name + "'");
  }
  return c;
}

double to_coordinate(const DemParameter& p, double value) {
  return p.name == "youngs_modulus" ? std::log10(value) : value;
}
std::string coordinate_name(const DemParameter& p) {
  return p.name == "youngs_modulus" ? "log10_youngs_modulus" : p.name;
}
double from_coordinate(const DemParameter& p, double coordinate) {
  return p.name == "youngs_modulus" ? std::pow(10.0, coordinate) : coordinate;
}

std::optional<std::string> DemObjectiveOptions::validate() const {
  if (grid_points < 2) return "the h grid needs at least 2 points";
  if (!use_flow_rate && !use_basal_force) return "neither the flow rate nor the basal force is compared";
  if (!(relative_floor > 0)) return "relative_floor must be positive";
  if (is_given(h_min) && is_given(h_max) && !(h_min < h_max)) return "h_min must be below h_max";
  return std::nullopt;
}

DemObjective::DemObjective(const results::Run& experiment, const std::vector<const results::Run*>& simulations,
                           const DemObjectiveOptions& options) {
  if (auto e = options.validate()) throw InputError("DEM objective: " + *e);
  if (!experiment.discharge) throw InputError("experiment: no /discharge table");
  curves_ = curve_columns(options);
  if (const auto w = experiment.metadata.extra.get("column_weight"); w && *w > 0) experiment_weight_ = *w;
  double lo = -std::numeric_limits<double>::infinity(), hi = std::numeric_limits<double>::infinity();
  std::vector<Curve> measured;
  double elo = lo, ehi = hi;
  for (const auto& col : curves_) {
    measured.push_back(curve_of(*experiment.discharge, col, true, "experiment"));
    ehi = std::min(ehi, measured.back().h.back());
    elo = std::max(elo, measured.back().h.front());
  }
  lo = elo, hi = ehi;
  double slo = -std::numeric_limits<double>::infinity(), shi = std::numeric_limits<double>::infinity();
  for (std::size_t s = 0; s < simulations.size(); ++s) {
    if (!simulations[s]->discharge) throw InputError("simulation " + std::to_string(s) + ": no /discharge table");
    for (const auto& col : curves_) {
      const auto c = curve_of(*simulations[s]->discharge, col, false, "simulation");
      slo = std::max(slo, c.h.front());
      shi = std::min(shi, c.h.back());
    }
  }
  lo = std::max(lo, slo);
  hi = std::min(hi, shi);
  if (is_given(options.h_min)) lo = std::max(lo, options.h_min);
  if (is_given(options.h_max)) hi = std::min(hi, options.h_max);
  if (!(lo < hi)) {
    std::string msg = "experiment and simulation do not overlap in h: experiment " + num(elo) + ".." + num(ehi) + " m";
    if (!simulations.empty()) msg += ", simulation " + num(slo) + ".." + num(shi) + " m";
    if (is_given(options.h_min) || is_given(options.h_max))
      msg += ", requested " + num(options.h_min) + ".." + num(options.h_max) + " m";
    throw InputError(msg);
  }
  const double w = (hi - lo) / static_cast<double>(options.grid_points);
  for (std::size_t i = 0; i < options.grid_points; ++i) grid_.push_back(lo + (static_cast<double>(i) + 0.5) * w);
  const auto edges = edges_of(grid_);
  for (const auto& m : measured) {
    const auto y = bin_means(m.h, m.y, edges);
    const auto b = bin_means(m.h, m.band, edges);
    double ss = 0;
    for (double v : y) ss += v * v;
    const double floor = options.relative_floor * std::sqrt(ss / static_cast<double>(y.size()));
    for (std::size_t k = 0; k < y.size(); ++k) {
      measured_.push_back(y[k]);
      band_.push_back(std::max(b[k], floor > 0 ? floor : options.relative_floor));
    }
  }
}

std::vector<std::string> DemObjective::curve_names() const { return curves_; }

std::vector<double> DemObjective::simulated(const results::Run& simulation) const {
  if (!simulation.discharge) throw InputError("simulation: no /discharge table");
  const auto edges = edges_of(grid_);
  std::vector<double> out;
  for (const auto& col : curves_) {
    const bool own_weight = col == names::basal_force_normalized && is_given(experiment_weight_) &&
                            simulation.discharge->has(names::basal_force);
    auto c = curve_of(*simulation.discharge, own_weight ? std::string(names::basal_force) : col, false, "simulation");
    if (own_weight)
      for (auto& v : c.y) v /= experiment_weight_;
    const auto y = bin_means(c.h, c.y, edges);
    out.insert(out.end(), y.begin(), y.end());
  }
  return out;
}

std::vector<double> DemObjective::residuals(const results::Run& simulation) const {
  auto s = simulated(simulation);
  for (std::size_t k = 0; k < s.size(); ++k) s[k] = (s[k] - measured_[k]) / band_[k];
  return s;
}

// ---- response surface ----

std::optional<std::string> SurfaceNoise::validate() const {
  if (!(run_noise >= 0)) return "run_noise must be >= 0";
  if (!(shrinkage >= 0 && shrinkage <= 1)) return "the noise shrinkage must lie in [0, 1]";
  return std::nullopt;
}

namespace detail {

bool admissible_value(const std::string& name, double value) {
  if (!std::isfinite(value)) return false;
  if (name == "youngs_modulus") return value > 0;
  if (name == "restitution") return value > 0 && value < 1;
  return value >= 0;  // friction
}

double SurfaceAxis::of(double x) const { return overlap ? std::pow(10.0, -2.0 / 3.0 * (x - centre)) : x; }
double SurfaceAxis::slope(double x) const { return overlap ? -2.0 / 3.0 * std::numbers::ln10 * of(x) : 1.0; }

ResponseSurface::ResponseSurface(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& y,
                                 int order, std::vector<SurfaceAxis> axes)
    : order_(order), axes_(std::move(axes)) {
  if (order < 1 || order > 3) throw InputError("response surface: order must be 1, 2 or 3");
  if (x.empty() || x.size() != y.size()) throw InputError("response surface: design and responses differ in count");
  p_ = x.front().size();
  if (!axes_.empty() && axes_.size() != p_) throw InputError("response surface: one axis per coordinate");
  m_ = y.front().size();
  terms_ = terms_of(p_, order);
  if (x.size() < terms_)
    throw InputError("response surface: " + std::to_string(x.size()) + " usable design points, a " +
                     (order == 1   ? "linear function"
                      : order == 2 ? "quadratic"
                                   : "cubic") +
                     " in " + std::to_string(p_) + " parameters needs at least " + std::to_string(terms_));
  const auto n = x.size();
  Eigen::MatrixXd a(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(terms_));
  for (std::size_t i = 0; i < n; ++i) {
    if (x[i].size() != p_ || y[i].size() != m_) throw InputError("response surface: ragged design");
    const auto f = features(x[i]);
    for (std::size_t t = 0; t < terms_; ++t) a(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(t)) = f[t];
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (qr.rank() < static_cast<Eigen::Index>(terms_))
    throw NumericalError("response surface: the design points do not determine the polynomial (rank " +
                         std::to_string(qr.rank()) + " of " + std::to_string(terms_) + ")");
  coef_.assign(m_ * terms_, 0.0);
  rms_.assign(m_, 0.0);
  Eigen::VectorXd b(static_cast<Eigen::Index>(n));
  Eigen::MatrixXd resid(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(m_));
  for (std::size_t k = 0; k < m_; ++k) {
    for (std::size_t i = 0; i < n; ++i) b(static_cast<Eigen::Index>(i)) = y[i][k];
    const Eigen::VectorXd c = qr.solve(b);
    for (std::size_t t = 0; t < terms_; ++t) coef_[k * terms_ + t] = c(static_cast<Eigen::Index>(t));
    const Eigen::VectorXd r = a * c - b;
    const double dof = static_cast<double>(n) - static_cast<double>(terms_);
    rms_[k] = dof > 0 ? std::sqrt(r.squaredNorm() / dof) : 0.0;
    for (std::size_t i = 0; i < n; ++i)
      resid(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)) = r(static_cast<Eigen::Index>(i));
  }
  dof_ = n - terms_;
  scatter_.assign(m_ * m_, 0.0);
  if (dof_ > 0) {
    const Eigen::MatrixXd s = resid.transpose() * resid / static_cast<double>(dof_);
    for (std::size_t k = 0; k < m_; ++k)
      for (std::size_t l = 0; l < m_; ++l)
        scatter_[k * m_ + l] = s(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(l));
  }
  // (A^T A)^-1 through the QR: A P = Q R, so (A^T A)^-1 = P R^-1 R^-T P^T
  const auto t = static_cast<Eigen::Index>(terms_);
  const Eigen::MatrixXd r = qr.matrixR().topLeftCorner(t, t).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd rinv = r.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(t, t));
  const Eigen::MatrixXd inv = qr.colsPermutation() * (rinv * rinv.transpose()) * qr.colsPermutation().transpose();
  ata_inv_.assign(terms_ * terms_, 0.0);
  for (Eigen::Index i = 0; i < t; ++i)
    for (Eigen::Index j = 0; j < t; ++j) ata_inv_[static_cast<std::size_t>(i * t + j)] = inv(i, j);
}

double ResponseSurface::leverage(const std::vector<double>& x) const {
  const auto f = features(x);
  double h = 0;
  for (std::size_t i = 0; i < terms_; ++i)
    for (std::size_t j = 0; j < terms_; ++j) h += f[i] * ata_inv_[i * terms_ + j] * f[j];
  return h;
}

std::vector<double> ResponseSurface::axis_values(const std::vector<double>& x) const {
  if (axes_.empty()) return x;
  std::vector<double> u(p_);
  for (std::size_t i = 0; i < p_; ++i) u[i] = axes_[i].of(x[i]);
  return u;
}

std::vector<double> ResponseSurface::features(const std::vector<double>& x) const {
  const auto u = axis_values(x);
  std::vector<double> f;
  f.reserve(terms_);
  f.push_back(1.0);
  for (std::size_t i = 0; i < p_; ++i) f.push_back(u[i]);
  if (order_ >= 2)
    for (std::size_t i = 0; i < p_; ++i)
      for (std::size_t j = i; j < p_; ++j) f.push_back(u[i] * u[j]);
  if (order_ == 3)
    for (std::size_t i = 0; i < p_; ++i)
      for (std::size_t j = i; j < p_; ++j)
        for (std::size_t l = j; l < p_; ++l) f.push_back(u[i] * u[j] * u[l]);
  return f;
}

std::vector<double> ResponseSurface::evaluate(const std::vector<double>& x) const {
  const auto f = features(x);
  std::vector<double> y(m_, 0.0);
  for (std::size_t k = 0; k < m_; ++k)
    for (std::size_t t = 0; t < terms_; ++t) y[k] += coef_[k * terms_ + t] * f[t];
  return y;
}

std::vector<double> ResponseSurface::jacobian(const std::vector<double>& x) const {
  const auto u = axis_values(x);
  std::vector<double> jac(m_ * p_, 0.0);  // d y / d u first, then the chain rule
  for (std::size_t k = 0; k < m_; ++k) {
    const double* c = &coef_[k * terms_];
    for (std::size_t i = 0; i < p_; ++i) jac[k * p_ + i] = c[1 + i];
    if (order_ < 2) continue;
    std::size_t t = 1 + p_;
    for (std::size_t i = 0; i < p_; ++i)
      for (std::size_t j = i; j < p_; ++j, ++t) {
        jac[k * p_ + i] += c[t] * u[j];
        jac[k * p_ + j] += c[t] * u[i];
      }
    if (order_ < 3) continue;
    for (std::size_t i = 0; i < p_; ++i)  // u_i u_j u_l: the product rule over its three factors
      for (std::size_t j = i; j < p_; ++j)
        for (std::size_t l = j; l < p_; ++l, ++t) {
          jac[k * p_ + i] += c[t] * u[j] * u[l];
          jac[k * p_ + j] += c[t] * u[i] * u[l];
          jac[k * p_ + l] += c[t] * u[i] * u[j];
        }
  }
  if (!axes_.empty())
    for (std::size_t i = 0; i < p_; ++i) {
      const double s = axes_[i].slope(x[i]);
      for (std::size_t k = 0; k < m_; ++k) jac[k * p_ + i] *= s;
    }
  return jac;
}

namespace {

class SurfaceCost final : public ceres::CostFunction {
 public:
  SurfaceCost(const ResponseSurface& s, const std::vector<double>& m, const std::vector<double>& b)
      : s_(s), m_(m), b_(b) {
    set_num_residuals(static_cast<int>(m.size()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(s.dimension()));
  }
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const std::vector<double> x(params[0], params[0] + s_.dimension());
    const auto y = s_.evaluate(x);
    for (std::size_t k = 0; k < y.size(); ++k) residuals[k] = (y[k] - m_[k]) / b_[k];
    if (jacobians && jacobians[0]) {
      const auto j = s_.jacobian(x);
      const auto p = s_.dimension();
      for (std::size_t k = 0; k < y.size(); ++k)
        for (std::size_t i = 0; i < p; ++i) jacobians[0][k * p + i] = j[k * p + i] / b_[k];
    }
    return true;
  }

 private:
  const ResponseSurface& s_;
  const std::vector<double>& m_;
  const std::vector<double>& b_;
};

}  // namespace

std::vector<double> residual_covariance(const ResponseSurface& surface, const std::vector<double>& band,
                                        const std::vector<double>& x, const SurfaceNoise& noise) {
  if (auto e = noise.validate()) throw InputError("surface noise: " + *e);
  const auto m = surface.outputs();
  if (band.size() != m) throw InputError("surface noise: band and surface outputs differ in size");
  const auto& s = surface.scatter_covariance();
  const double scale = noise.run_noise + surface.leverage(x);
  std::vector<double> c(m * m, 0.0);
  for (std::size_t k = 0; k < m; ++k)
    for (std::size_t l = 0; l < m; ++l) c[k * m + l] = scale * s[k * m + l] * (k == l ? 1.0 : 1.0 - noise.shrinkage);
  for (std::size_t k = 0; k < m; ++k) c[k * m + k] += band[k] * band[k];
  return c;
}

results::Termination termination_of(const ceres::Solver::Summary& s) {
  return analysis::termination_from_ceres(s.termination_type);
}

// Solves, then the covariance scaled by 2 cost / (N - p) (Ceres' covariance is unscaled).
CoordinateFit solve_bounded(ceres::Problem& problem, std::vector<double>& x, const std::vector<double>& lower,
                            const std::vector<double>& upper, int max_iterations, int num_residuals,
                            ceres::IterationCallback* callback, double min_scale) {
  for (std::size_t i = 0; i < x.size(); ++i) {
    problem.SetParameterLowerBound(x.data(), static_cast<int>(i), lower[i]);
    problem.SetParameterUpperBound(x.data(), static_cast<int>(i), upper[i]);
  }
  ceres::Solver::Options opt;
  opt.linear_solver_type = ceres::DENSE_QR;
  opt.max_num_iterations = max_iterations;
  opt.logging_type = ceres::SILENT;
  opt.function_tolerance = 1e-10;
  opt.parameter_tolerance = 1e-10;
  if (callback) opt.callbacks.push_back(callback);
  ceres::Solver::Summary summary;
  ceres::Solve(opt, &problem, &summary);
  CoordinateFit f;
  f.x = x;
  f.termination = termination_of(summary);
  f.message = summary.message;
  f.iterations = static_cast<int>(summary.iterations.size());
  f.initial_cost = summary.initial_cost;
  f.final_cost = summary.final_cost;
  const auto p = x.size();
  ceres::Covariance::Options copt;
  copt.algorithm_type = ceres::DENSE_SVD;
  copt.null_space_rank = -1;
  ceres::Covariance cov(copt);
  std::vector<std::pair<const double*, const double*>> blocks{{x.data(), x.data()}};
  std::vector<double> c(p * p, not_given);
  const double dof = static_cast<double>(num_residuals) - static_cast<double>(p);
  if (dof > 0 && cov.Compute(blocks, &problem) && cov.GetCovarianceBlock(x.data(), x.data(), c.data())) {
    const double scale = std::max(min_scale, 2 * summary.final_cost / dof);
    for (auto& v : c) v *= scale;
    f.covariance = c;
  } else {
    f.message += "; covariance not computable";
  }
  return f;
}

CoordinateFit fit_surface(const ResponseSurface& surface, const std::vector<double>& measured,
                          const std::vector<double>& band, const std::vector<double>& lower,
                          const std::vector<double>& upper, const std::vector<double>& start, int max_iterations) {
  if (measured.size() != surface.outputs() || band.size() != measured.size())
    throw InputError("surface fit: measured curve and surface outputs differ in size");
  const auto p = surface.dimension();
  if (lower.size() != p || upper.size() != p || start.size() != p)
    throw InputError("surface fit: bounds or start of the wrong size");
  std::vector<double> x = start;
  for (std::size_t i = 0; i < p; ++i) x[i] = std::clamp(x[i], lower[i], upper[i]);
  ceres::Problem problem;
  problem.AddResidualBlock(new SurfaceCost(surface, measured, band), nullptr, x.data());
  return detail::solve_bounded(problem, x, lower, upper, max_iterations, static_cast<int>(measured.size()), nullptr);
}

CoordinateFit fit_surface_correlated(const ResponseSurface& surface, const std::vector<double>& measured,
                                     const std::vector<double>& band, const SurfaceNoise& noise,
                                     const std::vector<double>& lower, const std::vector<double>& upper,
                                     const std::vector<double>& start, int max_iterations,
                                     std::vector<double>* covariance_used) {
  const auto m = surface.outputs(), p = surface.dimension();
  if (measured.size() != m || band.size() != m)
    throw InputError("surface fit: measured curve and surface outputs differ in size");
  if (lower.size() != p || upper.size() != p || start.size() != p)
    throw InputError("surface fit: bounds or start of the wrong size");
  std::vector<double> x = start;
  for (std::size_t i = 0; i < p; ++i) x[i] = std::clamp(x[i], lower[i], upper[i]);
  CoordinateFit f;
  std::vector<double> c, sigma(m);
  // C depends on x through the leverage only: evaluated at the start, then at the first optimum
  for (int pass = 0; pass < 2; ++pass) {
    c = residual_covariance(surface, band, x, noise);
    for (std::size_t k = 0; k < m; ++k) sigma[k] = std::sqrt(c[k * m + k]);
    ceres::Problem problem;
    problem.AddResidualBlock(new SurfaceCost(surface, measured, sigma), nullptr, x.data());
    f = detail::solve_bounded(problem, x, lower, upper, max_iterations, static_cast<int>(m), nullptr);
    x = f.x;
  }
  if (covariance_used) *covariance_used = c;
  // The sandwich: x - x_true = (J^T W J)^-1 J^T W r with W = diag(1/sigma^2) and Cov(r) = C, so
  // Cov(x) = A^-1 J^T W C W J A^-1, A = J^T W J. Linear in C: unbiased with an estimated C, where
  // C^-1 (generalised least squares) would over-trust a noise covariance of few degrees of freedom.
  const auto jac = surface.jacobian(x);
  const auto mi = static_cast<Eigen::Index>(m), pi_ = static_cast<Eigen::Index>(p);
  Eigen::MatrixXd jw(mi, pi_), cm(mi, mi);
  for (std::size_t k = 0; k < m; ++k) {
    for (std::size_t i = 0; i < p; ++i)
      jw(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(i)) = jac[k * p + i] / (sigma[k] * sigma[k]);
    for (std::size_t l = 0; l < m; ++l) cm(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(l)) = c[k * m + l];
  }
  Eigen::MatrixXd jm(mi, pi_);
  for (std::size_t k = 0; k < m; ++k)
    for (std::size_t i = 0; i < p; ++i) jm(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(i)) = jac[k * p + i];
  const Eigen::MatrixXd a = jm.transpose() * jw;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(a);
  f.covariance.clear();
  if (lu.rank() == pi_) {
    const Eigen::MatrixXd ainv = lu.inverse();
    Eigen::MatrixXd cov = ainv * (jw.transpose() * cm * jw) * ainv;
    // The residual variance widens it when the curves disagree more than C explains: the expected
    // weighted chi2 is tr(W C) - p (to first order), the observed one 2 cost.
    double expected = -static_cast<double>(p);
    for (std::size_t k = 0; k < m; ++k) expected += c[k * m + k] / (sigma[k] * sigma[k]);
    const double scale = expected > 0 ? std::max(1.0, 2 * f.final_cost / expected) : 1.0;
    cov *= scale;
    f.covariance.assign(p * p, 0.0);
    for (std::size_t a_ = 0; a_ < p; ++a_)
      for (std::size_t b = 0; b < p; ++b)
        f.covariance[a_ * p + b] = cov(static_cast<Eigen::Index>(a_), static_cast<Eigen::Index>(b));
  } else {
    f.message += "; covariance not computable (the surface does not depend on every parameter)";
  }
  return f;
}

double surrogate_chi2(const ResponseSurface& surface, const std::vector<double>& measured,
                      const std::vector<double>& band, const SurfaceNoise& noise, const std::vector<double>& x,
                      const std::vector<double>& x_weights) {
  const auto m = surface.outputs();
  if (measured.size() != m) throw InputError("surface chi2: measured curve and surface outputs differ in size");
  const auto c = residual_covariance(surface, band, x_weights, noise);
  const auto y = surface.evaluate(x);
  double chi2 = 0;
  for (std::size_t k = 0; k < m; ++k) chi2 += (measured[k] - y[k]) * (measured[k] - y[k]) / c[k * m + k];
  return chi2;
}

std::vector<double> summary_map(const std::vector<double>& grid, std::size_t curves) {
  const auto n = grid.size();
  if (n < 2) throw InputError("summary features need at least 2 bins");
  double hbar = 0;
  for (double h : grid) hbar += h / static_cast<double>(n);
  double shh = 0;
  for (double h : grid) shh += (h - hbar) * (h - hbar);
  const double width = grid.back() - grid.front();
  std::vector<double> t(2 * curves * curves * n, 0.0);
  const auto cols = curves * n;
  for (std::size_t c = 0; c < curves; ++c)
    for (std::size_t k = 0; k < n; ++k) {
      t[(2 * c) * cols + c * n + k] = 1.0 / static_cast<double>(n);        // mean
      t[(2 * c + 1) * cols + c * n + k] = (grid[k] - hbar) / shh * width;  // rise across the window
    }
  return t;
}

std::vector<double> apply_map(const std::vector<double>& t, std::size_t rows, const std::vector<double>& y) {
  const auto cols = y.size();
  if (t.size() != rows * cols) throw InputError("feature map and outputs differ in size");
  std::vector<double> out(rows, 0.0);
  for (std::size_t r = 0; r < rows; ++r)
    for (std::size_t k = 0; k < cols; ++k) out[r] += t[r * cols + k] * y[k];
  return out;
}

namespace {
// Lower Cholesky factor of a symmetric positive semi-definite m x m matrix (row-major), by the
// eigen-decomposition so a rank-deficient S (fewer residual dof than outputs) still works.
Eigen::MatrixXd root_of(const std::vector<double>& c, std::size_t m) {
  const auto mi = static_cast<Eigen::Index>(m);
  Eigen::MatrixXd a(mi, mi);
  for (std::size_t k = 0; k < m; ++k)
    for (std::size_t l = 0; l < m; ++l)
      a(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(l)) = 0.5 * (c[k * m + l] + c[l * m + k]);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(a);
  const Eigen::VectorXd ev = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return es.eigenvectors() * ev.asDiagonal();
}
}  // namespace

BootstrapResult bootstrap_surrogate(const std::vector<std::vector<double>>& design_x, const ResponseSurface& surface,
                                    const std::vector<double>& x_hat, const std::vector<double>& band,
                                    const SurfaceNoise& noise, const std::vector<double>& lower,
                                    const std::vector<double>& upper, std::size_t replicates, std::uint64_t seed,
                                    int max_iterations) {
  const auto m = surface.outputs(), p = surface.dimension();
  if (band.size() != m) throw InputError("bootstrap: band and surface outputs differ in size");
  const auto mi = static_cast<Eigen::Index>(m);
  const Eigen::MatrixXd ls = root_of(surface.scatter_covariance(), m);
  std::vector<double> e = surface.scatter_covariance();
  for (auto& v : e) v *= noise.run_noise;
  for (std::size_t k = 0; k < m; ++k) e[k * m + k] += band[k] * band[k];
  const Eigen::MatrixXd le = root_of(e, m);
  std::mt19937_64 gen(seed);
  std::normal_distribution<double> normal;
  auto draw = [&](const Eigen::MatrixXd& l) {
    Eigen::VectorXd z(mi);
    for (Eigen::Index k = 0; k < mi; ++k) z(k) = normal(gen);
    return Eigen::VectorXd(l * z);
  };
  std::vector<std::vector<double>> design_y;
  design_y.reserve(design_x.size());
  for (const auto& x : design_x) design_y.push_back(surface.evaluate(x));
  const auto centre = surface.evaluate(x_hat);
  std::vector<std::vector<double>> xs;
  double chi2 = 0;
  for (std::size_t b = 0; b < replicates; ++b) {
    auto y = design_y;
    for (auto& row : y) {
      const auto d = draw(ls);
      for (std::size_t k = 0; k < m; ++k) row[k] += d(static_cast<Eigen::Index>(k));
    }
    auto meas = centre;
    const auto d = draw(le);
    for (std::size_t k = 0; k < m; ++k) meas[k] += d(static_cast<Eigen::Index>(k));
    try {
      const ResponseSurface s(design_x, y, surface.order(), surface.axes());
      const auto f = s.scatter_dof() >= 2
                         ? fit_surface_correlated(s, meas, band, noise, lower, upper, x_hat, max_iterations)
                         : fit_surface(s, meas, band, lower, upper, x_hat, max_iterations);
      if (f.termination == results::Termination::failure) continue;
      xs.push_back(f.x);
      chi2 += 2 * f.final_cost;
    } catch (const Error&) {
      continue;  // a degenerate replicate: dropped
    }
  }
  BootstrapResult r;
  r.replicates = xs.size();
  if (xs.size() < 2) return r;
  const double n = static_cast<double>(xs.size());
  r.mean.assign(p, 0.0);
  for (const auto& x : xs)
    for (std::size_t i = 0; i < p; ++i) r.mean[i] += x[i] / n;
  r.covariance.assign(p * p, 0.0);
  for (const auto& x : xs)
    for (std::size_t i = 0; i < p; ++i)
      for (std::size_t j = 0; j < p; ++j) r.covariance[i * p + j] += (x[i] - r.mean[i]) * (x[j] - r.mean[j]) / (n - 1);
  r.mean_chi2 = chi2 / n;
  return r;
}

}  // namespace detail

}  // namespace silo::dem_fit
