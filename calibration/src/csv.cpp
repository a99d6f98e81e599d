#include "detail/csv.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "silo/core/error.hpp"

namespace silo::calibration::detail {
namespace {

std::string trim(const std::string& s) {
  std::size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> cells;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    cells.push_back(trim(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return cells;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

std::optional<std::size_t> CsvTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return i;
  return std::nullopt;
}

std::string number_text(double x) {
  std::ostringstream s;
  s.precision(6);
  s << x;
  return s.str();
}

std::string where(const CsvTable& table, int line) { return table.source + ":" + std::to_string(line) + ": "; }

CsvTable parse_csv(std::istream& in, const std::string& source) {
  CsvTable table;
  table.source = source;
  std::string raw;
  int line_no = 0;
  bool have_header = false;
  while (std::getline(in, raw)) {
    ++line_no;
    if (line_no == 1 && raw.size() >= 3 && raw.compare(0, 3, "\xEF\xBB\xBF") == 0) raw.erase(0, 3);  // UTF-8 BOM
    if (!raw.empty() && raw.back() == '\r') raw.pop_back();                                          // CRLF
    const std::string line = trim(raw);
    if (line.empty() || line[0] == '#') continue;
    auto cells = split(line);
    if (!have_header) {
      if (std::any_of(line.begin(), line.end(), [](char c) {
            const auto u = static_cast<unsigned char>(c);
            return u < 0x20 && c != '\t';
          }))
        throw InputError(where(table, line_no) + "not a text CSV file (binary data in the header line)");
      std::set<std::string> seen;
      for (auto& c : cells) {
        c = lower(c);
        if (c.empty()) throw InputError(where(table, line_no) + "empty column name in the header");
        if (!seen.insert(c).second)
          throw InputError(where(table, line_no) + "duplicate column '" + c + "' in the header");
      }
      table.header = std::move(cells);
      table.header_line = line_no;
      have_header = true;
      continue;
    }
    if (cells.size() > table.header.size())
      throw InputError(where(table, line_no) + std::to_string(cells.size()) + " cells but the header names " +
                       std::to_string(table.header.size()) + " columns");
    cells.resize(table.header.size());
    table.rows.push_back(CsvRow{line_no, std::move(cells)});
  }
  if (in.bad()) throw InputError(source + ": read error");
  if (!have_header) throw InputError(source + ": no header line (the file is empty or only comments)");
  return table;
}

CsvTable read_csv(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path.string() + ": cannot open for reading");
  return parse_csv(in, path.string());
}

double parse_number(const CsvTable& table, const CsvRow& row, std::size_t column) {
  const std::string& cell = row.cells.at(column);
  const std::string& name = table.header.at(column);
  if (cell.empty()) throw InputError(where(table, row.line) + name + ": empty cell");
  double value = 0.0;
  const char* first = cell.data();
  const char* last = cell.data() + cell.size();
  if (*first == '+') ++first;  // from_chars refuses a leading '+'
  const auto [ptr, ec] = std::from_chars(first, last, value);
  if (ec != std::errc{} || ptr != last)
    throw InputError(where(table, row.line) + name + ": '" + cell + "' is not a number");
  if (!std::isfinite(value)) throw InputError(where(table, row.line) + name + ": '" + cell + "' is not finite");
  return value;
}

}  // namespace silo::calibration::detail
