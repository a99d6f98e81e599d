// Static loads, energy conservation and the Coulomb limit.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "hertz_theory.hpp"
#include "silo/simulation/contact_model.hpp"
#include "silo/simulation/dem.hpp"
#include "silo/simulation/deposition.hpp"

namespace sim = silo::simulation;

namespace {
constexpr double g = 9.81;

double hertz_dt(double youngs, double radius, double v) {
  const double m = 1000 * 4.0 / 3.0 * M_PI * radius * radius * radius;
  return silo::test::hertz_contact_time(0.5 * m, 0.5 * radius,
                                        silo::test::hertz_effective_modulus(youngs, 0.45, youngs, 0.45), v) /
         40;
}

sim::DemOptions options(double youngs, double e, double mu, double dt) {
  sim::DemOptions o;
  o.particle.youngs_modulus = youngs;
  o.wall = o.particle;
  o.restitution = o.wall_restitution = e;
  o.friction = o.wall_friction = mu;
  o.gravity = {0, 0, -g};
  o.dt = dt;
  return o;
}

double total_weight(const sim::Dem& dem) {
  double w = 0;
  for (std::size_t i = 0; i < dem.size(); ++i) w += dem.mass(i) * g;
  return w;
}

// Steps until the kinetic energy per grain falls below `ke_per_grain` (J) or the time runs out.
void settle(sim::Dem& dem, double ke_per_grain, double t_max) {
  int quiet = 0;  // consecutive checks below the threshold (not a turning point of an oscillation)
  while (dem.time() < t_max) {
    dem.step(97);
    quiet = dem.kinetic_energy() < ke_per_grain * static_cast<double>(dem.size()) ? quiet + 1 : 0;
    if (quiet == 20) return;
  }
  ADD_FAILURE() << "did not settle, KE = " << dem.kinetic_energy();
}
}  // namespace

TEST(Static, GrainOnPlateCarriesItsWeight) {
  for (double youngs : {1.25e5, 5e8}) {
    const double r = 0.005;
    sim::Geometry geo;
    geo.side = false;
    sim::Dem dem(options(youngs, 0.5, 0.5, hertz_dt(youngs, r, 0.1)), geo);
    dem.add_particle({0, 0, r * 1.02}, r);
    settle(dem, 1e-20, 5.0);
    const double w = total_weight(dem);
    std::printf("Y=%.3g Pa: F_b/W - 1 = %.3e\n", youngs, dem.basal_force() / w - 1);
    EXPECT_NEAR(dem.basal_force() / w, 1.0, 1e-6);
  }
}

TEST(Static, ColumnWeightSplitsBetweenBaseAndSideWall) {
  const double d = 0.01;
  sim::Geometry geo;
  geo.silo_radius = 1.6 * d;
  sim::DemOptions o = options(1.25e5, 0.5, 0.5, hertz_dt(1.25e5, d / 2, 0.3));
  sim::Dem dem(o, geo);
  sim::DepositionOptions dep;
  dep.count = 60;
  dep.mean_diameter = d;
  dep.silo_radius = geo.silo_radius;
  dep.seed = 7;
  deposit_random_sequential(dem, dep);
  settle(dem, 1e-17, 30.0);
  const double w = total_weight(dem);
  const double side = -dem.wall_force(sim::side_wall)[2];  // vertical force of the wall on the grains
  std::printf("F_b/W = %.5f, side/W = %.5f, sum/W - 1 = %.3e\n", dem.basal_force() / w, side / w,
              (dem.basal_force() + side) / w - 1);
  EXPECT_GT(std::fabs(side) / w, 0.02);  // the wall carries a share (its sign depends on the last motion)
  EXPECT_NEAR((dem.basal_force() + side) / w, 1.0, 1e-4);
}

