// silo info and silo export as a user runs them, good input and bad.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "silo/core/names.hpp"
#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace silo;

namespace {

struct Result {
  int code = 0;
  std::string out, err;
};

Result silo_cli(const std::string& args, const fs::path& dir) {
  Result r;
  const fs::path err = dir / ".stderr";
  r.out = run_command(std::string(SILO_CLI) + " " + args + " 2>" + err.string(), &r.code);
  std::ifstream in(err);
  std::stringstream ss;
  ss << in.rdbuf();
  r.err = ss.str();
  fs::remove(err);
  return r;
}

// A discharge of constant Q = 0.1 kg/s for 20 s, as an analysis would write it.
fs::path write_discharge(const fs::path& dir, const std::string& name, double q, results::Source source) {
  results::Run run;
  run.metadata.source = source;
  run.metadata.material = "peas";
  run.metadata.grain_diameter = 6.92e-3;
  run.metadata.unit_grain_mass = 2e-4;
  run.metadata.silo_diameter = 0.144;
  run.metadata.orifice_diameter = 0.03;
  run.metadata.fill_protocol = "fast";
  run.metadata.date = "2026-12-01T10:00:00Z";
  results::Table t;
  std::vector<double> time, qq, m;
  for (int i = 0; i <= 200; ++i) {
    time.push_back(0.1 * i);
    qq.push_back(q);
    m.push_back(q * 0.1 * i);
  }
  t.set(names::time, "s", time);
  t.set(names::discharged_mass, "kg", m);
  t.set(names::flow_rate, "kg/s", qq);
  run.discharge = t;
  run.events = {results::Event{3.0, 3000, "crc_error", 1, "frame 3000"}};
  fs::path p = dir / name;
  results::write(p, run);
  return p;
}

}  // namespace

