#include "silo/acquisition/simulated_device.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "silo/core/numerics.hpp"
#include "silo/core/results.hpp"
#include "silo/core/units.hpp"

namespace silo::acquisition {

std::optional<std::string> DischargeModel::validate() const {
  if (!(silo_mass > 0)) return "silo_mass must be > 0 kg";
  if (!(flow_rate > 0)) return "flow_rate must be > 0 kg/s";
  if (!(flow_rate_end > 0) || flow_rate_end > flow_rate) return "flow_rate_end must be in (0, flow_rate]";
  if (!(open_time >= 0)) return "open_time must be >= 0 s";
  if (!(janssen_mass > 0)) return "janssen_mass must be > 0 kg";
  if (!(grain_mass > 0)) return "grain_mass must be > 0 kg";
  if (!(fall_speed >= 0)) return "fall_speed must be >= 0 m/s";
  return std::nullopt;
}

namespace {
bool increasing(const std::vector<double>& v) {
  for (std::size_t i = 1; i < v.size(); ++i)
    if (!(v[i] > v[i - 1])) return false;
  return true;
}
bool finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

}  // namespace

ReadResult PendingBytes::hand_out(std::span<std::uint8_t> buffer) {
  const std::size_t n = std::min(buffer.size(), waiting());
  std::copy_n(bytes_.begin() + static_cast<std::ptrdiff_t>(head_), n, buffer.begin());
  head_ += n;
  if (head_ == bytes_.size()) {
    bytes_.clear();
    head_ = 0;
  }
  return {ReadStatus::data, n, {}};
}

std::optional<std::string> DischargePlayback::validate() const {
  if (mass_time.size() < 2 || mass_time.size() != discharged_mass.size())
    return "playback needs >= 2 (time, discharged mass) points of equal count";
  if (force_time.size() < 2 || force_time.size() != basal_force.size())
    return "playback needs >= 2 (time, basal force) points of equal count";
  if (!increasing(mass_time) || !increasing(force_time)) return "playback times must increase";
  if (!finite(discharged_mass) || !finite(basal_force)) return "playback values must be finite";
  if (mass_time.front() < 0 || force_time.front() < 0) return "playback times start at the opening (>= 0 s)";
  for (std::size_t i = 1; i < discharged_mass.size(); ++i)
    if (discharged_mass[i] < discharged_mass[i - 1]) return "playback discharged mass must not decrease";
  if (discharged_mass.front() < 0) return "playback discharged mass must be >= 0";
  if (!(initial_mass >= discharged_mass.back() * (1 - 1e-9) && initial_mass > 0))
    return "playback initial mass must be > 0 and >= the discharged mass";
  if (!std::isfinite(static_basal_force)) return "playback static basal force must be finite";
  return std::nullopt;
}

DischargePlayback read_playback(const std::filesystem::path& file) {
  const auto run = results::read(file, {.raw = false, .snapshots = false, .fields = false});
  const std::string where = file.string();
  if (!run.discharge) throw FormatError(where + ": no /discharge table to play back");
  const auto& t = *run.discharge;
  const auto& time = t.at(names::time).values;
  const auto& force = t.at(names::basal_force).values;
  DischargePlayback p;
  p.description = where;
  if (time.size() < 2) throw FormatError(where + ": /discharge has fewer than 2 rows");
  p.force_time = time;
  p.basal_force = force;
  if (const auto* rate = t.find(names::flow_rate)) {
    // Window averages (the DEM's): the mass at the window edges, halfway between the centres.
    const auto& q = rate->values;
    const std::size_t n = time.size();
    p.mass_time.resize(n + 1);
    p.discharged_mass.resize(n + 1);
    p.mass_time[0] = std::max(0.0, time[0] - 0.5 * (time[1] - time[0]));
    p.discharged_mass[0] = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double edge = i + 1 < n ? 0.5 * (time[i] + time[i + 1]) : time[i] + 0.5 * (time[i] - time[i - 1]);
      p.mass_time[i + 1] = edge;
      const double qi = std::isfinite(q[i]) ? std::max(0.0, q[i]) : 0.0;
      p.discharged_mass[i + 1] = p.discharged_mass[i] + qi * (edge - p.mass_time[i]);
    }
  } else {
    p.mass_time = time;
    p.discharged_mass = t.at(names::discharged_mass).values;
  }
  const auto& md = run.metadata;
  const auto grains = md.dem.get("grains_total");
  p.initial_mass = grains && is_given(md.unit_grain_mass) ? *grains * md.unit_grain_mass : 0.0;
  p.initial_mass = std::max(p.initial_mass, p.discharged_mass.back());
  if (is_given(md.unit_grain_mass)) p.unit_grain_mass = md.unit_grain_mass;
  p.static_basal_force = force.front();
  if (run.filling && run.filling->has(names::basal_force) && run.filling->rows() > 0)
    p.static_basal_force = run.filling->at(names::basal_force).values.back();
  if (auto e = p.validate()) throw FormatError(where + ": " + *e);
  return p;
}

