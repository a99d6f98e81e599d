#pragma once
// The figure kinds of `silo plot` (docs/plotting.md). Each reads results files only
// (silo/core/results.hpp) and renders through the gnuplot backend: <out>.pdf, <out>.png, and the
// <out>.gp script with its <out>.dat beside them. Bad input (no files, a file without the table
// a figure needs) throws silo::InputError/FormatError with a one-line message naming the file.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "silo/analysis/plot/gnuplot.hpp"

namespace silo::analysis::plot {

namespace fs = std::filesystem;

// What every figure takes: where to write it, its size, and the command line for the script header.
struct Output {
  fs::path path;  // <out> (extension optional)
  Width width = Width::single;
  double height_cm = 0;  // 0: the kind's default
  std::string command;   // recorded in the .gp header
  std::optional<std::string> validate() const;
};

// 1. Discharge: Q (grains/s) on top, F_b/W(D_silo) below, against h/D_silo or t.
struct DischargeOptions {
  std::vector<fs::path> files;           // experiments, simulations, averages: any number, overlaid
  std::vector<std::string> labels;       // legend entries; empty: from the metadata (material, D, mu, runs)
  std::string abscissa = "fill_height";  // "fill_height" (h/D_silo) or "time" (t)
  std::string band = "std";              // error band of averages: "std", "sem", "err" or "none"
  bool hydrostatic = true;               // dashed F_b/W(D_silo) = h/D_silo
  std::optional<std::string> validate() const;
};
void discharge(const DischargeOptions& options, const Output& out);

// 2. Filling: F_b/W(H) against h/D_silo, with the Janssen fit (/fits/janssen) when present and the
// hydrostatic line h/H dashed.
struct FillingOptions {
  std::vector<fs::path> files;
  std::vector<std::string> labels;
  bool hydrostatic = true;
  std::optional<std::string> validate() const;
};
void filling(const FillingOptions& options, const Output& out);

// 3. Friction sweep: DEM discharges at several mu, grouped by Young's modulus (hard, soft): Q(h) and
// F_b/W(D_silo)(h) per group, side by side, then the initial steady Q and <dQ/dh>*D_silo against mu.
struct FrictionSweepOptions {
  std::vector<fs::path> files;
  // Q_0: mean Q over the top of the column, h0 - steady_window*D_silo < h < h0 - 0.1 D_silo
  // (the start of the discharge), unless the table has the attribute steady_flow_rate_grains.
  double steady_window = 0.5;
  std::optional<std::string> validate() const;
};
void friction_sweep(const FrictionSweepOptions& options, const Output& out);

// Choosing one frame of a field set: by index, or the frame whose column height is nearest.
struct FrameChoice {
  std::string field_set;                   // empty: the first rz field set
  std::optional<std::size_t> frame;        // index
  std::optional<double> height_over_silo;  // h/D_silo; default 3 when heights are known, else frame 0
};

// 4a. Colour maps of phi, |v| and p in the (r, z) plane, mirrored about the axis, white where
// phi < empty_below, axes in units of D_silo.
struct FieldMapOptions {
  fs::path file;
  FrameChoice choice;
  double empty_below = 0.01;
  std::optional<std::string> validate() const;
};
void field_maps(const FieldMapOptions& options, const Output& out);

// 4b. Vertical profiles of phi and p along the axis for every frame, with polynomial fits of p
// (dashed) and their maxima marked.
struct ProfileOptions {
  fs::path file;
  std::string field_set;
  int order = 6;
  double empty_below = 0.01;  // the column ends where phi drops below this
  std::optional<std::string> validate() const;
};
void profiles(const ProfileOptions& options, const Output& out);

// 4c. Q against the normalised vertical stress above the orifice (/tables/orifice), files overlaid.
struct OrificeOptions {
  std::vector<fs::path> files;
  std::vector<std::string> labels;
  std::optional<std::string> validate() const;
};
void flow_rate_stress(const OrificeOptions& options, const Output& out);
// 4d. dp/L against h/D_silo, with L/D_silo below (/tables/orifice).
void pressure_gradient(const OrificeOptions& options, const Output& out);

// 4e. The hydraulic coefficient K against D/d, one point per file: the fit `silo cg` writes
// (/fits/flow_rate_model, parameter K) or a fit named hydraulic_coefficient.
struct HydraulicOptions {
  std::vector<fs::path> files;
  std::string fit;  // empty: flow_rate_model, else hydraulic_coefficient, whichever the file has
  std::optional<std::string> validate() const;
};
void hydraulic_coefficient(const HydraulicOptions& options, const Output& out);

// 5. Fit report: data and best-fit model against the abscissa, residuals below, the parameters with
// their standard errors and the termination reason in a label.
// A DEM fit (a fit with a `design` table, `silo fit dem`) gets its own report: the measured and
// fitted curves with their bands, and the parameter plane with the surrogate's chi2 map, the design
// runs, the estimate with its 68 % and 95 % ellipses and, when given, the right answer.
struct FitReportOptions {
  fs::path file;
  std::string fit;  // name under /fits; empty: the only fit in the file
  // The right answer to mark in a DEM fit's parameter plane: parameter name -> value (its own unit).
  std::vector<std::pair<std::string, double>> truth;
  std::optional<std::string> validate() const;
};
void fit_report(const FitReportOptions& options, const Output& out);

}  // namespace silo::analysis::plot
