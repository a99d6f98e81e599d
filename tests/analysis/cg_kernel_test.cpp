// Kernels against brute-force quadrature and GSL (docs/coarse-graining.md, "Kernel").
#include <gsl/gsl_sf_bessel.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "silo/analysis/cg/kernel.hpp"
#include "silo/core/error.hpp"

namespace cg = silo::analysis::cg;
using std::numbers::pi;

TEST(CgKernel, GaussianIntegratesToOne) {
  for (double ratio : {1.5, 2.0, 3.0, 5.0}) {
    const double w = 0.002, c = ratio * w;
    const cg::GaussianKernel k(w, c);
    // 4 pi int_0^c r^2 phi(r) dr by 2000-point Gauss-Legendre.
    const cg::Quadrature q = cg::gauss_legendre_unit(200);
    double sum = 0;
    for (std::size_t i = 0; i < q.nodes.size(); ++i) {
      const double r = c * q.nodes[i];
      sum += c * q.weights[i] * 4 * pi * r * r * k.value(r * r);
    }
    EXPECT_NEAR(sum, 1.0, 1e-9) << "cutoff " << ratio << " w";
    EXPECT_EQ(k.value(c * c * 1.0001), 0.0);
  }
  EXPECT_THROW(cg::GaussianKernel(0.0, 1.0), silo::ConfigError);
}

TEST(CgKernel, LineIntegralMatchesBruteForce) {
  const double w = 1.0, c = 3.0;
  const cg::GaussianKernel k(w, c);
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  const int n = 400000;  // midpoint rule; the cutoff jump limits it to ~ amplitude / n
  double worst = 0;
  for (int t = 0; t < 40; ++t) {
    const std::array<double, 3> a{u(gen), u(gen), u(gen)}, b{u(gen), u(gen), u(gen)};
    double brute = 0;
    for (int i = 0; i < n; ++i) {
      const double s = (i + 0.5) / n;
      const double x = a[0] + s * b[0], y = a[1] + s * b[1], z = a[2] + s * b[2];
      brute += k.value(x * x + y * y + z * z) / n;
    }
    worst = std::max(worst, std::abs(brute - k.line_integral(a, b)));
  }
  EXPECT_LT(worst / k.amplitude(), 2e-5);
  // Degenerate branch: the point value.
  EXPECT_DOUBLE_EQ(k.line_integral({0.5, 0, 0}, {0, 0, 0}), k.value(0.25));
}

TEST(CgKernel, FastBesselAgreesWithGsl) {
  double worst0 = 0, worst1 = 0, worst2 = 0;
  for (double x = 0; x < 800; x += x < 10 ? 0.01 : 0.7) {
    const cg::ScaledBessel b = cg::bessel_i012_scaled(x);
    const double g0 = gsl_sf_bessel_I0_scaled(x), g1 = gsl_sf_bessel_I1_scaled(x), g2 = gsl_sf_bessel_In_scaled(2, x);
    worst0 = std::max(worst0, std::abs(b.i0 - g0) / g0);
    if (x > 0) worst1 = std::max(worst1, std::abs(b.i1 - g1) / g1);
    worst2 = std::max(worst2, std::abs(b.i2 - g2) / g0);
  }
  EXPECT_LT(worst0, 6e-7);
  EXPECT_LT(worst1, 6e-7);
  EXPECT_LT(worst2, 5e-7);
}

// (1/2pi) int exp(-|x(theta) - x_s|^2 / 2w^2) g(theta) dtheta, periodic trapezoid (spectrally exact).
static double ring_brute(double R, double Z, double rho, double z, double alpha, double w, int n_cos) {
  const int n = 4096;
  double s = 0;
  for (int i = 0; i < n; ++i) {
    const double th = 2 * pi * i / n;
    const double dx = R * std::cos(th) - rho * std::cos(alpha), dy = R * std::sin(th) - rho * std::sin(alpha);
    s += std::exp(-(dx * dx + dy * dy + (Z - z) * (Z - z)) / (2 * w * w)) * std::cos(n_cos * (th - alpha));
  }
  return s / n;
}

TEST(CgKernel, RingFormIsTheAzimuthalAverage) {
  const double w = 0.5, c = 1.5;
  const cg::RingKernel ring(w, c);
  const double base = std::pow(2 * pi * w * w, -1.5);
  struct Case {
    double R, Z, rho, z;
  };
  const Case cases[] = {{0, 0, 0, 0.3},     {0, 0.2, 0.4, 0},   {0.3, 0, 0, 0.1},   {0.7, 0, 0.9, 0.4},
                        {5.0, 0, 5.3, 0.2}, {40.0, 0, 40.4, 0}, {2.0, 0, 1.2, 0.5}, {0.1, 0, 0.05, 0}};
  for (const auto& cs : cases) {
    const cg::ScaledBessel a = ring.radial_weights(cs.R, cs.rho);
    const double amp = ring.amplitude(cs.rho);
    const double gz = std::exp(-(cs.Z - cs.z) * (cs.Z - cs.z) / (2 * w * w));
    for (int n = 0; n <= 2; ++n) {
      const double expect = ring_brute(cs.R, cs.Z, cs.rho, cs.z, 0.7, w, n);
      const double got = (n == 0 ? a.i0 : n == 1 ? a.i1 : a.i2) * gz / amp;
      EXPECT_NEAR(got, expect, 5e-7) << "R=" << cs.R << " rho=" << cs.rho << " n=" << n;
    }
    (void)base;
  }
}

TEST(CgKernel, RingKernelIntegratesToOneOverTheHalfPlane) {
  const double w = 0.5, c = 1.5;
  const cg::RingKernel ring(w, c);
  for (double rho : {0.0, 0.2, 0.7, 1.4, 3.0, 20.0}) {
    // Brute force: midpoint sum of 2 pi R <phi> over a fine (R, Z) grid.
    const double h = 0.004;
    double sum = 0;
    for (double R = h / 2; R < rho + c; R += h)
      for (double Z = -c + h / 2; Z < c; Z += h) sum += 2 * pi * R * ring.value(R, Z, rho, 0) * h * h;
    EXPECT_NEAR(sum, 1.0, 2e-3) << "rho=" << rho;
    EXPECT_NEAR(ring.mass_fraction(rho), ring.mass_fraction_quadrature(rho), 1e-7) << "rho=" << rho;
  }
  // Far from the axis: a 2D Gaussian cut at c.
  EXPECT_NEAR(ring.mass_fraction(1e6), 1 - std::exp(-0.5 * 9), 1e-6);
  // On the axis the cut ring kernel is the 3D kernel cut at c.
  const cg::GaussianKernel k(w, c);
  EXPECT_NEAR(ring.value(0, 0.3, 0, 0), k.value(0.09), 1e-9 * k.amplitude());
}
