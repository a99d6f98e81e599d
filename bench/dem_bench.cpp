// dem_bench CONFIG.toml [--threads 1,2] [--perf-time 0.3] [--full] [--packing FILE] [--orifice D]
//           [--max-time s] [--save OUT.h5] [--fit LO,HI] [--skip s]
// dem_bench --analyze RESULTS.h5|DECK_DIR [--full] [--fit LO,HI] [--skip s]   (a saved or LIGGGHTS discharge)
// dem_bench CONFIG.toml --packing FILE --liggghts-deck DIR [--np 2] [--thermo N]  (a LIGGGHTS deck from the packing)
// The reduced-silo benchmark of the built-in DEM (bench/README-simulation.md):
//  1. fills the silo once (or reuses --packing),
//  2. measures particle-steps per wall and per CPU second of the discharge for each thread count,
//     where the engine's time went (rebuild, pair forces, sums and walls, kick-drift), and Q over
//     the measured windows (mean and standard error, after --skip s of start-up),
//  3. with --full: the whole discharge, Q in bins of h/D_silo and the slope dQ/dh D_silo / <Q> over
//     the window LO <= h/D_silo <= HI (default 1.5 .. h0/D_silo - 0.5): the paper's central finding
//     (constant Q for hard frictional grains, Q falling with h for soft low-friction ones).
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/core/results.hpp"
#include "silo/simulation/liggghts.hpp"
#include "silo/simulation/silo_run.hpp"

namespace sim = silo::simulation;
namespace fs = std::filesystem;

