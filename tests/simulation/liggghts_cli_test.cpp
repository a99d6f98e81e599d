// `silo simulate --engine liggghts` and `silo import liggghts` as a user runs them: the deck, bad
// input (missing folder, a deck never run, liggghts or mpirun missing or failing, a truncated dump),
// and a tiny real run chained through the downstream commands (cg, plot, average), which must
// take the imported file unchanged. The real run is skipped with a visible reason without liggghts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "../support/test_util.hpp"
#include "silo/core/names.hpp"
#include "silo/core/results.hpp"
#include "silo/simulation/dem.hpp"
#include "silo/simulation/liggghts.hpp"
#include "tiny_silo.hpp"

namespace fs = std::filesystem;
namespace lg = silo::simulation::liggghts;

namespace {

struct Result {
  int code = -1;
  std::string out, err;
};

// Runs `silo ARGS` (with an optional environment prefix) in dir; stdout and stderr apart.
Result silo_cli(const std::string& args, const fs::path& dir, const std::string& env = "") {
  Result r;
  const fs::path err = dir / ".stderr";
  r.out =
      run_command("cd " + dir.string() + " && " + env + " " + SILO_CLI + " " + args + " 2>" + err.string(), &r.code);
  std::ifstream in(err);
  std::stringstream s;
  s << in.rdbuf();
  r.err = s.str();
  fs::remove(err);
  return r;
}

std::size_t lines(const std::string& s) {
  std::size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// 100 soft grains, D_silo/d = 6, D/d = 3: fills in one batch, flows for a few tenths of a second.
const char* tiny_toml =
    "[silo]\ndiameter = 0.06\nheight = 0.2\norifice_diameter = 0.03\n"
    "[grains]\ndiameter = 0.01\nyoungs_modulus = 1.25e5\nrestitution = 0.5\nfriction = 0.3\n"
    "[filling]\ngrains = 100\nbatches = 1\nprotocol = \"slow\"\nmax_settle_time = 0.5\nsettle_energy = 1e-3\n"
    "[run]\nmax_time = 0.4\nsnapshot_interval = 0.1\nclog_time = 0.3\n";

#define SKIP_WITHOUT_LIGGGHTS() \
  if (!lg::available()) GTEST_SKIP() << "liggghts is not installed (scripts/setup.sh --with-liggghts installs it)"

}  // namespace

TEST(LiggghtsCli, WritesTheDeckAndRefusesBadInputInOneLine) {
  TempDir dir;
  std::ofstream(dir.path / "silo.toml") << tiny_toml;

  auto r = silo_cli("simulate --engine liggghts silo.toml -o deck", dir.path);
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* f : {"in.silo", "silo.toml", "deck.toml", "run_mpi.sh", "run_slurm.sh", "side_wall.stl",
                        "bottom_plate.stl", "plug.stl", "outlet.stl"})
    EXPECT_TRUE(fs::exists(dir.path / "deck" / f)) << f;
  EXPECT_NE(r.out.find("silo simulate --engine liggghts --run deck"), std::string::npos) << r.out;

