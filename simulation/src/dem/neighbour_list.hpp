#pragma once
// Verlet-skin neighbour lists from cell lists: a half list (each pair once, owned by the grain of
// lower rank in the cell order of the build) in rows by owner, and the CSR of each grain's incoming
// pairs, so that the per-grain sums read every pair slot in a fixed order whatever the thread count.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "particles.hpp"

namespace silo::simulation::detail {

// A uniform grid of cubic cells over the grains' bounding box.
struct Grid {
  double ox = 0, oy = 0, oz = 0, h = 1;
  std::int64_t nx = 1, ny = 1, nz = 1;
  std::int64_t cell(double px, double py, double pz) const;
};

// The two largest squared displacements since the last build. A pair (i, j) can only have come from
// outside the cut-off (distance >= R_i + R_j + skin at the build) into contact if |d_i| + |d_j| > skin,
// so the lists stay exact while the two largest displacements add up to at most the skin.
struct Top2 {
  double a = 0, b = 0;  // a >= b
  void add(double v) {
    if (v > b) {
      if (v > a) {
        b = a;
        a = v;
      } else {
        b = v;
      }
    }
  }
  bool exceeds(double skin) const { return std::sqrt(a) + std::sqrt(b) > skin; }
};

class NeighbourList {
 public:
  static constexpr std::uint32_t none = 0xffffffffu;

  // The half list: pair p joins pair_i[p] (its owner) and pair_j[p]; owner rows own_start; the
  // incoming pairs of grain j are in_pairs[in_start[j] .. in_start[j + 1]).
  std::vector<std::uint32_t> pair_i, pair_j, own_start, in_start, in_pairs;
  std::vector<double> x0, y0, z0;      // positions at the build
  std::vector<std::uint32_t> cell_of;  // of bin()

  std::size_t rows() const { return own_start.empty() ? 0 : own_start.size() - 1; }
  std::size_t pairs() const { return pair_j.size(); }

  // The grid for the grains (cells of at least 2 R_max + skin, at most ~4 per grain) and each
  // grain's cell; rebin() again after the grains were re-ordered.
  void bin(const Particles& p, double skin, int threads);
  void rebin(const Particles& p, int threads);
  // The pairs closer than R_i + R_j + skin among the binned grains (packed positions p.pk), their
  // owners, the incoming CSR and the reference positions. One pass per thread over a contiguous block
  // of owners, joined in owner order: the list is the same whatever the thread count.
  void build(const Particles& p, double skin, int threads);
  // No grains: empty lists.
  void clear();
  // After a removal: keeps the pairs of the grains with now[i] != none, renumbered to now[i]
  // (increasing), moving each kept pair's slot from p to its new place by move_slot(from, to); the
  // reference positions follow. Returns the number of pairs kept.
  template <class MoveSlot>
  std::size_t compact(const std::vector<std::uint32_t>& now, const std::vector<std::uint32_t>& keep,
                      MoveSlot&& move_slot);
  // The incoming CSR from pair_j.
  void index_incoming();

 private:
  Grid grid_;
  std::vector<std::uint32_t> cstart_, cpart_, rank_of_, cfill_, count_;
  std::vector<PosRad> by_rank_;
  std::vector<std::vector<std::uint32_t>> block_j_;
  std::vector<std::size_t> block_lo_, block_used_;
};

template <class MoveSlot>
std::size_t NeighbourList::compact(const std::vector<std::uint32_t>& now, const std::vector<std::uint32_t>& keep,
                                   MoveSlot&& move_slot) {
  const std::size_t n_old = rows();
  std::size_t w = 0;
  for (std::size_t a = 0; a < n_old; ++a) {
    const std::uint32_t lo = own_start[a], hi = own_start[a + 1];
    if (now[a] == none) continue;
    own_start[now[a]] = static_cast<std::uint32_t>(w);
    for (std::uint32_t p = lo; p < hi; ++p) {
      if (now[pair_j[p]] == none) continue;
      pair_i[w] = now[a];
      pair_j[w] = now[pair_j[p]];
      move_slot(p, w);
      ++w;
    }
  }
  const std::size_t np = keep.size();
  own_start[np] = static_cast<std::uint32_t>(w);
  own_start.resize(np + 1);
  pair_i.resize(w);
  pair_j.resize(w);
  for (auto* v : {&x0, &y0, &z0}) permute(*v, keep, 1);
  index_incoming();
  return w;
}

}  // namespace silo::simulation::detail
