// `silo import` parsing: synthetic files with each defect, and every real third-party recording in
// ../shared/realdata (read, or refused with a precise reason). Reference numbers for the real files
// were computed independently with numpy (np.diff of the parsed time stamps).
#include <gtest/gtest.h>

#include <limits>

#include <filesystem>
#include <fstream>
#include <string>

#include "silo/acquisition/import.hpp"
#include "silo/core/error.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
namespace sa = silo::acquisition;

namespace {
fs::path write_file(const std::string& name, const std::string& text) {
  static TempDir dir;  // removed at exit
  const fs::path p = dir.path / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

std::size_t count_events(const silo::results::Run& run, const std::string& kind) {
  std::size_t n = 0;
  for (const auto& e : run.events) n += e.kind == kind;
  return n;
}

const fs::path realdata = fs::path(SILO_SHARED_DIR) / "realdata";
}  // namespace

TEST(Import, BannerHeaderTruncatedLastLineDuplicatesAndGaps) {
  const auto p = write_file("banner.csv",
                            "Logger v2.1\nStarted by: lab, bench 3\n\n"
                            "time (s),force (N),mass (kg)\n"
                            "0.000,1.0,0.10\n0.001,1.1,0.11\n0.001,1.2,0.12\n0.002,1.3,0.13\n"
                            "0.010,1.4,0.14\n0.011,1.5,0.15\n0.012,1.6\n");
  sa::ImportOptions opt;
  opt.columns = {sa::parse_column_map("basal_force=force (N)"), sa::parse_column_map("discharged_mass=2")};
  auto r = sa::import_table(p, opt);
  const auto& rep = r.report;
  EXPECT_EQ(rep.banner_lines, 2u);  // "Started by: lab, bench 3" has the column count of the table? No: 2 vs 3
  EXPECT_TRUE(rep.header);
  EXPECT_TRUE(rep.truncated_last_line);
  EXPECT_EQ(rep.rows, 6u);
  EXPECT_EQ(rep.duplicate_stamps, 1u);
  EXPECT_EQ(rep.gaps, 1u);  // 0.002 -> 0.010 is 8 x the median 1 ms
  EXPECT_NEAR(rep.measured_rate_hz, 1000.0, 1e-6);
  EXPECT_EQ(count_events(r.run, "duplicate_time"), 1u);
  EXPECT_EQ(count_events(r.run, "gap"), 1u);
  EXPECT_EQ(count_events(r.run, "truncated_line"), 1u);
  ASSERT_TRUE(r.run.raw);
  const auto& raw = *r.run.raw;
  EXPECT_EQ(r.run.metadata.source, silo::results::Source::import);
  ASSERT_EQ(raw.channels.size(), 2u);
  EXPECT_EQ(raw.channels[0].name, "basal_force");
  EXPECT_EQ(raw.channels[0].unit, "N");
  EXPECT_TRUE(raw.channels[0].counts.empty());
  // Duplicates are kept as they are, not averaged.
  ASSERT_EQ(raw.channels[0].values.size(), 6u);
  EXPECT_DOUBLE_EQ(raw.channels[0].values[1], 1.1);
  EXPECT_DOUBLE_EQ(raw.channels[0].values[2], 1.2);
  EXPECT_DOUBLE_EQ(raw.channels[1].values[5], 0.15);
  EXPECT_DOUBLE_EQ(raw.time[4], 0.010);
}

TEST(Import, TsvWallClockWithMidnightRolloverAndScale) {
  const auto p = write_file("clock.tsv", "Time\tLoad [g]\n23:59:59.900\t100\n23:59:59.950\t101\n00:00:00.000\t102\n"
                                         "00:00:00.050\t103\n");
  sa::ImportOptions opt;
  opt.columns = {sa::parse_column_map("discharged_mass=Load [g]:kg:0.001")};
  auto r = sa::import_table(p, opt);
  EXPECT_EQ(r.report.delimiter, '\t');
  EXPECT_EQ(r.report.time_format, "wall clock");
  ASSERT_EQ(r.run.raw->time.size(), 4u);
  EXPECT_NEAR(r.run.raw->time[3], 0.150, 1e-9);
  EXPECT_NEAR(r.run.raw->channels[0].values[2], 0.102, 1e-12);
  EXPECT_NEAR(r.report.measured_rate_hz, 20.0, 1e-6);
}

TEST(Import, TransposedFile) {
  std::string t, v;
  for (int i = 0; i < 100; ++i) {
    if (i > 0) {
      t += ',';
      v += ',';
    }
    t += std::to_string(i * 0.01);
    v += std::to_string(i * 2);
  }
  auto r = sa::import_table(write_file("transposed.csv", t + "\n" + v + "\n"));
  EXPECT_TRUE(r.report.transposed);
  EXPECT_EQ(r.report.rows, 100u);
  EXPECT_DOUBLE_EQ(r.run.raw->channels[0].values[50], 100.0);
  EXPECT_NEAR(r.report.measured_rate_hz, 100.0, 1e-6);
}

TEST(Import, RefusesWithPreciseReasons) {
  auto reason = [](const fs::path& p, const sa::ImportOptions& o = {}) -> std::string {
    try {
      sa::import_table(p, o);
    } catch (const silo::InputError& e) {
      return e.what();
    }
    return "(accepted)";
  };
  EXPECT_NE(reason(write_file("prose.txt", "This is a letter.\nIt has words, and more words.\nBye\n")).find("not a delimited table"),
            std::string::npos);
  EXPECT_NE(reason(write_file("one.csv", "t,x\n0,1\n")).find("at least 2"), std::string::npos);
  EXPECT_NE(reason(write_file("back.csv", "t,x\n0,1\n2,1\n1,1\n3,1\n2.5,1\n")).find("goes backwards"), std::string::npos);
  EXPECT_NE(reason(write_file("nul.csv", std::string("t,x\n0,1\0", 8))).find("binary"), std::string::npos);
  sa::ImportOptions o;
  o.time_column = "nope";
  EXPECT_NE(reason(write_file("ok.csv", "t,x\n0,1\n1,2\n"), o).find("no time column named 'nope' (columns: t, x)"),
            std::string::npos);
}

// Found by tests/fuzz (fuzz_import): a table whose every column holds text indexed past its last
// column looking for a time column; it is refused with a reason.
TEST(Import, RefusesATableWithoutAnyNumericColumn) {
  // 30 rows of two numeric columns, each with one garbled cell (so both are text), too many distinct
  // values to be series names.
  std::string text;
  for (int i = 0; i < 30; ++i) text += std::to_string(i) + " " + std::to_string(i / 2.0) + "\n";
  text.replace(text.find("\n5 ") + 1, 1, "5.0.1");
  text.replace(text.find(" 4.5"), 4, " 4.5.5");
  try {
    sa::import_table(write_file("words.txt", text));
    FAIL() << "accepted";
  } catch (const silo::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("words.txt: no column holds numbers or wall-clock times"), std::string::npos)
        << e.what();
  }
}

