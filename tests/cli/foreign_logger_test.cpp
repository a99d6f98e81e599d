// A lab's own logger, end to end through the silo CLI: a CSV of raw counts from two load cells
// (time_s, bottom_counts, scale_counts) with the defects of a real rig, the two multi-point
// calibration CSVs, and the run's metadata in a TOML file. `silo calibrate load-cell` x 2 ->
// `silo import --map ...:counts --metadata` -> `silo analyze -c -c` -> `silo fit steady` and
// `silo fit gradient`, with no geometry on any command line after the import. The truth is
// analytic: Q falls linearly with h, F_b follows Janssen's saturation with the mass in the silo.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "silo/core/names.hpp"
#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
namespace sr = silo::results;

namespace {

// The silo and its grains (glass beads of 2 mm, so that the grains' Poisson noise on Q is small).
constexpr double g0 = 9.80665;           // calibration masses weigh m g0 on the basal cell
constexpr double g = 9.81;               // the grains' fall
constexpr double silo_diameter = 0.144;  // m
constexpr double rho_p = 2500, phi = 0.6;
constexpr double area_density = rho_p * phi * 3.141592653589793 * silo_diameter * silo_diameter / 4;  // kg/m
constexpr double h0 = 0.6;               // m: 4.17 D_silo, as in the paper
constexpr double grain_mass = 1.047e-5;  // kg: 2 mm glass bead
constexpr double q0 = 0.30;              // kg/s: Q(h) = q0 + dq_dh h
constexpr double net_gradient = 0.06;    // kg/s: <dQ/dh> D_silo
constexpr double dq_dh = net_gradient / silo_diameter;
constexpr double janssen_mass = 4.0;  // kg: F_b = g M_s (1 - exp(-M / M_s))
constexpr double t_open = 3.0;        // s of recording before the orifice opens
constexpr double fall_delay = 0.35;   // s from the orifice to the scale
// The two cells as they really are (the calibration CSVs are read through them).
constexpr double basal_gain = 2.5e-4, basal_zero = 7000;  // N/count, counts at zero load
constexpr double scale_gain = 1e-5, scale_zero = -3000;   // kg/count

double q_true(double h) { return q0 + dq_dh * h; }
// Mass in the silo: dM/dt = -Q(M / A), so h(t) = (h0 + q0/G) exp(-G t / A) - q0/G.
double mass_in_silo(double t) {
  if (t <= t_open) return h0 * area_density;
  const double c = q0 / dq_dh;
  const double h = (h0 + c) * std::exp(-dq_dh * (t - t_open) / area_density) - c;
  return std::max(0.0, h) * area_density;
}
double basal_true(double t) { return g * janssen_mass * (1 - std::exp(-mass_in_silo(t) / janssen_mass)); }
double empty_time() { return t_open + area_density / dq_dh * std::log((h0 + q0 / dq_dh) / (q0 / dq_dh)); }

// The logger's file: 1 kHz, counts = value / gain + zero + drift + 50 Hz hum + noise, with grain
// impacts on the scale, gaps, duplicated lines and a few empty or non-finite cells.
void write_logger_csv(const fs::path& file) {
  std::mt19937_64 rng(20261221);
  std::normal_distribution<double> noise(0, 30);
  std::ofstream out(file);
  out << "time_s,bottom_counts,scale_counts\n";
  const double t_end = empty_time() + fall_delay + 3;
  const double v_impact = g * fall_delay;
  double landed = 0;  // mass on the scale, grain by grain
  const std::vector<std::pair<double, double>> gaps = {{5.2, 0.04},  {11.7, 0.12}, {17.3, 0.07},
                                                       {24.9, 0.15}, {31.4, 0.05}, {36.0, 0.09}};
  std::size_t line = 1;
  for (long i = 0;; ++i) {
    const double t = static_cast<double>(i) * 1e-3;
    if (t > t_end) break;
    // Grains leaving the orifice in this millisecond land fall_delay later: Poisson, whole grains.
    const double expected = (mass_in_silo(t - fall_delay - 1e-3) - mass_in_silo(t - fall_delay)) / grain_mass;
    const long arriving = expected > 0 ? std::poisson_distribution<long>(expected)(rng) : 0;
    landed += static_cast<double>(arriving) * grain_mass;
    const double impact = static_cast<double>(arriving) * grain_mass * v_impact / 1e-3 / g;  // apparent kg
    const double hum = std::sin(2 * 3.141592653589793 * 50 * t);
    const double bottom = basal_true(t) / basal_gain + basal_zero + 2 * t + 20 * hum + noise(rng);
    const double scale = (landed + impact) / scale_gain + scale_zero + 1 * t + 20 * hum + noise(rng);
    bool in_gap = false;
    for (const auto& [start, length] : gaps) in_gap |= t >= start && t < start + length;
    if (in_gap) continue;
    char row[96];
    std::snprintf(row, sizeof row, "%.4f,%ld,%ld", t, std::lround(bottom), std::lround(scale));
    std::string text = row;
    ++line;
    // A few cells the logger could not fill, during the discharge.
    if (i == 8000) text = "8.0000,," + std::to_string(std::lround(scale));
    if (i == 12001) text = "12.0010," + std::to_string(std::lround(bottom)) + ",nan";
    if (i == 12002) text = "12.0020," + std::to_string(std::lround(bottom)) + ",nan";
    if (i == 20500) text = "20.5000,NA," + std::to_string(std::lround(scale));
    if (i == 27333) text = "27.3330," + std::to_string(std::lround(bottom)) + ",inf";
    if (i == 30000) text = "30.0000," + std::to_string(std::lround(bottom)) + ",";
    out << text << "\n";
    if (i % 1499 == 700) out << text << "\n";  // the logger wrote the line twice: a duplicate stamp
  }
}

// Multi-point calibration CSVs: known masses on each cell, up and down, read through the cell.
void write_calibration_csvs(const fs::path& dir) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0, 3);  // a reading is averaged over many samples
  std::ofstream basal(dir / "bottom_points.csv");
  basal << "mass_kg,counts,direction\n";
  for (double m : {0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 3.0, 2.0, 1.0, 0.5, 0.0}) {
    basal << m << "," << std::lround(m * g0 / basal_gain + basal_zero + noise(rng)) << ","
          << "\n";
  }
  std::ofstream scale(dir / "scale_points.csv");
  scale << "mass_kg,counts\n";
  for (double m : {0.0, 2.0, 5.0, 10.0, 15.0, 20.0, 15.0, 10.0, 5.0, 2.0, 0.0}) {
    scale << m << "," << std::lround(m / scale_gain + scale_zero + noise(rng)) << "\n";
  }
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

