// Calibration records in TOML (docs/calibration.md). Keys are the struct fields' names.
#include "silo/core/calibration_record.hpp"

#include <toml++/toml.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <variant>
#include <vector>

#include "silo/core/error.hpp"
#include "silo/core/numerics.hpp"

namespace silo::calibration_record {

namespace fs = std::filesystem;

namespace {

constexpr const char* format_tag = "silo-calibration";
constexpr int format_version = 1;

class Reader {
 public:
  Reader(const fs::path& path, const toml::table& t) : path_(path), t_(t) {}

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    std::string where = path_.string();
    if (const auto* node = t_.get(key)) {
      const auto& src = node->source();
      if (src.begin.line > 0) where += ":" + std::to_string(src.begin.line);
    }
    throw InputError(where + ": key '" + key + "' " + what);
  }

  std::string text(const std::string& key, bool required = false) const {
    const auto* node = t_.get(key);
    if (!node) {
      if (required) throw InputError(path_.string() + ": missing key '" + key + "'");
      return {};
    }
    if (auto v = node->value<std::string>()) return *v;
    // Dates written unquoted in TOML are date values; keep their text.
    std::ostringstream os;
    if (const auto* d = node->as_date()) {
      os << *d;
      return os.str();
    }
    if (const auto* dt = node->as_date_time()) {
      os << *dt;
      return os.str();
    }
    fail(key, "must be text");
  }

  double number(const std::string& key, bool required = false) const {
    const auto* node = t_.get(key);
    if (!node) {
      if (required) throw InputError(path_.string() + ": missing key '" + key + "'");
      return not_given;
    }
    if (auto v = node->value<double>()) {
      if (!std::isfinite(*v)) fail(key, "must be a finite number");
      return *v;
    }
    fail(key, "must be a number");
  }

  int integer(const std::string& key) const {
    const auto* node = t_.get(key);
    if (!node) return 0;
    // Only an integer node: toml++'s value<int64_t>() of a float casts it unchecked (undefined
    // behaviour for 5.5e21; the fuzzer found it).
    if (!node->is_integer()) fail(key, "must be an integer");
    const auto v = node->value<int64_t>();
    if (!v || *v < std::numeric_limits<int>::min() || *v > std::numeric_limits<int>::max())
      fail(key, "is out of range");
    return static_cast<int>(*v);
  }

  std::vector<double> numbers(const std::string& key, std::size_t expect, bool required) const {
    const auto* node = t_.get(key);
    if (!node) {
      if (required) throw InputError(path_.string() + ": missing key '" + key + "'");
      return {};
    }
    const auto* arr = node->as_array();
    if (!arr) fail(key, "must be an array of numbers");
    std::vector<double> out;
    for (const auto& e : *arr) {
      auto v = e.value<double>();
      if (!v || !std::isfinite(*v)) fail(key, "must contain finite numbers only");
      out.push_back(*v);
    }
    if (expect && out.size() != expect)
      fail(key, "must have " + std::to_string(expect) + " numbers, not " + std::to_string(out.size()));
    return out;
  }

 private:
  fs::path path_;
  const toml::table& t_;
};

toml::table parse(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string() + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError(path.string() + ": is a folder, not a calibration record");
  std::ifstream in(path);
  if (!in) throw InputError(path.string() + ": cannot open for reading");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return toml::parse(ss.str(), path.string());
  } catch (const toml::parse_error& e) {
    throw InputError(path.string() + ":" + std::to_string(e.source().begin.line) +
                     ": not valid TOML: " + std::string(e.description()));
  }
}

// The keys of a record and the members they fill, in the order they are read and written: one
// list serves the reader and the writer. Checks across keys stay with each record's reader.
template <class T>
struct Field {
  const char* key;
  std::variant<std::string T::*, double T::*, int T::*> member;
  bool required = false;
};

template <class T>
void read_fields(const Reader& r, const std::vector<Field<T>>& fields, T& rec) {
  for (const auto& f : fields) {
    if (auto* text = std::get_if<std::string T::*>(&f.member))
      rec.*(*text) = r.text(f.key, f.required);
    else if (auto* number = std::get_if<double T::*>(&f.member))
      rec.*(*number) = r.number(f.key, f.required);
    else
      rec.*(std::get<int T::*>(f.member)) = r.integer(f.key);
  }
}