TEST(Import, AWildTimeStampIsAGapWithoutOverflow) {
  // A stamp 1e30 s after the others: the gap is 1e33 median intervals, more than an int64 holds
  // (the import fuzzer found the signed overflow, UBSan: "-9223372036854775808 - 1").
  std::string text = "time,mass\n";
  for (int i = 0; i < 20; ++i) text += std::to_string(i) + ".0," + std::to_string(i) + "\n";
  text += "1e30,20\n";
  auto r = sa::import_table(write_file("wild.csv", text));
  ASSERT_EQ(count_events(r.run, "gap"), 1u);
  for (const auto& e : r.run.events)
    if (e.kind == "gap") {
      EXPECT_EQ(e.count, std::numeric_limits<std::int64_t>::max());
    }
}

TEST(Import, RealHanaroThrustTransposedWithDuplicatesAndGaps) {
  auto r = sa::import_table(realdata / "hanaro_static_fire/KNSB_250220_thrust_raw.csv");
  const auto& rep = r.report;
  EXPECT_TRUE(rep.transposed);
  EXPECT_EQ(rep.rows, 31574u);
  EXPECT_EQ(rep.duplicate_stamps, 10088u);             // numpy: (diff == 0).sum()
  EXPECT_NEAR(rep.median_interval_s, 0.0096619, 1e-6); // numpy: median of positive diffs
  EXPECT_EQ(rep.gaps, 297u);                           // numpy: (diff > 3 * median).sum()
  EXPECT_NEAR(rep.duration_s, 205.86033, 1e-4);
  EXPECT_EQ(rep.backwards, 0u);
}

