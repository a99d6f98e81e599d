#pragma once
// Run metadata for `silo acquire` from a TOML file (docs/acquisition.md, "Run metadata"):
// top-level keys, SI units (m, kg, kg/m^3), e.g.
//   material = "peas"        grain_diameter = 6.92e-3   orifice_diameter = 0.03
//   silo_diameter = 0.144    fill_protocol = "fast"     operator = "A. N. Other"
// Unknown keys are an error (a typo must not silently drop a value).
#include <filesystem>

#include "silo/core/results.hpp"

namespace silo::acquisition {

// Reads `file` on top of `base` (keys present in the file win). Throws InputError naming the file,
// the line (TOML syntax) and the key.
results::Metadata read_run_metadata(const std::filesystem::path& file, results::Metadata base = {});

}  // namespace silo::acquisition
