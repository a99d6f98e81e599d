#include "silo/calibration/mass_height.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>

#include "detail/csv.hpp"
#include "silo/calibration/load_cell.hpp"  // today_utc
#include "silo/core/error.hpp"
#include "silo/core/numerics.hpp"

namespace silo::calibration {
namespace {

std::string fmt(double x) { return detail::number_text(x); }

double cross_section_mass_per_height(const calibration_record::MassHeight& r) {
  return numerics::mass_per_height(r.particle_density, r.packing_fraction, r.silo_diameter);  // kg/m
}

void require_kind(const calibration_record::MassHeight& r) {
  if (r.kind != "linear" && r.kind != "cubic")
    throw ConfigError("mass-height relation '" + r.id + "': kind must be linear or cubic, not '" + r.kind + "'");
}

}  // namespace

std::optional<std::string> LinearMassHeightOptions::validate() const {
  if (id.empty()) return "the mass-height record needs an id";
  if (!(silo_diameter > 0.0)) return "the silo diameter must be > 0 (m)";
  if (silo_diameter > 10.0) return "silo diameter " + fmt(silo_diameter) + " m: give it in metres (0.144 for 144 mm)";
  if (!(particle_density > 0.0)) return "the particle density must be > 0 (kg/m^3)";
  if (particle_density < 100.0 || particle_density > 25000.0)
    return "particle density " + fmt(particle_density) +
           " kg/m^3 is implausible: give it in kg/m^3 (1000 for 1 g/cm^3)";
  if (!(packing_fraction > 0.0 && packing_fraction < 1.0)) return "the packing fraction must be in (0, 1)";
  return std::nullopt;
}

calibration_record::MassHeight linear_mass_height(const LinearMassHeightOptions& options) {
  if (auto err = options.validate()) throw ConfigError(*err);
  calibration_record::MassHeight r;
  r.id = options.id;
  r.date = options.date.empty() ? today_utc() : options.date;
  r.kind = "linear";
  r.silo_diameter = options.silo_diameter;
  r.particle_density = options.particle_density;
  r.packing_fraction = options.packing_fraction;
  r.notes = options.notes;
  return r;
}

MassHeightPairs parse_mass_height_csv(std::istream& in, const std::string& source, double total_mass_kg) {
  const detail::CsvTable table = detail::parse_csv(in, source);
  const auto at_header = detail::where(table, table.header_line);
  for (const auto& name : table.header)
    if (name != "mass_in_silo_kg" && name != "discharged_mass_kg" && name != "fill_height_m" &&
        name != "fill_height_mm" && name != "note")
      throw InputError(at_header + "unknown column '" + name +
                       "' (expected mass_in_silo_kg or discharged_mass_kg, fill_height_m or fill_height_mm, note)");
  const auto in_silo = table.column("mass_in_silo_kg");
  const auto discharged = table.column("discharged_mass_kg");
  const auto h_m = table.column("fill_height_m");
  const auto h_mm = table.column("fill_height_mm");
  if (in_silo.has_value() == discharged.has_value())
    throw InputError(at_header + "name exactly one mass column: mass_in_silo_kg or discharged_mass_kg");
  if (h_m.has_value() == h_mm.has_value())
    throw InputError(at_header + "name exactly one height column: fill_height_m or fill_height_mm");
  if (discharged && !is_given(total_mass_kg))
    throw InputError(at_header +
                     "discharged_mass_kg needs the total mass of the full silo (--total-mass) to give the "
                     "mass in the silo");
  if (in_silo && is_given(total_mass_kg))
    throw InputError(at_header + "a total mass was given but the file has mass_in_silo_kg (use discharged_mass_kg)");
  if (is_given(total_mass_kg) && !(total_mass_kg > 0.0)) throw InputError("the total mass must be > 0 kg");

  const std::size_t mass_col = in_silo ? *in_silo : *discharged;
  const std::size_t h_col = h_m ? *h_m : *h_mm;
  const double h_scale = h_m ? 1.0 : 1e-3;
  MassHeightPairs out;
  out.source = source;
  for (const auto& row : table.rows) {
    if (std::all_of(row.cells.begin(), row.cells.end(), [](const std::string& c) { return c.empty(); })) continue;
    MassHeightPair p;
    p.line = row.line;
    const double mass = detail::parse_number(table, row, mass_col);
    const double h = detail::parse_number(table, row, h_col);
    if (mass < 0.0)
      throw InputError(detail::where(table, row.line) + table.header[mass_col] + ": negative mass " + fmt(mass) +
                       " kg");
    if (h < 0.0) throw InputError(detail::where(table, row.line) + table.header[h_col] + ": negative height " + fmt(h));
    p.mass = discharged ? total_mass_kg - mass : mass;
    if (p.mass < 0.0)
      throw InputError(detail::where(table, row.line) + "discharged mass " + fmt(mass) + " kg exceeds the total mass " +
                       fmt(total_mass_kg) + " kg");
    p.height = h * h_scale;
    out.pairs.push_back(p);
  }
  return out;
}

MassHeightPairs read_mass_height_csv(const std::filesystem::path& path, double total_mass_kg) {
  std::ifstream in(path);
  if (!in) throw InputError(path.string() + ": cannot open for reading");
  return parse_mass_height_csv(in, path.string(), total_mass_kg);
}

std::optional<std::string> CubicMassHeightOptions::validate() const {
  if (id.empty()) return "the mass-height record needs an id";
  return std::nullopt;
}

CubicMassHeightFit fit_cubic_mass_height(const MassHeightPairs& input, const CubicMassHeightOptions& options) {
  if (auto err = options.validate()) throw ConfigError(*err);
  const std::string src = input.source.empty() ? std::string("mass-height pairs") : input.source;
  std::vector<double> m, h;
  for (const auto& p : input.pairs) {
    m.push_back(p.mass);
    h.push_back(p.height);
  }
  std::vector<double> distinct = m;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  if (m.size() < 5 || distinct.size() < 4)
    throw InputError(src + ": " + std::to_string(m.size()) + " pairs at " + std::to_string(distinct.size()) +
                     " distinct masses: a cubic with an uncertainty needs at least 5 pairs at 4 distinct masses");

  const numerics::PolynomialFit poly = numerics::fit_polynomial(m, h, 3);
  CubicMassHeightFit fit;
  fit.pairs = input.pairs;
  fit.warnings = input.warnings;
  fit.termination =
      "closed form: linear least squares (gsl_multifit_linear, SVD), " + std::to_string(m.size()) + " pairs";
  auto& r = fit.record;
  r.id = options.id;
  r.date = options.date.empty() ? today_utc() : options.date;
  r.kind = "cubic";
  std::copy(poly.coefficients.begin(), poly.coefficients.end(), r.coefficients.begin());
  r.covariance = poly.covariance;
  r.mass_min = distinct.front();
  r.mass_max = distinct.back();
  r.residual_sd = std::sqrt(poly.chi_sq / static_cast<double>(m.size() - 4));
  r.notes = options.notes;
  if (!r.notes.empty()) r.notes += "; ";
  r.notes += "cubic fitted to " + std::to_string(m.size()) + " pairs in " + src;

  // Smallest dh/dm on [mass_min, mass_max]: at an end or at the vertex of the quadratic h'.
  std::vector<double> candidates{r.mass_min, r.mass_max};
  const double c2 = r.coefficients[2], c3 = r.coefficients[3];
  if (c3 != 0.0) {
    const double vertex = -c2 / (3.0 * c3);
    if (vertex > r.mass_min && vertex < r.mass_max) candidates.push_back(vertex);
  }
  fit.min_slope = fill_height_slope(r, candidates[0]);
  fit.min_slope_at = candidates[0];
  for (double x : candidates)
    if (fill_height_slope(r, x) < fit.min_slope) {
      fit.min_slope = fill_height_slope(r, x);
      fit.min_slope_at = x;
    }
  if (!(fit.min_slope > 0.0)) {
    const bool everywhere = fill_height_slope(r, r.mass_min) <= 0.0 && fill_height_slope(r, r.mass_max) <= 0.0;
    throw NumericalError(src + ": the fitted cubic is not monotonic over the calibrated range [" + fmt(r.mass_min) +
                         ", " + fmt(r.mass_max) + "] kg: dh/dm = " + fmt(fit.min_slope) +
                         " m/kg at m = " + fmt(fit.min_slope_at) + " kg" +
                         (everywhere ? " (the height falls as the mass grows: are these discharged masses? use the "
                                       "discharged_mass_kg column and the total mass)"
                                     : " (check the pairs for a misread height, or add pairs where it bends)"));
  }
  fit.residuals.resize(m.size());
  for (std::size_t i = 0; i < m.size(); ++i) fit.residuals[i] = fill_height(r, m[i]) - h[i];
  if (m.size() < 8)
    fit.warnings.push_back(std::to_string(m.size()) +
                           " pairs for 4 coefficients: the cubic is barely constrained "
                           "(take 8 or more)");
  return fit;
}

bool in_calibrated_range(const calibration_record::MassHeight& r, double m) {
  if (r.kind == "linear") return true;
  return m >= r.mass_min && m <= r.mass_max;
}

double fill_height(const calibration_record::MassHeight& r, double m, bool allow_extrapolation) {
  require_kind(r);
  if (r.kind == "linear") return m / cross_section_mass_per_height(r);
  if (!allow_extrapolation && !in_calibrated_range(r, m))
    throw ConfigError("mass-height relation '" + r.id + "': mass " + fmt(m) + " kg is outside the calibrated range [" +
                      fmt(r.mass_min) + ", " + fmt(r.mass_max) + "] kg (extrapolation not allowed)");
  const auto& c = r.coefficients;
  return c[0] + m * (c[1] + m * (c[2] + m * c[3]));
}

double mass_at_height(const calibration_record::MassHeight& r, double h, bool allow_extrapolation) {
  require_kind(r);
  if (r.kind == "linear") return h * cross_section_mass_per_height(r);
  const double h_lo = fill_height(r, r.mass_min), h_hi = fill_height(r, r.mass_max);
  const bool inside = h >= h_lo && h <= h_hi;
  if (!inside && !allow_extrapolation)
    throw ConfigError("mass-height relation '" + r.id + "': height " + fmt(h) + " m is outside the calibrated range [" +
                      fmt(h_lo) + ", " + fmt(h_hi) + "] m (extrapolation not allowed)");
  // Newton from the chord, safeguarded by bisection on the bracket [mass_min, mass_max] when inside.
  double lo = r.mass_min, hi = r.mass_max;
  double m = r.mass_min + (h - h_lo) / (h_hi - h_lo) * (r.mass_max - r.mass_min);
  for (int it = 0; it < 100; ++it) {
    const double f = fill_height(r, m, true) - h;
    if (inside) (f > 0 ? hi : lo) = m;
    const double slope = fill_height_slope(r, m);
    double next = slope > 0 ? m - f / slope : 0.5 * (lo + hi);
    if (inside && !(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (std::abs(next - m) <= 1e-14 * std::max(1.0, std::abs(m))) return next;
    m = next;
  }
  if (inside) return m;
  throw NumericalError("mass-height relation '" + r.id + "': no mass found for height " + fmt(h) +
                       " m outside the calibrated range");
}

double fill_height_slope(const calibration_record::MassHeight& r, double m) {
  require_kind(r);
  if (r.kind == "linear") return 1.0 / cross_section_mass_per_height(r);
  const auto& c = r.coefficients;
  return c[1] + m * (2.0 * c[2] + m * 3.0 * c[3]);
}

}  // namespace silo::calibration
