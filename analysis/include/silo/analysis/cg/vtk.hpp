#pragma once
// VTK export (legacy ASCII format, which ParaView and VisIt open): particles as points with radius,
// mass and velocity; coarse-grained fields of one frame as a rectilinear grid (rz sets as a grid of
// x = r, y = 0, z). NaN values (velocity where there are no grains) are written as 0. Files are written
// to a temporary name and renamed.
#include <cstddef>
#include <filesystem>

#include "silo/core/results.hpp"

namespace silo::analysis::cg {

void write_vtk_particles(const std::filesystem::path& path, const results::Snapshot& snapshot);
void write_vtk_fields(const std::filesystem::path& path, const results::FieldSet& fields, std::size_t frame);

}  // namespace silo::analysis::cg
