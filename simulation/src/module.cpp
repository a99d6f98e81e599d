#include "silo/simulation/module.hpp"
namespace silo::simulation {
const char* module_name() { return "simulation"; }
}  // namespace silo::simulation
