#include "silo/calibration/grain_mass.hpp"

#include <algorithm>
#include <cmath>

#include "detail/csv.hpp"
#include "silo/calibration/load_cell.hpp"  // today_utc
#include "silo/core/error.hpp"
#include "silo/core/numerics.hpp"

namespace silo::calibration {
namespace {
std::string fmt(double x) { return detail::number_text(x); }
}  // namespace

std::optional<std::string> GrainMassOptions::validate() const {
  if (id.empty()) return "the grain-mass record needs an id (e.g. hydrogel-2026-12-13)";
  if (grains_per_weighing < 1) return "the number of grains per weighing must be >= 1";
  if (is_given(balance_sigma) && !(balance_sigma >= 0.0)) return "the balance sigma must be >= 0 kg";
  return std::nullopt;
}

GrainMassResult estimate_grain_mass(std::span<const double> weighings_kg, const GrainMassOptions& options) {
  if (auto err = options.validate()) throw ConfigError(*err);
  if (weighings_kg.empty()) throw InputError("grain mass: no weighing given");
  for (std::size_t i = 0; i < weighings_kg.size(); ++i)
    if (!std::isfinite(weighings_kg[i]) || !(weighings_kg[i] > 0.0))
      throw InputError("grain mass: weighing " + std::to_string(i + 1) + " is " + fmt(weighings_kg[i]) +
                       " kg: a weighing must be a positive mass");

  GrainMassResult out;
  out.weighings.assign(weighings_kg.begin(), weighings_kg.end());
  const double k = static_cast<double>(weighings_kg.size());
  const double n = static_cast<double>(options.grains_per_weighing);
  double mean = 0.0;
  for (double w : weighings_kg) mean += w;
  mean /= k;

  auto& r = out.record;
  r.id = options.id;
  r.date = options.date.empty() ? today_utc() : options.date;
  r.material = options.material;
  r.grains_per_weighing = options.grains_per_weighing;
  r.weighings = static_cast<int>(weighings_kg.size());
  r.mass = mean / n;
  if (weighings_kg.size() >= 2) {
    double ss = 0.0;
    for (double w : weighings_kg) ss += (w - mean) * (w - mean);
    out.weighing_sd = std::sqrt(ss / (k - 1.0));
    r.sem = out.weighing_sd / std::sqrt(k) / n;
    if (weighings_kg.size() == 2)
      out.warnings.push_back("two weighings: their scatter is a poor estimate of the uncertainty (take three or more)");
    // A weighing more than 3 % from the median: grains miscounted (6 in 200), or another batch.
    const double median = numerics::median({weighings_kg.begin(), weighings_kg.end()});
    for (std::size_t i = 0; i < weighings_kg.size(); ++i)
      if (std::abs(weighings_kg[i] - median) > 0.03 * median)
        out.warnings.push_back("weighing " + std::to_string(i + 1) + " (" + fmt(weighings_kg[i]) +
                               " kg) differs from the median by " + fmt(100.0 * (weighings_kg[i] - median) / median) +
                               " %");
  } else if (is_given(options.balance_sigma)) {
    r.sem = options.balance_sigma / n;
    out.warnings.push_back(
        "single weighing: the standard error is the balance sigma only (grain-to-grain "
        "variation between samples is not measured)");
  } else {
    r.sem = not_given;
    out.warnings.push_back("single weighing and no balance sigma: the standard error is not known");
  }
  // Grains in these silos weigh milligrams to a few grams; kilograms per grain means grams were given.
  if (r.mass > 0.01)
    out.warnings.push_back("the mass per grain is " + fmt(r.mass * 1e3) + " g: are the weighings in kg?");
  r.notes = options.notes;
  if (!r.notes.empty()) r.notes += "; ";
  r.notes += std::to_string(r.weighings) + " weighing(s) of " + std::to_string(options.grains_per_weighing) + " grains";
  return out;
}

}  // namespace silo::calibration
