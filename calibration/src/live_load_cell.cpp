#include "silo/calibration/live_load_cell.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <fstream>
#include <numeric>
#include <thread>

#include "silo/core/error.hpp"
#include "silo/core/units.hpp"

namespace silo::calibration {
namespace {

namespace acq = silo::acquisition;

std::string g3(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

struct Stats {
  double mean = 0, sd = 0, drift = 0;  // drift: mean(second half) - mean(first half)
};

template <class It>
Stats stats(It first, It last) {
  Stats s;
  const auto n = static_cast<std::size_t>(std::distance(first, last));
  if (n == 0) return s;
  s.mean = std::accumulate(first, last, 0.0) / static_cast<double>(n);
  double ss = 0;
  for (It it = first; it != last; ++it) ss += (*it - s.mean) * (*it - s.mean);
  s.sd = n > 1 ? std::sqrt(ss / static_cast<double>(n - 1)) : 0.0;
  const auto half = n / 2;
  if (half > 0) {
    const double a = std::accumulate(first, first + static_cast<std::ptrdiff_t>(half), 0.0) / static_cast<double>(half);
    const double b =
        std::accumulate(first + static_cast<std::ptrdiff_t>(n - half), last, 0.0) / static_cast<double>(half);
    s.drift = b - a;
  }
  return s;
}

// Settled: small scatter and no significant trend. The trend is the difference of the halves' means;
// for white noise of sd s over n samples it has a standard error 2 s / sqrt(n), so a difference above
// 4 of those (or above the threshold) is a reading still moving (a decaying transient, creep).
bool steady(const Stats& s, std::size_t n, double max_sd) {
  const double trend_limit = std::min(max_sd, 4 * 2 * s.sd / std::sqrt(static_cast<double>(n)));
  return s.sd <= max_sd && std::abs(s.drift) <= trend_limit;
}

// The 24-bit ADC's clamp values: a reading there is saturated, not a load.
constexpr std::int32_t adc_max = (1 << 23) - 1, adc_min = -(1 << 23);

}  // namespace

std::size_t SettleOptions::window_samples() const {
  return static_cast<std::size_t>(std::max(2.0, std::round(window_s * rate_hz)));
}

std::optional<std::string> SettleOptions::validate() const {
  if (channel >= acq::max_channels) return "ADC channel must be 0.." + std::to_string(acq::max_channels - 1);
  if (!(rate_hz > 0) || !std::isfinite(rate_hz)) return "sample rate must be > 0 Hz";
  if (!(window_s > 0) || !std::isfinite(window_s)) return "settle window must be > 0 s";
  if (window_samples() < 4) return "settle window must hold at least 4 samples at the sample rate";
  if (!(max_sd_counts > 0) || !std::isfinite(max_sd_counts)) return "settle threshold must be > 0 counts";
  if (!(timeout_s > window_s) || !std::isfinite(timeout_s))
    return "settle timeout must be longer than the settle window";
  if (samples < 2) return "at least 2 samples must be averaged per mass";
  if (!(silence_timeout_s > 0) || !std::isfinite(silence_timeout_s)) return "silence timeout must be > 0 s";
  return std::nullopt;
}

SettledReader::SettledReader(acq::ByteSource& source, const acq::ParserOptions& parser, SettleOptions options)
    : source_(source), parser_(parser), options_(options), buffer_(4096) {
  if (auto e = options_.validate()) throw ConfigError("live calibration: " + *e);
}

void SettledReader::drain() {
  pending_.clear();
  head_ = 0;
  if (!options_.drain) return;
  // Bounded in wall time: a source faster than we read would never run dry.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (std::chrono::steady_clock::now() < until) {
    const auto r = source_.read(buffer_, std::chrono::milliseconds(0));
    if (r.status != acq::ReadStatus::data) break;  // dry (or a failure, reported by the next read)
    parser_.feed(std::span<const std::uint8_t>(buffer_.data(), r.bytes), pending_);
    pending_.clear();
  }
  (void)parser_.take_events();
}

bool SettledReader::next_sample(double& counts, const std::string& what) {
  using clock = std::chrono::steady_clock;
  const auto silence =
      std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(options_.silence_timeout_s));
  auto last_good = clock::now();
  while (true) {
    while (head_ < pending_.size()) {
      const auto& f = pending_[head_++].frame;
      if (options_.channel >= f.channels)
        throw DeviceError(source_.describe() + ": frames carry " + std::to_string(f.channels) +
                          " channel(s); ADC channel " + std::to_string(options_.channel) + " does not exist");
      if (f.status & (1u << options_.channel)) continue;  // the device marks this channel's sample stale
      const std::int32_t c = f.counts[options_.channel];
      if (c >= adc_max || c <= adc_min)
        throw DeviceError(source_.describe() + ": ADC channel " + std::to_string(options_.channel) + " saturated at " +
                          what + " (" + std::to_string(c) + " counts): the load is beyond the amplifier's range");
      counts = static_cast<double>(c);
      return true;
    }
    pending_.clear();
    head_ = 0;
    const auto r = source_.read(buffer_, std::chrono::milliseconds(100));
    switch (r.status) {
      case acq::ReadStatus::data:
        if (parser_.feed(std::span<const std::uint8_t>(buffer_.data(), r.bytes), pending_) > 0)
          last_good = clock::now();
        (void)parser_.take_events();
        break;
      case acq::ReadStatus::end:
        throw DeviceError(source_.describe() + ": the stream ended while reading " + what +
                          (r.message.empty() ? "" : " (" + r.message + ")"));
      case acq::ReadStatus::error:
        throw DeviceError(source_.describe() + ": " + (r.message.empty() ? "read error" : r.message) +
                          " while reading " + what);
      case acq::ReadStatus::timeout:
      case acq::ReadStatus::hangup: break;
    }
    if (pending_.empty() && clock::now() - last_good > silence) {
      const auto& k = parser_.counters();
      std::string why;
      if (r.status == acq::ReadStatus::hangup)
        why = "the device hung up (unplugged?)";
      else if (k.bytes == 0)
        why = "nothing received (device off, unplugged, or not streaming)";
      else
        why = std::to_string(k.bytes) + " bytes received, " + std::to_string(k.frames) + " valid frames, " +
              std::to_string(k.crc_errors) + " CRC errors, " + std::to_string(k.malformed_lines) +
              " malformed lines, " + std::to_string(k.bytes_discarded) +
              " bytes discarded (garbled stream: wrong --format or --baud?)";
      throw DeviceError(source_.describe() + ": no valid frame for " + g3(options_.silence_timeout_s) +
                        " s while reading " + what + ": " + why);
    }
  }
}

