#include "silo/simulation/deposition.hpp"

#include <cmath>
#include <numbers>
#include <random>
#include <unordered_map>
#include <vector>

#include "silo/core/error.hpp"

namespace silo::simulation {

namespace {
// Uniform in [0, 1) from the raw 64-bit engine output: identical on every platform.
double uniform(std::mt19937_64& g) { return static_cast<double>(g() >> 11) * 0x1.0p-53; }
}  // namespace

double deposit_random_sequential(Dem& dem, const DepositionOptions& o) {
  if (o.count == 0) return o.z_min;
  if (!(o.mean_diameter > 0)) throw ConfigError("deposition: grain diameter must be positive");
  if (!(o.polydispersity >= 0 && o.polydispersity < 1))
    throw ConfigError("deposition: polydispersity must lie in [0, 1)");
  if (!(o.gas_fraction > 0 && o.gas_fraction < 0.4)) throw ConfigError("deposition: gas fraction must lie in (0, 0.4)");
  const double dmax = o.mean_diameter * (1 + o.polydispersity);
  if (o.silo_radius < dmax) throw ConfigError("deposition: the silo is narrower than a grain");
  std::mt19937_64 rng(o.seed);
  std::vector<double> diam(o.count);
  double volume = 0;
  for (auto& d : diam) {
    d = o.mean_diameter * (1 + o.polydispersity * (2 * uniform(rng) - 1));
    volume += std::numbers::pi / 6 * d * d * d;
  }
  const double area = std::numbers::pi * o.silo_radius * o.silo_radius;
  const double height = volume / (o.gas_fraction * area) + dmax;
  // Hash grid of cell size dmax for the overlap test.
  const double h = dmax;
  auto key = [&](long ix, long iy, long iz) {
    return (static_cast<std::uint64_t>(ix + 1000000) * 2000003ull + static_cast<std::uint64_t>(iy + 1000000)) *
               2000003ull +
           static_cast<std::uint64_t>(iz);
  };
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> grid;
  struct P {
    double x, y, z, r;
  };
  std::vector<P> placed;
  placed.reserve(o.count);
  for (std::size_t k = 0; k < o.count; ++k) {
    const double r = diam[k] / 2;
    const double rmax_c = o.silo_radius - r - 0.01 * o.mean_diameter;
    bool ok = false;
    for (int attempt = 0; attempt < 100000 && !ok; ++attempt) {
      const double rho = rmax_c * std::sqrt(uniform(rng)), phi = 2 * std::numbers::pi * uniform(rng);
      const P p{rho * std::cos(phi), rho * std::sin(phi), o.z_min + r + (height - 2 * r) * uniform(rng), r};
      const long ix = std::lround(std::floor(p.x / h)), iy = std::lround(std::floor(p.y / h)),
                 iz = std::lround(std::floor((p.z - o.z_min) / h));
      ok = true;
      for (long a = -1; a <= 1 && ok; ++a)
        for (long b = -1; b <= 1 && ok; ++b)
          for (long c = -1; c <= 1 && ok; ++c) {
            auto it = grid.find(key(ix + a, iy + b, iz + c));
            if (it == grid.end()) continue;
            for (std::size_t q : it->second) {
              const P& s = placed[q];
              const double dx = p.x - s.x, dy = p.y - s.y, dz = p.z - s.z, rr = p.r + s.r;
              if (dx * dx + dy * dy + dz * dz < rr * rr) {
                ok = false;
                break;
              }
            }
          }
      if (ok) {
        grid[key(ix, iy, iz)].push_back(placed.size());
        placed.push_back(p);
      }
    }
    if (!ok) throw NumericalError("deposition: no free place for grain " + std::to_string(k));
  }
  for (const auto& p : placed) dem.add_particle({p.x, p.y, p.z}, p.r);
  return o.z_min + height;
}

}  // namespace silo::simulation
