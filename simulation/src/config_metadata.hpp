#pragma once
// The run metadata a silo configuration determines (grains, materials, silo, filling protocol), the
// same for the built-in DEM and the LIGGGHTS import; each engine adds what its run measured.
#include <string>
#include <vector>

#include "silo/core/names.hpp"
#include "silo/core/results.hpp"
#include "silo/core/units.hpp"
#include "silo/simulation/silo_run.hpp"

namespace silo::simulation::detail {

inline results::Run run_from_config(const SiloConfig& c, const std::string& title) {
  results::Run run;
  auto& md = run.metadata;
  md.source = results::Source::simulation;
  md.title = title;
  md.material = "dem spheres";
  md.grain_diameter = c.grain_diameter;
  md.polydispersity = c.polydispersity;
  md.particle_density = c.particle_density;
  md.youngs_modulus = c.youngs_modulus;
  md.poisson_ratio = c.poisson_ratio;
  md.restitution = c.restitution;
  md.friction = c.friction;
  md.silo_diameter = c.silo_diameter;
  md.orifice_diameter = c.orifice_diameter;
  md.silo_height = c.silo_height;
  // The hopper: the results format has no field for the bottom's shape, so it goes with the engine
  // facts (absent: the flat plate, as in files written before hoppers existed).
  if (is_given(c.hopper_half_angle)) {
    md.dem.set("bottom", "hopper cone");
    md.dem.set("hopper_half_angle", c.hopper_half_angle, "deg");
    md.dem.set("hopper_height", hopper_height(c), units::metre);
  }
  md.fill_protocol = c.filling_friction > 0 ? "fast" : "slow";
  md.filling_friction = c.filling_friction;
  return run;
}

// F_b and F_b / W(D_silo) as the two columns of a filling or discharge table (both engines).
inline void set_basal_force(results::Table& t, const std::vector<double>& force, double weight_scale) {
  t.set(names::basal_force, units::newton, force);
  std::vector<double> normalized;
  normalized.reserve(force.size());
  for (double f : force) normalized.push_back(f / weight_scale);
  t.set(names::basal_force_normalized, units::dimensionless, std::move(normalized));
}

}  // namespace silo::simulation::detail