const std::vector<Field<LoadCell>>& load_cell_fields() {
  static const std::vector<Field<LoadCell>> f = {{"id", &LoadCell::id, true},
                                                 {"channel", &LoadCell::channel, true},
                                                 {"date", &LoadCell::date},
                                                 {"quantity", &LoadCell::quantity, true},
                                                 {"unit", &LoadCell::unit, true},
                                                 {"gain", &LoadCell::gain, true},
                                                 {"offset", &LoadCell::offset, true},
                                                 {"gain_se", &LoadCell::gain_se},
                                                 {"offset_se", &LoadCell::offset_se},
                                                 {"gain_offset_cov", &LoadCell::gain_offset_cov},
                                                 {"residual_sd", &LoadCell::residual_sd},
                                                 {"nonlinearity_pct_fs", &LoadCell::nonlinearity_pct_fs},
                                                 {"hysteresis_pct_fs", &LoadCell::hysteresis_pct_fs},
                                                 {"full_scale", &LoadCell::full_scale},
                                                 {"points", &LoadCell::points},
                                                 {"notes", &LoadCell::notes}};
  return f;
}

const std::vector<Field<GrainMass>>& grain_mass_fields() {
  static const std::vector<Field<GrainMass>> f = {{"id", &GrainMass::id, true},
                                                  {"date", &GrainMass::date},
                                                  {"material", &GrainMass::material},
                                                  {"mass", &GrainMass::mass, true},
                                                  {"sem", &GrainMass::sem},
                                                  {"grains_per_weighing", &GrainMass::grains_per_weighing},
                                                  {"weighings", &GrainMass::weighings},
                                                  {"notes", &GrainMass::notes}};
  return f;
}

// The keys every mass-height record has; the linear and cubic ones are read by type.
const std::vector<Field<MassHeight>>& mass_height_fields() {
  static const std::vector<Field<MassHeight>> f = {{"id", &MassHeight::id, true},
                                                   {"date", &MassHeight::date},
                                                   {"type", &MassHeight::kind, true},
                                                   {"notes", &MassHeight::notes}};
  return f;
}

LoadCell load_cell_from(const Reader& r) {
  LoadCell c;
  read_fields(r, load_cell_fields(), c);
  if (c.quantity != "force" && c.quantity != "mass") r.fail("quantity", "must be \"force\" or \"mass\"");
  if ((c.quantity == "force" && c.unit != "N") || (c.quantity == "mass" && c.unit != "kg"))
    r.fail("unit", "must be \"N\" for a force and \"kg\" for a mass");
  if (c.gain == 0) r.fail("gain", "must not be zero");
  return c;
}

GrainMass grain_mass_from(const Reader& r) {
  GrainMass g;
  read_fields(r, grain_mass_fields(), g);
  if (!(g.mass > 0)) r.fail("mass", "must be positive (kg per grain)");
  return g;
}

MassHeight mass_height_from(const Reader& r) {
  MassHeight m;
  read_fields(r, mass_height_fields(), m);
  if (m.kind == "linear") {
    m.silo_diameter = r.number("silo_diameter", true);
    m.particle_density = r.number("particle_density", true);
    m.packing_fraction = r.number("packing_fraction", true);
    if (!(m.silo_diameter > 0)) r.fail("silo_diameter", "must be positive (m)");
    if (!(m.particle_density > 0)) r.fail("particle_density", "must be positive (kg/m^3)");
    if (!(m.packing_fraction > 0 && m.packing_fraction < 1)) r.fail("packing_fraction", "must lie in (0, 1)");
  } else if (m.kind == "cubic") {
    auto c = r.numbers("coefficients", 4, true);
    for (std::size_t i = 0; i < 4; ++i) m.coefficients[i] = c[i];
    m.covariance = r.numbers("covariance", 16, false);
    m.mass_min = r.number("mass_min", true);
    m.mass_max = r.number("mass_max", true);
    if (!(m.mass_max > m.mass_min)) r.fail("mass_max", "must exceed mass_min");
  } else {
    r.fail("type", "must be \"linear\" or \"cubic\"");
  }
  m.residual_sd = r.number("residual_sd");
  return m;
}

