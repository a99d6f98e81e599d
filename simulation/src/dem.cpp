#include "silo/simulation/dem.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>
#include <istream>
#include <numbers>
#include <numeric>
#include <ostream>

#include <omp.h>

#include "checkpoint_io.hpp"
#include "hertz_mindlin.hpp"
#include "silo/core/error.hpp"

namespace silo::simulation {

const char* wall_name(Wall w) {
  switch (w) {
    case side_wall: return "side_wall";
    case bottom_plate: return "bottom_plate";
    case orifice_rim: return "orifice_rim";
    case lid: return "lid";
    default: return "unknown";
  }
}

std::optional<std::string> Geometry::validate() const {
  if (side && !(silo_radius > 0)) return "silo radius must be positive";
  if (orifice_radius < 0) return "orifice radius must be >= 0";
  if (side && orifice_radius >= silo_radius) return "the orifice must be smaller than the silo";
  if (has_lid && bottom && !(lid_z > bottom_z)) return "the lid must lie above the bottom plate";
  return std::nullopt;
}

std::optional<std::string> DemOptions::validate() const {
  if (auto e = particle.validate()) return "particle material: " + *e;
  if (auto e = wall.validate()) return "wall material: " + *e;
  if (!(density > 0)) return "particle density must be positive";
  for (double e : {restitution, wall_restitution})
    if (!(e > 0 && e <= 1)) return "restitution e_n must lie in (0, 1]";
  for (double mu : {friction, wall_friction})
    if (!(mu >= 0) || !std::isfinite(mu)) return "friction mu must be >= 0";
  if (!(dt > 0) || !std::isfinite(dt)) return "time step dt must be positive";
  if (skin < 0) return "skin must be >= 0";
  if (threads < 0) return "threads must be >= 0";
  return std::nullopt;
}

namespace {
constexpr std::uint64_t magic = 0x314d454f4c495301ull;  // "\x01SILOEM1"

struct HistoryEntry {
  std::uint64_t key;  // (min id << 32) | max id
  double xi[3];       // oriented from the smaller id to the larger one
};

inline std::uint64_t pair_key(std::uint64_t a, std::uint64_t b) {
  return a < b ? (a << 32) | b : (b << 32) | a;
}
// The two largest squared displacements since the last build. A pair (i, j) can only have come from
// outside the cut-off (distance >= R_i + R_j + skin at the build) into contact if |d_i| + |d_j| > skin,
// so the lists stay exact while the two largest displacements add up to at most the skin.
struct Top2 {
  double a = 0, b = 0;  // a >= b
  void add(double v) {
    if (v > b) {
      if (v > a) { b = a; a = v; } else { b = v; }
    }
  }
  bool exceeds(double skin) const { return std::sqrt(a) + std::sqrt(b) > skin; }
};
#pragma omp declare reduction(top2 : Top2 : omp_out.add(omp_in.a), omp_out.add(omp_in.b)) initializer(omp_priv = Top2{})

}  // namespace

struct Dem::Impl {
  DemOptions opt;
  Geometry geo;
  DemStats stats;
  DemProfile prof;
  ContactConstants cc_pp, cc_pw;
  double time = 0;
  std::int64_t steps = 0;
  std::uint64_t next_id = 0;
  double skin = 0;
  int threads = 1;

  // Particles (structure of arrays)
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, rad, m;
  // Packed copies for the pair loop's gathers: a neighbour's position and radius in one half cache
  // line, its motion in one line (instead of one line per array). Written with x.. and vx.. by the
  // integration loops; any other change of the arrays (re-sort, removal, addition, setters) marks
  // them stale and the next force evaluation refreshes them.
  struct alignas(32) PosRad { double x, y, z, r; };
  struct alignas(64) Motion { double vx, vy, vz, m, wx, wy, wz, pad; };
  std::vector<PosRad> pk;
  std::vector<PosRad> by_rank;  // rebuild(): pk in cell order
  std::vector<Motion> mk;
  // The half kicks' factors h / m and h / I per grain (h = dt / 2), refreshed with the packed copies.
  std::vector<double> kick_lin, kick_rot;
  double kick_h = 0;
  bool packed_fresh = false;
  std::vector<std::uint64_t> ids;
  std::vector<double> x0, y0, z0;  // positions at the last neighbour build
  // Wall contacts per particle: [i * wall_count + w]
  std::vector<double> wall_xi, wall_f, wall_n;  // 3 per slot (spring, force on i, normal)
  std::vector<double> wall_delta;       // 1 per slot

  // Pairs (half list: a pair belongs to the grain of lower rank in the cell order of the last build);
  // rows by owner index, CSR of incoming pairs per partner.
  std::vector<std::uint32_t> pair_i, pair_j;
  std::vector<std::uint32_t> own_start, in_start, in_pairs;
  std::vector<double> pxi, pf, pc, pdel;
  std::vector<std::uint8_t> touching;

  bool lists_valid = false;
  bool forces_valid = false;
  bool history_pending = false;  // the history is in `pending` (a loaded checkpoint), keyed by ids
  std::vector<HistoryEntry> pending;
  std::int64_t builds_since_resort = 0;

  // Contact history across a rebuild without ids: the lists of the last build stay in place until
  // the next one, and prev_of maps today's index to the index at that build (kNone: added since).
  static constexpr std::uint32_t kNone = 0xffffffffu;
  bool reordered = false;  // prev_of is valid; otherwise indices < built_n are unchanged
  std::vector<std::uint32_t> prev_of;
  std::size_t built_n = 0;  // particles at the last build (the rows of own_start)
  // Buffers of rebuild(), kept so that the step loop does not allocate.
  std::vector<std::uint32_t> old_own_start, old_pair_j, cell_of, cstart, cpart, rank_of, cfill, count, order_buf;
  std::vector<double> old_pxi;
  std::vector<std::uint8_t> old_touching;
  std::vector<std::vector<std::uint32_t>> block_j;
  std::vector<std::size_t> block_lo, block_used;
  // The outlet (set_outlet) and what it removed since take_outflow().
  // Per thread: the batch of touching pairs for the kernel, their pair numbers and first-contact flags.
  // One block per thread, on cache lines of its own: the pair loop writes the batch slots for every
  // pair, and two threads' slots on one line would bounce it between the cores at each write.
  struct alignas(64) ThreadScratch {
    detail::PairBatch batch;
    std::uint32_t pair[detail::PairBatch::size];
    std::uint8_t fresh[detail::PairBatch::size];
    std::uint32_t owner[detail::PairBatch::size];
    // the thread's part of the reductions and its phase end times (profile)
    double max_impact = 0, max_ovl = 0;
    int out = 0;
    Top2 moved;
    double start = 0, pairs_done = 0, sums_resume = 0, sums_done = 0;
  };
  std::vector<ThreadScratch> scratch;
  std::vector<double> block_share, balance_speed;  // cumulative work share of each thread's block
  bool has_outlet = false;
  double outlet_z = 0;
  Dem::Removed outflow;

  std::size_t n() const { return rad.size(); }
  void set_threads() {
    threads = opt.threads > 0 ? opt.threads : omp_get_max_threads();
  }

  // The touching pairs of the last build as an id-keyed list, sorted (checkpoints between a
  // removal and the next build; the new indices of the last build's particles via prev_of).
  std::vector<HistoryEntry> keyed_history() const {
    std::vector<HistoryEntry> out;
    if (history_pending) return pending;
    const std::size_t n_old = own_start.empty() ? 0 : own_start.size() - 1;
    std::vector<std::uint32_t> now(n_old, kNone);
    for (std::size_t k = 0; k < n(); ++k) {
      const std::uint32_t o = reordered ? prev_of[k] : (k < n_old ? static_cast<std::uint32_t>(k) : kNone);
      if (o != kNone) now[o] = static_cast<std::uint32_t>(k);
    }
    for (std::size_t a = 0; a < n_old; ++a)
      for (std::uint32_t p = own_start[a]; p < own_start[a + 1]; ++p) {
        if (!touching[p] || now[a] == kNone || now[pair_j[p]] == kNone) continue;
        const std::uint64_t ia = ids[now[a]], ib = ids[now[pair_j[p]]];
        HistoryEntry h{pair_key(ia, ib), {pxi[3 * p], pxi[3 * p + 1], pxi[3 * p + 2]}};
        if (ia > ib)
          for (double& v : h.xi) v = -v;
        out.push_back(h);
      }
    std::sort(out.begin(), out.end(), [](const HistoryEntry& l, const HistoryEntry& r) { return l.key < r.key; });
    return out;
  }

