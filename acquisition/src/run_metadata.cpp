#include "silo/acquisition/run_metadata.hpp"

#include <toml++/toml.h>

#include <fstream>
#include <sstream>

#include "silo/core/error.hpp"

namespace silo::acquisition {

results::Metadata read_run_metadata(const std::filesystem::path& file, results::Metadata base) {
  const std::string where = file.string();
  std::ifstream in(file);
  if (!in) throw InputError(where + ": cannot open the run metadata file");
  std::stringstream ss;
  ss << in.rdbuf();
  toml::table t;
  try {
    t = toml::parse(ss.str(), where);
  } catch (const toml::parse_error& e) {
    throw InputError(where + ":" + std::to_string(e.source().begin.line) +
                     ": not valid TOML: " + std::string(e.description()));
  }
  results::Metadata& m = base;
  const std::pair<const char*, std::string*> texts[] = {
      {"title", &m.title},       {"operator", &m.operator_name},      {"date", &m.date},    {"notes", &m.notes},
      {"material", &m.material}, {"fill_protocol", &m.fill_protocol}, {"run_id", &m.run_id}};
  const std::pair<const char*, double*> numbers[] = {
      {"grain_diameter", &m.grain_diameter},     {"polydispersity", &m.polydispersity},
      {"particle_density", &m.particle_density}, {"unit_grain_mass", &m.unit_grain_mass},
      {"youngs_modulus", &m.youngs_modulus},     {"poisson_ratio", &m.poisson_ratio},
      {"restitution", &m.restitution},           {"friction", &m.friction},
      {"silo_diameter", &m.silo_diameter},       {"orifice_diameter", &m.orifice_diameter},
      {"silo_height", &m.silo_height},           {"fill_height", &m.fill_height},
      {"packing_fraction", &m.packing_fraction}, {"pour_rate", &m.pour_rate}};
  for (const auto& [key, node] : t) {
    const std::string k(key.str());
    const auto line = std::to_string(node.source().begin.line);
    bool known = false;
    for (const auto& [name, target] : texts) {
      if (k != name) continue;
      known = true;
      if (!node.is_string()) throw InputError(where + ":" + line + ": '" + k + "' must be a string");
      *target = *node.value<std::string>();
    }
    for (const auto& [name, target] : numbers) {
      if (k != name) continue;
      known = true;
      const auto v = node.value<double>();
      if (!v) throw InputError(where + ":" + line + ": '" + k + "' must be a number (SI units)");
      *target = *v;
    }
    if (!known) throw InputError(where + ":" + line + ": unknown key '" + k + "'");
  }
  return m;
}

}  // namespace silo::acquisition
