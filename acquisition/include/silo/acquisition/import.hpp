#pragma once
// Import of foreign recordings (CSV, TSV, ';'- or space-separated logs) into the results format:
// a run with source "import" and a /raw recording of physical values, or of raw ADC counts that
// load-cell records convert (at import or later by the analysis). Defects of the file (banner
// lines, a truncated last line, duplicate time stamps, gaps, time going backwards, empty or
// non-finite cells) are detected and reported as events, never averaged away.
// docs/acquisition.md, "Import".
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "silo/core/calibration_record.hpp"
#include "silo/core/results.hpp"

namespace silo::acquisition {

// One imported channel: `column` (a header name or a 0-based index) becomes raw channel `channel`:
// value = cell x scale + offset, in `unit`; or, with the unit "counts", the cells are integer ADC
// counts, stored as counts (/raw/<channel>/counts) for a load-cell record to convert.
struct ColumnMap {
  std::string channel;  // e.g. "basal_force", "discharged_mass", or any name
  std::string column;   // header name or 0-based index
  std::string unit;     // empty: from the channel name (N, kg) or the header "(unit)", else "unknown"
  double scale = 1.0;
  double offset = 0.0;  // in `unit`, added after the scale
  bool counts() const { return unit == "counts" || unit == "count"; }
};
// Parses "CHANNEL=COLUMN[:UNIT[:SCALE[:OFFSET]]]"; throws ConfigError.
ColumnMap parse_column_map(const std::string& text);

enum class TimeFormat { automatic, seconds, milliseconds, wall_clock };

struct ImportOptions {
  char delimiter = 0;              // 0: detect among tab, ';', ',', whitespace
  std::optional<bool> transposed;  // one series per line; nullopt: detect (few very long lines)
  std::string time_column;         // name or 0-based index; empty: a column named *time*, else the first
  TimeFormat time_format = TimeFormat::automatic;
  std::vector<ColumnMap> columns;                          // empty: every other numeric column, named after its header
  std::vector<std::pair<std::string, std::string>> where;  // keep rows whose text column equals a value
  bool sort_by_time = false;                               // order rows by time (digitized curves); reported
  double gap_factor = 3.0;                                 // an interval above gap_factor x median interval is a gap
  double max_backwards_fraction = 0.01;                    // more intervals going backwards than this: refuse
  // Empty, NaN, inf or "NA" cells in a channel are kept as missing values (NaN; counts: the
  // results::missing_count sentinel) and logged as "missing_value" events with their lines; the
  // analysis interpolates them up to its --max-gap. More than this fraction in a channel: refuse.
  double max_missing_fraction = 0.05;
  // Load-cell records (with the file each came from, cited in the metadata) for the counts
  // channels: each converts the channel its `channel` names; values and counts are both stored.
  std::vector<std::pair<calibration_record::LoadCell, std::filesystem::path>> load_cells;
  std::optional<std::string> validate() const;
};

struct ImportReport {
  std::filesystem::path file;
  char delimiter = ',';
  bool transposed = false;
  bool header = false;
  std::size_t banner_lines = 0;
  std::size_t rows = 0;  // imported rows
  std::string time_column;
  std::string time_format;  // "seconds", "milliseconds", "wall clock", "wall clock with date"
  std::string start;        // ISO date-time of the first row when the file has one
  double duration_s = 0;
  double median_interval_s = 0;      // of the positive intervals
  double measured_rate_hz = 0;       // 1 / median positive interval
  double row_rate_hz = 0;            // (rows - 1) / duration: counts duplicate stamps as rows
  std::size_t duplicate_stamps = 0;  // rows whose time equals the previous row's
  std::size_t duplicate_runs = 0;
  std::size_t gaps = 0;
  double gap_time_s = 0;  // total time inside gaps
  double max_interval_s = 0;
  std::size_t backwards = 0;  // intervals with time going backwards (kept, or sorted)
  bool sorted = false;
  bool truncated_last_line = false;
  std::size_t malformed_lines = 0;    // skipped lines (wrong field count, unparsable number)
  std::size_t missing_values = 0;     // empty or non-finite channel cells, kept as missing
  std::vector<std::string> channels;  // imported channel names
  std::vector<std::string> notes;     // skipped columns and other remarks
};

struct ImportResult {
  results::Run run;
  ImportReport report;
};

// Reads `file`; throws InputError with a one-line reason naming the file (and line) when it
// cannot be imported.
ImportResult import_table(const std::filesystem::path& file, const ImportOptions& options = {});

// A few lines for the terminal.
std::string format_report(const ImportReport& report);

}  // namespace silo::acquisition
