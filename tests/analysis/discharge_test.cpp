// The processing chain on analytic discharges: constant Q, linearly decreasing Q (both recovered
// exactly by the chain apart from noise: the triangle window has zero bias on a linear Q), no
// spikes at the ends, start/end detection, irregular time stamps, and every bad-input path.
#include "silo/analysis/discharge.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "silo/core/error.hpp"
#include "silo/core/names.hpp"

namespace sa = silo::analysis;

namespace {

struct Synthetic {
  std::vector<double> t, m, f;
};

// Discharge opening at t_open with Q(t) = q0 - a (t - t_open) until `total` kg are out.
Synthetic make_discharge(double q0, double a, double t_open, double total, double duration, double noise_kg,
                         unsigned seed = 1, double rate = 1000, double jitter = 0) {
  Synthetic s;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, 1);
  std::uniform_real_distribution<double> jit(-jitter, jitter);
  const auto n = static_cast<std::size_t>(duration * rate);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = (static_cast<double>(i) + jit(rng)) / rate;
    const double tau = std::max(0.0, t - t_open);
    double m = q0 * tau - 0.5 * a * tau * tau;
    m = std::min(m, total);
    s.t.push_back(t);
    s.m.push_back(m + noise_kg * noise(rng));
    s.f.push_back(9.81 * (total - m) * 0.5 + 0.01 * noise(rng));
  }
  return s;
}

double at(const silo::results::Table& tab, const char* col, double t) {
  const auto& tt = tab.at(silo::names::time).values;
  const auto i = static_cast<std::size_t>(std::lower_bound(tt.begin(), tt.end(), t) - tt.begin());
  return tab.at(col).values[i];
}

}  // namespace

TEST(Derivative, ExactForQuadraticOnIrregularTimes) {
  const std::vector<double> t{0, 0.1, 0.35, 0.4, 0.9, 1.0};
  std::vector<double> y;
  for (double x : t) y.push_back(3 * x * x - x + 2);
  const auto d = sa::derivative(t, y);
  for (std::size_t i = 1; i + 1 < t.size(); ++i) EXPECT_NEAR(d[i], 6 * t[i] - 1, 1e-12);
}

TEST(Discharge, ConstantFlowRateRecovered) {
  const auto s = make_discharge(0.1, 0, 5.0, 5.0, 65.0, 1e-3);
  sa::DischargeOptions o;
  o.unit_grain_mass = 2.5e-4;
  const auto r = sa::analyze_discharge(s.t, s.m, s.f, o);
  EXPECT_NEAR(r.start_time, 5.0, 0.02);
  EXPECT_NEAR(r.end_time, 55.0, 0.02);
  EXPECT_NEAR(r.total_discharged, 5.0, 1e-3);
  for (double t = 7; t < 53; t += 0.5) {
    EXPECT_NEAR(at(r.table, silo::names::flow_rate, t), 0.1, 5e-4) << t;
    EXPECT_NEAR(at(r.table, silo::names::flow_rate_grains, t), 400, 2) << t;
  }
  // Before the opening and after the end: no flow, flagged.
  EXPECT_NEAR(at(r.table, silo::names::flow_rate, 2.5), 0.0, 5e-4);
  EXPECT_NEAR(at(r.table, silo::names::flow_rate, 60), 0.0, 5e-4);
  EXPECT_TRUE(static_cast<unsigned>(at(r.table, silo::names::flags, 2.0)) & silo::flag_before_start);
  EXPECT_TRUE(static_cast<unsigned>(at(r.table, silo::names::flags, 58.0)) & silo::flag_after_end);
  EXPECT_TRUE(r.extra.get_text("smoothing").has_value());
}

TEST(Discharge, LinearlyDecreasingFlowRateRecovered) {
  // Q = 0.12 - 0.0015 (t - 3): the smoothed mass is biased by a constant (-a Var_w / 2), its
  // derivative is not, so Q comes out without bias away from the corners.
  const double q0 = 0.12, a = 0.0015;
  const auto s = make_discharge(q0, a, 3.0, 4.0, 60.0, 1e-3, 5);
  const auto r = sa::analyze_discharge(s.t, s.m, {}, sa::DischargeOptions{});
  const double t_end = 3.0 + (q0 - std::sqrt(q0 * q0 - 2 * a * 4.0)) / a;
  EXPECT_NEAR(r.start_time, 3.0, 0.05);
  EXPECT_NEAR(r.end_time, t_end, 0.1);
  for (double t = 5; t < t_end - 2; t += 0.5)
    EXPECT_NEAR(at(r.table, silo::names::flow_rate, t), q0 - a * (t - 3.0), 5e-4) << t;
}

