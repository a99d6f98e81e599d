// The DEM in the calibration: the design, its parallel runs, the surrogate and direct fits.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <map>
#include <mutex>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "detail/dem_fit.hpp"
#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/core/vocabulary.hpp"
#include "silo/dem_fit/dem_fit.hpp"
#include "silo/simulation/liggghts.hpp"

namespace silo::dem_fit {
// The surrogate's internals (silo/dem_fit/detail/surrogate.hpp), used throughout this file.
using detail::apply_map;
using detail::bootstrap_surrogate;
using detail::BootstrapResult;
using detail::CoordinateFit;
using detail::fit_surface;
using detail::fit_surface_correlated;
using detail::fit_surrogate;
using detail::residual_covariance;
using detail::ResponseSurface;
using detail::summary_map;
using detail::surrogate_chi2;
using detail::SurrogateFit;

namespace {
// The unit a parameter's value and error are given in.
std::string parameter_unit(const std::string& name) {
  return name == "youngs_modulus" ? units::pascal : units::dimensionless;
}

namespace fs = std::filesystem;

std::mutex& hdf5_mutex() {  // the HDF5 library is not built thread-safe
  static std::mutex m;
  return m;
}

std::string num(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

// work_dir's numbered files: point_0007.h5, direct_0003.h5, level_02.packing.
std::string numbered_name(const char* prefix, std::size_t i, const char* extension = ".h5", int digits = 4) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%0*zu%s", prefix, digits, i, extension);
  return buf;
}

unsigned job_count(int jobs) {
  if (jobs > 0) return static_cast<unsigned>(jobs);
  return std::max(1u, std::thread::hardware_concurrency());
}

void say(const DemFitOptions& o, const std::string& line) {
  if (o.on_message) o.on_message(line);
}

std::string describe(const std::vector<DemParameter>& ps, const std::vector<double>& v) {
  std::string s;
  for (std::size_t i = 0; i < ps.size(); ++i) s += (i ? ", " : "") + ps[i].name + " = " + num(v[i]);
  return s;
}

// The LIGGGHTS engine's programs, checked before anything is written.
void require_engine(const DemFitOptions& o) {
  if (o.engine != Engine::liggghts) return;
  for (const auto& program : {o.liggghts_executable, o.mpirun})
    if (!simulation::liggghts::available(program))
      throw ConfigError(program + " not found on PATH; install with scripts/setup.sh --with-liggghts");
}

// A LIGGGHTS run of c in `deck` (written, run with `ranks` MPI ranks, imported without snapshots).
results::Run run_liggghts(const simulation::SiloConfig& c, const DemFitOptions& o, const fs::path& deck, int ranks) {
  namespace lg = simulation::liggghts;
  require_engine(o);
  lg::DeckOptions deck_options;
  deck_options.processes = ranks;
  deck_options.executable = o.liggghts_executable;
  (void)lg::write_deck(c, deck, deck_options);
  lg::RunOptions run_options;
  run_options.processes = ranks;
  run_options.executable = o.liggghts_executable;
  run_options.mpirun = o.mpirun;
  (void)lg::run_deck(deck, run_options);
  return lg::import_deck(deck, {.snapshots = false, .contacts = false});
}

// One DEM run at `values`, from `packing` when one is given (a levels design), else from the shared
// packing when there is one; the LIGGGHTS engine keeps its deck in `deck`.
// `packing_out`: the filling is saved there too (the confirming run of several orifices).
results::Run run_point(const simulation::SiloConfig& base, const DemFitOptions& o, const std::vector<double>& values,
                       int threads, const fs::path& deck, const fs::path& packing = {},
                       const fs::path& packing_out = {}) {
  auto c = with_parameters(base, o.parameters, values);
  c.threads = threads;
  if (o.engine == Engine::liggghts) return run_liggghts(c, o, deck, threads);
  simulation::SiloControl control;
  const fs::path& start = packing.empty() ? o.packing : packing;
  if (!start.empty()) {
    if (!fs::exists(start)) throw InputError(start.string() + ": no such packing (run_design makes it)");
    control.packing_in = start;
    control.resettle_packing = true;
  }
  control.packing_out = packing_out;
  return simulation::run_silo(c, control);
}

// Runs f(i) for i in [0, n) on `jobs` threads; the first exception is rethrown.
template <class F>
void parallel_for(std::size_t n, unsigned jobs, F f) {
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex em;
  auto worker = [&] {
    for (std::size_t i; (i = next++) < n;) {
      try {
        f(i);
      } catch (...) {
        std::lock_guard<std::mutex> l(em);
        if (!error) error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned j = 1; j < std::min<std::size_t>(jobs, n); ++j) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

std::pair<double, double> h_range(const results::Run& r) {
  double lo = INFINITY, hi = -INFINITY;
  if (r.discharge && r.discharge->has(names::fill_height))
    for (double h : r.discharge->at(names::fill_height).values)
      if (std::isfinite(h)) lo = std::min(lo, h), hi = std::max(hi, h);
  return {lo, hi};
}

// The h above which a design run must have drained: h_min if given, else the middle of the
// experiment's range.
double clog_height(const results::Run& experiment, const DemObjectiveOptions& o) {
  if (is_given(o.h_min)) return o.h_min;
  const auto [lo, hi] = h_range(experiment);
  if (!std::isfinite(lo)) throw InputError("experiment: no fill_height in /discharge");
  return 0.5 * (lo + hi);
}

std::vector<double> lower_coordinates(const std::vector<DemParameter>& ps) {
  std::vector<double> v;
  v.reserve(ps.size());
  for (const auto& p : ps) v.push_back(to_coordinate(p, p.lower));
  return v;
}
std::vector<double> upper_coordinates(const std::vector<DemParameter>& ps) {
  std::vector<double> v;
  v.reserve(ps.size());
  for (const auto& p : ps) v.push_back(to_coordinate(p, p.upper));
  return v;
}

// The fit record; `parts` are the compared experiments (one per orifice, `orifices` in m: the curve
// names say which when there are several), `model` and `bands` their bins end to end.
results::FitRecord make_record(const DemFitOptions& o, const CoordinateFit& f,
                               const std::vector<const DemObjective*>& parts, const std::vector<double>& orifices,
                               const std::vector<double>& model, const std::vector<double>& bands,
                               const std::string& path) {
  results::FitRecord rec;
  rec.name = "dem";
  rec.model = "DEM Q(h) and F_b/W(D_silo)(h) against the measured curves, weighted by their bands (" + path + ")";
  rec.termination = f.termination;
  rec.message = f.message;
  rec.iterations = f.iterations;
  std::size_t bins = 0;
  for (const auto* part : parts) bins += part->size();
  rec.num_residuals = static_cast<int>(bins);
  rec.initial_cost = f.initial_cost;
  rec.final_cost = f.final_cost;
  const auto p = o.parameters.size();
  const bool cov = !f.covariance.empty();
  for (std::size_t i = 0; i < p; ++i) {
    const auto& dp = o.parameters[i];
    results::FitParameter fp;
    fp.name = dp.name;
    fp.unit = parameter_unit(dp.name);
    fp.value = from_coordinate(dp, f.x[i]);
    fp.lower = dp.lower;
    fp.upper = dp.upper;
    const double se = cov ? std::sqrt(f.covariance[i * p + i]) : not_given;
    // Y_m is fitted in log10: its error by the delta method, the log10 error kept beside it
    fp.std_error = dp.name == "youngs_modulus" ? fp.value * std::log(10.0) * se : se;
    if (dp.name == "youngs_modulus") {
      rec.attributes.set("log10_youngs_modulus", f.x[i], units::dimensionless);
      rec.attributes.set("log10_youngs_modulus_std_error", se, units::dimensionless);
    }
    rec.parameters.push_back(fp);
  }
  if (cov) {
    rec.correlation.resize(p * p);
    for (std::size_t a = 0; a < p; ++a)
      for (std::size_t b = 0; b < p; ++b) {
        const double d = std::sqrt(f.covariance[a * p + a] * f.covariance[b * p + b]);
        rec.correlation[a * p + b] = d > 0 ? f.covariance[a * p + b] / d : 0.0;
      }
  }
  rec.attributes.set("path", path);
  rec.attributes.set("covariance",
                     path == "surrogate" && o.surface_scatter_in_band
                         ? "(J^T C^-1 J)^-1 in (log10 Y_m, e_n, mu), C = bands + DEM run noise + surface error, "
                           "scaled by max(1, chi2 / (N - p))"
                         : "Ceres covariance in (log10 Y_m, e_n, mu) scaled by 2 cost / (N - p)");
  std::vector<double> h, curve, data, mod, band, res;
  std::size_t c0 = 0, j = 0;
  for (std::size_t q = 0; q < parts.size(); ++q) {
    const auto& obj = *parts[q];
    const auto curves = obj.curve_names();
    const auto n = obj.grid().size();
    for (std::size_t c = 0; c < curves.size(); ++c) {
      std::string name = curves[c];
      if (parts.size() > 1) name += " (D = " + num(orifices[q] * 1e3) + " mm)";
      rec.attributes.set("curve_" + std::to_string(c0 + c), name);
      for (std::size_t k = 0; k < n; ++k, ++j) {
        h.push_back(obj.grid()[k]);
        curve.push_back(static_cast<double>(c0 + c));
        data.push_back(obj.measured()[c * n + k]);
        mod.push_back(model[j]);
        band.push_back(bands[j]);
        res.push_back((model[j] - obj.measured()[c * n + k]) / bands[j]);
      }
    }
    c0 += curves.size();
  }
  rec.residuals.set(names::fill_height, units::metre, std::move(h));
  rec.residuals.set("curve", units::dimensionless, std::move(curve));
  rec.residuals.set("data", "mixed", std::move(data));  // curve 0: kg/s, curve 1: F_b/W (attributes)
  rec.residuals.set("model", "mixed", std::move(mod));
  rec.residuals.set("band", "mixed", std::move(band));
  rec.residuals.set("residual", units::dimensionless, std::move(res));
  return rec;
}

double chi2_of(const std::vector<double>& r) {
  double s = 0;
  for (double v : r) s += v * v;
  return s;
}

}  // namespace

namespace {
constexpr Words<Design, 3> design_words = {{Design::lhs, "lhs"}, {Design::grid, "grid"}, {Design::levels, "levels"}};
constexpr Words<Engine, 2> engine_words = {{Engine::builtin, "builtin"}, {Engine::liggghts, "liggghts"}};
constexpr Words<SurrogateOutputs, 2> outputs_words = {{SurrogateOutputs::summary, "summary"},
                                                      {SurrogateOutputs::bins, "bins"}};
constexpr Words<YoungsBasis, 2> basis_words = {{YoungsBasis::log10, "log10"}, {YoungsBasis::overlap, "overlap"}};
}  // namespace

std::string to_string(Design d) { return word_of(design_words, d); }
std::string to_string(SurrogateOutputs o) { return word_of(outputs_words, o); }
std::string to_string(Engine e) { return word_of(engine_words, e); }
std::optional<Design> parse_design(const std::string& word) { return parse_word(design_words, word); }
std::optional<Engine> parse_engine(const std::string& word) { return parse_word(engine_words, word); }
std::string to_string(YoungsBasis b) { return word_of(basis_words, b); }
std::optional<YoungsBasis> parse_youngs_basis(const std::string& word) { return parse_word(basis_words, word); }
std::optional<SurrogateOutputs> parse_surrogate_outputs(const std::string& word) {
  return parse_word(outputs_words, word);
}

namespace {
// The index of a parameter among the fitted ones, p when it is not fitted.
std::size_t find_parameter(const DemFitOptions& o, const std::string& name) {
  std::size_t i = 0;
  while (i < o.parameters.size() && o.parameters[i].name != name) ++i;
  return i;
}
// The index of Y_m among the parameters (p when it is not fitted: a levels design has one level).
std::size_t youngs_index(const DemFitOptions& o) { return find_parameter(o, "youngs_modulus"); }
// The index of a fitted parameter by name (validate() has checked that it is fitted).
std::size_t parameter_index(const DemFitOptions& o, const std::string& name) {
  const auto i = find_parameter(o, name);
  if (i == o.parameters.size()) throw std::logic_error("parameter_index: " + name + " is not fitted");
  return i;
}
}  // namespace

std::optional<std::string> DemFitOptions::validate() const {
  if (parameters.empty()) return "no DEM parameter to fit";
  if (auto e = objective.validate()) return e;
  if (work_dir.empty()) return "no work directory for the design runs";
  if (max_iterations < 1) return "max_iterations must be at least 1";
  if (run_threads < 1) return "run_threads must be at least 1";
  if (engine == Engine::liggghts && !packing.empty())
    return "a shared packing is the built-in DEM's; with the LIGGGHTS engine every run fills its own";
  if (auto e = noise.validate()) return e;
  if (surface_order < 1 || surface_order > 3) return "the response surface order must be 1, 2 or 3";
  if (design == Design::levels) {
    if (!packing.empty()) return "a levels design fills a packing per level of Y_m; no shared packing with it";
    if (engine == Engine::liggghts) return "a levels design shares fillings, the built-in DEM's; not with LIGGGHTS";
    const bool youngs_fitted = youngs_index(*this) < parameters.size();
    if (youngs_fitted && design_levels < 3) return "a levels design needs at least 3 levels of Y_m for a quadratic";
    if (!youngs_fitted && design_levels != 1) return "a levels design without Y_m has one level (--design-levels 1)";
    if (design_points && design_points % design_levels)
      return "a levels design needs the design points (" + std::to_string(design_points) +
             ") to be a multiple of the levels (" + std::to_string(design_levels) + ")";
  }
  for (std::size_t k = 0; k < extra_orifice_diameters.size(); ++k) {
    const double d = extra_orifice_diameters[k];
    if (!(d > 0) || !std::isfinite(d))
      return "an extra orifice diameter must be positive, got " + std::to_string(d) + " m";
    for (std::size_t j = 0; j < k; ++j)
      if (std::abs(extra_orifice_diameters[j] - d) < 1e-5)
        return "the extra orifice diameter " + std::to_string(d) + " m is given twice";
  }
  if (is_given(packing_fraction_sigma) && !(packing_fraction_sigma > 0 && packing_fraction_sigma < 1))
    return "the packing fraction's error must lie in (0, 1), got " + std::to_string(packing_fraction_sigma);
  if (is_given(locate_half_width)) {
    if (!(locate_half_width > 0 && locate_half_width < 2))
      return "the located box's half width must lie in (0, 2) decades, got " + std::to_string(locate_half_width);
    if (design != Design::levels || youngs_index(*this) >= parameters.size())
      return "locating Y_m by the filling makes a levels design of Y_m: fit youngs_modulus with --design levels";
    if (!is_given(packing_fraction_sigma))
      return "locating Y_m by the filling needs the experiment's packing fraction and its error "
             "(--packing-fraction-sigma)";
  }
  for (std::size_t k = 0; k < priors.size(); ++k) {
    const auto& pr = priors[k];
    if (find_parameter(*this, pr.name) == parameters.size())
      return "a prior on " + pr.name + ", which is not fitted (--fit)";
    if (!(pr.sigma > 0) || !std::isfinite(pr.sigma) || !detail::admissible_value(pr.name, pr.value))
      return "the prior on " + pr.name + " needs a value it can take and a positive error";
    for (std::size_t j = 0; j < k; ++j)
      if (priors[j].name == pr.name) return "two priors on " + pr.name;
  }
  if (bootstrap > 100000) return "at most 100000 bootstrap replicates, got " + std::to_string(bootstrap);
  if (!(step_log_youngs > 0) || !(step_linear > 0)) return "finite-difference steps must be positive";
  return std::nullopt;
}

namespace {
std::size_t level_count(const DemFitOptions& o, std::size_t youngs) {
  return youngs < o.parameters.size() ? o.design_levels : 1;
}

// The unit-cube points of a levels design, level by level: Y_m on equally spaced levels with the
// box's ends; the first other coordinate (e_n) on a lattice that gives every level the whole range
// and the n points n distinct strata (point j of level l in stratum j L + l); further ones (mu) a
// seeded Latin hypercube.
std::vector<std::vector<double>> level_design(const DemFitOptions& o, std::size_t youngs) {
  const auto p = o.parameters.size();
  const std::size_t levels = level_count(o, youngs);
  const std::size_t n = o.design_points ? o.design_points : 5 * levels;
  const std::size_t per_level = n / levels;
  std::vector<std::vector<double>> u(n, std::vector<double>(p, 0.5));
  std::mt19937_64 gen(o.design_seed);
  bool lattice_used = false;
  std::vector<std::size_t> level_of(n), stratum_of(n);  // point k: level k / m, e_n stratum j L + l
  for (std::size_t k = 0; k < n; ++k) {
    level_of[k] = k / per_level;
    stratum_of[k] = (k % per_level) * levels + level_of[k];
  }
  for (std::size_t i = 0; i < p; ++i) {
    if (i == youngs) {
      for (std::size_t k = 0; k < n; ++k) u[k][i] = static_cast<double>(level_of[k]) / static_cast<double>(levels - 1);
    } else if (!lattice_used) {
      lattice_used = true;
      for (std::size_t k = 0; k < n; ++k) u[k][i] = (static_cast<double>(stratum_of[k]) + 0.5) / static_cast<double>(n);
    } else {
      std::vector<std::size_t> perm(n);
      for (std::size_t k = 0; k < n; ++k) perm[k] = k;
      for (std::size_t k = n; k > 1; --k) std::swap(perm[k - 1], perm[gen() % k]);
      for (std::size_t k = 0; k < n; ++k) u[k][i] = (static_cast<double>(perm[k]) + 0.5) / static_cast<double>(n);
    }
  }
  return u;
}
}  // namespace

std::vector<DesignPoint> make_design(const DemFitOptions& o) {
  if (auto e = o.validate()) throw InputError("DEM fit: " + *e);
  const auto p = o.parameters.size();
  const std::size_t youngs = youngs_index(o);
  const auto lo = lower_coordinates(o.parameters), hi = upper_coordinates(o.parameters);
  std::vector<std::vector<double>> u;  // unit cube
  if (o.design == Design::grid) {
    const std::size_t levels = o.design_points ? o.design_points : 3;
    if (levels < 3) throw InputError("a grid design needs at least 3 levels for a quadratic");
    std::size_t total = 1;
    for (std::size_t i = 0; i < p; ++i) total *= levels;
    for (std::size_t k = 0; k < total; ++k) {
      std::vector<double> x(p);
      for (std::size_t i = 0, r = k; i < p; ++i, r /= levels)
        x[i] = static_cast<double>(r % levels) / static_cast<double>(levels - 1);
      u.push_back(x);
    }
  } else if (o.design == Design::levels) {
    u = level_design(o, youngs);
  } else {
    const std::size_t n = o.design_points ? o.design_points : (p + 1) * (p + 2);
    std::mt19937_64 gen(o.design_seed);
    auto uniform = [&] { return static_cast<double>(gen() >> 11) * 0x1.0p-53; };
    u.assign(n, std::vector<double>(p));
    for (std::size_t i = 0; i < p; ++i) {
      std::vector<std::size_t> perm(n);
      for (std::size_t k = 0; k < n; ++k) perm[k] = k;
      for (std::size_t k = n; k > 1; --k) std::swap(perm[k - 1], perm[gen() % k]);  // Fisher-Yates
      for (std::size_t k = 0; k < n; ++k) u[k][i] = (static_cast<double>(perm[k]) + uniform()) / static_cast<double>(n);
    }
  }
  std::vector<DesignPoint> d;
  const std::size_t per_level = o.design == Design::levels ? u.size() / level_count(o, youngs) : 0;
  for (std::size_t k = 0; k < u.size(); ++k) {
    DesignPoint pt;
    pt.index = k;
    for (std::size_t i = 0; i < p; ++i)
      pt.values.push_back(from_coordinate(o.parameters[i], lo[i] + u[k][i] * (hi[i] - lo[i])));
    pt.file = o.work_dir / numbered_name("point", k);
    for (double dk : o.extra_orifice_diameters)
      pt.orifice_files.push_back(orifice_directory(o, dk) / pt.file.filename());
    if (per_level) {
      pt.level = k / per_level;
      pt.packing = o.work_dir / numbered_name("level", pt.level, ".packing", 2);
    }
    d.push_back(pt);
  }
  return d;
}

fs::path orifice_directory(const DemFitOptions& o, double diameter) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "orifice_%.1fmm", diameter * 1e3);
  return o.work_dir / buf;
}

bool prepare_packing(const simulation::SiloConfig& base, const DemFitOptions& o) {
  if (o.packing.empty() || fs::exists(o.packing)) return false;
  if (o.packing.has_parent_path()) fs::create_directories(o.packing.parent_path());
  simulation::SiloControl control;
  control.fill_only = true;
  control.packing_out = o.packing;  // written atomically by run_silo
  auto c = base;
  c.threads = static_cast<int>(job_count(o.jobs));
  say(o, "filling the shared packing " + o.packing.string());
  (void)simulation::run_silo(c, control);
  return true;
}

namespace {
// Design::levels: the levels whose packings the points to run need and that are not on disk (the
// level's first point carries its Y_m).
std::vector<const DesignPoint*> levels_to_fill(const std::vector<DesignPoint>& design,
                                               const std::vector<DesignPoint>& todo) {
  std::vector<const DesignPoint*> firsts;
  for (const auto& pt : todo) {
    if (pt.packing.empty() || fs::exists(pt.packing)) continue;
    if (std::none_of(firsts.begin(), firsts.end(), [&](const DesignPoint* f) { return f->level == pt.level; }))
      firsts.push_back(
          &*std::find_if(design.begin(), design.end(), [&](const DesignPoint& d) { return d.level == pt.level; }));
  }
  return firsts;
}

// One level's packing, at its Y_m with the configuration's other parameters.
void fill_level(const simulation::SiloConfig& base, const DemFitOptions& o, const DesignPoint& pt) {
  const std::size_t youngs = youngs_index(o);
  auto c = base;
  if (youngs < o.parameters.size()) c = with_parameters(base, {o.parameters[youngs]}, {pt.values[youngs]});
  c.seed = base.seed + 1000 + pt.level;
  c.threads = o.run_threads;
  simulation::SiloControl control;
  control.fill_only = true;
  control.packing_out = pt.packing;  // written atomically by run_silo
  (void)simulation::run_silo(c, control);
}

// Which levels are filled, for the discharges that wait on them: the fillings go first in the
// task order, so a discharge waits only on a filling that a worker is running.
class LevelFillings {
 public:
  explicit LevelFillings(const std::vector<const DesignPoint*>& firsts) {
    for (const auto* pt : firsts) state_[pt->level] = pending;
  }
  void finish(std::size_t level, bool ok) {
    {
      std::lock_guard<std::mutex> l(m_);
      state_[level] = ok ? filled : failed;
    }
    cv_.notify_all();
  }
  void wait(std::size_t level) {
    std::unique_lock<std::mutex> l(m_);
    cv_.wait(l, [&] { return !state_.count(level) || state_[level] != pending; });
    if (state_.count(level) && state_[level] == failed)
      throw InputError("the packing of level " + std::to_string(level) + " was not filled");
  }

