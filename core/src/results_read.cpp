#include "detail/layout.hpp"
#include "detail/read_check.hpp"

namespace silo::results {

namespace fs = std::filesystem;
using namespace detail;

namespace {
std::size_t count_snapshots(hid_t file, const Where& w) {
  if (!is_group(file, "snapshots")) return 0;
  Handle g = open_group(file, "snapshots", w);
  return children(g, w).size();
}

Run read_unchecked(const fs::path& path, const ReadOptions& options) {
  Handle file = open_for_reading(path);
  const Where w{path.string()};
  Run run;
  run.metadata = read_metadata_group(file, w);
  if (options.raw && is_group(file, "raw")) run.raw = read_raw_group(file, w);
  if (is_group(file, "discharge")) run.discharge = read_table_group(file, "discharge", w);
  if (is_group(file, "filling")) run.filling = read_table_group(file, "filling", w);
  if (is_group(file, "tables")) {
    Handle g = open_group(file, "tables", w);
    for (const auto& name : children(g, w)) run.tables[name] = read_table_group(g, name, w);
  }
  run.events = read_events_group(file, w);
  if (options.fields && is_group(file, "fields")) {
    Handle g = open_group(file, "fields", w);
    for (const auto& name : children(g, w)) run.fields.push_back(read_fieldset_group(g, name, w));
  }
  if (options.snapshots && is_group(file, "snapshots")) {
    Handle g = open_group(file, "snapshots", w);
    for (const auto& name : children(g, w)) run.snapshots.push_back(read_snapshot_group(g, name, w));
  }
  if (is_group(file, "fits")) {
    Handle g = open_group(file, "fits", w);
    for (const auto& name : children(g, w)) run.fits.push_back(read_fit_group(g, name, w));
  }
  return run;
}

FileSummary summarize_unchecked(const fs::path& path) {
  FileSummary s;
  Handle file = open_for_reading(path, &s.version_major, &s.version_minor);
  const Where w{path.string()};
  s.partial = path.extension() == ".partial";
  s.metadata = read_metadata_group(file, w);
  auto rows = [&](const char* group, const char* column) -> std::size_t {
    if (!is_group(file, group)) return 0;
    Handle g = open_group(file, group, w);
    if (!exists(g, column)) return 0;
    auto info = dataset_info(g, column, w);
    return info.dims.empty() ? 0 : static_cast<std::size_t>(info.dims[0]);
  };
  s.raw_frames = rows("raw", "time");
  s.events = rows("events", "time");
  auto table_rows = [&](const char* name) -> std::size_t {
    if (!is_group(file, name)) return 0;
    return read_table_group(file, name, w).rows();
  };
  s.discharge_rows = table_rows("discharge");
  s.filling_rows = table_rows("filling");
  s.snapshots = count_snapshots(file, w);
  auto list = [&](const char* group) {
    std::vector<std::string> out;
    if (is_group(file, group)) {
      Handle g = open_group(file, group, w);
      out = children(g, w);
    }
    return out;
  };
  s.tables = list("tables");
  s.field_sets = list("fields");
  s.fits = list("fits");
  return s;
}

std::size_t snapshot_count_unchecked(const fs::path& path) {
  Handle file = open_for_reading(path);
  return count_snapshots(file, Where{path.string()});
}

Snapshot read_snapshot_unchecked(const fs::path& path, std::size_t index) {
  Handle file = open_for_reading(path);
  const Where w{path.string()};
  const std::size_t n = count_snapshots(file, w);
  if (index >= n) w.fail("snapshot " + std::to_string(index) + " requested, the file has " + std::to_string(n));
  Handle g = open_group(file, "snapshots", w);
  return read_snapshot_group(g, snapshot_name(index), w);
}

// Each public read is made in a check process first (detail/read_check.hpp), then here.
template <class F>
auto checked_read(const fs::path& path, F read) {
  auto named = [&] {
    try {
      return read();
    } catch (const DamagedObject& e) {
      throw FormatError(path.string() + ": damaged file: " + e.what());
    }
  };
  check_read_in_child(path, [&] { (void)named(); });
  return named();
}
}  // namespace

Run read(const fs::path& path, const ReadOptions& options) {
  return checked_read(path, [&] { return read_unchecked(path, options); });
}

FileSummary summarize(const fs::path& path) {
  return checked_read(path, [&] { return summarize_unchecked(path); });
}

std::size_t snapshot_count(const fs::path& path) {
  return checked_read(path, [&] { return snapshot_count_unchecked(path); });
}

Snapshot read_snapshot(const fs::path& path, std::size_t index) {
  return checked_read(path, [&] { return read_snapshot_unchecked(path, index); });
}

}  // namespace silo::results
