// Engine properties: determinism over thread counts, bit-identical restart, history across
// re-sorting, removal of grains through the orifice.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <sstream>
#include <thread>
#include <vector>

#include "silo/core/error.hpp"
#include "silo/simulation/contact_model.hpp"
#include "silo/simulation/dem.hpp"
#include "silo/simulation/deposition.hpp"

namespace sim = silo::simulation;

namespace {
std::unique_ptr<sim::Dem> small_silo(int threads, int resort_every, double skin = 0) {
  const double d = 0.01;
  sim::DemOptions o;
  o.particle.youngs_modulus = 1.25e5;
  o.wall = o.particle;
  o.restitution = o.wall_restitution = 0.5;
  o.friction = o.wall_friction = 0.5;
  const auto cc = sim::contact_constants(o.particle, o.particle, 1.0, 0.0);
  const double m = 1000 * M_PI / 6 * d * d * d;
  o.dt = sim::hertz_contact_time(m / 2, d / 4, cc.effective_youngs, 1.0) / 40;
  o.threads = threads;
  o.resort_every = resort_every;
  o.skin = skin;
  sim::Geometry geo;
  geo.silo_radius = 3.0 * d;
  geo.orifice_radius = 1.6 * d;
  auto dem = std::make_unique<sim::Dem>(o, geo);
  sim::DepositionOptions dep;
  dep.count = 150;
  dep.mean_diameter = d;
  dep.polydispersity = 0.1;
  dep.silo_radius = geo.silo_radius;
  dep.seed = 11;
  deposit_random_sequential(*dem, dep);
  return dem;
}

// Bitwise equality of the dynamic state, by particle id.
void expect_identical(const sim::Dem& a, const sim::Dem& b) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.steps_done(), b.steps_done());
  std::vector<std::size_t> index_b(b.size() * 2 + 1000, 0);
  std::map<std::uint64_t, std::size_t> by_id;
  for (std::size_t i = 0; i < b.size(); ++i) by_id[b.id(i)] = i;
  std::size_t differ = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto j = by_id.at(a.id(i));
    const auto pa = a.position(i), pb = b.position(j), va = a.velocity(i), vb = b.velocity(j);
    const auto wa = a.angular_velocity(i), wb = b.angular_velocity(j);
    differ += std::memcmp(pa.data(), pb.data(), sizeof pa) != 0 || std::memcmp(va.data(), vb.data(), sizeof va) != 0 ||
              std::memcmp(wa.data(), wb.data(), sizeof wa) != 0;
  }
  EXPECT_EQ(differ, 0u);
  EXPECT_EQ(a.basal_force(), b.basal_force());
}

void run_with_discharge(sim::Dem& dem, std::int64_t settle_steps, std::int64_t flow_steps) {
  dem.step(settle_steps);
  dem.set_orifice_open(true);
  for (std::int64_t s = 0; s < flow_steps; s += 50) {
    dem.step(50);
    dem.remove_below(-0.02);
  }
}
}  // namespace

TEST(Engine, SameResultForOneAndTwoThreads) {
  auto a = small_silo(1, 5);
  auto b = small_silo(2, 5);
  // Orifice open from the start: grains fall through and are removed within these 1200 steps.
  run_with_discharge(*a, 0, 1200);
  run_with_discharge(*b, 0, 1200);
  EXPECT_LT(a->size(), 150u);  // some grains left through the orifice
  expect_identical(*a, *b);
}

TEST(Engine, RestartContinuesBitIdentically) {
  auto a = small_silo(1, 5);  // thread count does not matter (previous test)
  run_with_discharge(*a, 2500, 2000);
  std::stringstream checkpoint;
  a->save(checkpoint);
  auto b = sim::Dem::load(checkpoint);
  for (auto* d : {a.get(), b.get()}) {
    for (int s = 0; s < 30; ++s) {
      d->step(50);
      d->remove_below(-0.02);
    }
  }
  EXPECT_GT(a->stats().neighbour_builds, 10);
  expect_identical(*a, *b);
}

TEST(Engine, CorruptCheckpointIsRejected) {
  std::stringstream junk("not a checkpoint at all");
  EXPECT_THROW(sim::Dem::load(junk), silo::FormatError);
  auto a = small_silo(1, 5);
  a->step(10);
  std::stringstream full;
  a->save(full);
  std::stringstream cut(full.str().substr(0, full.str().size() / 2));
  EXPECT_THROW(sim::Dem::load(cut), silo::FormatError);
}