std::optional<std::string> SimulationOptions::validate() const {
  if (!(rate_hz > 0 && rate_hz <= 1e6)) return "rate_hz must be in (0, 1e6]";
  if (!(duration_s >= 0)) return "duration_s must be >= 0";
  if (!(end_tail_s >= 0)) return "end_tail_s must be >= 0";
  if (!(basal.gain != 0) || !(scale.gain != 0)) return "load-cell gains must be non-zero";
  if (playback) {
    if (auto e = playback->validate()) return *e;
  }
  return discharge.validate();
}

SimulatedRig::SimulatedRig(const SimulationOptions& options)
    : options_(options),
      rng_(options.seed),
      silo_mass_(options.playback ? options.playback->initial_mass : options.discharge.silo_mass) {
  std::uniform_real_distribution<double> phase(0.0, 2 * pi);
  mains_phase_basal_ = phase(rng_);
  mains_phase_scale_ = phase(rng_);
  // Free fall from the orifice to the scale takes v / g.
  const double fall_time = options_.discharge.fall_speed / standard_gravity;
  fall_queue_.assign(static_cast<std::size_t>(std::ceil(fall_time * options_.rate_hz)) + 1, 0.0);
}

Frame SimulatedRig::next() {
  const DischargeModel& d = options_.discharge;
  const double dt = 1.0 / options_.rate_hz;
  const double t = time();
  const bool flowing = t >= d.open_time && silo_mass_ > 0;

  // Mass leaving the orifice in this sample.
  double out = 0;
  if (options_.playback) {
    if (t >= d.open_time) {
      const auto& p = *options_.playback;
      const double played = numerics::interpolate_forward(p.mass_time, p.discharged_mass, t - d.open_time, mass_index_);
      out = std::clamp(played - played_out_, 0.0, silo_mass_);
      played_out_ = std::max(played_out_, played);
      silo_mass_ -= out;
    }
  } else if (flowing) {
    const double w = d.flow_rate_end + (d.flow_rate - d.flow_rate_end) * silo_mass_ / d.silo_mass;
    out = std::min(silo_mass_, w * dt);
    silo_mass_ -= out;
  }
  if (out > 0) last_outflow_ = sequence_;
  // It lands on the scale a fall time later, as whole grains (Poisson).
  fall_queue_[fall_head_] += out;
  fall_head_ = (fall_head_ + 1) % fall_queue_.size();
  const double arriving = fall_queue_[fall_head_];
  fall_queue_[fall_head_] = 0;
  double impact_kg = 0;
  if (arriving > 0) {
    std::poisson_distribution<int> grains(arriving / d.grain_mass);
    const int n = grains(rng_);
    const double landed_now = n * d.grain_mass;
    landed_ += landed_now;
    // Impulse m v within one sample, read as a mass: m v / (g dt).
    impact_kg = landed_now * d.fall_speed / (standard_gravity * dt);
  }
  landed_ = std::min(landed_, silo_mass_total());
  scale_mass_ = landed_ + impact_kg;

  if (options_.playback) {
    // The played force: the static force at the opening, then the played curve.
    const auto& p = *options_.playback;
    const double tr = t - d.open_time;
    if (tr < 0) {
      basal_force_ = p.static_basal_force;
    } else if (tr < p.force_time.front()) {
      const double u = tr / p.force_time.front();
      basal_force_ = p.static_basal_force + u * (p.basal_force.front() - p.static_basal_force);
    } else {
      basal_force_ = numerics::interpolate_forward(p.force_time, p.basal_force, tr, force_index_);
    }
  } else {
    // Janssen saturation (or the hydrostatic weight) of the basal force; a first-order fluctuation
    // while flowing.
    double fb = d.basal_model == BasalModel::hydrostatic
                    ? standard_gravity * silo_mass_
                    : standard_gravity * d.janssen_mass * (1 - std::exp(-silo_mass_ / d.janssen_mass));
    if (flowing) {
      const double tau = 0.02;  // s, correlation time of the force fluctuations
      const double a = std::exp(-dt / tau);
      fluctuation_ = a * fluctuation_ + std::sqrt(1 - a * a) * d.basal_fluctuation * normal_(rng_);
      fb *= d.dynamic_factor * (1 + fluctuation_);
    }
    basal_force_ = fb;
  }

  auto counts = [&](const LoadCellModel& m, double value, double phase) {
    const double c = (value - m.offset) / m.gain + m.drift_counts_per_s * t +
                     m.mains_counts * std::sin(2 * pi * m.mains_hz * t + phase) + m.noise_counts * normal_(rng_);
    return static_cast<std::int32_t>(std::clamp(std::round(c), -8388608.0, 8388607.0));
  };
  Frame f;
  f.sequence = sequence_;
  f.t_us = static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(t * 1e6)));
  f.channels = 2;
  f.counts[0] = counts(options_.basal, basal_force_, mains_phase_basal_);
  f.counts[1] = counts(options_.scale, scale_mass_, mains_phase_scale_);
  ++sequence_;
  return f;
}

