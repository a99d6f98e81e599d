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
  // D_silo/d = 6, D/d = 3.5, 300 soft grains (h0 ~ 2 D_silo): the paper's hydrogel-like grains
  // (Y_m = 1.25e5 Pa, e_n = 0.5, mu = 0.03), 0.6 s of discharge with snapshots every 0.1 s.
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
grains = 300
protocol = "fast"
batches = 2
seed = 3
settle_energy = 1e-4
max_settle_time = 1.5

[run]
dt_factor = 0.025
sample_interval = 0.1
snapshot_interval = 0.1
max_time = 0.6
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
  std::vector<double> z, p;
  for (std::size_t k = 0; k < prof.rows(); ++k)
    if (static_cast<std::size_t>(prof.at("frame").values[k]) == f && std::isfinite(prof.at("pressure").values[k])) {
      z.push_back(prof.at("z").values[k]);
      p.push_back(prof.at("pressure").values[k]);
    }
  ASSERT_GT(h, 6 * d);
  // The raw axial maximum (not the fit): above the orifice, at least half a grain up, and clearly
  // above the pressure at the orifice.
  std::size_t imax = 0;
  for (std::size_t k = 0; k < z.size(); ++k)
    if (z[k] <= h && p[k] > p[imax]) imax = k;
  const double p0 = p.front(), pm = p[imax], zm = z[imax];
  if (std::getenv("CG_VERBOSE"))
    for (std::size_t k = 0; k < z.size(); k += 2) std::printf("z = %.4f  p = %.2f\n", z[k], p[k]);
  EXPECT_GT(zm, 0.5 * d) << "p_m = " << pm << " Pa at z = " << zm;
  EXPECT_LT(zm, h / 2);
  EXPECT_GT(pm, 1.2 * p0) << "p(0) = " << p0 << " Pa, p_m = " << pm;
  // Growth with depth: from the maximum to one grain below the surface, the mean p of each 1-d slab
  // exceeds that of the slab above it, and the top slab carries far less than the maximum.
  std::vector<double> slab;
  for (double z0 = zm; z0 + d <= h - d; z0 += d) {
    double s = 0;
    int n = 0;
    for (std::size_t k = 0; k < z.size(); ++k)
      if (z[k] >= z0 && z[k] < z0 + d) {
        s += p[k];
        ++n;
      }
    slab.push_back(s / n);
  }
  ASSERT_GE(slab.size(), 3u);
  for (std::size_t k = 1; k < slab.size(); ++k) EXPECT_LT(slab[k], slab[k - 1]) << "slab " << k;
  EXPECT_LT(slab.back(), 0.5 * pm);
  // The fitted quantities agree: L > 0 and dp/L > 0.
  EXPECT_GT(t.at("pressure_max_height").values[f], 0);
  EXPECT_GT(t.at("pressure_gradient").values[f], 0);
}
