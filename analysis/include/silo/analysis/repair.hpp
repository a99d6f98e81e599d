#pragma once
// Cleaning a recording before smoothing: every repair is logged as a results::Event, anything
// that cannot be repaired honestly is an InputError naming the sample (docs/analysis.md).
#include <optional>
#include <string>
#include <vector>

#include "silo/core/results.hpp"

namespace silo::analysis {

struct RepairOptions {
  double gap_factor = 1.5;  // an interval > gap_factor * median interval is a gap
  double max_gap_s = 0.25;  // longer gaps (or NaN runs) are an error, not interpolated
  std::optional<std::string> validate() const;
};

// Channels sampled together at `time`. After repair(): time strictly increasing and nearly
// regular (gaps refilled at the median interval), no NaN value; `gap` marks refilled samples.
struct Recording {
  std::vector<double> time;
  std::vector<std::vector<double>> channels;
  std::vector<std::string> names;  // for messages
  std::vector<bool> gap;           // filled by repair()
  double interval = 0;             // median sample interval (s), filled by repair()
};

// Repairs, each logged as an Event:
//   "duplicate_time"   consecutive frames with the same time stamp: the later ones are dropped;
//   "nan_value"        non-finite values: linearly interpolated from the neighbours, flagged gap;
//   "gap_interpolated" missing frames: refilled at the median interval by linear interpolation.
// Errors (InputError): mismatched lengths, a non-finite time, time running backwards, a gap or
// NaN run longer than max_gap_s, fewer than 3 samples.
std::vector<results::Event> repair(Recording& rec, const RepairOptions& options = {});

}  // namespace silo::analysis
