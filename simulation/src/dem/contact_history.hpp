#pragma once
// The state of each particle pair in the neighbour list (its tangential spring and the results of
// the last force evaluation), and how the springs follow the pairs across a rebuild of the lists:
// by the grains' indices at the last build, or by their ids after a checkpoint was loaded.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "neighbour_list.hpp"

namespace silo::simulation::detail {

// What the force pass leaves of a pair for the per-grain sums, in one cache line: both partners read
// it (the owner in row order, the other grain through its incoming pairs), one line per read.
struct alignas(64) PairResult {
  double force[3];       // on the owner
  double n_cross_ft[3];  // n x F_t (the torque on each partner is -(R - delta/2) n x F_t)
  double overlap;        // delta
  double pad;
};

// Per pair of the list: its tangential spring, the last results, whether it touches.
struct PairSlots {
  std::vector<double> xi;  // 3: the tangential spring, oriented from the owner
  std::vector<PairResult> result;
  std::vector<std::uint8_t> touching;

  std::size_t size() const { return touching.size(); }
  void resize(std::size_t pairs) {
    xi.resize(3 * pairs);
    result.resize(pairs);
    touching.resize(pairs);
  }
  void move(std::size_t from, std::size_t to) {
    for (std::size_t c = 0; c < 3; ++c) xi[3 * to + c] = xi[3 * from + c];
    result[to] = result[from];
    touching[to] = touching[from];
  }
  void swap(PairSlots& o) {
    xi.swap(o.xi);
    result.swap(o.result);
    touching.swap(o.touching);
  }
};

// A spring keyed by the grains' ids: (min id << 32) | max id, oriented from the smaller id.
struct HistoryEntry {
  std::uint64_t key;
  double xi[3];
};
inline std::uint64_t pair_key(std::uint64_t a, std::uint64_t b) { return a < b ? (a << 32) | b : (b << 32) | a; }

class ContactHistory {
 public:
  static constexpr std::uint32_t none = NeighbourList::none;

  // Between builds the grains may be re-ordered (re-sort, removal) or added: prev_of maps today's
  // index to the index at the last build (none: added since). Without a re-order indices below
  // built_n are unchanged.
  bool reordered = false;
  std::vector<std::uint32_t> prev_of;
  std::size_t built_n = 0;
  // A loaded checkpoint's springs, until the next build.
  bool pending = false;
  std::vector<HistoryEntry> keyed;

  std::uint32_t index_at_build(std::size_t i) const {
    return reordered ? prev_of[i] : (i < built_n ? static_cast<std::uint32_t>(i) : none);
  }
  void added_grain() {
    if (reordered) prev_of.push_back(none);
  }
  // The grains become order[0], order[1], ... (n of them now).
  void reordering(const std::vector<std::uint32_t>& order, std::size_t n);

  // Rebuild: before the new list is built, its old lists and slots are kept aside ...
  void begin_rebuild(NeighbourList& list, PairSlots& slots);
  // ... and after it, the slots of the new list: zero, with the springs of the pairs that touched.
  void carry(const NeighbourList& list, PairSlots& slots, const std::vector<std::uint64_t>& ids, int threads);
  // The lists are in today's indices (a build or a compaction of n grains).
  void built(std::size_t n) {
    keyed.clear();
    pending = false;
    reordered = false;
    built_n = n;
  }

  // The touching pairs of the last build as an id-keyed list, sorted (checkpoints between a
  // removal and the next build).
  std::vector<HistoryEntry> keyed_history(const NeighbourList& list, const PairSlots& slots,
                                          const std::vector<std::uint64_t>& ids) const;

 private:
  std::vector<std::uint32_t> old_own_start_, old_pair_j_;
  PairSlots old_;
};

}  // namespace silo::simulation::detail
