// silo fit dem: the DEM's soft-grain parameters (Y_m, e_n, mu) fitted to a measured discharge
// (docs/dem-calibration.md). Thin over silo::calibration's dem_fit.
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "silo/dem_fit/dem_fit.hpp"
#include "silo/core/error.hpp"

namespace silo::app {

void add_fit_dem_subcommand(CLI::App& fit) {
  struct Args {
    std::string experiment, config, fit = "youngs_modulus,restitution", output = "dem_fit.h5", work = "demfit_runs";
    std::string design = "lhs", points, packing, outputs = "summary";
    std::size_t design_points = 0, grid_points = 20, bootstrap = 400;
    int surface_order = 2;
    std::uint64_t seed = 1;
    int jobs = 0, max_iterations = 30;
    double h_min = not_given, h_max = not_given, floor = 0.01, run_noise = 1.0, shrinkage = 0.0;
    bool direct = false, design_only = false, merge = false, no_flow_rate = false, no_basal_force = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = fit.add_subcommand("dem", "the DEM's Y_m, e_n, mu fitted to a measured discharge (docs/dem-calibration.md)");
  cmd->add_option("--experiment", a->experiment, "measured run or average with /discharge (fill_height, flow_rate, "
                                                 "basal_force_normalized, optional _sem/_std bands)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--config", a->config, "DEM configuration (TOML, docs/dem-model.md); reduced sizes are fine")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--fit", a->fit, "parameters to fit, with optional bounds: youngs_modulus[=lo:hi],restitution,friction")
      ->capture_default_str();
  cmd->add_option("-o,--output", a->output, "results file of the best run with the fit in /fits/dem")->capture_default_str();
  cmd->add_option("--work-dir", a->work, "where the design runs are kept (point_NNNN.h5)")->capture_default_str();
  cmd->add_option("--design", a->design, "lhs (Latin hypercube) or grid")->capture_default_str()->check(CLI::IsMember({"lhs", "grid"}));
  cmd->add_option("--design-points", a->design_points, "lhs points (0: 2 (p+1)(p+2)/2) or grid levels (0: 3)")
      ->check(CLI::Range(0, 10000))
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "seed of the Latin hypercube")->capture_default_str();
  cmd->add_option("--points", a->points, "with --design-only: run only design points i..j (inclusive)");
  cmd->add_option("--packing", a->packing,
                  "start every DEM run from this packing, re-settled with the run's Y_m, e_n (common random numbers); "
                  "filled from --config first if absent");
  cmd->add_flag("--design-only", a->design_only, "run the design points (or --points) and stop");
  cmd->add_flag("--merge", a->merge, "fit from the design runs already in --work-dir (no design runs made)");
  cmd->add_flag("--direct", a->direct, "Ceres with the DEM in the loop instead of the surrogate");
  cmd->add_option("-j,--jobs", a->jobs, "DEM runs at once, each single-threaded (0: all cores)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  cmd->add_option("--grid-points", a->grid_points, "bins of h")->check(CLI::Range(1, 100000))->capture_default_str();
  cmd->add_option("--h-min", a->h_min, "lower end of the compared h range (m)");
  cmd->add_option("--h-max", a->h_max, "upper end of the compared h range (m)");
  cmd->add_option("--band-floor", a->floor, "error band floor, relative to the rms of each measured curve")->capture_default_str();
  cmd->add_option("--run-noise", a->run_noise,
                  "surrogate: how many DEM runs' noise the measured curve carries (1: like one run, 0: the surface "
                  "error only)")
      ->capture_default_str();
  cmd->add_option("--noise-shrinkage", a->shrinkage,
                  "surrogate: shrink the bin-to-bin correlation of the DEM noise toward none by this fraction")
      ->capture_default_str();
  cmd->add_option("--outputs", a->outputs,
                  "surrogate: what the response surface models: summary (per curve the mean and the rise over the h "
                  "window) or bins (every bin)")
      ->capture_default_str()
      ->check(CLI::IsMember({"summary", "bins"}));
  cmd->add_option("--surface-order", a->surface_order, "surrogate: response surface order, 2 (quadratic) or 1 (linear)")
      ->capture_default_str()
      ->check(CLI::IsMember({1, 2}));
  cmd->add_option("--bootstrap", a->bootstrap,
                  "surrogate: parametric bootstrap replicates of the whole fit for the errors (0: sandwich errors)")
      ->check(CLI::Range(0, 100000))  // a negative count would wrap to 2^64 replicates
      ->capture_default_str();
  cmd->add_flag("--no-flow-rate", a->no_flow_rate, "leave Q(h) out of the objective");
  cmd->add_flag("--no-basal-force", a->no_basal_force, "leave F_b/W(h) out of the objective");
  cmd->add_option("--max-iterations", a->max_iterations, "Ceres iterations")->capture_default_str();
  cmd->callback([a] {
    const auto base = simulation::load_silo_config(a->config);
    dem_fit::DemFitOptions o;
    o.parameters = dem_fit::parse_dem_parameters(a->fit);
    o.design = a->design;
    o.design_points = a->design_points;
    o.design_seed = a->seed;
    o.work_dir = a->work;
    o.packing = a->packing;
    o.jobs = a->jobs;
    o.max_iterations = a->max_iterations;
    o.objective.grid_points = a->grid_points;
    o.objective.h_min = a->h_min;
    o.objective.h_max = a->h_max;
    o.objective.relative_floor = a->floor;
    o.noise.run_noise = a->run_noise;
    o.noise.shrinkage = a->shrinkage;
    o.outputs = a->outputs;
    o.surface_order = a->surface_order;
    o.bootstrap = a->bootstrap;
    o.objective.use_flow_rate = !a->no_flow_rate;
    o.objective.use_basal_force = !a->no_basal_force;
    o.on_message = [](const std::string& m) { std::fprintf(stderr, "%s\n", m.c_str()); };
    if (auto e = o.validate()) throw InputError("fit dem: " + *e);
    if (a->design_only) {
      std::size_t first = 0, last = static_cast<std::size_t>(-1);
      if (!a->points.empty()) {
        const auto dots = a->points.find("..");
        try {
          if (dots == std::string::npos) throw std::invalid_argument("");
          first = std::stoul(a->points.substr(0, dots));
          last = std::stoul(a->points.substr(dots + 2)) + 1;
        } catch (const std::exception&) {
          throw InputError("--points must read i..j, got '" + a->points + "'");
        }
      }
      const auto n = dem_fit::run_design(base, o, first, last);
      std::printf("%zu design runs written to %s\n", n, o.work_dir.string().c_str());
      return;
    }
    if (a->experiment.empty()) throw InputError("fit dem: --experiment is needed to fit");
    const auto experiment = results::read(a->experiment, {.raw = false, .snapshots = false, .fields = false});
    dem_fit::DemFitResult r;
    if (a->direct) {
      r = dem_fit::fit_dem_direct(experiment, base, o);
    } else {
      if (!a->merge) dem_fit::run_design(base, o, 0, static_cast<std::size_t>(-1));
      r = dem_fit::fit_dem_surrogate(experiment, base, o);
    }
    r.best.metadata.derived_from.push_back(experiment.metadata.run_id.empty() ? a->experiment : experiment.metadata.run_id);
    r.best.metadata.extra.set("dem_fit_experiment", a->experiment);
    results::write(a->output, r.best);
    std::printf("%s", dem_fit::summarize(r).c_str());
    std::printf("best run with /fits/dem: %s\n", a->output.c_str());
  });
}

}  // namespace silo::app