TEST(ForeignLogger, RawCountsCalibratedImportedAnalysedAndFittedWithoutRetypingTheGeometry) {
  TempDir tmp;
  const fs::path dir = tmp.path;
  write_logger_csv(dir / "log.csv");
  write_calibration_csvs(dir);
  {
    std::ofstream md(dir / "run.toml");
    md << "material = \"glass beads\"\ngrain_diameter = 0.002\nparticle_density = " << rho_p
       << "\npacking_fraction = " << phi << "\nsilo_diameter = " << silo_diameter
       << "\norifice_diameter = 0.02\nunit_grain_mass = " << grain_mass << "\nfill_protocol = \"fast\"\n";
  }

  auto r = run_silo("calibrate load-cell bottom_points.csv --channel basal_force --id bottom-cell -o bottom.toml", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  r = run_silo("calibrate load-cell scale_points.csv --channel discharged_mass --id scale-cell -o scale.toml", dir);
  ASSERT_EQ(r.code, 0) << r.err;

  // Counts stay counts; no calibration at import (it comes at analysis).
  r = run_silo(
      "import log.csv --map basal_force=bottom_counts:counts --map discharged_mass=scale_counts:counts "
      "--metadata run.toml -o raw.h5",
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("missing values 6"), std::string::npos) << r.out;
  const auto raw = sr::read(dir / "raw.h5");
  ASSERT_TRUE(raw.raw);
  EXPECT_EQ(raw.metadata.source, sr::Source::import);
  EXPECT_EQ(raw.metadata.material, "glass beads");
  EXPECT_DOUBLE_EQ(raw.metadata.silo_diameter, silo_diameter);
  for (const auto& ch : raw.raw->channels) {
    EXPECT_TRUE(ch.values.empty()) << ch.name;  // counts only: no unit, no calibration yet
    EXPECT_TRUE(ch.calibration_id.empty()) << ch.name;
    ASSERT_EQ(ch.counts.size(), raw.raw->frames()) << ch.name;
  }
  std::size_t missing_events = 0, lines_named = 0;
  for (const auto& e : raw.events)
    if (e.kind == "missing_value") {
      ++missing_events;
      lines_named += e.detail.rfind("line", 0) == 0;  // "line 7967: ..." or "lines 11851-11852: ..."
    }
  EXPECT_EQ(missing_events, 5u);  // the two nan cells are one run
  EXPECT_EQ(lines_named, missing_events);

  // The analysis converts the counts with the records and repairs the gaps and missing cells.
  r = run_silo("analyze raw.h5 -c bottom.toml -c scale.toml -o curves.h5", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto curves = sr::read(dir / "curves.h5");
  ASSERT_TRUE(curves.discharge);
  EXPECT_DOUBLE_EQ(curves.metadata.silo_diameter, silo_diameter);
  std::size_t cited = 0;
  for (const auto& c : curves.metadata.calibrations) cited += c.id == "bottom-cell" || c.id == "scale-cell";
  EXPECT_EQ(cited, 2u);
  std::size_t nan_repairs = 0, gap_repairs = 0;
  for (const auto& e : curves.events) {
    nan_repairs += e.kind == "nan_value";
    gap_repairs += e.kind == "gap_interpolated";
  }
  EXPECT_EQ(nan_repairs, 5u);
  EXPECT_GE(gap_repairs, 6u);

  // Q(h) and F_b against the truth over the paper's window D_silo < h < h0, away from the opening.
  const auto& d = *curves.discharge;
  const auto& t = d.at(silo::names::time).values;
  const auto& q = d.at(silo::names::flow_rate).values;
  const auto& h = d.at(silo::names::fill_height).values;
  const auto& fb = d.at(silo::names::basal_force).values;
  const auto& flags = d.at(silo::names::flags).values;
  const double start = *curves.metadata.extra.get("discharge_start");
  // The grains reach the scale fall_delay after the opening, but their momentum (Q v / g, with
  // v = g fall_delay) lifts the reading at once by Q fall_delay: the line extrapolated back to the
  // tare crosses it at the opening itself.
  EXPECT_NEAR(start, t_open, 0.05);
  constexpr int bins = 8;
  std::vector<double> q_sum(bins, 0), q_truth(bins, 0), n(bins, 0), q_rel, fb_rel;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (static_cast<unsigned>(flags[i]) != 0 || t[i] < start + 1.5 || !(h[i] > silo_diameter && h[i] < h0)) continue;
    q_rel.push_back(std::fabs(q[i] / q_true(h[i]) - 1));
    fb_rel.push_back(std::fabs(fb[i] / basal_true(t[i]) - 1));
    const int b = std::min(bins - 1, static_cast<int>((h[i] - silo_diameter) / (h0 - silo_diameter) * bins));
    q_sum[static_cast<std::size_t>(b)] += q[i];
    q_truth[static_cast<std::size_t>(b)] += q_true(h[i]);
    ++n[static_cast<std::size_t>(b)];
  }
  ASSERT_GT(q_rel.size(), 20000u);  // some 30 s of the discharge
  EXPECT_LT(median(q_rel), 0.01);
  EXPECT_LT(*std::max_element(fb_rel.begin(), fb_rel.end()), 0.01);
  for (int b = 0; b < bins; ++b) {
    const auto k = static_cast<std::size_t>(b);
    ASSERT_GT(n[k], 1000) << "bin " << b;
    EXPECT_NEAR(q_sum[k] / n[k], q_truth[k] / n[k], 0.01 * q_truth[k] / n[k]) << "h bin " << b;
  }

  // The fits take D_silo (and so the window D_silo < h < h0) from the file.
  r = run_silo("fit gradient curves.h5", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  r = run_silo("fit steady curves.h5", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto fitted = sr::read(dir / "curves.h5");
  const sr::FitRecord* gradient = nullptr;
  const sr::FitRecord* steady = nullptr;
  for (const auto& f : fitted.fits) {
    if (f.name == "net_gradient") gradient = &f;
    if (f.name == "steady_flow_rate") steady = &f;
  }
  ASSERT_TRUE(gradient && steady);
  ASSERT_EQ(gradient->parameters.at(0).name, "net_gradient");
  EXPECT_NEAR(gradient->parameters[0].value, net_gradient, 0.03 * net_gradient);
  // Q is not steady here: the steady fit is the mean Q over the window, between its ends.
  EXPECT_GT(steady->parameters.at(0).value, q_true(silo_diameter));
  EXPECT_LT(steady->parameters.at(0).value, q_true(h0));
}
