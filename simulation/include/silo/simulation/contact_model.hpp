#pragma once
// The contact law of the built-in DEM: LIGGGHTS 3.8 `model hertz tangential history` (Hertz-Mindlin
// "no-slip", Di Renzo & Di Maio 2004). Equations and symbols: docs/dem-model.md.
#include <optional>
#include <string>

namespace silo::simulation {

// Elastic material of a grain or a wall.
struct Material {
  double youngs_modulus = 5e8;  // Y (Pa)
  double poisson_ratio = 0.45;  // nu

  std::optional<std::string> validate() const;
};

// Constants of one kind of contact (particle-particle or particle-wall), independent of the overlap.
struct ContactConstants {
  double effective_youngs = 0;  // Y* (Pa)
  double effective_shear = 0;   // G* (Pa)
  double beta = 0;              // ln e / sqrt(ln^2 e + pi^2), <= 0
  double friction = 0;          // mu (Coulomb)
  double restitution = 1;       // e_n, kept for reports
};

// Y*, G* and beta from the two materials, the normal restitution e_n in (0, 1] and mu >= 0.
ContactConstants contact_constants(const Material& a, const Material& b, double restitution, double friction);

// Overlap-dependent coefficients of the Hertz-Mindlin law.
struct HertzCoefficients {
  double normal_stiffness_s = 0;      // S_n = 2 Y* sqrt(R* delta)
  double tangential_stiffness_s = 0;  // S_t = 8 G* sqrt(R* delta)
  double k_n = 0;                     // 4/3 Y* sqrt(R* delta)
  double k_t = 0;                     // S_t
  double gamma_n = 0;                 // -2 sqrt(5/6) beta sqrt(S_n m*) >= 0
  double gamma_t = 0;                 // -2 sqrt(5/6) beta sqrt(S_t m*) >= 0
};
HertzCoefficients hertz_coefficients(const ContactConstants& c, double effective_radius, double effective_mass,
                                     double overlap);

// Duration of an undamped Hertzian collision (e = 1) at normal impact speed v (Landau & Lifshitz):
// t_c = 2.868 (m*^2 / (R* Y*^2 v))^(1/5).
double hertz_contact_time(double effective_mass, double effective_radius, double effective_youngs, double impact_speed);

// R* and m* of a pair (a wall has R* = R, m* = m).
inline double effective(double a, double b) { return a * b / (a + b); }

}  // namespace silo::simulation
