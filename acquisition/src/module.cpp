#include "silo/acquisition/module.hpp"
namespace silo::acquisition {
const char* module_name() { return "acquisition"; }
}  // namespace silo::acquisition
