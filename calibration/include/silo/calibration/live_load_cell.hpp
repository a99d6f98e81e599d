#pragma once
// Load-cell calibration read live from the rig (docs/calibration.md, "Live from the rig"): for each
// known mass the operator is asked to place it, the reading is watched until it settles (the sd of a
// sliding window and the drift between the window's halves both below a threshold), then N samples
// are averaged into one LoadCellPoint. The points are then fitted by fit_load_cell(), exactly as the
// CSV path does, and can be written as that CSV (write_load_cell_csv) so that the fit is reproducible.
//
// The bytes come through silo::acquisition's sources (serial, TCP, replay, simulated rig) and its
// frame parser. SimulatedBench is a rig with a calibration bench (a known gain and offset, a settling
// transient after each placement) for tests and for trying the procedure without hardware.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "silo/acquisition/parser.hpp"
#include "silo/acquisition/simulated_device.hpp"
#include "silo/acquisition/source.hpp"
#include "silo/calibration/load_cell.hpp"

namespace silo::calibration {

struct SettleOptions {
  std::size_t channel = 0;  // ADC channel of the frame (0: basal force, 1: discharged mass)
  double rate_hz = 1000;    // nominal sample rate: turns the windows below into sample counts
  double window_s = 0.5;    // sliding window watched for stability
  // Settled: the window's sd at most this, and the trend |mean(2nd half) - mean(1st half)| at most this
  // and at most 4 of its standard errors (4 * 2 sd / sqrt(n)): no significant movement left.
  double max_sd_counts = 100;
  double timeout_s = 30;         // per mass: no settled reading within this is an error
  std::size_t samples = 1000;    // samples averaged once settled
  double silence_timeout_s = 2;  // no valid frame for this long is an error (unplugged, wrong format)
  bool drain = true;             // discard what the device sent before the go-ahead (paced sources)

  std::size_t window_samples() const;
  std::optional<std::string> validate() const;
};

// One settled, averaged reading.
struct SettledReading {
  double mean_counts = 0;
  double sd_counts = 0;  // of the averaged samples
  std::size_t samples = 0;
  double settle_s = 0;  // device time from the go-ahead to the start of the averaging
};

// Reads settled averages of one channel from a byte source. Throws DeviceError (one line) when the
// source fails, ends or goes silent, sends no valid frame (garbled stream, wrong format), lacks the
// channel, saturates, or never settles.
class SettledReader {
 public:
  SettledReader(acquisition::ByteSource& source, const acquisition::ParserOptions& parser, SettleOptions options);
  // Discards the bytes the source already holds (sent while the operator was placing the mass).
  void drain();
  // Waits for the reading to settle and averages options.samples samples. `what` names the step in
  // messages ("0.500 kg").
  SettledReading read(const std::string& what);
  const acquisition::ParserCounters& counters() const { return parser_.counters(); }

 private:
  bool next_sample(double& counts, const std::string& what);  // false: none within the silence timeout

  acquisition::ByteSource& source_;
  acquisition::FrameParser parser_;
  SettleOptions options_;
  std::vector<acquisition::Sample> pending_;
  std::size_t head_ = 0;
  std::vector<std::uint8_t> buffer_;
};

// The procedure: masses in the order they are placed, the go-ahead and the device.
struct LiveLoadCellOptions {
  std::vector<double> masses;  // kg, in order (e.g. 0, 0.2, 0.5, 1, 0.5, 0.2, 0)
  std::string cell_name;       // "basal" / "scale", for the prompts
  SettleOptions settle;
  std::optional<std::string> validate() const;
};

// Asks for a mass (prompt text) and returns when the operator gave the go-ahead; returns false to abort
// (stdin closed, "q").
using GoAhead = std::function<bool(double mass, const std::string& prompt)>;
// Called with each reading once averaged (for the report).
using OnReading = std::function<void(const LoadCellPoint&, const SettledReading&)>;

// Runs the procedure and returns the points (directions inferred from the order, as for the CSV).
// Throws DeviceError from the reader, InputError when the operator aborts; nothing is written.
LoadCellPoints read_live_points(SettledReader& reader, const LiveLoadCellOptions& options, const GoAhead& go_ahead,
                                const OnReading& on_reading = {}, const std::string& source_name = "live");

// "place 0.500 kg on the basal cell and press Enter" (or "unload the basal cell (0 kg) ...").
std::string placement_prompt(double mass, const std::string& cell_name);

// Writes points as the CSV of docs/calibration.md (mass_kg,counts,direction,note; counts with 17
// significant digits, so read_load_cell_csv gives back the same numbers), atomically.
void write_load_cell_csv(const std::filesystem::path& path, const std::vector<LoadCellPoint>& points,
                         const std::vector<std::string>& notes, const std::string& header_comment);

// ---------------------------------------------------------------------------------------------
// A simulated calibration bench: the rig's ADC frames, with a settable mass on one cell.
struct BenchOptions {
  std::size_t channels = 2;
  std::size_t channel = 0;  // the cell being calibrated
  bool force = true;        // the cell reads m g (basal) or m (scale)
  double gravity = 9.80665;
  double gain = 2.5e-5;        // record unit per count
  double offset = -0.2;        // record unit at zero counts
  double noise_counts = 30;    // white noise sd
  double mains_counts = 20;    // 50 Hz pick-up
  double settle_tau_s = 0.15;  // the plate rings after a placement: exp(-t/tau) cos(2 pi f t)
  double ring_hz = 6;
  double vibration_counts = 0;  // extra noise that never settles (a bench on a running pump)
  double rate_hz = 1000;
  double speed = 1;  // device time per wall time (> 1: faster than real time, still paced)
  bool ascii = false;
  std::uint64_t seed = 1;
  acquisition::FaultOptions faults;
  std::optional<std::string> validate() const;
};

class SimulatedBench : public acquisition::ByteSource {
 public:
  explicit SimulatedBench(const BenchOptions& options);
  // The operator places `mass` kg now (device time of the next frame).
  void place(double mass);
  acquisition::ReadResult read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) override;
  std::string describe() const override;
  // The counts the bench settles to at `mass` (without noise).
  double counts_at(double mass) const;

 private:
  acquisition::Frame next();

  BenchOptions options_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  acquisition::FaultInjector faults_;
  std::chrono::steady_clock::time_point start_;
  std::uint64_t produced_ = 0;
  double target_ = 0, previous_ = 0;  // counts
  std::uint64_t placed_at_ = 0;       // frame index of the last placement
  acquisition::PendingBytes pending_;
};

}  // namespace silo::calibration
