// The batch pair kernel (hertz_mindlin_batch, the engine's pair loop) against the scalar one
// (hertz_mindlin, the walls and the reference of docs/dem-model.md): the same law in the same
// operations, so every output must agree bit for bit, in stick and in slip.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <random>

#include "dem/hertz_mindlin.hpp"
#include "silo/simulation/contact_model.hpp"

namespace sim = silo::simulation;
namespace det = silo::simulation::detail;

namespace {
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
}  // namespace

// Every variant this CPU can run (baseline, AVX2, AVX-512: pair_kernel_*.cpp), each on its own batch.
TEST(PairKernel, BatchEqualsScalarBitForBit) {
  const auto variants = det::pair_kernel_variants();
  ASSERT_FALSE(variants.empty());
  if (!std::getenv("SILO_PAIR_KERNEL")) {  // else the one it names
    EXPECT_STREQ(det::pair_kernel_name(), variants.back().name) << "the widest variant is not the one in use";
  }
  for (const auto& variant : variants)
    for (const double youngs : {1.25e5, 5e8}) {
      for (const double mu : {0.03, 0.3, 0.0}) {
        sim::Material mat;
        mat.youngs_modulus = youngs;
        mat.poisson_ratio = 0.45;
        const auto kc = det::kernel_constants(sim::contact_constants(mat, mat, 0.5, mu));
        std::mt19937_64 rng(42);
        std::uniform_real_distribution<double> u(-1, 1), pos(0.0, 1.0);
        det::PairBatch b{};
        const std::size_t count = det::PairBatch::size - 5;  // a partial batch
        double ref_f[det::PairBatch::size][3], ref_c[det::PairBatch::size][3], ref_xi[det::PairBatch::size][3];
        double ref_vn[det::PairBatch::size], ref_delta[det::PairBatch::size], ref_ovl[det::PairBatch::size];
        const double dt = 1e-5;
        int slips = 0;
        for (std::size_t q = 0; q < count; ++q) {
          const double ri = 0.001 * (1 + 0.1 * u(rng)), rj = 0.001 * (1 + 0.1 * u(rng));
          const double mi = 1000 * 4.18879 * ri * ri * ri, mj = 1000 * 4.18879 * rj * rj * rj;
          double d[3] = {u(rng), u(rng), u(rng)};
          const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
          const double dist = (ri + rj) * (1 - 0.2 * pos(rng));  // up to 20 % overlap
          for (double& c : d) c *= dist / len;
          const double v[3] = {u(rng), u(rng), u(rng)}, wi[3] = {100 * u(rng), 100 * u(rng), 100 * u(rng)},
                       wj[3] = {100 * u(rng), 100 * u(rng), 100 * u(rng)};
          // springs from small (stick) to large (slip)
          const double scale = q % 2 ? 1e-7 : 1e-4;
          double xi[3] = {scale * u(rng), scale * u(rng), scale * u(rng)};
          b.dx[q] = d[0];
          b.dy[q] = d[1];
          b.dz[q] = d[2];
          b.r2[q] = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
          b.ri[q] = ri;
          b.rj[q] = rj;
          b.mi[q] = mi;
          b.mj[q] = mj;
          b.vx[q] = v[0];
          b.vy[q] = v[1];
          b.vz[q] = v[2];
          b.wix[q] = wi[0];
          b.wiy[q] = wi[1];
          b.wiz[q] = wi[2];
          b.wjx[q] = wj[0];
          b.wjy[q] = wj[1];
          b.wjz[q] = wj[2];
          b.xix[q] = xi[0];
          b.xiy[q] = xi[1];
          b.xiz[q] = xi[2];
          // the scalar path, as the engine's pair loop did before the batches
          const double r = std::sqrt(b.r2[q]);
          const double delta = (ri + rj) - r, inv = 1 / r;
          const double n[3] = {d[0] * inv, d[1] * inv, d[2] * inv};
          const double ci = ri - 0.5 * delta, cj = rj - 0.5 * delta;
          const double wr[3] = {ci * wi[0] + cj * wj[0], ci * wi[1] + cj * wj[1], ci * wi[2] + cj * wj[2]};
          const double r_eff = sim::effective(ri, rj), m_eff = sim::effective(mi, mj);
          const auto res = det::hertz_mindlin(kc, r_eff, m_eff, delta, n, v, wr, dt, xi);
          for (int a = 0; a < 3; ++a) {
            ref_f[q][a] = res.force[a];
            ref_c[q][a] = res.n_cross_ft[a];
            ref_xi[q][a] = xi[a];
          }
          ref_vn[q] = res.normal_speed;
          ref_delta[q] = delta;
          ref_ovl[q] = delta / r_eff;
          // slipping: the tangential force is mu |F_n| (F_n = F . n is the elastic plus damped part, and
          // the cap uses the same value)
          const double fn = res.force[0] * n[0] + res.force[1] * n[1] + res.force[2] * n[2];
          double ft2 = 0;
          for (int a = 0; a < 3; ++a) ft2 += (res.force[a] - fn * n[a]) * (res.force[a] - fn * n[a]);
          if (mu > 0 && std::fabs(std::sqrt(ft2) - mu * std::fabs(fn)) < 1e-9 * std::fabs(fn)) ++slips;
        }
        variant.kernel(kc, dt, b, count);
        for (std::size_t q = 0; q < count; ++q) {
          SCOPED_TRACE(testing::Message() << variant.name << " Y " << youngs << " mu " << mu << " contact " << q);
          EXPECT_TRUE(same_bits(b.fx[q], ref_f[q][0]) && same_bits(b.fy[q], ref_f[q][1]) &&
                      same_bits(b.fz[q], ref_f[q][2]));
          EXPECT_TRUE(same_bits(b.cx[q], ref_c[q][0]) && same_bits(b.cy[q], ref_c[q][1]) &&
                      same_bits(b.cz[q], ref_c[q][2]));
          EXPECT_TRUE(same_bits(b.xix[q], ref_xi[q][0]) && same_bits(b.xiy[q], ref_xi[q][1]) &&
                      same_bits(b.xiz[q], ref_xi[q][2]));
          EXPECT_TRUE(same_bits(b.vn[q], ref_vn[q]) && same_bits(b.delta[q], ref_delta[q]) &&
                      same_bits(b.ovl[q], ref_ovl[q]));
        }
        if (mu > 0) {
          EXPECT_GT(slips, 0) << "no contact slipped: the slip branch is untested";
          EXPECT_LT(slips, static_cast<int>(count)) << "every contact slipped: the stick branch is untested";
        }
      }
    }
}