template <class T>
void put(toml::table& t, const char* key, const T& v) {
  t.insert_or_assign(key, v);
}
void put_num(toml::table& t, const char* key, double v) {
  if (!std::isnan(v)) t.insert_or_assign(key, v);
}
void put_text(toml::table& t, const char* key, const std::string& v) {
  if (!v.empty()) t.insert_or_assign(key, v);
}

// Texts only when not empty, numbers only when given, integers always (as the reader expects).
template <class T>
void write_fields(toml::table& t, const std::vector<Field<T>>& fields, const T& rec) {
  for (const auto& f : fields) {
    if (auto* text = std::get_if<std::string T::*>(&f.member))
      put_text(t, f.key, rec.*(*text));
    else if (auto* number = std::get_if<double T::*>(&f.member))
      put_num(t, f.key, rec.*(*number));
    else
      put(t, f.key, static_cast<int64_t>(rec.*(std::get<int T::*>(f.member))));
  }
}

toml::array to_array(const double* v, std::size_t n) {
  toml::array a;
  for (std::size_t i = 0; i < n; ++i) a.push_back(v[i]);
  return a;
}

}  // namespace

double LoadCell::apply_sigma(double counts) const {
  if (std::isnan(gain_se) || std::isnan(offset_se)) return not_given;
  const double cov = std::isnan(gain_offset_cov) ? 0.0 : gain_offset_cov;
  const double var = counts * counts * gain_se * gain_se + offset_se * offset_se + 2 * counts * cov;
  return std::sqrt(std::max(var, 0.0));
}

double MassHeight::height(double mass_in_silo, bool allow_extrapolation) const {
  if (kind == "linear") {
    return mass_in_silo / numerics::mass_per_height(particle_density, packing_fraction, silo_diameter);
  }
  if (kind == "cubic") {
    if (!allow_extrapolation && (mass_in_silo < mass_min || mass_in_silo > mass_max))
      throw ConfigError("mass-height calibration '" + id + "': mass " + std::to_string(mass_in_silo) +
                        " kg is outside the calibrated range [" + std::to_string(mass_min) + ", " +
                        std::to_string(mass_max) + "] kg (allow extrapolation explicitly to go on)");
    const auto& c = coefficients;
    return c[0] + mass_in_silo * (c[1] + mass_in_silo * (c[2] + mass_in_silo * c[3]));
  }
  throw ConfigError("mass-height calibration '" + id + "' has unknown type '" + kind + "'");
}

Record read(const fs::path& path) {
  toml::table t = parse(path);
  Reader r(path, t);
  const std::string format = r.text("format");
  if (!format.empty() && format != format_tag) r.fail("format", "must be \"silo-calibration\"");
  if (t.contains("version") && r.integer("version") != format_version)
    r.fail("version",
           "is " + std::to_string(r.integer("version")) + "; this silo reads calibration records of version 1");
  const std::string kind = r.text("kind", true);
  if (kind == "load_cell") return load_cell_from(r);
  if (kind == "grain_mass") return grain_mass_from(r);
  if (kind == "mass_height") return mass_height_from(r);
  r.fail("kind", "must be \"load_cell\", \"grain_mass\" or \"mass_height\", not \"" + kind + "\"");
}

namespace {
template <class T>
T read_as(const fs::path& path, const char* what) {
  Record r = read(path);
  if (auto* v = std::get_if<T>(&r)) return *v;
  throw InputError(path.string() + ": is a calibration record, but not a " + what + " record");
}
}  // namespace

LoadCell read_load_cell(const fs::path& path) { return read_as<LoadCell>(path, "load-cell"); }
GrainMass read_grain_mass(const fs::path& path) { return read_as<GrainMass>(path, "grain-mass"); }
MassHeight read_mass_height(const fs::path& path) { return read_as<MassHeight>(path, "mass-height"); }

