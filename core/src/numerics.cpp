#include "silo/core/numerics.hpp"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_fit.h>
#include <gsl/gsl_multifit.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <string>

#include "silo/core/error.hpp"

namespace silo::numerics {
namespace {

// GSL's default handler aborts; report through the return codes instead.
struct GslHandlerOff {
  gsl_error_handler_t* previous = gsl_set_error_handler_off();
  ~GslHandlerOff() { gsl_set_error_handler(previous); }
  GslHandlerOff() = default;
  GslHandlerOff(const GslHandlerOff&) = delete;
  GslHandlerOff& operator=(const GslHandlerOff&) = delete;
};

struct MatrixDeleter {
  void operator()(gsl_matrix* m) const { gsl_matrix_free(m); }
};
struct VectorDeleter {
  void operator()(gsl_vector* v) const { gsl_vector_free(v); }
};
struct WorkspaceDeleter {
  void operator()(gsl_multifit_linear_workspace* w) const { gsl_multifit_linear_free(w); }
};

double binomial(int n, int k) {
  double r = 1.0;
  for (int i = 1; i <= k; ++i) r = r * (n - k + i) / i;
  return r;
}

}  // namespace

LineFit fit_line(std::span<const double> x, std::span<const double> y) {
  if (x.size() != y.size() || x.size() < 3)
    throw NumericalError("straight-line fit needs at least 3 points to estimate its uncertainty");
  GslHandlerOff guard;
  LineFit f;
  f.n = static_cast<int>(x.size());
  const int status = gsl_fit_linear(x.data(), 1, y.data(), 1, x.size(), &f.intercept, &f.slope, &f.var_intercept,
                                    &f.cov_intercept_slope, &f.var_slope, &f.sum_sq);
  if (status != GSL_SUCCESS || !std::isfinite(f.slope) || !std::isfinite(f.var_slope))
    throw NumericalError(std::string("straight-line fit failed: ") + gsl_strerror(status));
  return f;
}

PolynomialFit fit_polynomial(std::span<const double> x, std::span<const double> y, int degree) {
  if (degree < 0) throw NumericalError("polynomial fit: negative degree " + std::to_string(degree));
  const std::size_t p = static_cast<std::size_t>(degree) + 1;
  if (x.size() != y.size() || x.size() < p)
    throw NumericalError("polynomial fit of degree " + std::to_string(degree) + " needs at least " + std::to_string(p) +
                         " points");
  const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
  const double centre = 0.5 * (*lo + *hi);
  const double half = p == 1 ? 1.0 : 0.5 * (*hi - *lo);
  if (!(half > 0.0)) throw NumericalError("polynomial fit: all abscissae are equal");

  GslHandlerOff guard;
  const std::size_t n = x.size();
  std::unique_ptr<gsl_matrix, MatrixDeleter> X(gsl_matrix_alloc(n, p));
  std::unique_ptr<gsl_vector, VectorDeleter> Y(gsl_vector_alloc(n));
  std::unique_ptr<gsl_vector, VectorDeleter> A(gsl_vector_alloc(p));
  std::unique_ptr<gsl_matrix, MatrixDeleter> CA(gsl_matrix_alloc(p, p));
  std::unique_ptr<gsl_multifit_linear_workspace, WorkspaceDeleter> work(gsl_multifit_linear_alloc(n, p));
  for (std::size_t i = 0; i < n; ++i) {
    const double u = (x[i] - centre) / half;
    double power = 1.0;
    for (std::size_t k = 0; k < p; ++k, power *= u) gsl_matrix_set(X.get(), i, k, power);
    gsl_vector_set(Y.get(), i, y[i]);
  }
  PolynomialFit f;
  f.n = static_cast<int>(n);
  const int status = gsl_multifit_linear(X.get(), Y.get(), A.get(), CA.get(), &f.chi_sq, work.get());
  if (status != GSL_SUCCESS) throw NumericalError(std::string("polynomial fit failed: ") + gsl_strerror(status));

  // c_j = sum_k a_k * d^k [u^k]_{x^j}, u = (x - centre)/half: T_jk = binom(k,j) (-centre)^(k-j) / half^k.
  std::vector<double> T(p * p, 0.0);
  for (std::size_t k = 0; k < p; ++k)
    for (std::size_t j = 0; j <= k; ++j)
      T[j * p + k] = binomial(static_cast<int>(k), static_cast<int>(j)) *
                     std::pow(-centre, static_cast<double>(k - j)) / std::pow(half, static_cast<double>(k));
  f.coefficients.assign(p, 0.0);
  for (std::size_t j = 0; j < p; ++j)
    for (std::size_t k = 0; k < p; ++k) f.coefficients[j] += T[j * p + k] * gsl_vector_get(A.get(), k);
  // C = T CA T^T; with no degree of freedom left the scatter says nothing about the errors.
  f.covariance.assign(p * p, std::numeric_limits<double>::quiet_NaN());
  if (n > p) {
    std::vector<double> TC(p * p, 0.0);
    for (std::size_t i = 0; i < p; ++i)
      for (std::size_t k = 0; k < p; ++k)
        for (std::size_t l = 0; l < p; ++l) TC[i * p + k] += T[i * p + l] * gsl_matrix_get(CA.get(), l, k);
    std::fill(f.covariance.begin(), f.covariance.end(), 0.0);
    for (std::size_t i = 0; i < p; ++i)
      for (std::size_t j = 0; j < p; ++j)
        for (std::size_t k = 0; k < p; ++k) f.covariance[i * p + j] += TC[i * p + k] * T[j * p + k];
  }
  for (double c : f.coefficients)
    if (!std::isfinite(c)) throw NumericalError("polynomial fit produced a non-finite coefficient");
  return f;
}

double polynomial_value(std::span<const double> coefficients, double x) {
  double v = 0;
  for (std::size_t k = coefficients.size(); k-- > 0;) v = v * x + coefficients[k];
  return v;
}

double median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto half = static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), values.begin() + half, values.end());
  const double upper = values[static_cast<std::size_t>(half)];
  if (values.size() % 2 == 1) return upper;
  // The lower middle is the largest of the values before the upper one.
  return 0.5 * (*std::max_element(values.begin(), values.begin() + half) + upper);
}

