#pragma once
// The per-contact kernel, shared by particle pairs and walls (docs/dem-model.md, "Contact law").
#include <cmath>

#include "silo/simulation/contact_model.hpp"

namespace silo::simulation::detail {

struct ContactResult {
  double force[3];       // total force on i (N)
  double n_cross_ft[3];  // n x F_t, the torque on each partner is -(R - delta/2) n x F_t
  double normal_speed;   // v_n = v_rel . n (negative when approaching)
};

// n points from j (or the wall) to i; vrel = v_i - v_j; wr = c_i w_i + c_j w_j with the contact
// radii c = R - delta/2 (wall: only c_i w_i). xi is the tangential spring of this contact, updated.
inline ContactResult hertz_mindlin(const ContactConstants& cc, double r_eff, double m_eff, double delta,
                                   const double n[3], const double vrel[3], const double wr[3],
                                   double dt, double xi[3]) {
  ContactResult out{};
  const double vn = vrel[0] * n[0] + vrel[1] * n[1] + vrel[2] * n[2];
  // v_t,rel = v_t - wr x n
  const double vtr[3] = {vrel[0] - vn * n[0] - (wr[1] * n[2] - wr[2] * n[1]),
                         vrel[1] - vn * n[1] - (wr[2] * n[0] - wr[0] * n[2]),
                         vrel[2] - vn * n[2] - (wr[0] * n[1] - wr[1] * n[0])};
  const double sqrt_rd = std::sqrt(r_eff * delta);
  const double damping = -2.0 * 0.91287092917527685576 * cc.beta;  // -2 sqrt(5/6) beta
  const double s_n = 2 * cc.effective_youngs * sqrt_rd;
  const double k_t = 8 * cc.effective_shear * sqrt_rd;
  const double k_n = (4.0 / 3.0) * cc.effective_youngs * sqrt_rd;
  const double gamma_n = damping * std::sqrt(s_n * m_eff);
  const double gamma_t = damping * std::sqrt(k_t * m_eff);

  const double f_n = k_n * delta - gamma_n * vn;  // no clipping of the attractive tail (LIGGGHTS)

  // Tangential spring: integrate, then project onto the current tangent plane (no rescale).
  for (int a = 0; a < 3; ++a) xi[a] += vtr[a] * dt;
  const double xn = xi[0] * n[0] + xi[1] * n[1] + xi[2] * n[2];
  for (int a = 0; a < 3; ++a) xi[a] -= xn * n[a];
  double ft[3] = {-k_t * xi[0], -k_t * xi[1], -k_t * xi[2]};
  const double ft_elastic = std::sqrt(ft[0] * ft[0] + ft[1] * ft[1] + ft[2] * ft[2]);
  const double ft_max = cc.friction * std::fabs(f_n);
  if (ft_elastic > ft_max) {
    // Coulomb slip: cap the elastic part, let the spring follow, no damping while slipping.
    if (ft_elastic > 0) {
      const double ratio = ft_max / ft_elastic;
      for (int a = 0; a < 3; ++a) {
        ft[a] *= ratio;
        xi[a] = -ft[a] / k_t;
      }
    } else {
      ft[0] = ft[1] = ft[2] = 0;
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

}  // namespace silo::simulation::detail
