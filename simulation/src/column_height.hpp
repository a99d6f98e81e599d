#pragma once
// The column height (silo_run.hpp, ColumnHeight): the mean, over 8 equal radial bins, of the highest
// grain centre in each bin (the paper's "highest particle locations"), or of the highest grain top
// z + R; bins without grains are left out. Shared by the built-in DEM and the LIGGGHTS import so
// that both engines report h the same way.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

namespace silo::simulation::detail {

// position_of(i) gives grain i's centre (x, y, z) with the plate at z = 0; radius_of(i) its radius.
template <class PositionOf, class RadiusOf>
double column_height(std::size_t grains, PositionOf position_of, RadiusOf radius_of, double silo_radius,
                     bool grain_tops) {
  std::array<double, 8> top;
  top.fill(-1e300);
  for (std::size_t i = 0; i < grains; ++i) {
    const auto p = position_of(i);
    if (p[2] < 0) continue;  // below the plate: leaving the silo
    const double r = std::hypot(p[0], p[1]);
    const auto bin = std::min<std::size_t>(7, static_cast<std::size_t>(8 * r / silo_radius));
    top[bin] = std::max(top[bin], grain_tops ? p[2] + radius_of(i) : p[2]);
  }
  double sum = 0;
  int used = 0;
  for (double t : top)
    if (t > -1e299) {
      sum += t;
      ++used;
    }
  return used ? sum / used : 0.0;
}

}  // namespace silo::simulation::detail
