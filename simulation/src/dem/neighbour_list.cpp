#include "neighbour_list.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>

namespace silo::simulation::detail {

std::int64_t Grid::cell(double px, double py, double pz) const {
  auto c = [&](double v, double o, std::int64_t nmax) {
    auto k = static_cast<std::int64_t>(std::floor((v - o) / h));
    return std::clamp<std::int64_t>(k, 0, nmax - 1);
  };
  return (c(pz, oz, nz) * ny + c(py, oy, ny)) * nx + c(px, ox, nx);
}

void NeighbourList::clear() {
  pair_i.clear();
  pair_j.clear();
  own_start.assign(1, 0);
  in_start.assign(1, 0);
  in_pairs.clear();
  x0.clear();
  y0.clear();
  z0.clear();
}

void NeighbourList::bin(const Particles& p, double skin, int threads) {
  const std::size_t n = p.size();
  Grid& g = grid_;
  double rmax = 0;
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  for (std::size_t i = 0; i < n; ++i) {
    rmax = std::max(rmax, p.rad[i]);
    lo[0] = std::min(lo[0], p.x[i]);
    hi[0] = std::max(hi[0], p.x[i]);
    lo[1] = std::min(lo[1], p.y[i]);
    hi[1] = std::max(hi[1], p.y[i]);
    lo[2] = std::min(lo[2], p.z[i]);
    hi[2] = std::max(hi[2], p.z[i]);
  }
  g.h = 2 * rmax + skin;
  const double max_cells = std::max(1000.0, 4.0 * static_cast<double>(n));
  for (;;) {
    double cells = 1;
    for (int a = 0; a < 3; ++a) cells *= std::floor((hi[a] - lo[a]) / g.h) + 1;
    if (cells <= max_cells) break;
    g.h *= 1.26;
  }
  g.ox = lo[0];
  g.oy = lo[1];
  g.oz = lo[2];
  g.nx = static_cast<std::int64_t>(std::floor((hi[0] - lo[0]) / g.h)) + 1;
  g.ny = static_cast<std::int64_t>(std::floor((hi[1] - lo[1]) / g.h)) + 1;
  g.nz = static_cast<std::int64_t>(std::floor((hi[2] - lo[2]) / g.h)) + 1;
  rebin(p, threads);
}

void NeighbourList::rebin(const Particles& p, int threads) {
  const auto sn = static_cast<std::int64_t>(p.size());
  cell_of.resize(p.size());
  const Grid g = grid_;
#pragma omp parallel for schedule(static) num_threads(threads)
  for (std::int64_t ii = 0; ii < sn; ++ii) {
    const auto i = static_cast<std::size_t>(ii);
    cell_of[i] = static_cast<std::uint32_t>(g.cell(p.x[i], p.y[i], p.z[i]));
  }
}

void NeighbourList::index_incoming() {
  const std::size_t np = rows(), npairs = pair_j.size();
  in_start.assign(np + 1, 0);
  in_pairs.resize(npairs);
  for (std::size_t q = 0; q < npairs; ++q) ++in_start[pair_j[q] + 1];
  for (std::size_t i = 0; i < np; ++i) in_start[i + 1] += in_start[i];
  cfill_.assign(in_start.begin(), in_start.end() - 1);
  for (std::size_t q = 0; q < npairs; ++q) in_pairs[cfill_[pair_j[q]]++] = static_cast<std::uint32_t>(q);
}

// One function on purpose: the rebuild is a hot loop (cell sort, pair count, prefix sum, fill) whose
// parallel phases share the sorted cells and the per-thread ranges (split, they would pass a dozen
// arrays between them).
void NeighbourList::build(const Particles& p, double skin, int threads) {
  const std::size_t np = p.size();
  const Grid& g = grid_;
  const PosRad* const pkd = p.pk.data();
  const auto ncell = static_cast<std::size_t>(g.nx * g.ny * g.nz);
  cstart_.assign(ncell + 1, 0);
  cpart_.resize(np);
  for (std::size_t i = 0; i < np; ++i) ++cstart_[cell_of[i] + 1];
  for (std::size_t c = 0; c < ncell; ++c) cstart_[c + 1] += cstart_[c];
  cfill_.assign(cstart_.begin(), cstart_.end() - 1);
  rank_of_.resize(np);
  for (std::size_t i = 0; i < np; ++i) {
    const std::uint32_t q = cfill_[cell_of[i]]++;
    cpart_[q] = static_cast<std::uint32_t>(i);
    rank_of_[i] = q;
  }
  // The grains in cell order (their rank), packed, so that a scan over neighbouring cells reads
  // consecutive memory.
  by_rank_.resize(np);
  for (std::size_t q = 0; q < np; ++q) by_rank_[q] = pkd[cpart_[q]];
  const PosRad* const sorted = by_rank_.data();
  // Half list by cell order: a pair belongs to the grain of lower rank, so each grain looks only at
  // the later grains of its own cell and at the 13 neighbouring cells after its own (the next cell
  // along x; the three of the next row; the nine of the next plane): half the cells of a full
  // search, and no test of the partner's index. Rows in owner (index) order, each in rank order.
  count_.assign(np + 1, 0);
  // Writes the partners of owner i to out (room for every candidate) and returns how many; the
  // candidate is always written and kept only within the cut-off (no branch on the test).
  auto visit = [&](std::size_t i, std::vector<std::uint32_t>& out, std::size_t used) {
    const std::int64_t c = cell_of[i];
    const std::int64_t cx = c % g.nx, cy = (c / g.nx) % g.ny, cz = c / (g.nx * g.ny);
    const std::size_t x0c = static_cast<std::size_t>(std::max<std::int64_t>(cx - 1, 0));
    const std::size_t x1c = static_cast<std::size_t>(std::min(cx + 1, g.nx - 1));
    // the three cells along x of a row are consecutive in the cell order
    const auto row = [&](std::int64_t kz, std::int64_t ky) {
      return static_cast<std::size_t>((kz * g.ny + ky) * g.nx);
    };
    std::uint32_t seg[5][2];
    int nseg = 0;
    seg[nseg][0] = rank_of_[i] + 1;
    seg[nseg++][1] = cstart_[row(cz, cy) + x1c + 1];
    if (cy + 1 < g.ny) {
      seg[nseg][0] = cstart_[row(cz, cy + 1) + x0c];
      seg[nseg++][1] = cstart_[row(cz, cy + 1) + x1c + 1];
    }
    if (cz + 1 < g.nz)
      for (std::int64_t ky = std::max<std::int64_t>(cy - 1, 0); ky <= std::min(cy + 1, g.ny - 1); ++ky) {
        seg[nseg][0] = cstart_[row(cz + 1, ky) + x0c];
        seg[nseg++][1] = cstart_[row(cz + 1, ky) + x1c + 1];
      }
    std::size_t candidates = 0;
    for (int k = 0; k < nseg; ++k) candidates += seg[k][1] - seg[k][0];
    if (out.size() < used + candidates) out.resize(std::max(2 * out.size(), used + candidates));
    std::uint32_t* const o = out.data() + used;
    const PosRad pi = pkd[i];
    const double ri = pi.r + skin;
    std::size_t kept = 0;
    for (int k = 0; k < nseg; ++k)
      for (std::uint32_t q = seg[k][0]; q < seg[k][1]; ++q) {
        const PosRad pj = sorted[q];
        const double ddx = pi.x - pj.x, ddy = pi.y - pj.y, ddz = pi.z - pj.z;
        const double cut = ri + pj.r;
        o[kept] = cpart_[q];
        kept += static_cast<std::size_t>(ddx * ddx + ddy * ddy + ddz * ddz < cut * cut);
      }
    return kept;
  };
  block_j_.resize(static_cast<std::size_t>(threads));
  block_lo_.assign(static_cast<std::size_t>(threads) + 1, np);
  block_used_.assign(static_cast<std::size_t>(threads), 0);
#pragma omp parallel num_threads(threads)
  {
    const auto t = static_cast<std::size_t>(omp_get_thread_num());
    const auto nt = static_cast<std::size_t>(omp_get_num_threads());
    const std::size_t lo = np * t / nt, hi = np * (t + 1) / nt;
    block_lo_[t] = lo;
    auto& js = block_j_[t];
    std::size_t used = 0;
    for (std::size_t i = lo; i < hi; ++i) {
      const std::size_t kept = visit(i, js, used);
      count_[i + 1] = static_cast<std::uint32_t>(kept);
      used += kept;
    }
    block_used_[t] = used;
  }
  own_start.resize(np + 1);
  own_start[0] = 0;
  for (std::size_t i = 0; i < np; ++i) own_start[i + 1] = own_start[i] + count_[i + 1];
  const std::size_t npairs = own_start[np];
  pair_i.resize(npairs);
  pair_j.resize(npairs);
  const auto snp = static_cast<std::int64_t>(np);
#pragma omp parallel num_threads(threads)
  {
    const auto t = static_cast<std::size_t>(omp_get_thread_num());
    if (t < block_j_.size() && block_used_[t] > 0)
      std::copy(block_j_[t].begin(), block_j_[t].begin() + static_cast<std::ptrdiff_t>(block_used_[t]),
                pair_j.begin() + static_cast<std::ptrdiff_t>(own_start[block_lo_[t]]));
#pragma omp for schedule(static)
    for (std::int64_t ii = 0; ii < snp; ++ii) {
      const auto i = static_cast<std::size_t>(ii);
      for (std::uint32_t q = own_start[i]; q < own_start[i + 1]; ++q) pair_i[q] = static_cast<std::uint32_t>(i);
    }
  }
  index_incoming();
  x0.assign(p.x.begin(), p.x.end());
  y0.assign(p.y.begin(), p.y.end());
  z0.assign(p.z.begin(), p.z.end());
}

}  // namespace silo::simulation::detail