SettledReading SettledReader::read(const std::string& what) {
  const std::size_t w = options_.window_samples();
  const std::size_t check_every = std::max<std::size_t>(1, w / 20);
  const auto limit = static_cast<std::size_t>(std::ceil(options_.timeout_s * options_.rate_hz));
  std::deque<double> window;
  std::vector<double> block;
  std::size_t n = 0;
  Stats last{};
  double x = 0;
  while (true) {
    next_sample(x, what);
    ++n;
    window.push_back(x);
    if (window.size() > w) window.pop_front();
    if (n > limit)
      throw DeviceError("the reading at " + what + " did not settle within " + g3(options_.timeout_s) +
                        " s: over the last " + g3(options_.window_s) + " s sd " + g3(last.sd) + " counts, drift " +
                        g3(last.drift) + " counts (threshold " + g3(options_.max_sd_counts) +
                        " counts, --settle-sd); is the bench vibrating or the mass swinging?");
    if (window.size() < w || n % check_every != 0) continue;
    last = stats(window.begin(), window.end());
    if (!steady(last, window.size(), options_.max_sd_counts)) continue;
    // Settled: average the next N samples, and start over if the reading moved meanwhile.
    const double settle_s = static_cast<double>(n) / options_.rate_hz;
    block.clear();
    while (block.size() < options_.samples) {
      next_sample(x, what);
      block.push_back(x);
    }
    n += block.size();
    const Stats s = stats(block.begin(), block.end());
    if (steady(s, block.size(), options_.max_sd_counts)) return {s.mean, s.sd, block.size(), settle_s};
    last = s;
    window.assign(block.end() - static_cast<std::ptrdiff_t>(std::min(w, block.size())), block.end());
    if (n > limit)
      throw DeviceError("the reading at " + what + " did not stay settled within " + g3(options_.timeout_s) +
                        " s: while averaging sd " + g3(s.sd) + " counts, drift " + g3(s.drift) + " counts (threshold " +
                        g3(options_.max_sd_counts) + " counts, --settle-sd)");
  }
}

