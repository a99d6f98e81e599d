#pragma once
// Averages of repeated runs (the paper averages 4 or 10) on a common grid of fill height or time.
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "silo/core/results.hpp"

namespace silo::analysis {

enum class Grid { fill_height, time };

struct AverageOptions {
  Grid grid = Grid::fill_height;
  std::size_t points = 1000;  // grid points over the range every run covers
  // Runs of different material, grains or silo (mixed_runs) are refused unless this is set; the
  // average then names what differs in its metadata (extra average_mixed).
  bool allow_mixed = false;
  std::optional<std::string> validate() const;
};

// Where the metadata of two runs differ in material, grains (d, polydispersity, rho_p, Y_m, nu,
// e_n, mu) or silo (D_silo, D): one line per field, "field: A against B". Numbers differ beyond
// 1 % of the larger; a field given in only one run is not a difference.
std::vector<std::string> metadata_differences(const results::Metadata& a, const results::Metadata& b);

// Every /discharge column all runs share (except flags and uncertainty columns) is interpolated
// (GSL, linear) onto the grid and averaged: <x>, x_std (n - 1 in the denominator), x_sem =
// x_std / sqrt(n). Grid h: only samples of the discharge itself (start..end flags), h
// decreasing in time; grid t: time since the detected start (metadata extra discharge_start).
// The time column always counts from each run's start.
// The result has source "average" and derived_from = the runs' ids (or `labels` where empty).
// Throws InputError for fewer than two runs, a run without /discharge or without the grid
// column, runs whose ranges do not overlap, and (without allow_mixed) runs whose
// metadata_differences are not empty, naming the field and the two runs.
results::Run average_runs(const std::vector<results::Run>& runs, const std::vector<std::string>& labels,
                          const AverageOptions& options = {});

}  // namespace silo::analysis
