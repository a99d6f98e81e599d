// Head-on collisions against the Hertz theory and the restitution coefficient the model promises.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "hertz_theory.hpp"
#include "silo/simulation/contact_model.hpp"
#include "silo/simulation/dem.hpp"

namespace sim = silo::simulation;

namespace {

constexpr double radius = 0.005;  // m
constexpr double density = 1000;  // kg/m^3

struct Collision {
  double restitution = 0;  // measured v_out / v_in
  double duration = 0;     // s, from the interpolated zero crossings of the overlap
  double theory = 0;       // s, undamped Hertz contact time at the impact speed
};

sim::DemOptions options(double youngs, double e, double mu, double dt) {
  sim::DemOptions o;
  o.particle.youngs_modulus = youngs;
  o.wall = o.particle;
  o.density = density;
  o.restitution = o.wall_restitution = e;
  o.friction = o.wall_friction = mu;
  o.gravity = {0, 0, 0};
  o.dt = dt;
  return o;
}

double mass() { return density * 4.0 / 3.0 * M_PI * radius * radius * radius; }

// Gap (distance minus contact distance) sampled per step; the contact lasts between the two zero
// crossings, located by linear interpolation.
template <class Gap, class Speed>
Collision run(sim::Dem& dem, double t_c, Gap gap, Speed normal_speed, double v_in) {
  Collision c;
  double g_prev = gap(), t_prev = dem.time(), t_start = -1;
  const double t_end = dem.time() + 20 * t_c;
  while (dem.time() < t_end) {
    dem.step();
    const double g = gap(), t = dem.time();
    if (g_prev > 0 && g <= 0) t_start = t_prev + (t - t_prev) * g_prev / (g_prev - g);
    if (g_prev <= 0 && g > 0 && t_start >= 0) {
      c.duration = t_prev + (t - t_prev) * (-g_prev) / (g - g_prev) - t_start;
      for (int k = 0; k < 5; ++k) dem.step();
      c.restitution = normal_speed() / v_in;
      return c;
    }
    g_prev = g;
    t_prev = t;
  }
  ADD_FAILURE() << "no separation";
  return c;
}

Collision two_grains(double youngs, double e, double v, double dt_fraction) {
  const double m_eff = 0.5 * mass(), r_eff = 0.5 * radius;
  const double t_c =
      silo::test::hertz_contact_time(m_eff, r_eff, silo::test::hertz_effective_modulus(youngs, 0.45, youngs, 0.45), v);
  sim::Geometry geo;
  geo.side = geo.bottom = false;
  sim::Dem dem(options(youngs, e, 0.3, t_c * dt_fraction), geo);
  const double gap0 = 0.3 * v * t_c;  // start close: a few steps before contact
  dem.add_particle({-(radius + gap0 / 2), 0, 0}, radius, {v / 2, 0, 0});
  dem.add_particle({radius + gap0 / 2, 0, 0}, radius, {-v / 2, 0, 0});
  auto gap = [&] { return dem.position(1)[0] - dem.position(0)[0] - 2 * radius; };
  auto speed = [&] { return dem.velocity(1)[0] - dem.velocity(0)[0]; };
  Collision c = run(dem, t_c, gap, speed, v);
  c.theory = t_c;
  return c;
}

Collision grain_on_plate(double youngs, double e, double v, double dt_fraction) {
  // The plate: infinite mass and radius, the grain's material (walls take the grains' parameters).
  const double t_c = silo::test::hertz_contact_time(mass(), radius,
                                                    silo::test::hertz_effective_modulus(youngs, 0.45, youngs, 0.45), v);
  sim::Geometry geo;
  geo.side = false;
  sim::Dem dem(options(youngs, e, 0.3, t_c * dt_fraction), geo);
  dem.add_particle({0, 0, radius + 0.3 * v * t_c}, radius, {0, 0, -v});
  auto gap = [&] { return dem.position(0)[2] - radius; };
  auto speed = [&] { return dem.velocity(0)[2]; };
  Collision c = run(dem, t_c, gap, speed, v);
  c.theory = t_c;
  return c;
}

struct Case {
  const char* name;
  double youngs, speed;
};
const Case cases[] = {
    {"soft slow", 1.25e5, 0.3}, {"soft fast", 1.25e5, 2.0}, {"hard slow", 5e8, 0.3}, {"hard fast", 5e8, 2.0}};

}  // namespace

TEST(HertzTheory, TheModelsContactTimeAndModulusAreHertzs) {
  // The library's 2.868 is 2 (15/16)^(2/5) (2/5) B(2/5, 1/2) rounded to 4 digits.
  for (const double youngs : {1.25e5, 5e8})
    for (const double v : {0.3, 2.0}) {
      const sim::Material mat{youngs, 0.45};
      const double e_star = silo::test::hertz_effective_modulus(youngs, 0.45, youngs, 0.45);
      EXPECT_NEAR(sim::contact_constants(mat, mat, 1.0, 0.0).effective_youngs, e_star, 1e-12 * e_star);
      const double theory = silo::test::hertz_contact_time(0.5 * mass(), 0.5 * radius, e_star, v);
      EXPECT_NEAR(sim::hertz_contact_time(0.5 * mass(), 0.5 * radius, e_star, v), theory, 2e-4 * theory);
    }
}

TEST(Collision, ElasticDurationMatchesHertzTheory) {
  for (const auto& k : cases) {
    const auto pair = two_grains(k.youngs, 1.0, k.speed, 1.0 / 200);
    const auto wall = grain_on_plate(k.youngs, 1.0, k.speed, 1.0 / 200);
    std::printf("%-10s pair t=%.6e theory %.6e (%.3f %%) e=%.5f | wall t=%.6e theory %.6e (%.3f %%) e=%.5f\n", k.name,
                pair.duration, pair.theory, 100 * (pair.duration / pair.theory - 1), pair.restitution, wall.duration,
                wall.theory, 100 * (wall.duration / wall.theory - 1), wall.restitution);
    EXPECT_NEAR(pair.duration / pair.theory, 1.0, 0.01) << k.name;
    EXPECT_NEAR(wall.duration / wall.theory, 1.0, 0.01) << k.name;
    EXPECT_NEAR(pair.restitution, 1.0, 1e-3) << k.name;
    EXPECT_NEAR(wall.restitution, 1.0, 1e-3) << k.name;
  }
}

TEST(Collision, RestitutionMatchesInputAtDefaultTimeStep) {
  for (double e : {0.5, 0.9}) {
    for (const auto& k : cases) {
      const auto pair = two_grains(k.youngs, e, k.speed, 1.0 / 40);
      const auto wall = grain_on_plate(k.youngs, e, k.speed, 1.0 / 40);
      std::printf("e=%.2f %-10s pair e=%.5f (%.3f %%) t/t_c=%.4f | wall e=%.5f (%.3f %%) t/t_c=%.4f\n", e, k.name,
                  pair.restitution, 100 * (pair.restitution / e - 1), pair.duration / pair.theory, wall.restitution,
                  100 * (wall.restitution / e - 1), wall.duration / wall.theory);
      EXPECT_NEAR(pair.restitution / e, 1.0, 0.01) << k.name;
      EXPECT_NEAR(wall.restitution / e, 1.0, 0.01) << k.name;
    }
  }
}
