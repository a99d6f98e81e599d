#pragma once
// Random sequential deposition: grains placed one after the other at uniformly random positions in
// the cylinder, a position being rejected when it overlaps a grain already placed (no overlaps).
#include <cstddef>
#include <cstdint>

#include "silo/simulation/dem.hpp"

namespace silo::simulation {

struct DepositionOptions {
  std::size_t count = 0;
  double mean_diameter = 0.01;  // d (m)
  double polydispersity = 0;    // diameters uniform in d (1 +- polydispersity)
  double silo_radius = 0.05;    // m, grains keep a gap of 1 % of d from the wall
  double z_min = 0;             // m, lowest grain surface
  double gas_fraction = 0.25;   // volume fraction of the loose deposit (sets its height)
  std::uint64_t seed = 1;
};

// Adds the grains to `dem` at rest; returns the height of the deposit's top (m).
double deposit_random_sequential(Dem& dem, const DepositionOptions& options);

}  // namespace silo::simulation
