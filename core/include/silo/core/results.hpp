#pragma once
// The results format, v1: one HDF5 file per run, the same for experiment, simulation, averages and
// imports. The schema is specified in docs/results-format.md; this header is its C++ face. HDF5 stays
// private to silo::core: no HDF5 type appears here.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "silo/core/units.hpp"

namespace silo::results {

inline constexpr int format_major = 1;
inline constexpr int format_minor = 0;
inline constexpr const char* format_name = "silo-results";

enum class Source { experiment, simulation, average, import };
std::string to_string(Source s);
Source source_from_string(const std::string& s);  // throws FormatError

// Text attributes and physical quantities attached to a group. Quantities are stored as scalar
// datasets with a `unit` attribute, so every number in a file carries its unit.
struct Attributes {
  std::map<std::string, std::string> text;
  std::map<std::string, Quantity> quantities;

  void set(const std::string& key, std::string value) { text[key] = std::move(value); }
  void set(const std::string& key, double value, std::string unit) {
    quantities[key] = Quantity{value, std::move(unit)};
  }
  std::optional<std::string> get_text(const std::string& key) const;
  std::optional<double> get(const std::string& key) const;  // nullopt when absent or NaN
  bool empty() const { return text.empty() && quantities.empty(); }
};

// A named column with a unit. Columns of one table have equal length.
struct Column {
  std::string name;
  std::string unit;
  std::vector<double> values;
};

// A table of columns: /discharge, /filling and /tables/<name>. Order of columns is kept.
struct Table {
  std::vector<Column> columns;
  Attributes attributes;

  std::size_t rows() const { return columns.empty() ? 0 : columns.front().values.size(); }
  const Column* find(const std::string& name) const;
  Column* find(const std::string& name);
  const Column& at(const std::string& name) const;  // throws FormatError naming the column
  bool has(const std::string& name) const { return find(name) != nullptr; }
  // Adds or replaces a column.
  Column& set(const std::string& name, const std::string& unit, std::vector<double> values);
  // Throws FormatError if the columns differ in length or a name repeats.
  void validate(const std::string& where) const;
};

// One raw channel of a recording: counts as the ADC gave them and/or calibrated values.
// A count the recording does not have: an empty or non-finite cell of an imported file. A 24-bit
// ADC never gives it; calibration turns it into NaN, which the analysis interpolates or refuses.
inline constexpr std::int32_t missing_count = std::numeric_limits<std::int32_t>::min();

struct RawChannel {
  std::string name;                  // names::basal_force_channel, names::discharged_mass_channel, ...
  std::string quantity;              // "force" | "mass" | free text
  std::string unit;                  // unit of `values` (N, kg); counts are "count"
  std::vector<std::int32_t> counts;  // may be empty (imports of physical values)
  std::vector<double> values;        // may be empty (uncalibrated recording)
  std::string calibration_id;        // identity of the calibration record applied, or empty
};

// The recording as it came from the rig: one row per frame, all channels sampled together.
struct RawRecording {
  double nominal_rate_hz = 0;
  std::string device;                   // device description (port, firmware, simulated, file)
  std::vector<double> time;             // s, device sample time relative to the first frame
  std::vector<std::uint32_t> sequence;  // frame sequence numbers (may be empty for imports)
  std::vector<std::uint8_t> status;     // device status byte per frame (may be empty)
  std::vector<RawChannel> channels;
  Attributes attributes;

  std::size_t frames() const { return time.size(); }
  const RawChannel* find(const std::string& name) const;
};

// Something that happened during recording or processing: a gap in sequence numbers, a CRC
// failure, a resync, a timestamp jump, a repair made by the analysis, the trigger.
struct Event {
  double time = not_given;         // s (recording time), NaN when unknown
  std::int64_t sample_index = -1;  // frame index, -1 when not tied to one
  std::string kind;                // short identifier, e.g. "sequence_gap", "crc_error", "trigger"
  std::int64_t count = 1;          // how many frames/samples it concerns
  std::string detail;              // one line for humans
};

// Maximal stored lengths of Event::kind and Event::detail (fixed-length strings, so the event log
// can grow in SWMR mode). Longer strings are cut.
inline constexpr std::size_t event_kind_length = 32;
inline constexpr std::size_t event_detail_length = 200;

// One axis of a field grid.
struct Axis {
  std::string name;  // "r", "z" (geometry rz) or "x", "y", "z" (geometry xyz)
  std::string unit;
  std::vector<double> values;
};

// A field on the grid for every frame: data is row-major [frame][axis0][axis1]...
struct Field {
  std::string name;  // "packing_fraction", "density", "velocity_z", "stress_zz", "pressure", ...
  std::string unit;
  std::vector<double> data;
};

// A set of coarse-grained fields on one grid, per frame (snapshot, or a time or height window).
struct FieldSet {
  std::string name;      // group name under /fields
  std::string geometry;  // "rz" (azimuthal average) or "xyz"
  std::vector<Axis> axes;
  std::vector<double> frame_time;         // s, per frame (window centre)
  std::vector<double> frame_fill_height;  // m, per frame (NaN when unknown)
  std::vector<Field> fields;
  Attributes attributes;  // kernel, width w, cutoff, averaging window, runs averaged, ...

