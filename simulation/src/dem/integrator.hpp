#pragma once
// Velocity Verlet with rotation, per grain: the half kick of the linear and angular velocity from
// the force and torque, and the drift. The engine calls them fused with the per-grain sums of the
// force pass (dem.cpp), so a grain is read and written once per step.
#include <cstddef>

#include "particles.hpp"

namespace silo::simulation::detail {

// v += (dt/2) F / m, w += (dt/2) T / I, with the factors of Particles::refresh_packed().
inline void half_kick(Particles& p, std::size_t i, const double f[3], const double t[3]) {
  const double a = p.kick_lin[i], b = p.kick_rot[i];
  p.vx[i] += a * f[0];
  p.vy[i] += a * f[1];
  p.vz[i] += a * f[2];
  p.wx[i] += b * t[0];
  p.wy[i] += b * t[1];
  p.wz[i] += b * t[2];
}

// x += dt v
inline void drift(Particles& p, std::size_t i, double dt) {
  p.x[i] += dt * p.vx[i];
  p.y[i] += dt * p.vy[i];
  p.z[i] += dt * p.vz[i];
}

}  // namespace silo::simulation::detail
