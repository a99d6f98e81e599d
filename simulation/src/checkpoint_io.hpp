#pragma once
// Raw binary I/O of checkpoints: the bytes of doubles and integers as they are in memory, so that a
// restart sees exactly the numbers the interrupted run had. Checkpoints are for the same build on
// the same machine, not an exchange format.
#include <algorithm>
#include <cstdint>
#include <istream>
#include <ostream>
#include <vector>

#include "silo/core/error.hpp"
#include "silo/core/results.hpp"

namespace silo::simulation::detail {

template <class T>
void put(std::ostream& o, const T& v) {
  o.write(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <class T>
void put_vec(std::ostream& o, const std::vector<T>& v) {
  put<std::uint64_t>(o, v.size());
  o.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(T)));
}
template <class T>
void get(std::istream& in, T& v) {
  in.read(reinterpret_cast<char*>(&v), sizeof(T));
  if (!in) throw FormatError("checkpoint truncated");
}
template <class T>
void get_vec(std::istream& in, std::vector<T>& v) {
  std::uint64_t n = 0;
  get(in, n);
  if (n > (1ull << 34) / sizeof(T)) throw FormatError("checkpoint: corrupt array length");
  // In pieces of at most 1 MB: a damaged length fails at the end of the stream instead of first
  // allocating (and zeroing) gigabytes.
  v.clear();
  std::uint64_t done = 0;
  const std::uint64_t piece = (1u << 20) / sizeof(T) + 1;
  while (done < n) {
    const std::uint64_t k = std::min<std::uint64_t>(piece, n - done);
    if (v.capacity() < done + k) v.reserve(std::max<std::uint64_t>(2 * v.capacity(), done + k));
    v.resize(done + k);
    in.read(reinterpret_cast<char*>(v.data() + done), static_cast<std::streamsize>(k * sizeof(T)));
    if (!in) throw FormatError("checkpoint truncated");
    done += k;
  }
}

inline void put_snapshot(std::ostream& o, const results::Snapshot& s) {
  put(o, s.time);
  put(o, s.step);
  put(o, s.fill_height);
  put_vec(o, s.id);
  for (const auto* v : {&s.position, &s.velocity, &s.angular_velocity, &s.radius, &s.mass, &s.contact_force,
                        &s.branch_vector, &s.contact_point, &s.contact_overlap})
    put_vec(o, *v);
  put_vec(o, s.contact_i);
  put_vec(o, s.contact_j);
}
inline void get_snapshot(std::istream& in, results::Snapshot& s) {
  get(in, s.time);
  get(in, s.step);
  get(in, s.fill_height);
  get_vec(in, s.id);
  for (auto* v : {&s.position, &s.velocity, &s.angular_velocity, &s.radius, &s.mass, &s.contact_force, &s.branch_vector,
                  &s.contact_point, &s.contact_overlap})
    get_vec(in, *v);
  get_vec(in, s.contact_i);
  get_vec(in, s.contact_j);
}

}  // namespace silo::simulation::detail
