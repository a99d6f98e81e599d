// The bad-input sweep (issue 12): every subcommand is tried with a missing file, an empty file, a file
// of the wrong kind, a truncated file, an output folder it cannot write, a full disk (a file-size
// limit) and contradictory options. Each must fail with a one-line error naming the cause and a
// non-zero exit that is not a signal, leave its inputs untouched and leave no partial output.
// The table below is the only place that knows the command lines: a renamed subcommand is a
// one-line change.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "test_util.hpp"

namespace fs = std::filesystem;

namespace {

// What a command reads as its main input ({in} in the command line).
enum class Kind { recording, discharge, table, points, config, wire, deck };

struct Command {
  std::string name;  // for the test output
  std::string args;  // {in}: the input, {out}: the output (a file or a folder)
  Kind input;
  bool writes = true;      // has {out}: tried with a read-only folder and a full disk
  bool good_input = true;  // the fixture of `input` is a valid input of this command
};

// clang-format off
const std::vector<Command>& commands() {
  static const std::vector<Command> table = {
      {"info",      "info {in}",                                           Kind::discharge, false},
      {"export",    "export {in} --csv {out}",                             Kind::discharge},
      {"acquire",   "acquire --replay {in} -o {out} -q",                   Kind::wire},
      {"import",    "import {in} -o {out}",                                Kind::table},
      {"calibrate", "calibrate load-cell {in} --channel basal_force -o {out}", Kind::points},
      {"analyze",   "analyze {in} -o {out} -q",                            Kind::recording},
      {"average",   "average {in} {in} -o {out}",                          Kind::discharge},
      {"fit",       "fit steady {in} -o {out}",                            Kind::discharge},
      {"inspect",   "inspect {in}",                                        Kind::recording, false},
      {"simulate",  "simulate {in} --dry-run",                             Kind::config, false},
      {"liggghts",  "simulate --engine liggghts {in} -o {out}",            Kind::config},
      {"liggghts",  "import liggghts {in} -o {out}",                       Kind::deck, true, false},
      {"cg",        "cg {in} -o {out}",                                    Kind::discharge, true, false},
      {"fit dem",   "fit dem --config {in} --experiment {in} -o {out}",    Kind::config, true, false},
      {"plot",      "plot discharge {in} -o {out}",                        Kind::discharge},
      // The subcommands of calibrate, fit, simulate --run and plot not above
      // (calibrate grain-mass reads no file: see contradictions()).
      {"calibrate", "calibrate mass-height {in} --cubic -o {out}",         Kind::points, true, false},
      {"fit",       "fit gradient {in} -o {out}",                          Kind::discharge, true, false},
      {"fit",       "fit beverloo {in} {in} -o {out}",                     Kind::discharge, true, false},
      {"fit",       "fit janssen {in} -o {out}",                           Kind::discharge, true, false},
      {"liggghts",  "simulate --engine liggghts --run {in}",               Kind::deck, false, false},
      {"plot",      "plot filling {in} -o {out}",                          Kind::discharge, true, false},
      {"plot",      "plot friction {in} {in} -o {out}",                    Kind::discharge, true, false},
      {"plot",      "plot fields {in} -o {out}",                           Kind::discharge, true, false},
      {"plot",      "plot profiles {in} -o {out}",                         Kind::discharge, true, false},
      {"plot",      "plot stress {in} -o {out}",                           Kind::discharge, true, false},
      {"plot",      "plot pressure-gradient {in} -o {out}",                Kind::discharge, true, false},
      {"plot",      "plot hydraulic {in} -o {out}",                        Kind::discharge, true, false},
      {"plot",      "plot fit {in} -o {out}",                              Kind::discharge, true, false},
  };
  return table;
}

// Options that contradict each other (or the input): each must be refused before anything is written.
const std::vector<std::pair<std::string, std::string>>& contradictions() {
  static const std::vector<std::pair<std::string, std::string>> table = {
      {"export",    "export {discharge} --csv {out} --only nonsense"},
      {"acquire",   "acquire --replay {wire} --simulate -o {out}"},
      {"import",    "import {table} -o {out} --transposed --not-transposed"},
      {"import",    "import {table} -o {out} --output-dir {dir}"},
      {"calibrate", "calibrate mass-height {points} --cubic --linear -o {out}"},
      {"analyze",   "analyze {recording} -o {out} --width -1"},
      {"average",   "average {discharge} -o {out} --points 0"},
      {"fit",       "fit steady {discharge} -o {out} --h-min 0.3 --h-max 0.1"},
      {"simulate",  "simulate {config} --packing-in {config} --fill-only -o {out}"},
      {"liggghts",  "simulate --engine liggghts {config} -o {out} --np 0"},
      {"cg",        "cg {discharge} -o {out} --width -1"},
      {"calibrate", "calibrate grain-mass --weighing 0.035 --grains 0 -o {out}"},
      {"plot",      "plot discharge {discharge} -o {out} --width -5"},
  };
  return table;
}
// clang-format on

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_all(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

std::string replace_all(std::string s, const std::string& key, const std::string& value) {
  for (std::size_t at = s.find(key); at != std::string::npos; at = s.find(key, at + value.size()))
    s.replace(at, key.size(), value);
  return s;
}

// Every file below `dir` with a hash of its contents.
std::map<std::string, std::size_t> snapshot(const fs::path& dir) {
  std::map<std::string, std::size_t> files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    files[e.path().string()] = e.is_regular_file() ? std::hash<std::string>{}(read_all(e.path())) : 0;
  return files;
}

struct Result {
  int code = 0;
  std::string err;
};

// Runs silo with `args` in `dir`; `file_limit_blocks` > 0 runs it under `ulimit -f`.
Result silo(const std::string& args, const fs::path& dir, int file_limit_blocks = 0) {
  const fs::path err = dir.parent_path() / (dir.filename().string() + ".stderr");
  std::string cmd = "cd " + dir.string() + " && ";
  if (file_limit_blocks > 0)
    cmd += "sh -c 'ulimit -f " + std::to_string(file_limit_blocks) + "; exec " + SILO_CLI + " " + args + "'";
  else
    cmd += std::string(SILO_CLI) + " " + args;
  Result r;
  run_command(cmd + " < /dev/null > /dev/null 2> " + err.string(), &r.code);
  r.err = read_all(err);
  fs::remove(err);
  return r;
}

// The shared fixtures: one valid file of each kind, made by silo itself.
class BadInput : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fixtures_ = new TempDir;
    const fs::path d = fixtures_->path;
    // A discharge at 0.1 kg/s from t = 1 s to 9 s, 100 Hz, with a basal force that falls with the mass.
    std::ostringstream csv;
    csv << "time,basal_force (N),discharged_mass (kg)\n";
    for (int i = 0; i <= 1000; ++i) {
      const double t = 0.01 * i;
      const double m = std::clamp(0.1 * (t - 1), 0.0, 0.8);
      csv << t << ',' << 9.81 * (0.8 - m) * 0.5 << ',' << m << '\n';
    }
    write_all(d / "recording.csv", csv.str());
    files_[Kind::table] = d / "recording.csv";
    fs::copy_file(fs::path(SILO_SOURCE_DIR) / "data_samples/calibration/basal_points.csv", d / "points.csv");
    files_[Kind::points] = d / "points.csv";
    fs::copy_file(fs::path(SILO_SOURCE_DIR) / "data_samples/dem/demo_soft.toml", d / "config.toml");
    files_[Kind::config] = d / "config.toml";
    auto must = [&](const std::string& args) {
      const Result r = silo(args, d);
      ASSERT_EQ(r.code, 0) << args << ": " << r.err;
    };
    must("calibrate mass-height --linear --silo-diameter 0.144 --density 1000 --packing-fraction 0.6 -o mh.toml");
    // A recording with the rig's metadata, and the byte stream it was recorded from.
    must(
        "acquire --simulate --sim-fast --sim-duration 20 --silo-diameter 0.144 --grain-diameter 0.007 "
        "--orifice-diameter 0.03 --material peas --raw-log wire.bin -o recording.h5 -q");
    files_[Kind::recording] = d / "recording.h5";
    files_[Kind::wire] = d / "wire.bin";
    must("analyze recording.h5 -o discharge.h5 -q -c mh.toml --grain-mass 2e-4");
    files_[Kind::discharge] = d / "discharge.h5";
    fs::create_directory(d / "deck");
    write_all(d / "deck" / "log.liggghts", "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\nStep Time\n");
    files_[Kind::deck] = d / "deck";
  }
  static void TearDownTestSuite() {
    delete fixtures_;
    fixtures_ = nullptr;
  }

