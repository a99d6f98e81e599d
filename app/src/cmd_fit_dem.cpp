// silo fit dem: the DEM's soft-grain parameters (Y_m, e_n, mu) fitted to a measured discharge
// (docs/dem-calibration.md). Thin over silo::calibration's dem_fit.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>

#include "commands.hpp"
#include "silo/core/error.hpp"
#include "silo/dem_fit/dem_fit.hpp"

namespace silo::app {

namespace {
namespace fs = std::filesystem;

// A word for a POSIX shell: single-quoted, embedded quotes closed and escaped.
std::string shell_word(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}
std::string absolute(const std::string& p) { return p.empty() ? p : fs::absolute(p).lexically_normal().string(); }

void write_script(const fs::path& path, const std::string& text) {
  const auto tmp = fs::path(path.string() + ".tmp");
  {
    std::ofstream out(tmp);
    out << text;
    if (!out) throw InputError(tmp.string() + ": cannot write");
  }
  fs::permissions(tmp, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec | fs::perms::others_read |
                           fs::perms::others_exec);
  fs::rename(tmp, path);
}

struct FitDemArgs {
  std::vector<std::string> experiments;  // one per orifice: the config's first, then the extra ones
  std::string config, fit = "youngs_modulus,restitution", output = "dem_fit.h5", work = "demfit_runs";
  std::string design = "lhs", points, packing, outputs = "summary", youngs_basis = "log10";
  std::string engine = "builtin", liggghts = "liggghts", mpirun = "mpirun";
  std::size_t design_points = 0, design_levels = 4, grid_points = 20, bootstrap = 400;
  int surface_order = 2;
  std::uint64_t seed = 1;
  int jobs = 0, max_iterations = 30;
  double h_min = not_given, h_max = not_given, floor = 0.01, run_noise = 1.0, shrinkage = 0.0;
  double packing_fraction = not_given, packing_fraction_sigma = not_given, locate = not_given;
  std::vector<std::string> priors;  // name=value:sigma
  bool direct = false, design_only = false, merge = false, no_flow_rate = false, no_basal_force = false;
  bool no_confirm = false;
  std::string slurm, slurm_time = "24:00:00", slurm_partition;
  int threads_per_run = 1;
};

// The options every Slurm task shares (they fix the design), for the command line of each task.
std::string slurm_design_options(const FitDemArgs& sa) {
  // The options every task shares (the design), then those of the fit.
  std::ostringstream design;
  design << " --config " << shell_word(absolute(sa.config)) << " --fit " << shell_word(sa.fit) << " --work-dir "
         << shell_word(absolute(sa.work)) << " --design " << sa.design << " --design-points " << sa.design_points
         << " --design-levels " << sa.design_levels << " --seed " << sa.seed << " --threads-per-run "
         << sa.threads_per_run << " --engine " << sa.engine;
  if (sa.engine == "liggghts")
    design << " --liggghts " << shell_word(sa.liggghts) << " --mpirun " << shell_word(sa.mpirun);
  if (!sa.packing.empty()) design << " --packing " << shell_word(absolute(sa.packing));
  if (sa.experiments.size() > 1)  // the experiments' orifices are the design's
    for (const auto& e : sa.experiments) design << " --experiment " << shell_word(absolute(e));
  return design.str();
}

// The options of the fit itself, for the merge job's command line.
std::string slurm_fit_options(const FitDemArgs& sa) {
  std::ostringstream fit_opts;
  fit_opts.precision(17);  // h_min, h_max and the floors as given
  if (sa.experiments.size() == 1) fit_opts << " --experiment " << shell_word(absolute(sa.experiments[0]));
  fit_opts << " -o " << shell_word(absolute(sa.output)) << " --grid-points " << sa.grid_points << " --band-floor "
           << sa.floor << " --run-noise " << sa.run_noise << " --noise-shrinkage " << sa.shrinkage << " --outputs "
           << sa.outputs << " --surface-order " << sa.surface_order << " --youngs-basis " << sa.youngs_basis
           << " --bootstrap " << sa.bootstrap << " --max-iterations " << sa.max_iterations << " -j "
           << sa.threads_per_run;
  if (is_given(sa.h_min)) fit_opts << " --h-min " << sa.h_min;
  if (is_given(sa.h_max)) fit_opts << " --h-max " << sa.h_max;
  if (is_given(sa.packing_fraction_sigma)) fit_opts << " --packing-fraction-sigma " << sa.packing_fraction_sigma;
  if (is_given(sa.packing_fraction)) fit_opts << " --packing-fraction " << sa.packing_fraction;
  for (const auto& p : sa.priors) fit_opts << " --prior " << shell_word(p);
  if (sa.no_flow_rate) fit_opts << " --no-flow-rate";
  if (sa.no_basal_force) fit_opts << " --no-basal-force";
  return fit_opts.str();
}

// The design as a Slurm job array and the fit as a job after it: every task runs this silo on the
// shared file system with the same options, so the design (deterministic for them) is the same.
void write_slurm_scripts(const FitDemArgs& sa, const dem_fit::DemFitOptions& o) {
  const fs::path dir = fs::absolute(sa.slurm);
  fs::create_directories(dir / "logs");
  const auto points = dem_fit::make_design(o);
  const std::size_t n = points.size();
  const std::string design = slurm_design_options(sa), fit_opts = slurm_fit_options(sa);
  std::string silo = "silo";
  std::error_code ec;
  if (auto self = fs::read_symlink("/proc/self/exe", ec); !ec) silo = self.string();
  const auto header = [&](const std::string& name, int cpus) {
    std::string h = "#!/bin/bash\n#SBATCH --job-name=" + name + "\n#SBATCH --cpus-per-task=" + std::to_string(cpus) +
                    "\n#SBATCH --time=" + sa.slurm_time + "\n";
    if (!sa.slurm_partition.empty()) h += "#SBATCH --partition=" + sa.slurm_partition + "\n";
    return h;
  };
  const std::string env = "set -euo pipefail\nexport OMP_NUM_THREADS=" + std::to_string(sa.threads_per_run) +
                          " OMP_WAIT_POLICY=PASSIVE GOMP_SPINCOUNT=30000\ncd " +
                          shell_word(fs::current_path().string()) + "\nsilo=${SILO:-" + shell_word(silo) + "}\n";
  std::string packing_job;
  if (!sa.packing.empty())  // filled once before the array: the tasks would race to fill it
    packing_job = header("silo-fit-dem-packing", sa.threads_per_run) +
                  "#SBATCH --output=" + (dir / "logs/packing.out").string() + "\n" + env + "\"$silo\" simulate " +
                  shell_word(absolute(sa.config)) + " --fill-only --packing-out " + shell_word(absolute(sa.packing)) +
                  " --threads " + std::to_string(sa.threads_per_run) + " -q\n";
  if (o.design == dem_fit::Design::levels) {
    // One task per level before the array: the level's first point, which fills the level's
    // packing first (the array's tasks would race to fill it).
    const std::size_t levels = points.back().level + 1, per_level = n / levels;
    packing_job = header("silo-fit-dem-levels", sa.threads_per_run) + "#SBATCH --array=0-" +
                  std::to_string(levels - 1) + "\n#SBATCH --output=" + (dir / "logs/level_%a.out").string() + "\n" +
                  "# The packing of each Y_m level and the level's first point (silo fit dem --slurm).\n" + env +
                  "first=$((SLURM_ARRAY_TASK_ID * " + std::to_string(per_level) + "))\n\"$silo\" fit dem" + design +
                  " --design-only --points \"${first}..${first}\" -j 1\n";
  }
  write_script(dir / "design.sbatch",
               header("silo-fit-dem-design", sa.threads_per_run) + "#SBATCH --array=0-" + std::to_string(n - 1) +
                   "\n#SBATCH --output=" + (dir / "logs/point_%a.out").string() + "\n" +
                   "# One design point per task: " + std::to_string(n) + " points (silo fit dem --slurm).\n" + env +
                   "\"$silo\" fit dem" + design +
                   " --design-only --points \"${SLURM_ARRAY_TASK_ID}..${SLURM_ARRAY_TASK_ID}\" -j 1\n");
  write_script(dir / "merge.sbatch", header("silo-fit-dem-merge", sa.threads_per_run) +
                                         "#SBATCH --output=" + (dir / "logs/merge.out").string() + "\n" + env +
                                         "\"$silo\" fit dem" + design + fit_opts + " --merge\n");
  std::string submit = "#!/bin/bash\n# Submits the design array";
  submit += packing_job.empty() ? "" : sa.packing.empty() ? " after the levels' packings" : " after the shared packing";
  submit += " and the fit after it (silo fit dem --slurm).\nset -euo pipefail\ncd " + shell_word(dir.string()) + "\n";
  std::string dep;
  if (!packing_job.empty()) {
    const std::string name = o.design == dem_fit::Design::levels ? "levels.sbatch" : "packing.sbatch";
    write_script(dir / name, packing_job);
    submit += "packing=$(sbatch --parsable " + name + ")\n";
    dep = " --dependency=afterok:${packing}";
  }
  submit += "design=$(sbatch --parsable" + dep + " design.sbatch)\n";
  submit += "merge=$(sbatch --parsable --dependency=afterok:${design} merge.sbatch)\n";
  submit +=
      "echo \"design array ${design} (" + std::to_string(n) + " tasks), fit ${merge}: " + absolute(sa.output) + "\"\n";
  write_script(dir / "submit.sh", submit);
  std::printf("Slurm scripts for %zu design points in %s: bash %s/submit.sh\n", n, dir.string().c_str(),
              dir.string().c_str());
}

// --points i..j (inclusive) as the half-open range [first, last); everything when empty.
std::pair<std::size_t, std::size_t> design_point_range(const std::string& points) {
  std::size_t first = 0, last = static_cast<std::size_t>(-1);
  if (!points.empty()) {
    const auto dots = points.find("..");
    try {
      if (dots == std::string::npos) throw std::invalid_argument("");
      first = std::stoul(points.substr(0, dots));
      last = std::stoul(points.substr(dots + 2)) + 1;
    } catch (const std::exception&) {
      throw InputError("--points must read i..j, got '" + points + "'");
    }
  }
  return {first, last};
}

dem_fit::DemFitOptions fit_dem_options(const FitDemArgs& a) {
  dem_fit::DemFitOptions o;
  o.parameters = dem_fit::parse_dem_parameters(a.fit);
  o.design = dem_fit::parse_design(a.design).value();  // CLI11 checked the word
  o.design_points = a.design_points;
  o.design_levels = a.design_levels;
  o.design_seed = a.seed;
  o.work_dir = a.work;
  o.packing = a.packing;
  o.jobs = a.jobs;
  o.run_threads = a.threads_per_run;
  o.engine = dem_fit::parse_engine(a.engine).value();  // CLI11 checked the word
  o.liggghts_executable = a.liggghts;
  o.mpirun = a.mpirun;
  o.max_iterations = a.max_iterations;
  o.objective.grid_points = a.grid_points;
  o.objective.h_min = a.h_min;
  o.objective.h_max = a.h_max;
  o.objective.relative_floor = a.floor;
  o.noise.run_noise = a.run_noise;
  o.noise.shrinkage = a.shrinkage;
  o.outputs = dem_fit::parse_surrogate_outputs(a.outputs).value();
  o.surface_order = a.surface_order;
  o.youngs_basis = dem_fit::parse_youngs_basis(a.youngs_basis).value();
  o.bootstrap = a.bootstrap;
  o.objective.use_flow_rate = !a.no_flow_rate;
  o.objective.use_basal_force = !a.no_basal_force;
  o.confirm = !a.no_confirm;
  o.packing_fraction_sigma = a.packing_fraction_sigma;
  o.locate_half_width = a.locate;
  for (const auto& p : a.priors) o.priors.push_back(dem_fit::parse_parameter_prior(p));
  o.on_message = [](const std::string& m) { std::fprintf(stderr, "%s\n", m.c_str()); };
  return o;
}

std::string millimetres(double metres) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f mm", metres * 1e3);
  return buf;
}

// The experiments read back, and the orifices of the design: the second and further experiments'
// (each must record its orifice diameter).
std::vector<results::Run> read_experiments(const FitDemArgs& a, const simulation::SiloConfig& base,
                                           dem_fit::DemFitOptions& o) {
  std::vector<results::Run> runs;
  for (std::size_t j = 0; j < a.experiments.size(); ++j) {
    runs.push_back(results::read(a.experiments[j], {.raw = false, .snapshots = false, .fields = false}));
    if (j == 0 && is_given(a.packing_fraction)) runs.back().metadata.packing_fraction = a.packing_fraction;
    if (j == 0 && is_given(a.packing_fraction_sigma) && !is_given(runs.back().metadata.packing_fraction))
      throw InputError(a.experiments[j] +
                       ": no metadata packing_fraction for --packing-fraction-sigma (give it with --packing-fraction)");
    if (a.experiments.size() == 1) break;
    const double d = runs.back().metadata.orifice_diameter;
    if (!is_given(d))
      throw InputError(a.experiments[j] +
                       ": no metadata orifice_diameter: with several experiments each must say its "
                       "orifice");
    if (j == 0 && std::abs(d - base.orifice_diameter) > 1e-4)
      throw InputError(a.experiments[j] + ": recorded through D = " + millimetres(d) + ", " + a.config +
                       " has D = " + millimetres(base.orifice_diameter) +
                       " (the first experiment goes with the configuration's orifice)");
    if (j > 0) o.extra_orifice_diameters.push_back(d);
  }
  return runs;
}

void run_fit_dem(const FitDemArgs& a) {
  const auto base = simulation::load_silo_config(a.config);
  dem_fit::DemFitOptions o = fit_dem_options(a);
  if (auto e = o.validate()) throw InputError("fit dem: " + *e);
  if (a.direct && a.experiments.size() > 1)
    throw InputError("fit dem --direct fits one experiment; several orifices need the surrogate");
  if (a.direct && is_given(a.packing_fraction_sigma))
    throw InputError("fit dem --direct fits the curves only; --packing-fraction-sigma needs the surrogate");
  if (a.direct && !a.priors.empty())
    throw InputError("fit dem --direct fits the curves only; --prior needs the surrogate");
  if (is_given(a.packing_fraction) && !is_given(a.packing_fraction_sigma))
    throw InputError(
        "fit dem: --packing-fraction is the experiment's measured phi, fitted only with its error "
        "--packing-fraction-sigma");
  const auto experiments = read_experiments(a, base, o);
  if (auto e = o.validate()) throw InputError("fit dem: " + *e);
  std::optional<dem_fit::PackingLocation> located;
  if (is_given(a.locate)) {
    if (!a.slurm.empty() || a.direct)
      throw InputError(
          "fit dem --locate-by-packing fills the box's ends before the design: not with --slurm or "
          "--direct");
    if (experiments.empty())
      throw InputError("fit dem --locate-by-packing: --experiment is needed (its packing fraction places the design)");
    located = dem_fit::locate_by_packing(base, o, experiments[0].metadata.packing_fraction, !a.merge);
    o = dem_fit::located_options(o, *located);
  }
  if (!a.slurm.empty()) {
    if (a.experiments.empty()) throw InputError("fit dem --slurm: --experiment is needed for the merge job");
    if (a.design_only || a.merge || a.direct)
      throw InputError("fit dem --slurm excludes --design-only, --merge and --direct");
    write_slurm_scripts(a, o);
    return;
  }
  if (a.design_only) {
    const auto [first, last] = design_point_range(a.points);
    const auto n = dem_fit::run_design(base, o, first, last);
    std::printf("%zu design runs written to %s\n", n, o.work_dir.string().c_str());
    return;
  }
  if (experiments.empty()) throw InputError("fit dem: --experiment is needed to fit");
  dem_fit::DemFitResult r;
  if (a.direct) {
    r = dem_fit::fit_dem_direct(experiments[0], base, o);
  } else {
    if (!a.merge) dem_fit::run_design(base, o, 0, static_cast<std::size_t>(-1));
    std::vector<const results::Run*> ptrs;
    ptrs.reserve(experiments.size());
    for (const auto& e : experiments) ptrs.push_back(&e);
    r = dem_fit::fit_dem_surrogate(ptrs, base, o);
  }
  if (located)  // the record says where the filling put the design
    for (auto* rec : {&r.fit, &r.best.fits.back()}) {
      rec->attributes.set("located_youngs_modulus", located->youngs_modulus, units::pascal);
      rec->attributes.set("located_lower", located->lower, units::pascal);
      rec->attributes.set("located_upper", located->upper, units::pascal);
      char text[160];
      std::snprintf(text, sizeof text, "phi %.4f at %.3g Pa, %.4f at %.3g Pa", located->fill_phi[0],
                    located->fill_youngs[0], located->fill_phi[1], located->fill_youngs[1]);
      rec->attributes.set("locating_fillings", text);
    }
  std::string names;
  for (std::size_t j = 0; j < experiments.size(); ++j) {
    const auto& id = experiments[j].metadata.run_id;
    r.best.metadata.derived_from.push_back(id.empty() ? a.experiments[j] : id);
    names += (j ? ", " : "") + a.experiments[j];
  }
  r.best.metadata.extra.set("dem_fit_experiment", names);
  results::write(a.output, r.best);
  std::printf("%s", dem_fit::summarize(r).c_str());
  std::printf("best run with /fits/dem: %s\n", a.output.c_str());
  // The other orifices' confirming runs beside it: dem_fit_orifice_46.0mm.h5
  for (std::size_t j = 0; j < r.orifice_runs.size(); ++j) {
    const fs::path out(a.output);
    const auto file =
        out.parent_path() /
        (out.stem().string() + "_" + dem_fit::orifice_directory(o, o.extra_orifice_diameters[j]).filename().string() +
         out.extension().string());
    results::write(file, r.orifice_runs[j]);
    std::printf("its run through the orifice of %s: %s\n", a.experiments[j + 1].c_str(), file.string().c_str());
  }
}

// What the design is: the parameters and their box, the points, where the runs go.
void add_design_options(CLI::App* cmd, FitDemArgs& a) {
  cmd->add_option("--experiment", a.experiments,
                  "measured run or average with /discharge (fill_height, flow_rate, basal_force_normalized, optional "
                  "_sem/_std bands); repeat for a second orifice: the first goes with --config's orifice, each further "
                  "one with the orifice its metadata records (its design runs in --work-dir/orifice_<D>mm)")
      ->check(CLI::ExistingFile);
  add_inputs(cmd, "--config", a.config, "DEM configuration (TOML, docs/dem-model.md); reduced sizes are fine");
  cmd->add_option("--fit", a.fit,
                  "parameters to fit, with optional bounds: youngs_modulus[=lo:hi],restitution,friction")
      ->capture_default_str();
  cmd->add_option("-o,--output", a.output, "results file of the best run with the fit in /fits/dem")
      ->capture_default_str();
  cmd->add_option("--work-dir", a.work, "where the design runs are kept (point_NNNN.h5)")->capture_default_str();
  cmd->add_option("--design", a.design,
                  "lhs (Latin hypercube), grid, or levels (levels of Y_m, one filling each, shared by the level's "
                  "points: a packing's compaction depends on Y_m alone)")
      ->capture_default_str()
      ->check(CLI::IsMember({"lhs", "grid", "levels"}));
  cmd->add_option("--design-points", a.design_points,
                  "lhs points (0: 2 (p+1)(p+2)/2), grid levels (0: 3), or levels: all points, a multiple of "
                  "--design-levels (0: 5 a level)")
      ->check(CLI::Range(0, 10000))
      ->capture_default_str();
  cmd->add_option("--design-levels", a.design_levels, "levels design: the levels of Y_m, the box's ends included")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  cmd->add_option("--seed", a.seed, "seed of the Latin hypercube")->capture_default_str();
  cmd->add_option("--points", a.points, "with --design-only: run only design points i..j (inclusive)");
  cmd->add_option("--packing", a.packing,
                  "start every DEM run from this packing, re-settled with the run's Y_m, e_n (common random numbers); "
                  "filled from --config first if absent");
  cmd->add_option("--engine", a.engine,
                  "DEM of the runs: builtin (in this process) or liggghts (a deck per run beside its .h5, run "
                  "with --threads-per-run MPI ranks; no --packing)")
      ->check(CLI::IsMember({"builtin", "liggghts"}))
      ->capture_default_str();
  cmd->add_option("--liggghts", a.liggghts, "--engine liggghts: the LIGGGHTS executable")->capture_default_str();
  cmd->add_option("--mpirun", a.mpirun, "--engine liggghts: the MPI launcher")->capture_default_str();
  cmd->add_flag("--design-only", a.design_only, "run the design points (or --points) and stop");
  cmd->add_flag("--merge", a.merge, "fit from the design runs already in --work-dir (no design runs made)");
  cmd->add_flag("--direct", a.direct, "Ceres with the DEM in the loop instead of the surrogate");
  cmd->add_flag(
      "--no-confirm", a.no_confirm,
      "surrogate: no DEM run at the optimum (the best design run is written; to try windows or outputs on a design)");
}

// What is compared, how the surrogate is built and how its errors are estimated.
void add_objective_options(CLI::App* cmd, FitDemArgs& a) {
  cmd->add_option("-j,--jobs", a.jobs, "DEM runs at once, each single-threaded (0: all cores)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  cmd->add_option("--grid-points", a.grid_points, "bins of h")->check(CLI::Range(1, 100000))->capture_default_str();
  cmd->add_option("--h-min", a.h_min, "lower end of the compared h range (m)");
  cmd->add_option("--h-max", a.h_max, "upper end of the compared h range (m)");
  cmd->add_option("--band-floor", a.floor, "error band floor, relative to the rms of each measured curve")
      ->capture_default_str();
  cmd->add_option("--run-noise", a.run_noise,
                  "surrogate: how many DEM runs' noise the measured curve carries (1: like one run, 0: the surface "
                  "error only)")
      ->capture_default_str();
  cmd->add_option("--noise-shrinkage", a.shrinkage,
                  "surrogate: shrink the bin-to-bin correlation of the DEM noise toward none by this fraction")
      ->capture_default_str();
  cmd->add_option("--outputs", a.outputs,
                  "surrogate: what the response surface models: summary (per curve the mean and the rise over the h "
                  "window) or bins (every bin)")
      ->capture_default_str()
      ->check(CLI::IsMember({"summary", "bins"}));
  cmd->add_option("--surface-order", a.surface_order,
                  "surrogate: response surface order, 2 (quadratic), 1 (linear) or 3 (cubic: a wide box, 10 terms in "
                  "two parameters)")
      ->capture_default_str()
      ->check(CLI::IsMember({1, 2, 3}));
  cmd->add_option("--youngs-basis", a.youngs_basis,
                  "surrogate: Y_m enters the surface as log10 Y_m (log10) or as the Hertz overlap scale Y_m^(-2/3) "
                  "(overlap: a deep soft column's compaction); the fit and its errors are in log10 Y_m either way")
      ->capture_default_str()
      ->check(CLI::IsMember({"overlap", "log10"}));
  cmd->add_option("--bootstrap", a.bootstrap,
                  "surrogate: parametric bootstrap replicates of the whole fit for the errors (0: sandwich errors)")
      ->check(CLI::Range(0, 100000))  // a negative count would wrap to 2^64 replicates
      ->capture_default_str();
  cmd->add_option("--packing-fraction-sigma", a.packing_fraction_sigma,
                  "surrogate: fit the first experiment's initial packing fraction too (metadata packing_fraction), "
                  "measured to +- this: the filling's compaction follows Y_m, not e_n, and so separates them")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--locate-by-packing", a.locate,
                  "surrogate, levels design: fill the box's two ends of Y_m first, read the experiment's packing "
                  "fraction off between them, and make the design in log10 Y_m = that +- this many decades (its runs "
                  "in --work-dir/located_<lo>_<hi>Pa); needs --packing-fraction-sigma")
      ->check(CLI::Range(0.0, 2.0));
  cmd->add_option("--prior", a.priors,
                  "surrogate: an independent measurement of a fitted parameter, NAME=VALUE:SIGMA in its own unit "
                  "(restitution=0.5:0.1 from a drop and bouncing test, as the paper took e_n), fitted beside the "
                  "curves; repeat for another parameter")
      ->type_name("NAME=V:S");
  cmd->add_option("--packing-fraction", a.packing_fraction,
                  "the first experiment's measured initial packing fraction, where its metadata has none (or "
                  "another): grains' volume over pi D_silo^2 / 4 h0")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_flag("--no-flow-rate", a.no_flow_rate, "leave Q(h) out of the objective");
  cmd->add_flag("--no-basal-force", a.no_basal_force, "leave F_b/W(h) out of the objective");
  cmd->add_option("--max-iterations", a.max_iterations, "Ceres iterations")->capture_default_str();
}

// Where the design runs: threads per run, and a Slurm cluster.
void add_cluster_options(CLI::App* cmd, FitDemArgs& a) {
  cmd->add_option("--threads-per-run", a.threads_per_run,
                  "OpenMP threads (--engine liggghts: MPI ranks) of each design run (a cluster task's cores)")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  cmd->add_option("--slurm", a.slurm,
                  "write Slurm scripts to DIR instead of running: a job array of the design (one point per task, "
                  "--threads-per-run cores each), the merge and fit after it, and submit.sh");
  cmd->add_option("--slurm-time", a.slurm_time, "#SBATCH --time of each design task and of the merge")
      ->capture_default_str();
  cmd->add_option("--slurm-partition", a.slurm_partition, "#SBATCH --partition");
}

}  // namespace

void add_fit_dem_subcommand(CLI::App& fit) {
  auto [cmd, a] = subcommand<FitDemArgs>(
      fit, "dem", "the DEM's Y_m, e_n, mu fitted to a measured discharge (docs/dem-calibration.md)");
  add_design_options(cmd, *a);
  add_objective_options(cmd, *a);
  add_cluster_options(cmd, *a);
  cmd->callback([a = a] { run_fit_dem(*a); });
}

}  // namespace silo::app
