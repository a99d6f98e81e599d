#include "silo/analysis/cg/kernel.hpp"

#include <gsl/gsl_integration.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "silo/core/error.hpp"

namespace silo::analysis::cg {

namespace {

constexpr double pi = std::numbers::pi;

// Polynomial in y by Horner, coefficients from the constant term up.
template <std::size_t N>
double horner(const double (&c)[N], double y) {
  double s = c[N - 1];
  for (std::size_t k = N - 1; k-- > 0;) s = s * y + c[k];
  return s;
}

// Abramowitz & Stegun 9.8.1-9.8.4.
constexpr double i0_small[] = {1.0, 3.5156229, 3.0899424, 1.2067492, 0.2659732, 0.0360768, 0.0045813};
constexpr double i0_large[] = {0.39894228,  0.01328592, 0.00225319,  -0.00157565, 0.00916281,
                               -0.02057706, 0.02635537, -0.01647633, 0.00392377};
constexpr double i1_small[] = {0.5, 0.87890594, 0.51498869, 0.15084934, 0.02658733, 0.00301532, 0.00032411};
constexpr double i1_large[] = {0.39894228, -0.03988024, -0.00362018, 0.00163801, -0.01031555,
                               0.02282967, -0.02895312, 0.01787654,  -0.00420059};

}  // namespace

ScaledBessel bessel_i012_scaled(double x) {
  ScaledBessel b{};
  if (x < 3.75) {
    const double t2 = (x / 3.75) * (x / 3.75);
    const double e = std::exp(-x);
    const double i0 = horner(i0_small, t2);
    const double i1_over_x = horner(i1_small, t2);
    b.i0 = e * i0;
    b.i1 = e * x * i1_over_x;
    b.i2 = e * (i0 - 2.0 * i1_over_x);  // I2 = I0 - (2/x) I1
  } else {
    const double y = 3.75 / x;
    const double s = 1.0 / std::sqrt(x);
    b.i0 = s * horner(i0_large, y);
    b.i1 = s * horner(i1_large, y);
    b.i2 = b.i0 - 2.0 * b.i1 / x;
  }
  return b;
}

double bessel_i0_scaled(double x) { return bessel_i012_scaled(x).i0; }
double bessel_i1_scaled(double x) { return bessel_i012_scaled(x).i1; }

Quadrature gauss_legendre_unit(int points) {
  if (points < 1) throw ConfigError("Gauss-Legendre quadrature needs at least one point");
  Quadrature q;
  gsl_integration_glfixed_table* t = gsl_integration_glfixed_table_alloc(static_cast<std::size_t>(points));
  for (std::size_t k = 0; k < static_cast<std::size_t>(points); ++k) {
    double x = 0, wk = 0;
    gsl_integration_glfixed_point(0.0, 1.0, k, &x, &wk, t);
    q.nodes.push_back(x);
    q.weights.push_back(wk);
  }
  gsl_integration_glfixed_table_free(t);
  return q;
}

GaussianKernel::GaussianKernel(double width, double cutoff) : w_(width), c_(cutoff) {
  if (!(width > 0) || !std::isfinite(width))
    throw ConfigError("coarse-graining width must be positive (got " + std::to_string(width) + ")");
  if (!(cutoff > 0) || !std::isfinite(cutoff))
    throw ConfigError("coarse-graining cutoff must be positive (got " + std::to_string(cutoff) + ")");
  c2_ = c_ * c_;
  inv_2w2_ = 1.0 / (2 * w_ * w_);
  // Integral of exp(-r^2/2w^2) over the ball |x| < c.
  const double x = c_ / w_;
  const double ball = std::pow(2 * pi * w_ * w_, 1.5) *
                      (std::erf(x / std::numbers::sqrt2) - std::sqrt(2 / pi) * x * std::exp(-0.5 * x * x));
  amplitude_ = 1.0 / ball;
}

double GaussianKernel::line_integral(const std::array<double, 3>& a, const std::array<double, 3>& b) const {
  const double bb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2];
  const double aa = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
  if (bb < 1e-24 * (aa + w_ * w_)) return value(aa);  // a point
  const double ab = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const double s0 = -ab / bb;                          // closest approach of the line to the origin
  const double d2 = std::max(0.0, aa - ab * ab / bb);  // squared distance there
  if (d2 >= c2_) return 0.0;
  const double half = std::sqrt((c2_ - d2) / bb);  // |s - s0| < half inside the cutoff sphere
  const double s1 = std::max(0.0, s0 - half), s2 = std::min(1.0, s0 + half);
  if (s1 >= s2) return 0.0;
  const double blen = std::sqrt(bb);
  const double scale = blen / (std::numbers::sqrt2 * w_);
  return amplitude_ * std::exp(-d2 * inv_2w2_) * std::sqrt(pi / 2) * w_ / blen *
         (std::erf((s2 - s0) * scale) - std::erf((s1 - s0) * scale));
}