  // Each refusal: exit 1, one line naming the problem, nothing written.
  auto refused = [&](const std::string& args, const std::string& says, const std::string& env = "") {
    const auto e = silo_cli(args, dir.path, env);
    EXPECT_EQ(e.code, 1) << args << "\n" << e.err;
    EXPECT_EQ(lines(e.err), 1u) << args << "\n" << e.err;
    EXPECT_EQ(e.err.rfind("silo: error: ", 0), 0u) << e.err;
    EXPECT_NE(e.err.find(says), std::string::npos) << args << "\n" << e.err;
  };
  refused("import liggghts nowhere/", "nowhere/: no such folder");
  fs::create_directories(dir.path / "empty");
  refused("import liggghts empty", "empty: neither a LIGGGHTS deck (no deck.toml) nor a folder of decks");
  refused("import liggghts deck", "deck/log.liggghts: cannot open (has the deck been run?");
  EXPECT_FALSE(fs::exists(dir.path / "deck.h5"));
  refused("simulate --engine liggghts --run nowhere/", "nowhere/: no such file or folder");
  refused("simulate --engine liggghts --run silo.toml -o fresh",
          "liggghts not found on PATH; install with scripts/setup.sh --with-liggghts", "PATH=/nonexistent");
  EXPECT_FALSE(fs::exists(dir.path / "fresh"));
  refused("simulate --engine liggghts --run deck", "liggghts not found on PATH", "PATH=/nonexistent");
  refused("simulate --engine liggghts silo.toml -o d2 --threads 2", "--threads is an option of --engine builtin");
  refused("simulate silo.toml -o x.h5 --np 2", "--np is an option of --engine liggghts");
  refused("simulate --engine liggghts silo.toml -o sweep --sweep restitution=0.5,0.04", "LIGGGHTS needs e_n > 0.05");
  EXPECT_FALSE(fs::exists(dir.path / "sweep"));
  EXPECT_FALSE(fs::exists(dir.path / ".sweep.partial"));

  // mpirun that fails at once: the run is refused with mpirun's own first line, the log named.
  fs::create_directories(dir.path / "bin");
  std::ofstream(dir.path / "bin/mpirun") << "#!/bin/sh\necho 'mpirun: no slots available'\nexit 3\n";
  std::ofstream(dir.path / "bin/liggghts") << "#!/bin/sh\nexit 0\n";
  fs::permissions(dir.path / "bin/mpirun", fs::perms::owner_all);
  fs::permissions(dir.path / "bin/liggghts", fs::perms::owner_all);
  refused("simulate --engine liggghts --run deck --np 1 -q", "LIGGGHTS failed in deck (mpirun: no slots available)",
          "PATH=" + (dir.path / "bin").string() + ":/usr/bin:/bin");

  // A deck holding a run is not overwritten without --force.
  std::ofstream(dir.path / "deck/log.liggghts") << "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\n";
  refused("simulate --engine liggghts silo.toml -o deck", "deck: holds a LIGGGHTS run (log.liggghts); --force");
  EXPECT_TRUE(fs::exists(dir.path / "deck/log.liggghts"));
  EXPECT_EQ(silo_cli("simulate --engine liggghts silo.toml -o deck --force", dir.path).code, 0);
  EXPECT_FALSE(fs::exists(dir.path / "deck/log.liggghts"));

  // A sweep: one deck per point and repeat.
  r = silo_cli("simulate --engine liggghts silo.toml -o sweep --sweep friction=0.1,0.5 --repeats 2", dir.path);
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* p : {"friction=0.1_rep0", "friction=0.1_rep1", "friction=0.5_rep0", "friction=0.5_rep1"})
    EXPECT_TRUE(fs::exists(dir.path / "sweep" / p / "in.silo")) << p;
  refused("simulate --engine liggghts silo.toml -o sweep --sweep friction=0.2", "sweep: already holds decks; --force");
  // Running a folder of decks: each failure is reported, the rest still run, the exit code says so.
  const auto all = silo_cli("simulate --engine liggghts --run sweep -q", dir.path,
                            "PATH=" + (dir.path / "bin").string() + ":/usr/bin:/bin");
  EXPECT_EQ(all.code, 1);
  EXPECT_NE(all.err.find("4 of 4 decks failed (first: LIGGGHTS failed in sweep/friction=0.1_rep0 (mpirun: no slots"),
            std::string::npos)
      << all.err;
  EXPECT_EQ(lines(all.out), 4u) << all.out;
}

