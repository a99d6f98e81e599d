#include "silo/simulation/contact_model.hpp"

#include <cmath>
#include <numbers>

#include "silo/core/error.hpp"

namespace silo::simulation {

std::optional<std::string> Material::validate() const {
  if (!(youngs_modulus > 0) || !std::isfinite(youngs_modulus)) return "youngs_modulus must be a positive number (Pa)";
  if (!(poisson_ratio > -1.0 && poisson_ratio < 0.5)) return "poisson_ratio must lie in (-1, 0.5)";
  return std::nullopt;
}

ContactConstants contact_constants(const Material& a, const Material& b, double restitution, double friction) {
  if (auto err = a.validate()) throw ConfigError(*err);
  if (auto err = b.validate()) throw ConfigError(*err);
  if (!(restitution > 0 && restitution <= 1)) throw ConfigError("restitution e_n must lie in (0, 1]");
  if (!(friction >= 0) || !std::isfinite(friction)) throw ConfigError("friction mu must be >= 0");
  ContactConstants c;
  const double na = a.poisson_ratio, nb = b.poisson_ratio;
  c.effective_youngs = 1.0 / ((1 - na * na) / a.youngs_modulus + (1 - nb * nb) / b.youngs_modulus);
  c.effective_shear = 1.0 / (2 * (2 - na) * (1 + na) / a.youngs_modulus + 2 * (2 - nb) * (1 + nb) / b.youngs_modulus);
  const double ln_e = std::log(restitution);
  c.beta = ln_e / std::sqrt(ln_e * ln_e + std::numbers::pi * std::numbers::pi);
  c.friction = friction;
  c.restitution = restitution;
  return c;
}

HertzCoefficients hertz_coefficients(const ContactConstants& c, double effective_radius, double effective_mass,
                                     double overlap) {
  HertzCoefficients h;
  const double sqrt_rd = std::sqrt(effective_radius * overlap);
  const double damping = -2.0 * std::sqrt(5.0 / 6.0) * c.beta;
  h.normal_stiffness_s = 2 * c.effective_youngs * sqrt_rd;
  h.tangential_stiffness_s = 8 * c.effective_shear * sqrt_rd;
  h.k_n = 4.0 / 3.0 * c.effective_youngs * sqrt_rd;
  h.k_t = h.tangential_stiffness_s;
  h.gamma_n = damping * std::sqrt(h.normal_stiffness_s * effective_mass);
  h.gamma_t = damping * std::sqrt(h.tangential_stiffness_s * effective_mass);
  return h;
}

double hertz_contact_time(double effective_mass, double effective_radius, double effective_youngs,
                          double impact_speed) {
  return 2.868 * std::pow(effective_mass * effective_mass /
                              (effective_radius * effective_youngs * effective_youngs * impact_speed),
                          0.2);
}

}  // namespace silo::simulation