MeanSpread mean_spread(std::span<const double> values) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  MeanSpread r;
  r.n = values.size();
  if (r.n == 0) return {nan, nan, nan, 0};
  double sum = 0;
  for (double v : values) sum += v;
  r.mean = sum / static_cast<double>(r.n);
  if (r.n < 2) {
    r.sd = r.sem = nan;
    return r;
  }
  double ss = 0;
  for (double v : values) ss += (v - r.mean) * (v - r.mean);
  r.sd = std::sqrt(ss / static_cast<double>(r.n - 1));
  r.sem = r.sd / std::sqrt(static_cast<double>(r.n));
  return r;
}

double interpolate(std::span<const double> x, std::span<const double> y, double at, Outside outside) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (x.size() < 2 || x.size() != y.size() || std::isnan(at)) return nan;
  if (at < x.front() || at > x.back()) {
    if (outside == Outside::nan) return nan;
    return at < x.front() ? y.front() : y.back();
  }
  const auto it = std::upper_bound(x.begin(), x.end(), at);
  const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(it - x.begin()), x.size() - 1);
  const double x0 = x[k - 1], x1 = x[k];
  return x1 > x0 ? y[k - 1] + (y[k] - y[k - 1]) * (at - x0) / (x1 - x0) : y[k];
}

double interpolate_forward(std::span<const double> x, std::span<const double> y, double at, std::size_t& segment) {
  if (at <= x.front()) return y.front();
  if (at >= x.back()) return y.back();
  if (segment + 1 >= x.size() || x[segment] > at) segment = 0;
  while (segment + 2 < x.size() && x[segment + 1] <= at) ++segment;
  const double u = (at - x[segment]) / (x[segment + 1] - x[segment]);
  return y[segment] + u * (y[segment + 1] - y[segment]);
}

double cross_section_area(double diameter) { return std::numbers::pi * diameter * diameter / 4.0; }

double mass_per_height(double particle_density, double packing_fraction, double diameter) {
  return particle_density * packing_fraction * cross_section_area(diameter);
}

}  // namespace silo::numerics
