#pragma once
// Reading untrusted results files: HDF5 1.10 walks the objects of a global heap collection (where
// variable-length strings live) by their stored sizes and loops forever on an object of size 0
// (H5HG__cache_heap_deserialize); an object larger than its collection makes it read past its
// buffer. The guard is a file driver that forwards to HDF5's sec2 driver and checks every global
// heap collection it passes to HDF5 before HDF5 parses it: a damaged one fails the read, and the
// reader reports it as a damaged file instead of hanging.
#include <hdf5.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

namespace silo::results::detail {

// The problem of one global heap collection image (len bytes read at file offset addr, starting
// with the "GCOL" signature), or nullopt when HDF5 can walk it. A speculative read shorter than the
// collection is checked as far as it goes.
std::optional<std::string> check_global_heap(const unsigned char* image, std::size_t len, std::uint64_t addr);

// A new file-access property list with the guard driver (H5Pclose it). Optionally with the latest
// library version bounds (needed to open a file of a SWMR writer).
hid_t guarded_fapl(bool latest_format);

// The damage found by the guard on this thread since the last call (and forgets it).
std::optional<std::string> take_heap_damage();

}  // namespace silo::results::detail
