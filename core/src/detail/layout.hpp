#pragma once
// The on-disk layout of the results format v1 (docs/results-format.md), shared by the whole-file
// writer, the SWMR stream writer and the reader.
#include <filesystem>
#include <string>

#include "detail/h5.hpp"
#include "silo/core/results.hpp"

namespace silo::results::detail {

// Root attributes every file carries.
void write_root_attributes(hid_t file, const Where& w);
// Source and run id go on the root too, so a foreign reader finds them without opening /metadata.
void write_root_identity(hid_t file, const Metadata& md, const Where& w);

// Attributes: text as string attributes of the group, quantities as scalar datasets in it.
void write_attributes(hid_t group, const Attributes& attrs, const Where& w);
Attributes read_attributes(hid_t group, const Where& w, const std::vector<std::string>& skip_attrs = {});

void write_metadata_group(hid_t file, const Metadata& md, const Where& w);
Metadata read_metadata_group(hid_t file, const Where& w);

void write_table_group(hid_t parent, const std::string& name, const Table& t, const Where& w);
Table read_table_group(hid_t parent, const std::string& name, const Where& w);

void write_events_group(hid_t file, const std::vector<Event>& events, const Where& w);
std::vector<Event> read_events_group(hid_t file, const Where& w);

void write_raw_group(hid_t file, const RawRecording& raw, const Where& w);
RawRecording read_raw_group(hid_t file, const Where& w);

void write_fieldset_group(hid_t parent, const FieldSet& fs, const Where& w);
FieldSet read_fieldset_group(hid_t parent, const std::string& name, const Where& w);

void write_snapshot_group(hid_t parent, const std::string& name, const Snapshot& s, const Where& w);
Snapshot read_snapshot_group(hid_t parent, const std::string& name, const Where& w);

void write_fit_group(hid_t parent, const FitRecord& f, const Where& w);
FitRecord read_fit_group(hid_t parent, const std::string& name, const Where& w);

std::string snapshot_name(std::size_t index);  // "000042"
std::string utc_now_iso();
std::string make_run_id();

// Checks that a file can be created at path (parent folder exists and is writable); throws FormatError.
void check_writable(const std::filesystem::path& path);
// Opens a results file for reading, with the version checks; throws FormatError naming the file.
Handle open_for_reading(const std::filesystem::path& path, int* major = nullptr, int* minor = nullptr);

}  // namespace silo::results::detail