TEST(LiggghtsCli, TinyRunImportsIntoWhatCgPlotAndAverageRead) {
  SKIP_WITHOUT_LIGGGHTS();
  TempDir dir;
  std::ofstream(dir.path / "silo.toml") << tiny_toml;
  // Two repeats (seeds 1 and 2), run on one rank each: the machine running ctest is shared.
  auto r = silo_cli("simulate --engine liggghts silo.toml -o runs --repeats 2 --np 1 --run", dir.path);
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  r = silo_cli("import liggghts runs", dir.path);
  ASSERT_EQ(r.code, 0) << r.err;
  const fs::path run_h5 = dir.path / "runs/base_rep0.h5";
  ASSERT_TRUE(fs::exists(run_h5)) << r.out;
  ASSERT_TRUE(fs::exists(dir.path / "runs/base_rep1.h5")) << r.out;

  const auto run = silo::results::read(run_h5);
  ASSERT_TRUE(run.discharge && run.filling);
  EXPECT_GE(run.discharge->rows(), 3u);
  EXPECT_GE(run.filling->rows(), 1u);
  const auto& out = run.discharge->at(silo::names::grains_discharged).values;
  EXPECT_GT(out.back(), 5) << "grains flowed out";
  ASSERT_GE(run.snapshots.size(), 2u);
  EXPECT_GT(run.snapshots.front().contacts(), run.snapshots.front().particles());

  // The downstream commands take the imported files as they are.
  r = silo_cli("cg runs/base_rep0.h5 -o cg.h5 --no-orifice", dir.path);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto cg = silo::results::read(dir.path / "cg.h5");
  ASSERT_FALSE(cg.fields.empty());
  r = silo_cli("plot discharge runs/base_rep0.h5 runs/base_rep1.h5 --abscissa time -o q", dir.path);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_GT(fs::file_size(dir.path / "q.pdf"), 1000u);
  EXPECT_TRUE(fs::exists(dir.path / "q.png"));
  r = silo_cli("plot filling runs/base_rep0.h5 -o fill", dir.path);
  EXPECT_EQ(r.code, 0) << r.err;
  r = silo_cli("average runs/base_rep0.h5 runs/base_rep1.h5 --grid t -o mean.h5", dir.path);
  EXPECT_EQ(r.code, 0) << r.err;
  r = silo_cli("info runs/base_rep0.h5", dir.path);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("engine=liggghts"), std::string::npos) << r.out;

  // A dump cut short (a run killed while writing): one line naming the file and line, no results file.
  const auto dumps = fs::directory_iterator(dir.path / "runs/base_rep0/dump");
  fs::path particles;
  for (const auto& e : dumps)
    if (e.path().filename().string().rfind("particles.", 0) == 0) particles = e.path();
  ASSERT_FALSE(particles.empty());
  std::string text;
  {
    std::ifstream in(particles);
    std::stringstream s;
    s << in.rdbuf();
    text = s.str();
  }
  std::ofstream(particles) << text.substr(0, text.size() / 2);
  const auto t = silo_cli("import liggghts runs/base_rep0 -o cut.h5", dir.path);
  EXPECT_EQ(t.code, 1);
  EXPECT_EQ(lines(t.err), 1u) << t.err;
  EXPECT_NE(t.err.find(particles.filename().string() + ":"), std::string::npos) << t.err;
  EXPECT_FALSE(fs::exists(dir.path / "cut.h5"));
}

