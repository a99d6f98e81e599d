#pragma once
// Internals shared by dem_fit.cpp and dem_fit_run.cpp.
#include <ceres/ceres.h>

#include <string>
#include <vector>

#include "silo/dem_fit/dem_fit.hpp"
#include "silo/dem_fit/detail/surrogate.hpp"

namespace silo::dem_fit::detail {

// Whether a parameter can take this value at all: Y_m > 0, e_n in (0, 1), mu >= 0 (a bound's or a
// prior's; bounds narrow it further).
bool admissible_value(const std::string& name, double value);

results::Termination termination_of(const ceres::Solver::Summary& s);

// Solves within [lower, upper], then the covariance scaled by max(min_scale, 2 cost / (N - p)).
CoordinateFit solve_bounded(ceres::Problem& problem, std::vector<double>& x, const std::vector<double>& lower,
                            const std::vector<double>& upper, int max_iterations, int num_residuals,
                            ceres::IterationCallback* callback, double min_scale = 0.0);

}  // namespace silo::dem_fit::detail
