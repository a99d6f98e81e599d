#pragma once
// Internals shared by the LIGGGHTS deck writer, runner and importer.
#include <cstdio>
#include <string>

namespace silo::simulation::liggghts::detail {

// A number as LIGGGHTS and TOML both read it back exactly enough (12 significant digits).
inline std::string num(double x) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.12g", x);
  return buf;
}

// The friction command (fix m4): particle-particle mu and particle-wall mu.
std::string friction_command(double particle, double wall);

}  // namespace silo::simulation::liggghts::detail
