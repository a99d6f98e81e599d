// demfit_twin [--config silo.toml] [--grains N] [--orifice D] [--max-time s] [--youngs Y] [--restitution e]
//             [--bounds "youngs_modulus=lo:hi,restitution=lo:hi"] [--points n] [--jobs j] [--work DIR]
//             [--direct] [--probe] [--packing] [--seed s] [--experiments k] [--outputs summary|bins]
//             [--bootstrap n] [--order 1|2]
// The twin experiment of the DEM calibration (bench/README-demfit.md): a DEM run at known (Y_m, e_n)
// plays the experiment; the surrogate fit (or --direct, Ceres with the DEM in the loop) recovers them.
// Prints the recovered values, their errors, the pulls and the wall time of design and fit.
// --probe: one run at the truth, printing its h range and mean Q (to size a reduced silo).
// The experiment is filled with seed 2 (another packing than the design's: a real experiment is not
// the DEM's packing); each design point fills its own packing with its own seed (--packing: one
// shared packing of seed --seed, re-settled at every point).
// --experiments k: k twin experiments (seeds s+1 .. s+k) fitted with the one design: the pulls of
// each and the fraction within 1 and 2 sigma (the coverage of the reported errors), and the
// diagnosis: the surface's response per feature against the design's noise and the experiments' own
// scatter about the truth.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/dem_fit/dem_fit.hpp"
#include "silo/dem_fit/detail/surrogate.hpp"