TEST(Static, ElasticFrictionlessGasConservesEnergy) {
  const double r = 0.005, youngs = 1e6;
  sim::Geometry geo;
  geo.silo_radius = 0.03;
  geo.has_lid = true;
  geo.lid_z = 0.06;
  // t_c/120 at 1 m/s: t_c/40 gives 3e-4 after 1400 contact events (error ~ dt^2 per event).
  sim::DemOptions o = options(youngs, 1.0, 0.0, hertz_dt(youngs, r, 1.0) / 3);
  o.gravity = {0, 0, 0};
  sim::Dem dem(o, geo);
  sim::DepositionOptions dep;
  dep.count = 12;
  dep.mean_diameter = 2 * r;
  dep.silo_radius = geo.silo_radius;
  dep.gas_fraction = 0.1;
  dep.seed = 3;
  deposit_random_sequential(dem, dep);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd(0, 0.5);
  for (std::size_t i = 0; i < dem.size(); ++i) dem.set_velocity(i, {nd(rng), nd(rng), nd(rng)});
  // Energy compared only at contact-free instants (the elastic energy is then zero).
  dem.step(1);
  while (dem.contact_count() != 0) dem.step(1);
  const double e0 = dem.kinetic_energy();
  std::int64_t collisions_seen = 0;
  bool in_contact = false;
  double e1 = e0, worst = 0;
  for (int s = 0; s < 450000; ++s) {
    dem.step(1);
    const bool c = dem.contact_count() != 0;
    if (c && !in_contact) ++collisions_seen;
    in_contact = c;
    if (!c) {
      e1 = dem.kinetic_energy();
      worst = std::max(worst, std::fabs(e1 / e0 - 1));
    }
  }
  std::printf("%lld contact events, worst |E/E0 - 1| = %.3e, final %.3e\n", static_cast<long long>(collisions_seen),
              worst, e1 / e0 - 1);
  EXPECT_GT(collisions_seen, 300);
  EXPECT_LT(worst, 1e-4);
}

// The energy error of velocity Verlet over one elastic Hertz collision scales as dt^2 (and a little
// faster: the Hertz force ~ delta^(3/2) is not smooth where the contact begins). Two grains meet
// head-on at 1 m/s with e = 1; the error |E_out/E_in - 1| is averaged over 16 phases of the first
// contact within a step (one phase alone can cancel by chance), at dt = t_c/20 and t_c/40.
double mean_collision_energy_error(double youngs, double r, double dt_over_tc) {
  const double dt40 = hertz_dt(youngs, r, 1.0);  // t_c / 40
  const double dt = dt40 * 40 * dt_over_tc;
  double sum = 0;
  const int phases = 16;
  for (int k = 0; k < phases; ++k) {
    sim::Geometry geo;
    geo.side = false;
    geo.bottom = false;
    sim::DemOptions o = options(youngs, 1.0, 0.0, dt);
    o.gravity = {0, 0, 0};
    sim::Dem dem(o, geo);
    const double gap = 0.5 * r + (k + 0.5) / phases * dt;  // shifts the first contact within a step
    dem.add_particle({-r - gap / 2, 0, 0}, r, {0.5, 0, 0});
    dem.add_particle({r + gap / 2, 0, 0}, r, {-0.5, 0, 0});
    const double e0 = dem.kinetic_energy();
    bool touched = false;
    for (int s = 0; s < 100000; ++s) {
      dem.step(1);
      const bool c = dem.contact_count() != 0;
      if (c) touched = true;
      if (touched && !c) break;
    }
    EXPECT_TRUE(touched);
    EXPECT_EQ(dem.contact_count(), 0u);
    sum += std::fabs(dem.kinetic_energy() / e0 - 1);
  }
  return sum / phases;
}

