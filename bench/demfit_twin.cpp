// demfit_twin [--config silo.toml] [--grains N] [--orifice D] [--max-time s] [--youngs Y] [--restitution e]
//             [--bounds "youngs_modulus=lo:hi,restitution=lo:hi"] [--points n] [--jobs j] [--work DIR]
//             [--direct] [--probe] [--packing] [--seed s]
// The twin experiment of the DEM calibration (bench/README-demfit.md): a DEM run at known (Y_m, e_n)
// plays the experiment; the surrogate fit (or --direct, Ceres with the DEM in the loop) recovers them.
// Prints the recovered values, their errors, the pulls and the wall time of design and fit.
// --probe: one run at the truth, printing its h range and mean Q (to size a reduced silo).
// The experiment is filled with seed 2 (another packing than the design's: a real experiment is not
// the DEM's packing); each design point fills its own packing with its own seed (--packing: one
// shared packing of seed --seed, re-settled at every point).
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "silo/calibration/dem_fit.hpp"
#include "silo/core/error.hpp"
#include "silo/core/names.hpp"

namespace cal = silo::calibration;
namespace sim = silo::simulation;

int main(int argc, char** argv) try {
  sim::SiloConfig base;
  base.silo_diameter = 0.08;
  base.orifice_diameter = 0.04;
  base.silo_height = 0.4;
  base.grains = 600;
  base.fill_batches = 2;
  base.settle_energy = 1e-5;
  base.max_discharge_time = 2;
  base.sample_interval = 0.05;
  base.friction = 0.3;
  double y_true = 2e5, e_true = 0.5;
  std::string bounds = "youngs_modulus=5e4:8e5,restitution=0.2:0.8", work = "demfit_twin_runs";
  std::size_t points = 0;
  int jobs = 0;
  bool direct = false, probe = false, packing = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&] {
      if (i + 1 >= argc) throw silo::InputError(a + " needs a value");
      return std::string(argv[++i]);
    };
    if (a == "--config") {
      base = sim::load_silo_config(next());
    } else if (a == "--grains") base.grains = std::stoul(next());
    else if (a == "--orifice") base.orifice_diameter = std::stod(next());
    else if (a == "--max-time") base.max_discharge_time = std::stod(next());
    else if (a == "--youngs") y_true = std::stod(next());
    else if (a == "--restitution") e_true = std::stod(next());
    else if (a == "--bounds") bounds = next();
    else if (a == "--points") points = std::stoul(next());
    else if (a == "--jobs") jobs = std::stoi(next());
    else if (a == "--work") work = next();
    else if (a == "--direct") direct = true;
    else if (a == "--probe") probe = true;
    else if (a == "--packing") packing = true;
    else if (a == "--seed") base.seed = std::stoull(next());
    else throw silo::InputError("unknown option " + a);
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  auto truth = base;
  truth.youngs_modulus = y_true;
  truth.restitution = e_true;
  truth.threads = 1;
  truth.seed = base.seed + 1;
  const auto experiment = sim::run_silo(truth);
  const auto& h = experiment.discharge->at(silo::names::fill_height).values;
  const auto& q = experiment.discharge->at(silo::names::flow_rate).values;
  double qm = 0;
  for (double v : q) qm += v / static_cast<double>(q.size());
  std::printf("experiment (DEM at Y_m = %.4g Pa, e_n = %.3g): %zu grains, h %.4f -> %.4f m, mean Q %.4g kg/s, %s, %.1f s\n",
              y_true, e_true, base.grains, h.front(), h.back(), qm,
              experiment.metadata.dem.get_text("termination").value_or("?").c_str(), seconds());
  if (probe) return 0;

  cal::DemFitOptions o;
  o.parameters = cal::parse_dem_parameters(bounds);
  o.work_dir = work;
  o.jobs = jobs;
  o.design_points = points;
  o.objective.grid_points = 10;
  if (packing) o.packing = std::string(work) + "/packing.bin";
  o.on_message = [](const std::string& m) { std::fprintf(stderr, "  %s\n", m.c_str()); };
  cal::DemFitResult r;
  double t_design = 0;
  if (direct) {
    r = cal::fit_dem_direct(experiment, base, o);
  } else {
    const double t1 = seconds();
    const auto made = cal::run_design(base, o, 0, static_cast<std::size_t>(-1));
    t_design = seconds() - t1;
    std::printf("design: %zu DEM runs made in %.1f s\n", made, t_design);
    r = cal::fit_dem_surrogate(experiment, base, o);
  }
  std::printf("%s", cal::summarize(r).c_str());
  std::printf("%-16s %12s %12s %12s %8s\n", "parameter", "true", "fitted", "std_error", "pull");
  const double truths[] = {y_true, e_true};
  for (std::size_t i = 0; i < r.fit.parameters.size() && i < 2; ++i) {
    const auto& p = r.fit.parameters[i];
    const double t = p.name == "youngs_modulus" ? y_true : p.name == "restitution" ? e_true : truths[i];
    std::printf("%-16s %12.4g %12.4g %12.3g %8.2f\n", p.name.c_str(), t, p.value, p.std_error, (p.value - t) / p.std_error);
  }
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const double cpu = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                     1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  std::printf("wall time: design %.1f s, total %.1f s; CPU (user+sys) %.1f s (%s path)\n", t_design, seconds(), cpu,
              direct ? "direct" : "surrogate");
  return 0;
} catch (const silo::Error& e) {
  std::fprintf(stderr, "demfit_twin: error: %s\n", e.what());
  return 1;
}
