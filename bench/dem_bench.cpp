// dem_bench CONFIG.toml [--threads 1,2] [--perf-time 0.3] [--full] [--packing FILE] [--orifice D]
//           [--max-time s] [--save OUT.h5]
// The reduced-silo benchmark of the built-in DEM (bench/README-simulation.md):
//  1. fills the silo once (or reuses --packing),
//  2. measures particle-steps per second of the discharge for each thread count,
//  3. with --full: the whole discharge, and Q at several fill heights with the slope <dQ/dh> D_silo
//     (the paper's central finding: constant Q for hard frictional grains, Q falling with h for soft
//     low-friction ones).
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/core/results.hpp"
#include "silo/simulation/silo_run.hpp"

namespace sim = silo::simulation;

namespace {
// CPU seconds of this process (all threads): on a shared machine wall time says little.
double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

std::vector<int> parse_list(const std::string& s) {
  std::vector<int> v;
  std::size_t p = 0;
  while (p < s.size()) {
    const auto q = s.find(',', p);
    v.push_back(std::atoi(s.substr(p, q - p).c_str()));
    if (q == std::string::npos) break;
    p = q + 1;
  }
  return v;
}

// Least-squares line y = a + b x: slope b, intercept a and the standard error of b from the scatter.
struct Line {
  double slope, intercept, slope_error;
};
Line line_fit(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sx += x[i]; sy += y[i]; sxx += x[i] * x[i]; sxy += x[i] * y[i];
  }
  const double var_x = sxx - sx * sx / n;
  const double slope = (sxy - sx * sy / n) / var_x;
  const double icpt = (sy - slope * sx) / n;
  double ss = 0;
  for (std::size_t i = 0; i < x.size(); ++i) ss += std::pow(y[i] - icpt - slope * x[i], 2);
  return {slope, icpt, std::sqrt(ss / (n - 2) / var_x)};
}
}  // namespace

