#pragma once
// The grains of the DEM as a structure of arrays, with the packed copies the pair loop gathers from
// and the half-kick factors (docs/dem-model.md, "The engine in parts").
#include <cstddef>
#include <cstdint>
#include <vector>

namespace silo::simulation::detail {

// The particle pass's gather units: a neighbour's position and radius in one half cache line, its
// motion in one line (instead of one line per array).
struct alignas(32) PosRad {
  double x, y, z, r;
};
struct alignas(64) Motion {
  double vx, vy, vz, m, wx, wy, wz, pad;
};

struct Particles {
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, rad, m;
  std::vector<std::uint64_t> ids;
  // Packed copies of x.. and vx..: written with them by the integration loops; any other change
  // (re-sort, removal, addition, setters) marks them stale and the next force evaluation refreshes them.
  std::vector<PosRad> pk;
  std::vector<Motion> mk;
  // The half kicks' factors h / m and h / I per grain (h = dt / 2), refreshed with the packed copies.
  std::vector<double> kick_lin, kick_rot;
  double kick_h = 0;
  bool packed_fresh = false;

  std::size_t size() const { return rad.size(); }

  void refresh_packed(double dt) {
    const std::size_t n = size();
    pk.resize(n);
    mk.resize(n);
    kick_lin.resize(n);
    kick_rot.resize(n);
    kick_h = 0.5 * dt;
    for (std::size_t i = 0; i < n; ++i) {
      pk[i] = {x[i], y[i], z[i], rad[i]};
      mk[i] = {vx[i], vy[i], vz[i], m[i], wx[i], wy[i], wz[i], 0.0};
      kick_lin[i] = kick_h / m[i];
      kick_rot[i] = kick_h / (0.4 * m[i] * rad[i] * rad[i]);  // solid sphere, I = 2/5 m R^2
    }
    packed_fresh = true;
  }
  bool packed_stale(double dt) const { return !packed_fresh || pk.size() != size() || kick_h != 0.5 * dt; }
  void store_packed(std::size_t i) {
    pk[i].x = x[i];
    pk[i].y = y[i];
    pk[i].z = z[i];
    mk[i].vx = vx[i];
    mk[i].vy = vy[i];
    mk[i].vz = vz[i];
    mk[i].wx = wx[i];
    mk[i].wy = wy[i];
    mk[i].wz = wz[i];
  }
};

// v becomes v[order[0]], v[order[1]], ... (strides of `stride` values).
template <class T>
void permute(std::vector<T>& v, const std::vector<std::uint32_t>& order, std::size_t stride) {
  thread_local std::vector<T> out;
  out.resize(order.size() * stride);
  for (std::size_t k = 0; k < order.size(); ++k)
    for (std::size_t s = 0; s < stride; ++s) out[k * stride + s] = v[order[k] * stride + s];
  v.swap(out);
}

}  // namespace silo::simulation::detail