std::optional<std::string> LiveLoadCellOptions::validate() const {
  if (masses.empty()) return "no masses given (--masses 0,0.2,0.5,1,0.5,0.2,0)";
  for (double m : masses) {
    if (!std::isfinite(m)) return "masses must be finite numbers (kg)";
    if (m < 0) return "negative mass " + g3(m) + " kg: the cells are calibrated in compression";
    if (m > 1000) return "mass " + g3(m) + " kg: masses are in kg (grams given?)";
  }
  std::vector<double> distinct(masses);
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  if (distinct.size() < 2) return "at least two distinct masses are needed (a line needs two loads)";
  if (masses.size() < 3)
    return "at least three readings are needed (two leave no degree of freedom for the uncertainty)";
  return settle.validate();
}

std::string placement_prompt(double mass, const std::string& cell_name) {
  char buf[160];
  if (mass == 0)
    std::snprintf(buf, sizeof buf, "unload the %s cell (0 kg) and press Enter", cell_name.c_str());
  else
    std::snprintf(buf, sizeof buf, "place %.3f kg on the %s cell and press Enter", mass, cell_name.c_str());
  return buf;
}

LoadCellPoints read_live_points(SettledReader& reader, const LiveLoadCellOptions& options, const GoAhead& go_ahead,
                                const OnReading& on_reading, const std::string& source_name) {
  if (auto e = options.validate()) throw ConfigError("live calibration: " + *e);
  LoadCellPoints out;
  out.source = source_name;
  Direction dir = Direction::loading;
  for (std::size_t i = 0; i < options.masses.size(); ++i) {
    const double m = options.masses[i];
    char what[64];
    std::snprintf(what, sizeof what, "%.3f kg (reading %zu of %zu)", m, i + 1, options.masses.size());
    if (!go_ahead(m, placement_prompt(m, options.cell_name)))
      throw InputError(std::string("calibration aborted before the reading at ") + what + "; nothing written");
    reader.drain();
    const SettledReading r = reader.read(what);
    if (i > 0 && m > options.masses[i - 1]) dir = Direction::loading;
    if (i > 0 && m < options.masses[i - 1]) dir = Direction::unloading;
    LoadCellPoint p{m, r.mean_counts, dir, 0};
    out.points.push_back(p);
    if (on_reading) on_reading(p, r);
  }
  return out;
}

void write_load_cell_csv(const std::filesystem::path& path, const std::vector<LoadCellPoint>& points,
                         const std::vector<std::string>& notes, const std::string& header_comment) {
  namespace fs = std::filesystem;
  const fs::path tmp = path.string() + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream out(tmp);
    if (!out) throw InputError(path.string() + ": cannot write (folder missing or not writable)");
    std::size_t start = 0;
    while (start <= header_comment.size() && !header_comment.empty()) {
      const auto nl = header_comment.find('\n', start);
      out << "# " << header_comment.substr(start, nl == std::string::npos ? std::string::npos : nl - start) << "\n";
      if (nl == std::string::npos) break;
      start = nl + 1;
    }
    out << "mass_kg,counts,direction,note\n";
    char buf[64];
    for (std::size_t i = 0; i < points.size(); ++i) {
      // masses as typed (15 digits give back the same double), counts exactly (17 digits)
      std::snprintf(buf, sizeof buf, "%.15g,%.17g", points[i].mass, points[i].counts);
      std::string note = i < notes.size() ? notes[i] : "";
      std::replace(note.begin(), note.end(), ',', ';');
      out << buf << "," << to_string(points[i].direction) << "," << note << "\n";
    }
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw InputError(path.string() + ": write failed (disk full?)");
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError(path.string() + ": cannot write: " + ec.message());
  }
}

