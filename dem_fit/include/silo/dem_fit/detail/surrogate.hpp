#pragma once
// The surrogate's internals: the response surface, its fits, the summary features and the
// bootstrap. Not part of silo::dem_fit's interface (dem_fit.hpp): fit_dem_surrogate uses them, and
// the tests and the twin benchmark reach them here to check each on its own.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "silo/core/results.hpp"
#include "silo/dem_fit/dem_fit.hpp"

namespace silo::dem_fit::detail {

// How a fit coordinate x enters the surface's polynomial: as itself, or (log10 Y_m) as the Hertz
// overlap scale u = (Y_m / Y_c)^(-2/3) = 10^(-2/3 (x - x_c)). A soft packing's compaction, and with it
// Q and F_b/W, follows the grains' relative overlap, delta/d ~ (p / Y_m)^(2/3): over a decade of Y_m
// the features are close to linear in u and far from quadratic in log10 Y_m (docs/dem-calibration.md).
struct SurfaceAxis {
  bool overlap = false;
  double centre = 0;             // x_c, log10 of the reference Y_c (the box's centre)
  double of(double x) const;     // u(x)
  double slope(double x) const;  // du/dx
};

// Quadratic response surface per output: y_k(x) = c0 + sum c_i u_i + sum_{i<=j} c_ij u_i u_j in the
// fit coordinates (log10 Y_m, e_n, mu), each through its SurfaceAxis (u_i = x_i without one), by
// linear least squares (Eigen, column-pivoted QR); order 1: the linear part only (small designs in a
// narrow box); order 3: the cubic terms too (a wide box whose stiff end changes regime: the column
// capped by the fill height; bench/README-demfit.md).
class ResponseSurface {
 public:
  // x: n points of p coordinates; y: n rows of m outputs. Needs n >= terms: (p+1)(p+2)/2, order 1: p+1.
  // axes: empty (every coordinate as itself) or one per coordinate.
  ResponseSurface(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& y, int order = 2,
                  std::vector<SurfaceAxis> axes = {});
  static std::size_t terms_of(std::size_t p, int order) {
    return order == 1 ? p + 1 : order == 2 ? (p + 1) * (p + 2) / 2 : (p + 1) * (p + 2) * (p + 3) / 6;
  }
  int order() const { return order_; }
  const std::vector<SurfaceAxis>& axes() const { return axes_; }
  std::size_t dimension() const { return p_; }
  std::size_t outputs() const { return m_; }
  std::vector<double> evaluate(const std::vector<double>& x) const;
  // d y_k / d x_i, row-major [k][i].
  std::vector<double> jacobian(const std::vector<double>& x) const;
  double rms_residual(std::size_t output) const { return rms_[output]; }  // fit quality per output
  // Degrees of freedom of the scatter about the surface: design points minus the polynomial's terms.
  std::size_t scatter_dof() const { return dof_; }
  // [m][m] covariance of the design runs about the surface, R^T R / (n - terms): the run-to-run
  // noise of one DEM run between the outputs (h bins are correlated), plus any lack of fit.
  // All zero when there are no degrees of freedom left.
  const std::vector<double>& scatter_covariance() const { return scatter_; }
  // phi(x)^T (A^T A)^-1 phi(x): the variance of the surface's prediction at x in units of the run
  // noise (the least-squares coefficients carry the design runs' noise).
  double leverage(const std::vector<double>& x) const;

