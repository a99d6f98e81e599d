// Rows after the flow has stopped (a DEM run waiting clog_time) are not part of the discharge: the
// fits over an h range and the curves against h leave them out (analysis::outside_discharge).
#include <gtest/gtest.h>

#include <cmath>

#include "silo/analysis/discharge.hpp"
#include "silo/analysis/fits.hpp"
#include "silo/core/names.hpp"

namespace sa = silo::analysis;
namespace names = silo::names;

namespace {
// A DEM-like table: 0.1 s windows, Q = 0.9 kg/s until t = 0.8 s while h falls linearly from 0.2 m,
// then no flow while h jumps between 0.06 and 0.09 m (the top of the grains left, partly empty bins).
silo::results::Table stopped_run() {
  std::vector<double> t, m, q, h;
  for (int i = 0; i < 60; ++i) {
    const double ti = 0.05 + 0.1 * i;
    const bool flowing = ti < 0.8;
    t.push_back(ti);
    q.push_back(flowing ? 0.9 : 0.0);
    m.push_back(0.9 * std::min(ti, 0.8));
    h.push_back(flowing ? 0.2 - 0.17 * ti : (i % 3 == 0 ? 0.09 : 0.06));
  }
  silo::results::Table d;
  d.set(names::time, "s", t);
  d.set(names::discharged_mass, "kg", m);
  d.set(names::flow_rate, "kg/s", q);
  d.set(names::fill_height, "m", h);
  return d;
}
}  // namespace

TEST(OutsideDischarge, RowsAfterTheFlowStoppedAreOutside) {
  const auto d = stopped_run();
  const auto out = sa::outside_discharge(d);
  for (std::size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i], d.at(names::time).values[i] > 0.8) << i;
}

TEST(OutsideDischarge, SteadyFlowRateIgnoresTheRowsAfterTheStop) {
  sa::HeightRange range;
  range.h_min = 0.07;
  range.margin_s = 0;
  const auto fit = sa::steady_flow_rate(stopped_run(), 0.1, range);
  double q = NAN;
  for (const auto& p : fit.parameters)
    if (p.name == "Q") q = p.value;
  // With the rows after the stop (h = 0.09 m > h_min, mass constant) the slope would be far below 0.9.
  EXPECT_NEAR(q, 0.9, 1e-9);
}
