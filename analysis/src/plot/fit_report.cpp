// The fit report: data and best-fit model, residuals, parameters with their standard errors.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "common.hpp"
#include "silo/core/error.hpp"
#include "silo/core/names.hpp"

namespace silo::analysis::plot {

using detail::data_ref;

std::optional<std::string> FitReportOptions::validate() const {
  if (file.empty()) return "no results file given";
  return std::nullopt;
}

namespace {

// "1.234(56)"-free, plain: value ± error with 2 significant digits of the error.
std::string with_error(double v, double e) {
  char buf[96];
  if (!std::isfinite(e) || e <= 0) {
    std::snprintf(buf, sizeof buf, "%.4g", v);
    return buf;
  }
  const int digits = std::max(0, 1 - static_cast<int>(std::floor(std::log10(e))));
  const double mag = std::abs(v) > 0 ? std::floor(std::log10(std::abs(v))) : 0;
  if (mag > 4 || mag < -3) {
    // the mantissa to the error's second significant digit: 1.52e+05 ± 1.5e+04
    const int precision = std::max(1, static_cast<int>(mag) - static_cast<int>(std::floor(std::log10(e))) + 1);
    std::snprintf(buf, sizeof buf, "%.*e ± %.1e", precision, v, e);
    return buf;
  }
  std::snprintf(buf, sizeof buf, "%.*f ± %.*f", digits, v, digits, e);
  return buf;
}

std::string ordinate_label(const results::FitRecord& fit, const results::Column& data) {
  if (auto o = fit.residuals.attributes.get_text("ordinate")) return *o;
  if (data.unit == "1/s") return "Q (grains/s)";
  if (data.unit == "kg/s") return "Q (kg/s)";
  if (data.unit == "N") return "F_{b} (N)";
  if (data.unit == "Pa") return "p (Pa)";
  return data.unit.empty() || data.unit == "1" ? "data" : "data (" + data.unit + ")";
}

// ---- the DEM fit's report ------------------------------------------------------------------

struct Plane {
  std::string x_name, y_name;      // fit coordinates: log10_youngs_modulus, restitution, friction
  double x = 0, y = 0;             // the estimate
  double sx = 0, sy = 0, rho = 0;  // its standard errors and correlation in these coordinates
};

std::string coordinate_label(const std::string& name) {
  if (name == "log10_youngs_modulus") return "log_{10} Y_m (Pa)";
  if (name == "restitution") return "e_n";
  if (name == "friction") return "μ";
  return name;
}

std::string coordinate_name_of(const std::string& parameter) {
  return parameter == "youngs_modulus" ? "log10_youngs_modulus" : parameter;
}

// The fit coordinate of a parameter value (Y_m is fitted in log10).
double coordinate_of(const std::string& parameter, double value) {
  return parameter == "youngs_modulus" ? std::log10(value) : value;
}

Plane plane_of(const results::FitRecord& fit, const results::Table& design, const fs::path& file) {
  // the design's coordinate columns: after "point", before "used"
  std::vector<std::string> coords;
  for (const auto& c : design.columns)
    if (c.name != "point" && c.name != "used" && c.name != "chi2") coords.push_back(c.name);
  if (coords.size() != 2 || fit.parameters.size() != 2)
    throw InputError(file.string() + ": /fits/" + fit.name + ": the parameter plane needs two fitted parameters");
  Plane pl;
  pl.x_name = coords[0], pl.y_name = coords[1];
  double* value[2] = {&pl.x, &pl.y};
  double* error[2] = {&pl.sx, &pl.sy};
  for (std::size_t i = 0; i < 2; ++i) {
    const auto& p = fit.parameters[i];
    *value[i] = coordinate_of(p.name, p.value);
    *error[i] = p.std_error;
    if (p.name == "youngs_modulus") {
      *value[i] = fit.attributes.get("log10_youngs_modulus").value_or(*value[i]);
      *error[i] =
          fit.attributes.get("log10_youngs_modulus_std_error").value_or(p.std_error / (p.value * std::log(10.0)));
    }
  }
  pl.rho = fit.correlation.size() == 4 ? fit.correlation[1] : 0.0;
  return pl;
}

// The ellipse of a 2-d Gaussian holding `coverage` of it: Delta chi2 = -2 ln(1 - coverage).
DataBlock ellipse(const Plane& pl, double coverage) {
  const double k = std::sqrt(-2 * std::log(1 - coverage));
  DataBlock b{"ellipse holding " + num(coverage) + " of the estimate's distribution", {"x", "y"}, {{}, {}}, 0};
  // x = sx cos t, y = sy (rho cos t + sqrt(1 - rho^2) sin t): the Cholesky factor of the covariance
  const double r = std::clamp(pl.rho, -1.0, 1.0);
  for (int i = 0; i <= 120; ++i) {
    const double t = 2 * M_PI * i / 120;
    b.values[0].push_back(pl.x + k * pl.sx * std::cos(t));
    b.values[1].push_back(pl.y + k * pl.sy * (r * std::cos(t) + std::sqrt(1 - r * r) * std::sin(t)));
  }
  return b;
}

// The text lines from the top left corner down, as screen labels 1, 2, ...: they sit above the panels,
// outside the margins the panels are placed with.
void add_text_lines(Figure& fig, const std::vector<std::string>& lines, double line_cm) {
  const double fw = fig.width_cm(), fh = fig.height_cm();
  for (std::size_t i = 0; i < lines.size(); ++i)
    fig.add("set label " + std::to_string(i + 1) + " " + quote_label(lines[i]) + " at screen " + num(0.15 / fw) +
            ", screen " + num((fh - 0.3 - line_cm * static_cast<double>(i)) / fh) + " left");
}

// A fitted parameter with its error; Y_m also in log10, the coordinate it was fitted in.
std::string dem_parameter_line(const results::FitParameter& p, const Plane& pl) {
  std::string line = (p.name == "youngs_modulus" ? "Y_m"
                      : p.name == "restitution"  ? "e_n"
                                                 : p.name) +
                     std::string(" = ") + with_error(p.value, p.std_error) + (p.name == "youngs_modulus" ? " Pa" : "");
  if (p.name == "youngs_modulus")
    line += "  (log10 Y_m = " +
            with_error(pl.x_name == "log10_youngs_modulus" ? pl.x : pl.y,
                       pl.x_name == "log10_youngs_modulus" ? pl.sx : pl.sy) +
            ")";
  return line;
}

// How well the fit matches: the surrogate's chi2 and, when the fit was confirmed by a DEM run at the
// estimate, that run's.
std::string dem_chi2_line(const results::FitRecord& fit) {
  char buf[200];
  std::snprintf(buf, sizeof buf, "χ^2: surrogate %.2g on %d outputs",
                fit.attributes.get("surrogate_chi2").value_or(NAN), fit.num_residuals);
  std::string chi2_line = buf;
  if (const auto confirm = fit.attributes.get("confirm_chi2")) {
    std::snprintf(buf, sizeof buf, ", confirming run %.3g on %zu bins", *confirm, fit.residuals.rows());
    chi2_line += buf;
  } else {
    chi2_line += ", no confirming run";
  }
  return chi2_line;
}

// The text above the panels: the parameters with errors, their correlation and the design, the chi2s;
// wrapped to the figure's width.
std::vector<std::string> dem_fit_lines(const results::FitRecord& fit, const Plane& pl, const results::Table& design,
                                       double figure_width_cm) {
  std::vector<std::string> lines;
  lines.push_back("fit dem (" + results::to_string(fit.termination) + "), " +
                  fit.attributes.get_text("path").value_or("surrogate") + " path");
  for (const auto& p : fit.parameters) lines.push_back(dem_parameter_line(p, pl));
  char buf[200];
  std::snprintf(buf, sizeof buf, "correlation %.2f; %.0f design runs (%.0f excluded)", pl.rho,
                fit.attributes.get("design_points").value_or(static_cast<double>(design.rows())),
                fit.attributes.get("design_runs_excluded").value_or(0));
  lines.push_back(buf);
  lines.push_back(dem_chi2_line(fit));
  std::vector<std::string> wrapped;
  for (const auto& l : lines)
    for (const auto& w : detail::wrap_text(l, figure_width_cm - 1.2)) wrapped.push_back(w);
  return wrapped;
}

// The residual table's columns the curve panels draw. They are looked up (at() names a missing one)
// before anything is drawn, even when there are no rows.
struct DemCurves {
  const std::vector<double>& h;
  const std::vector<double>& curve;  // which output (Q, F_b/W, ...) a row belongs to
  const std::vector<double>& data;
  const std::vector<double>& model;
  const results::Column* band;  // the measured curves' band, when recorded
  std::size_t rows;
  explicit DemCurves(const results::Table& t)
      : h(t.at(names::fill_height).values),
        curve(t.at("curve").values),
        data(t.at("data").values),
        model(t.at("model").values),
        band(t.find("band")),
        rows(t.rows()) {}
};

// The curves in the residual table, in index order: one panel each.
std::vector<std::size_t> curves_present(const DemCurves& curves) {
  std::vector<std::size_t> present;
  for (double c : curves.curve)
    if (std::find(present.begin(), present.end(), static_cast<std::size_t>(c)) == present.end())
      present.push_back(static_cast<std::size_t>(c));
  std::sort(present.begin(), present.end());
  return present;
}

// The report's heights (cm): the text on top, a panel per curve, a gap, the parameter plane. A figure
// height other than the natural one stretches the panels; the text keeps its size.
struct DemReportLayout {
  static constexpr double line_cm = detail::key_line_cm, curve_cm = 3.4, plane_cm = 6.4;
  static constexpr double gap_cm = 1.6;  // the gap holds the plane's key
  double text_cm, natural_cm;
  double scale = 1, left = 0, right = 0;  // set by fit_to, once the figure's size is known

