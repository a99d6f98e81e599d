#include "silo/analysis/smoothing.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <memory>

#include "compensated.hpp"
#include "fftw_handles.hpp"
#include "silo/core/error.hpp"

namespace silo::analysis {
namespace {

using detail::FftwFree;
using detail::Plan;
using detail::PlanDestroy;

std::size_t next_pow2(std::size_t v) {
  std::size_t p = 1;
  while (p < v) p <<= 1;
  return p;
}

}  // namespace

BartlettWindow BartlettWindow::from_width(double width_s, double rate_hz) {
  if (!(width_s > 0) || !std::isfinite(width_s))
    throw ConfigError("smoothing width must be a positive number of seconds, got " + std::to_string(width_s));
  if (!(rate_hz > 0) || !std::isfinite(rate_hz))
    throw ConfigError("sample rate must be positive to size the smoothing window, got " + std::to_string(rate_hz));
  const double half = std::round(width_s * rate_hz / 2.0);
  BartlettWindow w;
  w.half_length = half < 1 ? 1 : static_cast<std::size_t>(half);
  return w;
}

std::vector<double> BartlettWindow::coefficients() const {
  const auto L = static_cast<double>(half_length);
  std::vector<double> c(taps());
  for (std::size_t j = 0; j < c.size(); ++j) {
    const double k = static_cast<double>(j) - L;
    c[j] = (1.0 - std::fabs(k) / L) / L;  // sum of (1 - |k|/L) over k is L
  }
  return c;
}

std::optional<std::string> SmoothingOptions::validate() const {
  if (!(width_s > 0) || !std::isfinite(width_s)) return "smoothing width must be positive (s)";
  return std::nullopt;
}

std::vector<double> smooth_triangle(std::span<const double> x, const BartlettWindow& window) {
  const std::size_t n = x.size();
  const std::size_t L = window.half_length;
  if (n == 0) return {};
  // Box 1 (causal): b[j] = sum_{q=j-L+1..j} x[q], j = 0..n+L-2, x = 0 outside the recording.
  std::vector<double> b(n + L - 1);
  detail::CompensatedSum s;
  for (std::size_t j = 0; j < b.size(); ++j) {
    if (j < n) s.add(x[j]);
    if (j >= L && j - L < n) s.add(-x[j - L]);
    b[j] = s.value();
  }
  // Box 2 (anti-causal): z[i] = sum_{j=i..i+L-1} b[j]; together a triangle with weights L - |k|.
  // In place: z[i] overwrites b[i] only after b[i] has left the running sum's future.
  detail::CompensatedSum t;
  for (std::size_t j = 0; j < L; ++j) t.add(b[j]);
  for (std::size_t i = 0; i < n; ++i) {
    const double leaving = b[i];
    b[i] = t.value();
    if (i + L < b.size()) t.add(b[i + L]);
    t.add(-leaving);
  }
  b.resize(n);
  // Renormalise by the weight inside the recording: S(a) = sum_{k=0..a} (L - k).
  const auto Ld = static_cast<double>(L);
  const auto S = [Ld](double a) { return (a + 1) * Ld - a * (a + 1) / 2; };
  const double full = Ld * Ld;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = std::min(i, L - 1), c = std::min(n - 1 - i, L - 1);
    const double den = (a == L - 1 && c == L - 1) ? full : S(static_cast<double>(a)) + S(static_cast<double>(c)) - Ld;
    b[i] /= den;
  }
  return b;
}

