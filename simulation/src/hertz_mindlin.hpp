#pragma once
// The per-contact kernel, shared by particle pairs and walls (docs/dem-model.md, "Contact law").
#include <cmath>
#include <cstddef>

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
  return {(4.0 / 3.0) * cc.effective_youngs, 8 * cc.effective_shear,
          damping * std::sqrt(2 * cc.effective_youngs), std::sqrt(4 * cc.effective_shear / cc.effective_youngs),
          cc.friction};
}

// n points from j (or the wall) to i; vrel = v_i - v_j; wr = c_i w_i + c_j w_j with the contact
// radii c = R - delta/2 (wall: only c_i w_i). xi is the tangential spring of this contact, updated.
// S_n = 2 Y* sqrt(R* delta), S_t = k_t = 8 G* sqrt(R* delta), k_n = 4/3 Y* sqrt(R* delta),
// gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*), gamma_t = -2 sqrt(5/6) beta sqrt(S_t m*): four square
// roots and a division less than the formulas as written (the rounding differs, not the law).
inline ContactResult hertz_mindlin(const KernelConstants& kc, double r_eff, double m_eff, double delta,
                                   const double n[3], const double vrel[3], const double wr[3],
                                   double dt, double xi[3]) {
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

// hertz_mindlin() for `count` particle pairs of a batch that overlap (r2 < (r_i + r_j)^2): the
// same operations in the same order per contact (results equal bit for bit), without branches
// (the slip test is a select) so that the loop runs two or four contacts per instruction.
inline void hertz_mindlin_batch(const KernelConstants& kc, double dt, PairBatch& b, std::size_t count) {
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC ivdep
#endif
  for (std::size_t q = 0; q < count; ++q) {
    const double dist = std::sqrt(b.r2[q]);
    const double ri = b.ri[q], rj = b.rj[q];
    const double delta = (ri + rj) - dist;
    const double inv_dist = 1 / dist;
    const double n0 = b.dx[q] * inv_dist, n1 = b.dy[q] * inv_dist, n2 = b.dz[q] * inv_dist;
    const double ci = ri - 0.5 * delta, cj = rj - 0.5 * delta;
    const double wr0 = ci * b.wix[q] + cj * b.wjx[q], wr1 = ci * b.wiy[q] + cj * b.wjy[q],
                 wr2 = ci * b.wiz[q] + cj * b.wjz[q];
    const double r_eff = ri * rj / (ri + rj);
    const double m_eff = b.mi[q] * b.mj[q] / (b.mi[q] + b.mj[q]);
    const double v0 = b.vx[q], v1 = b.vy[q], v2 = b.vz[q];
    const double vn = v0 * n0 + v1 * n1 + v2 * n2;
    const double vt0 = v0 - vn * n0 - (wr1 * n2 - wr2 * n1);
    const double vt1 = v1 - vn * n1 - (wr2 * n0 - wr0 * n2);
    const double vt2 = v2 - vn * n2 - (wr0 * n1 - wr1 * n0);
    const double sqrt_rd = std::sqrt(r_eff * delta);
    const double k_t = kc.k_t * sqrt_rd;
    const double k_n = kc.k_n * sqrt_rd;
    const double gamma_n = kc.gamma_n * std::sqrt(sqrt_rd * m_eff);
    const double gamma_t = kc.gamma_t_n * gamma_n;
    const double f_n = k_n * delta - gamma_n * vn;
    double x0 = b.xix[q] + vt0 * dt, x1 = b.xiy[q] + vt1 * dt, x2 = b.xiz[q] + vt2 * dt;
    const double xn = x0 * n0 + x1 * n1 + x2 * n2;
    x0 -= xn * n0; x1 -= xn * n1; x2 -= xn * n2;
    double ft0 = -k_t * x0, ft1 = -k_t * x1, ft2 = -k_t * x2;
    const double ft_sq = ft0 * ft0 + ft1 * ft1 + ft2 * ft2;
    const double ft_max = kc.friction * std::fabs(f_n);
    const bool slip = ft_sq > ft_max * ft_max;
    // Both branches computed, one selected (ratio is used only when slipping, then ft_sq > 0).
    const double ratio = ft_max / std::sqrt(ft_sq);
    const double s0 = ft0 * ratio, s1 = ft1 * ratio, s2 = ft2 * ratio;
    const double d0 = ft0 - gamma_t * vt0, d1 = ft1 - gamma_t * vt1, d2 = ft2 - gamma_t * vt2;
    const double y0 = x0 * ratio, y1 = x1 * ratio, y2 = x2 * ratio;
    ft0 = slip ? s0 : d0;
    ft1 = slip ? s1 : d1;
    ft2 = slip ? s2 : d2;
    b.xix[q] = slip ? y0 : x0;
    b.xiy[q] = slip ? y1 : x1;
    b.xiz[q] = slip ? y2 : x2;
    b.fx[q] = f_n * n0 + ft0;
    b.fy[q] = f_n * n1 + ft1;
    b.fz[q] = f_n * n2 + ft2;
    b.cx[q] = n1 * ft2 - n2 * ft1;
    b.cy[q] = n2 * ft0 - n0 * ft2;
    b.cz[q] = n0 * ft1 - n1 * ft0;
    b.delta[q] = delta;
    b.vn[q] = vn;
    b.ovl[q] = delta / r_eff;
  }
}

}  // namespace silo::simulation::detail
