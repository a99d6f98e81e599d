// cg_silo_report CG1.h5 [CG2.h5 ...]: the table of bench/cg_silo.sh from the outputs of `silo cg`
// (/tables/orifice, /tables/axial_profile, /fits/flow_rate_model), one file per orifice size, and the
// verdict on the paper's two claims: p on the axis grows with depth and peaks above the orifice, and
// Q(D,h) = rho_p phi(0,h) pi D^2/4 K(D) (dp/L + rho_p phi(0,h) g) follows the measured Q(h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "silo/core/results.hpp"
#include "silo/core/units.hpp"

namespace {

using silo::not_given;
namespace results = silo::results;

struct Line {  // least-squares straight line y = a + b x
  double a = not_given, b = not_given;
};

Line fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  const auto n = static_cast<double>(x.size());
  if (x.size() < 3) return {};
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
  }
  const double den = n * sxx - sx * sx;
  if (!(den > 0)) return {};
  const double b = (n * sxy - sx * sy) / den;
  return {(sy - b * sx) / n, b};
}

// The opening transient: Q bursts to ~1.2 times its steady value at t = 0.15 s after the orifice opens
// and has relaxed by 0.25 s in every run of the bench; the model is a steady-state momentum balance.
constexpr double opening_time = 0.2;  // s

struct Summary {
  double d = not_given, D_over_d = not_given, K = not_given, K_err = not_given, rms = not_given, rms_tall = not_given;
  double rms_sem = not_given, rms_pull = not_given;  // measured Q's relative standard error; (model - Q) / sem
  double rms_steady = not_given;  // over the fitted frames after the opening transient (t >= opening_time)
  std::size_t frames = 0, peaked = 0, growing = 0, judged = 0;
  double L_min = 1e300, L_max = -1e300;
};

