#pragma once
// Smoothing by convolution with a Bartlett (triangle) window, as in the paper: "smoothed by a
// convolution with a Bartlett (triangle) window of a width of 1 s". The exact definition is in
// docs/analysis.md; bartlett_definition() returns it as text for the output metadata.
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace silo::analysis {

// The window. For a width W (s) at a sample rate f (Hz) the window has M = 2 L + 1 taps with
//   L = max(1, round(W f / 2)),
//   w[k] = 1 - |k| / L  for k = -L..L  (scipy.signal.windows.bartlett(M), end taps are zero),
// normalised to sum 1 (the sum of the raw taps is L). The 2L - 1 non-zero taps are the
// convolution of two boxes of length L, which is what the O(n) path uses.
struct BartlettWindow {
  std::size_t half_length = 1;  // L

  static BartlettWindow from_width(double width_s, double rate_hz);  // throws ConfigError
  std::size_t taps() const { return 2 * half_length + 1; }           // M, including the two zero end taps
  std::size_t reach() const { return half_length - 1; }              // samples either side with non-zero weight
  double width_s(double rate_hz) const { return static_cast<double>(2 * half_length) / rate_hz; }
  std::vector<double> coefficients() const;  // M taps, normalised to sum 1
};

// At the ends the window hangs over the recording. We renormalise: y[i] = sum_k w[k] x[i+k] /
// sum_k w[k], both sums over the taps that fall inside the recording. A constant stays exactly
// constant (no zero-padding ramp, hence no spurious flow-rate spike), the length and the time
// stamps stay those of the recording, and the samples within reach() of an end are flagged.
enum class Method { automatic, triangle, fft };

struct SmoothingOptions {
  double width_s = 1.0;
  Method method = Method::automatic;  // automatic = triangle (exact O(n))
  std::optional<std::string> validate() const;
};

// Exact O(n) path: two box filters of length L with compensated (Neumaier) running sums, so
// that the rounding error does not drift over hours of 1 kHz data.
std::vector<double> smooth_triangle(std::span<const double> x, const BartlettWindow& window);

// Any kernel of odd length 2K+1, centred on tap K (y[i] = sum_k kernel[K+k] x[i+k]), by FFTW
// overlap-add in O(n log w); renormalised at the ends like smooth_triangle.
std::vector<double> convolve_fft(std::span<const double> x, std::span<const double> kernel);

// Dispatch on Method. Throws NumericalError if x is shorter than the window.
std::vector<double> smooth(std::span<const double> x, const BartlettWindow& window, Method method = Method::automatic);

// One line describing the definition, for Metadata::extra ("smoothing").
std::string bartlett_definition(const BartlettWindow& window, double rate_hz);

}  // namespace silo::analysis
