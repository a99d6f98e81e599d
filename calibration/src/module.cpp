#include "silo/calibration/module.hpp"
namespace silo::calibration {
const char* module_name() { return "calibration"; }
}  // namespace silo::calibration