// Every 32-bit word from the particle ids on (neighbour lists, pair rows, flags, trailer) set to a
// large value in turn: the load refuses it with FormatError, or the engine steps on without reading
// out of bounds (the lists index the arrays unchecked in the force loop).
TEST(Engine, CheckpointWithDamagedListsIsRejectedOrHarmless) {
  auto a = small_silo(1, 5);
  a->step(200);
  std::stringstream full;
  a->save(full);
  const std::string bytes = full.str();
  // the ids: their count, then 0, 1, 2 as 64-bit integers
  std::string pattern(32, '\0');
  const std::uint64_t head[4] = {a->size(), 0, 1, 2};
  std::memcpy(pattern.data(), head, sizeof head);
  const std::size_t ids_at = bytes.find(pattern);
  ASSERT_NE(ids_at, std::string::npos);
  const std::size_t lists_at = ids_at + 8 * (a->size() + 1);
  int rejected = 0, loaded = 0;
  // some 600 words spread over the lists (all of them take minutes)
  const std::size_t words = (bytes.size() - lists_at) / 4;
  const std::size_t stride = std::max<std::size_t>(1, words / 600);
  for (std::size_t at = lists_at; at + 4 <= bytes.size(); at += 4 * stride) {
    std::string damaged = bytes;
    const std::uint32_t big = 0x7ffffff0u;
    std::memcpy(damaged.data() + at, &big, sizeof big);
    std::stringstream in(damaged);
    std::unique_ptr<sim::Dem> b;
    try {
      b = sim::Dem::load(in);
    } catch (const silo::FormatError&) {
      ++rejected;
      continue;
    }
    ++loaded;
    b->step(2);
  }
  EXPECT_GT(rejected, 100);
  EXPECT_GT(loaded, 0);  // flags and spring-free words that change nothing that is indexed
}

// Re-sorting at every rebuild with a tiny skin (rebuilds every few steps) must give the same
// packing as never re-sorting, up to round-off in the force sums: the tangential springs follow
// the pairs by particle id. Losing them would let the frictional packing slip.
TEST(Engine, ContactHistorySurvivesResortAndRebuild) {
  auto a = small_silo(1, 0);
  auto b = small_silo(1, 1, 1e-4);
  a->step(6000);
  b->step(6000);
  EXPECT_GT(b->stats().resorts, 100);
  // With the history kept, the difference stays at round-off level over this settling run.
  double worst = 0;
  std::map<std::uint64_t, std::size_t> by_id;
  for (std::size_t i = 0; i < b->size(); ++i) by_id[b->id(i)] = i;
  for (std::size_t i = 0; i < a->size(); ++i) {
    const auto pa = a->position(i), pb = b->position(by_id.at(a->id(i)));
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::fabs(pa[k] - pb[k]));
  }
  std::printf("largest position difference %.3e m, F_b %.6f vs %.6f N\n", worst, a->basal_force(), b->basal_force());
  EXPECT_LT(worst, 1e-6);
  EXPECT_NEAR(a->basal_force(), b->basal_force(), 1e-6 * std::fabs(a->basal_force()));
}

TEST(Engine, GrainsFallThroughTheOpenOrificeOnly) {
  auto a = small_silo(1, 5);
  a->step(3000);
  EXPECT_EQ(a->remove_below(-0.005).count, 0u);  // closed plate holds everything
  double m0 = 0;
  for (std::size_t i = 0; i < a->size(); ++i) m0 += a->mass(i);
  a->set_orifice_open(true);
  double removed_mass = 0;
  std::size_t removed = 0;
  for (int s = 0; s < 40; ++s) {
    a->step(100);
    const auto r = a->remove_below(-0.02);
    removed += r.count;
    removed_mass += r.mass;
  }
  double m1 = 0;
  for (std::size_t i = 0; i < a->size(); ++i) m1 += a->mass(i);
  EXPECT_GT(removed, 5u);
  EXPECT_EQ(a->size() + removed, 150u);
  EXPECT_NEAR(m0 - m1, removed_mass, 1e-12);
}