void write(const fs::path& path, const Record& record) {
  toml::table t;
  put(t, "format", std::string(format_tag));
  put(t, "version", static_cast<int64_t>(format_version));
  std::visit(
      [&](const auto& rec) {
        using T = std::decay_t<decltype(rec)>;
        if constexpr (std::is_same_v<T, LoadCell>) {
          put(t, "kind", std::string("load_cell"));
          write_fields(t, load_cell_fields(), rec);
        } else if constexpr (std::is_same_v<T, GrainMass>) {
          put(t, "kind", std::string("grain_mass"));
          write_fields(t, grain_mass_fields(), rec);
        } else {
          put(t, "kind", std::string("mass_height"));
          write_fields(t, mass_height_fields(), rec);
          put_num(t, "silo_diameter", rec.silo_diameter);
          put_num(t, "particle_density", rec.particle_density);
          put_num(t, "packing_fraction", rec.packing_fraction);
          if (rec.kind == "cubic") {
            t.insert_or_assign("coefficients", to_array(rec.coefficients.data(), 4));
            if (rec.covariance.size() == 16) t.insert_or_assign("covariance", to_array(rec.covariance.data(), 16));
          }
          put_num(t, "mass_min", rec.mass_min);
          put_num(t, "mass_max", rec.mass_max);
          put_num(t, "residual_sd", rec.residual_sd);
        }
      },
      record);

  std::error_code ec;
  fs::path parent = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  if (!fs::is_directory(parent, ec))
    throw InputError(path.string() + ": cannot write: folder '" + parent.string() + "' does not exist");
  std::string tmp_name(1, '.');
  tmp_name.append(path.filename().string()).append(".tmp-").append(std::to_string(::getpid()));
  fs::path tmp = parent / tmp_name;
  {
    std::ofstream out(tmp);
    if (!out) throw InputError(path.string() + ": cannot write (permission?)");
    out << "# silo calibration record (docs/calibration.md)\n" << t << "\n";
    out.flush();
    if (!out) {
      out.close();
      fs::remove(tmp, ec);
      throw InputError(path.string() + ": write failed (disk full?)");
    }
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError(path.string() + ": cannot move the record into place");
  }
}

results::CalibrationRef to_ref(const Record& record, const fs::path& file) {
  results::CalibrationRef ref;
  ref.file = file.string();
  std::visit(
      [&](const auto& rec) {
        using T = std::decay_t<decltype(rec)>;
        ref.id = rec.id;
        ref.date = rec.date;
        auto& p = ref.parameters;
        if constexpr (std::is_same_v<T, LoadCell>) {
          ref.kind = "load_cell";
          ref.channel = rec.channel;
          const std::string per = rec.unit + "/count";
          p.set("gain", rec.gain, per);
          p.set("offset", rec.offset, rec.unit);
          p.set("gain_se", rec.gain_se, per);
          p.set("offset_se", rec.offset_se, rec.unit);
          p.set("gain_offset_cov", rec.gain_offset_cov, rec.unit + "^2/count");
          p.set("residual_sd", rec.residual_sd, rec.unit);
          p.set("nonlinearity_pct_fs", rec.nonlinearity_pct_fs, "%");
          p.set("hysteresis_pct_fs", rec.hysteresis_pct_fs, "%");
        } else if constexpr (std::is_same_v<T, GrainMass>) {
          ref.kind = "grain_mass";
          p.set("mass", rec.mass, "kg");
          p.set("sem", rec.sem, "kg");
          p.set("grains_per_weighing", rec.grains_per_weighing, "1");
          p.set("weighings", rec.weighings, "1");
        } else {
          ref.kind = "mass_height_" + rec.kind;
          if (rec.kind == "linear") {
            p.set("silo_diameter", rec.silo_diameter, "m");
            p.set("particle_density", rec.particle_density, "kg/m^3");
            p.set("packing_fraction", rec.packing_fraction, "1");
          } else {
            p.set("c0", rec.coefficients[0], "m");
            p.set("c1", rec.coefficients[1], "m/kg");
            p.set("c2", rec.coefficients[2], "m/kg^2");
            p.set("c3", rec.coefficients[3], "m/kg^3");
            p.set("mass_min", rec.mass_min, "kg");
            p.set("mass_max", rec.mass_max, "kg");
          }
          p.set("residual_sd", rec.residual_sd, "m");
        }
      },
      record);
  return ref;
}

}  // namespace silo::calibration_record