  DemReportLayout(std::size_t lines, std::size_t curves)
      : text_cm(line_cm * static_cast<double>(lines) + 0.3),
        natural_cm(text_cm + static_cast<double>(curves) * curve_cm + gap_cm + plane_cm + detail::bottom_margin_cm) {}
  void fit_to(const Figure& fig) {
    scale = (fig.height_cm() - text_cm - detail::bottom_margin_cm) / (natural_cm - text_cm - detail::bottom_margin_cm);
    left = detail::left_margin_cm + 0.25, right = fig.width_cm() - detail::edge_margin_cm;
  }
};

// One curve's measured points (with the band as error bars) and the DEM at the fit, against h/D_silo.
DataBlock dem_curve_block(const DemCurves& curves, std::size_t c, const std::string& name, double ds) {
  DataBlock b{"fit dem: " + name + ", measured and fitted", {"h/D_silo", "data", "band", "model"}, {{}, {}, {}, {}}, 0};
  for (std::size_t k = 0; k < curves.rows; ++k) {
    if (static_cast<std::size_t>(curves.curve[k]) != c) continue;
    b.values[0].push_back(curves.h[k] / ds);
    b.values[1].push_back(curves.data[k]);
    b.values[2].push_back(curves.band ? curves.band->values[k] : 0.0);
    b.values[3].push_back(curves.model[k]);
  }
  return b;
}

// The curve panels, stacked under the text; only the lowest labels its x axis (they share it).
void add_curve_panels(Figure& fig, const results::FitRecord& fit, const DemCurves& curves,
                      const std::vector<std::size_t>& present, const results::Metadata& m, const DemReportLayout& lay) {
  const double ds = is_given(m.silo_diameter) ? m.silo_diameter : 1.0;
  const std::string hlabel = is_given(m.silo_diameter) ? "h/D_{silo}" : "h (m)";
  double top = fig.height_cm() - lay.text_cm;
  for (std::size_t ci = 0; ci < present.size(); ++ci) {
    const auto c = present[ci];
    const bool lowest = ci + 1 == present.size();
    const std::string name =
        fit.attributes.get_text("curve_" + std::to_string(c)).value_or("curve " + std::to_string(c));
    const auto block = dem_curve_block(curves, c, name, ds);
    // A panel 3 cm tall holds about 5 labelled ticks (gnuplot's own choice packed 12 into 0.6..1.7).
    double lo = INFINITY, hi = -INFINITY;
    for (std::size_t k = 0; k < block.values[1].size(); ++k)
      for (double v :
           {block.values[1][k] - block.values[2][k], block.values[1][k] + block.values[2][k], block.values[3][k]})
        if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
    const int bi = fig.add_data(block);
    const double bottom = top - DemReportLayout::curve_cm * lay.scale + (lowest ? 0.9 : 0.15);
    fig.add(detail::place(fig, {lay.left, lay.right, bottom, top - 0.15}));
    // A fit to several orifices names its curves "flow_rate (D = 46 mm)": the quantity labels the
    // axis, the orifice the measured points' key.
    const auto at = name.find(" (D = ");
    const std::string quantity = name.substr(0, at);
    const std::string orifice = at == std::string::npos ? "" : name.substr(at);
    const std::string ylabel = quantity == names::flow_rate                ? "Q (kg/s)"
                               : quantity == names::basal_force_normalized ? "F_{b}/W(D_{silo})"
                                                                           : quantity;
    fig.add("set xlabel " + quote(lowest ? hlabel : "") + " offset 0,0.4\nset format x " + quote(lowest ? "%g" : "") +
            "\nset ylabel " + quote(ylabel) +
            "\nset key top left Left reverse samplen 2\nset autoscale\nset offsets 0, 0, graph 0.1, graph 0.1" +
            (hi > lo ? "\nset ytics " + num(detail::nice_step(lo, hi, 5)) : "\nset ytics autofreq"));
    fig.add("plot " + data_ref(bi) + " using 1:2:3 with yerrorbars lt 1 pt 7 ps 0.45 lw 0.8 title " +
            quote("measured" + orifice) + ", " + data_ref(bi) +
            " using 1:4 with linespoints lt 2 pt 6 ps 0.45 lw 1.5 title \"DEM at the fit\"");
    top = bottom;
  }
  // The plane is drawn without the curves' offsets and without the text, which the panels repeated.
  fig.add("set offsets 0, 0, 0, 0\nunset label\nset ytics autofreq");
}

// The range the plane shows: the design's box, widened to the surrogate's map.
struct PlaneRange {
  double xlo, xhi, ylo, yhi;
};

// The surrogate's chi2 over the box, less its minimum and clipped at 25, as a colour map with its
// colour box right of the plane. Returns the plot element.
std::string add_chi2_map(Figure& fig, const results::Table& surface, const Plane& pl, const detail::Box& plane,
                         PlaneRange& range) {
  const double fw = fig.width_cm(), fh = fig.height_cm();
  const auto& sx = surface.at(pl.x_name).values;
  const auto& sy = surface.at(pl.y_name).values;
  const auto& sc = surface.at("chi2").values;
  const auto nx = static_cast<std::size_t>(surface.attributes.get("nx").value_or(0));
  const double cmin = detail::finite_min(sc);
  DataBlock b{"surrogate chi2 - its minimum over the box", {pl.x_name, pl.y_name, "delta_chi2"}, {sx, sy, {}}, nx};
  for (double v : sc) b.values[2].push_back(std::min(v - cmin, 25.0));
  range.xlo = std::min(range.xlo, detail::finite_min(sx)), range.xhi = std::max(range.xhi, detail::finite_max(sx));
  range.ylo = std::min(range.ylo, detail::finite_min(sy)), range.yhi = std::max(range.yhi, detail::finite_max(sy));
  std::string element = data_ref(fig.add_data(b)) + " using 1:2:3 with image notitle";
  fig.add("set palette defined (0 '#08306b', 0.1 '#2171b5', 0.3 '#6baed6', 0.6 '#c6dbef', 1 '#f7fbff')");
  fig.add(
      "set cbrange [0:25]\nset cbtics 5 scale 0.5\nset cblabel \"Δχ^2 (surrogate)\" offset 0.8,0\nset colorbox user "
      "origin screen " +
      num((plane.right + 0.25) / fw) + ", screen " + num(plane.bottom / fh) + " size screen " + num(0.25 / fw) +
      ", screen " + num((plane.top - plane.bottom) / fh));
  return element;
}

// The design runs as dots, the runs the fit excluded (clogged) as crosses. Returns whether any was excluded.
bool add_design_runs(Figure& fig, const Plane& pl, const std::vector<double>& dx, const std::vector<double>& dy,
                     const std::vector<double>& used, std::vector<std::string>& elements) {
  DataBlock pts{"design runs: used (1) or excluded (0)", {pl.x_name, pl.y_name, "used"}, {dx, dy, used}, 0};
  const int pi = fig.add_data(pts);
  elements.push_back(data_ref(pi) +
                     " using 1:($3 > 0.5 ? $2 : NaN) with points lc rgb '#000000' pt 7 ps 0.55 title \"design runs\"");
  bool any_excluded = false;
  for (double u : used) any_excluded = any_excluded || u < 0.5;
  if (any_excluded)
    elements.push_back(
        data_ref(pi) +
        " using 1:($3 > 0.5 ? NaN : $2) with points lc rgb '#D55E00' pt 2 ps 0.8 title \"excluded (clogged)\"");
  return any_excluded;
}

// The estimate as a square with its 68 % and 95 % ellipses (none without finite errors).
void add_estimate(Figure& fig, const Plane& pl, std::vector<std::string>& elements) {
  if (pl.sx > 0 && pl.sy > 0 && std::isfinite(pl.sx) && std::isfinite(pl.sy)) {
    elements.push_back(data_ref(fig.add_data(ellipse(pl, 0.6827))) +
                       " using 1:2 with lines lc rgb '#D55E00' lw 1.5 title \"68 %\"");
    elements.push_back(data_ref(fig.add_data(ellipse(pl, 0.9545))) +
                       " using 1:2 with lines lc rgb '#D55E00' lw 1 dt 2 title \"95 %\"");
  }
  DataBlock est{"the estimate", {pl.x_name, pl.y_name}, {{pl.x}, {pl.y}}, 0};
  elements.push_back(data_ref(fig.add_data(est)) + " using 1:2 with points lc rgb '#D55E00' pt 5 ps 0.8 title \"fit\"");
}

// The right answer, when --truth gives both of the plane's coordinates (a fit of synthetic data).
// Returns whether it was drawn.
bool add_truth(Figure& fig, const Plane& pl, const std::vector<std::pair<std::string, double>>& truth,
               std::vector<std::string>& elements) {
  double tx = NAN, ty = NAN;
  for (const auto& [name, value] : truth) {
    if (coordinate_name_of(name) == pl.x_name) tx = coordinate_of(name, value);
    if (coordinate_name_of(name) == pl.y_name) ty = coordinate_of(name, value);
  }
  if (!(std::isfinite(tx) && std::isfinite(ty))) return false;
  DataBlock tr{"the right answer", {pl.x_name, pl.y_name}, {{tx}, {ty}}, 0};
  elements.push_back(data_ref(fig.add_data(tr)) +
                     " using 1:2 with points lc rgb '#009E73' pt 9 ps 1.1 title \"truth\"");
  return true;
}

// The plane's legend as a caption above it (a key does not fit beside a single-column plane).
void add_plane_caption(Figure& fig, bool any_excluded, bool truth_drawn, double plane_top) {
  const double fw = fig.width_cm(), fh = fig.height_cm();
  const auto caption = detail::wrap_text(
      std::string("dots: design runs") + (any_excluded ? ", crosses: excluded" : "") +
          "; square: the fit, lines: its 68 % and 95 % ellipses" + (truth_drawn ? "; triangle: the right answer" : ""),
      fw - 1.2);
  for (std::size_t i = 0; i < caption.size(); ++i)
    fig.add("set label " + std::to_string(20 + i) + " " + quote_label(caption[i]) + " at screen " + num(0.15 / fw) +
            ", screen " +
            num((plane_top + 0.25 + DemReportLayout::line_cm * static_cast<double>(caption.size() - 1 - i)) / fh) +
            " left");
}

// The parameter plane at the bottom: the chi2 map, the design runs, the estimate, the right answer.
void add_parameter_plane(Figure& fig, const results::FitRecord& fit, const Plane& pl,
                         const std::vector<std::pair<std::string, double>>& truth, const DemReportLayout& lay) {
  const auto& design = *fit.table("design");
  const auto* surface = fit.table("surface");
  const double pbottom = detail::bottom_margin_cm, ptop = pbottom + DemReportLayout::plane_cm * lay.scale - 0.3;
  const double pright = lay.right - 1.6;  // room for the colour box
  fig.add(detail::place(fig, {lay.left, pright, pbottom, ptop}));
  const auto& dx = design.at(pl.x_name).values;
  const auto& dy = design.at(pl.y_name).values;
  const auto& used = design.at("used").values;
  PlaneRange range{detail::finite_min(dx), detail::finite_max(dx), detail::finite_min(dy), detail::finite_max(dy)};
  std::vector<std::string> elements;
  if (surface)
    elements.push_back(add_chi2_map(fig, *surface, pl, {lay.left, pright, pbottom, ptop}, range));
  else
    fig.add("unset colorbox");
  const bool any_excluded = add_design_runs(fig, pl, dx, dy, used, elements);
  add_estimate(fig, pl, elements);
  const bool truth_drawn = add_truth(fig, pl, truth, elements);
  fig.add("set xrange [" + num(range.xlo) + ":" + num(range.xhi) + "]\nset yrange [" + num(range.ylo) + ":" +
          num(range.yhi) + "]");
  fig.add("set xlabel " + quote(coordinate_label(pl.x_name)) + " offset 0,0.4\nset ylabel " +
          quote(coordinate_label(pl.y_name)) + "\nset format x \"%g\"\nset format y \"%g\"\nunset key");
  add_plane_caption(fig, any_excluded, truth_drawn, ptop);
  fig.add(detail::plot_command(elements));
}

// The DEM fit's report: the text, a panel per fitted curve, and the parameter plane.
void dem_fit_report(const results::Run& run, const results::FitRecord& fit, const FitReportOptions& o,
                    const Output& out) {
  const Plane pl = plane_of(fit, *fit.table("design"), o.file);
  const DemCurves curves(fit.residuals);  // a missing column is an error before any layout
  const auto present = curves_present(curves);
  const auto lines = dem_fit_lines(fit, pl, *fit.table("design"), width_cm(out.width));
  DemReportLayout lay(lines.size(), present.size());
  Figure fig("DEM fit report", out.width, detail::height_or(out, lay.natural_cm));
  fig.set_command(out.command);
  lay.fit_to(fig);
  add_text_lines(fig, lines, DemReportLayout::line_cm);
  fig.add("set multiplot");
  add_curve_panels(fig, fit, curves, present, run.metadata, lay);
  add_parameter_plane(fig, fit, pl, o.truth, lay);
  fig.render(out.path);
}

// ---- the report of any other fit ---------------------------------------------------------------

// The fit the report is about: the one --fit names, or the file's only one.
const results::FitRecord& chosen_fit(const results::Run& run, const FitReportOptions& o) {
  if (run.fits.empty()) throw InputError(o.file.string() + ": no fits under /fits");
  if (o.fit.empty()) {
    if (run.fits.size() > 1) {
      std::string names;
      for (const auto& f : run.fits) names += (names.empty() ? "" : ", ") + f.name;
      throw InputError(o.file.string() + ": several fits (" + names + "); choose one with --fit");
    }
    return run.fits.front();
  }
  const results::FitRecord* fit = nullptr;
  for (const auto& f : run.fits)
    if (f.name == o.fit) fit = &f;
  if (!fit) throw InputError(o.file.string() + ": no /fits/" + o.fit);
  return *fit;
}

// The abscissa in the paper's reduced units where the metadata allow (h/D_silo, D/d), else as recorded.
struct Abscissa {
  double factor = 1;
  std::string label;
};

Abscissa reduced_abscissa(const results::Column& ax, const results::Metadata& m) {
  Abscissa a;
  a.label = ax.name + (ax.unit.empty() || ax.unit == "1" ? "" : " (" + ax.unit + ")");
  if (ax.name == names::fill_height && is_given(m.silo_diameter)) {
    a.factor = 1 / m.silo_diameter, a.label = "h/D_{silo}";
  } else if (ax.name == "orifice_diameter" && is_given(m.grain_diameter)) {
    a.factor = 1 / m.grain_diameter, a.label = "D/d";
  } else if (ax.name == names::time) {
    a.label = "t (s)";
  } else {
    a.label = quote_label(a.label).substr(1, quote_label(a.label).size() - 2);
  }
  return a;
}

// x, data, model and residual, sorted by abscissa so that the model is one line. The residual is the
// recorded one (which may be weighted), else data - model.
DataBlock fit_block(const results::FitRecord& fit, const results::Column& ax, double xf, const results::Column& data,
                    const results::Column& model) {
  const auto& t = fit.residuals;
  std::vector<double> res(t.rows());
  const auto* r = t.find("residual");
  for (std::size_t i = 0; i < res.size(); ++i) res[i] = r ? r->values[i] : data.values[i] - model.values[i];
  std::vector<std::size_t> idx(t.rows());
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return ax.values[a] < ax.values[b]; });
  DataBlock b{"fit " + fit.name + ": " + fit.model, {"x", "data", "model", "residual"}, {{}, {}, {}, {}}, 0};
  for (std::size_t i : idx) {
    b.values[0].push_back(ax.values[i] * xf);
    b.values[1].push_back(data.values[i]);
    b.values[2].push_back(model.values[i]);
    b.values[3].push_back(res[i]);
  }
  return b;
}

