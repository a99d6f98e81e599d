#include "common.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cstdio>
#include <limits>

#include "silo/core/error.hpp"

namespace silo::analysis::plot {

std::optional<std::string> Output::validate() const {
  if (path.empty()) return "an output name is needed (-o/--output)";
  if (height_cm < 0 || height_cm > 30) return "figure height must be between 0 and 30 cm";
  return std::nullopt;
}

}  // namespace silo::analysis::plot

namespace silo::analysis::plot::detail {

results::Run load(const fs::path& path, bool with_fields) {
  if (!fs::exists(path)) throw InputError(path.string() + ": no such file");
  results::ReadOptions o;
  o.raw = false;
  o.snapshots = false;
  o.fields = with_fields;
  return results::read(path, o);
}

double silo_diameter(const results::Run& run, const fs::path& path) {
  const double d = run.metadata.silo_diameter;
  if (!is_given(d) || d <= 0)
    throw InputError(path.string() + ": metadata has no silo_diameter (needed to scale heights by D_silo)");
  return d;
}

namespace {
std::string short_num(double x, int digits = 3) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  return buf;
}
}  // namespace

std::string legend_label(const results::Metadata& m) {
  std::string s;
  if (m.source == results::Source::simulation || (m.material.empty() && is_given(m.youngs_modulus)))
    s = m.material.empty() ? "DEM" : "DEM " + m.material;
  else
    s = m.material.empty() ? results::to_string(m.source) : m.material;
  if (is_given(m.orifice_diameter)) {
    if (is_given(m.grain_diameter) && m.grain_diameter > 0)
      s += ", D/d = " + short_num(m.orifice_diameter / m.grain_diameter);
    else
      s += ", D = " + short_num(m.orifice_diameter * 1e3) + " mm";
  }
  if (m.source == results::Source::simulation && is_given(m.friction)) s += ", μ = " + short_num(m.friction, 2);
  if (!m.fill_protocol.empty()) s += ", " + m.fill_protocol;
  if (m.derived_from.size() > 1) s += ", " + std::to_string(m.derived_from.size()) + " runs";
  return s;
}

namespace {
std::vector<std::string> split_parts(const std::string& s) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t at = s.find(", ", start);
    parts.push_back(s.substr(start, at == std::string::npos ? std::string::npos : at - start));
    if (at == std::string::npos) break;
    start = at + 2;
  }
  return parts;
}
std::string join_parts(const std::vector<std::string>& parts) {
  std::string s;
  for (const auto& p : parts) s += (s.empty() ? "" : ", ") + p;
  return s;
}
}  // namespace

Legend factor_legend(const std::vector<std::string>& labels) {
  Legend l{"", labels};
  if (labels.size() < 2) return l;
  std::vector<std::vector<std::string>> parts;
  for (const auto& s : labels) parts.push_back(split_parts(s));
  std::vector<std::string> common;
  for (const auto& p : parts.front()) {
    bool everywhere = true;
    for (const auto& other : parts) everywhere = everywhere && std::find(other.begin(), other.end(), p) != other.end();
    if (everywhere) common.push_back(p);
  }
  std::vector<std::string> rest;
  for (const auto& ps : parts) {
    std::vector<std::string> r;
    for (const auto& p : ps)
      if (std::find(common.begin(), common.end(), p) == common.end()) r.push_back(p);
    if (r.empty()) return l;  // two identical labels: keep them whole
    rest.push_back(join_parts(r));
  }
  l.common = join_parts(common);
  l.entries = rest;
  return l;
}

double key_strip_cm(std::size_t entries, std::size_t columns, bool titled) {
  const std::size_t rows = std::max<std::size_t>(1, (entries + columns - 1) / columns) + (titled ? 1 : 0);
  return static_cast<double>(rows) * key_line_cm + 0.35;
}

std::string key_strip(const Figure& fig, std::size_t entries, std::size_t columns, const std::string& title) {
  const std::size_t rows = std::max<std::size_t>(1, (entries + columns - 1) / columns);
  return "set key at screen " + num(left_margin_cm / fig.width_cm()) + ", screen " +
         num((fig.height_cm() - 0.1) / fig.height_cm()) + " left top Left reverse vertical maxrows " +
         std::to_string(rows) + " width 2" + (title.empty() ? "" : " title " + quote_label(title) + " left") + "\n";
}