  template <class T>
  static void permute(std::vector<T>& v, const std::vector<std::uint32_t>& order, std::size_t stride) {
    thread_local std::vector<T> out;
    out.resize(order.size() * stride);
    for (std::size_t k = 0; k < order.size(); ++k)
      for (std::size_t s = 0; s < stride; ++s) out[k * stride + s] = v[order[k] * stride + s];
    v.swap(out);
  }

  void refresh_packed() {
    pk.resize(n());
    mk.resize(n());
    kick_lin.resize(n());
    kick_rot.resize(n());
    kick_h = 0.5 * opt.dt;
    for (std::size_t i = 0; i < n(); ++i) {
      pk[i] = {x[i], y[i], z[i], rad[i]};
      mk[i] = {vx[i], vy[i], vz[i], m[i], wx[i], wy[i], wz[i], 0.0};
      kick_lin[i] = kick_h / m[i];
      kick_rot[i] = kick_h / (0.4 * m[i] * rad[i] * rad[i]);  // solid sphere, I = 2/5 m R^2
    }
    packed_fresh = true;
  }
  bool packed_stale() const { return !packed_fresh || pk.size() != n() || kick_h != 0.5 * opt.dt; }
  void store_packed(std::size_t i) {
    pk[i].x = x[i]; pk[i].y = y[i]; pk[i].z = z[i];
    mk[i].vx = vx[i]; mk[i].vy = vy[i]; mk[i].vz = vz[i];
    mk[i].wx = wx[i]; mk[i].wy = wy[i]; mk[i].wz = wz[i];
  }

  // Keeps the particles listed in `order`, in that order (re-sort or removal).
  void reorder(const std::vector<std::uint32_t>& order) {
    if (!history_pending) {
      const std::size_t n_old = built_n;
      if (!reordered) {
        prev_of.resize(n());
        for (std::size_t k = 0; k < n(); ++k) prev_of[k] = k < n_old ? static_cast<std::uint32_t>(k) : kNone;
        reordered = true;
      }
      permute(prev_of, order, 1);
    }
    // The packed copies and kick factors move with the grains, so they stay fresh.
    const bool keep_packed = !packed_stale();
    std::vector<double>* const arrays[] = {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz,
                                           &tx, &ty, &tz, &rad, &m, &kick_lin, &kick_rot};
    const auto n_arrays = static_cast<std::int64_t>(std::size(arrays)) - (keep_packed ? 0 : 2);
    // The arrays are independent: spread over the threads (a grain leaves through the outlet about
    // as often as the lists are rebuilt).
#pragma omp parallel num_threads(threads)
    {
#pragma omp for schedule(dynamic) nowait
      for (std::int64_t k = 0; k < n_arrays + 7; ++k) {
        if (k < n_arrays) { permute(*arrays[k], order, 1); continue; }
        switch (k - n_arrays) {
          case 0: permute(ids, order, 1); break;
          case 1: permute(wall_xi, order, 3 * wall_count); break;
          case 2: permute(wall_f, order, 3 * wall_count); break;
          case 3: permute(wall_n, order, 3 * wall_count); break;
          case 4: permute(wall_delta, order, wall_count); break;
          case 5: if (keep_packed) permute(pk, order, 1); break;
          default: if (keep_packed) permute(mk, order, 1); break;
        }
      }
    }
    packed_fresh = keep_packed;
  }

  struct Grid {
    double ox, oy, oz, h;
    std::int64_t nx, ny, nz;
    std::int64_t cell(double px, double py, double pz) const {
      auto c = [&](double v, double o, std::int64_t nmax) {
        auto k = static_cast<std::int64_t>(std::floor((v - o) / h));
        return std::clamp<std::int64_t>(k, 0, nmax - 1);
      };
      return (c(pz, oz, nz) * ny + c(py, oy, ny)) * nx + c(px, ox, nx);
    }
  };

  Grid make_grid() const {
    Grid g{};
    double rmax = 0;
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
    for (std::size_t i = 0; i < n(); ++i) {
      rmax = std::max(rmax, rad[i]);
      lo[0] = std::min(lo[0], x[i]); hi[0] = std::max(hi[0], x[i]);
      lo[1] = std::min(lo[1], y[i]); hi[1] = std::max(hi[1], y[i]);
      lo[2] = std::min(lo[2], z[i]); hi[2] = std::max(hi[2], z[i]);
    }
    g.h = 2 * rmax + skin;
    const double max_cells = std::max(1000.0, 4.0 * static_cast<double>(n()));
    for (;;) {
      double cells = 1;
      for (int a = 0; a < 3; ++a) cells *= std::floor((hi[a] - lo[a]) / g.h) + 1;
      if (cells <= max_cells) break;
      g.h *= 1.26;
    }
    g.ox = lo[0]; g.oy = lo[1]; g.oz = lo[2];
    g.nx = static_cast<std::int64_t>(std::floor((hi[0] - lo[0]) / g.h)) + 1;
    g.ny = static_cast<std::int64_t>(std::floor((hi[1] - lo[1]) / g.h)) + 1;
    g.nz = static_cast<std::int64_t>(std::floor((hi[2] - lo[2]) / g.h)) + 1;
    return g;
  }

