#include "silo/core/time_series.hpp"

#include <algorithm>
#include <cmath>

#include "silo/core/numerics.hpp"

namespace silo {

std::optional<std::string> TimeSeries::problem() const {
  const std::string what = name.empty() ? std::string("time series") : "'" + name + "'";
  if (time.size() != values.size())
    return what + ": " + std::to_string(time.size()) + " sample times for " + std::to_string(values.size()) + " values";
  for (std::size_t i = 0; i < time.size(); ++i) {
    if (!std::isfinite(time[i])) return what + ": sample time " + std::to_string(i) + " is not finite";
    if (i > 0 && !(time[i] > time[i - 1]))
      return what + ": sample times not increasing at sample " + std::to_string(i) +
             " (t = " + std::to_string(time[i]) + " s)";
  }
  return std::nullopt;
}

double TimeSeries::median_interval() const {
  if (time.size() < 2) return 0;
  std::vector<double> dt(time.size() - 1);
  for (std::size_t i = 1; i < time.size(); ++i) dt[i - 1] = time[i] - time[i - 1];
  return numerics::median(std::move(dt));
}

}  // namespace silo
