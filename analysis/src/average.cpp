#include "silo/analysis/average.hpp"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_interp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <tuple>

#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/core/numerics.hpp"

namespace silo::analysis {
namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

struct InterpFree {
  void operator()(gsl_interp* p) const { gsl_interp_free(p); }
};
struct AccelFree {
  void operator()(gsl_interp_accel* p) const { gsl_interp_accel_free(p); }
};

// One run reduced to a strictly increasing abscissa and the rows it keeps.
struct Prepared {
  std::vector<double> x;
  std::vector<std::size_t> rows;
};

Prepared prepare(const results::Run& run, const std::string& label, Grid grid) {
  const auto& d = *run.discharge;
  const auto* flags = d.find(names::flags);
  Prepared p;
  if (grid == Grid::time) {
    const double t0 = run.metadata.extra.get("discharge_start").value_or(0.0);
    const auto& t = d.at(names::time).values;
    for (std::size_t i = 0; i < t.size(); ++i) p.x.push_back(t[i] - t0), p.rows.push_back(i);
    return p;
  }
  const auto* h = d.find(names::fill_height);
  if (!h)
    throw InputError(
        label +
        ": /discharge has no fill_height column for an average over h (run silo analyze with a mass-height record)");
  // Discharge samples only, latest first (increasing h); keep a strictly increasing subsequence.
  for (std::size_t k = h->values.size(); k-- > 0;) {
    const unsigned f = flags ? static_cast<unsigned>(flags->values[k]) : 0u;
    if (f & (flag_before_start | flag_after_end)) continue;
    if (!p.x.empty() && !(h->values[k] > p.x.back())) continue;
    p.x.push_back(h->values[k]);
    p.rows.push_back(k);
  }
  if (p.x.size() < 2) throw InputError(label + ": fewer than two discharge samples with a fill height");
  return p;
}

std::string number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

std::vector<std::string> metadata_differences(const results::Metadata& a, const results::Metadata& b) {
  std::vector<std::string> out;
  if (!a.material.empty() && !b.material.empty() && a.material != b.material)
    out.push_back("material: '" + a.material + "' against '" + b.material + "'");
  const std::pair<const char*, double results::Metadata::*> fields[] = {
      {"grain_diameter", &results::Metadata::grain_diameter},
      {"polydispersity", &results::Metadata::polydispersity},
      {"particle_density", &results::Metadata::particle_density},
      {"youngs_modulus", &results::Metadata::youngs_modulus},
      {"poisson_ratio", &results::Metadata::poisson_ratio},
      {"restitution", &results::Metadata::restitution},
      {"friction", &results::Metadata::friction},
      {"silo_diameter", &results::Metadata::silo_diameter},
      {"orifice_diameter", &results::Metadata::orifice_diameter},
  };
  for (const auto& [name, field] : fields) {
    const double x = a.*field, y = b.*field;
    if (!is_given(x) || !is_given(y)) continue;
    // 1 %: rounding of typed values passes, another grain or silo does not.
    if (std::abs(x - y) > 0.01 * std::max(std::abs(x), std::abs(y)))
      out.push_back(std::string(name) + ": " + number(x) + " against " + number(y));
  }
  return out;
}

std::optional<std::string> AverageOptions::validate() const {
  if (points < 2) return "the average grid needs at least 2 points";
  return std::nullopt;
}

results::Run average_runs(const std::vector<results::Run>& runs, const std::vector<std::string>& labels,
                          const AverageOptions& options) {
  if (auto p = options.validate()) throw ConfigError(*p);
  if (runs.size() < 2) throw InputError("an average needs at least two runs, got " + std::to_string(runs.size()));
  auto label = [&](std::size_t r) {
    return r < labels.size() && !labels[r].empty() ? labels[r] : "run " + std::to_string(r + 1);
  };
  const std::string grid_col = options.grid == Grid::fill_height ? names::fill_height : names::time;
  std::vector<Prepared> prep;
  for (std::size_t r = 0; r < runs.size(); ++r) {
    if (!runs[r].discharge) throw InputError(label(r) + ": no /discharge table (run silo analyze first)");
    prep.push_back(prepare(runs[r], label(r), options.grid));
  }
  std::string mixed;
  for (std::size_t r = 1; r < runs.size(); ++r)
    for (const auto& d : metadata_differences(runs[0].metadata, runs[r].metadata)) {
      if (!options.allow_mixed)
        throw InputError("runs of different material, grains or silo: " + d + " (" + label(0) + " against " + label(r) +
                         "); --allow-mixed averages them anyway");
      mixed += (mixed.empty() ? "" : "; ") + d + " (" + label(r) + ")";
    }
  // Columns every run has.
  std::vector<std::pair<std::string, std::string>> cols;
  for (const auto& c : runs[0].discharge->columns) {
    if (c.name == grid_col || c.name == names::flags || ends_with(c.name, names::std_suffix) ||
        ends_with(c.name, names::sem_suffix) || ends_with(c.name, names::err_suffix))
      continue;
    if (options.grid == Grid::time && c.name == names::time) continue;
    bool everywhere = true;
    for (const auto& r : runs) everywhere &= r.discharge->has(c.name);
    if (everywhere) cols.emplace_back(c.name, c.unit);
  }
  double lo = -INFINITY, hi = INFINITY;
  for (const auto& p : prep) lo = std::max(lo, p.x.front()), hi = std::min(hi, p.x.back());
  if (!(hi > lo)) throw InputError("the runs' " + grid_col + " ranges do not overlap");
  std::vector<double> grid(options.points);
  for (std::size_t g = 0; g < grid.size(); ++g)
    grid[g] = lo + (hi - lo) * static_cast<double>(g) / static_cast<double>(grid.size() - 1);

  const std::size_t nr = runs.size(), ng = grid.size();
  results::Run out;
  out.metadata = runs[0].metadata;
  out.metadata.source = results::Source::average;
  out.metadata.run_id.clear();
  out.metadata.calibrations.clear();
  out.metadata.derived_from.clear();
  for (std::size_t r = 0; r < nr; ++r)
    out.metadata.derived_from.push_back(runs[r].metadata.run_id.empty() ? label(r) : runs[r].metadata.run_id);
  out.metadata.extra.set("average_grid", grid_col);
  out.metadata.extra.set("average_runs", static_cast<double>(nr), units::dimensionless);
  // The filling of each repeat differs (phi to a few 1e-4 at full size): the average's is the mean of
  // the runs that record it, with their scatter beside it, not the first run's.
  for (auto [field, name, unit] :
       {std::tuple{&results::Metadata::packing_fraction, "packing_fraction", units::dimensionless},
        std::tuple{&results::Metadata::fill_height, "fill_height", units::metre}}) {
    std::vector<double> v;
    for (const auto& r : runs)
      if (is_given(r.metadata.*field)) v.push_back(r.metadata.*field);
    if (v.empty()) continue;
    const double n = static_cast<double>(v.size());
    double mean = 0, var = 0;
    for (double x : v) mean += x / n;
    out.metadata.*field = mean;
    if (v.size() < 2) continue;
    for (double x : v) var += (x - mean) * (x - mean) / (n - 1);
    out.metadata.extra.set(std::string(name) + "_std", std::sqrt(var), unit);
  }
  out.metadata.extra.set("average_interpolation", "linear (GSL) onto the common range of all runs");
  if (!mixed.empty()) out.metadata.extra.set("average_mixed", "metadata of " + label(0) + ", runs differ: " + mixed);

  results::Table table;
  table.set(grid_col, options.grid == Grid::time ? units::second : units::metre, grid);
  table.attributes.set("time_origin", "start of the discharge in each run (metadata discharge_start)");
  gsl_error_handler_t* old = gsl_set_error_handler_off();
  std::vector<double> ys;
  std::vector<std::vector<double>> per_run(nr, std::vector<double>(ng));
  for (const auto& [name, unit] : cols) {
    for (std::size_t r = 0; r < nr; ++r) {
      const auto& src = runs[r].discharge->at(name).values;
      ys.resize(prep[r].rows.size());
      // time (on the h grid) counts from each run's own start, like the t grid
      const double shift = name == names::time ? runs[r].metadata.extra.get("discharge_start").value_or(0.0) : 0.0;
      for (std::size_t k = 0; k < ys.size(); ++k) ys[k] = src[prep[r].rows[k]] - shift;
      std::unique_ptr<gsl_interp, InterpFree> it(gsl_interp_alloc(gsl_interp_linear, ys.size()));
      std::unique_ptr<gsl_interp_accel, AccelFree> acc(gsl_interp_accel_alloc());
      if (gsl_interp_init(it.get(), prep[r].x.data(), ys.data(), ys.size()) != GSL_SUCCESS) {
        gsl_set_error_handler(old);
        throw NumericalError(label(r) + ": cannot interpolate column '" + name + "'");
      }
      for (std::size_t g = 0; g < ng; ++g) {
        const double x = std::clamp(grid[g], prep[r].x.front(), prep[r].x.back());
        per_run[r][g] = gsl_interp_eval(it.get(), prep[r].x.data(), ys.data(), x, acc.get());
      }
    }
    std::vector<double> mean(ng), sd(ng), sem(ng), at(nr);
    for (std::size_t g = 0; g < ng; ++g) {
      for (std::size_t r = 0; r < nr; ++r) at[r] = per_run[r][g];
      const numerics::MeanSpread m = numerics::mean_spread(at);
      mean[g] = m.mean;
      sd[g] = m.sd;
      sem[g] = m.sem;
    }
    table.set(name, unit, std::move(mean));
    table.set(name + names::std_suffix, unit, std::move(sd));
    table.set(name + names::sem_suffix, unit, std::move(sem));
  }
  gsl_set_error_handler(old);
  table.validate("average");
  out.discharge = std::move(table);
  return out;
}

}  // namespace silo::analysis
