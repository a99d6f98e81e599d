#include "silo/analysis/analyze_run.hpp"

#include <cmath>
#include <limits>

#include "silo/core/error.hpp"
#include "silo/core/names.hpp"

namespace silo::analysis {
namespace {

// Calibrated values of a raw channel. A load-cell record given for the channel converts its counts
// (recalibration: counts are always kept); otherwise the stored values. Missing counts become NaN,
// for repair() to interpolate or refuse.
std::vector<double> channel_values(const results::RawChannel& ch, const calibration_record::LoadCell* cell,
                                   const std::string& expected_unit) {
  if (cell && !ch.counts.empty()) {
    if (cell->unit != expected_unit)
      throw InputError("load-cell record '" + cell->id + "' gives '" + cell->unit + "', channel '" + ch.name +
                       "' needs '" + expected_unit + "'");
    std::vector<double> v(ch.counts.size());
    for (std::size_t i = 0; i < v.size(); ++i)
      v[i] = ch.counts[i] == results::missing_count ? std::numeric_limits<double>::quiet_NaN()
                                                    : cell->apply(static_cast<double>(ch.counts[i]));
    return v;
  }
  if (!ch.values.empty()) {
    if (ch.unit != expected_unit)
      throw InputError("raw channel '" + ch.name + "' is in '" + ch.unit + "', expected '" + expected_unit + "'" +
                       (ch.counts.empty() ? "" : ": give its load-cell record with --calibration"));
    return ch.values;
  }
  if (ch.counts.empty()) throw InputError("raw channel '" + ch.name + "' holds neither values nor counts");
  throw InputError("raw channel '" + ch.name + "' holds only counts: give its load-cell record with --calibration");
}

}  // namespace

results::Run analyze_run(const results::Run& input, const AnalyzeOptions& options) {
  if (!input.raw) throw InputError("run '" + input.metadata.run_id + "' has no /raw recording to analyse");
  const auto& raw = *input.raw;
  DischargeOptions d = options.discharge;
  const calibration_record::LoadCell* mass_cell = nullptr;
  const calibration_record::LoadCell* force_cell = nullptr;
  results::Run out;
  out.metadata = input.metadata;
  for (const auto& [rec, file] : options.calibrations) {
    if (const auto* lc = std::get_if<calibration_record::LoadCell>(&rec)) {
      if (lc->channel == names::discharged_mass_channel)
        mass_cell = lc;
      else if (lc->channel == names::basal_force_channel)
        force_cell = lc;
      else
        throw ConfigError("load-cell record '" + lc->id + "' is for channel '" + lc->channel +
                          "', which silo analyze does not use");
    } else if (const auto* gm = std::get_if<calibration_record::GrainMass>(&rec)) {
      d.unit_grain_mass = gm->mass;
      d.unit_grain_mass_sem = gm->sem;
    } else if (const auto* mh = std::get_if<calibration_record::MassHeight>(&rec)) {
      d.mass_height = *mh;
    }
    out.metadata.calibrations.push_back(calibration_record::to_ref(rec, file));
  }
  if (mass_cell) d.mass_cell = *mass_cell;
  if (force_cell) d.force_cell = *force_cell;
  const auto& md = input.metadata;
  if (!is_given(d.unit_grain_mass) && is_given(md.unit_grain_mass)) {
    d.unit_grain_mass = md.unit_grain_mass;
    d.unit_grain_mass_sem = md.unit_grain_mass_sem;
  }
  // Geometry and grains: an explicit option wins over the run's metadata, which wins over a
  // mass-height record's; whatever the analysis used is written into the output's metadata, so
  // that fits, plots and averages take it from the file.
  if (!is_given(d.silo_diameter)) d.silo_diameter = md.silo_diameter;
  if (!is_given(d.silo_diameter) && d.mass_height) d.silo_diameter = d.mass_height->silo_diameter;
  if (is_given(d.silo_diameter)) out.metadata.silo_diameter = d.silo_diameter;
  if (!d.mass_height && is_given(md.particle_density) && is_given(md.packing_fraction) && is_given(md.silo_diameter)) {
    calibration_record::MassHeight mh;  // the linear relation of hard grains from the metadata
    mh.id = "metadata";
    mh.kind = "linear";
    mh.silo_diameter = md.silo_diameter;
    mh.particle_density = md.particle_density;
    mh.packing_fraction = md.packing_fraction;
    d.mass_height = mh;
    out.metadata.extra.set("mass_height", "linear, from the run metadata (rho_p, phi, D_silo)");
  }

  const auto* mch = raw.find(names::discharged_mass_channel);
  if (!mch) throw InputError("raw recording has no '" + std::string(names::discharged_mass_channel) + "' channel");
  const auto mass = channel_values(*mch, mass_cell, units::kilogram);
  std::vector<double> force;
  if (const auto* fch = raw.find(names::basal_force_channel)) force = channel_values(*fch, force_cell, units::newton);

  auto r = analyze_discharge(raw.time, mass, force, d);
  out.discharge = std::move(r.table);
  out.events = input.events;
  out.events.insert(out.events.end(), r.events.begin(), r.events.end());
  for (const auto& [k, v] : r.extra.text) out.metadata.extra.text[k] = v;
  for (const auto& [k, v] : r.extra.quantities) out.metadata.extra.quantities[k] = v;
  if (is_given(d.unit_grain_mass)) {
    out.metadata.unit_grain_mass = d.unit_grain_mass;
    out.metadata.unit_grain_mass_sem = d.unit_grain_mass_sem;
  }
  if (d.mass_height && out.discharge->has(names::fill_height) && !is_given(out.metadata.fill_height))
    out.metadata.fill_height = out.discharge->at(names::fill_height).values.front();
  if (options.keep_raw) out.raw = input.raw;
  out.tables = input.tables;
  out.filling = input.filling;  // a filling measurement recorded with the run
  out.fits = input.fits;
  return out;
}

}  // namespace silo::analysis
