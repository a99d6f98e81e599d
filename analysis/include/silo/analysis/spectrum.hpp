#pragma once
// Diagnostics of a raw channel: Welch noise spectrum (FFTW), measured sample rate, gaps, clipping.
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace silo::analysis {

// One-sided power spectral density by Welch's method, as scipy.signal.welch(x, fs, window='hann',
// nperseg, noverlap, detrend='constant', scaling='density'): periodic Hann window, each segment's
// mean removed, |X_f|^2 / (fs sum w^2), doubled except at 0 and Nyquist, averaged over segments.
struct WelchOptions {
  std::size_t segment = 4096;  // nperseg (shortened to the signal length if longer)
  std::size_t overlap = 0;     // noverlap; 0 means segment / 2
  std::optional<std::string> validate() const;
};
struct Spectrum {
  std::vector<double> frequency;  // Hz
  std::vector<double> psd;        // unit^2 / Hz
  std::size_t segments = 0;
};
Spectrum welch(std::span<const double> x, double rate_hz, const WelchOptions& options = {});

struct SpectralPeak {
  double frequency = 0, psd = 0, prominence = 0;  // prominence: psd / median psd of the spectrum
};
// The largest local maxima of the PSD (above 0 Hz), strongest first.
std::vector<SpectralPeak> spectral_peaks(const Spectrum& s, std::size_t how_many = 5);

struct TimingReport {
  std::size_t frames = 0;
  double duration = 0;         // s
  double median_interval = 0;  // s
  double measured_rate = 0;    // Hz, 1 / median interval
  double mean_rate = 0;        // Hz, (frames - 1) / duration
  std::size_t gaps = 0;        // intervals > 1.5 median interval
  double longest_gap = 0;      // s
  std::size_t duplicates = 0;  // equal consecutive time stamps
  std::size_t backwards = 0;   // decreasing time stamps
};
TimingReport inspect_timing(std::span<const double> time);

// Clipping: the channel sits at its extreme value (ADC rail or saturated amplifier). Reported
// when the maximum (minimum) value occurs in a run of at least `min_run` consecutive samples.
struct ClippingReport {
  double min = 0, max = 0;
  std::size_t at_min = 0, at_max = 0;  // samples equal to the extreme value
  std::size_t longest_run_min = 0, longest_run_max = 0;
  bool clipped = false;
  std::size_t non_finite = 0;
};
ClippingReport inspect_clipping(std::span<const double> x, std::size_t min_run = 3);

// Robust white-noise level: 1.4826 MAD of the first differences / sqrt(2).
double noise_level(std::span<const double> x);

}  // namespace silo::analysis
