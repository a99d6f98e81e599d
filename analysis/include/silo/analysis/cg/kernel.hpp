#pragma once
// Coarse-graining kernels (docs/coarse-graining.md): the truncated 3D Gaussian, its exact line
// integral along a branch vector, and its azimuthal (ring) average in closed form with Bessel I_n.
#include <array>
#include <cmath>
#include <vector>

namespace silo::analysis::cg {

// Exponentially scaled modified Bessel functions e^{-x} I_n(x), x >= 0, by the polynomial
// approximations of Abramowitz & Stegun 9.8.1-9.8.4 (relative error < 6e-7 against GSL; I2 from
// the recurrence, absolute error < 5e-7 * e^{-x} I0). The hot path of the ring kernel uses these; tests
// compare them with GSL's gsl_sf_bessel_In_scaled.
double bessel_i0_scaled(double x);
double bessel_i1_scaled(double x);
struct ScaledBessel {
  double i0, i1, i2;
};
ScaledBessel bessel_i012_scaled(double x);

// Gauss-Legendre nodes and weights on [0, 1].
struct Quadrature {
  std::vector<double> nodes, weights;
};
Quadrature gauss_legendre_unit(int points);

// phi(x) = A exp(-|x|^2 / (2 w^2)) for |x| < c, 0 beyond, with A chosen so that it integrates to one
// over space. Units 1/m^3.
class GaussianKernel {
 public:
  GaussianKernel(double width, double cutoff);  // throws ConfigError unless 0 < width, cutoff

  double width() const { return w_; }
  double cutoff() const { return c_; }
  double amplitude() const { return amplitude_; }  // A, 1/m^3
  double value(double r2) const { return r2 < c2_ ? amplitude_ * std::exp(-r2 * inv_2w2_) : 0.0; }

  // int_0^1 phi(a + s b) ds, exact: the truncation cuts s to the interval where |a + s b| < c
  // (a quadratic), on which the Gaussian integrates to a difference of erf. a = r - r_i, b = r_ij.
  double line_integral(const std::array<double, 3>& a, const std::array<double, 3>& b) const;

 private:
  double w_, c_, c2_, inv_2w2_, amplitude_;
};

// The azimuthal average of the 3D kernel about the z axis, for a field point on the ring (R, Z) and a
// source at cylindrical radius rho, height z, azimuth alpha:
//   <phi>(R, Z) = A' exp(-((R - rho)^2 + (Z - z)^2) / (2 w^2)) e^{-k} I0(k),  k = R rho / w^2,
// the exact average of the untruncated Gaussian (also on the axis, where k = 0). The cutoff acts on
// the meridional distance sqrt((R-rho)^2 + (Z-z)^2) < c, and A'(r) renormalises so that the ring
// kernel of a source at radius r integrates to one over the half plane R >= 0 (with the volume element
// 2 pi R dR dZ); a table in u = r/(r + w), filled by Gauss-Legendre quadrature. The coarse-grainer
// evaluates A' at the field ring by default (a partition of unity) or at the source
// (CgOptions::conserve_source_mass); docs/coarse-graining.md.
// Tensor and vector components in the local (r, theta, z) frame need the weights I1 and I2 as well:
// <cos(theta - alpha) ...> = I1, <cos 2(theta - alpha) ...> = I2 (docs/coarse-graining.md).
class RingKernel {
 public:
  RingKernel(double width, double cutoff);

  double width() const { return w_; }
  double cutoff() const { return c_; }
  // Weights a_n = A'(rho) (2 pi w^2)^{-3/2} exp(-(R-rho)^2/2w^2) e^{-k} I_n(k), n = 0, 1, 2, without
  // the Z factor exp(-(Z-z)^2/2w^2) and without the cutoff test (callers combine them).
  ScaledBessel radial_weights(double R, double rho) const;
  // The full ring kernel a_0 times the Z factor, with the cutoff (for tests and simple callers).
  double value(double R, double Z, double rho, double z) const;
  // A'(rho) (2 pi w^2)^{-3/2}: the amplitude for a source at radius rho, 1/m^3.
  double amplitude(double rho) const;
  // 1 / A'(rho): the integral of the un-renormalised, cut ring kernel over the half plane.
  double mass_fraction(double rho) const;
  // The same by direct quadrature (used to fill the table; exposed for tests).
  double mass_fraction_quadrature(double rho) const;

 private:
  double w_, c_, base_;  // base_ = (2 pi w^2)^{-3/2}
  Quadrature quadrature_;
  std::vector<double> inv_fraction_;  // 1/mass_fraction at u_k = k / (n-1)
};

}  // namespace silo::analysis::cg
