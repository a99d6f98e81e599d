#pragma once
namespace silo::acquisition {
// Name of the module, for diagnostics.
const char* module_name();
}  // namespace silo::acquisition
