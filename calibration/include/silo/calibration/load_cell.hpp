#pragma once
// Load-cell calibration: known masses on the cell (loading and unloading, repeated), the raw counts
// at each, and a straight line counts -> newtons (basal force) or kilograms (discharge scale) fitted
// by least squares, with its uncertainty, residuals, nonlinearity and hysteresis (docs/calibration.md).
//
// The points come from a CSV, from a LoadCellPoints list built by the caller, or live from the rig
// through silo::acquisition's sources (live_load_cell.hpp: read_live_points).
#include <filesystem>
#include <istream>
#include <optional>
#include <string>
#include <vector>

#include "silo/core/calibration_record.hpp"

namespace silo::calibration {

enum class Direction { unknown, loading, unloading };
const char* to_string(Direction d);

// One calibration reading: a known mass on the cell and the raw reading.
struct LoadCellPoint {
  double mass = 0.0;    // kg placed on the cell
  double counts = 0.0;  // raw ADC counts (mean of the reading)
  Direction direction = Direction::unknown;
  int line = 0;  // line in the CSV file (0 when not from a file)
};

struct LoadCellReadOptions {
  // Negative masses are refused: the cells here are loaded in compression only, and a negative mass
  // in a calibration sheet is almost always a sign error or a tare written into the mass column.
  bool allow_negative_masses = false;
  // Rows with an empty mass or counts cell (a reading that was not taken) are refused, naming the
  // line. With this set they are dropped with a warning instead.
  bool skip_incomplete_rows = false;
};

struct LoadCellPoints {
  std::string source;  // file name, for messages and the record notes
  std::vector<LoadCellPoint> points;
  std::vector<std::string> warnings;  // rows dropped, directions inferred, duplicates
};

// Reads the CSV layout of docs/calibration.md: a header naming the columns mass_kg, counts and
// optionally direction (loading|unloading|up|down) and note, in any order; '#' comments and blank
// lines are skipped. Without a direction column the direction is inferred from the order of the
// rows (a mass larger than the previous one is loading, smaller is unloading, equal keeps the
// previous direction). Throws InputError naming the file and line for a bad cell.
LoadCellPoints read_load_cell_csv(const std::filesystem::path& path, const LoadCellReadOptions& options = {});
LoadCellPoints parse_load_cell_csv(std::istream& in, const std::string& source,
                                   const LoadCellReadOptions& options = {});

struct LoadCellFitOptions {
  std::string id;            // record identity; required
  std::string channel;       // "basal_force" (fit in N) or "discharged_mass" (fit in kg); required
  std::string date;          // ISO 8601; today (UTC) when empty
  double gravity = 9.80665;  // m/s^2 used to turn the calibration masses into forces (basal_force)
  // Warn when the nonlinearity or the hysteresis exceeds this (% of full scale).
  double warn_nonlinearity_pct_fs = 0.1;
  double warn_hysteresis_pct_fs = 0.1;
  std::string notes;

  std::optional<std::string> validate() const;
};

// Deviation of the readings at one calibrated mass from the fitted line.
struct LoadLevel {
  double mass = 0.0;  // kg
  double load = 0.0;  // the known value in the record's unit (N or kg)
  int points = 0;
  double mean_deviation = 0.0;                      // mean of (indicated - known) over all readings at this mass
  double loading_mean = 0.0, unloading_mean = 0.0;  // per direction, NaN when none
};

struct LoadCellFit {
  calibration_record::LoadCell record;  // the line, its uncertainty, nonlinearity, hysteresis, identity
  std::vector<LoadCellPoint> points;    // the points used
  std::vector<double> residuals;        // indicated - known per point, in the record's unit
  std::vector<LoadLevel> levels;        // per distinct mass, ascending
  double zero_counts = 0.0;             // counts at which the line reads zero (-offset/gain)
  double zero_return = 0.0;             // spread (max - min) of the zero-load readings, record unit; NaN if < 2
  std::vector<std::string> warnings;    // reading warnings plus nonlinearity / hysteresis / zero drift
  std::string termination;              // how the fit ended (a linear fit has a closed form)
};

// Fits value = gain * counts + offset, value = mass * g (basal_force) or mass (discharged_mass).
// Points of unknown direction count as loading for the hysteresis.
// Refuses (InputError) fewer than two distinct masses, fewer than three points (no degree of freedom
// left for the uncertainty) and counts that do not change with the load.
LoadCellFit fit_load_cell(const LoadCellPoints& points, const LoadCellFitOptions& options);

// Re-zeroes a calibration to a new no-load reading (tare): the gain is kept, the offset becomes
// -gain * zero_counts, and its uncertainty and covariance with the gain follow (zero_counts_sigma is
// the standard error of the tare reading, in counts).
calibration_record::LoadCell tare(const calibration_record::LoadCell& cell, double zero_counts,
                                  double zero_counts_sigma = 0.0);

// Today's date in UTC, ISO 8601 (YYYY-MM-DD), for records written without an explicit date.
std::string today_utc();

}  // namespace silo::calibration
