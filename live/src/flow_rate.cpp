#include "detail/flow_rate.hpp"

#include <algorithm>

#include "silo/analysis/discharge.hpp"

namespace silo::live::detail {

LiveFlowRate::LiveFlowRate(double width_s, double rate_hz, std::size_t stride)
    : window_(analysis::BartlettWindow::from_width(width_s, rate_hz)),
      stride_(std::max<std::size_t>(stride, 1)),
      margin_(2 * window_.reach() + 2) {}

void LiveFlowRate::add(std::span<const double> time, std::span<const double> mass, std::vector<double>& t_out,
                       std::vector<double>& q_out) {
  time_.insert(time_.end(), time.begin(), time.end());
  mass_.insert(mass_.end(), mass.begin(), mass.end());
  const std::uint64_t total = offset_ + time_.size();
  if (total > margin_) emit(total - margin_, t_out, q_out);
}

void LiveFlowRate::finish(std::vector<double>& t_out, std::vector<double>& q_out) {
  emit(offset_ + time_.size(), t_out, q_out);
}

void LiveFlowRate::emit(std::uint64_t until, std::vector<double>& t_out, std::vector<double>& q_out) {
  if (until <= next_ || time_.size() < window_.taps()) return;
  // Context: q[i] reads m[i - margin .. i + margin]; start the segment that far before next_ (or at
  // the recording's start, where the whole-run analysis renormalises the same way).
  const std::uint64_t from = next_ > offset_ + margin_ ? next_ - margin_ : offset_;
  const auto a = static_cast<std::size_t>(from - offset_);
  const std::span<const double> t(time_.data() + a, time_.size() - a), m(mass_.data() + a, mass_.size() - a);
  if (t.size() < window_.taps()) return;
  const auto ts = analysis::smooth(t, window_);
  const auto ms = analysis::smooth(m, window_);
  const auto q = analysis::smooth(analysis::derivative(ts, ms), window_);
  for (std::uint64_t i = next_; i < until; ++i) {
    if (i % stride_ == 0) {
      t_out.push_back(time_[static_cast<std::size_t>(i - offset_)]);
      q_out.push_back(q[static_cast<std::size_t>(i - from)]);
    }
  }
  next_ = until;
  // Keep only the context the next update needs.
  if (next_ > offset_ + 2 * margin_ + 4096) {
    const auto drop = static_cast<std::size_t>(next_ - margin_ - offset_);
    time_.erase(time_.begin(), time_.begin() + static_cast<std::ptrdiff_t>(drop));
    mass_.erase(mass_.begin(), mass_.begin() + static_cast<std::ptrdiff_t>(drop));
    offset_ += drop;
  }
}

}  // namespace silo::live::detail