namespace {
// CPU seconds of this process (all threads): on a shared machine wall time says little.
double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

std::vector<double> parse_list(const std::string& s) {
  std::vector<double> v;
  std::size_t p = 0;
  while (p < s.size()) {
    const auto q = s.find(',', p);
    v.push_back(std::atof(s.substr(p, q - p).c_str()));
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
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
  }
  const double var_x = sxx - sx * sx / n;
  const double slope = (sxy - sx * sy / n) / var_x;
  const double icpt = (sy - slope * sx) / n;
  double ss = 0;
  for (std::size_t i = 0; i < x.size(); ++i) ss += std::pow(y[i] - icpt - slope * x[i], 2);
  return {slope, icpt, std::sqrt(ss / (n - 2) / var_x)};
}

struct MeanError {
  double mean = NAN, error = NAN;
  std::size_t n = 0;
};
// Mean and its standard error from the window-to-window scatter.
MeanError mean_error(const std::vector<double>& v) {
  MeanError r;
  r.n = v.size();
  if (v.empty()) return r;
  double s = 0;
  for (double x : v) s += x;
  r.mean = s / static_cast<double>(v.size());
  if (v.size() < 2) return r;
  double ss = 0;
  for (double x : v) ss += (x - r.mean) * (x - r.mean);
  r.error = std::sqrt(ss / static_cast<double>(v.size() - 1) / static_cast<double>(v.size()));
  return r;
}

// Q of the windows after `skip` seconds of start-up.
MeanError flow_rate(const silo::results::Run& r, double skip) {
  std::vector<double> q;
  if (!r.discharge) return {};
  const auto& t = r.discharge->at(silo::names::time).values;
  const auto& f = r.discharge->at(silo::names::flow_rate).values;
  for (std::size_t i = 0; i < t.size(); ++i)
    if (t[i] > skip) q.push_back(f[i]);
  return mean_error(q);
}

// Q(h) of a whole discharge: bins of h/D_silo and the slope over fit[0] <= h/D_silo <= fit[1].
void analyze(const silo::results::Run& r, double dsilo, std::vector<double> fit, double skip) {
  const auto& tab = *r.discharge;
  const auto& t = tab.at(silo::names::time).values;
  const auto& q = tab.at(silo::names::flow_rate).values;
  const auto& h = tab.at(silo::names::fill_height).values;
  const auto& fbn = tab.at(silo::names::basal_force_normalized).values;
  std::printf("\n# discharge: %s after %.2f s, %zu windows of 0.1 s\n",
              r.metadata.dem.get_text("termination").value_or("?").c_str(), t.empty() ? 0.0 : t.back() + 0.05,
              t.size());
  std::printf("%-10s %10s %12s %12s %10s %8s\n", "h/D_silo", "t [s]", "Q [kg/s]", "+- [kg/s]", "F_b/W", "windows");
  const double h_start = h.empty() ? 0 : h.front() / dsilo;
  for (double hb = std::floor(h_start * 4) / 4; hb >= 0.5; hb -= 0.25) {
    std::vector<double> qs;
    double ts = 0, fs_ = 0;
    for (std::size_t i = 0; i < q.size(); ++i)
      if (t[i] > skip && h[i] / dsilo <= hb + 0.125 && h[i] / dsilo > hb - 0.125) {
        qs.push_back(q[i]);
        ts += t[i];
        fs_ += fbn[i];
      }
    if (qs.empty()) continue;
    const auto me = mean_error(qs);
    const double n = static_cast<double>(qs.size());
    std::printf("%-10.2f %10.2f %12.5f %12.5f %10.4f %8zu\n", hb, ts / n, me.mean, me.error, fs_ / n, qs.size());
  }
  if (fit.size() < 2) fit = {1.5, h_start - 0.5};
  std::vector<double> hx, qy;
  for (std::size_t i = 0; i < q.size(); ++i)
    if (t[i] > skip && h[i] / dsilo >= fit[0] && h[i] / dsilo <= fit[1]) {
      hx.push_back(h[i]);
      qy.push_back(q[i]);
    }
  if (hx.size() < 3) {
    std::printf("# slope: fewer than 3 windows in %.2f <= h/D_silo <= %.2f\n", fit[0], fit[1]);
    return;
  }
  const auto fitl = line_fit(hx, qy);
  const auto qm = mean_error(qy);
  std::printf(
      "# <dQ/dh> D_silo = %.4f +- %.4f kg/s; relative to <Q> = %.4f +- %.4f kg/s: %.3f +- %.3f"
      " (%zu windows, %.2f <= h/D_silo <= %.2f)\n",
      fitl.slope * dsilo, fitl.slope_error * dsilo, qm.mean, qm.error, fitl.slope * dsilo / qm.mean,
      fitl.slope_error * dsilo / qm.mean, hx.size(), fit[0], fit[1]);
  std::printf("RESULT slope_rel %.4f %.4f Q %.5f %.5f windows %zu\n", fitl.slope * dsilo / qm.mean,
              fitl.slope_error * dsilo / qm.mean, qm.mean, qm.error, hx.size());
}

// Writes the LIGGGHTS deck of the configuration to DIR (simulation/liggghts, `silo simulate --engine liggghts`),
// DIR/packing.data (LIGGGHTS atom_style granular: id type diameter density x y z) from the
// packing, and rewrites DIR/in.silo to start from it: create_box becomes read_data, the filling
// section goes (one SILO_FILL line stays for the importer). The original is kept as in.silo.orig.
void liggghts_from_packing(const sim::SiloConfig& config, const fs::path& packing, const fs::path& dir, int ranks,
                           int thermo) {
  sim::liggghts::DeckOptions deck;
  deck.processes = ranks;
  deck.thermo_steps = thermo;
  sim::liggghts::write_deck(config, dir, deck);
  std::ifstream in(dir / "in.silo");
  if (!in)
    throw silo::InputError((dir / "in.silo").string() +
                           ": cannot open (write it with `silo simulate --engine liggghts`)");
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  in.close();
  // The packing as it is at the opening: one snapshot before the first step.
  auto c = config;
  c.snapshot_interval = 1e9;
  c.threads = 1;
  sim::SiloControl ctl;
  ctl.packing_in = packing;
  silo::results::Snapshot snap;
  bool got = false;
  ctl.on_snapshot = [&](const silo::results::Snapshot& s) {
    snap = s;
    got = true;
  };
  ctl.should_stop = [&] { return got; };
  sim::run_silo(c, ctl);
  if (!got) throw silo::NumericalError("no snapshot of the packing");
  double box[6] = {0, 0, 0, 0, 0, 0};
  bool have_box = false;
  std::vector<std::string> out;
  std::string fill_print;
  for (const auto& l : lines)
    if (l.rfind("print \"SILO_FILL", 0) == 0) fill_print = l;
  bool skipping = false;
  for (const auto& l : lines) {
    if (l.rfind("region domain block ", 0) == 0) {
      std::istringstream s(l.substr(20));
      for (double& b : box) s >> b;
      have_box = static_cast<bool>(s);
    }
    if (l == "create_box 2 domain") {
      out.push_back("# Started from the built-in DEM's packing (dem_bench --liggghts-deck): no filling here.");
      out.push_back("read_data packing.data");
      continue;
    }
    if (l.rfind("# ---- Filling:", 0) == 0) {
      skipping = true;
      out.push_back("# ---- Filling: replaced by read_data packing.data ----");
      out.push_back("run 1");
      out.push_back(fill_print);
      continue;
    }
    if (skipping && l.rfind("# ---- Opening", 0) == 0) skipping = false;
    if (!skipping) out.push_back(l);
  }
  if (!have_box || fill_print.empty())
    throw silo::InputError((dir / "in.silo").string() + ": not a deck of `silo simulate --engine liggghts`");
  const std::size_t n = snap.particles();
  std::ostringstream d;
  d.precision(17);
  d << "LIGGGHTS data file: the packing " << packing.filename().string() << " of silo's built-in DEM\n\n";
  d << n << " atoms\n2 atom types\n\n";
  d << box[0] << " " << box[1] << " xlo xhi\n"
    << box[2] << " " << box[3] << " ylo yhi\n"
    << box[4] << " " << box[5] << " zlo zhi\n\nAtoms\n\n";
  for (std::size_t i = 0; i < n; ++i) {
    const double r = snap.radius[i];
    const double rho = snap.mass[i] / (4.0 / 3.0 * M_PI * r * r * r);
    d << i + 1 << " 1 " << 2 * r << " " << rho << " " << snap.position[3 * i] << " " << snap.position[3 * i + 1] << " "
      << snap.position[3 * i + 2] << "\n";
  }
  d << "\nVelocities\n\n";
  for (std::size_t i = 0; i < n; ++i)
    d << i + 1 << " " << snap.velocity[3 * i] << " " << snap.velocity[3 * i + 1] << " " << snap.velocity[3 * i + 2]
      << " " << snap.angular_velocity[3 * i] << " " << snap.angular_velocity[3 * i + 1] << " "
      << snap.angular_velocity[3 * i + 2] << "\n";
  std::ofstream(dir / "packing.data") << d.str();
  fs::copy_file(dir / "in.silo", dir / "in.silo.orig", fs::copy_options::overwrite_existing);
  std::ofstream o(dir / "in.silo");
  for (const auto& l : out) o << l << "\n";
  std::printf("# %s: LIGGGHTS starts from %s (%zu grains)\n", (dir / "in.silo").c_str(), packing.c_str(), n);
}
}  // namespace

