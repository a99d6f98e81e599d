#pragma once
// The shared vocabulary: column and table names of the results format (docs/results-format.md).
// Experiment, simulation and averages all use these names, so any two curves compare directly.
namespace silo::names {

// Tables
inline constexpr const char* discharge = "discharge";
inline constexpr const char* filling = "filling";

// Columns of /discharge and /filling
inline constexpr const char* time = "time";                                      // s
inline constexpr const char* discharged_mass = "discharged_mass";                // kg
inline constexpr const char* flow_rate = "flow_rate";                            // kg/s
inline constexpr const char* flow_rate_grains = "flow_rate_grains";              // grains/s ("1/s")
inline constexpr const char* basal_force = "basal_force";                        // N
inline constexpr const char* basal_force_normalized = "basal_force_normalized";  // F_b/W(D_silo)
inline constexpr const char* basal_force_hydrostatic_normalized =
    "basal_force_hydrostatic_normalized";                              // g m_in / W(D_silo): the hydrostatic reference
inline constexpr const char* fill_height = "fill_height";              // m
inline constexpr const char* grains_discharged = "grains_discharged";  // 1 (simulations)
inline constexpr const char* flags = "flags";                          // bit set, see SampleFlag

// Suffixes of the uncertainty columns that may accompany any column.
inline constexpr const char* std_suffix = "_std";  // standard deviation over runs
inline constexpr const char* sem_suffix = "_sem";  // standard error of the mean over runs
inline constexpr const char* err_suffix = "_err";  // propagated calibration uncertainty (1 sigma)

// Raw channels as the rig records them
inline constexpr const char* basal_force_channel = "basal_force";
inline constexpr const char* discharged_mass_channel = "discharged_mass";

}  // namespace silo::names

namespace silo {
// Per-sample flags of the /discharge table ("flags" column, stored as float for uniformity).
enum SampleFlag : unsigned {
  flag_edge = 1u << 0,          // within half a smoothing window of an end: renormalised kernel
  flag_gap = 1u << 1,           // interpolated across a gap in the recording
  flag_before_start = 1u << 2,  // before the orifice opened
  flag_after_end = 1u << 3,     // after the end of the discharge
  flag_extrapolated = 1u << 4,  // fill height from a calibration outside its calibrated range
};
}  // namespace silo
