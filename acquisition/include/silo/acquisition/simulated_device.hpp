#pragma once
// A simulated rig, so that the demo and the tests run without hardware: two load cells (basal force
// F_b under the silo's bottom plate, discharged mass on the scale) behind a 24-bit ADC, emitting the
// wire protocol. The model (docs/acquisition-protocol.md, "Simulated device"):
//   mass in the silo   m(t): filled m0, falls at W(m) once the orifice opens at t_open;
//                      W(m) = W_end + (W_0 - W_end) m / m0 (W_end = W_0 for hard grains; smaller
//                      for soft grains, whose flow rate decreases with the fill height)
//   basal force        janssen: F_b = g M_J (1 - exp(-m / M_J)) (saturation at the Janssen mass M_J);
//                      hydrostatic: F_b = g m (soft, low-friction grains); times `dynamic_factor`
//                      while flowing, with relative fluctuations
//   or, with a DischargePlayback (e.g. a `silo simulate` run): m(t) and F_b(t) played from it
//   scale reading      m0 - m delayed by the fall time, plus the impacts of single grains
//                      (Poisson arrivals, impulse m_g v each, within one sample)
//   ADC counts         (value - offset) / gain + drift + 50 Hz pick-up + white noise, rounded,
//                      clamped to 24 bits.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "silo/acquisition/protocol.hpp"
#include "silo/acquisition/source.hpp"
#include "silo/core/calibration_record.hpp"

namespace silo::acquisition {

// How the model's basal force depends on the mass in the silo.
enum class BasalModel {
  janssen,     // F_b = g M_J (1 - exp(-m / M_J)): wall friction screens the weight (hard, frictional grains)
  hydrostatic  // F_b = g m: the whole weight on the bottom plate (soft, low-friction hydrogel)
};

// A discharge to play instead of the model: the mass that has left the orifice and the basal force,
// against the time since the orifice opened. read_playback() takes it from any results file with a
// /discharge table (a `silo simulate` run, an analysed recording, an average).
struct DischargePlayback {
  std::vector<double> mass_time;        // s since the orifice opened, increasing
  std::vector<double> discharged_mass;  // kg that left the orifice by mass_time (cumulative)
  std::vector<double> force_time;       // s since the orifice opened, increasing
  std::vector<double> basal_force;      // N at force_time
  double initial_mass = 0;              // kg in the silo at the opening (>= discharged_mass.back())
  double static_basal_force = 0;        // N before the orifice opens
  double unit_grain_mass = 0;           // kg per grain when the file says (else 0)
  std::string description;              // where it came from
  std::optional<std::string> validate() const;
  double end_time() const { return mass_time.empty() ? 0 : mass_time.back(); }
};

// Reads /discharge of a results file: time and basal_force, and the cumulative discharged mass from
// flow_rate (integrated over the sample windows, as the DEM writes them) or else discharged_mass.
// The mass at the opening comes from the run's grains (metadata grains_total x unit_grain_mass, a
// simulation) or the last discharged mass; the static force from the last row of /filling, or the
// first basal force. Throws FormatError naming the file when a column is missing or unordered.
DischargePlayback read_playback(const std::filesystem::path& results_file);

struct DischargeModel {
  double silo_mass = 3.0;       // m0 (kg) of grains filled
  double flow_rate = 0.25;      // W_0 (kg/s) at the start of the discharge
  double flow_rate_end = 0.25;  // W_end (kg/s) when the silo is empty (soft grains: < W_0)
  double open_time = 2.0;       // t_open (s) after the first frame
  BasalModel basal_model = BasalModel::janssen;
  double janssen_mass = 1.2;        // M_J (kg): F_b saturates at M_J g (basal_model janssen)
  double dynamic_factor = 0.9;      // F_b while flowing / static F_b at the same mass
  double basal_fluctuation = 0.02;  // relative sd of F_b while flowing
  double grain_mass = 2.0e-4;       // m_g (kg), one pea
  double fall_speed = 2.0;          // v (m/s) of the grains hitting the scale
  std::optional<std::string> validate() const;
};

struct LoadCellModel {
  double gain = 1e-5;             // unit per count (N or kg)
  double offset = 0.0;            // unit at zero counts
  double noise_counts = 30;       // white noise sd
  double drift_counts_per_s = 2;  // linear drift
  double mains_counts = 20;       // 50 Hz pick-up amplitude
  double mains_hz = 50;
};

struct SimulationOptions {
  double rate_hz = 1000;
  DischargeModel discharge;
  LoadCellModel basal{2.5e-5, 0.0, 30, 2, 20, 50};  // about 200 N full scale
  LoadCellModel scale{1.0e-6, 0.0, 30, 1, 20, 50};  // about 8 kg full scale
  std::uint64_t seed = 1;
  bool realtime = true;                       // pace frames by the clock; false: as fast as they are read
  std::optional<DischargePlayback> playback;  // play this discharge instead of the model's m(t), F_b(m)
  double duration_s = 0;                      // device time after which the source ends; 0: once the discharge is over
  double end_tail_s = 2;                      // with duration_s = 0: frames sent after the discharge is over (s)
  bool silent_after_duration = false;         // then go silent (like an unplugged cable) instead of ending
  bool ascii = false;                         // emit the ASCII line form instead of binary frames
  std::optional<std::string> validate() const;
};

// The physics of the rig, sample by sample.
class SimulatedRig {
 public:
  explicit SimulatedRig(const SimulationOptions& options);
  // The next frame (channel 0: basal force, channel 1: discharged mass).
  Frame next();
  double time() const { return static_cast<double>(sequence_) / options_.rate_hz; }  // s, of next()
  // Truth of the last frame (without ADC noise and drift).
  double basal_force() const { return basal_force_; }  // N
  double scale_mass() const { return scale_mass_; }    // kg, including impact forces
  double silo_mass() const { return silo_mass_; }      // kg still in the silo
  // True once nothing more will fall: the silo is empty (or the played discharge has ended) and
  // every grain that left the orifice has landed on the scale.
  bool discharge_over() const;
  // The calibration records that invert the simulated ADC (what a calibration would find).
  calibration_record::LoadCell basal_calibration() const;
  calibration_record::LoadCell scale_calibration() const;