TEST(Import, RealDropletDetectiveWallClock) {
  auto r = sa::import_table(realdata / "dropletdetective/example_load_cell_data.csv");
  EXPECT_EQ(r.report.rows, 52u);  // numpy: 52 time stamps
  EXPECT_EQ(r.report.time_format, "wall clock");
  EXPECT_NEAR(r.report.median_interval_s, 0.024, 1e-6);
  EXPECT_NEAR(r.report.max_interval_s, 0.028, 1e-6);
  EXPECT_EQ(r.report.duplicate_stamps, 0u);
  EXPECT_EQ(r.run.raw->channels.at(0).name, "load");
}

TEST(Import, RealHanaroPressureSemicolonIsoDates) {
  auto r = sa::import_table(realdata / "hanaro_static_fire/KNSB_250220_pressure_raw.csv");
  EXPECT_EQ(r.report.delimiter, ';');
  EXPECT_EQ(r.report.rows, 2062u);
  EXPECT_EQ(r.report.time_format, "wall clock with date");
  EXPECT_EQ(r.report.start.substr(0, 19), "2025-01-18T19:33:06");
  EXPECT_NEAR(r.report.median_interval_s, 0.1, 1e-5);
  EXPECT_EQ(r.report.gaps, 0u);
  EXPECT_EQ(r.run.raw->channels.size(), 3u);
}

TEST(Import, EveryRealFileIsReadOrRefusedWithAReason) {
  // Files that are not recordings must be refused; the recordings must import.
  std::size_t read = 0, refused = 0;
  for (const auto& entry : fs::recursive_directory_iterator(realdata)) {
    if (!entry.is_regular_file()) continue;
    const auto name = entry.path().filename().string();
    try {
      auto r = sa::import_table(entry.path());
      ++read;
      EXPECT_GE(r.report.rows, 2u) << name;
      EXPECT_GT(r.report.measured_rate_hz, 0.0) << name;
      EXPECT_TRUE(name.ends_with(".csv")) << name << " should have been refused";
    } catch (const silo::InputError& e) {
      ++refused;
      const std::string msg = e.what();
      EXPECT_NE(msg.find(name), std::string::npos) << msg;
      if (name == "heightSarno2018.dat") {
        EXPECT_NE(msg.find("goes backwards"), std::string::npos) << msg;
      } else if (name == "hopper_discharge_digitized.csv") {
        EXPECT_NE(msg.find("3 different series (expBall, expCyl, expCylWood)"), std::string::npos) << msg;
      } else {
        EXPECT_TRUE(name.ends_with(".md") || name.ends_with(".yml") || name == "LICENSE" || name == "PROVENANCE.md")
            << name << ": " << msg;
      }
    }
  }
  EXPECT_EQ(read, 5u);
  EXPECT_EQ(refused, 6u);
}

TEST(Import, RealDigitizedCurvesWithOptions) {
  sa::ImportOptions sorted;
  sorted.sort_by_time = true;
  auto h = sa::import_table(realdata / "dem_engine_digitized/heightSarno2018.dat", sorted);
  EXPECT_TRUE(h.report.sorted);
  EXPECT_EQ(h.report.rows, 402u);  // numpy.loadtxt: 402 rows
  EXPECT_EQ(h.report.backwards, 56u);        // numpy: (diff < 0).sum()
  EXPECT_EQ(h.report.duplicate_stamps, 21u); // numpy: (diff(sort(t)) == 0).sum()
  sa::ImportOptions one;
  one.where = {{"series", "expCyl"}};
  auto c = sa::import_table(realdata / "dem_engine_digitized/hopper_discharge_digitized.csv", one);
  EXPECT_EQ(c.report.time_column, "time_s");
  EXPECT_EQ(c.run.raw->channels.at(0).name, "discharged_mass_percent");
  EXPECT_DOUBLE_EQ(c.run.raw->channels.at(0).values.back(), 94.18);
}
