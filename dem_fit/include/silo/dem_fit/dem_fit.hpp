#pragma once
// Calibration of the DEM's soft-grain parameters against a measured discharge (docs/dem-calibration.md):
// Y_m (fitted in log10), e_n and mu, chosen by name, within bounds. The objective compares the measured
// and simulated Q(h) and F_b/W(D_silo)(h) on a common grid of fill height h, weighted by the measured
// error bands. Two paths: a quadratic response surface over a seeded design of DEM runs (fast, the
// design can be split across machines), and Ceres with the DEM in the loop (common random numbers).
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "silo/core/results.hpp"
#include "silo/core/units.hpp"
#include "silo/simulation/silo_run.hpp"

namespace silo::dem_fit {

// One parameter to fit: "youngs_modulus" (Pa, fitted as log10 Y_m), "restitution", "friction".
struct DemParameter {
  std::string name;
  double lower = not_given, upper = not_given;  // bounds in the parameter's own unit
  double start = not_given;                     // direct path: start value (default: the config's)
};

// Parses "youngs_modulus,restitution[,friction]" with optional bounds "name=lo:hi". Default bounds:
// Y_m 1e4..1e9 Pa, e_n 0.05..0.95, mu 0.005..1. Throws InputError for unknown names, repeats, and
// bounds that are not lo < hi (Y_m > 0, e_n in (0, 1), mu >= 0).
std::vector<DemParameter> parse_dem_parameters(const std::string& list);

// An independent measurement of a fitted parameter, fitted beside the curves as one more output
// (DemFitOptions::priors): the paper's drop and bouncing test of e_n, a compression test of Y_m.
// value and sigma in the parameter's own unit (Pa for Y_m, fitted as log10 Y_m +- sigma / (value ln 10)).
struct ParameterPrior {
  std::string name;
  double value = not_given, sigma = not_given;
};
// Parses "restitution=0.62:0.08" (name=value:sigma). Throws InputError for an unknown name, a
// missing value or error, sigma <= 0, or a value the parameter cannot take (Y_m <= 0, e_n outside
// (0, 1), mu < 0).
ParameterPrior parse_parameter_prior(const std::string& text);

// The configuration with the parameters set to `values` (same order). Throws InputError naming the
// parameter when a value lies outside its bounds.
simulation::SiloConfig with_parameters(const simulation::SiloConfig& base, const std::vector<DemParameter>& parameters,
                                       const std::vector<double>& values);

struct DemObjectiveOptions {
  std::size_t grid_points = 20;                 // bins of h over the overlap of experiment and simulation
  double h_min = not_given, h_max = not_given;  // m, restrict the grid further
  bool use_flow_rate = true;                    // Q(h), column flow_rate (kg/s)
  bool use_basal_force = true;                  // F_b/W(D_silo)(h), column basal_force_normalized
  // Error band floor: the band of a curve is at least relative_floor * rms of the measured curve, so
  // a single run (no bands) or a zero band does not give an infinite weight.
  double relative_floor = 0.01;
  std::optional<std::string> validate() const;
};

// The measured curves on the grid and the residual map sim -> (sim - measured) / band.
// Residual order: every grid point of Q, then every grid point of F_b/W.
class DemObjective {
 public:
  // The grid spans the overlap of the experiment's h range and those of `simulations` (any number,
  // e.g. the design runs). Bands: <column>_sem, else <column>_std, else none; then the floor.
  // Throws InputError when a curve column is missing or the h ranges do not overlap.
  DemObjective(const results::Run& experiment, const std::vector<const results::Run*>& simulations,
               const DemObjectiveOptions& options = {});

  const std::vector<double>& grid() const { return grid_; }  // m, increasing
  const std::vector<double>& measured() const { return measured_; }
  const std::vector<double>& band() const { return band_; }
  std::vector<std::string> curve_names() const;
  std::size_t size() const { return measured_.size(); }

  // The simulated curves on the grid (same order as measured()). Grid points outside the run's h
  // range take the run's nearest value (the direct path needs a fixed residual count).
  // F_b/W(D_silo) is compared with one W: a rig's analysis divides F_b by the W of its mass-height
  // record (metadata column_weight), the DEM by rho_p phi g pi D_silo^3 / 4 with its mean phi, and
  // for soft grains the two differ by several per cent (7 % at the paper's size). When the
  // experiment has a column_weight and the run its basal_force, the run's F_b is divided by the
  // experiment's W.
  std::vector<double> simulated(const results::Run& simulation) const;
  std::vector<double> residuals(const results::Run& simulation) const;
  double experiment_weight() const { return experiment_weight_; }  // N; NaN: each curve's own W

