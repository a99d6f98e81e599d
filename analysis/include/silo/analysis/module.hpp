#pragma once
namespace silo::analysis {
// Name of the module, for diagnostics.
const char* module_name();
}  // namespace silo::analysis
