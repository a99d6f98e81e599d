#include "detail/fit.hpp"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_fit.h>
#include <gsl/gsl_multifit.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "silo/core/error.hpp"

namespace silo::calibration::detail {
namespace {

// GSL's default handler aborts; report through the return codes instead.
struct GslHandlerOff {
  gsl_error_handler_t* previous = gsl_set_error_handler_off();
  ~GslHandlerOff() { gsl_set_error_handler(previous); }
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
  const std::size_t p = static_cast<std::size_t>(degree) + 1;
  if (x.size() != y.size() || x.size() <= p)
    throw NumericalError("polynomial fit of degree " + std::to_string(degree) + " needs at least " +
                         std::to_string(p + 1) + " points to estimate its uncertainty");
  const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
  const double centre = 0.5 * (*lo + *hi);
  const double half = 0.5 * (*hi - *lo);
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
  // C = T CA T^T
  std::vector<double> TC(p * p, 0.0);
  for (std::size_t i = 0; i < p; ++i)
    for (std::size_t k = 0; k < p; ++k)
      for (std::size_t l = 0; l < p; ++l) TC[i * p + k] += T[i * p + l] * gsl_matrix_get(CA.get(), l, k);
  f.covariance.assign(p * p, 0.0);
  for (std::size_t i = 0; i < p; ++i)
    for (std::size_t j = 0; j < p; ++j)
      for (std::size_t k = 0; k < p; ++k) f.covariance[i * p + j] += TC[i * p + k] * T[j * p + k];
  for (double c : f.coefficients)
    if (!std::isfinite(c)) throw NumericalError("polynomial fit produced a non-finite coefficient");
  return f;
}

}  // namespace silo::calibration::detail
