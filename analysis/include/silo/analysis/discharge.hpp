#pragma once
// The paper's processing chain: smooth the discharged mass and the basal force with a Bartlett
// window, differentiate the smoothed mass against the (equally smoothed) actual sample times,
// smooth again -> Q (kg/s and grains/s); fill height from the mass in the silo; F_b / W(D_silo); start and end of
// discharge.
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "silo/analysis/fill_height.hpp"
#include "silo/analysis/repair.hpp"
#include "silo/analysis/smoothing.hpp"
#include "silo/core/calibration_record.hpp"
#include "silo/core/results.hpp"

namespace silo::analysis {

// dy/dt on the actual (possibly irregular) sample times: the second-order three-point formula
// for unequal spacing inside, one-sided first differences at the two ends.
std::vector<double> derivative(std::span<const double> time, std::span<const double> y);

struct DischargeOptions {
  SmoothingOptions smoothing;
  RepairOptions repair;
  double unit_grain_mass = not_given;  // kg; flow_rate_grains is written when given
  double unit_grain_mass_sem = not_given;
  std::optional<calibration_record::MassHeight> mass_height;  // fill height, W(D_silo)
  double silo_diameter = not_given;                           // m, for W(D_silo) when the record does not carry it
  double initial_mass = not_given;  // kg in the silo at the start; default: the total discharged
  // The load-cell records, when given, add _err columns (1 sigma from the calibration fit): the
  // mass offset cancels in the tared mass and in Q, so only the gain error counts there.
  std::optional<calibration_record::LoadCell> mass_cell, force_cell;
  std::optional<std::string> validate() const;
};

struct DischargeResult {
  results::Table table;                                 // the /discharge columns (names.hpp)
  std::vector<results::Event> events;                   // repairs and the detected start and end
  results::Attributes extra;                            // smoothing definition, start/end, W(D_silo), tare, ...
  double start_time = not_given, end_time = not_given;  // s
  double tare = 0;                                      // kg, discharged-mass reading before the start
  double total_discharged = not_given;                  // kg
  double column_weight = not_given;                     // W(D_silo), N
};

// `mass` (kg) and optionally `force` (N, may be empty) sampled at `time` (s), calibrated values.
DischargeResult analyze_discharge(std::span<const double> time, std::span<const double> mass,
                                  std::span<const double> force, const DischargeOptions& options);

// Start and end of the discharge from a smoothed, tared mass (noise_sd: 1-sigma noise of that
// smoothed mass). Throws NumericalError if the mass never rises clearly above the noise.
struct DischargeWindow {
  std::size_t start_index = 0, end_index = 0;  // first sample >= start, last sample <= end
  double start_time = 0, end_time = 0;         // s, from line fits to the rise (sub-sample)
  double baseline = 0, plateau = 0;            // kg, before the start and after the end
};
DischargeWindow detect_discharge(std::span<const double> time, std::span<const double> smoothed_mass, double noise_sd);

// Rows of a /discharge table (a run, a DEM run, an average) that are not part of the discharge:
// flagged flag_before_start or flag_after_end, or later (by the time column, else the row order)
// than the last row whose flow rate exceeds `fraction` of its maximum. After the flow has stopped,
// h no longer follows the discharged mass (a DEM run keeps sampling the top of the grains left, in
// partly empty bins), so fits over an h range and curves against h leave these rows out.
std::vector<bool> outside_discharge(const results::Table& discharge, double fraction = 0.05);

// The span of a table's time column over its finite values (an average on an h grid runs
// backwards in time); NaN without a time column or finite times.
double time_span(const results::Table& table);

// A quick look at a flow-rate column that has no steady-flow fit (silo info): the median of Q over
// the middle half of the samples where Q exceeds 10 % of its maximum. NaN below 4 such samples.
// The analysis' own metric is steady_flow_rate (fits.hpp), over a range of fill heights.
double median_flowing_rate(std::span<const double> flow_rate);

}  // namespace silo::analysis
