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

TEST(CgDemSilo, AxialPressureGrowsWithDepthAndPeaksAboveTheOrifice) {
  TempDir tmp;
  const fs::path cfg = tmp.path / "tiny.toml", run = tmp.path / "run.h5", cg = tmp.path / "cg.h5";
  // D_silo/d = 6, D/d = 3.5, 500 soft grains (h0 ~ 2.3 D_silo): the paper's hydrogel-like grains
  // (Y_m = 1.25e5 Pa, e_n = 0.5, mu = 0.03), 0.5 s of discharge with snapshots every 0.1 s.
  std::ofstream(cfg) << R"([silo]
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
seed = 3
settle_energy = 1e-4
max_settle_time = 1.5

[run]
dt_factor = 0.025
sample_interval = 0.1
snapshot_interval = 0.1
max_time = 0.5
threads = 1
)";
  int code = -1;
  std::string log = run_command(std::string(SILO_CLI) + " simulate " + cfg.string() + " -o " + run.string() + " -q 2>&1", &code);
  ASSERT_EQ(code, 0) << log;
  // One height window over the snapshots after the start-up (t >= 0.2 s), averaged.
  log = run_command(std::string(SILO_CLI) + " cg " + run.string() + " -o " + cg.string() +
                        " --window time --window-size 0.4 2>&1",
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
