// Coverage of the calibration uncertainties over many noise draws, beyond what ctest can afford:
// for each fit and number of points, the fraction of draws whose truth lies within 1 and 2 reported
// sigma, against Student's t with the fit's degrees of freedom; and the time per fit.
// Usage: calibration_coverage [draws]   (bench/README-calibration.md)
#include <gsl/gsl_cdf.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "silo/calibration/grain_mass.hpp"
#include "silo/calibration/load_cell.hpp"
#include "silo/calibration/mass_height.hpp"
#include "silo/calibration/uncertainty.hpp"

namespace cal = silo::calibration;

namespace {

struct Tally {
  int one = 0, two = 0, n = 0;
  void add(double z) {
    one += z < 1;
    two += z < 2;
    ++n;
  }
};

void row(const char* what, int points, int dof, const Tally& t, double us_per_fit) {
  const double p1 = 1 - 2 * gsl_cdf_tdist_Q(1.0, dof), p2 = 1 - 2 * gsl_cdf_tdist_Q(2.0, dof);
  const double se1 = std::sqrt(p1 * (1 - p1) / t.n);
  std::printf("| %-28s | %6d | %4d | %.4f | %.4f | %+5.1f | %.4f | %.4f | %8.2f |\n", what, points, dof,
              t.one / double(t.n), p1, (t.one / double(t.n) - p1) / se1, t.two / double(t.n), p2, us_per_fit);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  const int draws = argc > 1 ? std::atoi(argv[1]) : 20000;
  std::mt19937_64 rng(20261213);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::printf("coverage over %d draws; z = |estimate - truth| / reported sigma; dev = (observed - t) / binomial se\n\n",
              draws);
  std::printf("| %-28s | %6s | %4s | %-6s | %-6s | %5s | %-6s | %-6s | %8s |\n", "fit / quantity", "points", "dof",
              "z<1", "t: z<1", "dev", "z<2", "t: z<2", "us/fit");
  std::printf("|%s|\n", std::string(104, '-').c_str());

  // Load cell: k levels 0..5 kg loading and unloading, noise 12 counts, gain 2.5e-4 N/count.
  for (int levels : {3, 6, 11}) {
    Tally gain, value;
    cal::LoadCellFitOptions o;
    o.id = "bench";
    o.channel = "basal_force";
    const double g = 2.5e-4, off = -1.75;
    const auto t0 = std::chrono::steady_clock::now();
    int points = 0;
    for (int d = 0; d < draws; ++d) {
      cal::LoadCellPoints pts;
      for (int i = 0; i < levels; ++i)
        for (auto dir : {cal::Direction::loading, cal::Direction::unloading}) {
          const double m = 5.0 * i / (levels - 1);
          pts.points.push_back({m, (m * silo::standard_gravity - off) / g + 12.0 * gauss(rng), dir, 0});
        }
      const auto fit = cal::fit_load_cell(pts, o);
      gain.add(std::abs(fit.record.gain - g) / fit.record.gain_se);
      const auto v = cal::calibrated(fit.record, (40.0 - off) / g);
      value.add(std::abs(v.value - 40.0) / v.sigma);
      points = static_cast<int>(pts.points.size());
    }
    const double us = 1e6 * seconds_since(t0) / draws;
    row("load cell: gain", points, points - 2, gain, us);
    row("load cell: value at 40 N", points, points - 2, value, us);
  }

  // Cubic mass-height: n masses on [0.3, 7.3] kg, noise 2 mm.
  for (int n : {6, 10, 30}) {
    Tally h_mid, h_end;
    cal::CubicMassHeightOptions o;
    o.id = "bench";
    const auto truth = [](double m) { return 0.005 + m * (0.105 + m * (-0.0012 + m * 4e-5)); };
    const auto t0 = std::chrono::steady_clock::now();
    for (int d = 0; d < draws; ++d) {
      cal::MassHeightPairs p;
      for (int i = 0; i < n; ++i) {
        const double m = 0.3 + 7.0 * i / (n - 1);
        p.pairs.push_back({m, truth(m) + 0.002 * gauss(rng), 0});
      }
      const auto fit = cal::fit_cubic_mass_height(p, o);
      const auto a = cal::fill_height_estimate(fit.record, 3.8), b = cal::fill_height_estimate(fit.record, 7.2);
      h_mid.add(std::abs(a.value - truth(3.8)) / a.sigma);
      h_end.add(std::abs(b.value - truth(7.2)) / b.sigma);
    }
    const double us = 1e6 * seconds_since(t0) / draws;
    row("cubic: h(3.8 kg)", n, n - 4, h_mid, us);
    row("cubic: h(7.2 kg)", n, n - 4, h_end, us);
  }

  // Grain mass: k weighings of 200 grains, 1 % spread.
  for (int k : {3, 5, 20}) {
    Tally t;
    cal::GrainMassOptions o;
    o.id = "bench";
    const auto t0 = std::chrono::steady_clock::now();
    for (int d = 0; d < draws; ++d) {
      std::vector<double> w(static_cast<std::size_t>(k));
      for (double& x : w) x = 0.035 * (1 + 0.01 * gauss(rng));
      const auto r = cal::estimate_grain_mass(w, o);
      t.add(std::abs(r.record.mass - 0.035 / 200) / r.record.sem);
    }
    row("grain mass: per grain", k, k - 1, t, 1e6 * seconds_since(t0) / draws);
  }
  return 0;
}