  void rebuild() {
    const std::size_t np = n();
    if (np == 0) {
      pair_i.clear(); pair_j.clear(); pxi.clear(); pf.clear(); pc.clear(); pdel.clear(); touching.clear();
      own_start.assign(1, 0); in_start.assign(1, 0); in_pairs.clear();
      x0.clear(); y0.clear(); z0.clear();
      lists_valid = true; history_pending = false; pending.clear(); reordered = false; built_n = 0;
      return;
    }
    // The lists of the last build become the source of the contact history.
    old_own_start.swap(own_start);
    old_pair_j.swap(pair_j);
    old_pxi.swap(pxi);
    old_touching.swap(touching);
    const Grid g = make_grid();
    cell_of.resize(np);
    const auto snp = static_cast<std::int64_t>(np);
    auto bin = [&] {
#pragma omp parallel for schedule(static) num_threads(threads)
      for (std::int64_t ii = 0; ii < snp; ++ii) {
        const auto i = static_cast<std::size_t>(ii);
        cell_of[i] = static_cast<std::uint32_t>(g.cell(x[i], y[i], z[i]));
      }
    };
    bin();
    // Spatial re-sort now and then, so that neighbours sit close in memory.
    if (opt.resort_every > 0 && ++builds_since_resort >= opt.resort_every) {
      builds_since_resort = 0;
      order_buf.resize(np);
      std::iota(order_buf.begin(), order_buf.end(), 0u);
      std::stable_sort(order_buf.begin(), order_buf.end(),
                       [&](std::uint32_t l, std::uint32_t r) { return cell_of[l] < cell_of[r]; });
      reorder(order_buf);
      bin();
      ++stats.resorts;
    }
    if (packed_stale()) refresh_packed();
    const PosRad* const pkd = pk.data();
    const auto ncell = static_cast<std::size_t>(g.nx * g.ny * g.nz);
    cstart.assign(ncell + 1, 0);
    cpart.resize(np);
    for (std::size_t i = 0; i < np; ++i) ++cstart[cell_of[i] + 1];
    for (std::size_t c = 0; c < ncell; ++c) cstart[c + 1] += cstart[c];
    cfill.assign(cstart.begin(), cstart.end() - 1);
    rank_of.resize(np);
    for (std::size_t i = 0; i < np; ++i) {
      const std::uint32_t q = cfill[cell_of[i]]++;
      cpart[q] = static_cast<std::uint32_t>(i);
      rank_of[i] = q;
    }
    // The grains in cell order (their rank), packed, so that a scan over neighbouring cells reads
    // consecutive memory.
    by_rank.resize(np);
    for (std::size_t q = 0; q < np; ++q) by_rank[q] = pkd[cpart[q]];
    const PosRad* const sorted = by_rank.data();
    // Half list by cell order: a pair belongs to the grain of lower rank, so each grain looks only at
    // the later grains of its own cell and at the 13 neighbouring cells after its own (the next cell
    // along x; the three of the next row; the nine of the next plane): half the cells of a full
    // search, and no test of the partner's index. Rows in owner (index) order, each in rank order.
    count.assign(np + 1, 0);
    // Writes the partners of owner i to out (room for every candidate) and returns how many; the
    // candidate is always written and kept only within the cut-off (no branch on the test).
    auto visit = [&](std::size_t i, std::vector<std::uint32_t>& out, std::size_t used) {
      const std::int64_t c = cell_of[i];
      const std::int64_t cx = c % g.nx, cy = (c / g.nx) % g.ny, cz = c / (g.nx * g.ny);
      const std::size_t x0c = static_cast<std::size_t>(std::max<std::int64_t>(cx - 1, 0));
      const std::size_t x1c = static_cast<std::size_t>(std::min(cx + 1, g.nx - 1));
      // the three cells along x of a row are consecutive in the cell order
      const auto row = [&](std::int64_t kz, std::int64_t ky) { return static_cast<std::size_t>((kz * g.ny + ky) * g.nx); };
      std::uint32_t seg[5][2];
      int nseg = 0;
      seg[nseg][0] = rank_of[i] + 1; seg[nseg++][1] = cstart[row(cz, cy) + x1c + 1];
      if (cy + 1 < g.ny) { seg[nseg][0] = cstart[row(cz, cy + 1) + x0c]; seg[nseg++][1] = cstart[row(cz, cy + 1) + x1c + 1]; }
      if (cz + 1 < g.nz)
        for (std::int64_t ky = std::max<std::int64_t>(cy - 1, 0); ky <= std::min(cy + 1, g.ny - 1); ++ky) {
          seg[nseg][0] = cstart[row(cz + 1, ky) + x0c]; seg[nseg++][1] = cstart[row(cz + 1, ky) + x1c + 1];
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
          o[kept] = cpart[q];
          kept += static_cast<std::size_t>(ddx * ddx + ddy * ddy + ddz * ddz < cut * cut);
        }
      return kept;
    };
    // One pass: each thread visits a contiguous block of owners into its own buffer; the blocks are
    // joined in owner order, so the list is the same whatever the thread count.
    block_j.resize(static_cast<std::size_t>(threads));
    block_lo.assign(static_cast<std::size_t>(threads) + 1, np);
    block_used.assign(static_cast<std::size_t>(threads), 0);
#pragma omp parallel num_threads(threads)
    {
      const auto t = static_cast<std::size_t>(omp_get_thread_num());
      const auto nt = static_cast<std::size_t>(omp_get_num_threads());
      const std::size_t lo = np * t / nt, hi = np * (t + 1) / nt;
      block_lo[t] = lo;
      auto& js = block_j[t];
      std::size_t used = 0;
      for (std::size_t i = lo; i < hi; ++i) {
        const std::size_t kept = visit(i, js, used);
        count[i + 1] = static_cast<std::uint32_t>(kept);
        used += kept;
      }
      block_used[t] = used;
    }
    own_start.resize(np + 1);
    own_start[0] = 0;
    for (std::size_t i = 0; i < np; ++i) own_start[i + 1] = own_start[i] + count[i + 1];
    const std::size_t npairs = own_start[np];
    pair_i.resize(npairs); pair_j.resize(npairs);
    pxi.resize(3 * npairs);
    pf.resize(3 * npairs);  // zeroed below, per pair in parallel
    pc.resize(3 * npairs);
    pdel.resize(npairs);
    touching.resize(npairs);
    in_start.assign(np + 1, 0);
    in_pairs.resize(npairs);
    // Contact history follows the pair: by the last build's indices (prev_of), or by particle ids
    // after a checkpoint was loaded.
    const std::size_t n_old = old_own_start.empty() ? 0 : old_own_start.size() - 1;
    const bool by_key = history_pending;
#pragma omp parallel num_threads(threads)
    {
      const auto t = static_cast<std::size_t>(omp_get_thread_num());
      if (t < block_j.size() && block_used[t] > 0)
        std::copy(block_j[t].begin(), block_j[t].begin() + static_cast<std::ptrdiff_t>(block_used[t]),
                  pair_j.begin() + static_cast<std::ptrdiff_t>(own_start[block_lo[t]]));
#pragma omp barrier
#pragma omp for schedule(static)
      for (std::int64_t ii = 0; ii < snp; ++ii) {
        const auto i = static_cast<std::size_t>(ii);
        const std::uint32_t oi = reordered ? prev_of[i] : (i < n_old ? static_cast<std::uint32_t>(i) : kNone);
        for (std::uint32_t p = own_start[i]; p < own_start[i + 1]; ++p) {
          pair_i[p] = static_cast<std::uint32_t>(i);
          double* xi = &pxi[3 * p];
          xi[0] = xi[1] = xi[2] = 0;
          pf[3 * p] = pf[3 * p + 1] = pf[3 * p + 2] = 0;
          pc[3 * p] = pc[3 * p + 1] = pc[3 * p + 2] = 0;
          pdel[p] = 0;
          touching[p] = 0;
          const std::uint32_t j = pair_j[p];
          if (by_key) {
            const std::uint64_t a = ids[i], b = ids[j];
            const std::uint64_t key = pair_key(a, b);
            auto it = std::lower_bound(pending.begin(), pending.end(), key,
                                       [](const HistoryEntry& h, std::uint64_t k) { return h.key < k; });
            if (it != pending.end() && it->key == key) {
              const double sg = a < b ? 1.0 : -1.0;
              for (int c = 0; c < 3; ++c) xi[c] = sg * it->xi[c];
              touching[p] = 1;
            }
            continue;
          }
          const std::uint32_t oj = reordered ? prev_of[j] : (j < n_old ? j : kNone);
          if (oi == kNone || oj == kNone) continue;
          // The old pair was owned by either grain (the one of lower rank then), oriented from it;
          // mostly by the same one as now.
          auto take = [&](std::uint32_t owner, std::uint32_t other, double sg) {
            for (std::uint32_t q = old_own_start[owner]; q < old_own_start[owner + 1]; ++q) {
              if (old_pair_j[q] != other) continue;
              if (old_touching[q]) {
                for (int c = 0; c < 3; ++c) xi[c] = sg * old_pxi[3 * q + static_cast<std::size_t>(c)];
                touching[p] = 1;
              }
              return true;
            }
            return false;
          };
          if (!take(oi, oj, 1.0)) take(oj, oi, -1.0);
        }
      }
    }
    // Incoming pairs of each particle, in pair order.
    for (std::size_t p = 0; p < npairs; ++p) ++in_start[pair_j[p] + 1];
    for (std::size_t i = 0; i < np; ++i) in_start[i + 1] += in_start[i];
    cfill.assign(in_start.begin(), in_start.end() - 1);
    for (std::size_t p = 0; p < npairs; ++p) in_pairs[cfill[pair_j[p]]++] = static_cast<std::uint32_t>(p);
    x0.resize(np); y0.resize(np); z0.resize(np);
    std::copy(x.begin(), x.end(), x0.begin());
    std::copy(y.begin(), y.end(), y0.begin());
    std::copy(z.begin(), z.end(), z0.begin());
    pending.clear();
    history_pending = false;
    reordered = false;
    built_n = np;
    lists_valid = true;
    ++stats.neighbour_builds;
  }

  // Whether wall w exists and can reach grain i: cheap tests that reject most grains (the far side
  // of the silo, off the plate's level); wall_contact() decides for the others.
  bool wall_may_touch(std::size_t i, int w) const {
    const double px = x[i], py = y[i], pz = z[i], r = rad[i];
    switch (w) {
      case side_wall: {
        const double inner = geo.silo_radius - r;
        return geo.side && !(inner > 0 && px * px + py * py < inner * inner * (1 - 1e-9));
      }
      case bottom_plate: return geo.bottom && std::fabs(pz - geo.bottom_z) < r;
      case orifice_rim: return geo.bottom && geo.orifice_open && std::fabs(pz - geo.bottom_z) < r;
      case lid: return geo.has_lid && geo.lid_z - pz < r;
      default: return false;
    }
  }

