#pragma once
// From a results file's /raw recording to its /discharge table: calibration of counts, the
// processing chain of discharge.hpp, metadata and events. What `silo analyze` runs.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "silo/analysis/discharge.hpp"
#include "silo/core/calibration_record.hpp"
#include "silo/core/results.hpp"

namespace silo::analysis {

struct AnalyzeOptions {
  DischargeOptions discharge;  // unit grain mass / mass-height here override the run's metadata
  // Calibration records with the files they came from (cited in the output's metadata). Load
  // cells are matched to raw channels by their `channel`.
  std::vector<std::pair<calibration_record::Record, std::filesystem::path>> calibrations;
  bool keep_raw = true;  // copy /raw into the output
};

// Throws InputError when /raw is missing, a channel is missing or uncalibrated without a record.
results::Run analyze_run(const results::Run& input, const AnalyzeOptions& options);

}  // namespace silo::analysis
