#include "silo/analysis/module.hpp"
namespace silo::analysis {
const char* module_name() { return "analysis"; }
}  // namespace silo::analysis
