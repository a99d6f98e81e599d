// silo export FILE --csv DIR: the curves of a results file as CSV, one file per table, with a header
// line of names and units ("time [s]"). Every CSV is written to a temporary name and renamed.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "commands.hpp"
#include "format.hpp"
#include "silo/core/error.hpp"
#include "silo/core/results.hpp"

namespace silo::app {

namespace fs = std::filesystem;

namespace {

struct CsvColumn {
  std::string header;
  std::vector<std::string> cells;
};

void write_csv(const fs::path& path, const std::vector<CsvColumn>& cols) {
  fs::path tmp = path.parent_path() / (std::string(".") + path.filename().string() + ".tmp");
  {
    std::ofstream out(tmp);
    if (!out) throw InputError(path.string() + ": cannot write (permission?)");
    for (std::size_t c = 0; c < cols.size(); ++c) out << (c ? "," : "") << cols[c].header;
    out << "\n";
    const std::size_t rows = cols.empty() ? 0 : cols[0].cells.size();
    for (std::size_t r = 0; r < rows; ++r) {
      for (std::size_t c = 0; c < cols.size(); ++c) out << (c ? "," : "") << cols[c].cells[r];
      out << "\n";
    }
    out.flush();
    if (!out) {
      out.close();
      std::error_code ec;
      fs::remove(tmp, ec);
      throw InputError(path.string() + ": write failed (disk full?)");
    }
  }
  fs::rename(tmp, path);
}

std::string header(const std::string& name, const std::string& unit) {
  return unit.empty() ? name : name + " [" + unit + "]";
}

std::vector<CsvColumn> table_columns(const results::Table& t) {
  std::vector<CsvColumn> cols;
  for (const auto& c : t.columns) {
    CsvColumn col{header(c.name, c.unit), {}};
    col.cells.reserve(c.values.size());
    for (double v : c.values) col.cells.push_back(exact(v));
    cols.push_back(std::move(col));
  }
  return cols;
}

std::string quoted(const std::string& s) {
  std::string q = "\"";
  for (char ch : s) q += (ch == '"') ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

}  // namespace

void add_export_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("export", "Export the curves of a results file to CSV (one file per table)");
  auto file = std::make_shared<std::string>();
  auto dir = std::make_shared<std::string>();
  auto parts = std::make_shared<std::vector<std::string>>();
  cmd->add_option("file", *file, "Results file (.h5)")->required();
  cmd->add_option("--csv", *dir, "Folder for the CSV files (created if missing)")->required();
  cmd->add_option("--only", *parts, "Export only these parts: discharge, filling, raw, events, tables")
      ->check(CLI::IsMember({"discharge", "filling", "raw", "events", "tables"}))
      ->delimiter(',');
  cmd->footer("Files are named <stem>.<table>.csv, e.g. run1.discharge.csv; headers read 'name [unit]'.");
  cmd->callback([file, dir, parts] {
    std::set<std::string> want(parts->begin(), parts->end());
    auto wanted = [&](const char* p) { return want.empty() || want.count(p) > 0; };
    const fs::path in(*file);
    auto run = results::read(in, results::ReadOptions{wanted("raw"), false, false});
    fs::path out_dir(*dir);
    std::error_code ec;
    if (fs::exists(out_dir, ec) && !fs::is_directory(out_dir, ec))
      throw InputError(out_dir.string() + ": exists and is not a folder");
    const bool made_folder = !fs::exists(out_dir, ec);
    fs::create_directories(out_dir, ec);
    if (ec) throw InputError(out_dir.string() + ": cannot create the folder: " + ec.message());
    if (::access(out_dir.c_str(), W_OK) != 0) throw InputError(out_dir.string() + ": folder is not writable");
    const std::string stem = in.stem().string();
    std::vector<fs::path> written;
    // A failure half way (a full disk) takes back what this export wrote: all the CSVs or none.
    struct Undo {
      const std::vector<fs::path>& files;
      const fs::path& folder;
      bool made_folder, done = false;
      ~Undo() {
        if (done) return;
        std::error_code e;
        for (const auto& f : files) fs::remove(f, e);
        if (made_folder) fs::remove(folder, e);  // only if empty
      }
    } undo{written, out_dir, made_folder};
    auto emit = [&](const std::string& part, const std::vector<CsvColumn>& cols) {
      fs::path p = out_dir / (stem + "." + part + ".csv");
      write_csv(p, cols);
      written.push_back(p);
    };
    if (wanted("discharge") && run.discharge) emit("discharge", table_columns(*run.discharge));
    if (wanted("filling") && run.filling) emit("filling", table_columns(*run.filling));
    if (wanted("tables"))
      for (const auto& [name, t] : run.tables) emit("table." + name, table_columns(t));
    if (wanted("events")) {
      std::vector<CsvColumn> cols{{"time [s]", {}}, {"sample_index", {}}, {"kind", {}}, {"count", {}}, {"detail", {}}};
      for (const auto& e : run.events) {
        cols[0].cells.push_back(exact(e.time));
        cols[1].cells.push_back(std::to_string(e.sample_index));
        cols[2].cells.push_back(e.kind);
        cols[3].cells.push_back(std::to_string(e.count));
        cols[4].cells.push_back(quoted(e.detail));
      }
      emit("events", cols);
    }
    if (wanted("raw") && run.raw) {
      const auto& r = *run.raw;
      std::vector<CsvColumn> cols{{"time [s]", {}}};
      for (double t : r.time) cols[0].cells.push_back(exact(t));
      if (!r.sequence.empty()) {
        cols.push_back({"sequence", {}});
        for (auto s : r.sequence) cols.back().cells.push_back(std::to_string(s));
      }
      for (const auto& c : r.channels) {
        if (!c.counts.empty()) {
          cols.push_back({header(c.name + "_counts", "count"), {}});
          for (auto v : c.counts) cols.back().cells.push_back(v == results::missing_count ? "" : std::to_string(v));
        }
        if (!c.values.empty()) {
          cols.push_back({header(c.name, c.unit), {}});
          for (auto v : c.values) cols.back().cells.push_back(exact(v));
        }
      }
      emit("raw", cols);
    }
    if (written.empty()) throw InputError(in.string() + ": nothing to export (no curves in this file)");
    undo.done = true;
    for (const auto& p : written) std::printf("%s\n", p.string().c_str());
  });
}

}  // namespace silo::app
