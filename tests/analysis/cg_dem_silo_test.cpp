// A physical check of the whole chain on a real (tiny) DEM silo: `silo simulate` of soft low-friction
// grains, a short discharge with snapshots, `silo cg` in one height window. On the axis the pressure must
// grow with depth over the column and its maximum must lie above the orifice (z > 0), with p(0) below it:
// the paper's p(z) profile (Pongo et al. 2021, "vertical profiles"). Nothing here is synthetic, so the
// test fails if the stress sign, the wall contacts, the kernel near the plate or the DEM go wrong.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <vector>

#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;

namespace {

// D_silo/d = 6, D/d = 3.5, 500 soft grains (h0 ~ 2.3 D_silo): the paper's hydrogel-like grains
// (Y_m = 1.25e5 Pa, e_n = 0.5, mu = 0.03), filled with `seed`; the [run] section last, so that a
// test can append keys to it.
std::string tiny_silo(int seed, double snapshot_interval, double max_time) {
  return std::string(R"([silo]
diameter = 0.06
height = 0.3
orifice_diameter = 0.035

[grains]
diameter = 0.01
polydispersity = 0.0
density = 1000
youngs_modulus = 1.25e5
poisson_ratio = 0.45
restitution = 0.5
friction = 0.03

[filling]
grains = 500
protocol = "fast"
batches = 2
settle_energy = 1e-4
max_settle_time = 1.5
seed = )") +
         std::to_string(seed) + R"(

[run]
dt_factor = 0.025
sample_interval = 0.1
threads = 1
snapshot_interval = )" +
         std::to_string(snapshot_interval) + "\nmax_time = " + std::to_string(max_time) + "\n";
}

}  // namespace

TEST(CgDemSilo, AxialPressureGrowsWithDepthAndPeaksAboveTheOrifice) {
  TempDir tmp;
  const fs::path cfg = tmp.path / "tiny.toml", run = tmp.path / "run.h5", cg = tmp.path / "cg.h5";
  std::ofstream(cfg) << tiny_silo(3, 0.1, 0.5);  // 0.5 s of discharge, snapshots every 0.1 s
  int code = -1;
  std::string log =
      run_command(std::string(SILO_CLI) + " simulate " + cfg.string() + " -o " + run.string() + " -q 2>&1", &code);
  ASSERT_EQ(code, 0) << log;
  // One height window over the snapshots after the start-up (t >= 0.2 s), averaged.
  log = run_command(
      std::string(SILO_CLI) + " cg " + run.string() + " -o " + cg.string() + " --window time --window-size 0.4 2>&1",
      &code);
  ASSERT_EQ(code, 0) << log;
  if (std::getenv("CG_VERBOSE")) std::printf("%s", log.c_str());
  const auto res = silo::results::read(cg);
  const auto& t = res.tables.at("orifice");
  const auto& prof = res.tables.at("axial_profile");
  ASSERT_GE(t.rows(), 1u);
  const std::size_t f = t.rows() - 1;  // the window of the flowing silo (not the start-up)
  const double d = 0.01, h = t.at("fill_height").values[f];
  std::vector<double> z, p, phi;
  for (std::size_t k = 0; k < prof.rows(); ++k)
    if (static_cast<std::size_t>(prof.at("frame").values[k]) == f && std::isfinite(prof.at("pressure").values[k])) {
      z.push_back(prof.at("z").values[k]);
      p.push_back(prof.at("pressure").values[k]);
      phi.push_back(prof.at("packing_fraction").values[k]);
    }
  // The column on the axis ends lower than the mean fill height h (the surface dips over the orifice):
  // its top is the highest node with phi > 0.3.
  double top = 0;
  for (std::size_t k = 0; k < z.size(); ++k)
    if (phi[k] > 0.3) top = z[k];
  ASSERT_GT(top, 6 * d) << "h = " << h;
  // The raw axial maximum (not the fit): above the orifice, at least half a grain up, and clearly
  // above the pressure at the orifice.
  std::size_t imax = 0;
  for (std::size_t k = 0; k < z.size(); ++k)
    if (z[k] <= top && p[k] > p[imax]) imax = k;
  const double p0 = p.front(), pm = p[imax], zm = z[imax];
  if (std::getenv("CG_VERBOSE"))
    for (std::size_t k = 0; k < z.size(); k += 2) std::printf("z = %.4f  p = %.2f  phi = %.3f\n", z[k], p[k], phi[k]);
  EXPECT_GT(zm, 0.5 * d) << "p_m = " << pm << " Pa at z = " << zm;
  EXPECT_LT(zm, top / 2);
  EXPECT_GT(pm, 1.2 * p0) << "p(0) = " << p0 << " Pa, p_m = " << pm;
  // Growth with depth: the column between the maximum and the top in thirds; the mean p of each third
  // exceeds that of the third above it (a narrow silo has a Janssen-like plateau in the middle, so
  // slab-by-slab monotony is not asked), and the surface carries little.
  double mean[3] = {0, 0, 0};
  int count[3] = {0, 0, 0};
  for (std::size_t k = 0; k < z.size(); ++k)
    if (z[k] >= zm && z[k] <= top) {
      const int third = std::min(2, static_cast<int>(3 * (z[k] - zm) / (top - zm)));
      mean[third] += p[k];
      ++count[third];
    }
  for (int k = 0; k < 3; ++k) {
    ASSERT_GT(count[k], 1);
    mean[k] /= count[k];
  }
  EXPECT_GT(mean[0], mean[1]);
  EXPECT_GT(mean[1], mean[2]);
  EXPECT_LT(p[static_cast<std::size_t>(std::lround(top / (z[1] - z[0])))], 0.3 * pm);
  // The fitted quantities agree: L > 0 and dp/L > 0.
  EXPECT_GT(t.at("pressure_max_height").values[f], 0);
  EXPECT_GT(t.at("pressure_gradient").values[f], 0);
}