const results::Column* band_column(const results::Table& t, const std::string& column, const std::string& band) {
  if (band == "none") return nullptr;
  return t.find(column + "_" + band);
}

std::vector<double> scaled(const std::vector<double>& v, double factor) {
  std::vector<double> out(v);
  for (double& x : out) x *= factor;
  return out;
}

std::vector<double> nan_column(std::size_t n) { return std::vector<double>(n, not_given); }

double finite_max(const std::vector<double>& v) {
  double m = -std::numeric_limits<double>::infinity();
  for (double x : v)
    if (std::isfinite(x)) m = std::max(m, x);
  return m;
}

double finite_min(const std::vector<double>& v) {
  double m = std::numeric_limits<double>::infinity();
  for (double x : v)
    if (std::isfinite(x)) m = std::min(m, x);
  return m;
}

std::string plot_command(const std::vector<std::string>& elements, const std::string& verb) {
  std::string s = verb + " ";
  for (std::size_t i = 0; i < elements.size(); ++i) s += (i ? ", \\\n     " : "") + elements[i];
  return s + "\n";
}

std::string data_ref(int index) { return "datafile index " + std::to_string(index); }

std::vector<double> polynomial_fit(const std::vector<double>& x, const std::vector<double>& y, int order) {
  std::vector<std::size_t> ok;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (std::isfinite(x[i]) && std::isfinite(y[i])) ok.push_back(i);
  const auto n_coef = static_cast<std::size_t>(order + 1);
  if (ok.size() < n_coef) return {};
  double x_scale = 0;
  for (std::size_t i : ok) x_scale = std::max(x_scale, std::abs(x[i]));
  if (x_scale == 0) x_scale = 1;
  Eigen::MatrixXd a(static_cast<Eigen::Index>(ok.size()), static_cast<Eigen::Index>(n_coef));
  Eigen::VectorXd b(static_cast<Eigen::Index>(ok.size()));
  for (std::size_t r = 0; r < ok.size(); ++r) {
    double p = 1;
    const double t = x[ok[r]] / x_scale;
    for (std::size_t c = 0; c < n_coef; ++c, p *= t)
      a(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = p;
    b(static_cast<Eigen::Index>(r)) = y[ok[r]];
  }
  const Eigen::VectorXd sol = a.colPivHouseholderQr().solve(b);
  std::vector<double> c(n_coef);
  double s = 1;
  for (std::size_t k = 0; k < n_coef; ++k, s /= x_scale) c[k] = sol(static_cast<Eigen::Index>(k)) * s;
  return c;
}

double polynomial_value(const std::vector<double>& c, double x) {
  double v = 0;
  for (std::size_t k = c.size(); k-- > 0;) v = v * x + c[k];
  return v;
}

double headroom(double max) { return std::isfinite(max) && max > 0 ? 1.15 * max : 1.0; }

std::string sci_label(double x) {
  if (!std::isfinite(x)) return "?";
  if (x == 0) return "0";
  const int e = static_cast<int>(std::floor(std::log10(std::abs(x))));
  if (e >= -2 && e <= 3) return short_num(x);
  const double mant = x / std::pow(10.0, e);
  std::string m = short_num(mant);
  return (m == "1" ? std::string() : m + "·") + "10^{" + std::to_string(e) + "}";
}

std::string place(const Figure& fig, const Box& b) {
  const double w = fig.width_cm(), h = fig.height_cm();
  return "set lmargin at screen " + num(b.left / w) + "; set rmargin at screen " + num(b.right / w) +
         "; set bmargin at screen " + num(b.bottom / h) + "; set tmargin at screen " + num(b.top / h) + "\n";
}

double nice_step(double lo, double hi, int max_labels) {
  const double span = hi - lo;
  if (!(span > 0)) return 1;
  const double raw = span / std::max(1, max_labels - 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * mag >= raw) return m * mag;
  return 10 * mag;
}

void check(const std::optional<std::string>& problem) {
  if (problem) throw ConfigError("plot: " + *problem);
}

}  // namespace silo::analysis::plot::detail