// ---------------------------------------------------------------------------------------------
std::optional<std::string> BenchOptions::validate() const {
  if (channels < 1 || channels > acq::max_channels) return "bench channels must be 1..8";
  if (channel >= channels) return "bench channel out of range";
  if (!(gain != 0) || !std::isfinite(gain)) return "bench gain must be non-zero";
  if (!std::isfinite(offset)) return "bench offset must be finite";
  if (!(rate_hz > 0) || !(speed > 0)) return "bench rate and speed must be > 0";
  if (noise_counts < 0 || mains_counts < 0 || vibration_counts < 0 || !(settle_tau_s > 0))
    return "bench noise must be >= 0";
  return std::nullopt;
}

SimulatedBench::SimulatedBench(const BenchOptions& options)
    : options_(options), rng_(options.seed), faults_(options.faults), start_(std::chrono::steady_clock::now()) {
  if (auto e = options_.validate()) throw ConfigError("simulated bench: " + *e);
  target_ = previous_ = counts_at(0);
}

double SimulatedBench::counts_at(double mass) const {
  const double value = options_.force ? mass * options_.gravity : mass;
  return (value - options_.offset) / options_.gain;
}

void SimulatedBench::place(double mass) {
  const double dt = static_cast<double>(produced_ - placed_at_) / options_.rate_hz;
  const double now = target_ + (previous_ - target_) * std::exp(-dt / options_.settle_tau_s) *
                                   std::cos(2 * pi * options_.ring_hz * dt);
  previous_ = now;
  target_ = counts_at(mass);
  placed_at_ = produced_;
}

acq::Frame SimulatedBench::next() {
  acq::Frame f;
  f.sequence = static_cast<std::uint32_t>(produced_);
  const double t = static_cast<double>(produced_) / options_.rate_hz;
  f.t_us = static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(t * 1e6)) & 0xFFFFFFFFu);
  f.channels = static_cast<std::uint8_t>(options_.channels);
  const double dt = static_cast<double>(produced_ - placed_at_) / options_.rate_hz;
  for (std::size_t c = 0; c < options_.channels; ++c) {
    double x = 1000.0 + options_.noise_counts * normal_(rng_);
    if (c == options_.channel) {
      x = target_ +
          (previous_ - target_) * std::exp(-dt / options_.settle_tau_s) * std::cos(2 * pi * options_.ring_hz * dt) +
          options_.noise_counts * normal_(rng_) + options_.vibration_counts * normal_(rng_) +
          options_.mains_counts * std::sin(2 * pi * 50 * t);
    }
    x = std::clamp(std::round(x), static_cast<double>(adc_min), static_cast<double>(adc_max));
    f.counts[c] = static_cast<std::int32_t>(x);
  }
  ++produced_;
  return f;
}

acq::ReadResult SimulatedBench::read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) {
  const double frame_rate = options_.rate_hz * options_.speed;  // frames per wall second
  while (pending_.waiting() < buffer.size()) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    if (static_cast<double>(produced_) >= elapsed * frame_rate) break;
    faults_.emit(next(), pending_.bytes(), options_.ascii);
  }
  if (pending_.waiting() == 0) {
    const auto wake = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                   std::chrono::duration<double>(static_cast<double>(produced_ + 1) / frame_rate));
    std::this_thread::sleep_until(std::min(wake, std::chrono::steady_clock::now() + timeout));
    return {acq::ReadStatus::timeout, 0, {}};
  }
  return pending_.hand_out(buffer);
}

std::string SimulatedBench::describe() const {
  char buf[128];
  std::snprintf(buf, sizeof buf, "simulated calibration bench (%g Hz, x%g speed, seed %llu)", options_.rate_hz,
                options_.speed, static_cast<unsigned long long>(options_.seed));
  return buf;
}

}  // namespace silo::calibration