 private:
  std::vector<double> grid_, measured_, band_;
  std::vector<std::string> curves_;
  double experiment_weight_ = not_given;
};

// A design run that cannot be used: "clogged" (no outflow, or the flow stopped with the column still
// above the grid), or "missing" (results file absent). Reported by name, never used.
struct ExcludedRun {
  std::size_t index = 0;
  std::filesystem::path file;
  std::string reason;
};

// How the residual measured - surface(x) scatters (docs/dem-calibration.md, "Uncertainty"):
//   C(x) = diag(band^2) + (run_noise + leverage(x)) * S
// with S the surface's scatter covariance, its off-diagonal part shrunk by (1 - shrinkage) toward
// the diagonal (S has only n - terms degrees of freedom). run_noise = 1: the measured curve
// scatters like one DEM run (a twin experiment, or a DEM at reduced size taken as a model of one
// discharge); 0: only the surface's own prediction error.
struct SurfaceNoise {
  double run_noise = 1.0;
  double shrinkage = 0.0;
  std::optional<std::string> validate() const;
};
// Fit coordinate of a parameter value (log10 for youngs_modulus) and back.
double to_coordinate(const DemParameter& p, double value);
// The fit coordinate's name: log10_youngs_modulus for Y_m, else the parameter's.
std::string coordinate_name(const DemParameter& p);
double from_coordinate(const DemParameter& p, double coordinate);

// The surrogate's design: a seeded Latin hypercube, a grid of levels^p points, or levels of Y_m
// that each share one filling (Design::levels: a soft packing's compaction depends on Y_m, hardly
// on e_n (phi 1e-3 per 0.1), and e_n and mu act on the discharge after the filling; so each level's
// packing is filled once and every point of the level discharges from it with its own e_n, mu).
enum class Design { lhs, grid, levels };
// What the response surface models: per curve the mean and the rise over the h window
// (summary_map), or every bin of every curve.
enum class SurrogateOutputs { summary, bins };
// How Y_m enters the response surface: its quadratic in log10 Y_m, or in the Hertz overlap scale
// (Y_m / Y_c)^(-2/3) that a soft packing's compaction follows (detail::SurfaceAxis). The fit
// coordinate, its bounds and its error stay log10 Y_m either way.
enum class YoungsBasis { log10, overlap };
// Which DEM runs the fit's points: the built-in one in this process, or LIGGGHTS through mpirun
// (a deck per run beside its results file, written, run and imported: docs/liggghts.md).
enum class Engine { builtin, liggghts };
// The words of the command line and of the results' attributes; parse_* return nullopt for
// anything else.
std::string to_string(Design d);
std::string to_string(SurrogateOutputs o);
std::string to_string(Engine e);
std::string to_string(YoungsBasis b);
std::optional<Design> parse_design(const std::string& word);
std::optional<SurrogateOutputs> parse_surrogate_outputs(const std::string& word);
std::optional<Engine> parse_engine(const std::string& word);
std::optional<YoungsBasis> parse_youngs_basis(const std::string& word);

struct DemFitOptions {
  std::vector<DemParameter> parameters;
  DemObjectiveOptions objective;
  Design design = Design::lhs;
  std::size_t design_points = 0;  // lhs: 0 means 2 (p+1)(p+2)/2; grid: 0 means 3 levels; levels: 0 means 5 a level
  std::size_t design_levels = 4;  // levels: the Y_m levels (the box's ends included), one filling each
  std::uint64_t design_seed = 1;
  std::filesystem::path work_dir = "demfit_runs";  // point_NNNN.h5 of the design, direct_NNNN.h5
  int jobs = 0;                                    // DEM runs at once (each single-threaded); 0: the cores available
  int run_threads = 1;  // OpenMP threads of each design run (a cluster task's cores; 1 with jobs)
  // engine liggghts: each run is `mpirun -np run_threads liggghts` on its own deck, which fills its
  // own packing (no shared packing).
  Engine engine = Engine::builtin;
  std::string liggghts_executable = "liggghts", mpirun = "mpirun";
  bool confirm = true;  // surrogate: one DEM run at the optimum
  // Common random numbers beyond the seed: every DEM run of the fit (design, confirmation, direct
  // evaluations) starts from this packing, re-settled with its own Y_m, e_n (SiloControl::
  // resettle_packing). Made from the base configuration first when the file does not exist.
  // Empty: each run fills its own packing with the configuration's seed.
  std::filesystem::path packing;
  // Surrogate design without a shared packing: design point k fills with seed base.seed + 1000 + k,
  // so the design runs scatter like independent discharges (the experiment is one) and their
  // scatter about the surface is an honest noise estimate. false: the configuration's seed for all.
  // (The direct path always uses the configuration's seed: common random numbers.)
  bool independent_design_seeds = true;
  // Surrogate: the DEM's run-to-run noise, estimated from the design runs' scatter about the
  // surface (with its correlation between h bins), and the surface's own prediction error are in
  // the weights and the errors (fit_surface_correlated). false: the measured bands only, residuals
  // independent (kept for comparison).
  bool surface_scatter_in_band = true;
  SurfaceNoise noise;
  // A second (third, ...) orifice of the same silo: every design point is run again with each of
  // these orifice diameters (m), from the same filling (a filling sees a closed orifice), into
  // work_dir/orifice_<D in mm>mm/ (orifice_directory). The surrogate then fits one experiment per
  // orifice at once: the configuration's orifice first, then these in order. Why: Q(h) through one
  // orifice cannot tell a softer grain from a more elastic one (both flow faster, in nearly the same
  // ratio at every h); the flow rate's dependence on D/d can (docs/dem-calibration.md).
  std::vector<double> extra_orifice_diameters;
  // The filling as a measurement (surrogate path): when given, the first experiment's initial
  // packing fraction (metadata packing_fraction: the grains' volume over pi D_silo^2 / 4 h0, what
  // the paper's setup table gives as phi_fast) is one more output of the surface, beside the
  // curves' features, measured to +- this (absolute, the lab's error on phi). Why: a soft packing's
  // compaction follows Y_m (phi 0.89 at 4e4 Pa, 0.64 at 5e5) and hardly e_n (about 0.01 per unit),
  // where Q(h) responds to both in one ratio (docs/dem-calibration.md). Not given: not used.
  double packing_fraction_sigma = not_given;
  // Locating Y_m by the filling first (locate_by_packing; levels design, with
  // packing_fraction_sigma): the box's two ends of Y_m are filled once each, the experiment's
  // phi is read off between them, and the levels design is made in log10 Y_m = that value +- this
  // (decades) within the box. Why: over a decade of Y_m the quadratic misses the DEM's Q by several
  // run sigmas (the column changes regime at the stiff end); over a few tenths it follows it.
  double locate_half_width = not_given;
  // Independent measurements of fitted parameters (surrogate path): each is one more output of the
  // surface, the parameter itself, measured to +- its sigma. Why: where the column's flow hardly
  // responds to e_n (stiff grains, e_n above 0.5: bench/README-demfit.md), Q(h) and phi leave e_n
  // to +- 0.13-0.15, and the paper took e_n from drop and bouncing experiments. At most one each.
  std::vector<ParameterPrior> priors;
  SurrogateOutputs outputs = SurrogateOutputs::summary;
  int surface_order = 2;  // 2: quadratic response surface, 1: linear, 3: cubic
  YoungsBasis youngs_basis = YoungsBasis::log10;
  // Surrogate errors: the parametric bootstrap of the whole fit with this many replicates
  // (bootstrap_surrogate), widened by max(1, chi2 / bootstrap mean chi2) and by the t factor
  // dof / (dof - 2) of a noise estimated from dof design residuals. 0: the sandwich covariance.
  std::size_t bootstrap = 400;
  int max_iterations = 30;
  // Direct path: central-difference step in the fit coordinates (log10 Y_m: 0.05, e_n, mu: 0.02).
  double step_log_youngs = 0.05, step_linear = 0.02;
  std::function<void(const std::string&)> on_message;  // progress lines
  std::optional<std::string> validate() const;
};

struct DesignPoint {
  std::size_t index = 0;
  std::vector<double> values;  // parameter values, same order as DemFitOptions::parameters
  std::filesystem::path file;  // work_dir/point_NNNN.h5
  // Design::levels: the level and its packing (work_dir/level_NN.packing), filled at the level's
  // Y_m with the configuration's e_n and mu and seed base.seed + 1000 + level.
  std::size_t level = 0;
  std::filesystem::path packing;
  // The point's runs through DemFitOptions::extra_orifice_diameters, in order.
  std::vector<std::filesystem::path> orifice_files;
};

// Where the design runs through an extra orifice of `diameter` (m) go: work_dir/orifice_46.0mm.
std::filesystem::path orifice_directory(const DemFitOptions& options, double diameter);

// Makes options.packing from `base` (fill only) when it is set and absent; returns whether it did.
bool prepare_packing(const simulation::SiloConfig& base, const DemFitOptions& options);

// The design (deterministic for the options, so every machine computes the same one).
std::vector<DesignPoint> make_design(const DemFitOptions& options);

// Runs design points [first, last) not yet on disk, `jobs` at once, each written to its file
// (through every orifice: the configuration's and the extra ones). Returns the number of runs made.
std::size_t run_design(const simulation::SiloConfig& base, const DemFitOptions& options, std::size_t first,
                       std::size_t last);

// Where the filling puts Y_m (DemFitOptions::locate_half_width; docs/dem-calibration.md, "Locating
// Y_m by the filling"): the box's two ends filled once each (no discharge; work_dir/locate/
// fill_0.h5 and fill_1.h5, kept and reused), phi taken linear in the Hertz overlap scale
// Y_m^(-2/3) between them, and the design's box about where the experiment's phi falls.
struct PackingLocation {
  double youngs_modulus = not_given;            // Pa, where the experiment's phi falls
  double lower = not_given, upper = not_given;  // Pa, the located design's box of Y_m
  std::vector<double> fill_youngs, fill_phi;    // the box's ends and their fillings' phi
};
// Fills what is missing (fill_missing false: throws InputError instead, for --merge), then
// locates. Throws InputError when the experiment's phi lies outside what the box's ends fill.
PackingLocation locate_by_packing(const simulation::SiloConfig& base, const DemFitOptions& options, double measured_phi,
                                  bool fill_missing = true);
// The options of the located design: Y_m's box replaced, its runs in work_dir/located_<lo>_<hi>Pa
// (a design is deterministic for its box: another experiment's box has its own runs).
DemFitOptions located_options(const DemFitOptions& options, const PackingLocation& location);

struct DemFitResult {
  results::FitRecord fit;                  // name "dem"; parameters, correlation, termination, residuals
  results::Run best;                       // the confirming run (or the direct path's best), fit in /fits/dem
  std::vector<results::Run> orifice_runs;  // extra orifices: the confirming runs (or best design runs)
  std::vector<ExcludedRun> excluded;
  std::size_t runs_used = 0;
  double wall_seconds = 0;
};

// Surrogate path: reads the design files (run_design first), excludes clogged ones (reported),
// fits the response surface and minimises it, then confirms with one DEM run at the optimum.
// Throws InputError when a design file is missing or too few usable runs remain.
DemFitResult fit_dem_surrogate(const results::Run& experiment, const simulation::SiloConfig& base,
                               const DemFitOptions& options);
// Several experiments at once, one per orifice: experiments[0] through the configuration's orifice,
// experiments[k] through options.extra_orifice_diameters[k - 1] (its design runs in
// orifice_directory). The features of all of them enter one surface and one noise covariance (the
// design runs of a point share its filling). The confirming run fills once and discharges through
// every orifice; DemFitResult::best is the first orifice's, the others are in `orifice_runs`.
// Throws InputError when the counts do not match or an experiment records another orifice.
DemFitResult fit_dem_surrogate(const std::vector<const results::Run*>& experiments, const simulation::SiloConfig& base,
                               const DemFitOptions& options);

// Direct path: Ceres with the DEM in the loop (central differences, the same seed for every run).
DemFitResult fit_dem_direct(const results::Run& experiment, const simulation::SiloConfig& base,
                            const DemFitOptions& options);

// Whether a simulated run clogged before reaching h_min: no outflow at all, the flow stopped with the
// column above h_min, or it stalled and ran out of time above h_min. The reason in words, or nullopt.
std::optional<std::string> clog_reason(const results::Run& simulation, double h_min);

// A few lines: parameters with errors, correlations, termination, excluded runs.
std::string summarize(const DemFitResult& result);

}  // namespace silo::dem_fit
