// Smoothing: against scipy.signal (independent reference), the two paths against each other, and
// the properties the definition promises (constants stay constant, symmetric taps, sum 1).
#include "silo/analysis/smoothing.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "silo/core/error.hpp"
#include "test_util.hpp"

namespace sa = silo::analysis;

namespace {

std::vector<double> noisy_discharge(std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * 1e-3;
    x[i] = 2.0 + 0.1 * t + 0.05 * std::sin(2 * 3.14159 * 50 * t) + noise(rng);
  }
  return x;
}

double max_rel_diff(const std::vector<double>& a, const std::vector<double>& b) {
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    worst = std::max(worst, std::fabs(a[i] - b[i]) / std::max(std::fabs(b[i]), 1e-300));
  return worst;
}

// Runs tests/analysis/scipy_smooth.py on x; empty (and a test failure) when the script fails.
// Callers skip first when Debian's python3 with scipy is missing (python_has).
std::vector<double> scipy_smooth(const std::vector<double>& x, std::size_t taps) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("silo_analysis_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
                    std::to_string(taps) + "_" + std::to_string(x.size()));
  std::filesystem::create_directories(dir);
  const auto in = dir / "x.bin", out = dir / "y.bin";
  {
    std::ofstream f(in, std::ios::binary);
    f.write(reinterpret_cast<const char*>(x.data()), static_cast<std::streamsize>(x.size() * sizeof(double)));
  }
  const std::string cmd = std::string(SILO_PYTHON3) + " " + SILO_ANALYSIS_TEST_DIR + "/scipy_smooth.py " + in.string() +
                          " " + out.string() + " " + std::to_string(taps);
  if (std::system(cmd.c_str()) != 0) {
    ADD_FAILURE() << "the scipy reference failed: " << cmd;
    return {};
  }
  std::vector<double> y(x.size());
  std::ifstream f(out, std::ios::binary);
  f.read(reinterpret_cast<char*>(y.data()), static_cast<std::streamsize>(y.size() * sizeof(double)));
  std::filesystem::remove_all(dir);
  return f ? y : std::vector<double>{};
}

}  // namespace

TEST(BartlettWindow, TapsForWidthAndRate) {
  // 1 s at 1 kHz: L = 500, M = 1001 taps, 999 of them non-zero.
  const auto w = sa::BartlettWindow::from_width(1.0, 1000.0);
  EXPECT_EQ(w.half_length, 500u);
  EXPECT_EQ(w.taps(), 1001u);
  EXPECT_EQ(w.reach(), 499u);
  EXPECT_DOUBLE_EQ(w.width_s(1000.0), 1.0);
  EXPECT_EQ(sa::BartlettWindow::from_width(0.0101, 1000.0).half_length, 5u);  // round(5.05)
  EXPECT_THROW(sa::BartlettWindow::from_width(-1, 1000), silo::ConfigError);
  EXPECT_THROW(sa::BartlettWindow::from_width(1, 0), silo::ConfigError);
}

TEST(BartlettWindow, CoefficientsSymmetricNormalisedZeroEnds) {
  const auto c = sa::BartlettWindow{7}.coefficients();
  ASSERT_EQ(c.size(), 15u);
  double sum = 0;
  for (std::size_t j = 0; j < c.size(); ++j) {
    EXPECT_DOUBLE_EQ(c[j], c[c.size() - 1 - j]);
    sum += c[j];
  }
  EXPECT_NEAR(sum, 1.0, 1e-15);
  EXPECT_EQ(c.front(), 0.0);
  EXPECT_DOUBLE_EQ(c[7], 1.0 / 7.0);
}

TEST(Smoothing, ConstantStaysConstantAtTheEnds) {
  const std::vector<double> x(3000, 4.25);
  for (auto m : {sa::Method::triangle, sa::Method::fft}) {
    const auto y = sa::smooth(x, sa::BartlettWindow{500}, m);
    for (double v : y) ASSERT_NEAR(v, 4.25, 4.25 * 1e-13);
  }
}

TEST(Smoothing, TriangleAndFftAgree) {
  for (std::size_t L : {1u, 2u, 17u, 500u, 1500u}) {
    const auto x = noisy_discharge(2 * L + 1 + 7919, static_cast<unsigned>(L));
    const auto a = sa::smooth(x, sa::BartlettWindow{L}, sa::Method::triangle);
    const auto b = sa::smooth(x, sa::BartlettWindow{L}, sa::Method::fft);
    EXPECT_LT(max_rel_diff(a, b), 1e-12) << "L = " << L;
  }
}

TEST(Smoothing, NoDriftOverAnHourOfData) {
  // 3.6 M samples with a large offset: the running sums must not drift away from the FFT path.
  const std::size_t n = 3'600'000;
  std::vector<double> x(n);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (std::size_t i = 0; i < n; ++i) x[i] = 1e4 + noise(rng);
  const auto a = sa::smooth(x, sa::BartlettWindow{500}, sa::Method::triangle);
  const auto b = sa::smooth(x, sa::BartlettWindow{500}, sa::Method::fft);
  EXPECT_LT(max_rel_diff(a, b), 1e-12);
}

TEST(Smoothing, EqualsScipyBartlettConvolution) {
  for (std::size_t L : {3u, 50u, 500u}) {
    const auto x = noisy_discharge(4 * L + 1234, static_cast<unsigned>(L) + 11);
    const sa::BartlettWindow w{L};
    if (!python_has("numpy, scipy.signal")) GTEST_SKIP() << "no python3 with scipy at " << SILO_PYTHON3;
    const auto ref = scipy_smooth(x, w.taps());
    ASSERT_FALSE(ref.empty()) << "L = " << L;
    EXPECT_LT(max_rel_diff(sa::smooth(x, w, sa::Method::triangle), ref), 1e-12) << "L = " << L;
    EXPECT_LT(max_rel_diff(sa::smooth(x, w, sa::Method::fft), ref), 1e-12) << "L = " << L;
  }
}

TEST(Smoothing, GeneralKernelMatchesDirectSum) {
  // An asymmetric kernel checks the orientation of the FFT path: y[i] = sum_k h[K+k] x[i+k].
  const std::vector<double> h{0.1, 0.5, 0.2, 0.15, 0.05};
  const auto x = noisy_discharge(5000, 3);
  const auto y = sa::convolve_fft(x, h);
  for (std::size_t i = 0; i < x.size(); ++i) {
    double num = 0, den = 0;
    for (int k = -2; k <= 2; ++k) {
      const auto j = static_cast<std::ptrdiff_t>(i) + k;
      if (j < 0 || j >= static_cast<std::ptrdiff_t>(x.size())) continue;
      num += h[static_cast<std::size_t>(k + 2)] * x[static_cast<std::size_t>(j)];
      den += h[static_cast<std::size_t>(k + 2)];
    }
    ASSERT_NEAR(y[i], num / den, 1e-12 * std::fabs(num / den)) << i;
  }
}

TEST(Smoothing, ShorterThanWindowIsAnError) {
  const std::vector<double> x(100, 1.0);
  EXPECT_THROW(sa::smooth(x, sa::BartlettWindow{500}), silo::NumericalError);
}
