#pragma once
// Fill height from the mass in the silo, the weight W(D_silo) used to normalise the basal force,
// and the hydrostatic reference. Evaluated here rather than with MassHeight::height() so that the
// 1 kHz path flags (never throws) samples outside the calibrated range.
#include "silo/core/calibration_record.hpp"

namespace silo::analysis {

class HeightModel {
 public:
  // Throws ConfigError when the record is incomplete (missing density, coefficients, ...).
  explicit HeightModel(calibration_record::MassHeight record);

  // h for a mass in the silo (kg). *extrapolated is set when m is outside the calibrated range
  // (cubic) or negative (linear); the height is then the polynomial's value (clamped at h >= 0).
  double height(double mass_in_silo, bool* extrapolated = nullptr) const;
  // 1-sigma of height(m) from the cubic's coefficient covariance (0 when the record has none, or
  // for the linear relation, whose record carries no uncertainties).
  double height_sigma(double mass_in_silo) const;
  // The mass in the silo for a fill height (inverse of height(); bisection for the cubic).
  double mass(double fill_height) const;
  // W(D_silo) = g m(h = D_silo): the weight of a column one silo diameter high. Needs D_silo
  // (from the record, or given here for a cubic record that does not carry it).
  double column_weight(double silo_diameter = not_given, double g = standard_gravity) const;

  const calibration_record::MassHeight& record() const { return record_; }

 private:
  calibration_record::MassHeight record_;
  bool linear_ = true;
  double area_density_ = 0;  // rho_p phi pi D^2 / 4 (kg/m), linear
};

}  // namespace silo::analysis
