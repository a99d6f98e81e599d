#pragma once
namespace silo::simulation {
// Name of the module, for diagnostics.
const char* module_name();
}  // namespace silo::simulation