  std::size_t frames() const { return frame_time.size(); }
  std::size_t points_per_frame() const;
  const Field* find(const std::string& name) const;
  void validate(const std::string& where) const;
};

// A particle snapshot with its contacts (for coarse-graining). Vectors are [n][3] row-major.
// Contact c acts on particle contact_i[c] from contact_j[c]; contact_j < 0 denotes a wall, wall
// number -(contact_j + 1) (see docs/results-format.md for the wall numbering).
struct Snapshot {
  double time = 0;  // s
  std::int64_t step = 0;
  double fill_height = not_given;  // m
  std::vector<std::uint64_t> id;
  std::vector<double> position;          // m
  std::vector<double> velocity;          // m/s
  std::vector<double> angular_velocity;  // rad/s
  std::vector<double> radius;            // m
  std::vector<double> mass;              // kg
  std::vector<std::int64_t> contact_i, contact_j;
  std::vector<double> contact_force;    // N, force on i from j
  std::vector<double> branch_vector;    // m, r_i - r_j (wall: r_i - contact point)
  std::vector<double> contact_point;    // m
  std::vector<double> contact_overlap;  // m

  std::size_t particles() const { return radius.size(); }
  std::size_t contacts() const { return contact_i.size(); }
  void validate(const std::string& where) const;
};

struct FitParameter {
  std::string name;
  std::string unit;
  double value = not_given;
  double std_error = not_given;
  double lower = not_given, upper = not_given;  // bounds, NaN when unbounded
  bool fixed = false;
};

// Why a fit stopped, as in Ceres' Summary (never a bare bool). Stored as text: "converged",
// "no_convergence", "failure".
enum class Termination { converged, no_convergence, failure };
std::string to_string(Termination t);
Termination termination_from_string(const std::string& s);  // throws FormatError

// The outcome of a fit.
struct FitRecord {
  std::string name;   // group name under /fits, e.g. "beverloo", "janssen", "dem"
  std::string model;  // equation in words
  Termination termination = Termination::failure;
  std::string message;
  int iterations = 0;
  int num_residuals = 0;
  double initial_cost = not_given, final_cost = not_given;
  std::vector<FitParameter> parameters;
  std::vector<double> correlation;  // [p][p] row-major, may be empty
  Table residuals;                  // abscissa, data, model, residual columns
  // Further tables a fit keeps, by name (the DEM fit's `design` runs and its `surface` map).
  std::vector<std::pair<std::string, Table>> tables;
  Attributes attributes;

  const Table* table(const std::string& table_name) const;
};

// A calibration applied to this run (load cell, unit grain mass, mass-height), with its identity.
struct CalibrationRef {
  std::string id;         // identity of the calibration record (its "id" key)
  std::string kind;       // "load_cell", "grain_mass", "mass_height_linear", "mass_height_cubic"
  std::string channel;    // raw channel it applies to, or empty
  std::string date;       // ISO 8601
  std::string file;       // where the record was read from
  Attributes parameters;  // gain, offset, their errors, coefficients, range, ...
};

// Run metadata. Quantities left NaN / strings left empty are "not given" and not written.
struct Metadata {
  Source source = Source::experiment;
  std::string run_id;  // unique; generated by write() when empty
  std::string title;
  std::string operator_name;
  std::string date;  // ISO 8601 date/time of the experiment or simulation
  std::string notes;
  std::string software_version;  // filled by write()
  std::string created_utc;       // filled by write()

  // The grains
  std::string material;                    // "peas", "hydrogel", "glass beads", "dem spheres"
  double grain_diameter = not_given;       // d (m), mean
  double polydispersity = not_given;       // relative half-width of the size distribution (0.1 = +-10 %)
  double particle_density = not_given;     // rho_p (kg/m^3)
  double unit_grain_mass = not_given;      // kg, mean mass of one grain
  double unit_grain_mass_sem = not_given;  // kg, its standard error
  double youngs_modulus = not_given;       // Y_m (Pa)
  double poisson_ratio = not_given;        // nu
  double restitution = not_given;          // e_n
  double friction = not_given;             // mu, particle-particle

  // The silo
  double silo_diameter = not_given;     // D_silo (m)
  double orifice_diameter = not_given;  // D (m)
  double silo_height = not_given;       // H (m)

  // The filling
  std::string fill_protocol;            // "fast" | "slow" | "mu_F=0.5" | ...
  double fill_height = not_given;       // h0 (m)
  double packing_fraction = not_given;  // phi after filling
  double filling_friction = not_given;  // mu_F (simulations)
  double pour_rate = not_given;         // m^3/s (experiments)

