#pragma once
// Hertz's elastic impact written out from the theory (Landau & Lifshitz, Theory of Elasticity,
// section 9), independently of silo::simulation's contact model, for the tests that compare the
// DEM with it. Two bodies of Young's modulus Y and Poisson ratio nu each:
//   F = (4/3) E* sqrt(R*) delta^(3/2),   1/E* = (1 - nu_1^2)/Y_1 + (1 - nu_2^2)/Y_2,
//   delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5),
//   t_c = 2 (delta_max / v) int_0^1 dx / sqrt(1 - x^(5/2)),  the integral = (2/5) B(2/5, 1/2).
#include <cmath>

namespace silo::test {

inline double hertz_effective_modulus(double youngs_1, double nu_1, double youngs_2, double nu_2) {
  return 1.0 / ((1 - nu_1 * nu_1) / youngs_1 + (1 - nu_2 * nu_2) / youngs_2);
}

// The undamped contact time of an impact at speed v of reduced mass m*, radius R*, modulus E*.
inline double hertz_contact_time(double reduced_mass, double reduced_radius, double effective_modulus,
                                 double impact_speed) {
  const double delta_max = std::pow(
      15 * reduced_mass * impact_speed * impact_speed / (16 * effective_modulus * std::sqrt(reduced_radius)), 0.4);
  const double integral = 0.4 * std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);  // 1.47158
  return 2 * delta_max / impact_speed * integral;
}

}  // namespace silo::test
