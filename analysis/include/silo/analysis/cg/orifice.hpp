#pragma once
// The paper's derived quantities from rz fields (docs/coarse-graining.md, "Derived quantities"):
// sigma_zz above the orifice normalised by p_h, axial profiles phi(z,h) and p(z,h), their 6th-order
// polynomial fits, the pressure maximum p_m(h) at height L(h), dp/L = (p_m - p(0,h))/L, and the
// flow-rate model Q = rho_p phi(0,h) pi D^2/4 K(D) (dp/L + rho_p phi(0,h) g) with K fitted by Ceres.
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "silo/core/results.hpp"
#include "silo/core/units.hpp"

namespace silo::analysis::cg {

struct OrificeOptions {
  double orifice_diameter = not_given;  // D (m), required
  double silo_diameter = not_given;     // D_silo (m), required for p_h
  double grain_diameter = not_given;    // d (m); default: field-set attribute mean_diameter
  double particle_density = not_given;  // rho_p; default: field-set attribute particle_density
  double gravity = standard_gravity;    // g (m/s^2)
  double orifice_z = 0;                 // height of the orifice plane (m)
  double cylinder_height = not_given;   // height of the sigma_zz cylinder above the orifice; default D
  double profile_radius = not_given;    // radius of the axial averaging cylinder; default d/2
  int polynomial_order = 6;
  // Frames with a fill height below this are left out of the K fit (the model column is still filled):
  // late in the discharge the flow dies out on the flat bottom (dead zones, a crater over the orifice).
  double fit_min_fill_height = not_given;  // m; default: all frames
  // phi in W(D_silo) = rho_p phi g pi D_silo^3/4 (so p_h = rho_p phi g D_silo); default: the mean
  // packing fraction of the first frame between the orifice and its fill height.
  double reference_packing_fraction = not_given;

  std::optional<std::string> validate() const;
};

struct OrificeAnalysis {
  results::Table orifice;                             // one row per frame (columns in docs/coarse-graining.md)
  results::Table axial_profile;                       // long format: frame, z, packing_fraction, pressure, pressure_fit
  double hydrostatic_pressure = not_given;            // p_h (Pa)
  std::optional<results::FitRecord> flow_rate_model;  // when flow rates were given
};

// flow_rate: Q per frame (kg/s, NaN where unknown), or empty. Throws ConfigError on bad options and
// InputError when the field set is not an rz set with packing_fraction, pressure and stress_zz.
OrificeAnalysis analyse_orifice(const results::FieldSet& fields, const OrificeOptions& options,
                                const std::vector<double>& flow_rate = {});

// Least-squares fit of Q_k = K a_k with a_k = rho_p phi_k pi D^2/4 (dpL_k + rho_p phi_k g), by Ceres.
// std_error from Ceres' covariance scaled by the residual variance 2 cost/(N - 1). Samples with a
// non-finite entry are skipped; fewer than two usable samples give termination "failure".
results::FitRecord fit_hydraulic_coefficient(const std::vector<double>& fill_height,
                                             const std::vector<double>& flow_rate,
                                             const std::vector<double>& phi_orifice,
                                             const std::vector<double>& dp_over_L, double orifice_diameter,
                                             double particle_density, double gravity);

// h in place of t. The paper uses the column height instead of the time ("one-to-one correspondence
// between time and column height"), so each snapshot's height must follow its run's discharge. The
// DEM's height (mean over 8 radial bins of the highest grain) does not once a crater forms over the
// orifice: the inner bins empty while grains stay heaped at the wall, and it jumps up again by up to
// half the column; after the flow stops the grains left in the corners keep a "height" of a column in
// mid-discharge. DrainingColumn gives, snapshot by snapshot in time order, the height that does
// follow the discharge: the lowest height of the run so far, and none (NaN) after the flow stopped.
class DrainingColumn {
 public:
  // flow_end: the run's last moment of flow (flow_end_time); NaN: the flow never stops in the data.
  explicit DrainingColumn(double flow_end = not_given) : flow_end_(flow_end) {}
  // The column height of a snapshot taken at `time` whose recorded height is `fill_height` (m); NaN
  // after the flow stopped or when fill_height is NaN. Call in time order.
  double height(double time, double fill_height);
  std::size_t after_flow() const { return after_flow_; }  // snapshots given NaN after the flow stopped
  std::size_t held() const { return held_; }              // snapshots held at the lowest height so far

 private:
  double flow_end_;
  double lowest_ = std::numeric_limits<double>::infinity();
  std::size_t after_flow_ = 0, held_ = 0;
};

// The last moment of flow of a /discharge table: the time of the latest row that
// analysis::outside_discharge keeps (Q above 5 % of its maximum). NaN without time and flow-rate columns.
double flow_end_time(const results::Table& discharge);

// Q (kg/s) of one run when its column was at height h: its /discharge curve while the column drains
// (the rows analysis::outside_discharge keeps, and of those only the ones that set a new lowest
// height, as DrainingColumn), linear in h. NaN when the run never was at h. Height windows averaged
// over runs need this, not Q at the window's mean time: the runs reach a height at different times.
double flow_rate_at_height(const results::Table& discharge, double h);

// Q at each frame of a field set, averaged over the runs' /discharge curves, with its standard error
// over the runs (sd / sqrt(n), NaN below two runs). by_time: each run's Q at the frame's time;
// by_fill_height: at the frame's column height (runs reach a height at different times, and a
// window's mean time can lie after one run's flow stopped), runs never at that height left out.
// nullopt when a run has no discharge curve with time and flow_rate.
enum class FrameFlowRate { by_time, by_fill_height };
struct FrameFlowRates {
  std::vector<double> mean, sem;  // kg/s, per frame
};
std::optional<FrameFlowRates> frame_flow_rates(const results::FieldSet& fields,
                                               const std::vector<const results::Table*>& discharges, FrameFlowRate by);

}  // namespace silo::analysis::cg