// Text lines of at most `wrap` characters: a long line is cut at its last space in the second half
// (else at `wrap`), and its continuations are indented.
struct WrappedLines {
  std::size_t wrap;
  std::vector<std::string> lines;
  void add(const std::string& text) {
    std::string rest = text;
    while (rest.size() > wrap) {
      std::size_t cut = rest.rfind(' ', wrap);
      if (cut == std::string::npos || cut < wrap / 2) cut = wrap;
      lines.push_back(rest.substr(0, cut));
      rest = "    " + rest.substr(rest[cut] == ' ' ? cut + 1 : cut);
    }
    lines.push_back(rest);
  }
};

// The parameter lines, above the panels, wrapped to the figure width (about 2 characters per cm at 10 pt).
std::vector<std::string> fit_lines(const results::FitRecord& fit, Width width) {
  WrappedLines text{static_cast<std::size_t>(width_cm(width) * 5.2), {}};
  text.add("fit " + fit.name + " (" + results::to_string(fit.termination) + ")" + (fit.model.empty() ? "" : ":"));
  if (!fit.model.empty()) text.add("    " + fit.model);
  for (const auto& p : fit.parameters) {
    std::string u = p.unit.empty() || p.unit == "1" ? "" : " " + p.unit;
    text.add(p.name + " = " + with_error(p.value, p.std_error) + u + (p.fixed ? " (fixed)" : ""));
  }
  char tail[160];
  std::snprintf(tail, sizeof tail, "%d iterations, %d residuals, final cost %.3g", fit.iterations, fit.num_residuals,
                fit.final_cost);
  text.add(tail);
  return text.lines;
}