  // Nearest wall point of wall w for particle i, a wall that wall_may_touch() admits: overlap, unit
  // normal (wall -> particle), point.
  bool wall_contact(std::size_t i, int w, double& delta, double nrm[3], double q[3]) const {
    const double px = x[i], py = y[i], pz = z[i], r = rad[i];
    switch (w) {
      case side_wall: {
        const double rho = std::sqrt(px * px + py * py);
        delta = rho + r - geo.silo_radius;
        if (delta <= 0 || rho == 0) return false;
        nrm[0] = -px / rho; nrm[1] = -py / rho; nrm[2] = 0;
        q[0] = px / rho * geo.silo_radius; q[1] = py / rho * geo.silo_radius; q[2] = pz;
        return true;
      }
      case bottom_plate: {
        const double rho2 = px * px + py * py;
        if (geo.orifice_open && rho2 < geo.orifice_radius * geo.orifice_radius) return false;
        const double dz = pz - geo.bottom_z;
        delta = r - std::fabs(dz);
        if (delta <= 0) return false;
        nrm[0] = 0; nrm[1] = 0; nrm[2] = dz >= 0 ? 1.0 : -1.0;
        q[0] = px; q[1] = py; q[2] = geo.bottom_z;
        return true;
      }
      case orifice_rim: {
        const double rho = std::sqrt(px * px + py * py);
        if (rho >= geo.orifice_radius) return false;
        // The rim is a circle: contact with its point nearest to the centre.
        if (rho > 0) {
          q[0] = px / rho * geo.orifice_radius; q[1] = py / rho * geo.orifice_radius;
        } else {
          q[0] = geo.orifice_radius; q[1] = 0;
        }
        q[2] = geo.bottom_z;
        const double d[3] = {px - q[0], py - q[1], pz - q[2]};
        const double dist = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        delta = r - dist;
        if (delta <= 0 || dist == 0) return false;
        for (int a = 0; a < 3; ++a) nrm[a] = d[a] / dist;
        return true;
      }
      case lid: {
        delta = r - (geo.lid_z - pz);
        if (delta <= 0) return false;
        nrm[0] = 0; nrm[1] = 0; nrm[2] = -1;
        q[0] = px; q[1] = py; q[2] = geo.lid_z;
        return true;
      }
      default: return false;
    }
  }

  // Moves grain i's plate spring to the rim slot or back when its centre has crossed the rim circle
  // into a contact with the other part (the two are never touched at once: wall_contact()).
  void carry_plate_spring(std::size_t i) {
    const std::size_t plate = i * wall_count + bottom_plate, rim = i * wall_count + orifice_rim;
    if ((wall_delta[plate] == 0) == (wall_delta[rim] == 0)) return;  // neither (or both) in contact
    const bool over_hole = x[i] * x[i] + y[i] * y[i] < geo.orifice_radius * geo.orifice_radius;
    const std::size_t from = over_hole ? plate : rim, to = over_hole ? rim : plate;
    if (wall_delta[from] == 0) return;  // still on the part it touched
    double delta = 0, nrm[3], q[3];
    if (!wall_may_touch(i, over_hole ? orifice_rim : bottom_plate) ||
        !wall_contact(i, over_hole ? orifice_rim : bottom_plate, delta, nrm, q))
      return;  // it left the surface: the spring is dropped as usual
    for (std::size_t a = 0; a < 3; ++a) {
      wall_xi[3 * to + a] = wall_xi[3 * from + a];
      wall_xi[3 * from + a] = 0;
    }
  }

  // The first grain of block t of nt: blocks of consecutive grains whose shares of owned pairs plus
  // grains are the threads' shares of the work (block_share). The results do not depend on them.
  // Shares follow the measured speed of each thread (busy time for its work, both phases): the cores
  // of a shared machine are not equally fast, and a fixed split leaves the faster one waiting.
  void balance_blocks(std::size_t nt) {
    if (nt < 2) return;
    if (block_share.size() != nt + 1) {
      block_share.resize(nt + 1);
      for (std::size_t t = 0; t <= nt; ++t) block_share[t] = static_cast<double>(t) / static_cast<double>(nt);
      return;
    }
    std::vector<double>& speed = balance_speed;
    speed.assign(nt, 0.0);
    double total = 0;
    for (std::size_t t = 0; t < nt; ++t) {
      const ThreadScratch& r = scratch[t];
      const double busy = (r.pairs_done - r.start) + (r.sums_done - r.sums_resume);
      const double share = block_share[t + 1] - block_share[t];
      if (!(busy > 0) || !(share > 0)) return;  // a clock step or an empty block: keep the split
      speed[t] = share / busy;
      total += speed[t];
    }
    // new share in proportion to speed, smoothed over some 10 steps, at least a tenth of an equal one
    double cum = 0;
    const double floor_share = 0.1 / static_cast<double>(nt);
    for (std::size_t t = 0; t < nt; ++t) {
      const double old_share = block_share[t + 1] - block_share[t];
      const double want = std::max(floor_share, speed[t] / total);
      speed[t] = 0.9 * old_share + 0.1 * want;
      cum += speed[t];
    }
    double run = 0;
    for (std::size_t t = 0; t < nt; ++t) {
      run += speed[t] / cum;
      block_share[t + 1] = run;
    }
    block_share[nt] = 1.0;
  }

  std::size_t owner_split(std::size_t t, std::size_t nt) const {
    if (t >= nt) return n();
    if (t == 0) return 0;
    const std::size_t total = own_start[n()] + n();
    const double cum = block_share.size() == nt + 1 ? block_share[t] : static_cast<double>(t) / static_cast<double>(nt);
    const auto target = static_cast<std::size_t>(cum * static_cast<double>(total));
    std::size_t lo = 0, hi = n();  // smallest i with own_start[i] + i >= target
    while (lo < hi) {
      const std::size_t mid = (lo + hi) / 2;
      if (own_start[mid] + mid < target) lo = mid + 1; else hi = mid;
    }
    return lo;
  }