// The outlet removes grains after each drift inside step(n), where the next step's first kick and
// drift are fused with the current step's last kick: one call of n steps must equal n calls of one
// step (unfused) bit for bit, with the same grains out; a checkpoint between removal and rebuild
// (history keyed by ids) must continue identically too.
TEST(Engine, OutletInsideStepMatchesSingleStepsAndRestart) {
  auto a = small_silo(2, 3);
  auto b = small_silo(1, 3);
  for (auto* d : {a.get(), b.get()}) {
    d->set_orifice_open(true);
    d->set_outlet(-0.005);
  }
  a->step(1500);
  for (int s = 0; s < 1500; ++s) b->step(1);
  const auto ra = a->take_outflow(), rb = b->take_outflow();
  EXPECT_GT(ra.count, 5u);
  EXPECT_EQ(ra.count, rb.count);
  EXPECT_EQ(ra.mass, rb.mass);
  EXPECT_EQ(a->take_outflow().count, 0u);  // taken
  expect_identical(*a, *b);
  // Removal without a rebuild keeps the lists (contacts() works), then a checkpoint.
  EXPECT_GT(a->remove_below(0.004).count, 0u);
  EXPECT_NO_THROW(a->contacts());
  std::stringstream checkpoint;
  a->save(checkpoint);
  auto c = sim::Dem::load(checkpoint);
  c->set_outlet(-0.005);
  a->step(400);
  c->step(400);
  expect_identical(*a, *c);
  // A grain added invalidates the lists: the checkpoint then keys the springs by ids.
  a->add_particle({0, 0, 0.2}, 0.005);
  std::stringstream keyed;
  a->save(keyed);
  auto e = sim::Dem::load(keyed);
  e->set_outlet(-0.005);
  a->step(400);
  e->step(400);
  expect_identical(*a, *e);
}

// The skin sets only how far the lists reach: with a tiny skin (a rebuild every few steps, tripped by
// the two largest displacements adding up to the skin) and a large one, and with the skin changed
// mid-run, the grains move the same up to the round-off of another summation order. A pair the
// rebuild criterion missed would be a contact force missing for a step: a difference of ~1e-5 m.
TEST(Engine, SkinChangesOnlyTheListsNotTheMotion) {
  const double d = 0.01;
  auto tiny = small_silo(1, 5, 0.01 * d);
  auto large = small_silo(1, 5, 0.5 * d);
  auto changed = small_silo(1, 5, 0.5 * d);
  for (auto* dem : {tiny.get(), large.get(), changed.get()}) {
    dem->set_orifice_open(true);
    dem->step(300);
  }
  changed->set_skin(0.05 * d);
  EXPECT_EQ(changed->skin(), 0.05 * d);
  for (auto* dem : {tiny.get(), large.get(), changed.get()}) dem->step(300);
  EXPECT_GT(tiny->stats().neighbour_builds, 3 * large->stats().neighbour_builds);
  EXPECT_GT(changed->stats().neighbour_builds, large->stats().neighbour_builds);
  ASSERT_EQ(tiny->size(), large->size());
  double worst_tiny = 0, worst_changed = 0, travel = 0;
  ASSERT_EQ(changed->size(), large->size());
  std::map<std::uint64_t, std::size_t> in_large, in_changed;  // the orders differ (re-sorting)
  for (std::size_t i = 0; i < large->size(); ++i) in_large[large->id(i)] = i;
  for (std::size_t i = 0; i < changed->size(); ++i) in_changed[changed->id(i)] = i;
  for (std::size_t i = 0; i < tiny->size(); ++i) {
    const auto j = in_large.at(tiny->id(i));
    const auto a = tiny->position(i), b = large->position(j), c = changed->position(in_changed.at(tiny->id(i)));
    for (int k = 0; k < 3; ++k) {
      worst_tiny = std::max(worst_tiny, std::fabs(a[k] - b[k]));
      worst_changed = std::max(worst_changed, std::fabs(c[k] - b[k]));
    }
    travel = std::max(travel, std::fabs(large->velocity(j)[2]) * 600 * large->options().dt);
  }
  EXPECT_GT(travel, 0.1 * d);  // the grains did move (through several skins)
  EXPECT_LT(worst_tiny, 1e-9 * d);
  EXPECT_LT(worst_changed, 1e-9 * d);
  EXPECT_THROW(changed->set_skin(0), silo::ConfigError);
}