 private:
  double silo_mass_total() const;  // kg filled
  SimulationOptions options_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uint32_t sequence_ = 0;
  double silo_mass_;
  double mains_phase_basal_, mains_phase_scale_;
  std::vector<double> fall_queue_;  // mass leaving the orifice, per sample, until it lands
  std::size_t fall_head_ = 0;
  std::uint32_t last_outflow_ = 0;                // sequence of the last sample with mass leaving the orifice
  std::size_t mass_index_ = 0, force_index_ = 0;  // playback segments holding the current time
  double played_out_ = 0;                         // kg that left the orifice by the current time (playback)
  double landed_ = 0;
  double basal_force_ = 0, scale_mass_ = 0;
  double fluctuation_ = 0;
};

// Byte-level faults for tests and demos: garbage bursts, bit flips, truncated frames, a skipped
// sequence range. Each probability is per frame.
struct FaultOptions {
  double garbage_probability = 0;   // insert 1..64 random bytes before the frame
  double bitflip_probability = 0;   // flip one random bit of the frame (the CRC catches it)
  double truncate_probability = 0;  // send only a random prefix of the frame
  std::uint32_t skip_from = 0;      // frames with sequence in [skip_from, skip_from + skip_count)
  std::uint32_t skip_count = 0;     //   are not sent
  std::uint64_t seed = 7;
};

class FaultInjector {
 public:
  struct Tally {
    std::uint64_t frames_sent = 0, garbage_bursts = 0, garbage_bytes = 0, bitflips = 0, truncations = 0, skipped = 0;
  };
  explicit FaultInjector(FaultOptions options = {});
  // Appends the encoding of `frame` (with whatever fault strikes it) to `out`.
  void emit(const Frame& frame, std::vector<std::uint8_t>& out, bool ascii = false);
  const Tally& tally() const { return tally_; }

 private:
  FaultOptions options_;
  std::mt19937_64 rng_;
  Tally tally_;
  std::vector<std::uint8_t> scratch_;
};

// The bytes a simulated device has produced ahead of its reader, handed out in order: the buffer
// of the rig's and the calibration bench's read().
class PendingBytes {
 public:
  std::vector<std::uint8_t>& bytes() { return bytes_; }  // append here (FaultInjector::emit)
  std::size_t waiting() const { return bytes_.size() - head_; }
  // Copies up to buffer.size() waiting bytes into `buffer`: a data result (needs waiting() > 0).
  ReadResult hand_out(std::span<std::uint8_t> buffer);

 private:
  std::vector<std::uint8_t> bytes_;
  std::size_t head_ = 0;
};

// The simulated rig as a byte source.
std::unique_ptr<ByteSource> open_simulated(const SimulationOptions& options, const FaultOptions& faults = {});

}  // namespace silo::acquisition
