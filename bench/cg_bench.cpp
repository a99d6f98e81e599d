// cg_bench: time of coarse-graining one synthetic silo snapshot with its contacts on the default grid
// (w = d/2, cutoff 3w, spacing d/4, rz geometry, 4-point line integral), at several sizes, one core.
// The packing: a jittered simple cubic lattice in a silo of diameter 20 d, every nearest-neighbour pair
// a contact (3 per grain, like a coordination number of 6), grains on the plate and the side wall in
// contact with the walls. Sizes grow by the column height, so the grid grows with N as well.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <map>
#include <random>
#include <vector>

#include "silo/analysis/cg/coarse_grain.hpp"

namespace cg = silo::analysis::cg;

namespace {

constexpr double d = 0.004, rho_p = 1100, silo_radius = 10 * d;

silo::results::Snapshot make_snapshot(std::size_t target, bool with_contacts) {
  silo::results::Snapshot s;
  std::mt19937 gen(42);
  std::uniform_real_distribution<double> jit(-0.02 * d, 0.02 * d), u(-1, 1);
  const double m = rho_p * M_PI / 6 * d * d * d;
  std::map<std::array<int, 3>, std::int64_t> index;
  const int n = static_cast<int>(silo_radius / d);
  for (int k = 0; s.particles() < target; ++k)
    for (int i = -n; i <= n && s.particles() < target; ++i)
      for (int j = -n; j <= n && s.particles() < target; ++j) {
        const double x = i * d, y = j * d;
        if (std::hypot(x, y) > silo_radius - d / 2) continue;
        index[{i, j, k}] = static_cast<std::int64_t>(s.particles());
        s.id.push_back(s.particles());
        s.position.insert(s.position.end(), {x + jit(gen), y + jit(gen), (k + 0.5) * d + jit(gen)});
        s.velocity.insert(s.velocity.end(), {0.01 * u(gen), 0.01 * u(gen), -0.05 + 0.01 * u(gen)});
        s.radius.push_back(d / 2);
        s.mass.push_back(m);
      }
  if (!with_contacts) return s;
  auto contact = [&](std::int64_t a, std::int64_t b, const std::array<double, 3>& br) {
    s.contact_i.push_back(a);
    s.contact_j.push_back(b);
    s.branch_vector.insert(s.branch_vector.end(), br.begin(), br.end());
    s.contact_force.insert(s.contact_force.end(), {1e-3 * u(gen), 1e-3 * u(gen), 1e-2 * (1 + u(gen))});
  };
  for (const auto& [ijk, a] : index) {
    const double* pa = &s.position[3 * static_cast<std::size_t>(a)];
    for (int dir = 0; dir < 3; ++dir) {
      std::array<int, 3> nb = ijk;
      --nb[static_cast<std::size_t>(dir)];
      auto it = index.find(nb);
      if (it != index.end()) {
        const double* pb = &s.position[3 * static_cast<std::size_t>(it->second)];
        contact(a, it->second, {pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]});
      }
    }
    if (ijk[2] == 0) contact(a, -1, {0, 0, pa[2]});  // the plate (wall 0)
    const double rho = std::hypot(pa[0], pa[1]);
    if (rho > silo_radius - 1.5 * d) {  // the side wall (wall 1)
      const double g = (silo_radius - rho) / rho;
      contact(a, -2, {-pa[0] * g, -pa[1] * g, 0});
    }
  }
  return s;
}

// CPU time of this thread (ms): on a shared machine wall time counts other people's jobs.
double thread_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

double best_ms(const cg::CoarseGrainer& g, const silo::results::Snapshot& s, int reps) {
  double best = 1e300;
  for (int r = 0; r < reps; ++r) {
    const double t0 = thread_ms();
    const auto sums = g.accumulate(s);
    const double t1 = thread_ms();
    if (sums.data.empty()) std::abort();
    best = std::min(best, t1 - t0);
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::size_t> sizes{3750, 15000, 60000};
  if (argc > 1) {
    sizes.clear();
    for (int k = 1; k < argc; ++k) sizes.push_back(static_cast<std::size_t>(std::atol(argv[k])));
  }
  std::printf(
      "# coarse-graining one snapshot, rz, w = d/2, cutoff 3w, spacing d/4, 4 line points, 1 core, thread CPU time, "
      "best of 5\n");
  std::printf("%8s %9s %9s %10s %10s %10s %12s %12s %11s\n", "grains", "contacts", "nodes", "total_ms", "grains_ms",
              "contact_ms", "ns/grain", "ns/contact", "direct_ms");
  for (std::size_t n : sizes) {
    const auto full = make_snapshot(n, true);
    const auto bare = make_snapshot(n, false);
    cg::CgOptions o;
    o.r_max = silo_radius;
    o.z_min = 0;
    const cg::CoarseGrainer grainer(cg::resolve(o, full));
    const double t_full = best_ms(grainer, full, 5), t_bare = best_ms(grainer, bare, 5);
    const double t_contacts = t_full - t_bare;
    // The same with direct summation of the contact line points (no deposit mesh).
    o.contact_mesh_spacing = 0;
    const cg::CoarseGrainer direct(cg::resolve(o, full));
    const double t_direct = best_ms(direct, full, 3);
    std::printf("%8zu %9zu %9zu %10.1f %10.1f %10.1f %12.0f %12.0f %11.1f\n", full.particles(), full.contacts(),
                grainer.settings().grid.points(), t_full, t_bare, t_contacts,
                1e6 * t_bare / static_cast<double>(full.particles()),
                1e6 * t_contacts / static_cast<double>(full.contacts()), t_direct);
  }
  return 0;
}
