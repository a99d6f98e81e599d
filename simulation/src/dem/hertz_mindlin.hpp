#pragma once
// The per-contact kernel, shared by particle pairs and walls (docs/dem-model.md, "Contact law").
#include <cmath>
#include <cstddef>
#include <vector>

#include "silo/simulation/contact_model.hpp"

namespace silo::simulation::detail {

struct ContactResult {
  double force[3];       // total force on i (N)
  double n_cross_ft[3];  // n x F_t, the torque on each partner is -(R - delta/2) n x F_t
  double normal_speed;   // v_n = v_rel . n (negative when approaching)
};

// The constants of one material pair as the kernel uses them (formed once per force evaluation).
struct KernelConstants {
  double k_n;        // k_n / sqrt(R* delta) = 4/3 Y*
  double k_t;        // k_t / sqrt(R* delta) = 8 G*
  double gamma_n;    // gamma_n / sqrt(sqrt(R* delta) m*) = -2 sqrt(5/6) beta sqrt(2 Y*)
  double gamma_t_n;  // gamma_t / gamma_n = sqrt(S_t / S_n) = sqrt(4 G* / Y*)
  double friction;
};

inline KernelConstants kernel_constants(const ContactConstants& cc) {
  const double damping = -2.0 * 0.91287092917527685576 * cc.beta;  // -2 sqrt(5/6) beta
  return {(4.0 / 3.0) * cc.effective_youngs, 8 * cc.effective_shear, damping * std::sqrt(2 * cc.effective_youngs),
          std::sqrt(4 * cc.effective_shear / cc.effective_youngs), cc.friction};
}

// n points from j (or the wall) to i; vrel = v_i - v_j; wr = c_i w_i + c_j w_j with the contact
// radii c = R - delta/2 (wall: only c_i w_i). xi is the tangential spring of this contact, updated.
// S_n = 2 Y* sqrt(R* delta), S_t = k_t = 8 G* sqrt(R* delta), k_n = 4/3 Y* sqrt(R* delta),
// gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*), gamma_t = -2 sqrt(5/6) beta sqrt(S_t m*): four square
// roots and a division less than the formulas as written (the rounding differs, not the law).
inline ContactResult hertz_mindlin(const KernelConstants& kc, double r_eff, double m_eff, double delta,
                                   const double n[3], const double vrel[3], const double wr[3], double dt,
                                   double xi[3]) {
  ContactResult out{};
  const double vn = vrel[0] * n[0] + vrel[1] * n[1] + vrel[2] * n[2];
  // v_t,rel = v_t - wr x n
  const double vtr[3] = {vrel[0] - vn * n[0] - (wr[1] * n[2] - wr[2] * n[1]),
                         vrel[1] - vn * n[1] - (wr[2] * n[0] - wr[0] * n[2]),
                         vrel[2] - vn * n[2] - (wr[0] * n[1] - wr[1] * n[0])};
  const double sqrt_rd = std::sqrt(r_eff * delta);
  const double k_t = kc.k_t * sqrt_rd;
  const double k_n = kc.k_n * sqrt_rd;
  const double gamma_n = kc.gamma_n * std::sqrt(sqrt_rd * m_eff);
  const double gamma_t = kc.gamma_t_n * gamma_n;

  const double f_n = k_n * delta - gamma_n * vn;  // no clipping of the attractive tail (LIGGGHTS)

  // Tangential spring: integrate, then project onto the current tangent plane (no rescale).
  for (int a = 0; a < 3; ++a) xi[a] += vtr[a] * dt;
  const double xn = xi[0] * n[0] + xi[1] * n[1] + xi[2] * n[2];
  for (int a = 0; a < 3; ++a) xi[a] -= xn * n[a];
  double ft[3] = {-k_t * xi[0], -k_t * xi[1], -k_t * xi[2]};
  const double ft2 = ft[0] * ft[0] + ft[1] * ft[1] + ft[2] * ft[2];
  const double ft_max = kc.friction * std::fabs(f_n);
  if (ft2 > ft_max * ft_max) {
    // Coulomb slip: cap the elastic part, let the spring follow, no damping while slipping.
    const double ratio = ft_max / std::sqrt(ft2);
    for (int a = 0; a < 3; ++a) {
      ft[a] *= ratio;
      xi[a] *= ratio;  // = -F_t / k_t
    }
  } else {
    for (int a = 0; a < 3; ++a) ft[a] -= gamma_t * vtr[a];
  }
  for (int a = 0; a < 3; ++a) out.force[a] = f_n * n[a] + ft[a];
  out.n_cross_ft[0] = n[1] * ft[2] - n[2] * ft[1];
  out.n_cross_ft[1] = n[2] * ft[0] - n[0] * ft[2];
  out.n_cross_ft[2] = n[0] * ft[1] - n[1] * ft[0];
  out.normal_speed = vn;
  return out;
}

// Up to `size` touching pairs as arrays, the input and output of hertz_mindlin_batch().
struct alignas(64) PairBatch {
  static constexpr std::size_t size = 64;
  // in: r_i - r_j and its square, radii, masses, v_i - v_j, both angular velocities
  double dx[size], dy[size], dz[size], r2[size], ri[size], rj[size], mi[size], mj[size];
  double vx[size], vy[size], vz[size], wix[size], wiy[size], wiz[size], wjx[size], wjy[size], wjz[size];
  double xix[size], xiy[size], xiz[size];  // the tangential springs, updated
  // out: force on i, n x F_t, overlap, v_n, delta / R*
  double fx[size], fy[size], fz[size], cx[size], cy[size], cz[size], delta[size], vn[size], ovl[size];
};

// Up to `size` grain-wall contacts as arrays, the input and output of hertz_mindlin_wall_batch().
struct alignas(64) WallBatch {
  static constexpr std::size_t size = 64;
  // in: overlap, unit normal (wall -> grain), the grain's v, wr = (R - delta/2) w, R and m
  double delta[size], nx[size], ny[size], nz[size], vx[size], vy[size], vz[size];
  double wrx[size], wry[size], wrz[size], r[size], m[size];
  double xix[size], xiy[size], xiz[size];  // the tangential springs, updated
  // out: force on the grain, n x F_t, v_n
  double fx[size], fy[size], fz[size], cx[size], cy[size], cz[size], vn[size];
};

// hertz_mindlin() for `count` particle pairs of a batch that overlap (r2 < (r_i + r_j)^2): the
// same operations in the same order per contact (results equal bit for bit), without branches
// (the slip test is a select) so that the loop runs two, four or eight contacts per instruction.
// One loop (pair_kernel_loop.inc) compiled for the baseline x86-64 (SSE2), AVX2 and AVX-512; the
// first call picks the widest the CPU has. IEEE operations without contraction give the same bits
// at every width (PairKernel.* checks each variant the machine can run).
void hertz_mindlin_batch(const KernelConstants& kc, double dt, PairBatch& b, std::size_t count);
// hertz_mindlin(kc, R, m, delta, n, v, wr, dt, xi) for `count` grain-wall contacts of a batch, bit for
// bit, in the same variants (wall_kernel_loop.inc).
void hertz_mindlin_wall_batch(const KernelConstants& kc, double dt, WallBatch& b, std::size_t count);
using PairBatchKernel = void (*)(const KernelConstants&, double, PairBatch&, std::size_t);
using WallBatchKernel = void (*)(const KernelConstants&, double, WallBatch&, std::size_t);
void hertz_mindlin_wall_batch_baseline(const KernelConstants& kc, double dt, WallBatch& b, std::size_t count);
void hertz_mindlin_wall_batch_avx2(const KernelConstants& kc, double dt, WallBatch& b, std::size_t count);
void hertz_mindlin_wall_batch_avx512(const KernelConstants& kc, double dt, WallBatch& b, std::size_t count);
void hertz_mindlin_batch_baseline(const KernelConstants& kc, double dt, PairBatch& b, std::size_t count);
void hertz_mindlin_batch_avx2(const KernelConstants& kc, double dt, PairBatch& b, std::size_t count);
void hertz_mindlin_batch_avx512(const KernelConstants& kc, double dt, PairBatch& b, std::size_t count);
// The variants this CPU can run, baseline first, and the name of the one hertz_mindlin_batch uses.
struct PairKernelVariant {
  const char* name;
  PairBatchKernel kernel;
  WallBatchKernel wall_kernel;
};
std::vector<PairKernelVariant> pair_kernel_variants();
const char* pair_kernel_name();

}  // namespace silo::simulation::detail