// The plate and its orifice rim are one surface for the tangential history, as LIGGGHTS keeps one
// history across the elements of a mesh. A grain rolling without slip under gravity tilted by g_x
// holds a static friction force f = 2/7 m g_x (a sphere, I = 2/5 m R^2) in its spring; rolling from
// the plate onto the rim it keeps it (before: the rim's slot started from zero, f dropped to ~0).
TEST(Engine, WallSpringCarriesOverFromThePlateOntoTheRim) {
  const double d = 0.01, R = d / 2, gx = 2.0, g = 9.81;
  sim::DemOptions o;
  o.particle.youngs_modulus = 1.25e5;
  o.wall = o.particle;
  o.restitution = o.wall_restitution = 0.5;
  o.friction = o.wall_friction = 0.5;  // stick: 2/7 g_x / g = 0.058 < mu
  o.gravity = {-gx, 0, -g};
  const double m = 1000 * M_PI / 6 * d * d * d;
  const auto cc = sim::contact_constants(o.wall, o.particle, 1.0, 0.0);
  o.dt = sim::hertz_contact_time(m, R, cc.effective_youngs, 0.1) / 40;
  sim::Geometry geo;
  geo.silo_radius = 0.05;
  geo.orifice_radius = 0.02;
  geo.orifice_open = true;
  sim::Dem dem(o, geo);
  // Resting on the plate (static overlap) 3 mm outside the rim circle, at rest.
  const double delta0 = std::pow(m * g / (4.0 / 3.0 * cc.effective_youngs * std::sqrt(R)), 2.0 / 3.0);
  dem.add_particle({geo.orifice_radius + 0.003, 0, R - delta0}, R);
  const double f_rolling = 2.0 / 7.0 * m * gx;
  auto tangential = [](const sim::ContactRecord& c) {
    const double b = std::sqrt(c.branch[0] * c.branch[0] + c.branch[1] * c.branch[1] + c.branch[2] * c.branch[2]);
    double fn = 0;
    for (int a = 0; a < 3; ++a) fn += c.force[a] * c.branch[a] / b;
    double t2 = 0;
    for (int a = 0; a < 3; ++a) t2 += std::pow(c.force[a] - fn * c.branch[a] / b, 2);
    return std::sqrt(t2);
  };
  double last_plate = 0;
  std::int64_t wall_before = 0;
  bool crossed = false;
  for (int s = 0; s < 200000 && !crossed; ++s) {
    dem.step(1);
    const auto cs = dem.contacts();
    ASSERT_EQ(cs.size(), 1u) << "step " << s;
    const auto& c = cs[0];
    if (c.j == -(sim::bottom_plate + 1)) {
      last_plate = tangential(c);
      wall_before = c.j;
    } else {
      ASSERT_EQ(c.j, -(sim::orifice_rim + 1));
      ASSERT_EQ(wall_before, -(sim::bottom_plate + 1)) << "the grain should first roll on the plate";
      // Just before the rim: the rolling friction force of a sphere, held by the spring.
      EXPECT_NEAR(last_plate, f_rolling, 0.05 * f_rolling);
      // Just after: the same spring, hence the same force.
      EXPECT_NEAR(tangential(c), last_plate, 0.02 * last_plate) << "the rim's spring restarted";
      std::printf(
          "rolling onto the rim after %d steps (%.3f s): |F_t| %.4e N on the plate, %.4e N on the rim; "
          "2/7 m g_x = %.4e N\n",
          s, dem.time(), last_plate, tangential(c), f_rolling);
      crossed = true;
    }
  }
  EXPECT_TRUE(crossed);
}

// Other processes on the cores (here: busy threads, twice as many as the cores) make every barrier
// wait for a thread whose core was taken; the engine then goes on with one thread (the results do
// not depend on the thread count) and probes again later. The state stays bit for bit the one of a
// single-threaded run.
TEST(Engine, OversubscribedCoresFallBackToOneThreadWithTheSameResults) {
  const unsigned cores = std::max(2u, std::thread::hardware_concurrency());
  auto alone = small_silo(1, 50);
  auto crowded = small_silo(2, 50);
  std::atomic<bool> stop{false};
  std::vector<std::thread> load;
  for (unsigned k = 0; k < 2 * cores; ++k)
    load.emplace_back([&] {
      volatile double x = 1;
      while (!stop.load(std::memory_order_relaxed)) x = x * 1.0000001 + 1e-9;
    });
  const auto t0 = std::chrono::steady_clock::now();
  std::int64_t steps = 0;
  // until the engine has fallen back (or 20 s: then the assertion below fails and says so)
  while (crowded->profile().single_thread_evaluations == 0 &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20)) {
    crowded->step(100);
    steps += 100;
  }
  crowded->step(300);  // and on, across a probe or two
  steps += 300;
  stop = true;
  for (auto& t : load) t.join();
  alone->step(steps);
  std::printf("[ oversubscribed ] %lld steps, %lld of them on one thread\n", static_cast<long long>(steps),
              static_cast<long long>(crowded->profile().single_thread_evaluations));
  EXPECT_GT(crowded->profile().single_thread_evaluations, 0) << "the engine did not notice the taken cores";
  expect_identical(*alone, *crowded);
}