TEST(Discharge, NoSpikeAtTheEndsWhenTheRecordingStartsMidDischarge) {
  // 3.9 kg already out at t = 0, 0.1 kg/s: a zero-padded 'same' convolution makes +3.9 kg/s here.
  Synthetic s;
  for (std::size_t i = 0; i < 50000; ++i) {
    const double t = static_cast<double>(i) * 1e-3;
    s.t.push_back(t);
    s.m.push_back(3.9 + 0.1 * std::min(t, 40.0));
  }
  const auto r = sa::analyze_discharge(s.t, s.m, {}, sa::DischargeOptions{});
  const auto& q = r.table.at(silo::names::flow_rate).values;
  const auto& fl = r.table.at(silo::names::flags).values;
  for (std::size_t i = 0; i < 3000; ++i) {
    ASSERT_NEAR(q[i], 0.1, 1e-6) << i;
    if (i < 999) {
      EXPECT_TRUE(static_cast<unsigned>(fl[i]) & silo::flag_edge);
    }
  }
  EXPECT_FALSE(static_cast<unsigned>(fl[1000]) & silo::flag_edge);

  // The zero-padded reference does spike: pad, smooth, differentiate, and look at t = 0.
  const sa::BartlettWindow w{500};
  std::vector<double> padded(2000, 0.0);
  padded.insert(padded.end(), s.m.begin(), s.m.end());
  const auto ms = sa::smooth(padded, w);
  std::vector<double> tp;
  for (std::size_t i = 0; i < padded.size(); ++i) tp.push_back((static_cast<double>(i) - 2000) * 1e-3);
  const auto dq = sa::smooth(sa::derivative(tp, ms), w);
  EXPECT_GT(dq[2000], 3.0);
}

TEST(Discharge, JitteredTimeStampsHandled) {
  const auto s = make_discharge(0.1, 0, 5.0, 5.0, 65.0, 0.0, 3, 1000, 0.3);
  const auto r = sa::analyze_discharge(s.t, s.m, {}, sa::DischargeOptions{});
  for (double t = 7; t < 53; t += 0.5) EXPECT_NEAR(at(r.table, silo::names::flow_rate, t), 0.1, 1e-6) << t;
}

TEST(Discharge, FillHeightAndNormalisedForceForHardGrains) {
  silo::calibration_record::MassHeight mh;
  mh.id = "test";
  mh.kind = "linear";
  mh.silo_diameter = 0.144;
  mh.particle_density = 1000;
  mh.packing_fraction = 0.6;
  const double area_density = 1000 * 0.6 * silo::pi * 0.144 * 0.144 / 4;  // kg/m
  const auto s = make_discharge(0.1, 0, 5.0, 5.0, 65.0, 1e-3);
  sa::DischargeOptions o;
  o.mass_height = mh;
  const auto r = sa::analyze_discharge(s.t, s.m, s.f, o);
  const double W = silo::standard_gravity * area_density * 0.144;
  EXPECT_NEAR(r.column_weight, W, 1e-9 * W);
  EXPECT_NEAR(at(r.table, silo::names::fill_height, 2.0), 5.0 / area_density, 1e-3);
  EXPECT_NEAR(at(r.table, silo::names::fill_height, 30.0), (5.0 - 2.5) / area_density, 1e-3);
  // The synthetic force is 0.5 g m_in: half the hydrostatic reference.
  EXPECT_NEAR(at(r.table, silo::names::basal_force_normalized, 30.0),
              0.5 * at(r.table, "basal_force_hydrostatic_normalized", 30.0) * 9.81 / silo::standard_gravity, 1e-3);
}

TEST(HeightModel, CubicInverseAndExtrapolationFlag) {
  silo::calibration_record::MassHeight mh;
  mh.kind = "cubic";
  mh.coefficients = {0.0, 0.1, -0.002, 1e-5};
  mh.mass_min = 0;
  mh.mass_max = 20;
  const sa::HeightModel hm(mh);
  const double m = hm.mass(0.144);
  EXPECT_NEAR(hm.height(m), 0.144, 1e-12);
  bool ex = false;
  hm.height(25, &ex);
  EXPECT_TRUE(ex);
  hm.height(10, &ex);
  EXPECT_FALSE(ex);
  EXPECT_NEAR(hm.column_weight(0.144), silo::standard_gravity * m, 1e-12);
  EXPECT_THROW(hm.column_weight(), silo::ConfigError);  // no D_silo in a cubic record
}

