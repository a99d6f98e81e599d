#include "silo/analysis/repair.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "silo/core/error.hpp"
#include "silo/core/numerics.hpp"

namespace silo::analysis {
namespace {

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}

}  // namespace

std::optional<std::string> RepairOptions::validate() const {
  if (!(gap_factor > 1)) return "gap factor must be > 1";
  if (!(max_gap_s >= 0)) return "maximal gap must be >= 0 s";
  return std::nullopt;
}

namespace {

// The usual case: finite increasing time stamps without gaps, finite values. True when `rec` is so
// (its interval set and no gap marked), false when it needs the repairs below.
bool already_clean(Recording& rec, const RepairOptions& options) {
  const std::size_t n0 = rec.time.size();
  bool clean = std::isfinite(rec.time[0]);
  std::vector<double> dts(n0 - 1);
  double max_dt = 0;
  for (std::size_t i = 1; i < n0 && clean; ++i) {
    dts[i - 1] = rec.time[i] - rec.time[i - 1];
    clean = std::isfinite(rec.time[i]) && dts[i - 1] > 0;
    max_dt = std::max(max_dt, dts[i - 1]);
  }
  for (const auto& c : rec.channels)
    for (std::size_t i = 0; i < n0 && clean; ++i) clean = std::isfinite(c[i]);
  if (!clean) return false;
  const double dt = numerics::median(std::move(dts));
  if (max_dt > options.gap_factor * dt) return false;
  rec.interval = dt;
  rec.gap.assign(n0, false);
  return true;
}

// The frames to keep: time stamps must be finite and non-decreasing; equal consecutive stamps are
// duplicates, dropped with one event.
std::vector<std::size_t> distinct_stamps(const Recording& rec, std::vector<results::Event>& events) {
  const std::size_t n0 = rec.time.size();
  std::vector<std::size_t> keep;
  keep.reserve(n0);
  std::size_t duplicates = 0;
  std::int64_t first_dup = -1;
  for (std::size_t i = 0; i < n0; ++i) {
    if (!std::isfinite(rec.time[i])) throw InputError("time stamp of sample " + std::to_string(i) + " is not finite");
    if (!keep.empty()) {
      const double prev = rec.time[keep.back()];
      if (rec.time[i] < prev)
        throw InputError("time runs backwards at sample " + std::to_string(i) +
                         fmt(" (t = %.9g s after %.9g s)", rec.time[i], prev));
      if (rec.time[i] == prev) {
        if (first_dup < 0) first_dup = static_cast<std::int64_t>(i);
        ++duplicates;
        continue;
      }
    }
    keep.push_back(i);
  }
  if (duplicates > 0) {
    results::Event e;
    e.kind = "duplicate_time";
    e.sample_index = first_dup;
    e.time = rec.time[static_cast<std::size_t>(first_dup)];
    e.count = static_cast<std::int64_t>(duplicates);
    e.detail = std::to_string(duplicates) + " frames with a repeated time stamp dropped (first at sample " +
               std::to_string(first_dup) + ")";
    events.push_back(e);
  }
  return keep;
}

// The kept frames again, with the gaps longer than gap_factor median intervals refilled at the
// median interval by linear interpolation (one event a gap); `original` is each frame's index in
// the input, -1 for a refilled one.
struct Rebuilt {
  std::vector<double> time;
  std::vector<std::vector<double>> channels;
  std::vector<bool> gap;
  std::vector<std::int64_t> original;
};
Rebuilt refill_gaps(const Recording& rec, const std::vector<std::size_t>& keep, double dt, const RepairOptions& options,
                    std::vector<results::Event>& events) {
  std::vector<double> time;
  std::vector<std::vector<double>> ch(rec.channels.size());
  std::vector<bool> gap;
  std::vector<std::int64_t> original;  // frame index in the input, -1 for refilled frames
  time.reserve(keep.size());
  for (auto& c : ch) c.reserve(keep.size());
  for (std::size_t k = 0; k < keep.size(); ++k) {
    const std::size_t i = keep[k];
    if (k > 0) {
      const double t0 = rec.time[keep[k - 1]], t1 = rec.time[i];
      if (t1 - t0 > options.gap_factor * dt) {
        if (t1 - t0 > options.max_gap_s)
          throw InputError("gap of " + fmt("%.6g s at t = %.9g s (frame %.0f)", t1 - t0, t0, static_cast<double>(i)) +
                           " is longer than the maximal gap to interpolate (" + fmt("%.6g s)", options.max_gap_s));
        const auto missing = static_cast<std::size_t>(std::llround((t1 - t0) / dt)) - 1;
        for (std::size_t q = 1; q <= missing; ++q) {
          const double t = t0 + (t1 - t0) * static_cast<double>(q) / static_cast<double>(missing + 1);
          time.push_back(t);
          for (std::size_t c = 0; c < ch.size(); ++c) {
            const double a = rec.channels[c][keep[k - 1]], b = rec.channels[c][i];
            ch[c].push_back(a + (b - a) * (t - t0) / (t1 - t0));  // NaN ends are handled below
          }
          gap.push_back(true);
          original.push_back(-1);
        }
        results::Event e;
        e.kind = "gap_interpolated";
        e.time = t0;
        e.sample_index = static_cast<std::int64_t>(i);
        e.count = static_cast<std::int64_t>(missing);
        e.detail = fmt("gap of %.6g s after t = %.9g s: %.0f frames linearly interpolated", t1 - t0, t0,
                       static_cast<double>(missing));
        events.push_back(e);
      }
    }
    time.push_back(rec.time[i]);
    for (std::size_t c = 0; c < ch.size(); ++c) ch[c].push_back(rec.channels[c][i]);
    gap.push_back(false);
    original.push_back(static_cast<std::int64_t>(i));
  }

  return {std::move(time), std::move(ch), std::move(gap), std::move(original)};
}

// Non-finite values: interpolated linearly between the finite neighbours (held at the ends), one
// event a run; a run longer than max_gap_s is an error.
void interpolate_non_finite(Rebuilt& r, const std::vector<std::string>& names, const RepairOptions& options,
                            std::vector<results::Event>& events) {
  const auto& time = r.time;
  auto& ch = r.channels;
  auto& gap = r.gap;
  const auto& original = r.original;
  const std::size_t n = time.size();
  for (std::size_t c = 0; c < ch.size(); ++c) {
    auto& v = ch[c];
    std::size_t i = 0;
    while (i < n) {
      if (std::isfinite(v[i])) {
        ++i;
        continue;
      }
      std::size_t j = i;
      while (j < n && !std::isfinite(v[j])) ++j;  // [i, j) is a bad run
      const double t_lo = i > 0 ? time[i - 1] : time[i], t_hi = j < n ? time[j] : time[j - 1];
      if (i == 0 && j == n) throw InputError("channel '" + names[c] + "' has no finite value");
      if (t_hi - t_lo > options.max_gap_s)
        throw InputError("channel '" + names[c] + "' is not finite for " +
                         fmt("%.6g s from t = %.9g s", t_hi - t_lo, time[i]) + " (frame " +
                         std::to_string(original[i]) + "), longer than the maximal gap to interpolate");
      for (std::size_t q = i; q < j; ++q) {
        if (i == 0)
          v[q] = v[j];
        else if (j == n)
          v[q] = v[i - 1];
        else
          v[q] = v[i - 1] + (v[j] - v[i - 1]) * (time[q] - time[i - 1]) / (time[j] - time[i - 1]);
        gap[q] = true;
      }
      results::Event e;
      e.kind = "nan_value";
      e.time = time[i];
      e.sample_index = original[i];
      e.count = static_cast<std::int64_t>(j - i);
      e.detail = std::to_string(j - i) + " non-finite values of '" + names[c] + "' interpolated";
      events.push_back(e);
      i = j;
    }
  }
}

}  // namespace