  // A fresh working folder holding a copy of the input given, as `name`.
  struct Case {
    TempDir work;
    fs::path input;
  };

  static fs::path fixture(Kind k) { return files_.at(k); }

  // The checks shared by every failing case.
  static void expect_clean_failure(const Command& c, const std::string& what, const std::string& args,
                                   const fs::path& work, const std::map<std::string, std::size_t>& before,
                                   const std::vector<std::string>& names, const Result& r) {
    SCOPED_TRACE(c.name + " / " + what + ": silo " + args);
    EXPECT_NE(r.code, 0) << "accepted";
    EXPECT_LT(r.code, 128) << "killed by signal " << r.code - 128 << ": " << r.err;
    // Progress lines may come first (simulate prints its time step); the error is one last line.
    const std::size_t last = r.err.rfind('\n', r.err.size() >= 2 ? r.err.size() - 2 : 0);
    const std::string last_line = r.err.substr(last == std::string::npos ? 0 : last + 1);
    EXPECT_EQ(last_line.rfind("silo: error: ", 0), 0u) << r.err;
    EXPECT_TRUE(!last_line.empty() && last_line.back() == '\n') << r.err;
    EXPECT_EQ(r.err.find("error"), r.err.size() - last_line.size() + 6) << "more than one error line: " << r.err;
    EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
    if (!names.empty()) {
      const bool named = std::any_of(names.begin(), names.end(),
                                     [&](const std::string& n) { return r.err.find(n) != std::string::npos; });
      EXPECT_TRUE(named) << "the error does not name " << names.front() << ": " << r.err;
    }
    EXPECT_EQ(snapshot(work), before) << "inputs changed or partial output left: " << r.err;
  }