 private:
  enum State { pending, filled, failed };
  std::map<std::size_t, State> state_;
  std::mutex m_;
  std::condition_variable cv_;
};
}  // namespace

std::size_t run_design(const simulation::SiloConfig& base, const DemFitOptions& o, std::size_t first,
                       std::size_t last) {
  const auto design = make_design(o);
  require_engine(o);
  prepare_packing(base, o);
  last = std::min(last, design.size());
  if (first >= last)
    throw InputError("design points " + std::to_string(first) + ".." + std::to_string(last) +
                     " are empty (the design has " + std::to_string(design.size()) + " points, 0.." +
                     std::to_string(design.size() - 1) + ")");
  fs::create_directories(o.work_dir);
  for (double dk : o.extra_orifice_diameters) fs::create_directories(orifice_directory(o, dk));
  // Each point through each orifice (0: the configuration's, k: extra_orifice_diameters[k - 1]).
  struct Job {
    const DesignPoint* point;
    std::size_t orifice;
    fs::path file;
  };
  std::vector<DesignPoint> todo_points;
  std::vector<Job> jobs;
  for (std::size_t k = first; k < last; ++k) {
    const auto& pt = design[k];
    bool any = false;
    for (std::size_t j = 0; j <= pt.orifice_files.size(); ++j) {
      const fs::path& file = j == 0 ? pt.file : pt.orifice_files[j - 1];
      if (!fs::exists(file)) jobs.push_back({&pt, j, file}), any = true;
    }
    if (any) todo_points.push_back(pt);
  }
  // The levels' fillings first, then the discharges, in one pool: a discharge starts as soon as its
  // level is filled, while the other levels still fill (no core idles for the last filling).
  const auto firsts = levels_to_fill(design, todo_points);
  LevelFillings fillings(firsts);
  std::atomic<std::size_t> filled{0}, done{0};
  parallel_for(firsts.size() + jobs.size(), job_count(o.jobs), [&](std::size_t task) {
    if (task < firsts.size()) {
      const auto& pt = *firsts[task];
      const auto t0 = std::chrono::steady_clock::now();
      try {
        fill_level(base, o, pt);
      } catch (...) {
        fillings.finish(pt.level, false);
        throw;
      }
      fillings.finish(pt.level, true);
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const std::size_t y = youngs_index(o);
      const std::string at = y < o.parameters.size() ? describe({o.parameters[y]}, {pt.values[y]}) + ", " : "";
      say(o, "level " + std::to_string(pt.level) + " filled (" + at + pt.packing.string() +
                 "): " + std::to_string(++filled) + "/" + std::to_string(firsts.size()) + ", " + num(s) + " s");
      return;
    }
    const auto& job = jobs[task - firsts.size()];
    if (!job.point->packing.empty()) fillings.wait(job.point->level);
    const auto& pt = *job.point;
    const auto t0 = std::chrono::steady_clock::now();
    auto point_base = base;
    if (o.independent_design_seeds && o.packing.empty()) point_base.seed = base.seed + 1000 + pt.index;
    if (job.orifice > 0) point_base.orifice_diameter = o.extra_orifice_diameters[job.orifice - 1];
    auto run =
        run_point(point_base, o, pt.values, o.run_threads, fs::path(job.file).replace_extension(".deck"), pt.packing);
    run.metadata.extra.set("dem_fit_design_point", static_cast<double>(pt.index), units::dimensionless);
    {
      std::lock_guard<std::mutex> l(hdf5_mutex());
      results::write(job.file, run);
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string where =
        job.orifice > 0 ? ", D = " + num(point_base.orifice_diameter * 1e3) + " mm" : std::string();
    say(o, "design point " + std::to_string(pt.index) + " (" + describe(o.parameters, pt.values) + where +
               "): " + std::to_string(++done) + "/" + std::to_string(jobs.size()) + ", " + num(s) + " s");
  });
  return jobs.size();
}

namespace detail {
PackingLocation locate_between(const std::vector<double>& youngs, const std::vector<double>& phi, double measured,
                               double lower, double upper, double half_width) {
  if (youngs.size() != 2 || phi.size() != 2) throw std::logic_error("locate_between: two fillings");
  const auto u = [](double y) { return std::pow(y, -2.0 / 3.0); };
  const double lo_phi = std::min(phi[0], phi[1]), hi_phi = std::max(phi[0], phi[1]);
  if (!(measured >= lo_phi && measured <= hi_phi))
    throw InputError("the experiment's packing fraction " + num(measured) + " lies outside what the box's ends fill (" +
                     num(phi[0]) + " at " + num(youngs[0]) + " Pa, " + num(phi[1]) + " at " + num(youngs[1]) +
                     " Pa): its Y_m is outside the box; widen --fit youngs_modulus=lo:hi");
  PackingLocation loc;
  loc.fill_youngs = youngs;
  loc.fill_phi = phi;
  // a soft packing's compaction follows the relative overlap, (p / Y_m)^(2/3): phi is close to
  // linear in u over a decade (the chord is 0.002-0.004 below it in between, 0.01-0.02 in log10 Y_m)
  const double t = phi[1] == phi[0] ? 0.5 : (measured - phi[0]) / (phi[1] - phi[0]);
  loc.youngs_modulus = std::pow(u(youngs[0]) + t * (u(youngs[1]) - u(youngs[0])), -1.5);
  const double box_lo = std::log10(lower), box_hi = std::log10(upper);
  const double width = std::min(2 * half_width, box_hi - box_lo);
  double lo = std::log10(loc.youngs_modulus) - width / 2;
  lo = std::clamp(lo, box_lo, box_hi - width);
  loc.lower = std::pow(10.0, lo);
  loc.upper = std::pow(10.0, lo + width);
  return loc;
}
}  // namespace detail

PackingLocation locate_by_packing(const simulation::SiloConfig& base, const DemFitOptions& o, double measured_phi,
                                  bool fill_missing) {
  if (auto e = o.validate()) throw InputError("DEM fit: " + *e);
  if (!is_given(o.locate_half_width)) throw InputError("DEM fit: no half width to locate Y_m by the filling");
  const auto& youngs = o.parameters[youngs_index(o)];
  const std::vector<double> ends{youngs.lower, youngs.upper};
  const fs::path dir = o.work_dir / "locate";
  std::vector<double> phi(2, not_given);
  std::vector<std::size_t> todo;
  for (std::size_t k = 0; k < 2; ++k) {
    const fs::path file = dir / numbered_name("fill", k, ".h5", 1);
    if (fs::exists(file)) {
      std::lock_guard<std::mutex> l(hdf5_mutex());
      phi[k] = results::read(file, {.raw = false, .snapshots = false, .fields = false}).metadata.packing_fraction;
      if (!is_given(phi[k])) throw InputError(file.string() + ": a locating filling without its packing fraction");
    } else {
      todo.push_back(k);
    }
  }
  if (!todo.empty() && !fill_missing)
    throw InputError(dir.string() + ": the locating fillings are missing (run without --merge to make them)");
  if (!todo.empty()) {
    fs::create_directories(dir);
    say(o, "locating Y_m by the filling: the box's ends " + num(ends[0]) + " and " + num(ends[1]) +
               " Pa, filled once each (no discharge)");
  }
  std::atomic<std::size_t> done{0};
  parallel_for(todo.size(), job_count(o.jobs), [&](std::size_t i) {
    const std::size_t k = todo[i];
    const auto t0 = std::chrono::steady_clock::now();
    auto c = with_parameters(base, {youngs}, {ends[k]});
    c.seed = base.seed + 2000 + k;  // not a level's seed: its own filling
    c.threads = o.run_threads;
    simulation::SiloControl control;
    control.fill_only = true;
    auto run = simulation::run_silo(c, control);
    phi[k] = run.metadata.packing_fraction;
    {
      std::lock_guard<std::mutex> l(hdf5_mutex());
      results::write(dir / numbered_name("fill", k, ".h5", 1), run);
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    say(o, "locating filling at " + num(ends[k]) + " Pa: phi = " + num(phi[k]) + ", " + std::to_string(++done) + "/" +
               std::to_string(todo.size()) + ", " + num(s) + " s");
  });
  auto loc = detail::locate_between(ends, phi, measured_phi, youngs.lower, youngs.upper, o.locate_half_width);
  say(o, "the experiment's phi " + num(measured_phi) + " puts Y_m at " + num(loc.youngs_modulus) +
             " Pa: the design's box of Y_m is " + num(loc.lower) + " .. " + num(loc.upper) + " Pa");
  return loc;
}

DemFitOptions located_options(const DemFitOptions& o, const PackingLocation& loc) {
  DemFitOptions l = o;
  auto& youngs = l.parameters[youngs_index(l)];
  youngs.lower = loc.lower;
  youngs.upper = loc.upper;
  char name[96];
  std::snprintf(name, sizeof name, "located_%.3g_%.3gPa", loc.lower, loc.upper);
  l.work_dir = o.work_dir / name;
  return l;
}

std::optional<std::string> clog_reason(const results::Run& sim, double h_min) {
  if (!sim.discharge || !sim.discharge->has(names::flow_rate)) return "no /discharge flow rate";
  bool any = false;
  for (double q : sim.discharge->at(names::flow_rate).values) any = any || (std::isfinite(q) && q > 0);
  if (!any) return "clogged: no outflow";
  const auto term = sim.metadata.dem.get_text("termination");
  const auto [lo, hi] = h_range(sim);
  if (simulation::run_termination(sim) == simulation::RunTermination::flow_stopped && lo > h_min)
    return "clogged: the flow stopped at h = " + num(lo) + " m, above h = " + num(h_min) + " m";
  // a run that stalled (intermittent clogs) and ran out of time before draining is no better
  if (lo > h_min)
    return "stalled: the column only drained to h = " + num(lo) + " m (" + term.value_or("?") +
           "), above h = " + num(h_min) + " m";
  return std::nullopt;
}

namespace {
// The surrogate's chi2 over the fit box, for the fit report (two parameters).
results::Table chi2_map(const ResponseSurface& surface, const std::vector<double>& measured,
                        const std::vector<double>& band, const DemFitOptions& o, const std::vector<double>& optimum) {
  constexpr std::size_t n = 41;
  const auto lo = lower_coordinates(o.parameters), hi = upper_coordinates(o.parameters);
  std::vector<double> a, b, chi2;
  for (std::size_t j = 0; j < n; ++j)
    for (std::size_t i = 0; i < n; ++i) {
      const std::vector<double> x{lo[0] + (hi[0] - lo[0]) * static_cast<double>(i) / (n - 1),
                                  lo[1] + (hi[1] - lo[1]) * static_cast<double>(j) / (n - 1)};
      a.push_back(x[0]);
      b.push_back(x[1]);
      chi2.push_back(surrogate_chi2(surface, measured, band, o.noise, x, optimum));
    }
  results::Table t;
  t.set(coordinate_name(o.parameters[0]), units::dimensionless, std::move(a));
  t.set(coordinate_name(o.parameters[1]), units::dimensionless, std::move(b));
  t.set("chi2", units::dimensionless, std::move(chi2));
  t.attributes.set("nx", static_cast<double>(n), units::dimensionless);
  t.attributes.set("ny", static_cast<double>(n), units::dimensionless);
  return t;
}

// One row per design point: its fit coordinates, whether the fit used it, its chi2 against the
// experiment on the diagonal of the bands (NaN when excluded).
results::Table design_table(const std::vector<DesignPoint>& design, const std::vector<const DesignPoint*>& used,
                            const std::vector<double>& used_chi2, const DemFitOptions& o) {
  const auto p = o.parameters.size();
  std::vector<std::vector<double>> coords(p);
  std::vector<double> index, in_fit, chi2;
  for (const auto& pt : design) {
    for (std::size_t i = 0; i < p; ++i) coords[i].push_back(to_coordinate(o.parameters[i], pt.values[i]));
    index.push_back(static_cast<double>(pt.index));
    const auto it = std::find(used.begin(), used.end(), &pt);
    in_fit.push_back(it == used.end() ? 0.0 : 1.0);
    chi2.push_back(it == used.end() ? std::nan("") : used_chi2[static_cast<std::size_t>(it - used.begin())]);
  }
  results::Table t;
  t.set("point", units::dimensionless, std::move(index));
  for (std::size_t i = 0; i < p; ++i)
    t.set(coordinate_name(o.parameters[i]), units::dimensionless, std::move(coords[i]));
  t.set("used", units::dimensionless, std::move(in_fit));
  t.set("chi2", units::dimensionless, std::move(chi2));
  return t;
}
}  // namespace

namespace detail {

std::vector<SurfaceAxis> surface_axes(const DemFitOptions& o) {
  std::vector<SurfaceAxis> axes(o.parameters.size());
  for (std::size_t i = 0; i < axes.size(); ++i)
    if (o.youngs_basis == YoungsBasis::overlap && o.parameters[i].name == "youngs_modulus") {
      axes[i].overlap = true;
      axes[i].centre = 0.5 * (to_coordinate(o.parameters[i], o.parameters[i].lower) +
                              to_coordinate(o.parameters[i], o.parameters[i].upper));
    }
  return axes;
}

ScalarOutput prior_output(const DemParameter& parameter, const ParameterPrior& prior) {
  const double c = to_coordinate(parameter, prior.value);
  // log10 Y_m: the error propagated to the coordinate, sigma / (Y ln 10)
  const double band =
      parameter.name == "youngs_modulus" ? prior.sigma / (prior.value * std::numbers::ln10) : prior.sigma;
  return {"prior_" + parameter.name, c, band};
}

SurrogateFit fit_surrogate(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& y,
                           const DemObjective& obj, const DemFitOptions& o, const std::vector<double>& start) {
  return fit_surrogate(x, y, std::vector<const DemObjective*>{&obj}, o, start);
}

SurrogateFit fit_surrogate(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& y,
                           const std::vector<const DemObjective*>& objectives, const DemFitOptions& o,
                           const std::vector<double>& start, const std::vector<ScalarOutput>& scalars) {
  const auto p = o.parameters.size();
  // The outputs the surface models: every bin, or two summary features per curve (mean and rise
  // over the h window), which carry the DEM's correlated run noise in a few numbers. Several
  // experiments (one per orifice): their outputs end to end, one block of the map each.
  const bool summary = o.outputs == SurrogateOutputs::summary;
  std::vector<double> bin_measured, bin_band;
  for (const auto* obj : objectives) {
    bin_measured.insert(bin_measured.end(), obj->measured().begin(), obj->measured().end());
    bin_band.insert(bin_band.end(), obj->band().begin(), obj->band().end());
  }
  const std::size_t bins = bin_measured.size();
  for (const auto& row : y)
    if (row.size() != bins + scalars.size())
      throw std::logic_error("fit_surrogate: a design row of " + std::to_string(row.size()) + " outputs, expected " +
                             std::to_string(bins + scalars.size()));
  std::vector<double> tmap;
  std::size_t rows = bins;
  std::vector<double> measured = bin_measured, fband = bin_band;
  std::vector<std::vector<double>> yf = y;
  for (auto& row : yf) row.resize(bins);  // the scalars join after the curves' outputs, below
  if (summary) {
    rows = 0;
    for (const auto* obj : objectives) rows += 2 * obj->curve_names().size();
    tmap.assign(rows * bins, 0.0);
    std::size_t r0 = 0, c0 = 0;
    for (const auto* obj : objectives) {
      const auto nc = obj->curve_names().size(), cols = obj->size();
      const auto block = summary_map(obj->grid(), nc);
      for (std::size_t r = 0; r < 2 * nc; ++r)
        for (std::size_t c = 0; c < cols; ++c) tmap[(r0 + r) * bins + c0 + c] = block[r * cols + c];
      r0 += 2 * nc, c0 += cols;
    }
    measured = apply_map(tmap, rows, bin_measured);
    fband.assign(rows, 0.0);
    for (std::size_t r = 0; r < rows; ++r) {
      double v = 0;  // the bins' bands taken as independent
      for (std::size_t k = 0; k < bins; ++k) v += std::pow(tmap[r * bins + k] * bin_band[k], 2);
      fband[r] = std::sqrt(v);
    }
    for (auto& row : yf) row = apply_map(tmap, rows, row);
  }
  for (std::size_t k = 0; k < scalars.size(); ++k) {
    measured.push_back(scalars[k].measured);
    fband.push_back(scalars[k].band);
    for (std::size_t i = 0; i < yf.size(); ++i) yf[i].push_back(y[i][bins + k]);
  }
  rows += scalars.size();
  if (x.size() < ResponseSurface::terms_of(p, o.surface_order))
    throw InputError("only " + std::to_string(x.size()) + " usable design runs, a response surface of order " +
                     std::to_string(o.surface_order) + " needs " +
                     std::to_string(ResponseSurface::terms_of(p, o.surface_order)));
  const ResponseSurface surface(x, yf, o.surface_order, surface_axes(o));
  // The DEM's run-to-run scatter (what the surface does not follow, correlated between outputs)
  // and the surface's own prediction error enter the weights: the surface predicts a mean curve
  // from noisy runs; the measured curve scatters about it like run_noise runs (docs/dem-calibration.md).
  const bool noise_known = o.surface_scatter_in_band && surface.scatter_dof() >= 2;
  SurrogateFit out;
  CoordinateFit& f = out.fit;
  if (noise_known) {
    f = fit_surface_correlated(surface, measured, fband, o.noise, lower_coordinates(o.parameters),
                               upper_coordinates(o.parameters), start, o.max_iterations);
    say(o, "DEM run noise from " + std::to_string(surface.scatter_dof()) + " degrees of freedom of the design, " +
               "surface leverage at the optimum " + num(surface.leverage(f.x)));
  } else {
    if (o.surface_scatter_in_band)
      say(o, "warning: " + std::to_string(x.size()) + " usable design runs leave " +
                 std::to_string(surface.scatter_dof()) +
                 " degrees of freedom about the surface: the DEM's run-to-run noise is not in the errors (more design "
                 "points)");
    f = fit_surface(surface, measured, fband, lower_coordinates(o.parameters), upper_coordinates(o.parameters), start,
                    o.max_iterations);
  }
  const double fit_chi2 = 2 * f.final_cost;
  auto& boot = out.bootstrap;
  if (o.bootstrap > 0 && noise_known) {
    boot = bootstrap_surrogate(x, surface, f.x, fband, o.noise, lower_coordinates(o.parameters),
                               upper_coordinates(o.parameters), o.bootstrap, o.design_seed + 7919);
    if (boot->replicates >= 10 && boot->covariance.size() == p * p) {
      // t factor: S is estimated from dof residuals, the pulls are t-distributed with variance
      // dof / (dof - 2); the chi2 widening when the fit misses by more than the replicates do
      const double dof = static_cast<double>(surface.scatter_dof());
      const double tf = dof > 2 ? dof / (dof - 2) : 3.0;
      const double widen = boot->mean_chi2 > 0 ? std::max(1.0, fit_chi2 / boot->mean_chi2) : 1.0;
      f.covariance = boot->covariance;
      for (auto& v : f.covariance) v *= tf * widen;
      std::string bias;
      for (std::size_t i = 0; i < p; ++i) bias += (i ? ", " : "") + num(boot->mean[i] - f.x[i]);
      say(o, "parametric bootstrap: " + std::to_string(boot->replicates) + " replicates, mean chi2 " +
                 num(boot->mean_chi2) + " (fit " + num(fit_chi2) + "), t factor " + num(tf) + ", widening " +
                 num(widen) + ", replicate bias in the fit coordinates " + bias);
    } else {
      say(o, "warning: the bootstrap kept " + std::to_string(boot->replicates) + " replicates: sandwich errors");
      boot.reset();
    }
  }
  if (p == 2 && noise_known) out.chi2_map = chi2_map(surface, measured, fband, o, f.x);
  out.outputs = rows;
  out.chi2 = fit_chi2;
  out.noise_dof = surface.scatter_dof();
  return out;
}

}  // namespace detail

namespace {

// The design runs read back, the clogged ones excluded (and said so): runs[j][k] is the k-th used
// point's run through orifice j (0: the configuration's); a point is used only when all its runs are.
struct DesignRuns {
  std::vector<std::vector<results::Run>> runs;
  std::vector<const DesignPoint*> used;
};
const fs::path& run_file(const DesignPoint& pt, std::size_t orifice) {
  return orifice == 0 ? pt.file : pt.orifice_files[orifice - 1];
}
DesignRuns read_design_runs(const std::vector<DesignPoint>& design, const std::vector<double>& h_clog,
                            const DemFitOptions& o, std::vector<ExcludedRun>& excluded) {
  const std::size_t orifices = h_clog.size();
  std::string missing;
  for (const auto& pt : design)
    for (std::size_t j = 0; j < orifices; ++j)
      if (!fs::exists(run_file(pt, j))) {
        missing += (missing.empty() ? "" : ", ") + std::to_string(pt.index);
        if (j > 0) missing += " (" + run_file(pt, j).parent_path().filename().string() + ")";
      }
  if (!missing.empty())
    throw InputError(o.work_dir.string() + ": design points missing: " + missing + " (run them with --design-only)");
  DesignRuns d;
  d.runs.resize(orifices);
  for (const auto& pt : design) {
    std::vector<results::Run> r(orifices);
    std::optional<std::string> why;
    for (std::size_t j = 0; j < orifices && !why; ++j) {
      {
        std::lock_guard<std::mutex> l(hdf5_mutex());
        r[j] = results::read(run_file(pt, j), {.raw = false, .snapshots = false, .fields = false});
      }
      if ((why = clog_reason(r[j], h_clog[j]))) {
        excluded.push_back({pt.index, run_file(pt, j), *why});
        say(o, "excluded design point " + std::to_string(pt.index) + " (" + describe(o.parameters, pt.values) + ", " +
                   run_file(pt, j).string() + "): " + *why);
      }
    }
    if (why) continue;
    for (std::size_t j = 0; j < orifices; ++j) d.runs[j].push_back(std::move(r[j]));
    d.used.push_back(&pt);
  }
  return d;
}

// The experiments compared at once, one per orifice: their objectives' outputs end to end.
struct Comparison {
  std::vector<DemObjective> parts;
  std::vector<double> orifices;  // m, one per part (the names of the record's curves)
  std::size_t size() const {
    std::size_t n = 0;
    for (const auto& p : parts) n += p.size();
    return n;
  }
  std::vector<const DemObjective*> pointers() const {
    std::vector<const DemObjective*> v;
    for (const auto& p : parts) v.push_back(&p);
    return v;
  }
  std::vector<double> measured() const {
    return joined([](const DemObjective& p) { return p.measured(); });
  }
  std::vector<double> band() const {
    return joined([](const DemObjective& p) { return p.band(); });
  }
  // runs: one per part, in order
  std::vector<double> simulated(const std::vector<const results::Run*>& runs) const {
    std::size_t j = 0;
    return joined([&](const DemObjective& p) { return p.simulated(*runs[j++]); });
  }
  template <class F>
  std::vector<double> joined(F f) const {
    std::vector<double> v;
    for (const auto& p : parts) {
      const auto part = f(p);
      v.insert(v.end(), part.begin(), part.end());
    }
    return v;
  }
};

// Each used run in the fit coordinates, its compared outputs and its chi2; the best of them.
struct DesignData {
  std::vector<std::vector<double>> x, y;
  std::vector<double> chi2;
  std::size_t best = 0;
};
DesignData design_data(const DesignRuns& d, const Comparison& cmp, const DemFitOptions& o) {
  DesignData data;
  double best_chi2 = INFINITY;
  const auto measured = cmp.measured(), band = cmp.band();
  for (std::size_t k = 0; k < d.used.size(); ++k) {
    std::vector<double> c;
    for (std::size_t i = 0; i < o.parameters.size(); ++i)
      c.push_back(to_coordinate(o.parameters[i], d.used[k]->values[i]));
    data.x.push_back(c);
    std::vector<const results::Run*> runs;
    for (const auto& orifice : d.runs) runs.push_back(&orifice[k]);
    data.y.push_back(cmp.simulated(runs));
    double chi2 = 0;
    for (std::size_t b = 0; b < measured.size(); ++b) chi2 += std::pow((data.y.back()[b] - measured[b]) / band[b], 2);
    data.chi2.push_back(chi2);
    if (data.chi2.back() < best_chi2) best_chi2 = data.chi2.back(), data.best = k;
  }
  return data;
}

// Per-bin bands of the residual curves in the record: the bins' own surface and noise.
std::vector<double> record_band(const DesignData& data, const Comparison& cmp, const CoordinateFit& f,
                                const DemFitOptions& o) {
  std::vector<double> band = cmp.band();
  if (!o.surface_scatter_in_band) return band;
  const ResponseSurface bins(data.x, data.y, o.surface_order, detail::surface_axes(o));
  if (bins.scatter_dof() >= 1) {
    const auto c = residual_covariance(bins, cmp.band(), f.x, o.noise);
    for (std::size_t k = 0; k < band.size(); ++k) band[k] = std::sqrt(c[k * band.size() + k]);
  }
  return band;
}

// What the record says of the surrogate: outputs, order, how the covariance was made, the design.
void describe_surrogate(results::FitRecord& rec, const SurrogateFit& sf, const DemFitOptions& o,
                        std::size_t design_points, std::size_t excluded) {
  rec.num_residuals = static_cast<int>(sf.outputs);  // the outputs fitted (summary features or bins)
  rec.attributes.set("outputs", to_string(o.outputs));
  rec.attributes.set("engine", to_string(o.engine));
  rec.attributes.set("surface_order", static_cast<double>(o.surface_order), units::dimensionless);
  rec.attributes.set("youngs_basis", to_string(o.youngs_basis));
  if (sf.bootstrap) {
    rec.attributes.set("covariance",
                       "parametric bootstrap of the whole surrogate fit (" + std::to_string(sf.bootstrap->replicates) +
                           " replicates) in (log10 Y_m, e_n, mu), times dof / (dof - 2) and max(1, chi2 / "
                           "bootstrap mean chi2)");
    rec.attributes.set("bootstrap_mean_chi2", sf.bootstrap->mean_chi2, units::dimensionless);
  }
  rec.attributes.set("surrogate_chi2", 2 * sf.fit.final_cost, units::dimensionless);
  rec.attributes.set("design_points", static_cast<double>(design_points), units::dimensionless);
  rec.attributes.set("design_runs_excluded", static_cast<double>(excluded), units::dimensionless);
  rec.attributes.set("noise_dof", static_cast<double>(sf.noise_dof), units::dimensionless);
}

}  // namespace

DemFitResult fit_dem_surrogate(const results::Run& experiment, const simulation::SiloConfig& base,
                               const DemFitOptions& o) {
  return fit_dem_surrogate(std::vector<const results::Run*>{&experiment}, base, o);
}

DemFitResult fit_dem_surrogate(const std::vector<const results::Run*>& experiments, const simulation::SiloConfig& base,
                               const DemFitOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t orifices = 1 + o.extra_orifice_diameters.size();
  if (experiments.size() != orifices)
    throw InputError("DEM fit: " + std::to_string(experiments.size()) + " experiments for " + std::to_string(orifices) +
                     " orifices (the configuration's and " + std::to_string(o.extra_orifice_diameters.size()) +
                     " extra): one experiment per orifice");
  std::vector<double> diameters{base.orifice_diameter};
  diameters.insert(diameters.end(), o.extra_orifice_diameters.begin(), o.extra_orifice_diameters.end());
  if (orifices > 1)  // which experiment goes with which orifice: each must say
    for (std::size_t j = 0; j < orifices; ++j) {
      const double recorded = experiments[j]->metadata.orifice_diameter;
      if (!is_given(recorded) || std::abs(recorded - diameters[j]) > 1e-4)
        throw InputError("DEM fit: experiment " + std::to_string(j + 1) + " records the orifice D = " +
                         (is_given(recorded) ? num(recorded * 1e3) + " mm" : std::string("(none)")) +
                         ", its design runs have D = " + num(diameters[j] * 1e3) + " mm");
    }
  const auto design = make_design(o);
  DemFitResult out;
  std::vector<double> h_clog;
  h_clog.reserve(orifices);
  for (const auto* e : experiments) h_clog.push_back(clog_height(*e, o.objective));
  DesignRuns d = read_design_runs(design, h_clog, o, out.excluded);
  const std::size_t need = ResponseSurface::terms_of(o.parameters.size(), o.surface_order);
  if (d.used.size() < need)
    throw InputError("only " + std::to_string(d.used.size()) + " usable design runs of " +
                     std::to_string(design.size()) + " (" + std::to_string(out.excluded.size()) +
                     " clogged), the response surface needs " + std::to_string(need));
  Comparison cmp;
  cmp.orifices = diameters;
  for (std::size_t j = 0; j < orifices; ++j) {
    std::vector<const results::Run*> ptrs;
    for (const auto& r : d.runs[j]) ptrs.push_back(&r);
    cmp.parts.emplace_back(*experiments[j], ptrs, o.objective);
  }
  const DesignData data = design_data(d, cmp, o);
  // The filling as a measurement: the experiment's phi and each design run's, after the curves
  std::vector<detail::ScalarOutput> scalars;
  std::vector<std::vector<double>> y_fit = data.y;
  std::vector<double> design_phi;
  if (is_given(o.packing_fraction_sigma)) {
    const double phi = experiments[0]->metadata.packing_fraction;
    if (!is_given(phi) || !(phi > 0 && phi < 1))
      throw InputError(
          "DEM fit: the experiment records no packing fraction (metadata packing_fraction), which "
          "--packing-fraction-sigma fits: give it in the run's metadata or with --packing-fraction");
    scalars.push_back({"packing_fraction", phi, o.packing_fraction_sigma});
    for (std::size_t k = 0; k < d.used.size(); ++k) {
      const double v = d.runs[0][k].metadata.packing_fraction;
      if (!is_given(v))
        throw InputError(d.used[k]->file.string() + ": the design run records no packing fraction after filling");
      design_phi.push_back(v);
      y_fit[k].push_back(v);
    }
  }
  // Independent measurements of the parameters: the surface's output is the point's own coordinate
  for (const auto& pr : o.priors) {
    const auto i = parameter_index(o, pr.name);
    scalars.push_back(detail::prior_output(o.parameters[i], pr));
    for (std::size_t k = 0; k < d.used.size(); ++k) y_fit[k].push_back(data.x[k][i]);
  }
  const auto sf = fit_surrogate(data.x, y_fit, cmp.pointers(), o, data.x[data.best], scalars);
  const CoordinateFit& f = sf.fit;
  const std::vector<double> band = record_band(data, cmp, f, o);
  out.runs_used = d.used.size();
  std::vector<double> values;
  for (std::size_t i = 0; i < o.parameters.size(); ++i) values.push_back(from_coordinate(o.parameters[i], f.x[i]));
  say(o, "surrogate optimum: " + describe(o.parameters, values) + " (" + results::to_string(f.termination) + ")");
  std::vector<double> model = ResponseSurface(data.x, data.y, o.surface_order, detail::surface_axes(o)).evaluate(f.x);
  std::optional<std::string> confirm_clogged;
  std::vector<results::Run> confirm;
  if (o.confirm) {
    prepare_packing(base, o);  // deterministic: the same packing another machine made for the design
    // Several orifices: one filling, saved, then discharged through each (a filling sees a closed orifice).
    const fs::path shared = orifices > 1 && o.packing.empty() ? o.work_dir / "confirm.packing" : fs::path();
    for (std::size_t j = 0; j < orifices && !confirm_clogged; ++j) {
      auto c = base;
      c.orifice_diameter = diameters[j];
      const fs::path deck = j == 0 ? o.work_dir / "confirm.deck" : orifice_directory(o, diameters[j]) / "confirm.deck";
      auto run = j == 0 ? run_point(c, o, values, static_cast<int>(job_count(o.jobs)), deck, {}, shared)
                        : run_point(c, o, values, static_cast<int>(job_count(o.jobs)), deck, shared);
      confirm_clogged = clog_reason(run, h_clog[j]);
      if (confirm_clogged && orifices > 1) *confirm_clogged += " (D = " + num(diameters[j] * 1e3) + " mm)";
      confirm.push_back(std::move(run));
    }
    if (!shared.empty()) fs::remove(shared);
    if (confirm_clogged) {
      // reported, never used: the record keeps the surface's curves, the best design run is written
      say(o, "the confirming DEM run at the optimum " + *confirm_clogged + ": not used");
    } else {
      std::vector<const results::Run*> runs;
      runs.reserve(confirm.size());
      for (const auto& r : confirm) runs.push_back(&r);
      model = cmp.simulated(runs);
    }
  }
  auto rec = make_record(o, f, cmp.pointers(), diameters, model, band, "surrogate");
  describe_surrogate(rec, sf, o, design.size(), out.excluded.size());
  if (orifices > 1) {
    std::string list;
    for (double dj : diameters) list += (list.empty() ? "" : ", ") + num(dj);
    rec.attributes.set("orifice_diameters", list);  // m, the experiments' order
  }
  if (is_given(o.packing_fraction_sigma)) {
    std::vector<std::vector<double>> phi_rows;
    phi_rows.reserve(design_phi.size());
    for (double v : design_phi) phi_rows.push_back({v});
    const double surface_phi =
        ResponseSurface(data.x, phi_rows, o.surface_order, detail::surface_axes(o)).evaluate(f.x)[0];
    rec.attributes.set("packing_fraction_measured", scalars[0].measured, units::dimensionless);
    rec.attributes.set("packing_fraction_sigma", scalars[0].band, units::dimensionless);
    rec.attributes.set("packing_fraction_surface", surface_phi, units::dimensionless);
    if (o.confirm && !confirm_clogged && is_given(confirm[0].metadata.packing_fraction))
      rec.attributes.set("packing_fraction_confirm", confirm[0].metadata.packing_fraction, units::dimensionless);
  }
  for (const auto& pr : o.priors) {  // in the parameter's own unit, as given
    rec.attributes.set("prior_" + pr.name, pr.value, parameter_unit(pr.name));
    rec.attributes.set("prior_" + pr.name + "_sigma", pr.sigma, parameter_unit(pr.name));
  }
  rec.tables.emplace_back("design", design_table(design, d.used, data.chi2, o));
  if (sf.chi2_map.rows() > 0) rec.tables.emplace_back("surface", sf.chi2_map);
  const auto measured = cmp.measured();
  if (o.confirm && !confirm_clogged) {
    double chi2 = 0;  // diagonal: a quick look at the residual curves, not the whitened chi2
    for (std::size_t k = 0; k < model.size(); ++k) chi2 += std::pow((model[k] - measured[k]) / band[k], 2);
    say(o, "confirming DEM run: chi2 = " + num(chi2) + " on the diagonal of the weights (surrogate " +
               num(2 * f.final_cost) + ", best design point " + num(data.chi2[data.best]) + ")");
    rec.attributes.set("confirm_chi2", chi2, units::dimensionless);
    out.best = std::move(confirm[0]);
    for (std::size_t j = 1; j < orifices; ++j) out.orifice_runs.push_back(std::move(confirm[j]));
  } else {
    if (confirm_clogged) rec.attributes.set("confirm_excluded", *confirm_clogged);
    out.best = d.runs[0][data.best];
    for (std::size_t j = 1; j < orifices; ++j) out.orifice_runs.push_back(d.runs[j][data.best]);
  }
  out.fit = std::move(rec);
  out.best.fits.push_back(out.fit);
  out.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

namespace {

// The DEM in the loop: residuals at x, central differences on `jobs` threads, the same seed always.
class DirectCost final : public ceres::CostFunction {
 public:
  DirectCost(const results::Run& experiment, const simulation::SiloConfig& base, const DemFitOptions& o,
             const DemObjective& obj, std::vector<double> lower, std::vector<double> upper)
      : base_(base), o_(o), obj_(obj), lo_(std::move(lower)), hi_(std::move(upper)) {
    set_num_residuals(static_cast<int>(obj.size()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(o.parameters.size()));
    h_clog_ = clog_height(experiment, o.objective);
  }

  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const auto p = o_.parameters.size();
    const std::vector<double> x(params[0], params[0] + p);
    std::vector<std::vector<double>> pts{x};
    std::vector<double> steps(p, 0.0);
    const bool jac = jacobians && jacobians[0];
    if (jac)
      for (std::size_t i = 0; i < p; ++i) {
        const double h = o_.parameters[i].name == "youngs_modulus" ? o_.step_log_youngs : o_.step_linear;
        auto a = x, b = x;
        a[i] = std::min(x[i] + h, hi_[i]);
        b[i] = std::max(x[i] - h, lo_[i]);
        pts.push_back(a);
        pts.push_back(b);
      }
    std::vector<std::optional<std::vector<double>>> r(pts.size());
    parallel_for(pts.size(), job_count(o_.jobs), [&](std::size_t k) { r[k] = residuals_at(pts[k]); });
    for (const auto& rk : r)
      if (!rk) return false;  // a clogged run: Ceres rejects the step
    const auto m = obj_.size();
    for (std::size_t k = 0; k < m; ++k) residuals[k] = (*r[0])[k];
    if (jac)
      for (std::size_t i = 0; i < p; ++i) {
        const double d = pts[1 + 2 * i][i] - pts[2 + 2 * i][i];
        for (std::size_t k = 0; k < m; ++k) jacobians[0][k * p + i] = ((*r[1 + 2 * i])[k] - (*r[2 + 2 * i])[k]) / d;
      }
    return true;
  }

  mutable std::vector<ExcludedRun> excluded;
  mutable results::Run best;
  mutable double best_chi2 = INFINITY;
  mutable std::size_t runs = 0;

 private:
  std::optional<std::vector<double>> residuals_at(const std::vector<double>& x) const {
    {
      std::lock_guard<std::mutex> l(m_);
      if (auto it = cache_.find(x); it != cache_.end()) return it->second;
    }
    std::vector<double> v;
    for (std::size_t i = 0; i < x.size(); ++i)
      v.push_back(from_coordinate(o_.parameters[i], std::clamp(x[i], lo_[i], hi_[i])));
    static std::atomic<std::size_t> decks{0};
    auto run =
        run_point(base_, o_, v, 1, fs::path(o_.work_dir / numbered_name("direct", decks++)).replace_extension(".deck"));
    std::lock_guard<std::mutex> l(m_);
    const auto index = runs++;
    std::optional<std::vector<double>> res;
    if (auto why = clog_reason(run, h_clog_)) {
      excluded.push_back({index, {}, *why + " (" + describe(o_.parameters, v) + ")"});
      if (o_.on_message) o_.on_message("direct run " + std::to_string(index) + " " + excluded.back().reason);
    } else {
      res = obj_.residuals(run);
      const double c = chi2_of(*res);
      if (o_.on_message)
        o_.on_message("direct run " + std::to_string(index) + " (" + describe(o_.parameters, v) +
                      "): chi2 = " + num(c));
      if (c < best_chi2) best_chi2 = c, best = std::move(run);
    }
    cache_[x] = res;
    return res;
  }

  const simulation::SiloConfig& base_;
  const DemFitOptions& o_;
  const DemObjective& obj_;
  std::vector<double> lo_, hi_;
  double h_clog_ = 0;
  mutable std::mutex m_;
  mutable std::map<std::vector<double>, std::optional<std::vector<double>>> cache_;
};

}  // namespace

DemFitResult fit_dem_direct(const results::Run& experiment, const simulation::SiloConfig& base,
                            const DemFitOptions& o) {
  if (auto e = o.validate()) throw InputError("DEM fit: " + *e);
  if (!o.extra_orifice_diameters.empty())
    throw InputError("DEM fit: the direct path fits one experiment; several orifices need the surrogate");
  if (is_given(o.packing_fraction_sigma))
    throw InputError("DEM fit: the direct path fits the curves only; the packing fraction needs the surrogate");
  if (!o.priors.empty())
    throw InputError("DEM fit: the direct path fits the curves only; a prior on a parameter needs the surrogate");
  const auto t0 = std::chrono::steady_clock::now();
  const auto p = o.parameters.size();
  std::vector<double> start;
  for (const auto& dp : o.parameters) {
    double v = dp.start;
    if (!is_given(v))
      v = dp.name == "youngs_modulus" ? base.youngs_modulus
          : dp.name == "restitution"  ? base.restitution
                                      : base.friction;
    start.push_back(v);
  }
  // the start must lie within the bounds (a clear message, not a silent clamp)
  (void)with_parameters(base, o.parameters, start);
  prepare_packing(base, o);
  say(o, "direct fit: first DEM run at " + describe(o.parameters, start));
  const auto first = run_point(base, o, start, static_cast<int>(job_count(o.jobs)), o.work_dir / "direct_start.deck");
  if (auto why = clog_reason(first, clog_height(experiment, o.objective)))
    throw InputError("the start point " + describe(o.parameters, start) + " " + *why);
  const DemObjective obj(experiment, {&first}, o.objective);
  std::vector<double> x;
  for (std::size_t i = 0; i < p; ++i) x.push_back(to_coordinate(o.parameters[i], start[i]));
  auto* cost =
      new DirectCost(experiment, base, o, obj, lower_coordinates(o.parameters), upper_coordinates(o.parameters));
  ceres::Problem problem;
  problem.AddResidualBlock(cost, nullptr, x.data());
  auto f = detail::solve_bounded(problem, x, lower_coordinates(o.parameters), upper_coordinates(o.parameters),
                                 o.max_iterations, static_cast<int>(obj.size()), nullptr);
  DemFitResult out;
  out.excluded = cost->excluded;
  out.runs_used = cost->runs;
  out.best = cost->best;
  const auto model = obj.simulated(out.best);
  out.fit = make_record(o, f, {&obj}, {base.orifice_diameter}, model, obj.band(), "direct");
  out.fit.attributes.set("dem_runs", static_cast<double>(cost->runs), units::dimensionless);
  out.best.fits.push_back(out.fit);
  out.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::string summarize(const DemFitResult& r) {
  std::ostringstream s;
  const auto& f = r.fit;
  s << "DEM fit (" << f.attributes.get_text("path").value_or("?") << "): " << results::to_string(f.termination) << ", "
    << f.iterations << " iterations, " << f.num_residuals << " residuals, chi2 = " << num(2 * f.final_cost) << ", "
    << r.runs_used << " DEM runs used, " << num(r.wall_seconds) << " s\n";
  for (const auto& p : f.parameters)
    s << "  " << p.name << " = " << num(p.value) << " +- " << num(p.std_error) << " " << p.unit << "  [" << num(p.lower)
      << ", " << num(p.upper) << "]\n";
  const auto n = f.parameters.size();
  if (f.correlation.size() == n * n && n > 1) {
    s << "  correlation:";
    for (std::size_t a = 0; a < n; ++a)
      for (std::size_t b = a + 1; b < n; ++b)
        s << " " << f.parameters[a].name << "/" << f.parameters[b].name << " = " << num(f.correlation[a * n + b]);
    s << "\n";
  }
  if (auto d = f.attributes.get_text("orifice_diameters"))
    s << "  experiments through the orifices D = " << *d << " m, fitted at once\n";
  if (auto y = f.attributes.get("located_youngs_modulus"))
    s << "  Y_m located by the filling at " << num(*y) << " Pa ("
      << f.attributes.get_text("locating_fillings").value_or("") << "): the design's box "
      << num(f.attributes.get("located_lower").value_or(NAN)) << " .. "
      << num(f.attributes.get("located_upper").value_or(NAN)) << " Pa\n";
  if (auto m = f.attributes.get("packing_fraction_measured")) {
    s << "  packing fraction after filling: measured " << num(*m) << " +- "
      << num(f.attributes.get("packing_fraction_sigma").value_or(NAN)) << ", surface at the optimum "
      << num(f.attributes.get("packing_fraction_surface").value_or(NAN));
    if (auto c = f.attributes.get("packing_fraction_confirm")) s << ", confirming run " << num(*c);
    s << "\n";
  }
  for (const auto& p : f.parameters)
    if (auto v = f.attributes.get("prior_" + p.name))
      s << "  " << p.name << " measured apart (prior): " << num(*v) << " +- "
        << num(f.attributes.get("prior_" + p.name + "_sigma").value_or(NAN)) << " " << p.unit
        << ", fitted beside the curves\n";
  if (auto c = f.attributes.get("confirm_chi2")) s << "  confirming DEM run: chi2 = " << num(*c) << "\n";
  if (auto c = f.attributes.get_text("confirm_excluded")) s << "  confirming DEM run not used: " << *c << "\n";
  for (const auto& e : r.excluded)
    s << "  excluded run " << e.index << (e.file.empty() ? "" : " (" + e.file.string() + ")") << ": " << e.reason
      << "\n";
  if (f.termination != results::Termination::converged) s << "  " << f.message << "\n";
  return s.str();
}

}  // namespace silo::dem_fit