std::vector<results::Event> repair(Recording& rec, const RepairOptions& options) {
  if (auto p = options.validate()) throw ConfigError(*p);
  std::vector<results::Event> events;
  const std::size_t n0 = rec.time.size();
  for (std::size_t c = 0; c < rec.channels.size(); ++c)
    if (rec.channels[c].size() != n0)
      throw InputError("channel '" + rec.names[c] + "' has " + std::to_string(rec.channels[c].size()) +
                       " samples for " + std::to_string(n0) + " time stamps");
  if (n0 < 3) throw InputError("recording has " + std::to_string(n0) + " samples, too few to analyse");
  if (already_clean(rec, options)) return events;

  const std::vector<std::size_t> keep = distinct_stamps(rec, events);
  if (keep.size() < 3) throw InputError("recording has fewer than 3 distinct time stamps");
  std::vector<double> dts(keep.size() - 1);
  for (std::size_t k = 1; k < keep.size(); ++k) dts[k - 1] = rec.time[keep[k]] - rec.time[keep[k - 1]];
  const double dt = numerics::median(std::move(dts));
  rec.interval = dt;

  Rebuilt r = refill_gaps(rec, keep, dt, options, events);
  interpolate_non_finite(r, rec.names, options, events);
  rec.time = std::move(r.time);
  rec.channels = std::move(r.channels);
  rec.gap = std::move(r.gap);
  return events;
}

}  // namespace silo::analysis
