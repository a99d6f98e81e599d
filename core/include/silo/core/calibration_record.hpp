#pragma once
// Calibration records: what a calibration measured, with its identity, so that acquisition and
// analysis can apply it and a results file can cite it. Stored as TOML (docs/calibration.md).
// They live in core because acquisition (applies load-cell records), analysis (mass-height and
// grain mass) and calibration (produces them) all need them, and none of those may include another.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "silo/core/results.hpp"
#include "silo/core/units.hpp"

namespace silo::calibration_record {

// Load cell, linear: value = gain * counts + offset (value in N or kg).
struct LoadCell {
  std::string id;              // identity, e.g. "basal-2026-12-13-a"; cited by results files
  std::string channel;         // raw channel: "basal_force" | "discharged_mass"
  std::string date;            // ISO 8601
  std::string quantity;        // "force" (unit N) or "mass" (unit kg)
  std::string unit;            // "N" or "kg"
  double gain = not_given;     // unit per count
  double offset = not_given;   // unit (value at zero counts)
  double gain_se = not_given;  // standard errors of the fit (1 sigma)
  double offset_se = not_given;
  double gain_offset_cov = not_given;      // covariance of gain and offset
  double residual_sd = not_given;          // unit, scatter of the calibration points about the line
  double nonlinearity_pct_fs = not_given;  // % of full scale
  double hysteresis_pct_fs = not_given;    // % of full scale
  double full_scale = not_given;           // unit, largest calibrated load
  int points = 0;
  std::string notes;

  double apply(double counts) const { return gain * counts + offset; }
  // 1-sigma uncertainty of apply(counts) from the fit's covariance.
  double apply_sigma(double counts) const;
};

// Unit grain mass from weighings of N grains (N = 200 in the paper).
struct GrainMass {
  std::string id;
  std::string date;
  std::string material;
  double mass = not_given;  // kg per grain, mean
  double sem = not_given;   // kg, standard error of that mean
  int grains_per_weighing = 0;
  int weighings = 0;
  std::string notes;
};

// Fill height from the mass remaining in the silo. Linear for hard grains:
//   h = m_in_silo / (rho_p * phi * pi * D_silo^2 / 4);
// cubic for soft grains (compressible packings), h(m) = c0 + c1 m + c2 m^2 + c3 m^3, valid on
// [mass_min, mass_max] (the calibrated range). m is the mass in the silo (kg).
struct MassHeight {
  std::string id;
  std::string date;
  std::string kind;  // "linear" | "cubic"
  // linear
  double silo_diameter = not_given;     // m
  double particle_density = not_given;  // kg/m^3
  double packing_fraction = not_given;
  // cubic
  std::array<double, 4> coefficients{not_given, not_given, not_given, not_given};  // m, m/kg, m/kg^2, m/kg^3
  std::vector<double> covariance;                                                  // 4x4 row-major, may be empty
  double mass_min = not_given, mass_max = not_given;                               // kg, calibrated range
  double residual_sd = not_given;                                                  // m
  std::string notes;

  // Height for a mass in the silo; throws ConfigError outside the calibrated range unless
  // allow_extrapolation.
  double height(double mass_in_silo, bool allow_extrapolation = false) const;
};

using Record = std::variant<LoadCell, GrainMass, MassHeight>;

// Reads one record; throws InputError naming the file (and the line, for TOML syntax errors) and
// the offending key when it is malformed or incomplete.
Record read(const std::filesystem::path& path);
LoadCell read_load_cell(const std::filesystem::path& path);
GrainMass read_grain_mass(const std::filesystem::path& path);
MassHeight read_mass_height(const std::filesystem::path& path);

// Writes atomically (temporary file, rename).
void write(const std::filesystem::path& path, const Record& record);

// The citation of a record inside a results file's metadata.
results::CalibrationRef to_ref(const Record& record, const std::filesystem::path& file = {});

}  // namespace silo::calibration_record