int main(int argc, char** argv) try {
  if (argc < 2) {
    std::fprintf(
        stderr,
        "usage: dem_bench CONFIG.toml [--threads 1,2] [--perf-time s] [--full] [--packing FILE] [--fit LO,HI]\n"
        "       dem_bench --analyze RESULTS.h5 [--fit LO,HI] [--skip s]\n");
    return 2;
  }
  std::vector<int> threads{1, 2};
  double perf_time = 0.3, skip = 0.3;
  int ranks = 2;   // MPI ranks of the LIGGGHTS deck
  int thermo = 0;  // its thermo interval (steps; 0: one line per sample window)
  bool full = false;
  double orifice = 0, max_time = 0;  // overrides of silo.orifice_diameter and run.max_time
  std::vector<double> fit;
  fs::path packing, save, liggghts_deck, analyze_file;  // save: results file of the full discharge
  std::string config_arg;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--threads" && i + 1 < argc) {
      threads.clear();
      for (double t : parse_list(argv[++i])) threads.push_back(static_cast<int>(t));
    } else if (a == "--perf-time" && i + 1 < argc)
      perf_time = std::atof(argv[++i]);
    else if (a == "--full")
      full = true;
    else if (a == "--save" && i + 1 < argc)
      save = argv[++i];
    else if (a == "--orifice" && i + 1 < argc)
      orifice = std::atof(argv[++i]);
    else if (a == "--max-time" && i + 1 < argc)
      max_time = std::atof(argv[++i]);
    else if (a == "--packing" && i + 1 < argc)
      packing = argv[++i];
    else if (a == "--fit" && i + 1 < argc)
      fit = parse_list(argv[++i]);
    else if (a == "--skip" && i + 1 < argc)
      skip = std::atof(argv[++i]);
    else if (a == "--liggghts-deck" && i + 1 < argc)
      liggghts_deck = argv[++i];
    else if (a == "--np" && i + 1 < argc)
      ranks = std::atoi(argv[++i]);
    else if (a == "--thermo" && i + 1 < argc)
      thermo = std::atoi(argv[++i]);
    else if (a == "--analyze" && i + 1 < argc)
      analyze_file = argv[++i];
    else if (config_arg.empty() && a.rfind("--", 0) != 0)
      config_arg = a;
    else
      throw silo::ConfigError("unknown argument " + a);
  }
  if (!analyze_file.empty()) {
    // A results file, or a LIGGGHTS deck folder that has been run (imported here).
    sim::liggghts::ImportOptions io;
    io.snapshots = false;
    const auto r = fs::is_directory(analyze_file) ? sim::liggghts::import_deck(analyze_file, io)
                                                  : silo::results::read(analyze_file);
    if (!r.discharge) throw silo::InputError(analyze_file.string() + ": no discharge table");
    const auto q = flow_rate(r, skip);
    std::printf("# %s: Q = %.5f +- %.5f kg/s over %zu windows after %.2f s\n", analyze_file.c_str(), q.mean, q.error,
                q.n, skip);
    std::printf("RESULT Q %.5f %.5f windows %zu\n", q.mean, q.error, q.n);
    if (full) analyze(r, r.metadata.silo_diameter, fit, skip);
    return 0;
  }
  const fs::path config_path = config_arg;
  auto config = sim::load_silo_config(config_path);
  if (orifice > 0) config.orifice_diameter = orifice;
  if (max_time > 0) config.max_discharge_time = max_time;
  const auto ts = sim::time_step(config);
  if (packing.empty()) packing = config_path.stem().string() + ".packing";
  if (!liggghts_deck.empty()) {
    liggghts_from_packing(config, packing, liggghts_deck, ranks, thermo);
    return 0;
  }
  std::printf("# %s: D_silo/d = %.3g, D/d = %.3g, Y = %.3g Pa, e_n = %.2f, mu = %.3g, mu_F = %.2f\n",
              config_path.filename().c_str(), config.silo_diameter / config.grain_diameter,
              config.orifice_diameter / config.grain_diameter, config.youngs_modulus, config.restitution,
              config.friction, config.filling_friction);
  std::printf("# dt = %.4g s = t_c/%.1f (t_c = %.4g s at %.3g m/s)\n", ts.dt, ts.contact_time / ts.dt, ts.contact_time,
              ts.impact_speed);
  std::fflush(stdout);
  if (!fs::exists(packing)) {
    sim::SiloControl fill;
    fill.fill_only = true;
    fill.packing_out = packing;
    const double cpu0 = cpu_seconds();
    const auto f = sim::run_silo(config, fill);
    const auto& d = f.metadata.dem;
    std::printf("# filled %s: %.0f grains, phi = %.4f, h0 = %.4g m (h0/D_silo = %.2f), %.1f s wall, %.1f s cpu\n",
                packing.c_str(), d.get("grains_total").value_or(0), f.metadata.packing_fraction, f.metadata.fill_height,
                f.metadata.fill_height / config.silo_diameter, d.get("wall_seconds").value_or(0), cpu_seconds() - cpu0);
    std::printf("# filling: max delta/R* = %.3f, fastest impact %.3f m/s\n",
                d.get("max_relative_overlap_filling").value_or(0), d.get("max_impact_speed_filling").value_or(0));
  } else {
    std::printf("# reusing packing %s\n", packing.c_str());
  }
  std::fflush(stdout);

  // "waits": of the pairs' and sums' shares, the time a thread waits for the others (thread average).
  std::printf("\n%-8s %12s %9s %11s %9s %13s %9s %9s %9s %9s %10s %9s %13s\n", "threads", "p-steps", "wall [s]",
              "p-steps/s", "cpu [s]", "p-steps/cpu-s", "rebuild", "pairs", "sum+wall", "kick", "Q [kg/s]", "+-",
              "waits p/s");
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
    const double wall = d.get("discharge_wall_seconds").value_or(0);
    // Shares of the discharge's wall time per phase of the engine.
    auto share = [&](const char* key) { return d.get(key).value_or(0) / wall; };
    const auto q = flow_rate(r, skip);  // the same windows as a LIGGGHTS run of the same length
    std::printf("%-8d %12.4g %9.3f %11.4g %9.3f %13.4g %8.0f%% %8.0f%% %8.0f%% %8.0f%% %10.5f %9.5f %5.0f%% %5.0f%%\n",
                t, ps, wall, d.get("particle_steps_per_second").value_or(0), cpu, ps / cpu,
                100 * share("profile_rebuild_seconds"), 100 * share("profile_pair_force_seconds"),
                100 * share("profile_sum_wall_kick_seconds"), 100 * share("profile_kick_drift_seconds"), q.mean,
                q.error, 100 * share("profile_pair_wait_seconds"), 100 * share("profile_sum_wait_seconds"));
    // A digest of the discharge curves (every value's bits): equal digests, bit-identical runs.
    std::uint64_t digest = 1469598103934665603ull;
    if (r.discharge)
      for (const auto& col : r.discharge->columns)
        for (double v : col.values) {
          std::uint64_t b = 0;
          std::memcpy(&b, &v, sizeof b);
          digest = (digest ^ b) * 1099511628211ull;
        }
    std::printf("RESULT digest threads %d %016llx\n", t, static_cast<unsigned long long>(digest));
    std::printf("RESULT perf threads %d psteps %.6g wall %.4f cpu %.4f Q %.5f %.5f windows %zu builds %.0f\n", t, ps,
                wall, cpu, q.mean, q.error, q.n, d.get("neighbour_builds").value_or(0));
    // What a particle-step costs: contacts and list pairs per grain at the opening, the kernel's name.
    std::printf("RESULT work threads %d contacts_per_grain %.3f pairs_per_grain %.3f kernel %s\n", t,
                d.get("contacts_per_grain_at_opening").value_or(0),
                d.get("neighbour_pairs_per_grain_at_opening").value_or(0),
                d.get_text("pair_kernel").value_or("?").c_str());
    std::fflush(stdout);
  }
  if (!full) return 0;
  auto c = config;
  c.threads = threads.back();
  sim::SiloControl ctl;
  ctl.packing_in = packing;
  const double cpu0 = cpu_seconds();
  const auto r = sim::run_silo(c, ctl);
  if (!save.empty()) silo::results::write(save, r);
  const auto& d = r.metadata.dem;
  std::printf(
      "\n# full discharge: %.1f s wall, %.1f s cpu, %.4g p-steps/s; delta/R*: max %.3f in the discharge, "
      "%.3f in the filling, at the opening mean %.4f max %.3f\n",
      d.get("wall_seconds").value_or(0), cpu_seconds() - cpu0, d.get("particle_steps_per_second").value_or(0),
      d.get("max_relative_overlap_discharge").value_or(0), d.get("max_relative_overlap_filling").value_or(0),
      d.get("mean_relative_overlap_at_opening").value_or(0), d.get("max_relative_overlap_at_opening").value_or(0));
  analyze(r, config.silo_diameter, fit, skip);
  return 0;
} catch (const silo::Error& e) {
  std::fprintf(stderr, "dem_bench: error: %s\n", e.what());
  return 1;
}
