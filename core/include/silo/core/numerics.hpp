#pragma once
// The small numerics every module shares, once each: linear least squares (a line, a polynomial),
// the median, linear interpolation, and the mass per height of a packed column. Linear least
// squares go through GSL; both fits estimate the residual variance from the scatter of the points,
// s^2 = chi^2 / (n - p), and scale the parameter covariance by it (no external weights).
#include <cstddef>
#include <span>
#include <vector>

namespace silo::numerics {

// y = intercept + slope * x (gsl_fit_linear). Throws NumericalError with fewer than 3 points.
struct LineFit {
  double intercept = 0.0, slope = 0.0;
  double var_intercept = 0.0, cov_intercept_slope = 0.0, var_slope = 0.0;
  double sum_sq = 0.0;  // sum of squared residuals
  int n = 0;
};
LineFit fit_line(std::span<const double> x, std::span<const double> y);

// y = sum_k c_k x^k, k = 0..degree (gsl_multifit_linear). The fit is done in the scaled variable
// u = (x - centre) / half_width, which keeps the design matrix well conditioned, and mapped back to
// powers of x exactly (coefficients and covariance). Needs degree + 1 points of distinct x; with
// exactly degree + 1 the curve interpolates them and the covariance is NaN. Throws NumericalError.
struct PolynomialFit {
  std::vector<double> coefficients;  // c_0 .. c_degree in powers of x
  std::vector<double> covariance;    // (degree+1)^2, row-major
  double chi_sq = 0.0;
  int n = 0;
};
PolynomialFit fit_polynomial(std::span<const double> x, std::span<const double> y, int degree);

// sum_k c_k x^k (Horner).
double polynomial_value(std::span<const double> coefficients, double x);

// The median: the middle value, the mean of the two middle ones for an even count. NaN when empty.
double median(std::vector<double> values);

// Mean, sample standard deviation (n - 1 in the denominator) and standard error of the mean
// sd / sqrt(n) of repeated values, two-pass. sd and sem are NaN below two values, mean below one.
struct MeanSpread {
  double mean = 0, sd = 0, sem = 0;
  std::size_t n = 0;
};
MeanSpread mean_spread(std::span<const double> values);

// Linear interpolation of y(x) at `at` on a non-decreasing abscissa x (at least two points; equal
// abscissae take the later value). Outside [x.front(), x.back()]: the end values (hold) or NaN.
enum class Outside { hold, nan };
double interpolate(std::span<const double> x, std::span<const double> y, double at, Outside outside = Outside::hold);

// The same for abscissae visited in increasing order (a 1 kHz playback): `segment` is the segment of
// the previous call, so the search is amortised O(1). Holds the end values outside.
double interpolate_forward(std::span<const double> x, std::span<const double> y, double at, std::size_t& segment);

// pi D^2 / 4: the cross-section of a cylinder of diameter D.
double cross_section_area(double diameter);

// Mass per height (kg/m) of a column of grains of density rho_p at packing fraction phi filling a
// cylinder of diameter D: rho_p phi pi D^2 / 4. Its weight W(D_silo) = mass_per_height(...) g D.
double mass_per_height(double particle_density, double packing_fraction, double diameter);

}  // namespace silo::numerics