TEST(Repair, DuplicatesDroppedGapsAndNaNsInterpolatedAndLogged) {
  auto s = make_discharge(0.1, 0, 5.0, 5.0, 65.0, 1e-3);
  s.t.insert(s.t.begin() + 20000, s.t[20000]);  // a duplicate frame
  s.m.insert(s.m.begin() + 20000, s.m[20000]);
  s.f.insert(s.f.begin() + 20000, s.f[20000]);
  s.t.erase(s.t.begin() + 30000, s.t.begin() + 30050);  // 50 ms gap
  s.m.erase(s.m.begin() + 30000, s.m.begin() + 30050);
  s.f.erase(s.f.begin() + 30000, s.f.begin() + 30050);
  s.m[40000] = std::nan("");
  const auto r = sa::analyze_discharge(s.t, s.m, s.f, sa::DischargeOptions{});
  std::map<std::string, std::int64_t> kinds;
  for (const auto& e : r.events) kinds[e.kind] += e.count;
  EXPECT_EQ(kinds["duplicate_time"], 1);
  EXPECT_EQ(kinds["gap_interpolated"], 50);
  EXPECT_EQ(kinds["nan_value"], 1);
  EXPECT_EQ(r.table.rows(), 65000u);
  EXPECT_TRUE(static_cast<unsigned>(at(r.table, silo::names::flags, 30.02)) & silo::flag_gap);
  EXPECT_NEAR(at(r.table, silo::names::flow_rate, 30.02), 0.1, 5e-4);
}

TEST(Repair, BadInputIsAClearError) {
  const auto s = make_discharge(0.1, 0, 5.0, 5.0, 65.0, 1e-3);
  const sa::DischargeOptions o;
  {
    auto b = s;
    std::swap(b.t[100], b.t[101]);
    EXPECT_THROW(sa::analyze_discharge(b.t, b.m, {}, o), silo::InputError);
  }
  {
    auto b = s;
    b.t.erase(b.t.begin() + 1000, b.t.begin() + 2000);  // 1 s gap
    b.m.erase(b.m.begin() + 1000, b.m.begin() + 2000);
    EXPECT_THROW(sa::analyze_discharge(b.t, b.m, {}, o), silo::InputError);
  }
  {
    auto b = s;
    b.t[5] = std::nan("");
    EXPECT_THROW(sa::analyze_discharge(b.t, b.m, {}, o), silo::InputError);
  }
  {
    const std::vector<double> t(s.t.begin(), s.t.begin() + 1500), m(s.m.begin(), s.m.begin() + 1500);
    EXPECT_THROW(sa::analyze_discharge(t, m, {}, o), silo::NumericalError);  // shorter than 2 windows
  }
  {
    const auto flat = make_discharge(0.0, 0, 5.0, 5.0, 65.0, 1e-3);
    EXPECT_THROW(sa::analyze_discharge(flat.t, flat.m, {}, o), silo::NumericalError);  // never rises
  }
  {
    std::vector<double> m(s.m.size() - 1);
    EXPECT_THROW(sa::analyze_discharge(s.t, m, {}, o), silo::InputError);
  }
}

TEST(HeightModel, AgreesWithTheCalibrationRecord) {
  // silo::core's MassHeight::height() is an independent implementation of the same relation.
  silo::calibration_record::MassHeight lin;
  lin.kind = "linear";
  lin.silo_diameter = 0.144;
  lin.particle_density = 1030;
  lin.packing_fraction = 0.62;
  silo::calibration_record::MassHeight cub;
  cub.kind = "cubic";
  cub.coefficients = {0.01, 0.09, -0.001, 2e-5};
  cub.mass_min = 0;
  cub.mass_max = 15;
  cub.covariance.assign(16, 0.0);
  cub.covariance[0] = 1e-6;  // var c0 only: sigma_h = 1 mm everywhere
  const sa::HeightModel hl(lin), hc(cub);
  for (double m = 0.5; m < 15; m += 0.5) {
    EXPECT_NEAR(hl.height(m), lin.height(m), 1e-15);
    EXPECT_NEAR(hc.height(m), cub.height(m), 1e-15);
  }
  EXPECT_NEAR(hc.height_sigma(7.0), 1e-3, 1e-15);
}

TEST(Discharge, StartAndEndRobustAgainstNoiseAndSpikes) {
  // 20 g white noise (twenty times the rig's) and a few 5 kg single-sample spikes (a knock on
  // the scale): the start and end stay within a tenth of a second.
  auto s = make_discharge(0.1, 0, 6.0, 5.0, 65.0, 0.02, 9);
  for (std::size_t i : {1000u, 3000u, 30000u, 60000u}) s.m[i] += 5.0;
  const auto r = sa::analyze_discharge(s.t, s.m, {}, sa::DischargeOptions{});
  EXPECT_NEAR(r.start_time, 6.0, 0.1);
  EXPECT_NEAR(r.end_time, 56.0, 0.1);
  EXPECT_NEAR(at(r.table, silo::names::flow_rate, 20.0), 0.1, 0.01);
}