namespace cal = silo::dem_fit;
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
  std::size_t experiments = 1, bootstrap = 400;
  std::string outputs = "summary";
  int order = 2;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&] {
      if (i + 1 >= argc) throw silo::InputError(a + " needs a value");
      return std::string(argv[++i]);
    };
    if (a == "--config") {
      base = sim::load_silo_config(next());
    } else if (a == "--grains")
      base.grains = std::stoul(next());
    else if (a == "--orifice")
      base.orifice_diameter = std::stod(next());
    else if (a == "--max-time")
      base.max_discharge_time = std::stod(next());
    else if (a == "--youngs")
      y_true = std::stod(next());
    else if (a == "--restitution")
      e_true = std::stod(next());
    else if (a == "--bounds")
      bounds = next();
    else if (a == "--points")
      points = std::stoul(next());
    else if (a == "--jobs")
      jobs = std::stoi(next());
    else if (a == "--work")
      work = next();
    else if (a == "--direct")
      direct = true;
    else if (a == "--probe")
      probe = true;
    else if (a == "--packing")
      packing = true;
    else if (a == "--seed")
      base.seed = std::stoull(next());
    else if (a == "--experiments")
      experiments = std::stoul(next());
    else if (a == "--outputs")
      outputs = next();
    else if (a == "--bootstrap")
      bootstrap = std::stoul(next());
    else if (a == "--order")
      order = std::stoi(next());
    else
      throw silo::InputError("unknown option " + a);
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  std::vector<silo::results::Run> exps;
  for (std::size_t k = 0; k < std::max<std::size_t>(1, experiments); ++k) {
    auto truth = base;
    truth.youngs_modulus = y_true;
    truth.restitution = e_true;
    truth.threads = 1;
    truth.seed = base.seed + 1 + k;
    exps.push_back(sim::run_silo(truth));
    const auto& experiment = exps.back();
    const auto& h = experiment.discharge->at(silo::names::fill_height).values;
    const auto& q = experiment.discharge->at(silo::names::flow_rate).values;
    double qm = 0;
    for (double v : q) qm += v / static_cast<double>(q.size());
    std::printf(
        "experiment seed %llu (DEM at Y_m = %.4g Pa, e_n = %.3g): %zu grains, h %.4f -> %.4f m, mean Q %.4g kg/s, %s, "
        "%.1f s\n",
        static_cast<unsigned long long>(truth.seed), y_true, e_true, base.grains, h.front(), h.back(), qm,
        experiment.metadata.dem.get_text("termination").value_or("?").c_str(), seconds());
  }
  if (probe) return 0;

  cal::DemFitOptions o;
  o.parameters = cal::parse_dem_parameters(bounds);
  o.work_dir = work;
  o.jobs = jobs;
  o.design_points = points;
  o.objective.grid_points = 10;
  const auto parsed_outputs = cal::parse_surrogate_outputs(outputs);
  if (!parsed_outputs) throw silo::ConfigError("--outputs must be summary or bins, got '" + outputs + "'");
  o.outputs = *parsed_outputs;
  o.bootstrap = bootstrap;
  o.surface_order = order;
  if (packing) o.packing = std::string(work) + "/packing.bin";
  o.on_message = [](const std::string& m) { std::fprintf(stderr, "  %s\n", m.c_str()); };
  double t_design = 0;
  if (!direct) {
    const double t1 = seconds();
    const auto made = cal::run_design(base, o, 0, static_cast<std::size_t>(-1));
    t_design = seconds() - t1;
    std::printf("design: %zu DEM runs made in %.1f s\n", made, t_design);
  }
  struct Pull {
    double y, sy, e, se;
  };
  std::vector<Pull> pulls;
  for (std::size_t k = 0; k < exps.size(); ++k) {
    o.confirm = k == 0;  // the confirming run does not change the estimate: once
    const auto r = direct ? cal::fit_dem_direct(exps[k], base, o) : cal::fit_dem_surrogate(exps[k], base, o);
    std::printf("-- experiment seed %llu\n%s", static_cast<unsigned long long>(base.seed + 1 + k),
                cal::summarize(r).c_str());
    std::printf("%-16s %12s %12s %12s %8s\n", "parameter", "true", "fitted", "std_error", "pull");
    Pull pl{};
    for (const auto& p : r.fit.parameters) {
      const double t = p.name == "youngs_modulus" ? y_true : e_true;
      // the pull of Y_m in its fit coordinate (log10), where the error is symmetric
      double pull = (p.value - t) / p.std_error;
      if (p.name == "youngs_modulus") {
        const double l = *r.fit.attributes.get("log10_youngs_modulus"),
                     sl = *r.fit.attributes.get("log10_youngs_modulus_std_error");
        pull = (l - std::log10(t)) / sl;
        pl.y = pull, pl.sy = sl;
      } else {
        pl.e = pull, pl.se = p.std_error;
      }
      std::printf("%-16s %12.4g %12.4g %12.3g %8.2f\n", p.name.c_str(), t, p.value, p.std_error, pull);
    }
    pulls.push_back(pl);
  }
  if (pulls.size() > 1) {
    std::printf("coverage over %zu experiment seeds (pull of log10 Y_m and of e_n):\n", pulls.size());
    int y1 = 0, y2 = 0, e1 = 0, e2 = 0;
    for (std::size_t k = 0; k < pulls.size(); ++k) {
      std::printf("  seed %llu: pull log10 Y_m %6.2f (se %.3f)   pull e_n %6.2f (se %.3f)\n",
                  static_cast<unsigned long long>(base.seed + 1 + k), pulls[k].y, pulls[k].sy, pulls[k].e, pulls[k].se);
      y1 += std::fabs(pulls[k].y) <= 1, y2 += std::fabs(pulls[k].y) <= 2;
      e1 += std::fabs(pulls[k].e) <= 1, e2 += std::fabs(pulls[k].e) <= 2;
    }
    std::printf("  within 1 sigma: Y_m %d/%zu, e_n %d/%zu; within 2 sigma: Y_m %d/%zu, e_n %d/%zu\n", y1, pulls.size(),
                e1, pulls.size(), y2, pulls.size(), e2, pulls.size());
  }
  // Diagnosis: the response per feature at the truth against the design's noise and the
  // experiments' own scatter about the surface at the truth.
  if (!direct) {
    const auto design = cal::make_design(o);
    std::vector<silo::results::Run> runs;
    std::vector<const silo::results::Run*> ptrs;
    std::vector<std::vector<double>> x;
    const auto& he = exps[0].discharge->at(silo::names::fill_height).values;
    const double h_clog = 0.5 * (*std::min_element(he.begin(), he.end()) + *std::max_element(he.begin(), he.end()));
    for (const auto& pt : design) {
      auto r = silo::results::read(pt.file, {.raw = false, .snapshots = false, .fields = false});
      if (cal::clog_reason(r, h_clog)) continue;
      runs.push_back(std::move(r));
      x.push_back({std::log10(pt.values[0]), pt.values[1]});
    }
    for (const auto& r : runs) ptrs.push_back(&r);
    const cal::DemObjective obj(exps[0], ptrs, o.objective);
    const auto nc = obj.curve_names().size();
    const auto t = cal::detail::summary_map(obj.grid(), nc);
    std::vector<std::vector<double>> yb, yf;
    for (const auto& r : runs) {
      yb.push_back(obj.simulated(r));
      yf.push_back(cal::detail::apply_map(t, 2 * nc, yb.back()));
    }
    for (int pass = 0; pass < 2; ++pass) {
      const auto& yy = pass == 0 ? yf : yb;
      const cal::detail::ResponseSurface s(x, yy, order, cal::detail::surface_axes(o));
      const std::vector<double> xt{std::log10(y_true), e_true};
      const auto at = s.evaluate(xt);
      const auto jac = s.jacobian(xt);
      const auto m = s.outputs();
      std::vector<double> spread(m, 0.0);
      for (const auto& e : exps) {
        const auto v = pass == 0 ? cal::detail::apply_map(t, 2 * nc, obj.simulated(e)) : obj.simulated(e);
        for (std::size_t k = 0; k < m; ++k)
          spread[k] += (v[k] - at[k]) * (v[k] - at[k]) / static_cast<double>(exps.size());
      }
      std::printf("%s at the truth (h %.4f..%.4f m, %zu design runs, noise dof %zu):\n",
                  pass == 0 ? "features (mean, rise per curve)" : "bins", obj.grid().front(), obj.grid().back(),
                  runs.size(), s.scatter_dof());
      std::printf("  %-4s %11s %11s %11s %11s %11s %9s %9s\n", "k", "surface", "dy/dlog10Y", "dy/de_n", "design sd",
                  "exp rms", "|dY|/sd", "|de|/sd");
      for (std::size_t k = 0; k < m; ++k) {
        const double sd = std::sqrt(s.scatter_covariance()[k * m + k]);
        std::printf("  %-4zu %11.4g %11.4g %11.4g %11.4g %11.4g %9.2f %9.2f\n", k, at[k], jac[k * 2], jac[k * 2 + 1],
                    sd, std::sqrt(spread[k]), std::fabs(jac[k * 2]) * 0.1 / sd, std::fabs(jac[k * 2 + 1]) * 0.1 / sd);
      }
      std::printf(
          "  (|dY|/sd: the change for 0.1 in log10 Y_m, |de|/sd for 0.1 in e_n, in units of the design noise)\n");
    }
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