TEST(Cli, InfoSummarisesOneFile) {
  TempDir dir;
  auto p = write_discharge(dir.path, "run1.h5", 0.1, results::Source::experiment);
  auto r = silo_cli("info " + p.string(), dir.path);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("source experiment"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("D = 30 mm"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("steady Q = 0.1 kg/s (500 grains/s)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("201 rows over 20 s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("events      1"), std::string::npos) << r.out;
}

TEST(Cli, InfoOnAFolderPrintsOneRowPerRun) {
  TempDir dir;
  write_discharge(dir.path, "a.h5", 0.1, results::Source::experiment);
  write_discharge(dir.path, "b.h5", 0.2, results::Source::simulation);
  std::ofstream(dir.path / "readme.txt") << "not a results file, ignored\n";
  auto r = silo_cli("info " + dir.path.string(), dir.path);
  EXPECT_EQ(r.code, 0) << r.err;
  std::istringstream lines(r.out);
  std::string header, a, b, extra;
  std::getline(lines, header);
  std::getline(lines, a);
  std::getline(lines, b);
  EXPECT_FALSE(std::getline(lines, extra)) << r.out;
  EXPECT_NE(header.find("Q [kg/s]"), std::string::npos);
  EXPECT_EQ(a.rfind("a.h5", 0), 0u);
  EXPECT_NE(a.find("experiment"), std::string::npos);
  EXPECT_NE(b.find("simulation"), std::string::npos);
  EXPECT_NE(b.find("0.2"), std::string::npos);
}

TEST(Cli, InfoOnAFolderWithABadFileShowsTheRestAndFails) {
  TempDir dir;
  write_discharge(dir.path, "a.h5", 0.1, results::Source::experiment);
  std::ofstream(dir.path / "broken.h5") << "garbage";
  auto r = silo_cli("info " + dir.path.string(), dir.path);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("a.h5"), std::string::npos);
  EXPECT_NE(r.err.find("broken.h5: not an HDF5 results file"), std::string::npos) << r.err;
}

TEST(Cli, InfoOnBadFilesGivesOneLineErrors) {
  TempDir dir;
  std::ofstream(dir.path / "text.h5") << "hello";
  for (const std::string& arg : {std::string("missing.h5"), std::string("text.h5")}) {
    auto r = silo_cli("info " + (dir.path / arg).string(), dir.path);
    EXPECT_EQ(r.code, 1) << arg;
    EXPECT_EQ(r.err.rfind("silo: error: " + (dir.path / arg).string(), 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  auto empty = silo_cli("info " + dir.path.string() + "/nothing-here/", dir.path);
  EXPECT_NE(empty.code, 0);
}

TEST(Cli, ExportWritesCsvWithUnitsThatReadsBackExactly) {
  TempDir dir;
  auto p = write_discharge(dir.path, "run1.h5", 0.1, results::Source::experiment);
  auto r = silo_cli("export " + p.string() + " --csv " + (dir.path / "csv").string(), dir.path);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(dir.path / "csv" / "run1.discharge.csv");
  std::string header, row;
  std::getline(in, header);
  EXPECT_EQ(header, "time [s],discharged_mass [kg],flow_rate [kg/s]");
  for (int i = 0; i <= 150; ++i) std::getline(in, row);
  // row 150: t = 15 s exactly as stored (0.1 * 150), mass 0.1 * 0.1 * 150
  std::stringstream ss(row);
  std::string t, m, q;
  std::getline(ss, t, ',');
  std::getline(ss, m, ',');
  std::getline(ss, q, ',');
  EXPECT_EQ(std::stod(t), 0.1 * 150);
  EXPECT_EQ(std::stod(m), 0.1 * 0.1 * 150);
  EXPECT_EQ(std::stod(q), 0.1);
  EXPECT_TRUE(fs::exists(dir.path / "csv" / "run1.events.csv"));
  for (const auto& e : fs::directory_iterator(dir.path / "csv"))
    EXPECT_NE(e.path().filename().string()[0], '.') << "temporary left: " << e.path();
}

TEST(Cli, BadArgumentsAreUsageErrors) {
  TempDir dir;
  auto p = write_discharge(dir.path, "run1.h5", 0.1, results::Source::experiment);
  EXPECT_EQ(silo_cli("", dir.path).code, 2);
  EXPECT_EQ(silo_cli("no-such-command", dir.path).code, 2);
  EXPECT_EQ(silo_cli("info", dir.path).code, 2);
  EXPECT_EQ(silo_cli("info --no-such-option " + p.string(), dir.path).code, 2);
  EXPECT_EQ(silo_cli("export " + p.string(), dir.path).code, 2);  // --csv missing
  EXPECT_EQ(silo_cli("export " + p.string() + " --csv out --only nonsense", dir.path).code, 2);
  auto r = silo_cli("export " + p.string() + " --csv " + p.string(), dir.path);  // a file, not a folder
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("is not a folder"), std::string::npos) << r.err;
}

TEST(Cli, InfoReadsALiveRecordingWhileItGrows) {
  TempDir dir;
  const fs::path p = dir.path / "live.h5";
  results::StreamLayout l;
  l.channel_names = {"basal_force", "discharged_mass"};
  l.channel_quantities = {"force", "mass"};
  l.channel_units = {"N", "kg"};
  l.calibrated = {false, false};
  l.calibration_ids = {"", ""};
  results::Metadata md;
  md.material = "hydrogel";
  results::StreamWriter w(p, md, l);
  std::vector<double> t(500);
  std::vector<std::uint32_t> seq(500);
  std::vector<std::uint8_t> st(500, 0);
  std::vector<std::int32_t> counts(1000, 7);
  for (std::uint32_t i = 0; i < 500; ++i) {
    t[i] = i * 1e-3;
    seq[i] = i;
  }
  w.append(t, seq, st, counts, {});
  w.flush();
  auto r = silo_cli("info " + w.partial_path().string(), dir.path);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("partial"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("raw         500 frames"), std::string::npos) << r.out;
  auto folder = silo_cli("info " + dir.path.string(), dir.path);
  EXPECT_EQ(folder.code, 0) << folder.err;
  EXPECT_NE(folder.out.find("live.h5.partial"), std::string::npos) << folder.out;
  w.close();
}

TEST(Cli, InfoRejectsFutureAndTruncatedFiles) {
  TempDir dir;
  auto p = write_discharge(dir.path, "future.h5", 0.1, results::Source::experiment);
  ASSERT_EQ(std::system((std::string(SILO_PYTHON3) + " -c \"import h5py; f = h5py.File('" + p.string() +
                         "', 'r+'); f.attrs['format_version_major'] = 3\"")
                            .c_str()),
            0);
  auto r = silo_cli("info " + p.string(), dir.path);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("results format version 3."), std::string::npos) << r.err;

  auto good = write_discharge(dir.path, "good.h5", 0.1, results::Source::experiment);
  std::ifstream in(good, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  const fs::path cut = dir.path / "cut.h5";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  auto t = silo_cli("info " + cut.string(), dir.path);
  EXPECT_EQ(t.code, 1);
  EXPECT_EQ(t.err.rfind("silo: error: " + cut.string() + ": ", 0), 0u) << t.err;
  EXPECT_EQ(std::count(t.err.begin(), t.err.end(), '\n'), 1) << t.err;
}