Summary report(const std::string& path) {
  results::ReadOptions lean;
  lean.raw = lean.snapshots = lean.fields = false;
  const results::Run run = results::read(path, lean);
  const auto& m = run.metadata;
  const auto ot = run.tables.find("orifice"), pt = run.tables.find("axial_profile");
  if (ot == run.tables.end() || pt == run.tables.end())
    throw std::runtime_error(path + ": no /tables/orifice or /tables/axial_profile (silo cg output?)");
  const results::Table& t = ot->second;
  const results::Table& prof = pt->second;
  const double d = m.grain_diameter, D = m.orifice_diameter, Ds = m.silo_diameter;
  const double rho_p = m.particle_density;
  Summary s;
  s.d = d;
  s.D_over_d = D / d;
  const results::FitRecord* fit = nullptr;
  for (const auto& f : run.fits)
    if (f.name == "flow_rate_model") fit = &f;
  if (fit && !fit->parameters.empty()) {
    s.K = fit->parameters[0].value;
    s.K_err = fit->parameters[0].std_error;
  }
  const double phi_ref = t.attributes.get("reference_packing_fraction").value_or(not_given);
  const double rho_b_g = rho_p * phi_ref * silo::standard_gravity;

  std::printf("=== D = %.4g m (D/d = %.3g, D_silo/d = %.3g, %s grains) ===\n", D, D / d, Ds / d,
              m.dem.get("grains_total") ? std::to_string(static_cast<long>(*m.dem.get("grains_total"))).c_str() : "?");
  std::printf("%8s %8s %9s %7s %9s %10s %7s %8s %7s %8s %7s %9s %8s\n", "h/Dsilo", "p_m[Pa]", "L[m]", "L/d", "p(0)[Pa]",
              "dp/L[Pa/m]", "phi(0)", "Q[kg/s]", "Q_sem", "Q_model", "rel_err", "-dp/dz/", "growth");
  std::printf("%8s %8s %9s %7s %9s %10s %7s %8s %7s %8s %7s %9s %8s\n", "", "", "", "", "", "", "", "", "", "", "",
              "rho_b g", "");
  const auto& h = t.at("fill_height").values;
  const auto& pm = t.at("pressure_max").values;
  const auto& L = t.at("pressure_max_height").values;
  const auto& p0 = t.at("pressure_orifice").values;
  const auto& grad = t.at("pressure_gradient").values;
  const auto& phi0 = t.at("packing_fraction_orifice").values;
  const std::vector<double> none(t.rows(), not_given);
  const auto& q = t.has("flow_rate") ? t.at("flow_rate").values : none;
  const auto& qm = t.has("flow_rate_model") ? t.at("flow_rate_model").values : none;
  const auto& qe = t.has("flow_rate_err") ? t.at("flow_rate_err").values : none;  // sem over the runs
  const auto& pf_frame = prof.at("frame").values;
  const auto& pf_z = prof.at("z").values;
  const auto& pf_p = prof.at("pressure").values;
  // The rms error over the frames the K fit used (h >= its min_fill_height), and over h >= 1.25 D_silo.
  const double fit_min = fit ? fit->attributes.get("min_fill_height").value_or(0.0) : 0.0;
  double sum_sq = 0, sum_sq_tall = 0, sum_sem = 0, sum_pull = 0, sum_sq_steady = 0;
  std::size_t n_err = 0, n_tall = 0, n_sem = 0, n_steady = 0;
  const auto& time = t.at("time").values;
  for (std::size_t f = 0; f < t.rows(); ++f) {
    // Growth with depth: the raw axial p between the maximum L and the top of the column on the axis
    // (highest node with phi > 0.3; the surface dips over the orifice, so it lies below h), in thirds:
    // each third's mean p must exceed that of the third above it. The slope of a straight line
    // through the same points, against the hydrostatic rho_b g, says how steep.
    const auto& pf_phi = prof.at("packing_fraction").values;
    double top = 0;
    for (std::size_t k = 0; k < pf_frame.size(); ++k)
      if (static_cast<std::size_t>(pf_frame[k]) == f && pf_phi[k] > 0.3) top = std::max(top, pf_z[k]);
    std::vector<double> zs, ps;
    double mean[3] = {0, 0, 0};
    int count[3] = {0, 0, 0};
    for (std::size_t k = 0; k < pf_frame.size(); ++k)
      if (static_cast<std::size_t>(pf_frame[k]) == f && top > L[f] && pf_z[k] >= L[f] && pf_z[k] <= top &&
          std::isfinite(pf_p[k])) {
        zs.push_back(pf_z[k]);
        ps.push_back(pf_p[k]);
        const int third = std::min(2, static_cast<int>(3 * (pf_z[k] - L[f]) / (top - L[f])));
        mean[third] += pf_p[k];
        ++count[third];
      }
    const Line line = fit_line(zs, ps);
    const bool judged = top - L[f] >= 3 * d && count[0] > 1 && count[1] > 1 && count[2] > 1;
    const bool grows = judged && mean[0] / count[0] > mean[1] / count[1] && mean[1] / count[1] > mean[2] / count[2];
    const bool peak = L[f] > 0 && std::isfinite(grad[f]) && grad[f] > 0;
    // Judged over the frames with a column of at least D_silo (below it the flow dies out on the flat
    // bottom: dead zones, a crater over the orifice).
    const bool tall = h[f] >= Ds;
    s.frames += tall;
    s.judged += tall && judged;
    s.growing += tall && grows;
    s.peaked += tall && peak;
    if (tall && peak) {
      s.L_min = std::min(s.L_min, L[f]);
      s.L_max = std::max(s.L_max, L[f]);
    }
    const double rel = (qm[f] - q[f]) / q[f];
    if (std::isfinite(rel) && h[f] >= fit_min) {
      sum_sq += rel * rel;
      ++n_err;
      if (time[f] >= opening_time) {
        sum_sq_steady += rel * rel;
        ++n_steady;
      }
      if (std::isfinite(qe[f]) && qe[f] > 0) {
        sum_sem += (qe[f] / q[f]) * (qe[f] / q[f]);
        sum_pull += (qm[f] - q[f]) / qe[f] * (qm[f] - q[f]) / qe[f];
        ++n_sem;
      }
      if (h[f] >= 1.25 * Ds) {
        sum_sq_tall += rel * rel;
        ++n_tall;
      }
    }
    std::printf("%8.3f %8.1f %9.4f %7.2f %9.1f %10.0f %7.3f %8.4f %7.4f %8.4f %+7.3f %9.2f %8s\n", h[f] / Ds, pm[f],
                L[f], L[f] / d, p0[f], grad[f], phi0[f], q[f], qe[f], qm[f], rel, -line.b / rho_b_g,
                !judged ? "short"
                : grows ? "yes"
                        : "no");
  }
  s.rms = n_err ? std::sqrt(sum_sq / static_cast<double>(n_err)) : not_given;
  s.rms_tall = n_tall ? std::sqrt(sum_sq_tall / static_cast<double>(n_tall)) : not_given;
  s.rms_steady = n_steady ? std::sqrt(sum_sq_steady / static_cast<double>(n_steady)) : not_given;
  s.rms_sem = n_sem ? std::sqrt(sum_sem / static_cast<double>(n_sem)) : not_given;
  s.rms_pull = n_sem ? std::sqrt(sum_pull / static_cast<double>(n_sem)) : not_given;
  std::printf(
      "K(D) = %.4g +- %.2g m^3 s/kg (%s, %d frames); model vs measured Q: rms relative error %.3f "
      "over the %zu fitted frames, %.3f over h >= 1.25 D_silo (%zu frames)\n",
      s.K, s.K_err, fit ? silo::results::to_string(fit->termination).c_str() : "no fit", fit ? fit->num_residuals : 0,
      s.rms, n_err, s.rms_tall, n_tall);
  std::printf(
      "measured Q over the fitted frames: rms relative standard error (sem over the runs) %.3f; "
      "rms of (model - measured) / sem %.2f; rms relative error after the opening transient "
      "(frames at t >= %.2g s) %.3f (%zu frames)\n",
      s.rms_sem, s.rms_pull, opening_time, s.rms_steady, n_steady);
  std::printf(
      "frames with h >= D_silo: p grows with depth above the maximum in %zu of %zu (%zu long enough to judge); "
      "peak above the orifice (L > 0, p_m > p(0)) in %zu of %zu",
      s.growing, s.frames, s.judged, s.peaked, s.frames);
  if (s.peaked) std::printf(", L = %.3g-%.3g m = %.2g-%.2g d", s.L_min, s.L_max, s.L_min / d, s.L_max / d);
  std::printf("\n\n");
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: cg_silo_report CG1.h5 [CG2.h5 ...]   (outputs of silo cg, one per orifice)\n");
    return 2;
  }
  try {
    std::vector<Summary> all;
    for (int i = 1; i < argc; ++i) all.push_back(report(argv[i]));
    std::printf("%6s %12s %10s %10s %11s %10s %9s %12s %14s %14s\n", "D/d", "K[m^3s/kg]", "K_err", "Q_rms_fit",
                "rms_h>1.25Ds", "rms_t>0.2s", "Q_sem_rel", "peak_above", "L/d range", "p_grows_depth");
    bool all_peak = true, all_grow = true;
    double worst = 0, worst_tall = 0;
    for (const auto& s : all) {
      char range[32] = "-";
      if (s.peaked) std::snprintf(range, sizeof range, "%.2g-%.2g", s.L_min / s.d, s.L_max / s.d);
      std::printf("%6.2f %12.4g %10.2g %10.3f %11.3f %10.3f %9.3f %8zu/%-3zu %14s %10zu/%-3zu\n", s.D_over_d, s.K,
                  s.K_err, s.rms, s.rms_tall, s.rms_steady, s.rms_sem, s.peaked, s.frames, range, s.growing, s.judged);
      all_peak = all_peak && s.peaked * 10 >= s.frames * 8;
      all_grow = all_grow && s.growing * 10 >= s.judged * 8;
      worst = std::max(worst, std::isfinite(s.rms) ? s.rms : 1e300);
      worst_tall = std::max(worst_tall, std::isfinite(s.rms_tall) ? s.rms_tall : 1e300);
    }
    bool k_rises = true;
    for (std::size_t i = 1; i < all.size(); ++i) k_rises = k_rises && all[i].K > all[i - 1].K;
    std::printf(
        "verdict: p on the axis grows with depth (>= 80%% of judged frames, every D): %s; "
        "peak above the orifice (>= 80%% of frames, every D): %s; K(D) increases with D: %s; "
        "model vs measured Q: worst rms relative error %.3f over the fitted frames (%.3f over h >= 1.25 D_silo)\n",
        all_grow ? "yes" : "no", all_peak ? "yes" : "no",
        all.size() < 2 ? "n/a"
        : k_rises      ? "yes"
                       : "no",
        worst, worst_tall);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cg_silo_report: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
