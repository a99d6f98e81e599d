// silo liggghts deck|run|import: LIGGGHTS with MPI as the large-scale engine (docs/liggghts.md).
// Thin over silo::simulation::liggghts.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "silo/core/error.hpp"
#include "silo/core/results.hpp"
#include "silo/simulation/liggghts.hpp"
#include "silo/simulation/silo_run.hpp"

namespace silo::app {

namespace fs = std::filesystem;
namespace lg = silo::simulation::liggghts;

namespace {

// A sweep folder holds one deck per point; a deck folder holds deck.toml.
std::vector<fs::path> decks_in(const fs::path& dir) {
  if (fs::exists(dir / "deck.toml")) return {dir};
  std::vector<fs::path> out;
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_directory() && fs::exists(e.path() / "deck.toml")) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  if (out.empty()) throw InputError(dir.string() + ": neither a deck (deck.toml) nor a folder of decks");
  return out;
}

}  // namespace

void add_liggghts_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("liggghts", "LIGGGHTS (MPI) decks from a silo configuration: write, run, import");
  cmd->require_subcommand(1);

  // ---- deck ----
  auto* deck = cmd->add_subcommand("deck", "Write a LIGGGHTS input deck (or one per sweep point) from silo.toml");
  auto config = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto sweep = std::make_shared<std::vector<std::string>>();
  auto repeats = std::make_shared<int>(1);
  auto opts = std::make_shared<lg::DeckOptions>();
  deck->add_option("config", *config, "Silo configuration (TOML, docs/dem-model.md)")->required()->check(CLI::ExistingFile);
  deck->add_option("-o,--output", *out, "Deck folder (a sweep: parent folder of one deck per point)")->required();
  deck->add_option("--np", opts->processes, "MPI ranks of the job scripts")->capture_default_str();
  deck->add_option("--size-classes", opts->size_classes, "Discrete radii for the polydispersity")->capture_default_str();
  deck->add_option("--mesh-segments", opts->mesh_segments, "Triangles around the orifice and side wall (0: auto)")
      ->capture_default_str();
  deck->add_option("--slurm-time", opts->slurm_time, "Slurm --time of run_slurm.sh")->capture_default_str();
  deck->add_option("--slurm-partition", opts->slurm_partition, "Slurm --partition of run_slurm.sh");
  deck->add_option("--sweep", *sweep, "key=v1,v2,... (friction, youngs_modulus, restitution, ...); repeatable");
  deck->add_option("--repeats", *repeats, "Realisations per sweep point (seeds seed, seed+1, ...)")->capture_default_str();
  deck->callback([=] {
    const auto c = simulation::load_silo_config(*config);
    if (sweep->empty() && *repeats == 1) {
      const auto s = lg::write_deck(c, *out, *opts);
      std::printf("%s: %zu grains, dt = %.3g s (t_c/%.0f), %lld steps per %.3g s window, %zu size classes%s%s\n", out->c_str(),
                  s.grains, s.dt, s.contact_time / s.dt, static_cast<long long>(s.window_steps),
                  static_cast<double>(s.window_steps) * s.dt, s.radii.size(), s.soft_particles ? ", soft_particles" : "",
                  s.hard_particles ? ", hard_particles" : "");
      std::printf("run: silo liggghts run %s --np %d   (or sbatch %s/run_slurm.sh)\n", out->c_str(), opts->processes,
                  out->c_str());
      return;
    }
    const auto points = lg::expand_sweep(c, *sweep, *repeats);
    fs::create_directories(*out);
    for (const auto& p : points) {
      lg::write_deck(p.config, fs::path(*out) / p.name, *opts);
      std::printf("%s\n", (fs::path(*out) / p.name).c_str());
    }
    std::printf("%zu decks; run: silo liggghts run %s, import: silo liggghts import %s -o results/\n", points.size(),
                out->c_str(), out->c_str());
  });

  // ---- run ----
  auto* run = cmd->add_subcommand("run", "Run a deck (or every deck of a sweep folder) with mpirun");
  auto dir = std::make_shared<std::string>();
  auto ropts = std::make_shared<lg::RunOptions>();
  run->add_option("deck", *dir, "Deck folder, or a folder of decks")->required()->check(CLI::ExistingDirectory);
  run->add_option("--np", ropts->processes, "MPI ranks")->capture_default_str();
  run->add_option("--liggghts", ropts->executable, "LIGGGHTS executable")->capture_default_str();
  run->add_flag("--verbose", [ropts](std::int64_t) { ropts->quiet = false; }, "LIGGGHTS output on the terminal");
  run->callback([=] {
    for (const auto& d : decks_in(*dir)) {
      const double s = lg::run_deck(d, *ropts);
      std::printf("%s: done in %.1f s (%d ranks); import: silo liggghts import %s -o run.h5\n", d.c_str(), s,
                  ropts->processes, d.c_str());
    }
  });

  // ---- import ----
  auto* imp = cmd->add_subcommand("import", "Read a run deck's logs and dumps into a results file (one per deck)");
  auto idir = std::make_shared<std::string>();
  auto iout = std::make_shared<std::string>();
  auto iopts = std::make_shared<lg::ImportOptions>();
  imp->add_option("deck", *idir, "Deck folder that has been run, or a folder of decks")->required()->check(CLI::ExistingDirectory);
  imp->add_option("-o,--output", *iout, "Results file (.h5); for a folder of decks: a folder")->required();
  imp->add_flag("--no-snapshots", [iopts](std::int64_t) { iopts->snapshots = false; }, "Leave the particle dumps out");
  imp->callback([=] {
    const auto decks = decks_in(*idir);
    const bool many = !fs::exists(fs::path(*idir) / "deck.toml");
    if (many) fs::create_directories(*iout);
    for (const auto& d : decks) {
      const auto r = lg::import_deck(d, *iopts);
      const fs::path target = many ? fs::path(*iout) / (d.filename().string() + ".h5") : fs::path(*iout);
      results::write(target, r);
      std::printf("%s: %zu discharge rows, %zu filling rows, %zu snapshots (%s)\n", target.c_str(),
                  r.discharge ? r.discharge->rows() : 0, r.filling ? r.filling->rows() : 0, r.snapshots.size(),
                  r.metadata.dem.get_text("termination").value_or("?").c_str());
    }
  });
}

}  // namespace silo::app