  // For simulations every DEM parameter (engine, dt, seed, wall material, ...); free keys.
  Attributes dem;
  std::vector<CalibrationRef> calibrations;
  // For averages and imports: the runs or files this one was made from.
  std::vector<std::string> derived_from;
  // Anything else, e.g. the smoothing definition of the analysis.
  Attributes extra;
};

// Everything a results file can hold. Optional parts are absent when not produced.
struct Run {
  Metadata metadata;
  std::optional<RawRecording> raw;
  std::optional<Table> discharge;
  std::optional<Table> filling;
  std::map<std::string, Table> tables;  // /tables/<name>: any other curves (orifice stress, sweeps)
  std::vector<Event> events;
  std::vector<FieldSet> fields;
  std::vector<Snapshot> snapshots;
  std::vector<FitRecord> fits;
};

struct ReadOptions {
  bool raw = true;
  bool snapshots = true;  // snapshots can be large; read one at a time with read_snapshot()
  bool fields = true;
};

// Reads a whole results file. Throws FormatError with a one-line message naming the file when the
// file is missing, not HDF5, truncated, not a silo file, or of an unknown major version.
Run read(const std::filesystem::path& path, const ReadOptions& options = {});

// Cheap look: metadata, table sizes and counts, without the bulk data.
struct FileSummary {
  Metadata metadata;
  int version_major = 0, version_minor = 0;
  std::size_t raw_frames = 0, discharge_rows = 0, filling_rows = 0, events = 0, snapshots = 0;
  std::vector<std::string> tables, field_sets, fits;
  bool partial = false;  // a live or interrupted acquisition file (".partial")
};
FileSummary summarize(const std::filesystem::path& path);
std::size_t snapshot_count(const std::filesystem::path& path);
Snapshot read_snapshot(const std::filesystem::path& path, std::size_t index);

// Writes a whole run atomically (temporary file, then rename).
void write(const std::filesystem::path& path, const Run& run);

// Incremental writer for producers that cannot hold a run in memory (the DEM appends snapshots as
// it goes). Everything goes to a temporary file beside `path`; commit() renames it into place.
// Without commit() (an exception, an interrupted run) the destructor removes the temporary file.
class Writer {
 public:
  explicit Writer(const std::filesystem::path& path);
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  void write_metadata(const Metadata& metadata);
  void write_raw(const RawRecording& raw);
  void write_table(const std::string& name, const Table& table);  // "discharge", "filling" or other
  void write_events(const std::vector<Event>& events);
  void write_fields(const FieldSet& fields);
  void append_snapshot(const Snapshot& snapshot);
  void write_fit(const FitRecord& fit);
  void commit();

  const std::filesystem::path& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Layout of a live recording, fixed before the first frame.
struct StreamLayout {
  double nominal_rate_hz = 1000;
  std::string device;
  std::vector<std::string> channel_names;
  std::vector<std::string> channel_quantities;  // "force", "mass"
  std::vector<std::string> channel_units;       // units of calibrated values ("N", "kg")
  std::vector<bool> calibrated;                 // whether values are written for this channel
  std::vector<std::string> calibration_ids;
  std::size_t chunk_frames = 1024;
};

// The acquisition writer: HDF5 in SWMR mode, chunked extendible datasets, so that a crash loses at
// most what was appended since the last flush() and another process can read the growing file.
// Data go to `<path>.partial` (a complete results file at every flush); close() renames it to
// `path`. If the process dies, the .partial file stays and is readable by silo.
class StreamWriter {
 public:
  StreamWriter(const std::filesystem::path& path, const Metadata& metadata, const StreamLayout& layout);
  ~StreamWriter();  // closes (keeps the data) if close() was not called
  StreamWriter(const StreamWriter&) = delete;
  StreamWriter& operator=(const StreamWriter&) = delete;

  // Appends frames: time.size() frames, counts/values are [frame][channel] row-major
  // (values may be empty when no channel is calibrated). Buffered; no HDF5 call per frame.
  void append(std::span<const double> time, std::span<const std::uint32_t> sequence,
              std::span<const std::uint8_t> status, std::span<const std::int32_t> counts,
              std::span<const double> values);
  void append_event(const Event& event);
  void flush();  // writes buffered frames and events, flushes the file to disk
  void close();  // flush, close, rename .partial -> final name
  std::size_t frames_written() const;
  const std::filesystem::path& partial_path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// "<path>.partial"
std::filesystem::path partial_path_for(const std::filesystem::path& path);

// What recover_partial() did.
struct RecoverReport {
  std::filesystem::path output;  // the recovered results file
  std::size_t frames = 0;        // frames kept (everything flushed before the recording died)
  double duration_s = 0;         // device time of the last kept frame
  bool was_live = true;          // false: the file was already closed, only the rename was missing
};

// Turns the `<path>.partial` of a recording that died (crash, kill -9, power cut) into `<path>`, a
// normal results file every HDF5 reader opens: clears the superblock's open-writer mark (as
// `h5clear -s` does), marks the file "recovered", appends a "recovered" event and renames it.
// Nothing flushed before the crash is lost. Throws FormatError naming the file when it is not a
// silo .partial file, when `<path>` exists, or when a recorder is still writing it.
RecoverReport recover_partial(const std::filesystem::path& partial);

}  // namespace silo::results
