#pragma once
// The DEM engine: spheres in a cylindrical silo with a flat bottom plate or a conical hopper and a
// circular orifice, Hertz-Mindlin contacts (contact_model.hpp), velocity-Verlet with rotation,
// Verlet-skin neighbour lists from cell lists, structure-of-arrays storage, OpenMP. Results are
// bit-identical for a given input whatever the thread count: pair forces go to per-pair slots and
// every particle sums its slots in a fixed order. Its parts (neighbour list, contact history, wall
// types, integrator, pair kernel) are in simulation/src/dem/ (docs/dem-model.md, "The engine in parts").
#include <array>
#include <cstdint>
#include <iosfwd>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "silo/simulation/contact_model.hpp"

namespace silo::simulation {

// Wall numbers as written to snapshots (contact_j = -(wall + 1)).
enum Wall : int {
  side_wall = 0,     // cylinder x^2 + y^2 = R_silo^2
  bottom_plate = 1,  // plane z = bottom_z, both faces, minus the orifice when it is open
  orifice_rim = 2,   // the rim circle of the orifice (radius R_orifice at z = bottom_z)
  lid = 3,           // optional plane z = lid_z facing down (closed boxes in tests)
  hopper = 4,        // a conical hopper's face and its lower rim (the orifice's edge)
  wall_count = 5
};
const char* wall_name(Wall w);

struct Geometry {
  bool side = true;
  double silo_radius = 0.05;  // m
  bool bottom = true;
  double bottom_z = 0;        // m
  double orifice_radius = 0;  // m; the hole exists only while orifice_open
  bool orifice_open = false;
  bool has_lid = false;
  double lid_z = 0;  // m
  // A conical hopper bottom instead of the flat plate: the half-angle theta from the vertical (rad,
  // in (0, pi/2); 0: flat). The cone runs from the orifice's edge (orifice_radius at bottom_z) up to
  // the side wall at bottom_z + hopper_height(); the bottom plate is then only the orifice's plug.
  double hopper_half_angle = 0;

  bool has_hopper() const { return hopper_half_angle > 0; }
  double hopper_height() const;  // m above bottom_z, 0 without a hopper
  std::optional<std::string> validate() const;
};

struct DemOptions {
  Material particle;
  Material wall;                               // same as the particles unless configured
  double density = 1000;                       // rho_p (kg/m^3)
  double restitution = 0.5;                    // e_n particle-particle
  double friction = 0.3;                       // mu particle-particle
  double wall_restitution = 0.5;               // e_n particle-wall
  double wall_friction = 0.3;                  // mu particle-wall
  std::array<double, 3> gravity{0, 0, -9.81};  // m/s^2
  double dt = 1e-5;                            // s
  double skin = 0.0;                           // m, Verlet skin; 0: 0.2 * largest diameter
  int threads = 1;                             // OpenMP threads (0: all)
  int resort_every = 50;                       // spatial re-sort every so many neighbour rebuilds (0: never)

  std::optional<std::string> validate() const;
};

// One contact of the current state, for snapshots: force on i from j (j < 0: wall -(j+1)).
struct ContactRecord {
  std::int64_t i = 0, j = 0;       // particle indices (j < 0: wall)
  std::array<double, 3> force{};   // N, on i
  std::array<double, 3> branch{};  // r_i - r_j (wall: r_i - contact point)
  std::array<double, 3> point{};   // contact point (pairs: middle of the overlap; walls: on the wall)
  double overlap = 0;
};

// Counters the engine keeps for the time-step check and the performance report.
struct DemStats {
  std::int64_t neighbour_builds = 0;
  std::int64_t resorts = 0;
  double max_impact_speed = 0;      // largest normal approach speed at the first step of a contact
  double max_relative_overlap = 0;  // max delta / R* seen
};

// Wall-clock seconds per phase of step() (the profile of bench/dem_bench.cpp); not checkpointed.
struct DemProfile {
  double rebuild_seconds = 0;    // neighbour lists, re-sorts, contact-history transfer
  double pair_seconds = 0;       // particle-particle contact forces
  double sum_seconds = 0;        // per-particle sums, walls, the second half kick (and within step(n),
                                 // the next step's first half kick and drift)
  double integrate_seconds = 0;  // first half kick and drift of the first step of each step(n)
  // Of pair_seconds and sum_seconds: the time a thread waits for the others at the end of the phase,
  // averaged over the threads (load imbalance and time slices lost to other processes).
  double pair_wait_seconds = 0;
  double sum_wait_seconds = 0;
  // Force evaluations run on fewer threads than asked for, because the threads waited for each other
  // more than a third of the time (other processes on the cores: the engine then goes on with one
  // thread and probes again later; the results are the same for any thread count).
  std::int64_t single_thread_evaluations = 0;
};

class Dem {
 public:
  Dem(const DemOptions& options, const Geometry& geometry);
  ~Dem();
  Dem(const Dem&) = delete;
  Dem& operator=(const Dem&) = delete;