namespace {
constexpr std::size_t table_size = 4097;
constexpr int table_quadrature_points = 128;
}  // namespace

RingKernel::RingKernel(double width, double cutoff)
    : w_(width), c_(cutoff), quadrature_(gauss_legendre_unit(table_quadrature_points)) {
  GaussianKernel check(width, cutoff);  // validates
  base_ = std::pow(2 * pi * w_ * w_, -1.5);
  inv_fraction_.resize(table_size);
  for (std::size_t k = 0; k + 1 < table_size; ++k) {
    const double u = static_cast<double>(k) / static_cast<double>(table_size - 1);
    inv_fraction_[k] = 1.0 / mass_fraction_quadrature(w_ * u / (1 - u));
  }
  // rho -> infinity: a 2D Gaussian cut at radius c.
  inv_fraction_.back() = 1.0 / (1.0 - std::exp(-0.5 * (c_ / w_) * (c_ / w_)));
}

double RingKernel::mass_fraction_quadrature(double rho) const {
  // R = rho + c sin t over the disk of radius c about the source, clipped to R >= 0; the Z integral
  // over the chord |Z - z| < c cos t is done exactly (erf).
  const double t0 = rho >= c_ ? -pi / 2 : std::asin(-rho / c_);
  const double span = pi / 2 - t0;
  double sum = 0;
  for (std::size_t k = 0; k < quadrature_.nodes.size(); ++k) {
    const double t = t0 + span * quadrature_.nodes[k];
    const double wt = span * quadrature_.weights[k];
    const double dr = c_ * std::sin(t);
    const double R = std::max(0.0, rho + dr);
    const double chord = c_ * std::cos(t);
    const double z_integral = std::sqrt(2 * pi) * w_ * std::erf(chord / (std::numbers::sqrt2 * w_));
    const double radial = std::exp(-dr * dr / (2 * w_ * w_)) * bessel_i0_scaled(R * rho / (w_ * w_));
    sum += wt * chord * 2 * pi * R * radial * z_integral;
  }
  return base_ * sum;
}

double RingKernel::mass_fraction(double rho) const { return base_ / amplitude(rho); }

double RingKernel::amplitude(double rho) const {
  const double u = rho / (rho + w_);
  const double x = u * static_cast<double>(table_size - 1);
  const std::size_t k = std::min(static_cast<std::size_t>(x), table_size - 2);
  const double f = x - static_cast<double>(k);
  return base_ * ((1 - f) * inv_fraction_[k] + f * inv_fraction_[k + 1]);
}

ScaledBessel RingKernel::radial_weights(double R, double rho) const {
  const double a = amplitude(rho) * std::exp(-(R - rho) * (R - rho) / (2 * w_ * w_));
  ScaledBessel b = bessel_i012_scaled(R * rho / (w_ * w_));
  return {a * b.i0, a * b.i1, a * b.i2};
}

double RingKernel::value(double R, double Z, double rho, double z) const {
  const double q2 = (R - rho) * (R - rho) + (Z - z) * (Z - z);
  if (q2 >= c_ * c_) return 0.0;
  return radial_weights(R, rho).i0 * std::exp(-(Z - z) * (Z - z) / (2 * w_ * w_));
}

}  // namespace silo::analysis::cg
