// The golden digest: a fixed-seed reduced filling and discharge whose curves and final state are
// hashed bit for bit, for 1 and 2 threads. It guards the engine's bit-identity through refactors
// and speed work (issue #21): a change that alters one bit of one trajectory changes the digest.
//
// When a change of summation order is deliberate, the digest moves: then check that Q, F_b and phi
// stay within their errors on the reduced decks (bench/README-simulation.md) and put the printed
// digest below, saying why in the commit.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "silo/core/results.hpp"
#include "silo/simulation/silo_run.hpp"

namespace sim = silo::simulation;

namespace {

// The digest the current engine gives; see the comment at the top before changing it.
constexpr std::uint64_t golden_digest = 0x71a4808d4bf9bdc6ull;

// FNV-1a over the bytes of the values, in a fixed order.
struct Digest {
  std::uint64_t h = 0xcbf29ce484222325ull;
  void bytes(const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t k = 0; k < n; ++k) {
      h ^= p[k];
      h *= 0x100000001b3ull;
    }
  }
  template <class T>
  void values(const std::vector<T>& v) {
    const std::uint64_t n = v.size();
    bytes(&n, sizeof n);
    if (!v.empty()) bytes(v.data(), v.size() * sizeof(T));
  }
  void table(const silo::results::Table& t) {
    for (const auto& c : t.columns) {
      bytes(c.name.data(), c.name.size());
      values(c.values);
    }
  }
};

// Polydisperse frictional grains, two filling batches, the orifice open for 0.5 s with one
// snapshot (the final state with its contacts) at the end: every part of the engine takes part
// (pairs, side wall, plate, rim, outlet, re-sorts, contact history across rebuilds).
sim::SiloConfig golden_config(int threads) {
  sim::SiloConfig c;
  c.silo_diameter = 0.07;
  c.orifice_diameter = 0.035;
  c.silo_height = 0.4;
  c.grain_diameter = 0.01;
  c.polydispersity = 0.1;
  c.youngs_modulus = 1.25e5;
  c.restitution = 0.5;
  c.friction = 0.3;
  c.grains = 500;
  c.fill_batches = 2;
  c.settle_energy = 1e-4;
  c.max_settle_time = 1.0;
  c.seed = 7;
  c.max_discharge_time = 0.5;
  c.snapshot_interval = 0.5;
  c.threads = threads;
  return c;
}

struct Outcome {
  std::uint64_t digest = 0;
  std::size_t grains_left = 0, snapshots = 0, contacts = 0;
};

Outcome run_digest(int threads) {
  const auto run = sim::run_silo(golden_config(threads));
  Digest d;
  if (run.filling) d.table(*run.filling);
  if (run.discharge) d.table(*run.discharge);
  Outcome o;
  for (const auto& s : run.snapshots) {
    d.bytes(&s.time, sizeof s.time);
    d.bytes(&s.step, sizeof s.step);
    d.values(s.id);
    d.values(s.position);
    d.values(s.velocity);
    d.values(s.angular_velocity);
    d.values(s.contact_i);
    d.values(s.contact_j);
    d.values(s.contact_force);
    d.values(s.contact_overlap);
    o.grains_left = s.particles();
    o.contacts += s.contacts();
  }
  o.snapshots = run.snapshots.size();
  o.digest = d.h;
  return o;
}

std::string hex(std::uint64_t v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "0x%016llxull", static_cast<unsigned long long>(v));
  return buf;
}

}  // namespace

TEST(GoldenDigest, FillingAndDischargeAreBitIdenticalToTheRecordedRun) {
  const Outcome one = run_digest(1);
  // The run is not trivial: grains left, some remain, and the final state has contacts.
  ASSERT_GE(one.snapshots, 1u);
  EXPECT_GT(one.grains_left, 0u);
  EXPECT_LT(one.grains_left, 500u);
  EXPECT_GT(one.contacts, one.grains_left);
  const Outcome two = run_digest(2);
  EXPECT_EQ(hex(two.digest), hex(one.digest)) << "2 threads differ from 1 thread";
  EXPECT_EQ(hex(one.digest), hex(golden_digest))
      << "the engine's trajectories changed; if deliberate, read tests/simulation/golden_digest_test.cpp";
}
