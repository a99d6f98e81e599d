#pragma once
namespace silo::calibration {
// Name of the module, for diagnostics.
const char* module_name();
}  // namespace silo::calibration