int main(int argc, char** argv) try {
  if (argc < 2) {
    std::fprintf(stderr, "usage: dem_bench CONFIG.toml [--threads 1,2] [--perf-time s] [--full] [--packing FILE]\n");
    return 2;
  }
  const std::filesystem::path config_path = argv[1];
  std::vector<int> threads{1, 2};
  double perf_time = 0.3;
  bool full = false;
  double orifice = 0, max_time = 0;  // overrides of silo.orifice_diameter and run.max_time
  std::filesystem::path packing, save;  // save: results file of the full discharge
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--threads" && i + 1 < argc) threads = parse_list(argv[++i]);
    else if (a == "--perf-time" && i + 1 < argc) perf_time = std::atof(argv[++i]);
    else if (a == "--full") full = true;
    else if (a == "--save" && i + 1 < argc) save = argv[++i];
    else if (a == "--orifice" && i + 1 < argc) orifice = std::atof(argv[++i]);
    else if (a == "--max-time" && i + 1 < argc) max_time = std::atof(argv[++i]);
    else if (a == "--packing" && i + 1 < argc) packing = argv[++i];
    else throw silo::ConfigError("unknown argument " + a);
  }
  auto config = sim::load_silo_config(config_path);
  if (orifice > 0) config.orifice_diameter = orifice;
  if (max_time > 0) config.max_discharge_time = max_time;
  const auto ts = sim::time_step(config);
  if (packing.empty()) packing = config_path.stem().string() + ".packing";
  std::printf("# %s: D_silo/d = %.3g, D/d = %.3g, Y = %.3g Pa, e_n = %.2f, mu = %.3g, mu_F = %.2f\n",
              config_path.filename().c_str(), config.silo_diameter / config.grain_diameter,
              config.orifice_diameter / config.grain_diameter, config.youngs_modulus, config.restitution,
              config.friction, config.filling_friction);
  std::printf("# dt = %.4g s = t_c/%.1f (t_c = %.4g s at %.3g m/s)\n", ts.dt, ts.contact_time / ts.dt,
              ts.contact_time, ts.impact_speed);
  std::fflush(stdout);
  if (!std::filesystem::exists(packing)) {
    sim::SiloControl fill;
    fill.fill_only = true;
    fill.packing_out = packing;
    const auto f = sim::run_silo(config, fill);
    std::printf("# filled %s: %.0f grains, phi = %.4f, h0 = %.4g m (h0/D_silo = %.2f), %.1f s wall\n",
                packing.c_str(), f.metadata.dem.get("grains_total").value_or(0), f.metadata.packing_fraction,
                f.metadata.fill_height, f.metadata.fill_height / config.silo_diameter,
                f.metadata.dem.get("wall_seconds").value_or(0));
  } else {
    std::printf("# reusing packing %s\n", packing.c_str());
  }
  std::fflush(stdout);

  std::printf("\n%-8s %14s %10s %12s %10s %16s\n", "threads", "particle-steps", "wall [s]", "p-steps/s",
              "cpu [s]", "p-steps/cpu-s");
  for (int t : threads) {
    auto c = config;
    c.threads = t;
    c.max_discharge_time = perf_time;
    sim::SiloControl ctl;
    ctl.packing_in = packing;
    const double cpu0 = cpu_seconds();
    const auto r = sim::run_silo(c, ctl);
    const double cpu = cpu_seconds() - cpu0;
    const auto& d = r.metadata.dem;
    const double ps = d.get("discharge_particle_steps").value_or(0);
    std::printf("%-8d %14.4g %10.3f %12.4g %10.3f %16.4g\n", t, ps, d.get("discharge_wall_seconds").value_or(0),
                d.get("particle_steps_per_second").value_or(0), cpu, ps / cpu);
    std::fflush(stdout);
  }
  // Hook for the LIGGGHTS comparison (issue: LIGGGHTS side by side): run bench/dem_liggghts.sh on
  // the same case when `liggghts` is on PATH and print its particle-steps/s and Q next to these.
  // The comparison itself is a separate issue; this is where its figures go.
  if (std::system("command -v liggghts >/dev/null 2>&1") == 0)
    std::printf("# LIGGGHTS: installed, side-by-side run not implemented yet (hook: bench/dem_liggghts.sh)\n");
  else
    std::printf("# LIGGGHTS: not installed, comparison skipped (hook: bench/dem_liggghts.sh)\n");

  if (!full) return 0;
  auto c = config;
  c.threads = threads.back();
  sim::SiloControl ctl;
  ctl.packing_in = packing;
  const auto r = sim::run_silo(c, ctl);
  if (!save.empty()) silo::results::write(save, r);
  const auto& tab = *r.discharge;
  const auto& t = tab.at(silo::names::time).values;
  const auto& q = tab.at(silo::names::flow_rate).values;
  const auto& h = tab.at(silo::names::fill_height).values;
  const auto& fbn = tab.at(silo::names::basal_force_normalized).values;
  const double dsilo = config.silo_diameter;
  std::printf("\n# full discharge: %s after %.2f s, %.1f s wall, %.4g p-steps/s\n",
              r.metadata.dem.get_text("termination").value_or("?").c_str(), t.empty() ? 0.0 : t.back() + 0.05,
              r.metadata.dem.get("wall_seconds").value_or(0), r.metadata.dem.get("particle_steps_per_second").value_or(0));
  std::printf("%-10s %10s %12s %10s %8s\n", "h/D_silo", "t [s]", "Q [kg/s]", "F_b/W", "windows");
  // Q averaged in bins of h/D_silo of width 0.25, skipping the start-up (first 0.3 s).
  const double h_start = h.empty() ? 0 : h.front() / dsilo;
  std::vector<double> hx, qy;
  for (double hb = std::floor(h_start * 4) / 4; hb >= 0.5; hb -= 0.25) {
    double qs = 0, ts_ = 0, fs = 0;
    int n = 0;
    for (std::size_t i = 0; i < q.size(); ++i)
      if (t[i] > 0.3 && h[i] / dsilo <= hb + 0.125 && h[i] / dsilo > hb - 0.125) {
        qs += q[i]; ts_ += t[i]; fs += fbn[i]; ++n;
      }
    if (n == 0) continue;
    std::printf("%-10.2f %10.2f %12.5f %10.4f %8d\n", hb, ts_ / n, qs / n, fs / n, n);
  }
  // The slope of Q(h) over the flowing part with h between 1 D_silo and h0 - 0.25 D_silo.
  for (std::size_t i = 0; i < q.size(); ++i)
    if (t[i] > 0.3 && h[i] / dsilo >= 1.0 && h[i] / dsilo <= h_start - 0.25) {
      hx.push_back(h[i]);
      qy.push_back(q[i]);
    }
  if (hx.size() >= 3) {
    const auto fit = line_fit(hx, qy);
    double qmean = 0;
    for (double v : qy) qmean += v;
    qmean /= static_cast<double>(qy.size());
    std::printf("# <dQ/dh> D_silo = %.4f +- %.4f kg/s; relative to <Q> = %.4f kg/s: %.3f +- %.3f"
                " (%zu windows, 1 <= h/D_silo <= %.2f)\n",
                fit.slope * dsilo, fit.slope_error * dsilo, qmean, fit.slope * dsilo / qmean,
                fit.slope_error * dsilo / qmean, hx.size(), h_start - 0.25);
  }
  return 0;
} catch (const silo::Error& e) {
  std::fprintf(stderr, "dem_bench: error: %s\n", e.what());
  return 1;
}
