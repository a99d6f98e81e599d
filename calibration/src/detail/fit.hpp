#pragma once
// Linear least squares through GSL. Both fits estimate the residual variance from the scatter of the
// points, s^2 = chi^2 / (n - p), and scale the parameter covariance by it (no external weights).
#include <span>
#include <vector>

namespace silo::calibration::detail {

// y = intercept + slope * x (gsl_fit_linear).
struct LineFit {
  double intercept = 0.0, slope = 0.0;
  double var_intercept = 0.0, cov_intercept_slope = 0.0, var_slope = 0.0;
  double sum_sq = 0.0;  // sum of squared residuals
  int n = 0;
};
LineFit fit_line(std::span<const double> x, std::span<const double> y);

// y = sum_k c_k x^k, k = 0..degree (gsl_multifit_linear). The fit is done in the scaled variable
// u = (x - centre) / half_width, which keeps the design matrix well conditioned, and mapped back to
// powers of x exactly (coefficients and covariance).
struct PolynomialFit {
  std::vector<double> coefficients;  // c_0 .. c_degree in powers of x
  std::vector<double> covariance;    // (degree+1)^2, row-major
  double chi_sq = 0.0;
  int n = 0;
};
PolynomialFit fit_polynomial(std::span<const double> x, std::span<const double> y, int degree);

}  // namespace silo::calibration::detail