  static TempDir* fixtures_;
  static std::map<Kind, fs::path> files_;
};
TempDir* BadInput::fixtures_ = nullptr;
std::map<Kind, fs::path> BadInput::files_;

// Lays out `work` with the input for `c` (a copy of `source`, or made by `make`) and returns the args.
std::string command_line(const Command& c, const fs::path& input, const fs::path& out) {
  return replace_all(replace_all(c.args, "{in}", input.string()), "{out}", out.string());
}

std::string extension(Kind k) {
  switch (k) {
    case Kind::recording:
    case Kind::discharge: return ".h5";
    case Kind::table:
    case Kind::points: return ".csv";
    case Kind::config: return ".toml";
    case Kind::wire: return ".bin";
    case Kind::deck: return "";
  }
  return "";
}

}  // namespace

TEST_F(BadInput, MissingEmptyWrongKindAndTruncatedInputs) {
  for (const Command& c : commands()) {
    for (const std::string what : {"missing", "empty", "wrong kind", "truncated"}) {
      if (what == "truncated" && (c.input == Kind::deck || c.input == Kind::config)) continue;
      // A truncated byte log is a damaged recording: acquire keeps its complete frames (logging the
      // cut one as an event), which is what a lab wants from it.
      if (what == "truncated" && c.input == Kind::wire) continue;
      TempDir work;
      const fs::path in = work.path / ("input" + extension(c.input));
      const fs::path src = fixture(c.input);
      if (c.input == Kind::deck) {
        if (what == "empty") fs::create_directory(in);
        if (what == "wrong kind") write_all(in, "a file, not a deck folder\n");
      } else if (what == "empty") {
        write_all(in, "");
      } else if (what == "wrong kind") {
        // An HDF5 file for the text readers, a CSV for the HDF5 readers and the wire, a calibration
        // CSV for a configuration.
        const bool hdf5 = c.input == Kind::recording || c.input == Kind::discharge;
        fs::copy_file(hdf5 || c.input == Kind::wire ? fixture(Kind::points)
                      : c.input == Kind::config     ? fixture(Kind::table)
                                                    : fixture(Kind::discharge),
                      in);
      } else if (what == "truncated") {
        const std::string full = read_all(src);
        // Text: cut inside the first lines (a header without rows); HDF5: cut in half.
        write_all(in, full.substr(0, c.input == Kind::table || c.input == Kind::points ? 20 : full.size() / 2));
      }
      if (c.input == Kind::wire && what == "wrong kind") continue;  // any bytes are a (bad) byte stream: below
      const fs::path out = work.path / "out";
      const std::string args = command_line(c, in, out);
      const auto before = snapshot(work.path);
      const Result r = silo(args, work.path);
      expect_clean_failure(c, what, args, work.path, before, {in.filename().string()}, r);
      // Only a missing file may be a usage error (CLI11's file check): anything else must reach
      // the reader, or the row tests nothing (a renamed subcommand is a usage error too).
      if (what != "missing") {
        EXPECT_EQ(r.err.find("(see --help)"), std::string::npos) << c.name << " / " << what << ": " << r.err;
      }
    }
  }
}