  // kick_after: finish the velocity-Verlet step (second half kick) in the same pass; kick_drift_next:
  // also the first half kick and the drift of the next step (the same operations as kick_drift(),
  // in the same order). Returns whether the two largest displacements since the last build add up to
  // more than the skin (Top2).
  bool compute_forces(bool kick_after = false, bool kick_drift_next = false, bool* below = nullptr) {
    if (!lists_valid) rebuild();
    if (packed_stale()) refresh_packed();
    const double dt = opt.dt;
    const double zout = has_outlet ? outlet_z : -std::numeric_limits<double>::infinity();
    int out = 0;
    Top2 moved;
    double max_impact = stats.max_impact_speed, max_ovl = stats.max_relative_overlap;
    const auto kc_pp = detail::kernel_constants(cc_pp), kc_pw = detail::kernel_constants(cc_pw);
    const double t_start = omp_get_wtime();
    double t_pairs = t_start;
    if (scratch.size() < static_cast<std::size_t>(threads)) scratch.resize(static_cast<std::size_t>(threads));
    int team = 1;
#pragma omp parallel num_threads(threads)
    {
      // Each thread takes a block of grains, the same in both phases: first the pairs they own, then
      // their sums (owner_split: shares of pairs + grains that follow the threads' speeds). Since the
      // grains are in cell order, a thread's pair slots are
      // mostly summed by itself and the grains it moves are mostly the ones it reads next step: only
      // the pairs across a block boundary move between the cores' caches.
      const auto t_id = static_cast<std::size_t>(omp_get_thread_num());
      const auto nt = static_cast<std::size_t>(omp_get_num_threads());
      ThreadScratch& me = scratch[t_id];
      me.start = omp_get_wtime();
      const std::size_t ilo = owner_split(t_id, nt), ihi = owner_split(t_id + 1, nt);
      // Pairs: a cheap distance test first; the pairs that touch are gathered into a batch and go
      // through the branch-free kernel together, their results to the pair's slots (the per-grain
      // sums below add them in a fixed order).
      double my_impact = max_impact, my_ovl = max_ovl;
      // Raw pointers in locals: the byte stores to `touching` may alias anything, and would make the
      // compiler reload every vector's data pointer after each of them.
      detail::PairBatch& bt = me.batch;
      std::uint32_t* const bp = me.pair;
      std::uint8_t* const bfresh = me.fresh;
      const std::uint32_t* const p_j = pair_j.data();
      const PosRad* const pkd = pk.data();
      const Motion* const mkd = mk.data();
      std::uint8_t* const tch = touching.data();
      double* const xid = pxi.data();
      double* const pfd = pf.data();
      double* const pcd = pc.data();
      double* const pdd = pdel.data();
      std::uint32_t* const bown = me.owner;
      // The pairs that touch, in batches: their motion and springs gathered, the kernel, the results
      // to the pair's slots.
      const auto flush = [&](std::size_t k) {
        for (std::size_t q = 0; q < k; ++q) {
          const std::size_t p = bp[q];
          const Motion& mi = mkd[bown[q]];
          const Motion& mj = mkd[p_j[p]];
          bfresh[q] = static_cast<std::uint8_t>(!tch[p]);
          bt.mi[q] = mi.m; bt.mj[q] = mj.m;
          bt.vx[q] = mi.vx - mj.vx; bt.vy[q] = mi.vy - mj.vy; bt.vz[q] = mi.vz - mj.vz;
          bt.wix[q] = mi.wx; bt.wiy[q] = mi.wy; bt.wiz[q] = mi.wz;
          bt.wjx[q] = mj.wx; bt.wjy[q] = mj.wy; bt.wjz[q] = mj.wz;
          bt.xix[q] = xid[3 * p]; bt.xiy[q] = xid[3 * p + 1]; bt.xiz[q] = xid[3 * p + 2];
        }
        detail::hertz_mindlin_batch(kc_pp, dt, bt, k);
        for (std::size_t q = 0; q < k; ++q) {
          const std::size_t p = bp[q];
          if (bfresh[q]) my_impact = std::max(my_impact, -bt.vn[q]);
          my_ovl = std::max(my_ovl, bt.ovl[q]);
          tch[p] = 1;
          xid[3 * p] = bt.xix[q]; xid[3 * p + 1] = bt.xiy[q]; xid[3 * p + 2] = bt.xiz[q];
          pfd[3 * p] = bt.fx[q]; pfd[3 * p + 1] = bt.fy[q]; pfd[3 * p + 2] = bt.fz[q];
          pcd[3 * p] = bt.cx[q]; pcd[3 * p + 1] = bt.cy[q]; pcd[3 * p + 2] = bt.cz[q];
          pdd[p] = bt.delta[q];
        }
      };
      // The distance test, owner by owner: every pair is written to the next batch slot, which only
      // a touching pair keeps (k += now), so no branch on the test, which goes either way at random;
      // only the touching ones are gathered further.
      std::size_t k = 0;
      for (std::size_t i = ilo; i < ihi; ++i) {
        const PosRad pi = pkd[i];
        const std::uint32_t pend = own_start[i + 1];
        for (std::uint32_t p = own_start[i]; p < pend; ++p) {
          const PosRad pj = pkd[p_j[p]];
          const double d0 = pi.x - pj.x, d1 = pi.y - pj.y, d2 = pi.z - pj.z;
          const double r2 = d0 * d0 + d1 * d1 + d2 * d2;
          const double rs = pi.r + pj.r;
          const int now = r2 < rs * rs;
          if (tch[p] > now) {  // separation, rare
            tch[p] = 0;
            xid[3 * p] = xid[3 * p + 1] = xid[3 * p + 2] = 0;  // the spring is zeroed at separation
            pfd[3 * p] = pfd[3 * p + 1] = pfd[3 * p + 2] = 0;
            pcd[3 * p] = pcd[3 * p + 1] = pcd[3 * p + 2] = 0;
            pdd[p] = 0;
          }
          bp[k] = p;
          bown[k] = static_cast<std::uint32_t>(i);
          bt.dx[k] = d0; bt.dy[k] = d1; bt.dz[k] = d2; bt.r2[k] = r2;
          bt.ri[k] = pi.r; bt.rj[k] = pj.r;
          k += static_cast<std::size_t>(now);
          if (k == detail::PairBatch::size) {
            flush(k);
            k = 0;
          }
        }
      }
      flush(k);
      me.pairs_done = omp_get_wtime();
#pragma omp barrier
      // Per particle: gravity, its own pair slots and its incoming ones, each in list order, then
      // the walls.
#pragma omp master
      {
        t_pairs = omp_get_wtime();
        team = omp_get_num_threads();
      }
      me.sums_resume = omp_get_wtime();
      int my_out = 0;
      Top2 my_moved;
      for (std::size_t i = ilo; i < ihi; ++i) {
        double f[3] = {m[i] * opt.gravity[0], m[i] * opt.gravity[1], m[i] * opt.gravity[2]};
        double t[3] = {0, 0, 0};
        // No test of `touching`: the slots of the pairs apart hold zeros (force, n x F_t, overlap),
        // and adding them changes no sum (x - 0 = x; x + 0 = x, the sums never being -0).
        for (std::uint32_t p = own_start[i]; p < own_start[i + 1]; ++p) {
          const double c = rad[i] - 0.5 * pdel[p];
          for (std::size_t a = 0; a < 3; ++a) {
            f[a] += pf[3 * p + a];
            t[a] -= c * pc[3 * p + a];
          }
        }
        for (std::uint32_t q = in_start[i]; q < in_start[i + 1]; ++q) {
          const std::uint32_t p = in_pairs[q];
          const double c = rad[i] - 0.5 * pdel[p];
          for (int a = 0; a < 3; ++a) {
            f[a] -= pf[3 * p + static_cast<std::uint32_t>(a)];
            t[a] -= c * pc[3 * p + static_cast<std::uint32_t>(a)];
          }
        }
        // The plate and its rim are one surface, as LIGGGHTS keeps one history across the elements
        // of the plate mesh: a grain whose centre crosses the rim circle while in contact takes its
        // spring along (the normal is continuous there, so nothing else changes).
        if (geo.orifice_open) carry_plate_spring(i);
        // Most grains are far from every wall, and the others near one or two.
        for (int w = 0; w < wall_count; ++w) {
          const std::size_t slot = i * wall_count + static_cast<std::size_t>(w);
          const bool near = wall_may_touch(i, w);
          if (!near && wall_delta[slot] == 0) continue;
          double* xi = &wall_xi[3 * slot];
          double* fw = &wall_f[3 * slot];
          double delta = 0, nrm[3], q[3];
          if (!near || !wall_contact(i, w, delta, nrm, q)) {
            // A slot holds a spring only while in contact (wall_delta > 0).
            if (wall_delta[slot] != 0) {
              xi[0] = xi[1] = xi[2] = 0;
              fw[0] = fw[1] = fw[2] = 0;
              wall_delta[slot] = 0;
            }
            continue;
          }
          const double c = rad[i] - 0.5 * delta;
          const double vrel[3] = {vx[i], vy[i], vz[i]};
          const double wr[3] = {c * wx[i], c * wy[i], c * wz[i]};
          const auto res = detail::hertz_mindlin(kc_pw, rad[i], m[i], delta, nrm, vrel, wr, dt, xi);
          if (wall_delta[slot] == 0) my_impact = std::max(my_impact, -res.normal_speed);
          my_ovl = std::max(my_ovl, delta / rad[i]);
          for (int a = 0; a < 3; ++a) {
            fw[a] = res.force[a];
            wall_n[3 * slot + static_cast<std::size_t>(a)] = nrm[a];
            f[a] += res.force[a];
            t[a] -= c * res.n_cross_ft[a];
          }
          wall_delta[slot] = delta;
        }
        fx[i] = f[0]; fy[i] = f[1]; fz[i] = f[2];
        tx[i] = t[0]; ty[i] = t[1]; tz[i] = t[2];
        if (kick_after) {
          const double a = kick_lin[i], b = kick_rot[i];
          vx[i] += a * f[0]; vy[i] += a * f[1]; vz[i] += a * f[2];
          wx[i] += b * t[0]; wy[i] += b * t[1]; wz[i] += b * t[2];
          if (kick_drift_next) {
            vx[i] += a * f[0]; vy[i] += a * f[1]; vz[i] += a * f[2];
            wx[i] += b * t[0]; wy[i] += b * t[1]; wz[i] += b * t[2];
            x[i] += dt * vx[i]; y[i] += dt * vy[i]; z[i] += dt * vz[i];
            const double dx = x[i] - x0[i], dy = y[i] - y0[i], dz = z[i] - z0[i];
            if (z[i] < zout) my_out = 1;
            else my_moved.add(dx * dx + dy * dy + dz * dz);
          }
          store_packed(i);
        }
      }
      me.max_impact = my_impact;
      me.max_ovl = my_ovl;
      me.out = my_out;
      me.moved = my_moved;
      me.sums_done = omp_get_wtime();
    }
    const double t_end = omp_get_wtime();
    for (std::size_t k = 0; k < static_cast<std::size_t>(team); ++k) {
      const ThreadScratch& r = scratch[k];
      prof.pair_wait_seconds += (t_pairs - r.pairs_done) / team;
      prof.sum_wait_seconds += (t_end - r.sums_done) / team;
      max_impact = std::max(max_impact, r.max_impact);
      max_ovl = std::max(max_ovl, r.max_ovl);
      out = std::max(out, r.out);
      moved.add(r.moved.a);
      moved.add(r.moved.b);
    }
    balance_blocks(static_cast<std::size_t>(team));
    prof.pair_seconds += t_pairs - t_start;
    prof.sum_seconds += t_end - t_pairs;
    stats.max_impact_speed = max_impact;
    stats.max_relative_overlap = max_ovl;
    forces_valid = true;
    if (below) *below = out != 0;
    return moved.exceeds(skin);
  }