// The conical hopper from a TOML through `silo simulate --engine liggghts --run` and the import: the
// grains rest on the cone (none below its surface at the opening, the cone's contacts on it), the
// cone carries most of their weight, and they leave through the orifice at its apex.
TEST(LiggghtsCli, TinyConeSiloDischargesThroughTheApex) {
  SKIP_WITHOUT_LIGGGHTS();
  TempDir dir;
  const auto toml = silo::test::write_tiny_cone_toml(dir.path / "cone.toml");
  const auto c = silo::simulation::load_silo_config(toml);
  const double ro = c.orifice_diameter / 2, zh = silo::simulation::hopper_height(c);
  const double theta = c.hopper_half_angle * silo::pi / 180;
  // One rank: the machine running ctest is shared.
  auto r = silo_cli("simulate --engine liggghts cone.toml -o cone --np 1 --run", dir.path);
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  EXPECT_NE(r.out.find("hopper cone up to z_h = "), std::string::npos) << r.out;
  r = silo_cli("import liggghts cone -o cone.h5", dir.path);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto run = silo::results::read(dir.path / "cone.h5");
  EXPECT_EQ(run.metadata.dem.get_text("bottom").value_or(""), "hopper cone");
  ASSERT_TRUE(run.discharge && run.filling);
  ASSERT_GE(run.discharge->rows(), 3u);

  // Out through the orifice: grains counted by the outlet below it, a positive flow rate.
  const auto& out = run.discharge->at(silo::names::grains_discharged).values;
  const auto& q = run.discharge->at(silo::names::flow_rate).values;
  EXPECT_GT(out.back(), 30) << "grains left through the apex";
  double q_sum = 0;
  for (double x : q) q_sum += x;
  EXPECT_GT(q_sum / static_cast<double>(q.size()), 0) << "Q > 0";

  // At the opening the grains rest in the cone: every centre below z_h lies at least a radius (less
  // a soft overlap) inside the cone's surface.
  ASSERT_FALSE(run.snapshots.empty());
  const auto& s = run.snapshots.front();
  ASSERT_NEAR(s.time, 0, 1e-9);
  const double grains = static_cast<double>(s.particles());
  ASSERT_GT(grains, 100);
  std::size_t in_hopper = 0;
  double deepest = 1;  // the smallest (distance to the cone) / radius
  for (std::size_t i = 0; i < s.particles(); ++i) {
    const double* x = &s.position[3 * i];
    EXPECT_GT(x[2], 0) << "grain " << i << " below the orifice plane while the plug is shut";
    if (x[2] > zh) continue;
    ++in_hopper;
    const double inside = (ro + x[2] * std::tan(theta) - std::hypot(x[0], x[1])) * std::cos(theta);
    deepest = std::min(deepest, inside / s.radius[i]);
  }
  EXPECT_GT(in_hopper, 100u) << "the hopper holds most of the 300 grains";
  EXPECT_GT(deepest, 0.9) << "a grain overlaps the cone by more than a tenth of its radius";
  // The cone's contacts (wall 4, hopper, as in the built-in DEM; the plug is wall 1) touch it where
  // the geometry says: the contact point on the cone, a radius (less the overlap) from the centre.
  std::size_t on_cone = 0;
  for (std::size_t k = 0; k < s.contacts(); ++k) {
    if (s.contact_j[k] != -(silo::simulation::hopper + 1)) continue;
    const auto i = static_cast<std::size_t>(s.contact_i[k]);
    const double* p = &s.contact_point[3 * k];
    ++on_cone;
    EXPECT_NEAR(std::hypot(p[0], p[1]), ro + p[2] * std::tan(theta), 1e-9);
    const double* b = &s.branch_vector[3 * k];
    EXPECT_NEAR(std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]), s.radius[i], 0.1 * s.radius[i]);
  }
  EXPECT_GT(on_cone, 20u);

  // The basal force: the cone holds the grains' weight less what the side wall and the plug carry.
  const double weight = grains * run.metadata.unit_grain_mass * c.gravity;
  const double f_fill = run.filling->at(silo::names::basal_force).values.back();
  std::printf(
      "[ cone ] %.0f grains, %zu in the hopper, filling F_b = %.4g N of W = %.4g N, %.0f out, "
      "deepest %.3f r\n",
      grains, in_hopper, f_fill, weight, out.back(), deepest);
  EXPECT_GT(f_fill, 0.5 * weight);
  EXPECT_LT(f_fill, weight * 1.02);
  EXPECT_GT(run.discharge->at(silo::names::basal_force).values.front(), 0);
}