  // Adds a sphere; returns its id (ids are never reused).
  std::uint64_t add_particle(const std::array<double, 3>& position, double radius,
                             const std::array<double, 3>& velocity = {},
                             const std::array<double, 3>& angular_velocity = {});

  void step(std::int64_t steps = 1);

  // Removes the particles whose centre is below z; returns how many and their mass.
  struct Removed {
    std::size_t count = 0;
    double mass = 0;
  };
  Removed remove_below(double z);
  Removed remove_above(double z);
  // An outlet plane: grains whose centre is below z after a drift leave within step(), before the
  // forces of that step (no neighbour rebuild for them). Not part of save(): set it after load().
  void set_outlet(std::optional<double> z);
  // The grains the outlet removed since the last call.
  Removed take_outflow();

  std::size_t size() const;
  double time() const;
  std::int64_t steps_done() const;
  const DemOptions& options() const;
  const Geometry& geometry() const;
  const DemStats& stats() const;
  const DemProfile& profile() const;
  // Zeroes the peaks (max_impact_speed, max_relative_overlap) and the phase timers, so that the
  // filling and the discharge are reported separately; the counters go on.
  void reset_phase_stats();

  std::array<double, 3> position(std::size_t i) const;
  std::array<double, 3> velocity(std::size_t i) const;
  std::array<double, 3> angular_velocity(std::size_t i) const;
  double radius(std::size_t i) const;
  double mass(std::size_t i) const;
  std::uint64_t id(std::size_t i) const;
  void set_velocity(std::size_t i, const std::array<double, 3>& v);
  void set_angular_velocity(std::size_t i, const std::array<double, 3>& w);

  // Changes the particle-particle friction (filling protocol mu_F) or the orifice.
  void set_friction(double mu);
  void set_orifice_open(bool open);
  void set_orifice_radius(double radius);  // m, smaller than the silo; fixed with a hopper
  void set_gravity(const std::array<double, 3>& g);
  // Other contact parameters and time step for the same grains (particle and wall Y, nu, e_n, mu,
  // dt of `contact`; density, radii and masses stay): a packing re-settled with other soft-grain
  // parameters (silo_run.hpp, SiloControl::resettle_packing). Throws ConfigError when invalid.
  void set_contact_parameters(const DemOptions& contact);
  // OpenMP threads (0: all cores); the results do not depend on it.
  void set_threads(int threads);
  // The Verlet skin (m, > 0): how far beyond contact the neighbour lists reach; changes when the lists
  // are rebuilt, not the forces.
  void set_skin(double skin);
  double skin() const;

  // Translational plus rotational kinetic energy (J), and the gravitational potential energy (J).
  double kinetic_energy() const;
  double potential_energy() const;
  double max_speed() const;

  // Total force (N) the particles exert on a wall in the last force evaluation.
  std::array<double, 3> wall_force(Wall w) const;
  // Vertical force on the bottom plate including its rim, and on the hopper, positive downwards (the
  // basal force F_b).
  double basal_force() const;

  // The contacts of the last force evaluation; throws NumericalError after add/remove until step().
  std::vector<ContactRecord> contacts() const;
  std::size_t contact_count() const;
  // Pairs in the neighbour lists (within R_i + R_j + skin at the last build), each once.
  std::size_t neighbour_pairs() const;

  // The whole state, bit for bit (positions, velocities, forces, neighbour lists and contact
  // history), so that a restarted run continues exactly as the uninterrupted one.
  void save(std::ostream& out) const;
  static std::unique_ptr<Dem> load(std::istream& in);  // throws FormatError

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  explicit Dem(std::unique_ptr<Impl> impl);
};

}  // namespace silo::simulation
