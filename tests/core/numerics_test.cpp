// The shared numerics against results worked out by hand or by an independent formula.
#include "silo/core/numerics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "silo/core/error.hpp"

namespace silo::numerics {
namespace {

TEST(Numerics, PolynomialFitRecoversAnExactCubicFarFromTheOrigin) {
  // A cubic in the discharged mass of a soft silo (kg around 3..7): badly conditioned in raw powers.
  const std::vector<double> c = {0.61, -0.052, 0.0041, -0.00017};
  std::vector<double> x, y;
  for (int i = 0; i <= 40; ++i) {
    x.push_back(3.0 + 0.1 * i);
    y.push_back(c[0] + c[1] * x.back() + c[2] * x.back() * x.back() + c[3] * std::pow(x.back(), 3));
  }
  const PolynomialFit f = fit_polynomial(x, y, 3);
  ASSERT_EQ(f.coefficients.size(), 4u);
  for (std::size_t k = 0; k < 4; ++k) EXPECT_NEAR(f.coefficients[k], c[k], 1e-9 * (1 + std::abs(c[k]))) << k;
  EXPECT_NEAR(f.chi_sq, 0.0, 1e-20);
  EXPECT_EQ(f.n, 41);
  EXPECT_NEAR(polynomial_value(f.coefficients, 5.5), y[25], 1e-12);
}

TEST(Numerics, PolynomialFitIsExactOnTheDegreeSixPressureProfile) {
  // The orifice analysis fits p(z) on [0, 1] with degree 6.
  const std::vector<double> c{1, -2, 3, 0.5, -1, 0.25, 0.1};
  std::vector<double> x, y;
  for (int k = 0; k <= 50; ++k) {
    const double u = k / 50.0;
    x.push_back(u);
    y.push_back(c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * (c[5] + u * c[6]))))));
  }
  const PolynomialFit f = fit_polynomial(x, y, 6);
  ASSERT_EQ(f.coefficients.size(), 7u);
  for (std::size_t k = 0; k < 7; ++k) EXPECT_NEAR(f.coefficients[k], c[k], 1e-7) << k;
}

TEST(Numerics, PolynomialCovarianceOfALineIsTheTextbookOne) {
  // For y = a + b x with residual variance s^2: var(b) = s^2 / sum (x - xbar)^2.
  const std::vector<double> x = {0, 1, 2, 3, 4, 5}, y = {0.1, 1.9, 4.2, 5.8, 8.1, 9.9};
  const PolynomialFit p = fit_polynomial(x, y, 1);
  const LineFit l = fit_line(x, y);
  EXPECT_NEAR(p.coefficients[0], l.intercept, 1e-12);
  EXPECT_NEAR(p.coefficients[1], l.slope, 1e-12);
  double sxx = 0, xbar = 2.5;
  for (double v : x) sxx += (v - xbar) * (v - xbar);
  const double s2 = l.sum_sq / (6 - 2);
  EXPECT_NEAR(p.covariance[3], s2 / sxx, 1e-12);
  EXPECT_NEAR(l.var_slope, s2 / sxx, 1e-12);
}

TEST(Numerics, PolynomialFitRefusesTooFewPointsAndEqualAbscissae) {
  EXPECT_THROW(fit_polynomial(std::vector<double>{0, 1}, std::vector<double>{0, 1}, 2), NumericalError);
  EXPECT_THROW(fit_polynomial(std::vector<double>{1, 1, 1}, std::vector<double>{0, 1, 2}, 1), NumericalError);
  EXPECT_THROW(fit_line(std::vector<double>{0, 1}, std::vector<double>{0, 1}), NumericalError);
  // Exactly degree + 1 points: the interpolating curve, with no error estimate.
  const PolynomialFit f = fit_polynomial(std::vector<double>{0, 1, 2}, std::vector<double>{1, 2, 5}, 2);
  EXPECT_NEAR(f.coefficients[2], 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(f.covariance[0]));
}

TEST(Numerics, MedianOfOddEvenAndEmpty) {
  EXPECT_EQ(median({3, 1, 2}), 2);
  EXPECT_EQ(median({4, 1, 3, 2}), 2.5);
  EXPECT_EQ(median({7}), 7);
  EXPECT_TRUE(std::isnan(median({})));
}

TEST(Numerics, InterpolationHoldsOrGivesNanOutsideAndFollowsEveryPointInside) {
  const std::vector<double> x = {0, 1, 1, 3}, y = {0, 10, 20, 40};
  EXPECT_DOUBLE_EQ(interpolate(x, y, 0.5), 5);
  EXPECT_DOUBLE_EQ(interpolate(x, y, 2.0), 30);  // after the step: the later value at x = 1
  EXPECT_DOUBLE_EQ(interpolate(x, y, 3.0), 40);
  EXPECT_DOUBLE_EQ(interpolate(x, y, -1), 0);
  EXPECT_DOUBLE_EQ(interpolate(x, y, 5), 40);
  EXPECT_TRUE(std::isnan(interpolate(x, y, -1, Outside::nan)));
  EXPECT_TRUE(std::isnan(interpolate(x, y, 3.5, Outside::nan)));
  // The forward version agrees with the searching one on a strictly increasing abscissa.
  const std::vector<double> xs = {0, 0.5, 2, 2.5, 4}, ys = {1, -1, 3, 0, 2};
  std::size_t segment = 0;
  for (double t = -0.5; t < 4.6; t += 0.05)
    EXPECT_NEAR(interpolate_forward(xs, ys, t, segment), interpolate(xs, ys, t), 1e-12) << t;
}

TEST(Numerics, MassPerHeightOfThePapersSoftColumn) {
  // rho_p = 1000 kg/m^3, phi = 0.73, D_silo = 0.144 m: 1000 * 0.73 * pi * 0.020736 / 4 = 11.8887919108.
  EXPECT_NEAR(mass_per_height(1000, 0.73, 0.144), 11.8887919108, 1e-8);
}

}  // namespace
}  // namespace silo::numerics