// The batch wall kernel (hertz_mindlin_wall_batch, the engine's wall pass) against the scalar one
// with R* = R and m* = m: every variant, stick and slip, bit for bit.
TEST(WallKernel, BatchEqualsScalarBitForBit) {
  for (const auto& variant : det::pair_kernel_variants())
    for (const double youngs : {1.25e5, 5e8})
      for (const double mu : {0.03, 0.3, 0.0}) {
        sim::Material mat;
        mat.youngs_modulus = youngs;
        mat.poisson_ratio = 0.45;
        const auto kc = det::kernel_constants(sim::contact_constants(mat, mat, 0.5, mu));
        std::mt19937_64 rng(7);
        std::uniform_real_distribution<double> u(-1, 1), pos(0.0, 1.0);
        det::WallBatch b{};
        const std::size_t count = det::WallBatch::size - 3;  // a partial batch
        const double dt = 1e-5;
        double ref_f[det::WallBatch::size][3], ref_c[det::WallBatch::size][3], ref_xi[det::WallBatch::size][3];
        double ref_vn[det::WallBatch::size];
        int slips = 0;
        for (std::size_t q = 0; q < count; ++q) {
          const double r = 0.001 * (1 + 0.1 * u(rng)), m = 1000 * 4.18879 * r * r * r;
          double n[3] = {u(rng), u(rng), u(rng)};
          const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
          for (double& c : n) c /= len;
          const double delta = 0.2 * r * pos(rng);
          const double v[3] = {u(rng), u(rng), u(rng)};
          const double c = r - 0.5 * delta;
          const double wr[3] = {c * 100 * u(rng), c * 100 * u(rng), c * 100 * u(rng)};
          const double scale = q % 2 ? 1e-7 : 1e-4;
          double xi[3] = {scale * u(rng), scale * u(rng), scale * u(rng)};
          b.delta[q] = delta;
          b.r[q] = r;
          b.m[q] = m;
          b.nx[q] = n[0];
          b.ny[q] = n[1];
          b.nz[q] = n[2];
          b.vx[q] = v[0];
          b.vy[q] = v[1];
          b.vz[q] = v[2];
          b.wrx[q] = wr[0];
          b.wry[q] = wr[1];
          b.wrz[q] = wr[2];
          b.xix[q] = xi[0];
          b.xiy[q] = xi[1];
          b.xiz[q] = xi[2];
          const double before = xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2];
          const auto res = det::hertz_mindlin(kc, r, m, delta, n, v, wr, dt, xi);
          slips += (xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2]) < before;
          for (int a = 0; a < 3; ++a) {
            ref_f[q][a] = res.force[a];
            ref_c[q][a] = res.n_cross_ft[a];
            ref_xi[q][a] = xi[a];
          }
          ref_vn[q] = res.normal_speed;
        }
        variant.wall_kernel(kc, dt, b, count);
        for (std::size_t q = 0; q < count; ++q) {
          const double f[3] = {b.fx[q], b.fy[q], b.fz[q]}, c[3] = {b.cx[q], b.cy[q], b.cz[q]},
                       xi[3] = {b.xix[q], b.xiy[q], b.xiz[q]};
          for (int a = 0; a < 3; ++a) {
            EXPECT_TRUE(same_bits(f[a], ref_f[q][a])) << variant.name << " contact " << q << " force " << a;
            EXPECT_TRUE(same_bits(c[a], ref_c[q][a])) << variant.name << " contact " << q << " n x F_t " << a;
            EXPECT_TRUE(same_bits(xi[a], ref_xi[q][a])) << variant.name << " contact " << q << " spring " << a;
          }
          EXPECT_TRUE(same_bits(b.vn[q], ref_vn[q])) << variant.name << " contact " << q;
        }
        if (mu > 0) {
          EXPECT_GT(slips, 0) << "some contacts slip";
        }
      }
}
