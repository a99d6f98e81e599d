#pragma once
// Metrics and fits of discharge and filling curves, returned as results::FitRecord (termination
// reason, parameters with 1-sigma errors, correlation, residual table). Nonlinear fits use Ceres;
// their covariance is Ceres' (J^T J)^-1 scaled by the residual variance 2 cost / (N - p), since
// Ceres does not scale it. Linear fits use GSL. Definitions in docs/analysis.md.
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "silo/core/results.hpp"

namespace silo::analysis {

// Why a Ceres solve stopped, as results::Termination: the one mapping of every Ceres fit in silo
// (this module's, the orifice's, silo::dem_fit's). termination_type is ceres::TerminationType.
results::Termination termination_from_ceres(int termination_type);

// The h range of the steady-flow and gradient metrics: D_silo < h < h0 by default (the paper's
// range for <dQ/dh>), discharge samples only (flags before_start/after_end/edge excluded).
struct HeightRange {
  double h_min = not_given;  // default: D_silo
  double h_max = not_given;  // default: h0, the largest fill height of the discharge
  // With the default h_max, the samples within margin_s of the start are left out: the opening
  // step of Q smoothed twice reaches one window width (1 s for the paper's window) into the flow.
  double margin_s = 1.0;
};

// The samples of a correlated series (smoothed, differentiated) are not independent: the errors
// below use N_eff = N / tau, with tau the integrated autocorrelation time (in samples) of the
// residuals, summed up to the first negative autocorrelation (Geyer's initial positive sequence).
double integrated_autocorrelation(std::span<const double> residuals);

// The steady flow rate: the slope of a line through the discharged mass over the range, kg/s
// (and grains/s when the table has flow_rate_grains), as a FitRecord "steady_flow_rate" with
// parameters Q and, where present, Q_grains; the mean of the Q column is an attribute.
results::FitRecord steady_flow_rate(const results::Table& discharge, double silo_diameter, HeightRange range = {});

// Linear fit Q = Q0 + (dQ/dh) h over the range (GSL); parameter "net_gradient" = <dQ/dh> D_silo
// (kg/s), plus Q0 and dQ/dh. FitRecord "net_gradient".
results::FitRecord net_gradient(const results::Table& discharge, double silo_diameter, HeightRange range = {});

// Beverloo: Q = C rho_b sqrt(g) (D - k d)^(5/2), fitted for C and k over runs with different
// orifice diameters D (m) and flow rates Q (kg/s) with 1-sigma errors (may be empty: equal
// weights). rho_b = rho_p phi (kg/m^3) and d (m) are fixed.
struct BeverlooData {
  std::vector<double> orifice_diameter, flow_rate, flow_rate_err;
  double bulk_density = not_given, grain_diameter = not_given, g = standard_gravity;
};
results::FitRecord fit_beverloo(const BeverlooData& data, double C0 = 0.58, double k0 = 1.5);

// Janssen filling curve (Vanel et al.): hydrostatic up to h1, exponential saturation above,
//   F(h) = a h                                   for h <= h1,
//   F(h) = a [h1 + lambda (1 - exp(-(h - h1)/lambda))]   for h > h1,
// continuous with its slope at h1; lambda is the saturation length, F_sat = a (h1 + lambda).
// a (N/m) is the hydrostatic slope g dm/dh; give it to fix it (e.g. rho_b g pi D_silo^2 / 4).
struct JanssenData {
  std::vector<double> fill_height, basal_force, basal_force_err;  // m, N, N (err may be empty)
  double hydrostatic_slope = not_given;                           // N/m; fixed when given, fitted otherwise
};
results::FitRecord fit_janssen(const JanssenData& data);

}  // namespace silo::analysis