// The upper panel: the data as points and the best fit as a line, over the data's x range (padded).
void add_model_panel(Figure& fig, int bi, const DataBlock& b, const std::string& ordinate, const detail::Box& box) {
  const double xmin = detail::finite_min(b.values[0]), xmax = detail::finite_max(b.values[0]);
  const double pad = 0.03 * (xmax - xmin > 0 ? xmax - xmin : 1);
  fig.add("set multiplot\nset xrange [" + num(xmin - pad) + ":" + num(xmax + pad) + "]");
  fig.add(detail::place(fig, box));
  fig.add("set format x \"\"\nset ylabel " + quote(ordinate) +
          "\nset key top left reverse Left\nset yrange [*:*]\nset offsets 0, 0, graph 0.1, 0");
  fig.add("plot " + data_ref(bi) + " using 1:2 with points lt 1 pt 6 ps 0.6 title \"data\", " + data_ref(bi) +
          " using 1:3 with lines lt 2 lw 1.5 title \"best fit\"");
}

// The lower panel: the residuals as impulses on a range symmetric about 0, with three labelled tics.
void add_residual_panel(Figure& fig, int bi, const std::vector<double>& residuals, const std::string& xlabel,
                        const std::string& data_unit, const detail::Box& box) {
  double rmax = 0;
  for (double v : residuals)
    if (std::isfinite(v)) rmax = std::max(rmax, std::abs(v));
  if (rmax == 0) rmax = 1;
  fig.add("unset label\nset offsets 0, 0, 0, 0\n" + detail::place(fig, box));
  const double step = detail::nice_step(-rmax, rmax, 3);
  const std::string res_unit = data_unit.empty() || data_unit == "1" ? "" : " (" + data_unit + ")";
  fig.add("set format x \"%g\"\nset xlabel " + quote(xlabel) + "\nset ylabel " + quote("resid." + res_unit) +
          "\nset yrange [" + num(-1.3 * step) + ":" + num(1.3 * step) + "]\nset ytics (" + quote(num(-step)) + " " +
          num(-step) + ", \"0\" 0, " + quote(num(step)) + " " + num(step) + ")\nset mytics 2\nunset key");
  fig.add("plot " + data_ref(bi) + " using 1:4 with impulses lt 1 lw 0.7, " + data_ref(bi) +
          " using 1:4 with points lt 1 pt 7 ps 0.3, 0 with lines lt -1 lw 0.5");
}

}  // namespace