namespace {
calibration_record::LoadCell make_calibration(const LoadCellModel& m, const char* channel, const char* quantity,
                                              const char* unit) {
  calibration_record::LoadCell c;
  c.id = std::string("simulated-") + channel;
  c.channel = channel;
  c.date = "2026-01-01";
  c.quantity = quantity;
  c.unit = unit;
  c.gain = m.gain;
  c.offset = m.offset;
  c.gain_se = 0;
  c.offset_se = 0;
  c.gain_offset_cov = 0;
  c.points = 0;
  c.notes = "exact inverse of the simulated ADC (no calibration measurement)";
  return c;
}
}  // namespace

double SimulatedRig::silo_mass_total() const {
  return options_.playback ? options_.playback->initial_mass : options_.discharge.silo_mass;
}

bool SimulatedRig::discharge_over() const {
  const double t = time();
  const double open = options_.discharge.open_time;
  const bool source_done = options_.playback ? t >= open + options_.playback->end_time() : t > open && silo_mass_ <= 0;
  return source_done && sequence_ > last_outflow_ + fall_queue_.size();
}

calibration_record::LoadCell SimulatedRig::basal_calibration() const {
  return make_calibration(options_.basal, "basal_force", "force", units::newton);
}
calibration_record::LoadCell SimulatedRig::scale_calibration() const {
  return make_calibration(options_.scale, "discharged_mass", "mass", units::kilogram);
}

FaultInjector::FaultInjector(FaultOptions options) : options_(options), rng_(options.seed) {}

