// silo simulate CONFIG.toml -o OUT.h5: the built-in DEM silo discharge (docs/dem-model.md), written in
// the shared results format. Thin over silo::simulation::run_silo. With --engine liggghts the same
// configuration becomes a LIGGGHTS deck (cmd_liggghts.cpp, docs/liggghts.md).
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "format.hpp"
#include "liggghts_cli.hpp"
#include "silo/core/error.hpp"
#include "silo/core/results.hpp"
#include "silo/simulation/silo_run.hpp"

namespace silo::app {

namespace fs = std::filesystem;

namespace {
std::atomic<bool> interrupted{false};
extern "C" void on_signal(int) { interrupted = true; }

struct SimulateArgs {
  std::string engine = "builtin";
  std::string config, output, packing_in, packing_out, checkpoint;
  int threads = -1;
  bool resume = false, fill_only = false, quiet = false, dry_run = false;
};

// Idle OpenMP threads spin by default, which on a shared machine (more runnable threads than cores)
// costs far more than it saves; sleeping at once costs 18 % of the wall time on 2 idle cores, where
// a DEM step takes some 200 microseconds and has several barriers. So a waiting thread spins 30000
// times (some 10 microseconds), then sleeps. libgomp reads OMP_WAIT_POLICY and GOMP_SPINCOUNT when
// it is loaded, so when the user chose neither, set them and execute this command once more
// (Linux: /proc/self).
void prefer_passive_openmp() {
  if (std::getenv("OMP_WAIT_POLICY") || std::getenv("GOMP_SPINCOUNT")) return;
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  const std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (all.empty()) return;
  std::vector<std::string> parts;
  std::size_t p = 0;
  while (p < all.size()) {
    const auto q = all.find('\0', p);
    parts.push_back(all.substr(p, q == std::string::npos ? std::string::npos : q - p));
    if (q == std::string::npos) break;
    p = q + 1;
  }
  std::vector<char*> argv;
  for (auto& a : parts) argv.push_back(a.data());
  argv.push_back(nullptr);
  ::setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
  ::setenv("GOMP_SPINCOUNT", "30000", 1);
  ::execv("/proc/self/exe", argv.data());  // returns only on failure: carry on as we are
}

std::string duration(double s) {
  if (!(s >= 0) || s > 1e7) return "?";
  char buf[32];
  if (s < 90)
    std::snprintf(buf, sizeof buf, "%.0f s", s);
  else if (s < 5400)
    std::snprintf(buf, sizeof buf, "%.1f min", s / 60);
  else
    std::snprintf(buf, sizeof buf, "%.1f h", s / 3600);
  return buf;
}
}  // namespace

void add_simulate_command(CLI::App& app) {
  auto args = std::make_shared<SimulateArgs>();
  auto engine_args = std::make_shared<liggghts_cli::EngineArgs>();
  auto* cmd = app.add_subcommand("simulate", "Simulate a silo discharge: the built-in DEM, or a LIGGGHTS (MPI) deck");
  cmd->add_option("config", args->config,
                  "TOML configuration (docs/dem-model.md lists the keys); liggghts --run: also a deck folder")
      ->required();
  cmd->add_option("--engine", args->engine, "builtin (this machine, OpenMP) or liggghts (write a deck for MPI)")
      ->check(CLI::IsMember({"builtin", "liggghts"}))
      ->capture_default_str();
  cmd->add_option("-o,--output", args->output,
                  "Results file to write (HDF5, the shared results format); liggghts: the deck folder");
  const std::string builtin = "Built-in DEM (--engine builtin)";
  std::vector<CLI::Option*> builtin_only;
  builtin_only.push_back(
      cmd->add_option("--threads", args->threads, "OpenMP threads (overrides run.threads; 0: all cores)")
          ->check(CLI::Range(0, 1024))
          ->group(builtin));
  builtin_only.push_back(
      cmd->add_option("--packing-out", args->packing_out, "Save the filled packing here (reuse with --packing-in)")
          ->group(builtin));
  builtin_only.push_back(
      cmd->add_option("--packing-in", args->packing_in, "Start from a saved packing instead of filling")
          ->check(CLI::ExistingFile)
          ->group(builtin));
  builtin_only.push_back(
      cmd->add_flag("--fill-only", args->fill_only, "Stop after the filling (with --packing-out)")->group(builtin));
  builtin_only.push_back(cmd->add_option("--checkpoint", args->checkpoint,
                                         "Checkpoint file, written every run.checkpoint_interval and on Ctrl-C")
                             ->group(builtin));
  builtin_only.push_back(
      cmd->add_flag("--resume", args->resume, "Continue from --checkpoint exactly where it stopped")->group(builtin));
  cmd->add_flag("-q,--quiet", args->quiet, "No progress line");
  cmd->add_flag("--dry-run", args->dry_run, "Check the configuration, print the time step and exit");
  const auto liggghts_only = liggghts_cli::add_engine_options(*cmd, *engine_args);
  cmd->footer(
      "The time step is run.dt_factor (default 1/40) times the Hertz contact time at the impact speed of\n"
      "a grain falling the fill height; it is printed at the start and checked against the fastest impact\n"
      "seen (metadata.dem). Both engines use it.\n"
      "LIGGGHTS: silo simulate --engine liggghts silo.toml -o deck/ [--run] writes in.silo, the STL meshes,\n"
      "run_mpi.sh and run_slurm.sh; silo import liggghts deck/ reads the run back (docs/liggghts.md).");
  cmd->callback([args, engine_args, builtin_only, liggghts_only] {
    if (args->engine == "liggghts") {
      for (const auto* o : builtin_only)
        if (o->count() > 0) throw ConfigError(o->get_name() + " is an option of --engine builtin");
      engine_args->quiet = args->quiet;
      liggghts_cli::simulate(args->config, args->output, args->dry_run, *engine_args);
      return;
    }
    for (const auto* o : liggghts_only)
      if (o->count() > 0) throw ConfigError(o->get_name() + " is an option of --engine liggghts");
    if (!std::filesystem::is_regular_file(args->config)) throw InputError(args->config + ": no such file");
    auto config = simulation::load_silo_config(args->config);
    if (args->threads >= 0) config.threads = args->threads;
    if (args->resume && args->checkpoint.empty()) throw ConfigError("--resume needs --checkpoint FILE");
    if (args->resume && !args->packing_in.empty()) throw ConfigError("--resume and --packing-in exclude each other");
    if (args->fill_only && args->packing_out.empty() && args->output.empty())
      throw ConfigError("--fill-only without --packing-out or --output would throw the packing away");
    if (!args->dry_run && args->output.empty() && !args->fill_only) throw ConfigError("give -o OUT.h5");
    if (!args->output.empty()) {
      const auto dir = fs::absolute(args->output).parent_path();
      if (!fs::is_directory(dir)) throw InputError(args->output + ": folder does not exist");
      if (::access(dir.c_str(), W_OK) != 0) throw InputError(args->output + ": folder is not writable");
    }
    if (!args->dry_run && config.threads != 1) prefer_passive_openmp();
    const auto ts = simulation::time_step(config);
    std::fprintf(stderr, "silo simulate: dt = %.4g s (t_c = %.4g s at %.3g m/s, dt/t_c = 1/%.1f)\n", ts.dt,
                 ts.contact_time, ts.impact_speed, ts.contact_time / ts.dt);
    if (args->dry_run) return;

    simulation::SiloControl control;
    control.packing_in = args->packing_in;
    control.packing_out = args->packing_out;
    control.checkpoint = args->checkpoint;
    control.resume = args->resume;
    control.fill_only = args->fill_only;
    interrupted = false;
    auto old_int = std::signal(SIGINT, on_signal);
    auto old_term = std::signal(SIGTERM, on_signal);
    control.should_stop = [] { return interrupted.load(); };
    const bool tty = ::isatty(STDERR_FILENO) != 0;
    double last_line = -1e9;
    std::size_t left_at_open = 0;
    double wall_at_open = -1;
    if (!args->quiet)
      control.on_progress = [&](const simulation::SiloProgress& p) {
        if (!tty && p.wall_seconds - last_line < 10) return;
        last_line = p.wall_seconds;
        std::string eta = "?";
        if (p.phase == "discharge") {
          if (wall_at_open < 0) {
            wall_at_open = p.wall_seconds;
            left_at_open = p.grains_left;
          } else if (left_at_open > p.grains_left) {
            const double rate = static_cast<double>(left_at_open - p.grains_left) / (p.wall_seconds - wall_at_open);
            eta = duration(static_cast<double>(p.grains_left) / rate);
          }
        }
        // While filling, the grains counted are those deposited so far; in the discharge, those left.
        std::fprintf(stderr, "%s[%s] t = %.2f s  grains %s %zu/%zu  Q = %.4g kg/s  ETA %s   %s", tty ? "\r" : "",
                     p.phase.c_str(), p.time, p.phase == "filling" ? "in" : "left", p.grains_left, p.grains_total,
                     p.flow_rate, eta.c_str(), tty ? "" : "\n");
        std::fflush(stderr);
      };
    results::Run run;
    try {
      // With an output file the snapshots go to it as they are taken (bounded memory).
      run = args->output.empty() ? simulation::run_silo(config, control)
                                 : simulation::run_silo_streaming(config, control, args->output);
    } catch (...) {
      std::signal(SIGINT, old_int);
      std::signal(SIGTERM, old_term);
      throw;
    }
    std::signal(SIGINT, old_int);
    std::signal(SIGTERM, old_term);
    if (!args->quiet && tty) std::fprintf(stderr, "\n");
    const auto termination = run.metadata.dem.get_text("termination").value_or("?");
    if (termination == "interrupted") {
      if (run.metadata.dem.get_text("interrupted_in").value_or("") == "filling")
        std::fprintf(stderr, "silo simulate: interrupted while filling; no results file or checkpoint written\n");
      else if (args->checkpoint.empty() || args->output.empty())
        std::fprintf(stderr, "silo simulate: interrupted%s; no results file written\n",
                     args->checkpoint.empty() ? "" : ", checkpoint saved (continue with --resume)");
      else
        std::fprintf(
            stderr,
            "silo simulate: interrupted, checkpoint saved (continue with --resume -o %s); the run so far is in %s\n",
            args->output.c_str(), args->output.c_str());
      std::exit(exit_interrupted);
    }
    const auto& md = run.metadata;
    std::fprintf(
        stderr, "silo simulate: %s; phi = %.4f, h0 = %.4g m, %zu discharge rows, %zu snapshots, %s wall%s%s\n",
        termination.c_str(), md.packing_fraction, md.fill_height,
        run.discharge ? run.discharge->rows() : std::size_t{0},
        static_cast<std::size_t>(md.dem.get("snapshots_written").value_or(static_cast<double>(run.snapshots.size()))),
        duration(md.dem.get("wall_seconds").value_or(0)).c_str(), args->output.empty() ? "" : " -> ",
        args->output.c_str());
    if (auto r = md.dem.get("dt_over_contact_time_seen"); r && *r > config.dt_factor * 1.25)
      std::fprintf(stderr,
                   "silo simulate: warning: the fastest impact seen gives dt/t_c = %.3g > %.3g; lower run.dt_factor\n",
                   *r, config.dt_factor);
  });
}

}  // namespace silo::app