TEST(Static, CollisionEnergyErrorScalesAsDtSquared) {
  const double r = 0.005;
  for (double youngs : {1.25e5, 5e8}) {
    const double e20 = mean_collision_energy_error(youngs, r, 1.0 / 20);
    const double e40 = mean_collision_energy_error(youngs, r, 1.0 / 40);
    const double order = std::log2(e20 / e40);
    std::printf("Y = %.3g Pa: <|dE/E|> per collision %.3e at t_c/20, %.3e at t_c/40: order %.2f\n", youngs, e20, e40,
                order);
    EXPECT_GT(order, 1.7);
    EXPECT_LT(order, 3.0);
    EXPECT_LT(e40, 1e-3);
  }
}

// A sphere launched sliding without spin on the plate: Coulomb friction mu m g decelerates it and
// spins it up until it rolls at v = 5/7 v0 (solid sphere, I = 2/5 m R^2), after t = 2 v0 / (7 mu g).
TEST(Static, SlidingSphereRollsAtFiveSeventh) {
  const double r = 0.005, mu = 0.3, v0 = 0.5;
  for (double youngs : {1.25e5, 5e8}) {
    sim::Geometry geo;
    geo.side = false;
    sim::Dem dem(options(youngs, 0.5, mu, hertz_dt(youngs, r, 0.1)), geo);
    dem.add_particle({0, 0, r}, r);
    settle(dem, 1e-16, 5.0);
    dem.set_velocity(0, {v0, 0, 0});
    const double t0 = dem.time(), t_roll = 2 * v0 / (7 * mu * g);
    while (dem.time() < t0 + 0.5 * t_roll) dem.step(1);
    const double v_half = dem.velocity(0)[0], v_half_theory = v0 - mu * g * (dem.time() - t0);
    while (dem.time() < t0 + 2 * t_roll) dem.step(1);
    const double v_end = dem.velocity(0)[0], w_end = dem.angular_velocity(0)[1];
    std::printf("Y=%.3g: v(t_roll/2)=%.5f (theory %.5f), v_final/v0=%.5f (5/7=%.5f), w R/v=%.5f\n", youngs, v_half,
                v_half_theory, v_end / v0, 5.0 / 7.0, w_end * r / v_end);
    EXPECT_NEAR(v_half / v_half_theory, 1.0, 0.01);
    EXPECT_NEAR(v_end / v0, 5.0 / 7.0, 0.01 * 5.0 / 7.0);
    EXPECT_NEAR(w_end * r / v_end, 1.0, 0.02);  // rolling without slip, w R = v (R - delta/2 ~ R)
  }
}

// A sphere pressed against the cylinder wall (gravity tilted towards it) rolls down the wall with
// a = 5/7 g_z, the wall's friction carrying 2/7 of the grain's vertical weight: the sign and size of
// the side-wall friction.
TEST(Static, SphereRollsDownTheSideWall) {
  const double r = 0.005, youngs = 5e8;
  sim::Geometry geo;
  geo.bottom = false;
  geo.silo_radius = 0.05;
  sim::DemOptions o = options(youngs, 0.5, 0.5, hertz_dt(youngs, r, 0.1));
  o.gravity = {g, 0, 0};
  sim::Dem dem(o, geo);
  dem.add_particle({geo.silo_radius - r, 0, 0}, r);
  settle(dem, 1e-20, 2.0);
  dem.set_gravity({g, 0, -2.0});
  const double t0 = dem.time(), z0 = dem.position(0)[2];
  dem.step(4000);
  const double t = dem.time() - t0;
  const double a = 2 * (dem.position(0)[2] - z0) / (t * t);
  const double fz = -dem.wall_force(sim::side_wall)[2];
  std::printf("a_z = %.5f (5/7 g_z = %.5f), wall F_z/(m g_z) = %.5f (2/7 = %.5f)\n", a, -2.0 * 5 / 7,
              fz / (dem.mass(0) * 2.0), 2.0 / 7);
  EXPECT_NEAR(a / (-2.0 * 5 / 7), 1.0, 0.01);
  EXPECT_NEAR(fz / (dem.mass(0) * 2.0), 2.0 / 7, 0.01);
}
