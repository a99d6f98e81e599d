// Noise spectrum against scipy.signal.welch; a 50 Hz line is found; timing and clipping reports.
#include "silo/analysis/spectrum.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>

#include "silo/core/units.hpp"
#include "test_util.hpp"

namespace sa = silo::analysis;

TEST(Welch, EqualsScipy) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0, 0.3);
  std::vector<double> x(20000);
  for (std::size_t i = 0; i < x.size(); ++i)
    x[i] = 5 + 0.2 * std::sin(2 * silo::pi * 50 * static_cast<double>(i) / 1000) + noise(rng);
  const auto s = sa::welch(x, 1000, {.segment = 1024});
  TempDir dir;
  {
    std::ofstream f(dir.path / "x.bin", std::ios::binary);
    f.write(reinterpret_cast<const char*>(x.data()), static_cast<std::streamsize>(x.size() * sizeof(double)));
  }
  const std::string cmd = std::string(SILO_PYTHON3) + " " + SILO_ANALYSIS_TEST_DIR + "/scipy_welch.py " +
                          (dir.path / "x.bin").string() + " " + (dir.path / "y.bin").string() + " 1000 1024";
  if (!python_has("numpy, scipy.signal")) GTEST_SKIP() << "no python3 with scipy at " << SILO_PYTHON3;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << "the scipy reference failed: " << cmd;
  std::vector<double> ref(2 * s.psd.size());
  std::ifstream f(dir.path / "y.bin", std::ios::binary);
  f.read(reinterpret_cast<char*>(ref.data()), static_cast<std::streamsize>(ref.size() * sizeof(double)));
  ASSERT_TRUE(f);
  for (std::size_t k = 0; k < s.psd.size(); ++k) {
    ASSERT_NEAR(s.frequency[k], ref[k], 1e-12);
    ASSERT_NEAR(s.psd[k], ref[s.psd.size() + k], 1e-10 * ref[s.psd.size() + k] + 1e-30) << k;
  }
  const auto peaks = sa::spectral_peaks(s, 3);
  ASSERT_FALSE(peaks.empty());
  EXPECT_NEAR(peaks[0].frequency, 50.0, 1000.0 / 1024);
  EXPECT_GT(peaks[0].prominence, 20);
}

TEST(Inspect, TimingAndClipping) {
  std::vector<double> t;
  for (int i = 0; i < 1000; ++i) t.push_back(i * 1e-3);
  t.erase(t.begin() + 500, t.begin() + 510);  // 11 ms gap
  t.push_back(t.back());                      // duplicate
  const auto r = sa::inspect_timing(t);
  EXPECT_NEAR(r.measured_rate, 1000, 1e-6);
  EXPECT_EQ(r.gaps, 1u);
  EXPECT_NEAR(r.longest_gap, 0.011, 1e-9);
  EXPECT_EQ(r.duplicates, 1u);
  std::vector<double> x{1, 2, 3, 8388607, 8388607, 8388607, 4, 2};
  const auto c = sa::inspect_clipping(x);
  EXPECT_TRUE(c.clipped);
  EXPECT_EQ(c.longest_run_max, 3u);
  EXPECT_FALSE(sa::inspect_clipping(std::vector<double>{1, 2, 3, 2, 1}).clipped);
  std::mt19937_64 rng(2);
  std::normal_distribution<double> noise(0, 0.5);
  std::vector<double> n(100000);
  for (std::size_t i = 0; i < n.size(); ++i) n[i] = 0.001 * static_cast<double>(i) + noise(rng);
  EXPECT_NEAR(sa::noise_level(n), 0.5, 0.01);
}
