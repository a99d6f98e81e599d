#pragma once
// Q(t) as the recording grows, by the analysis' chain (silo/analysis/discharge.cpp):
// Q = smooth(d smooth(m) / d smooth(t)) with one Bartlett window. A sample's Q depends on the masses
// within 2 reach + 1 samples of it, so each update recomputes only the tail and emits the samples
// that no later frame can change: the same values as the whole-run analysis, one window late.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "silo/analysis/smoothing.hpp"

namespace silo::live::detail {

class LiveFlowRate {
 public:
  // Every `stride`-th sample is emitted (the display needs no 1 kHz Q).
  LiveFlowRate(double width_s, double rate_hz, std::size_t stride);
  // Appends frames; emits the settled Q samples into (t_out, q_out).
  void add(std::span<const double> time, std::span<const double> mass, std::vector<double>& t_out,
           std::vector<double>& q_out);
  // The recording has ended: emits the rest (the end renormalised like the whole-run analysis).
  void finish(std::vector<double>& t_out, std::vector<double>& q_out);
  std::size_t margin() const { return margin_; }

 private:
  void emit(std::uint64_t until, std::vector<double>& t_out, std::vector<double>& q_out);

  analysis::BartlettWindow window_;
  std::size_t stride_, margin_;
  std::uint64_t offset_ = 0;  // sample index of time_[0]
  std::uint64_t next_ = 0;    // next sample index to emit
  std::vector<double> time_, mass_;
};

}  // namespace silo::live::detail
