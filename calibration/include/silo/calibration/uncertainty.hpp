#pragma once
// Propagation of calibration uncertainties into the calibrated quantities (1 sigma, first order).
// For the analysis: the *_err columns of the results format (names::err_suffix).
//
// These errors are systematic: one calibration is applied to every sample of a run (and to every
// run that cites it), so they are fully correlated between samples. Do not divide them by sqrt(N)
// when averaging samples or runs calibrated with the same record; add them to the statistical
// scatter in quadrature only at the end.
#include "silo/core/calibration_record.hpp"

namespace silo::calibration {

struct Estimate {
  double value = not_given;
  double sigma = not_given;  // 1 sigma
};

// Coverage factor k for a two-sided interval +-k sigma holding `probability` when sigma was estimated
// from a fit with `dof` degrees of freedom (Student's t): 2.02 for 95 % at 40 dof, 2.78 at 4. The
// record gives dof: LoadCell points - 2, cubic pairs - 4, GrainMass weighings - 1. Throws
// ConfigError for dof < 1 or a probability outside (0, 1).
double coverage_factor(int dof, double probability = 0.95);

// Load cell, value = gain * counts + offset:
//   var = counts^2 var(gain) + var(offset) + 2 counts cov(gain, offset) + gain^2 counts_sigma^2.
// counts_sigma is the reading's own noise (0 to get the calibration part only).
double calibrated_sigma(const calibration_record::LoadCell& cell, double counts, double counts_sigma = 0.0);
Estimate calibrated(const calibration_record::LoadCell& cell, double counts, double counts_sigma = 0.0);

// A rate of a calibrated quantity, e.g. the flow rate Q = dm/dt from the discharge scale: the offset
// cancels in the derivative and the gain's relative error remains, sigma = |rate| * gain_se / |gain|.
double rate_sigma(const calibration_record::LoadCell& cell, double rate);

// Difference of two calibrated readings (e.g. a force change, or the discharged mass since the
// start): the offset cancels, sigma = |counts_b - counts_a| * gain_se.
double difference_sigma(const calibration_record::LoadCell& cell, double counts_a, double counts_b);

// Relative (1 sigma) uncertainties of the inputs of the linear mass-height relation; the record does
// not store them.
struct LinearMassHeightSigmas {
  double silo_diameter = 0.0;     // m
  double particle_density = 0.0;  // kg/m^3
  double packing_fraction = 0.0;
};

// Fill height h(m) and its sigma. Cubic: var = J C J^T + (dh/dm * mass_sigma)^2, J = (1, m, m^2, m^3),
// C the coefficient covariance of the record (the fit's own part is 0 when the record has none).
// Linear, h = m / A with A = rho phi pi D^2 / 4: (sigma_h/h)^2 = (sigma_m/m)^2 + (sigma_rho/rho)^2
// + (sigma_phi/phi)^2 + (2 sigma_D/D)^2. Refuses a cubic outside its range unless allow_extrapolation.
double fill_height_sigma(const calibration_record::MassHeight& relation, double mass_in_silo, double mass_sigma = 0.0,
                         const LinearMassHeightSigmas& linear = {}, bool allow_extrapolation = false);
Estimate fill_height_estimate(const calibration_record::MassHeight& relation, double mass_in_silo,
                              double mass_sigma = 0.0, const LinearMassHeightSigmas& linear = {},
                              bool allow_extrapolation = false);

// Flow rate in grains/s from kg/s: Q_n = Q / m_grain,
// (sigma_Qn/Q_n)^2 = (sigma_Q/Q)^2 + (sem/m_grain)^2.
Estimate grains_per_second(double flow_rate, double flow_rate_sigma, const calibration_record::GrainMass& grain);

}  // namespace silo::calibration
