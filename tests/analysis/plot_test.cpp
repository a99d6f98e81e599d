// Figure tests: each kind is made from small synthetic files; its PNG is decoded (zlib, by
// png_stats.py) and must be the journal size and non-trivial; the .gp alone remakes the same pixels.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <tuple>

#include "plot_samples.hpp"
#include "silo/analysis/plot/figures.hpp"
#include "silo/core/error.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
namespace plot = silo::analysis::plot;
using namespace plot_samples;

namespace {

struct PngStats {
  long width = 0, height = 0, nonwhite = 0, colours = 0;
  std::string hash;
};

PngStats png_stats(const fs::path& png) {
  int code = 0;
  const std::string out = run_command(
      std::string(SILO_PYTHON3) + " " + SILO_SOURCE_DIR + "/tests/analysis/png_stats.py '" + png.string() + "'", &code);
  EXPECT_EQ(code, 0) << out;
  PngStats s;
  std::istringstream in(out);
  in >> s.width >> s.height >> s.nonwhite >> s.colours >> s.hash;
  return s;
}

long px(double cm) { return std::lround(cm / 2.54 * plot::house_style().png_dpi); }

class PlotTest : public ::testing::Test {
 protected:
  TempDir dir;
  fs::path file(const std::string& name, const silo::results::Run& run) {
    const fs::path p = dir.path / name;
    silo::results::write(p, run);
    return p;
  }
  plot::Output output(const std::string& name, plot::Width w = plot::Width::single) {
    plot::Output o;
    o.path = dir.path / name;
    o.width = w;
    o.command = "plot_tests";
    return o;
  }
  // The four outputs exist, the PNG is the journal width and has ink and colour; the .gp alone
  // remakes the same picture.
  void expect_figure(const std::string& name, double width_cm, long min_colours = 8) {
    for (const char* ext : {".pdf", ".png", ".gp", ".dat"})
      ASSERT_TRUE(fs::exists(dir.path / (name + ext))) << name << ext;
    std::ifstream pdf(dir.path / (name + ".pdf"), std::ios::binary);
    std::string magic(4, '\0');
    pdf.read(magic.data(), 4);
    EXPECT_EQ(magic, "%PDF");
    EXPECT_GT(fs::file_size(dir.path / (name + ".pdf")), 3000u);
    EXPECT_GT(fs::file_size(dir.path / (name + ".png")), 5000u);
    const auto s = png_stats(dir.path / (name + ".png"));
    EXPECT_EQ(s.width, px(width_cm));
    EXPECT_GT(s.height, 200);
    const double ink = static_cast<double>(s.nonwhite) / static_cast<double>(s.width * s.height);
    EXPECT_GT(ink, 0.02) << name << ": almost blank";
    EXPECT_LT(ink, 0.9) << name << ": almost all ink";
    EXPECT_GE(s.colours, min_colours) << name << ": too few colours for a figure with curves";
    // No temporary files left behind.
    for (const auto& e : fs::directory_iterator(dir.path))
      EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
    // Retouchable: remove the figure, run gnuplot on the script alone, get the same pixels.
    fs::remove(dir.path / (name + ".png"));
    fs::remove(dir.path / (name + ".pdf"));
    plot::run_gnuplot(dir.path, name + ".gp");
    ASSERT_TRUE(fs::exists(dir.path / (name + ".pdf")));
    const auto again = png_stats(dir.path / (name + ".png"));
    EXPECT_EQ(again.hash, s.hash) << name << ": the .gp alone does not reproduce the figure";
  }
};

void expect_one_line_error(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no error; expected one mentioning " << needle;
  } catch (const silo::Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(needle), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

}  // namespace

TEST_F(PlotTest, DischargeOverlaysExperimentsWithBandsAgainstHeight) {
  plot::DischargeOptions o;
  o.files = {file("hard.h5", hard_discharge(0.02, 150)), file("soft.h5", soft_discharge(0.028, 150))};
  plot::discharge(o, output("discharge"));
  expect_figure("discharge", 8.6);
  std::ifstream gp(dir.path / "discharge.gp");
  const std::string script((std::istreambuf_iterator<char>(gp)), std::istreambuf_iterator<char>());
  EXPECT_NE(script.find("filledcurves"), std::string::npos);  // error bands of the averages
  EXPECT_NE(script.find("hydrostatic"), std::string::npos);
  EXPECT_NE(script.find("peas, D/d = 2.89, 4 runs"), std::string::npos);
  EXPECT_NE(script.find("8.6cm"), std::string::npos);
}

TEST_F(PlotTest, DischargeAgainstTimeDoubleWidth) {
  plot::DischargeOptions o;
  o.files = {file("hard.h5", hard_discharge(0.02, 150))};
  o.abscissa = "time";
  o.labels = {"peas_1 {x}"};  // enhanced-text specials are escaped
  plot::discharge(o, output("discharge_t", plot::Width::double_column));
  expect_figure("discharge_t", 17.8);
}

TEST_F(PlotTest, DischargeDataFileHoldsTheCurvesInPlottingUnits) {
  auto run = hard_discharge(0.02, 100);
  plot::DischargeOptions o;
  o.files = {file("hard.h5", run)};
  plot::discharge(o, output("d"));
  std::ifstream dat(dir.path / "d.dat");
  std::string line;
  while (std::getline(dat, line) && (line.empty() || line[0] == '#')) {
  }
  std::istringstream row(line);
  double x = 0, q = 0;
  row >> x >> q;
  const auto& t = *run.discharge;
  EXPECT_NEAR(x, t.at("fill_height").values[0] / silo_diameter, 1e-5);
  EXPECT_NEAR(q, t.at("flow_rate_grains").values[0], 1e-4 * q);
}

TEST_F(PlotTest, FrictionSweepHardAndSoft) {
  plot::FrictionSweepOptions o;
  for (double mu : {0.03, 0.3, 0.9}) {
    o.files.push_back(file("h" + std::to_string(mu) + ".h5", sweep_run(5e8, mu, 120)));
    o.files.push_back(file("s" + std::to_string(mu) + ".h5", sweep_run(1.25e5, mu, 120)));
  }
  o.files.push_back(file("h0.3_second_filling.h5", sweep_run(5e8, 0.3, 120)));
  plot::friction_sweep(o, output("sweep", plot::Width::double_column));
  expect_figure("sweep", 17.8);
  {
    // Two fillings of one mu share one key entry: one title per group panel (hard, soft), not three.
    std::ifstream gp(dir.path / "sweep.gp");
    const std::string script((std::istreambuf_iterator<char>(gp)), std::istreambuf_iterator<char>());
    std::size_t keyed = 0;
    for (auto at = script.find("title \"μ = 0.3\""); at != std::string::npos;
         at = script.find("title \"μ = 0.3\"", at + 1))
      ++keyed;
    EXPECT_EQ(keyed, 2u) << "the hard panel keys its two mu = 0.3 fillings once";
  }
  // The summary block: Q_0 of the hard runs is 260/(1+1.2 mu) and the hard gradient ~0.
  std::ifstream dat(dir.path / "sweep.dat");
  std::string all((std::istreambuf_iterator<char>(dat)), std::istreambuf_iterator<char>());
  const auto at = all.find(": hard: Y_{m}");  // the comment line of the hard summary block
  ASSERT_NE(at, std::string::npos);
  std::istringstream rows(all.substr(all.find('\n', all.find('\n', at) + 1) + 1));
  double mu = 0, q0 = 0, grad = 0;
  rows >> mu >> q0 >> grad;
  EXPECT_NEAR(mu, 0.03, 1e-9);
  EXPECT_NEAR(q0, 260 / (1 + 1.2 * 0.03), 0.02 * q0);
  EXPECT_NEAR(grad, 0, 0.05 * q0);
}

TEST_F(PlotTest, FieldColourMapsMirroredAndBlankWhereEmpty) {
  plot::FieldMapOptions o;
  o.file = file("fields.h5", fields(true, 8, 40));
  plot::field_maps(o, output("maps"));
  expect_figure("maps", 8.6, 30);
  // Mirrored: the data holds -r and +r; empty cells (phi < 1 %) are NaN, drawn white.
  std::ifstream dat(dir.path / "maps.dat");
  std::string all((std::istreambuf_iterator<char>(dat)), std::istreambuf_iterator<char>());
  EXPECT_NE(all.find("-0.46875 "), std::string::npos);
  EXPECT_NE(all.find("0.46875 "), std::string::npos);
  EXPECT_NE(all.find(" NaN\n"), std::string::npos);
}

TEST_F(PlotTest, FieldMapsChooseFrameByHeight) {
  plot::FieldMapOptions o;
  o.file = file("fields.h5", fields(false, 8, 40));
  o.choice.height_over_silo = 2.0;
  plot::field_maps(o, output("maps_h2"));
  std::ifstream gp(dir.path / "maps_h2.gp");
  const std::string script((std::istreambuf_iterator<char>(gp)), std::istreambuf_iterator<char>());
  EXPECT_NE(script.find("h/D_{silo} = 2,"), std::string::npos);
  o.choice.frame = 9;
  expect_one_line_error([&] { plot::field_maps(o, output("bad")); }, "frame 9 out of range");
}

TEST_F(PlotTest, VerticalProfilesWithPolynomialMaxima) {
  plot::ProfileOptions o;
  o.file = file("fields.h5", fields(true, 8, 60));
  plot::profiles(o, output("profiles"));
  expect_figure("profiles", 8.6, 30);
  // The maxima block: each maximum lies inside its column, above the orifice.
  std::ifstream dat(dir.path / "profiles.dat");
  std::string all((std::istreambuf_iterator<char>(dat)), std::istreambuf_iterator<char>());
  const auto at = all.find("maxima of the polynomial fits");
  ASSERT_NE(at, std::string::npos);
  std::istringstream rows(all.substr(all.find('\n', all.find('\n', at) + 1) + 1));
  double z = 0, p = 0, h = 0;
  int n = 0;
  while (rows >> z >> p >> h) {
    EXPECT_GT(z, 0.0);
    EXPECT_LT(z, h);
    EXPECT_GT(p, 0.0);
    ++n;
  }
  EXPECT_EQ(n, 4);
}

TEST_F(PlotTest, FitReportWithResidualsAndParameters) {
  plot::FitReportOptions o;
  o.file = file("bev.h5", beverloo(10));
  plot::fit_report(o, output("fit"));
  expect_figure("fit", 8.6);
  std::ifstream gp(dir.path / "fit.gp");
  const std::string script((std::istreambuf_iterator<char>(gp)), std::istreambuf_iterator<char>());
  EXPECT_NE(script.find("beverloo\\\\_c = 0.580 ± 0.021"), std::string::npos);
  EXPECT_NE(script.find("fit beverloo (converged)"), std::string::npos);
  EXPECT_NE(script.find("9 iterations, 10 residuals"), std::string::npos);
}

namespace {
// The rows of the .dat block whose comment contains `what`.
std::vector<std::vector<double>> dat_block(const fs::path& dat, const std::string& what) {
  std::ifstream in(dat);
  std::string line;
  std::vector<std::vector<double>> rows;
  bool inside = false;
  while (std::getline(in, line)) {
    if (line.rfind("# index ", 0) == 0) {
      if (inside) break;
      inside = line.find(what) != std::string::npos;
      continue;
    }
    if (!inside || line.empty() || line[0] == '#') continue;
    std::istringstream row(line);
    std::vector<double> v;
    std::string cell;
    while (row >> cell) v.push_back(cell == "NaN" ? std::nan("") : std::stod(cell));
    rows.push_back(v);
  }
  return rows;
}
}  // namespace

// The figures' data read back from the .dat against the input curves: a wrong column, scale or
// order fails here, not only a missing figure.
TEST_F(PlotTest, FillingWithJanssenFit) {
  plot::FillingOptions o;
  const auto run = filling(80);
  o.files = {file("filling.h5", run)};
  plot::filling(o, output("filling"));
  expect_figure("filling", 8.6);
  std::ifstream gp(dir.path / "filling.gp");
  const std::string script((std::istreambuf_iterator<char>(gp)), std::istreambuf_iterator<char>());
  EXPECT_NE(script.find("Janssen fit, λ/D_{silo} = 0.55"), std::string::npos);
  const auto dat = dir.path / "filling.dat";
  const auto& t = *run.filling;
  const double w_full = *t.attributes.get("weight_full");
  const auto data = dat_block(dat, "index 0:");
  ASSERT_EQ(data.size(), 80u);
  const auto& fit = run.fits.front();
  const auto model = dat_block(dat, "Janssen fit");
  ASSERT_EQ(model.size(), 80u);
  for (const std::size_t k : {0ul, 41ul, 79ul}) {
    EXPECT_NEAR(data[k][0], t.at("fill_height").values[k] / silo_diameter, 1e-6) << k;
    EXPECT_NEAR(data[k][1], t.at("basal_force").values[k] / w_full, 1e-6) << k;
    EXPECT_NEAR(model[k][0], fit.residuals.at("fill_height").values[k] / silo_diameter, 1e-6) << k;
    EXPECT_NEAR(model[k][1], fit.residuals.at("model").values[k] / w_full, 1e-6) << k;
  }
}

TEST_F(PlotTest, FlowRateAgainstStressAndPressureGradient) {
  plot::OrificeOptions o;
  const auto soft = fields(true, 4, 20), hard = fields(false, 4, 20);
  o.files = {file("soft.h5", soft), file("hard.h5", hard)};
  plot::flow_rate_stress(o, output("stress"));
  expect_figure("stress", 8.6);
  plot::pressure_gradient(o, output("gradient"));
  expect_figure("gradient", 8.6);
  // One block a file, in the files' order: Q in grains/s against sigma~_zz, dp/L against h/D_silo.
  for (std::size_t i = 0; i < 2; ++i) {
    const auto& run = i == 0 ? soft : hard;
    const auto& t = run.tables.at("orifice");
    const auto stress = dat_block(dir.path / "stress.dat", "index " + std::to_string(i) + ":");
    const auto gradient = dat_block(dir.path / "gradient.dat", "index " + std::to_string(i) + ":");
    ASSERT_EQ(stress.size(), t.rows());
    ASSERT_EQ(gradient.size(), t.rows());
    const double g_max =
        *std::max_element(t.at("pressure_gradient").values.begin(), t.at("pressure_gradient").values.end());
    const double scale = g_max >= 2e3 ? 1e-3 : 1.0;  // kPa/m above 2 kPa/m
    for (std::size_t k = 0; k < t.rows(); ++k) {
      EXPECT_NEAR(stress[k][0], t.at("stress_zz_normalized").values[k], 1e-6);
      EXPECT_NEAR(stress[k][1], t.at("flow_rate").values[k] / run.metadata.unit_grain_mass, 1e-4 * stress[k][1]);
      EXPECT_NEAR(gradient[k][0], t.at("fill_height").values[k] / silo_diameter, 1e-6);
      EXPECT_NEAR(gradient[k][1], t.at("pressure_gradient").values[k] * scale, 1e-5 * std::fabs(gradient[k][1]));
    }
  }
}

TEST_F(PlotTest, HydraulicCoefficientAgainstOrificeSize) {
  plot::HydraulicOptions o;
  o.files = {file("a.h5", hydraulic(3.04, 6.2e-4, 3e-5)), file("b.h5", hydraulic(5, 7.6e-4, 3e-5)),
             file("c.h5", hydraulic(6.5, 8e-4, 3e-5))};
  plot::hydraulic_coefficient(o, output("k"));
  expect_figure("k", 8.6, 6);
  // One point a file: (D/d, K, its error) as recorded, K in units of 1e-4 (the column says so).
  const auto k = dat_block(dir.path / "k.dat", "hydraulic coefficient per file");
  ASSERT_EQ(k.size(), 3u);
  const double d_over[] = {3.04, 5, 6.5}, kk[] = {6.2e-4, 7.6e-4, 8e-4};
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR(k[i][0], d_over[i], 1e-6);
    EXPECT_NEAR(k[i][1], kk[i] * 1e4, 1e-6);
    EXPECT_NEAR(k[i][2], 3e-5 * 1e4, 1e-7);
  }
  std::ifstream dat(dir.path / "k.dat");
  const std::string text((std::istreambuf_iterator<char>(dat)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("K[1e-4 m^3 s/kg]"), std::string::npos) << text.substr(0, 400);
}

// A fit to two orifices names its curves with their orifice: the panel's axis still says the
// quantity, the measured points' key the orifice.
TEST_F(PlotTest, DemFitReportOfTwoOrificesLabelsQuantityAndOrifice) {
  auto run = dem_fit_record();
  run.fits.front().attributes.set("curve_0", "flow_rate (D = 46 mm)");
  plot::FitReportOptions o;
  o.file = file("dem2.h5", run);
  plot::fit_report(o, output("dem2"));
  std::ifstream in(dir.path / "dem2.gp");
  const std::string gp((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(gp.find("set ylabel \"Q (kg/s)\""), std::string::npos) << gp.substr(0, 2000);
  EXPECT_NE(gp.find("title \"measured (D = 46 mm)\""), std::string::npos);
  EXPECT_EQ(gp.find("ylabel \"flow_rate"), std::string::npos);
}

TEST_F(PlotTest, DemFitReportDrawsTheCurvesTheDesignTheChi2MapAndTheEllipses) {
  plot::FitReportOptions o;
  o.file = file("dem.h5", dem_fit_record());
  o.truth = {{"youngs_modulus", 1.25e5}, {"restitution", 0.5}};
  plot::fit_report(o, output("dem"));
  expect_figure("dem", 8.6);
  const auto dat = dir.path / "dem.dat";
  const auto run = dem_fit_record();
  const auto& fit = run.fits.front();
  // the curves: Q and F_b/W apart, against h/D_silo, with the data, band and model as recorded
  const auto q = dat_block(dat, "flow_rate, measured and fitted");
  ASSERT_EQ(q.size(), 10u);
  EXPECT_NEAR(q[3][0], fit.residuals.at("fill_height").values[3] / run.metadata.silo_diameter, 1e-5);
  EXPECT_NEAR(q[3][1], fit.residuals.at("data").values[3], 1e-5);
  EXPECT_NEAR(q[3][3], fit.residuals.at("model").values[3], 1e-5);
  EXPECT_EQ(dat_block(dat, "basal_force_normalized, measured and fitted").size(), 10u);
  // the map: chi2 minus its minimum over the grid, clipped at 25; its minimum is where we put it
  const auto map = dat_block(dat, "surrogate chi2");
  ASSERT_EQ(map.size(), 41u * 41u);
  double best = 1e300, bx = 0, by = 0;
  for (const auto& r : map) {
    EXPECT_GE(r[2], 0.0);
    EXPECT_LE(r[2], 25.0);
    if (r[2] < best) best = r[2], bx = r[0], by = r[1];
  }
  EXPECT_NEAR(best, 0.0, 1e-9);
  EXPECT_NEAR(bx, 5.2, 0.03);
  EXPECT_NEAR(by, 0.55, 0.01);
  // the design: 8 runs, the excluded one flagged
  const auto design = dat_block(dat, "design runs");
  ASSERT_EQ(design.size(), 8u);
  EXPECT_EQ(design[4][2], 0.0);
  EXPECT_EQ(design[3][2], 1.0);
  // the ellipses: every point at Mahalanobis distance^2 = -2 ln(1 - coverage) of the estimate,
  // computed here from the record's errors and correlation
  const double sx = 0.08, sy = 0.06, rho = -0.6;
  for (const auto& [what, d2] : {std::pair<std::string, double>{"holding 0.6827", 2.2957},
                                 std::pair<std::string, double>{"holding 0.9545", 6.1801}}) {
    const auto e = dat_block(dat, what);
    ASSERT_GT(e.size(), 50u) << what;
    for (const auto& r : e) {
      const double u = (r[0] - 5.2) / sx, v = (r[1] - 0.55) / sy;
      EXPECT_NEAR((u * u - 2 * rho * u * v + v * v) / (1 - rho * rho), d2, 2e-3 * d2) << what;
    }
  }
  const auto truth = dat_block(dat, "the right answer");
  ASSERT_EQ(truth.size(), 1u);
  EXPECT_NEAR(truth[0][0], std::log10(1.25e5), 1e-5);
  EXPECT_NEAR(truth[0][1], 0.5, 1e-9);
  std::ifstream gp(dir.path / "dem.gp");
  const std::string script((std::istreambuf_iterator<char>(gp)), std::istreambuf_iterator<char>());
  EXPECT_NE(script.find("e\\\\_n = 0.550 ± 0.060"), std::string::npos) << script.substr(0, 2000);
}

TEST_F(PlotTest, BadInputGivesOneLineErrors) {
  const auto empty = file("empty.h5", silo::results::Run{});
  plot::DischargeOptions d;
  expect_one_line_error([&] { plot::discharge(d, output("x")); }, "no results files");
  d.files = {empty};
  expect_one_line_error([&] { plot::discharge(d, output("x")); }, "empty.h5: no /discharge table");
  d.files = {dir.path / "missing.h5"};
  expect_one_line_error([&] { plot::discharge(d, output("x")); }, "missing.h5");
  plot::FillingOptions f;
  f.files = {empty};
  expect_one_line_error([&] { plot::filling(f, output("x")); }, "no /filling table");
  plot::FieldMapOptions m;
  m.file = empty;
  expect_one_line_error([&] { plot::field_maps(m, output("x")); }, "no rz field set");
  plot::OrificeOptions s;
  s.files = {empty};
  expect_one_line_error([&] { plot::flow_rate_stress(s, output("x")); }, "no /tables/orifice");
  plot::FitReportOptions r;
  r.file = empty;
  expect_one_line_error([&] { plot::fit_report(r, output("x")); }, "no fits");
  plot::FrictionSweepOptions w;
  w.files = {file("hard.h5", hard_discharge(0.02, 50)), file("hard2.h5", hard_discharge(0.02, 50))};
  expect_one_line_error([&] { plot::friction_sweep(w, output("x")); }, "no friction");
  EXPECT_TRUE(fs::is_empty(dir.path / "..") || !fs::exists(dir.path / "x.png"));
}

TEST_F(PlotTest, MissingOrFailingGnuplotIsAOneLineErrorAndLeavesNothing) {
  plot::DischargeOptions o;
  o.files = {file("hard.h5", hard_discharge(0.02, 50))};
  ::setenv("SILO_GNUPLOT", "/nonexistent/gnuplot", 1);
  expect_one_line_error([&] { plot::discharge(o, output("nognuplot")); }, "cannot run gnuplot");
  ::unsetenv("SILO_GNUPLOT");
  plot::Figure fig("broken", plot::Width::single, 5);
  fig.add("plot undefined_variable_here");
  expect_one_line_error([&] { fig.render(dir.path / "broken"); }, "undefined_variable_here");
  for (const auto& e : fs::directory_iterator(dir.path)) EXPECT_EQ(e.path().extension(), ".h5") << e.path();
}

TEST_F(PlotTest, CommandLine) {
  const auto hard = file("hard.h5", hard_discharge(0.02, 60));
  int code = 0;
  const std::string out = run_command(std::string(SILO_CLI) + " plot discharge '" + hard.string() + "' -o '" +
                                          (dir.path / "cli").string() + "' --abscissa time 2>&1",
                                      &code);
  EXPECT_EQ(code, 0) << out;
  EXPECT_TRUE(fs::exists(dir.path / "cli.png"));
  std::ifstream gp(dir.path / "cli.gp");
  const std::string script((std::istreambuf_iterator<char>(gp)), std::istreambuf_iterator<char>());
  EXPECT_NE(script.find("# made by: silo plot discharge"), std::string::npos);
  const std::string bad = run_command(
      std::string(SILO_CLI) + " plot filling '" + hard.string() + "' -o '" + (dir.path / "bad").string() + "' 2>&1",
      &code);
  EXPECT_EQ(code, 1);
  EXPECT_EQ(bad, "silo: error: " + hard.string() + ": no /filling table (the filling figure needs one)\n");
}

TEST_F(PlotTest, ProfileMaximumOfAKnownParabola) {
  // p(z) = 1000 Pa - 4e4 Pa/m^2 (z - 0.1 m)^2 on the axis: the order-6 fit is exact, its maximum at
  // z = 0.1 m = 0.694 D_silo with p_m = 1000 Pa (up to the 200-point search grid over the column).
  silo::results::Run run;
  run.metadata.silo_diameter = silo_diameter;
  silo::results::FieldSet fs;
  fs.name = "parabola";
  fs.geometry = "rz";
  const int nz = 40;
  const double h = 0.3;
  silo::results::Axis az{"z", "m", {}}, ar{"r", "m", {0.01, 0.03}};
  for (int i = 0; i < nz; ++i) az.values.push_back(0.4 * (i + 0.5) / nz);
  fs.axes = {az, ar};
  fs.frame_time = {0};
  fs.frame_fill_height = {h};
  std::vector<double> phi, p;
  for (double z : az.values)
    for (int k = 0; k < 2; ++k) {
      phi.push_back(z < h ? 0.6 : 0);
      p.push_back(z < h ? 1000 - 4e4 * (z - 0.1) * (z - 0.1) : 0);
    }
  fs.fields = {{"packing_fraction", "1", phi}, {"pressure", "Pa", p}};
  run.fields.push_back(fs);
  plot::ProfileOptions o;
  o.file = file("parabola.h5", run);
  plot::profiles(o, output("parabola"));
  std::ifstream dat(dir.path / "parabola.dat");
  std::string all((std::istreambuf_iterator<char>(dat)), std::istreambuf_iterator<char>());
  const auto at = all.find("maxima of the polynomial fits");
  ASSERT_NE(at, std::string::npos);
  std::istringstream rows(all.substr(all.find('\n', all.find('\n', at) + 1) + 1));
  double z = 0, pm = 0;
  rows >> z >> pm;
  EXPECT_NEAR(z, 0.1 / silo_diameter, 0.3 / 200 / silo_diameter);
  EXPECT_NEAR(pm, 1000, 0.1);
}

// Long key entries (and a long shared key title) are wrapped, not clipped at the right edge, in every
// kind with a key, at both journal widths: no ink in the rightmost, top or bottom 0.12 cm of the PNG
// (text running off the canvas would leave some), and every word of the label is in the script. The
// friction sweep's grid of panels is checked at its edges too.
TEST_F(PlotTest, LongKeyEntriesWrapInsideTheCanvasAtBothWidths) {
  const std::string long_label =
      "experiment (simulated rig, 2 runs averaged), orifice D = 28 mm, slow filling, hydrogel";
  const auto edge_ink = [&](const std::string& name) {
    int code = 0;
    const std::string out =
        run_command(std::string(SILO_PYTHON3) + " " + SILO_SOURCE_DIR + "/tests/analysis/png_stats.py '" +
                        (dir.path / (name + ".png")).string() + "' " + std::to_string(px(0.12)),
                    &code);
    EXPECT_EQ(code, 0) << out;
    std::istringstream in(out);
    long w = 0, h = 0, ink = 0, colours = 0, right = -1, top = -1, bottom = -1;
    std::string hash;
    in >> w >> h >> ink >> colours >> hash >> right >> top >> bottom;
    return std::tuple<long, long, long>{right, top, bottom};
  };
  const auto script = [&](const std::string& name) {
    std::ifstream gp(dir.path / (name + ".gp"));
    return std::string((std::istreambuf_iterator<char>(gp)), std::istreambuf_iterator<char>());
  };
  const auto hard = file("hard.h5", hard_discharge(0.02, 150));
  const auto soft = file("soft.h5", soft_discharge(0.028, 150));
  const auto fsoft = file("fsoft.h5", fields(true, 4, 20));
  const auto fhard = file("fhard.h5", fields(false, 4, 20));
  const auto fill = file("filling.h5", filling(80));
  for (const auto width : {plot::Width::single, plot::Width::double_column}) {
    const std::string w = width == plot::Width::single ? "_single" : "_double";
    std::vector<std::string> names;
    {
      plot::DischargeOptions o;
      o.files = {hard, soft};
      o.labels = {long_label, "DEM, μ = 0.03"};
      plot::discharge(o, output("discharge" + w, width));
      names.push_back("discharge" + w);
      // A long shared part goes to the key title, which wraps too.
      plot::DischargeOptions t;
      auto a = hard_discharge(0.02, 150), b = hard_discharge(0.028, 150);
      for (auto* r : {&a, &b})
        r->metadata.fill_protocol = "slow filling from a hopper through a sieve, 10 cm above the top";
      t.files = {file("a.h5", a), file("b.h5", b)};
      plot::discharge(t, output("discharge_title" + w, width));
      names.push_back("discharge_title" + w);
      const std::string gp = script("discharge_title" + w);
      const auto key_at = gp.find("set key at screen");
      ASSERT_NE(key_at, std::string::npos);
      const std::string key_line = gp.substr(key_at, gp.find('\n', key_at) - key_at);
      EXPECT_NE(key_line.find("slow filling"), std::string::npos) << key_line;
      if (width == plot::Width::single) {  // 79 characters fit in one line at 17.8 cm
        EXPECT_NE(key_line.find("\\n"), std::string::npos) << "the long key title is not wrapped: " << key_line;
      }
    }
    {
      plot::FillingOptions o;
      o.files = {fill};
      o.labels = {long_label};
      plot::filling(o, output("filling" + w, width));
      names.push_back("filling" + w);
    }
    {
      plot::OrificeOptions o;
      o.files = {fsoft, fhard};
      o.labels = {long_label, "hard"};
      plot::flow_rate_stress(o, output("stress" + w, width));
      plot::pressure_gradient(o, output("gradient" + w, width));
      names.push_back("stress" + w);
      names.push_back("gradient" + w);
    }
    if (width == plot::Width::double_column) {  // friction is always double; labels of its grid of panels
      plot::FrictionSweepOptions o;
      for (double mu : {0.03, 0.9}) {
        o.files.push_back(file("h" + std::to_string(mu) + ".h5", sweep_run(5e8, mu, 60)));
        o.files.push_back(file("s" + std::to_string(mu) + ".h5", sweep_run(1.25e5, mu, 60)));
      }
      plot::friction_sweep(o, output("friction" + w, width));
      const auto [right, top, bottom] = edge_ink("friction" + w);
      EXPECT_EQ(right + top + bottom, 0) << "friction: ink at an edge (a clipped label?)";
    }
    for (const auto& name : names) {
      const auto [right, top, bottom] = edge_ink(name);
      EXPECT_EQ(right, 0) << name << ": ink at the right edge (a clipped key entry?)";
      EXPECT_EQ(top, 0) << name << ": ink at the top edge";
      EXPECT_EQ(bottom, 0) << name << ": ink at the bottom edge (a clipped axis label?)";
      const std::string gp = script(name);
      if (name.rfind("discharge_title", 0) == 0) continue;
      for (const char* word : {"experiment", "averaged),", "28", "hydrogel"})
        EXPECT_NE(gp.find(word), std::string::npos) << name << ": " << word;
      EXPECT_NE(gp.find("keyentry with lines lc bgnd"), std::string::npos) << name << ": not wrapped";
    }
  }
}

namespace {
// The data rows of the first curve's block in a figure's .dat file (comments and blank lines skipped).
std::vector<std::string> first_block_rows(const fs::path& dat_file) {
  std::ifstream dat(dat_file);
  std::vector<std::string> rows;
  std::string line;
  while (std::getline(dat, line)) {
    if (line.empty() || line[0] == '#') {
      if (!rows.empty() && line.empty()) break;  // the end of the first curve's block
      continue;
    }
    rows.push_back(line);
  }
  return rows;
}

}  // namespace

// A DEM column that breaks up at the end: its 8-bin "height" jumps up again while grains still trickle
// out. Against h the curve must end there instead of running back up along h.
TEST_F(PlotTest, DischargeAgainstHeightEndsWhereTheColumnHeightRisesAgain) {
  auto run = hard_discharge(0.02, 100);
  auto h = run.discharge->at("fill_height").values;
  const std::size_t n = h.size(), rebound_at = n * 8 / 10;
  const double d = run.metadata.grain_diameter;
  ASSERT_GT(d, 0);
  for (std::size_t i = rebound_at; i < n; ++i) h[i] = h[rebound_at - 1] + 3 * d;  // a crater: "h" rises
  h[n / 2] = h[n / 2 - 1] + 0.5 * d;  // jitter below the rebound: drawn at the lowest height so far
  run.discharge->set("fill_height", "m", h);
  plot::DischargeOptions o;
  o.files = {file("crater.h5", run)};
  plot::discharge(o, output("crater"));
  std::vector<double> x;
  for (const auto& line : first_block_rows(dir.path / "crater.dat")) {
    const double v = std::strtod(line.c_str(), nullptr);
    if (std::isfinite(v)) x.push_back(v);
  }
  ASSERT_GT(x.size(), n / 2);
  EXPECT_LT(x.size(), rebound_at + 1);  // the rows after the rebound are not drawn
  double lowest = x.front(), worst = 0;
  for (double v : x) {
    worst = std::max(worst, v - lowest);
    lowest = std::min(lowest, v);
  }
  EXPECT_LE(worst, 1e-12);  // never back along h, not even by the jitter

  // Against time the curve is whole, but the hydrostatic line h(t)/D_silo (6th column) ends there too.
  o.abscissa = "time";
  plot::discharge(o, output("crater_t"));
  const auto rows_t = first_block_rows(dir.path / "crater_t.dat");
  const std::size_t rows = rows_t.size();
  std::size_t hydrostatic = 0;
  for (const auto& line : rows_t) {
    std::istringstream row(line);
    std::string field;
    for (int k = 0; k < 6 && row >> field; ++k)
      if (k == 5 && std::isfinite(std::strtod(field.c_str(), nullptr))) ++hydrostatic;
  }
  EXPECT_EQ(rows, n);
  EXPECT_GT(hydrostatic, n / 2);
  EXPECT_LE(hydrostatic, rebound_at);
}

// A DEM run that stops with grains left keeps sampling its static heap for the clog time. Against
// time the axis ends a quarter after the last discharging row; the tail stays in the data file.
TEST_F(PlotTest, DischargeAgainstTimeEndsAQuarterAfterTheFlowStops) {
  auto run = hard_discharge(0.02, 100);
  auto& t = *run.discharge;
  const std::size_t n = t.rows();
  const auto time = t.at("time").values;
  const double t_end = time.back(), dt = time[1] - time[0];
  for (auto& c : t.columns) {  // a static tail five times as long as the discharge: Q = 0, the rest held
    const double last = c.values.back();
    for (std::size_t k = 1; k <= 5 * n; ++k)
      c.values.push_back(c.name == "time"                    ? t_end + static_cast<double>(k) * dt
                         : c.name.rfind("flow_rate", 0) == 0 ? 0.0
                                                             : last);
  }
  plot::DischargeOptions o;
  o.files = {file("stopped.h5", run)};
  o.abscissa = "time";
  plot::discharge(o, output("stopped_t"));
  std::ifstream gp_file(dir.path / "stopped_t.gp");
  const std::string gp((std::istreambuf_iterator<char>(gp_file)), std::istreambuf_iterator<char>());
  const auto at = gp.find("set xrange [0:");
  ASSERT_NE(at, std::string::npos);
  const double x_max = std::strtod(gp.c_str() + at + 14, nullptr);
  EXPECT_GT(x_max, t_end);                                                // the whole discharge is shown
  EXPECT_LT(x_max, 1.3 * t_end);                                          // and not the five-times-longer static tail
  EXPECT_EQ(first_block_rows(dir.path / "stopped_t.dat").size(), 6 * n);  // the data file keeps every row
}