namespace {

// phi(0, h) of every snapshot of a coarse-grained run (`silo cg --window snapshot`), from t >= t0.
std::vector<double> orifice_packing(const fs::path& cg, double t0) {
  const auto res = silo::results::read(cg);
  const auto& t = res.tables.at("orifice");
  std::vector<double> phi;
  for (std::size_t k = 0; k < t.rows(); ++k)
    if (t.at("time").values[k] >= t0 && std::isfinite(t.at("packing_fraction_orifice").values[k]))
      phi.push_back(t.at("packing_fraction_orifice").values[k]);
  return phi;
}

double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

// The standard error of the mean from blocks of 4 snapshots (successive ones are correlated).
double block_sem(const std::vector<double>& v) {
  std::vector<double> blocks;
  for (std::size_t k = 0; k + 4 <= v.size(); k += 4) blocks.push_back(mean_of({v.begin() + k, v.begin() + k + 4}));
  const double m = mean_of(blocks);
  double ss = 0;
  for (double b : blocks) ss += (b - m) * (b - m);
  return std::sqrt(ss / static_cast<double>(blocks.size() - 1) / static_cast<double>(blocks.size()));
}

}  // namespace

// The removal depth below the plate: a grain leaves once its centre is removal_depth below z = 0. The
// kernel (w = d/2, cutoff 3 w) of the nodes on the plate reaches 1.5 d down, so with the default for
// runs with snapshots (3 w + d_max/2 = 2 d) phi(0, h) at the orifice centre sees every grain it can
// reach: removing them deeper (4 d) changes it by less than its noise, while the old d_max/2 read it
// low (the grains between -1.5 d and -0.5 d missing). One packing, three discharges (common random
// numbers): the differences are the removal depth's.
TEST(CgDemSilo, OrificePackingIsIndependentOfTheRemovalDepthBeyondTheDefault) {
  TempDir tmp;
  auto config = [&](const std::string& removal) { return tiny_silo(5, 0.02, 0.6) + removal; };
  const std::string silo = SILO_CLI;
  const fs::path packing = tmp.path / "packing.h5";
  std::ofstream(tmp.path / "fill.toml") << config("");
  auto r = run_shell(silo + " simulate " + (tmp.path / "fill.toml").string() + " --fill-only --packing-out " +
                     packing.string() + " -q");
  ASSERT_EQ(r.status, 0) << r.output;
  std::vector<std::vector<double>> phi;
  std::vector<double> recorded;
  for (const std::string depth : {"", "0.04", "0.005"}) {  // the default (0.02 m), 4 d, the old d_max/2
    const std::string tag = depth.empty() ? "default" : depth;
    const fs::path cfg = tmp.path / (tag + ".toml"), run = tmp.path / (tag + ".h5"), cg = tmp.path / (tag + "_cg.h5");
    std::ofstream(cfg) << config(depth.empty() ? "" : "removal_depth = " + depth + "\n");
    r = run_shell(silo + " simulate " + cfg.string() + " --packing-in " + packing.string() + " -o " + run.string() +
                  " -q");
    ASSERT_EQ(r.status, 0) << r.output;
    recorded.push_back(*silo::results::read(run).metadata.dem.get("removal_depth"));
    r = run_shell(silo + " cg " + run.string() + " -o " + cg.string() + " --window snapshot");
    ASSERT_EQ(r.status, 0) << r.output;
    // silo cg says when the run removed grains its kernel reaches (cutoff 1.5 d from the plate).
    EXPECT_EQ(r.output.find("removed its grains") != std::string::npos, depth == "0.005") << r.output;
    phi.push_back(orifice_packing(cg, 0.2));  // after the opening transient
    ASSERT_GE(phi.back().size(), 16u);
  }
  EXPECT_NEAR(recorded[0], 0.02, 1e-12);  // 3 (d/2) + d/2
  EXPECT_NEAR(recorded[1], 0.04, 1e-12);
  const double at_default = mean_of(phi[0]), deeper = mean_of(phi[1]), old = mean_of(phi[2]);
  const double noise = block_sem(phi[0]);
  std::printf("phi(0): default %.4f, 4 d %.4f, d/2 %.4f; noise (sem) %.4f\n", at_default, deeper, old, noise);
  EXPECT_GT(noise, 0);
  EXPECT_LT(std::fabs(deeper - at_default), 2 * noise + 1e-3)
      << "phi(0) depends on the removal depth beyond 3 w + d_max/2";
  EXPECT_GT(at_default - old, 3 * noise) << "the old removal at d_max/2 should read phi(0) low";
}
