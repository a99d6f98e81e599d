#pragma once
// Mass-height relations: the fill height h from the mass m remaining in the silo (docs/calibration.md).
//  (a) linear, for hard grains: h = m / (rho_p * phi * pi * D_silo^2 / 4);
//  (b) a cubic h(m) = c0 + c1 m + c2 m^2 + c3 m^3 fitted to calibration pairs (mass, height read on
//      the transparent wall), for soft grains whose packing compresses under its own weight. The
//      cubic is refused when it is not monotonic over the calibrated range.
#include <filesystem>
#include <istream>
#include <optional>
#include <string>
#include <vector>

#include "silo/core/calibration_record.hpp"

namespace silo::calibration {

struct LinearMassHeightOptions {
  std::string id;
  std::string date;                     // today (UTC) when empty
  double silo_diameter = not_given;     // m (144 mm in the paper)
  double particle_density = not_given;  // kg/m^3
  double packing_fraction = not_given;  // 0 < phi < 1
  std::string notes;
  std::optional<std::string> validate() const;
};

// The linear record (no range: valid for any m >= 0 up to the silo's capacity).
calibration_record::MassHeight linear_mass_height(const LinearMassHeightOptions& options);

// One calibration pair.
struct MassHeightPair {
  double mass = 0.0;    // kg in the silo
  double height = 0.0;  // m, fill height
  int line = 0;
};

struct MassHeightPairs {
  std::string source;
  std::vector<MassHeightPair> pairs;
  std::vector<std::string> warnings;
};

// CSV layout (docs/calibration.md): a header naming one mass column, mass_in_silo_kg or
// discharged_mass_kg, and one height column, fill_height_m or fill_height_mm (converted to m).
// Discharged masses need total_mass_kg (the mass of the full silo): m_in_silo = total - discharged.
// Refuses empty or non-numeric cells, negative masses or heights (InputError, naming the line).
MassHeightPairs read_mass_height_csv(const std::filesystem::path& path, double total_mass_kg = not_given);
MassHeightPairs parse_mass_height_csv(std::istream& in, const std::string& source, double total_mass_kg = not_given);

struct CubicMassHeightOptions {
  std::string id;
  std::string date;
  std::string notes;
  std::optional<std::string> validate() const;
};

struct CubicMassHeightFit {
  calibration_record::MassHeight record;  // coefficients, covariance, range [mass_min, mass_max]
  std::vector<MassHeightPair> pairs;
  std::vector<double> residuals;  // m, fitted - measured
  double min_slope = 0.0;         // m/kg, smallest dh/dm over the calibrated range (> 0)
  double min_slope_at = 0.0;      // kg, where it occurs
  std::vector<std::string> warnings;
  std::string termination;
};

// Least-squares cubic (gsl_multifit_linear) with the coefficient covariance. Refuses (InputError)
// fewer than 5 pairs or 4 distinct masses; throws NumericalError when dh/dm <= 0 somewhere on the
// calibrated range (the curve would give two masses the same height).
CubicMassHeightFit fit_cubic_mass_height(const MassHeightPairs& pairs, const CubicMassHeightOptions& options);

// Whether m lies in the calibrated range (always true for the linear relation). For the analysis,
// which flags extrapolated samples (flag_extrapolated) instead of throwing per sample.
bool in_calibrated_range(const calibration_record::MassHeight& relation, double mass_in_silo);
// h(m) for either kind. A cubic refuses (ConfigError) masses outside [mass_min, mass_max] unless
// allow_extrapolation; the linear relation has no range. Same rule as MassHeight::height in core.
double fill_height(const calibration_record::MassHeight& relation, double mass_in_silo,
                   bool allow_extrapolation = false);
// The inverse: the mass in the silo at fill height h (e.g. W(D_silo) = g m(h = D_silo) for soft
// grains, docs/notation.md). Unique because the cubic is monotonic on its range; refuses (ConfigError)
// heights outside [h(mass_min), h(mass_max)] of a cubic unless allow_extrapolation.
double mass_at_height(const calibration_record::MassHeight& relation, double fill_height,
                      bool allow_extrapolation = false);
// dh/dm (m/kg) at m.
double fill_height_slope(const calibration_record::MassHeight& relation, double mass_in_silo);

}  // namespace silo::calibration
