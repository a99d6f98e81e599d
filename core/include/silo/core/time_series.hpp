#pragma once
// A sampled signal: values at (possibly irregular) sample times, with a name and a unit.
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace silo {

struct TimeSeries {
  std::string name;
  std::string unit;
  std::vector<double> time;    // s, strictly increasing once validated
  std::vector<double> values;  // in `unit`
  double nominal_rate_hz = 0;  // 0 when unknown

  std::size_t size() const { return values.size(); }
  bool empty() const { return values.empty(); }
  double duration() const { return time.empty() ? 0.0 : time.back() - time.front(); }

  // The first problem that makes this series unusable for analysis (size mismatch, NaN time,
  // non-increasing time), or nothing. `what` names the series in the message.
  std::optional<std::string> problem() const;

  // Median sample interval (s); robust against gaps. 0 for fewer than two samples.
  double median_interval() const;
};

}  // namespace silo