std::vector<double> convolve_fft(std::span<const double> x, std::span<const double> kernel) {
  const std::size_t n = x.size(), m = kernel.size();
  if (m % 2 == 0) throw ConfigError("convolve_fft: kernel length must be odd, got " + std::to_string(m));
  if (n == 0) return {};
  const std::size_t K = m / 2;
  const std::size_t N = std::max<std::size_t>(next_pow2(2 * m), 1024);
  const std::size_t B = N - m + 1;  // input samples per block
  const std::size_t nc = N / 2 + 1;

  std::unique_ptr<double, FftwFree> buf(fftw_alloc_real(N));
  std::unique_ptr<fftw_complex, FftwFree> spec(fftw_alloc_complex(nc)), kspec(fftw_alloc_complex(nc));
  Plan fwd(fftw_plan_dft_r2c_1d(static_cast<int>(N), buf.get(), spec.get(), FFTW_ESTIMATE));
  Plan inv(fftw_plan_dft_c2r_1d(static_cast<int>(N), spec.get(), buf.get(), FFTW_ESTIMATE));
  Plan kfwd(fftw_plan_dft_r2c_1d(static_cast<int>(N), buf.get(), kspec.get(), FFTW_ESTIMATE));
  if (!fwd || !inv || !kfwd)
    throw NumericalError("convolve_fft: FFTW could not make a plan of size " + std::to_string(N));

  // Correlation with the kernel = convolution with the reversed kernel.
  double* in = buf.get();
  std::fill(in, in + N, 0.0);
  for (std::size_t j = 0; j < m; ++j) in[j] = kernel[m - 1 - j];
  fftw_execute(kfwd.get());

  // Full linear convolution c (length n + m - 1) by overlap-add; y[i] = c[i + K].
  std::vector<double> c(n + m - 1, 0.0);
  const double scale = 1.0 / static_cast<double>(N);
  for (std::size_t start = 0; start < n; start += B) {
    const std::size_t len = std::min(B, n - start);
    std::fill(in, in + N, 0.0);
    std::copy(x.begin() + static_cast<std::ptrdiff_t>(start), x.begin() + static_cast<std::ptrdiff_t>(start + len), in);
    fftw_execute(fwd.get());
    for (std::size_t f = 0; f < nc; ++f) {
      const double re = spec.get()[f][0] * kspec.get()[f][0] - spec.get()[f][1] * kspec.get()[f][1];
      const double im = spec.get()[f][0] * kspec.get()[f][1] + spec.get()[f][1] * kspec.get()[f][0];
      spec.get()[f][0] = re;
      spec.get()[f][1] = im;
    }
    fftw_execute(inv.get());
    const std::size_t out_len = std::min(len + m - 1, c.size() - start);
    for (std::size_t q = 0; q < out_len; ++q) c[start + q] += in[q] * scale;
  }

  // Renormalise by the kernel weight inside the recording (prefix sums of the taps).
  std::vector<double> prefix(m + 1, 0.0);
  for (std::size_t j = 0; j < m; ++j) prefix[j + 1] = prefix[j] + kernel[j];
  std::vector<double> y(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t lo = i >= K ? 0 : K - i;                // first tap inside
    const std::size_t hi = std::min(m - 1, K + (n - 1 - i));  // last tap inside
    y[i] = c[i + K] / (prefix[hi + 1] - prefix[lo]);
  }
  return y;
}

std::vector<double> smooth(std::span<const double> x, const BartlettWindow& window, Method method) {
  if (x.size() < window.taps())
    throw NumericalError("recording of " + std::to_string(x.size()) +
                         " samples is shorter than the smoothing window (" + std::to_string(window.taps()) + " taps)");
  if (method == Method::fft) {
    const auto k = window.coefficients();
    return convolve_fft(x, k);
  }
  return smooth_triangle(x, window);
}

std::string bartlett_definition(const BartlettWindow& window, double rate_hz) {
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "Bartlett window, M = %zu taps (L = %zu, width %.6g s at %.6g Hz), w[k] = (1 - |k|/L)/L for "
                "|k| <= L (scipy.signal.windows.bartlett(M)/L), centred; ends renormalised by the in-range "
                "weight, samples within %zu of an end flagged 'edge'",
                window.taps(), window.half_length, window.width_s(rate_hz), rate_hz, window.reach());
  return buf;
}

}  // namespace silo::analysis