TEST_F(BadInput, AReadOnlyOutputFolderIsRefusedCleanly) {
  for (const Command& c : commands()) {
    if (!c.writes || !c.good_input) continue;
    TempDir work;
    const fs::path in = work.path / ("input" + extension(c.input));
    fs::copy(fixture(c.input), in, fs::copy_options::recursive);
    fs::path folder = work.path / "locked";
    fs::create_directory(folder);
    fs::permissions(folder, fs::perms::owner_read | fs::perms::owner_exec);
    // root ignores permissions: use a folder of a read-only file system instead.
    if (::geteuid() == 0) folder = "/sys";
    const fs::path out = folder / "out";
    const std::string args = command_line(c, in, out);
    const auto before = snapshot(work.path);
    const Result r = silo(args, work.path);
    expect_clean_failure(c, "read-only folder", args, work.path, before, {out.string(), folder.string()}, r);
    EXPECT_FALSE(fs::exists(out));
  }
}

TEST_F(BadInput, AFullDiskGivesAnErrorAndNoPartialOutput) {
  for (const Command& c : commands()) {
    if (!c.writes || !c.good_input) continue;
    TempDir work;
    const fs::path in = work.path / ("input" + extension(c.input));
    fs::copy(fixture(c.input), in, fs::copy_options::recursive);
    const fs::path out = work.path / "out";
    const std::string args = command_line(c, in, out);
    const auto before = snapshot(work.path);
    // 8 blocks of 512 bytes (sh's unit): smaller than any results file; a small CSV may fit.
    const Result r = silo(args, work.path, 8);
    if (r.code == 0) {  // everything fitted under the limit: then something was written
      EXPECT_NE(snapshot(work.path), before) << c.name;
      continue;
    }
    expect_clean_failure(c, "full disk", args, work.path, before, {}, r);
  }
}

