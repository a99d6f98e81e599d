#include "walls.hpp"

#include <limits>

namespace silo::simulation::detail {

std::vector<std::unique_ptr<WallType>> make_walls(const Geometry& g) {
  std::vector<std::unique_ptr<WallType>> walls;
  const bool hopper = g.has_hopper();
  if (g.side) walls.push_back(make_side_cylinder(g.silo_radius));
  if (g.bottom)
    walls.push_back(make_bottom_plate(g.bottom_z, hopper ? g.orifice_radius : std::numeric_limits<double>::infinity(),
                                      g.orifice_radius, g.orifice_open));
  if (g.has_lid) walls.push_back(make_lid(g.lid_z));
  if (hopper)
    walls.push_back(make_hopper_cone(g.bottom_z, g.orifice_radius, g.silo_radius, g.hopper_half_angle, g.orifice_open));
  return walls;
}

}  // namespace silo::simulation::detail