  Removed remove_where(double zcut, bool below);

  // First half kick and drift in one pass; returns whether the two largest displacements since the
  // last build add up to more than the skin (`below`: whether one is below the outlet; those do not count as moved).
  bool kick_drift(double dt, bool& below) {
    const auto sn = static_cast<std::int64_t>(n());
    const double zout = has_outlet ? outlet_z : -std::numeric_limits<double>::infinity();
    int out = 0;
    Top2 moved;
    if (packed_stale()) refresh_packed();
#pragma omp parallel for schedule(static) reduction(max : out) reduction(top2 : moved) num_threads(threads)
    for (std::int64_t ii = 0; ii < sn; ++ii) {
      const auto i = static_cast<std::size_t>(ii);
      const double a = kick_lin[i];
      vx[i] += a * fx[i]; vy[i] += a * fy[i]; vz[i] += a * fz[i];
      const double b = kick_rot[i];
      wx[i] += b * tx[i]; wy[i] += b * ty[i]; wz[i] += b * tz[i];
      x[i] += dt * vx[i]; y[i] += dt * vy[i]; z[i] += dt * vz[i];
      store_packed(i);
      if (z[i] < zout) {
        out = 1;
      } else if (lists_valid) {
        const double dx = x[i] - x0[i], dy = y[i] - y0[i], dz = z[i] - z0[i];
        moved.add(dx * dx + dy * dy + dz * dz);
      }
    }
    below = out != 0;
    return moved.exceeds(skin) || !lists_valid;
  }