void fit_report(const FitReportOptions& o, const Output& out) {
  detail::check(o.validate());
  detail::check(out.validate());
  const auto run = detail::load(o.file);
  const auto& fit = chosen_fit(run, o);
  // A DEM fit (a design of runs, residuals per curve against h) has its own report.
  if (fit.table("design") && fit.residuals.has("curve") && fit.residuals.has(names::fill_height)) {
    dem_fit_report(run, fit, o, out);
    return;
  }
  const auto& t = fit.residuals;
  const auto* data = t.find("data");
  const auto* model = t.find("model");
  if (t.rows() == 0 || !data || !model)
    throw InputError(o.file.string() + ": /fits/" + fit.name + " has no residuals table with data and model");
  const results::Column* ax = t.find("abscissa");
  if (!ax) ax = &t.columns.front();
  const Abscissa abscissa = reduced_abscissa(*ax, run.metadata);
  const DataBlock b = fit_block(fit, *ax, abscissa.factor, *data, *model);
  const auto lines = fit_lines(fit, out.width);

  const double line_cm = detail::key_line_cm;
  const double text_cm = line_cm * static_cast<double>(lines.size()) + 0.25;
  Figure fig("fit report", out.width, detail::height_or(out, 7.0 + text_cm));
  fig.set_command(out.command);
  const int bi = fig.add_data(b);
  const double fw = fig.width_cm(), fh = fig.height_cm();
  const double left = detail::left_margin_cm + 0.25, right = fw - detail::edge_margin_cm;
  const double top = fh - text_cm - 0.1, bottom = detail::bottom_margin_cm;
  const double split = bottom + (top - bottom - 0.15) * 0.36;  // residual panel: under a third of the height
  add_text_lines(fig, lines, line_cm);
  add_model_panel(fig, bi, b, ordinate_label(fit, *data), {left, right, split + 0.15, top});
  add_residual_panel(fig, bi, b.values[3], abscissa.label, data->unit, {left, right, bottom, split});
  fig.render(out.path);
}

}  // namespace silo::analysis::plot