void FaultInjector::emit(const Frame& frame, std::vector<std::uint8_t>& out, bool ascii) {
  if (options_.skip_count > 0 && frame.sequence - options_.skip_from < options_.skip_count) {
    ++tally_.skipped;
    return;
  }
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (options_.garbage_probability > 0 && u(rng_) < options_.garbage_probability) {
    const auto n = std::uniform_int_distribution<int>(1, 64)(rng_);
    for (int i = 0; i < n; ++i) {
      out.push_back(static_cast<std::uint8_t>(std::uniform_int_distribution<int>(0, 255)(rng_)));
    }
    ++tally_.garbage_bursts;
    tally_.garbage_bytes += static_cast<std::uint64_t>(n);
  }
  scratch_.clear();
  if (ascii) {
    encode_line(frame, scratch_);
  } else {
    encode_frame(frame, scratch_);
  }
  if (options_.bitflip_probability > 0 && u(rng_) < options_.bitflip_probability) {
    const auto bit = std::uniform_int_distribution<std::size_t>(0, scratch_.size() * 8 - 1)(rng_);
    scratch_[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    ++tally_.bitflips;
  } else if (options_.truncate_probability > 0 && u(rng_) < options_.truncate_probability) {
    scratch_.resize(std::uniform_int_distribution<std::size_t>(3, scratch_.size() - 1)(rng_));
    ++tally_.truncations;
  }
  out.insert(out.end(), scratch_.begin(), scratch_.end());
  ++tally_.frames_sent;
}

namespace {
class SimulatedSource : public ByteSource {
 public:
  SimulatedSource(const SimulationOptions& options, const FaultOptions& faults)
      : options_(options), rig_(options), faults_(faults), start_(std::chrono::steady_clock::now()) {
    if (auto e = options.validate()) throw ConfigError("simulated device: " + *e);
    last_frames_ =
        options.duration_s > 0 ? static_cast<std::uint64_t>(options.duration_s * options.rate_hz) : UINT64_MAX;
  }
  ReadResult read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) override {
    while (pending_.waiting() < buffer.size()) {
      // Without a duration the device ends by itself a short tail after the discharge is over.
      if (options_.duration_s == 0 && last_frames_ == UINT64_MAX && rig_.discharge_over()) {
        last_frames_ = produced_ + static_cast<std::uint64_t>(std::llround(options_.end_tail_s * options_.rate_hz));
      }
      if (produced_ >= last_frames_) break;
      if (options_.realtime) {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        if (static_cast<double>(produced_) >= elapsed * options_.rate_hz) break;
      }
      faults_.emit(rig_.next(), pending_.bytes(), options_.ascii);
      ++produced_;
    }
    if (pending_.waiting() == 0) {
      if (produced_ >= last_frames_ && !options_.silent_after_duration) {
        return {ReadStatus::end, 0, "simulated run finished"};
      }
      // Nothing due yet: sleep until the next frame (or the timeout).
      const double next_at = static_cast<double>(produced_ + 1) / options_.rate_hz;
      const auto wake = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                     std::chrono::duration<double>(next_at));
      const auto limit = std::chrono::steady_clock::now() + timeout;
      std::this_thread::sleep_until(produced_ >= last_frames_ ? limit : std::min(wake, limit));
      return {ReadStatus::timeout, 0, {}};
    }
    return pending_.hand_out(buffer);
  }
  std::string describe() const override {
    char buf[96];
    std::snprintf(buf, sizeof buf, "simulated rig (%g Hz, seed %llu)", options_.rate_hz,
                  static_cast<unsigned long long>(options_.seed));
    std::string d = buf;
    if (options_.playback) d += ", playing " + options_.playback->description;
    return d;
  }

 private:
  SimulationOptions options_;
  SimulatedRig rig_;
  FaultInjector faults_;
  std::chrono::steady_clock::time_point start_;
  PendingBytes pending_;
  std::uint64_t produced_ = 0;
  std::uint64_t last_frames_ = 0;
};
}  // namespace

std::unique_ptr<ByteSource> open_simulated(const SimulationOptions& options, const FaultOptions& faults) {
  return std::make_unique<SimulatedSource>(options, faults);
}

}  // namespace silo::acquisition
