#pragma once
// Unit grain mass from weighings of N grains each (N = 200 in the paper): the mean mass per grain
// and its standard error, used to express the flow rate in grains/s (docs/calibration.md).
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "silo/core/calibration_record.hpp"

namespace silo::calibration {

struct GrainMassOptions {
  std::string id;        // record identity; required
  std::string date;      // ISO 8601; today (UTC) when empty
  std::string material;  // e.g. "hydrogel", "glass"
  int grains_per_weighing = 200;
  // Standard uncertainty of one weighing (kg), e.g. the balance's repeatability. Used for the
  // standard error when there is a single weighing; with several, the scatter of the weighings is
  // used (it already contains the balance noise).
  double balance_sigma = not_given;
  std::string notes;

  std::optional<std::string> validate() const;
};

struct GrainMassResult {
  calibration_record::GrainMass record;
  std::vector<double> weighings;      // kg, as given
  double weighing_sd = not_given;     // kg, sample standard deviation of the weighings (>= 2)
  std::vector<std::string> warnings;  // single weighing, implausible grain mass, outliers
};

// mass = mean(w) / N; sem = sd(w) / sqrt(k) / N for k >= 2 weighings, balance_sigma / N for one.
// Refuses (InputError) no weighing and non-positive or non-finite weighings.
GrainMassResult estimate_grain_mass(std::span<const double> weighings_kg, const GrainMassOptions& options);

}  // namespace silo::calibration
