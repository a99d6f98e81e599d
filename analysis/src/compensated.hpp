#pragma once
// Neumaier's compensated sum: the running sums of the box filters and the integrals over hours of
// 1 kHz data would otherwise drift by ~n * eps * |x|.
#include <cmath>

namespace silo::analysis::detail {

struct CompensatedSum {
  double sum = 0, compensation = 0;
  void add(double v) {
    const double t = sum + v;
    if (std::fabs(sum) >= std::fabs(v))
      compensation += (sum - t) + v;
    else
      compensation += (v - t) + sum;
    sum = t;
  }
  double value() const { return sum + compensation; }
};

}  // namespace silo::analysis::detail
