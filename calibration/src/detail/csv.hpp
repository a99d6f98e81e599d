#pragma once
// A small CSV reader for hand-made calibration tables: one header line naming the columns, '#'
// comments, blank lines skipped, commas between cells, surrounding spaces ignored. Every error is an
// InputError naming the file and the line (and the column, for a bad cell).
#include <cstddef>
#include <filesystem>
#include <istream>
#include <optional>
#include <string>
#include <vector>

namespace silo::calibration::detail {

struct CsvRow {
  int line = 0;                    // 1-based line number in the file
  std::vector<std::string> cells;  // trimmed, one per header column (missing trailing cells are "")
};

struct CsvTable {
  std::string source;               // file name for messages
  std::vector<std::string> header;  // lower-cased, trimmed
  int header_line = 0;
  std::vector<CsvRow> rows;

  // Index of a column, or nullopt.
  std::optional<std::size_t> column(const std::string& name) const;
};

// Parses `in`; `source` names it in messages. Refuses a missing header, duplicate or empty column
// names and rows with more cells than the header.
CsvTable parse_csv(std::istream& in, const std::string& source);
CsvTable read_csv(const std::filesystem::path& path);

// The number in a cell; throws InputError "<source>:<line>: <column>: ..." when the cell is empty,
// not a number, or not finite.
double parse_number(const CsvTable& table, const CsvRow& row, std::size_t column);

// A number for a message: 6 significant digits.
std::string number_text(double x);

// "<source>:<line>: " for messages.
std::string where(const CsvTable& table, int line);

}  // namespace silo::calibration::detail
