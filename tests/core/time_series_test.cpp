#include "silo/core/time_series.hpp"

#include <gtest/gtest.h>

TEST(TimeSeries, ReportsNonIncreasingTime) {
  silo::TimeSeries ts{"basal_force", "N", {0.0, 0.001, 0.001}, {1, 2, 3}, 1000};
  auto p = ts.problem();
  ASSERT_TRUE(p.has_value());
  EXPECT_NE(p->find("not increasing at sample 2"), std::string::npos) << *p;
}

TEST(TimeSeries, MedianIntervalIgnoresAGap) {
  silo::TimeSeries ts{"m", "kg", {0.0, 0.001, 0.002, 0.5, 0.501}, {0, 0, 0, 0, 0}, 1000};
  EXPECT_FALSE(ts.problem().has_value());
  EXPECT_NEAR(ts.median_interval(), 0.001, 1e-12);
}