 private:
  std::vector<double> features(const std::vector<double>& x) const;
  std::vector<double> axis_values(const std::vector<double>& x) const;  // u(x)
  int order_ = 2;
  std::vector<SurfaceAxis> axes_;
  std::size_t p_ = 0, m_ = 0, terms_ = 0, dof_ = 0;
  std::vector<double> coef_;  // [k][term]
  std::vector<double> rms_;
  std::vector<double> scatter_;  // [m][m]
  std::vector<double> ata_inv_;  // [terms][terms]
};

// The axes of the fit's surface: the overlap scale for Y_m (centred in its box) when the options ask.
std::vector<SurfaceAxis> surface_axes(const DemFitOptions& options);

std::vector<double> residual_covariance(const ResponseSurface& surface, const std::vector<double>& band,
                                        const std::vector<double>& x, const SurfaceNoise& noise);

// The outcome of a least-squares fit in the fit coordinates.
struct CoordinateFit {
  std::vector<double> x;           // best fit (coordinates)
  std::vector<double> covariance;  // [p][p], scaled by 2 cost / (N - p); empty if not available
  results::Termination termination = results::Termination::failure;
  std::string message;
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;  // Ceres cost: half the sum of squared residuals
};

// Minimises sum_k ((surface_k(x) - measured_k) / band_k)^2 / 2 with Ceres within [lower, upper].
CoordinateFit fit_surface(const ResponseSurface& surface, const std::vector<double>& measured,
                          const std::vector<double>& band, const std::vector<double>& lower,
                          const std::vector<double>& upper, const std::vector<double>& start, int max_iterations = 100);

// The surface fit with the DEM's noise: minimises sum_k ((surface_k(x) - measured_k) / sigma_k)^2 / 2
// with sigma_k^2 = C_kk, C = residual_covariance(surface, band, x, noise) evaluated at the start,
// then once more at the first optimum (C depends on x only through the leverage). The covariance
// of x is the sandwich A^-1 J^T W C W J A^-1 (W = diag(1/sigma^2), A = J^T W J) with the full C, so
// the correlation of the noise between h bins counts; widened by chi2 / (tr(W C) - p) when that is
// above 1. `covariance_used` receives the final C when not null.
CoordinateFit fit_surface_correlated(const ResponseSurface& surface, const std::vector<double>& measured,
                                     const std::vector<double>& band, const SurfaceNoise& noise,
                                     const std::vector<double>& lower, const std::vector<double>& upper,
                                     const std::vector<double>& start, int max_iterations = 100,
                                     std::vector<double>* covariance_used = nullptr);

// What the surrogate fit minimises, at x: sum_k (measured_k - surface_k(x))^2 / C_kk(x_w), C the
// residual covariance (bands, run noise, surface error) with the weights taken at x_w, as the fit
// takes them at its optimum (C(x) itself grows with the leverage far from the design, which would
// make the map's corners look good). For the fit report's chi2 map.
double surrogate_chi2(const ResponseSurface& surface, const std::vector<double>& measured,
                      const std::vector<double>& band, const SurfaceNoise& noise, const std::vector<double>& x,
                      const std::vector<double>& x_weights);

// Summary features of binned curves (docs/dem-calibration.md, "Features"): per curve (blocks of
// `bins` outputs) the mean over the h window and the rise of its least-squares line across the window
// (slope dy/dh times the window's width, in the curve's unit). A linear map: features = T y.
// The DEM's run noise is mostly an offset and tilt of a whole curve; two numbers per curve carry it
// with a covariance the design can estimate (few degrees of freedom), where m correlated bins cannot.
std::vector<double> summary_map(const std::vector<double>& grid, std::size_t curves);  // [2 curves][curves bins]
std::vector<double> apply_map(const std::vector<double>& t, std::size_t rows, const std::vector<double>& y);

// Parametric bootstrap of the whole surrogate fit (docs/dem-calibration.md, "Uncertainty"): each
// replicate draws new design responses surface(x_i) + noise and a new measured curve
// surface(x_hat) + noise (noise ~ N(0, S), S the design's scatter covariance; the measured curve
// N(0, diag(band^2) + run_noise S)), refits the surface and the parameters as the real fit did.
struct BootstrapResult {
  std::vector<double> covariance;  // [p][p] of the replicate optima (before any widening)
  std::vector<double> mean;        // mean replicate optimum (its distance from x_hat: the bias)
  double mean_chi2 = 0;            // mean replicate chi2 (2 cost): what chi2 a good fit should show
  std::size_t replicates = 0;      // replicates that converged (failed ones are dropped)
};
BootstrapResult bootstrap_surrogate(const std::vector<std::vector<double>>& design_x, const ResponseSurface& surface,
                                    const std::vector<double>& x_hat, const std::vector<double>& band,
                                    const SurfaceNoise& noise, const std::vector<double>& lower,
                                    const std::vector<double>& upper, std::size_t replicates, std::uint64_t seed,
                                    int max_iterations = 50);

// The surrogate fit itself, given the design's coordinates x (n x p) and binned responses y (n x
// obj.size(), DemObjective::simulated): the outputs (summary features or bins), the response
// surface, the fit from `start`, and the errors (bootstrap or sandwich) as fit_dem_surrogate does.
struct SurrogateFit {
  CoordinateFit fit;
  std::optional<BootstrapResult> bootstrap;  // when the bootstrap gave the errors
  std::size_t outputs = 0;                   // residuals fitted (2 per curve for summary features)
  double chi2 = 0;                           // 2 cost of the fit
  std::size_t noise_dof = 0;                 // design residual degrees of freedom
  // surrogate_chi2 on a 41 x 41 grid over the box (two fitted parameters with the noise known):
  // the fit coordinates (log10_youngs_modulus, restitution, friction) and chi2, x fastest.
  results::Table chi2_map;
};
SurrogateFit fit_surrogate(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& y,
                           const DemObjective& obj, const DemFitOptions& options, const std::vector<double>& start);
// Several experiments (one per orifice): y's rows hold each objective's bins end to end, in order.
// `scalars`: outputs that are one number per run (the packing fraction after filling), fitted as
// they are; y's rows end with them, in order, after the bins.
struct ScalarOutput {
  std::string name;
  double measured = 0, band = 0;
};
SurrogateFit fit_surrogate(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& y,
                           const std::vector<const DemObjective*>& objectives, const DemFitOptions& options,
                           const std::vector<double>& start, const std::vector<ScalarOutput>& scalars = {});
// A prior on a parameter as a scalar output (DemFitOptions::priors): measured in the fit
// coordinate (log10 Y_m), its band the prior's sigma there; a design run's value is its own coordinate.
ScalarOutput prior_output(const DemParameter& parameter, const ParameterPrior& prior);

// locate_by_packing's arithmetic: phi linear in u = Y_m^(-2/3) through the two fillings (youngs,
// phi), inverted at measured_phi; the box log10 Y = located +- half_width, shifted (never widened)
// to stay within [lower, upper]. Throws InputError when measured_phi lies outside the fillings'.
PackingLocation locate_between(const std::vector<double>& youngs, const std::vector<double>& phi, double measured_phi,
                               double lower, double upper, double half_width);

}  // namespace silo::dem_fit::detail
