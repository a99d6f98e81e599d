#pragma once
// Formatting helpers shared by the subcommands' human output.
#include <charconv>
#include <cmath>
#include <cstdio>
#include <string>

namespace silo::app {

// Shortest text that reads back to the same double (for CSV); "nan" for NaN.
inline std::string exact(double v) {
  if (std::isnan(v)) return "nan";
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// A value with a few significant digits for humans.
inline std::string fmt(double v, int digits = 4) {
  if (std::isnan(v)) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

}  // namespace silo::app