  // After a drift: the outlet, then the lists if a grain moved too far.
  void after_drift(bool moved, bool below) {
    const double t1 = omp_get_wtime();
    if (below) {
      const auto r = remove_where(outlet_z, true);
      outflow.count += r.count;
      outflow.mass += r.mass;
    }
    if (moved || !lists_valid) rebuild();
    prof.rebuild_seconds += omp_get_wtime() - t1;
  }
};

Dem::Dem(const DemOptions& options, const Geometry& geometry) : impl_(std::make_unique<Impl>()) {
  if (auto e = options.validate()) throw ConfigError("dem: " + *e);
  if (auto e = geometry.validate()) throw ConfigError("dem geometry: " + *e);
  impl_->opt = options;
  impl_->geo = geometry;
  impl_->cc_pp = contact_constants(options.particle, options.particle, options.restitution, options.friction);
  impl_->cc_pw = contact_constants(options.particle, options.wall, options.wall_restitution,
                                   options.wall_friction);
  impl_->set_threads();
}
Dem::Dem(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Dem::~Dem() = default;

std::uint64_t Dem::add_particle(const std::array<double, 3>& position, double radius,
                                const std::array<double, 3>& velocity,
                                const std::array<double, 3>& angular_velocity) {
  if (!(radius > 0)) throw ConfigError("dem: particle radius must be positive");
  auto& d = *impl_;
  if (d.next_id >= (1ull << 32)) throw ConfigError("dem: too many particles");
  const double mass = d.opt.density * 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
  d.x.push_back(position[0]); d.y.push_back(position[1]); d.z.push_back(position[2]);
  d.vx.push_back(velocity[0]); d.vy.push_back(velocity[1]); d.vz.push_back(velocity[2]);
  d.wx.push_back(angular_velocity[0]); d.wy.push_back(angular_velocity[1]); d.wz.push_back(angular_velocity[2]);
  // Until the next force evaluation a new grain feels gravity only (it is placed without overlap).
  d.fx.push_back(mass * d.opt.gravity[0]); d.fy.push_back(mass * d.opt.gravity[1]);
  d.fz.push_back(mass * d.opt.gravity[2]);
  d.tx.push_back(0); d.ty.push_back(0); d.tz.push_back(0);
  d.rad.push_back(radius);
  d.m.push_back(mass);
  d.ids.push_back(d.next_id);
  d.wall_xi.resize(d.wall_xi.size() + 3 * wall_count, 0.0);
  d.wall_f.resize(d.wall_f.size() + 3 * wall_count, 0.0);
  d.wall_n.resize(d.wall_n.size() + 3 * wall_count, 0.0);
  d.wall_delta.resize(d.wall_delta.size() + wall_count, 0.0);
  if (d.reordered) d.prev_of.push_back(Impl::kNone);
  d.lists_valid = false;
  d.packed_fresh = false;
  if (d.skin == 0) d.skin = d.opt.skin > 0 ? d.opt.skin : 0.4 * radius;
  return d.next_id++;
}

void Dem::step(std::int64_t steps) {
  auto& d = *impl_;
  if (!d.forces_valid) d.compute_forces();
  if (steps <= 0) return;
  const double t0 = omp_get_wtime();
  bool below = false;
  bool moved = d.kick_drift(d.opt.dt, below);
  d.prof.integrate_seconds += omp_get_wtime() - t0;
  for (std::int64_t s = 0; s < steps; ++s) {
    if (moved || below) d.after_drift(moved, below);
    // The second half kick of this step, and the first one and the drift of the next.
    moved = d.compute_forces(true, s + 1 < steps, &below);
    ++d.steps;
    d.time = static_cast<double>(d.steps) * d.opt.dt;
  }
}

void Dem::set_outlet(std::optional<double> z) {
  impl_->has_outlet = z.has_value();
  impl_->outlet_z = z.value_or(0.0);
}
Dem::Removed Dem::take_outflow() { return std::exchange(impl_->outflow, Removed{}); }

Dem::Removed Dem::remove_below(double zcut) { return impl_->remove_where(zcut, true); }
Dem::Removed Dem::remove_above(double zcut) { return impl_->remove_where(zcut, false); }

Dem::Removed Dem::Impl::remove_where(double zcut, bool below) {
  auto& d = *this;
  Removed r;
  std::vector<std::uint32_t>& keep = d.order_buf;
  keep.clear();
  for (std::size_t i = 0; i < d.n(); ++i) {
    if (below ? d.z[i] < zcut : d.z[i] > zcut) {
      ++r.count;
      r.mass += d.m[i];
    } else {
      keep.push_back(static_cast<std::uint32_t>(i));
    }
  }
  if (r.count == 0) return r;
  if (!d.lists_valid || d.history_pending) {
    d.reorder(keep);
    d.lists_valid = false;
    return r;
  }
  // The lists stay valid for the grains that are left (their displacements since the build are
  // unchanged): drop the pairs of the removed grains instead of rebuilding.
  const std::size_t n_old = d.n();
  std::vector<std::uint32_t>& now = d.cfill;
  now.assign(n_old, kNone);
  for (std::size_t k = 0; k < keep.size(); ++k) now[keep[k]] = static_cast<std::uint32_t>(k);
  std::size_t w = 0;
  for (std::size_t a = 0; a < n_old; ++a) {
    const std::uint32_t lo = d.own_start[a], hi = d.own_start[a + 1];
    if (now[a] != kNone) d.own_start[now[a]] = static_cast<std::uint32_t>(w);
    if (now[a] == kNone) continue;
    for (std::uint32_t p = lo; p < hi; ++p) {
      if (now[d.pair_j[p]] == kNone) continue;
      d.pair_i[w] = now[a];
      d.pair_j[w] = now[d.pair_j[p]];
      for (std::size_t c = 0; c < 3; ++c) {
        d.pxi[3 * w + c] = d.pxi[3 * p + c];
        d.pf[3 * w + c] = d.pf[3 * p + c];
        d.pc[3 * w + c] = d.pc[3 * p + c];
      }
      d.pdel[w] = d.pdel[p];
      d.touching[w] = d.touching[p];
      ++w;
    }
  }
  const std::size_t np = keep.size();
  d.own_start[np] = static_cast<std::uint32_t>(w);
  d.own_start.resize(np + 1);
  for (auto* v : {&d.pair_i, &d.pair_j}) v->resize(w);
  for (auto* v : {&d.pxi, &d.pf, &d.pc}) v->resize(3 * w);
  d.pdel.resize(w);
  d.touching.resize(w);
  d.reorder(keep);
  d.reordered = false;  // the lists are in the new indices
  d.built_n = np;
  for (auto* v : {&d.x0, &d.y0, &d.z0}) permute(*v, keep, 1);
  d.in_start.assign(np + 1, 0);
  for (std::size_t p = 0; p < w; ++p) ++d.in_start[d.pair_j[p] + 1];
  for (std::size_t i = 0; i < np; ++i) d.in_start[i + 1] += d.in_start[i];
  d.in_pairs.resize(w);
  d.cfill.assign(d.in_start.begin(), d.in_start.end() - 1);
  for (std::size_t p = 0; p < w; ++p) d.in_pairs[d.cfill[d.pair_j[p]]++] = static_cast<std::uint32_t>(p);
  return r;
}

std::size_t Dem::size() const { return impl_->n(); }
double Dem::time() const { return impl_->time; }
std::int64_t Dem::steps_done() const { return impl_->steps; }
const DemOptions& Dem::options() const { return impl_->opt; }
const Geometry& Dem::geometry() const { return impl_->geo; }
const DemStats& Dem::stats() const { return impl_->stats; }
void Dem::reset_phase_stats() {
  impl_->stats.max_impact_speed = 0;
  impl_->stats.max_relative_overlap = 0;
  impl_->prof = DemProfile{};
}
const DemProfile& Dem::profile() const { return impl_->prof; }
std::array<double, 3> Dem::position(std::size_t i) const { return {impl_->x[i], impl_->y[i], impl_->z[i]}; }
std::array<double, 3> Dem::velocity(std::size_t i) const { return {impl_->vx[i], impl_->vy[i], impl_->vz[i]}; }
std::array<double, 3> Dem::angular_velocity(std::size_t i) const {
  return {impl_->wx[i], impl_->wy[i], impl_->wz[i]};
}
double Dem::radius(std::size_t i) const { return impl_->rad[i]; }
double Dem::mass(std::size_t i) const { return impl_->m[i]; }
std::uint64_t Dem::id(std::size_t i) const { return impl_->ids[i]; }
void Dem::set_velocity(std::size_t i, const std::array<double, 3>& v) {
  impl_->vx[i] = v[0]; impl_->vy[i] = v[1]; impl_->vz[i] = v[2];
  impl_->packed_fresh = false;
}
void Dem::set_angular_velocity(std::size_t i, const std::array<double, 3>& w) {
  impl_->wx[i] = w[0]; impl_->wy[i] = w[1]; impl_->wz[i] = w[2];
  impl_->packed_fresh = false;
}
void Dem::set_friction(double mu) {
  impl_->opt.friction = mu;
  impl_->cc_pp = contact_constants(impl_->opt.particle, impl_->opt.particle, impl_->opt.restitution, mu);
}
void Dem::set_skin(double skin) {
  if (!(skin > 0)) throw ConfigError("dem: skin must be positive");
  impl_->opt.skin = skin;
  impl_->skin = skin;
  // the same contacts in new lists (the forces of the last evaluation stay valid)
  if (impl_->lists_valid) impl_->rebuild();
}
double Dem::skin() const { return impl_->skin > 0 ? impl_->skin : impl_->opt.skin; }
void Dem::set_threads(int threads) {
  if (threads < 0) throw ConfigError("dem: threads must be >= 0");
  impl_->opt.threads = threads;
  impl_->set_threads();
}
void Dem::set_orifice_radius(double radius) {
  if (!(radius >= 0) || (impl_->geo.side && radius >= impl_->geo.silo_radius))
    throw ConfigError("dem: the orifice radius must lie in [0, R_silo)");
  impl_->geo.orifice_radius = radius;
}
void Dem::set_orifice_open(bool open) { impl_->geo.orifice_open = open; }
void Dem::set_gravity(const std::array<double, 3>& g) { impl_->opt.gravity = g; impl_->forces_valid = false; }
void Dem::set_contact_parameters(const DemOptions& c) {
  auto o = impl_->opt;
  o.particle = c.particle;
  o.wall = c.wall;
  o.restitution = c.restitution;
  o.friction = c.friction;
  o.wall_restitution = c.wall_restitution;
  o.wall_friction = c.wall_friction;
  o.dt = c.dt;
  if (auto e = o.validate()) throw ConfigError("dem: " + *e);
  impl_->opt = o;
  impl_->cc_pp = contact_constants(o.particle, o.particle, o.restitution, o.friction);
  impl_->cc_pw = contact_constants(o.particle, o.wall, o.wall_restitution, o.wall_friction);
  impl_->forces_valid = false;  // the stored forces are of the old stiffness
}

double Dem::kinetic_energy() const {
  const auto& d = *impl_;
  double e = 0;
  for (std::size_t i = 0; i < d.n(); ++i) {
    e += 0.5 * d.m[i] * (d.vx[i] * d.vx[i] + d.vy[i] * d.vy[i] + d.vz[i] * d.vz[i]);
    e += 0.5 * 0.4 * d.m[i] * d.rad[i] * d.rad[i] * (d.wx[i] * d.wx[i] + d.wy[i] * d.wy[i] + d.wz[i] * d.wz[i]);
  }
  return e;
}
double Dem::potential_energy() const {
  const auto& d = *impl_;
  double e = 0;
  for (std::size_t i = 0; i < d.n(); ++i)
    e -= d.m[i] * (d.opt.gravity[0] * d.x[i] + d.opt.gravity[1] * d.y[i] + d.opt.gravity[2] * d.z[i]);
  return e;
}
double Dem::max_speed() const {
  const auto& d = *impl_;
  double v2 = 0;
  for (std::size_t i = 0; i < d.n(); ++i)
    v2 = std::max(v2, d.vx[i] * d.vx[i] + d.vy[i] * d.vy[i] + d.vz[i] * d.vz[i]);
  return std::sqrt(v2);
}

std::array<double, 3> Dem::wall_force(Wall w) const {
  const auto& d = *impl_;
  std::array<double, 3> f{0, 0, 0};
  for (std::size_t i = 0; i < d.n(); ++i)
    for (std::size_t a = 0; a < 3; ++a) f[a] -= d.wall_f[3 * (i * wall_count + static_cast<std::size_t>(w)) + a];
  return f;
}
double Dem::basal_force() const {
  return -(wall_force(bottom_plate)[2] + wall_force(orifice_rim)[2]);
}

std::size_t Dem::contact_count() const {
  const auto& d = *impl_;
  std::size_t c = 0;
  for (auto t : d.touching) c += t;
  for (double v : d.wall_delta) c += v > 0;
  return c;
}

std::vector<ContactRecord> Dem::contacts() const {
  const auto& d = *impl_;
  std::vector<ContactRecord> out;
  if (!d.lists_valid)
    throw NumericalError("dem: contacts are known only after a step (grains were added or removed since)");
  for (std::size_t p = 0; p < d.pair_i.size(); ++p) {
      if (!d.touching[p]) continue;
      const std::size_t i = d.pair_i[p], j = d.pair_j[p];
      ContactRecord c;
      c.i = static_cast<std::int64_t>(i);
      c.j = static_cast<std::int64_t>(j);
      c.branch = {d.x[i] - d.x[j], d.y[i] - d.y[j], d.z[i] - d.z[j]};
      const double dist = std::sqrt(c.branch[0] * c.branch[0] + c.branch[1] * c.branch[1] + c.branch[2] * c.branch[2]);
      const double lever = (d.rad[i] - 0.5 * d.pdel[p]) / dist;
      c.point = {d.x[i] - lever * c.branch[0], d.y[i] - lever * c.branch[1], d.z[i] - lever * c.branch[2]};
      c.force = {d.pf[3 * p], d.pf[3 * p + 1], d.pf[3 * p + 2]};
      c.overlap = d.pdel[p];
      out.push_back(c);
    }
  for (std::size_t i = 0; i < d.n(); ++i)
    for (int w = 0; w < wall_count; ++w) {
      const std::size_t slot = i * wall_count + static_cast<std::size_t>(w);
      if (d.wall_delta[slot] <= 0) continue;
      // From the state of the last force evaluation (the geometry may have changed since).
      const double* nrm = &d.wall_n[3 * slot];
      const double lever = d.rad[i] - d.wall_delta[slot];
      ContactRecord c;
      c.i = static_cast<std::int64_t>(i);
      c.j = -(w + 1);
      c.point = {d.x[i] - lever * nrm[0], d.y[i] - lever * nrm[1], d.z[i] - lever * nrm[2]};
      c.branch = {lever * nrm[0], lever * nrm[1], lever * nrm[2]};
      c.force = {d.wall_f[3 * slot], d.wall_f[3 * slot + 1], d.wall_f[3 * slot + 2]};
      c.overlap = d.wall_delta[slot];
      out.push_back(c);
    }
  return out;
}

// ---- checkpoint -----------------------------------------------------------------------------
using detail::get;
using detail::get_vec;
using detail::put;
using detail::put_vec;

void Dem::save(std::ostream& o) const {
  const auto& d = *impl_;
  put(o, magic);
  put(o, d.opt.particle); put(o, d.opt.wall); put(o, d.opt.density); put(o, d.opt.restitution);
  put(o, d.opt.friction); put(o, d.opt.wall_restitution); put(o, d.opt.wall_friction);
  put(o, d.opt.gravity); put(o, d.opt.dt); put(o, d.opt.skin); put(o, d.opt.threads);
  put(o, d.opt.resort_every);
  put(o, d.geo.side); put(o, d.geo.silo_radius); put(o, d.geo.bottom); put(o, d.geo.bottom_z);
  put(o, d.geo.orifice_radius); put(o, d.geo.orifice_open); put(o, d.geo.has_lid); put(o, d.geo.lid_z);
  put(o, d.stats); put(o, d.time); put(o, d.steps); put(o, d.next_id); put(o, d.skin);
  for (const auto* v : {&d.x, &d.y, &d.z, &d.vx, &d.vy, &d.vz, &d.wx, &d.wy, &d.wz, &d.fx, &d.fy, &d.fz,
                        &d.tx, &d.ty, &d.tz, &d.rad, &d.m, &d.x0, &d.y0, &d.z0, &d.wall_xi, &d.wall_f, &d.wall_n,
                        &d.wall_delta, &d.pxi, &d.pf, &d.pc, &d.pdel})
    put_vec(o, *v);
  put_vec(o, d.ids);
  for (const auto* v : {&d.pair_i, &d.pair_j, &d.own_start, &d.in_start, &d.in_pairs}) put_vec(o, *v);
  put_vec(o, d.touching);
  // Between a removal and the next build the history goes out keyed by ids (as a loaded one).
  const bool keyed = !d.lists_valid || d.history_pending;
  put(o, d.lists_valid); put(o, d.forces_valid); put(o, keyed);
  put_vec(o, keyed ? d.keyed_history() : std::vector<HistoryEntry>{});
  put(o, d.builds_since_resort);
  put(o, magic);
  if (!o) throw FormatError("dem checkpoint: write failed");
}

std::unique_ptr<Dem> Dem::load(std::istream& in) {
  auto d = std::make_unique<Impl>();
  std::uint64_t mg = 0;
  get(in, mg);
  if (mg != magic) throw FormatError("dem checkpoint: not a silo DEM checkpoint");
  get(in, d->opt.particle); get(in, d->opt.wall); get(in, d->opt.density); get(in, d->opt.restitution);
  get(in, d->opt.friction); get(in, d->opt.wall_restitution); get(in, d->opt.wall_friction);
  get(in, d->opt.gravity); get(in, d->opt.dt); get(in, d->opt.skin); get(in, d->opt.threads);
  get(in, d->opt.resort_every);
  get(in, d->geo.side); get(in, d->geo.silo_radius); get(in, d->geo.bottom); get(in, d->geo.bottom_z);
  get(in, d->geo.orifice_radius); get(in, d->geo.orifice_open); get(in, d->geo.has_lid); get(in, d->geo.lid_z);
  get(in, d->stats); get(in, d->time); get(in, d->steps); get(in, d->next_id); get(in, d->skin);
  for (auto* v : {&d->x, &d->y, &d->z, &d->vx, &d->vy, &d->vz, &d->wx, &d->wy, &d->wz, &d->fx, &d->fy, &d->fz,
                  &d->tx, &d->ty, &d->tz, &d->rad, &d->m, &d->x0, &d->y0, &d->z0, &d->wall_xi, &d->wall_f, &d->wall_n,
                  &d->wall_delta, &d->pxi, &d->pf, &d->pc, &d->pdel})
    get_vec(in, *v);
  get_vec(in, d->ids);
  for (auto* v : {&d->pair_i, &d->pair_j, &d->own_start, &d->in_start, &d->in_pairs}) get_vec(in, *v);
  get_vec(in, d->touching);
  get(in, d->lists_valid); get(in, d->forces_valid); get(in, d->history_pending);
  get_vec(in, d->pending);
  get(in, d->builds_since_resort);
  get(in, mg);
  if (mg != magic) throw FormatError("dem checkpoint: corrupt trailer");
  const std::size_t n = d->rad.size();
  const std::size_t np = d->pair_i.size();
  bool sizes = d->ids.size() == n && d->wall_delta.size() == n * wall_count && d->pair_j.size() == np &&
               d->pdel.size() == np && d->touching.size() == np && d->in_pairs.size() == np;
  for (const auto* v : {&d->x, &d->y, &d->z, &d->vx, &d->vy, &d->vz, &d->wx, &d->wy, &d->wz, &d->fx, &d->fy,
                        &d->fz, &d->tx, &d->ty, &d->tz, &d->m})
    sizes = sizes && v->size() == n;
  for (const auto* v : {&d->wall_xi, &d->wall_f, &d->wall_n}) sizes = sizes && v->size() == 3 * wall_count * n;
  for (const auto* v : {&d->pxi, &d->pf, &d->pc}) sizes = sizes && v->size() == 3 * np;
  if (!sizes) throw FormatError("dem checkpoint: inconsistent array sizes");
  // The lists index the arrays without bounds checks (the force loop, the next build's history).
  {
    bool ok = true;
    if (!d->own_start.empty()) {
      const std::size_t rows = d->own_start.size() - 1;
      ok = ok && d->in_start.size() == rows + 1 && d->own_start[0] == 0 && d->in_start[0] == 0 &&
           d->own_start[rows] == np && d->in_start[rows] == np && (!d->lists_valid || rows == n) &&
           (d->x0.size() >= rows && d->y0.size() >= rows && d->z0.size() >= rows);
      for (std::size_t r = 0; ok && r < rows; ++r)
        ok = d->own_start[r] <= d->own_start[r + 1] && d->in_start[r] <= d->in_start[r + 1];
      for (std::size_t p = 0; ok && p < np; ++p)
        ok = d->pair_i[p] < rows && d->pair_j[p] < rows && d->in_pairs[p] < np;
    } else {
      ok = ok && np == 0 && !d->lists_valid;
    }
    if (!ok) throw FormatError("dem checkpoint: inconsistent neighbour lists");
  }
  if (auto e = d->opt.validate()) throw FormatError("dem checkpoint: " + *e);
  d->cc_pp = contact_constants(d->opt.particle, d->opt.particle, d->opt.restitution, d->opt.friction);
  d->cc_pw = contact_constants(d->opt.particle, d->opt.wall, d->opt.wall_restitution, d->opt.wall_friction);
  d->built_n = d->own_start.empty() ? 0 : d->own_start.size() - 1;
  d->set_threads();
  return std::unique_ptr<Dem>(new Dem(std::move(d)));
}

}  // namespace silo::simulation
