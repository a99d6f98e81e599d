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
    std::snprintf(buf, sizeof buf, "%.*e ± %.1e", std::max(1, static_cast<int>(mag) + digits), v, e);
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

}  // namespace

void fit_report(const FitReportOptions& o, const Output& out) {
  detail::check(o.validate());
  detail::check(out.validate());
  const auto run = detail::load(o.file);
  if (run.fits.empty()) throw InputError(o.file.string() + ": no fits under /fits");
  const results::FitRecord* fit = nullptr;
  if (o.fit.empty()) {
    if (run.fits.size() > 1) {
      std::string names;
      for (const auto& f : run.fits) names += (names.empty() ? "" : ", ") + f.name;
      throw InputError(o.file.string() + ": several fits (" + names + "); choose one with --fit");
    }
    fit = &run.fits.front();
  } else {
    for (const auto& f : run.fits)
      if (f.name == o.fit) fit = &f;
    if (!fit) throw InputError(o.file.string() + ": no /fits/" + o.fit);
  }
  const auto& t = fit->residuals;
  const auto* data = t.find("data");
  const auto* model = t.find("model");
  if (t.rows() == 0 || !data || !model)
    throw InputError(o.file.string() + ": /fits/" + fit->name + " has no residuals table with data and model");
  const results::Column* ax = t.find("abscissa");
  if (!ax) ax = &t.columns.front();
  // Abscissa in the paper's reduced units where the metadata allow.
  const auto& m = run.metadata;
  double xf = 1;
  std::string xlabel = ax->name + (ax->unit.empty() || ax->unit == "1" ? "" : " (" + ax->unit + ")");
  if (ax->name == names::fill_height && is_given(m.silo_diameter)) {
    xf = 1 / m.silo_diameter, xlabel = "h/D_{silo}";
  } else if (ax->name == "orifice_diameter" && is_given(m.grain_diameter)) {
    xf = 1 / m.grain_diameter, xlabel = "D/d";
  } else if (ax->name == names::time) {
    xlabel = "t (s)";
  } else {
    xlabel = quote_label(xlabel).substr(1, quote_label(xlabel).size() - 2);
  }
  std::vector<double> res(t.rows());
  const auto* r = t.find("residual");
  for (std::size_t i = 0; i < res.size(); ++i) res[i] = r ? r->values[i] : data->values[i] - model->values[i];
  // Sorted by abscissa so the model is one line.
  std::vector<std::size_t> idx(t.rows());
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return ax->values[a] < ax->values[b]; });
  DataBlock b{"fit " + fit->name + ": " + fit->model, {"x", "data", "model", "residual"}, {{}, {}, {}, {}}, 0};
  for (std::size_t i : idx) {
    b.values[0].push_back(ax->values[i] * xf);
    b.values[1].push_back(data->values[i]);
    b.values[2].push_back(model->values[i]);
    b.values[3].push_back(res[i]);
  }

  // The parameter lines, above the panels, wrapped to the figure width (about 2 characters per cm at 8 pt).
  const std::size_t wrap = static_cast<std::size_t>(width_cm(out.width) * 5.2);
  std::vector<std::string> lines;
  auto add_wrapped = [&](const std::string& text) {
    std::string rest = text;
    while (rest.size() > wrap) {
      std::size_t cut = rest.rfind(' ', wrap);
      if (cut == std::string::npos || cut < wrap / 2) cut = wrap;
      lines.push_back(rest.substr(0, cut));
      rest = "    " + rest.substr(rest[cut] == ' ' ? cut + 1 : cut);
    }
    lines.push_back(rest);
  };
  add_wrapped("fit " + fit->name + " (" + results::to_string(fit->termination) + ")" +
              (fit->model.empty() ? "" : ":"));
  if (!fit->model.empty()) add_wrapped("    " + fit->model);
  std::string params;
  for (const auto& p : fit->parameters) {
    std::string u = p.unit.empty() || p.unit == "1" ? "" : " " + p.unit;
    add_wrapped(p.name + " = " + with_error(p.value, p.std_error) + u + (p.fixed ? " (fixed)" : ""));
  }
  char tail[160];
  std::snprintf(tail, sizeof tail, "%d iterations, %d residuals, final cost %.3g", fit->iterations,
                fit->num_residuals, fit->final_cost);
  add_wrapped(tail);

  const double line_cm = 0.36;
  const double text_cm = line_cm * static_cast<double>(lines.size()) + 0.25;
  Figure fig("fit report", out.width, detail::height_or(out, 7.0 + text_cm));
  fig.set_command(out.command);
  const int bi = fig.add_data(b);
  const double fw = fig.width_cm(), fh = fig.height_cm();
  const double left = detail::left_margin_cm + 0.25, right = fw - detail::edge_margin_cm;
  const double top = fh - text_cm - 0.1, bottom = detail::bottom_margin_cm;
  const double split = bottom + (top - bottom - 0.15) * 0.36;  // residual panel: under a third of the height
  for (std::size_t i = 0; i < lines.size(); ++i)
    fig.add("set label " + std::to_string(i + 1) + " " + quote_label(lines[i]) + " at screen " + num(0.15 / fw) +
            ", screen " + num((fh - 0.3 - line_cm * static_cast<double>(i)) / fh) + " left");
  const double xmin = detail::finite_min(b.values[0]), xmax = detail::finite_max(b.values[0]);
  const double pad = 0.03 * (xmax - xmin > 0 ? xmax - xmin : 1);
  fig.add("set multiplot\nset xrange [" + num(xmin - pad) + ":" + num(xmax + pad) + "]");
  fig.add(detail::place(fig, {left, right, split + 0.15, top}));
  fig.add("set format x \"\"\nset ylabel " + quote(ordinate_label(*fit, *data)) +
          "\nset key top left reverse Left\nset yrange [*:*]\nset offsets 0, 0, graph 0.1, 0");
  fig.add("plot " + data_ref(bi) + " using 1:2 with points lt 1 pt 6 ps 0.6 title \"data\", " + data_ref(bi) +
          " using 1:3 with lines lt 2 lw 1.5 title \"best fit\"");
  double rmax = 0;
  for (double v : b.values[3])
    if (std::isfinite(v)) rmax = std::max(rmax, std::abs(v));
  if (rmax == 0) rmax = 1;
  fig.add("unset label\nset offsets 0, 0, 0, 0\n" + detail::place(fig, {left, right, bottom, split}));
  const double step = detail::nice_step(-rmax, rmax, 3);
  const std::string res_unit = data->unit.empty() || data->unit == "1" ? "" : " (" + data->unit + ")";
  fig.add("set format x \"%g\"\nset xlabel " + quote(xlabel) + "\nset ylabel " + quote("resid." + res_unit) +
          "\nset yrange [" + num(-1.3 * step) + ":" + num(1.3 * step) + "]\nset ytics (" + quote(num(-step)) + " " +
          num(-step) + ", \"0\" 0, " + quote(num(step)) + " " + num(step) + ")\nset mytics 2\nunset key");
  fig.add("plot " + data_ref(bi) + " using 1:4 with impulses lt 1 lw 0.7, " + data_ref(bi) +
          " using 1:4 with points lt 1 pt 7 ps 0.3, 0 with lines lt -1 lw 0.5");
  fig.render(out.path);
}

}  // namespace silo::analysis::plot