TEST_F(BadInput, ContradictoryOptionsAreRefusedBeforeWriting) {
  for (const auto& [name, pattern] : contradictions()) {
    TempDir work;
    std::string args = pattern;
    for (const auto& [kind, key] : std::vector<std::pair<Kind, std::string>>{{Kind::recording, "{recording}"},
                                                                             {Kind::discharge, "{discharge}"},
                                                                             {Kind::table, "{table}"},
                                                                             {Kind::points, "{points}"},
                                                                             {Kind::config, "{config}"},
                                                                             {Kind::wire, "{wire}"}}) {
      if (args.find(key) == std::string::npos) continue;
      const fs::path in = work.path / ("input" + extension(kind));
      fs::copy_file(fixture(kind), in);
      args = replace_all(args, key, in.string());
    }
    fs::create_directory(work.path / "dir");
    args = replace_all(replace_all(args, "{out}", (work.path / "out").string()), "{dir}", (work.path / "dir").string());
    const auto before = snapshot(work.path);
    const Result r = silo(args, work.path);
    expect_clean_failure(Command{name, pattern, Kind::table}, "contradictory options", args, work.path, before, {}, r);
  }
}

// A wire log of random bytes is a damaged recording, not a crash: acquire keeps what it can and
// reports the defects; an ASCII file replayed as binary gives no frames.
TEST_F(BadInput, AcquireReplayOfGarbageIsReportedNotFatal) {
  TempDir work;
  const fs::path in = work.path / "garbage.bin";
  std::string bytes(4096, '\0');
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>((i * 2654435761u) >> 13);
  write_all(in, bytes);
  const auto before = snapshot(work.path);
  const Result r =
      silo("acquire --replay " + in.string() + " -o " + (work.path / "out.h5").string() + " -q", work.path);
  EXPECT_LT(r.code, 128) << r.err;
  if (r.code != 0) {
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(snapshot(work.path), before) << r.err;
  }
}

// silo analyze of a 64 M-frame recording was OOM-killed: it now refuses, from the file's header,
// recordings beyond its memory budget (--max-memory raises it). The huge recording is synthetic: the
// raw time column is re-created with an extent of 64 M frames and no data written (HDF5 allocates
// chunks lazily), so the file stays small.
TEST_F(BadInput, AnalyzeRefusesARecordingBeyondItsMemoryBudget) {
  TempDir work;
  const fs::path huge = work.path / "huge.h5";
  fs::copy_file(fixture(Kind::recording), huge);
  const std::string py = std::string(SILO_PYTHON3) + " -c \"import h5py; f = h5py.File('" + huge.string() +
                         "', 'r+'); del f['raw/time']; f['raw'].create_dataset('time', shape=(64 * 2**20,), "
                         "dtype='f8', chunks=(65536,), maxshape=(None,)); f.close()\"";
  ASSERT_EQ(std::system(py.c_str()), 0);
  ASSERT_LT(fs::file_size(huge), 1u << 20);
  const auto before = snapshot(work.path);
  const Result r =
      silo("analyze " + huge.string() + " -o " + (work.path / "out.h5").string() + " --max-memory 8", work.path);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("huge.h5: 67108864 raw frames need about"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--max-memory"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(snapshot(work.path), before);

  // The budget applies to real files too, and raising it lets them through.
  const fs::path rec = work.path / "recording.h5";
  fs::copy_file(fixture(Kind::recording), rec);
  const Result small = silo("analyze " + rec.string() + " -o out.h5 -q --max-memory 1e-7", work.path);
  EXPECT_EQ(small.code, 1) << small.err;
  EXPECT_NE(small.err.find("raw frames need about"), std::string::npos) << small.err;
  EXPECT_FALSE(fs::exists(work.path / "out.h5"));
  const Result raised = silo("analyze " + rec.string() + " -o out.h5 -q --max-memory 1", work.path);
  EXPECT_EQ(raised.code, 0) << raised.err;
  EXPECT_TRUE(fs::exists(work.path / "out.h5"));
}
