// `silo import` parsing: synthetic files with each defect, and every real third-party recording in
// data_samples/imports (read, or refused with a precise reason). Reference numbers for the real files
// were computed independently with numpy (np.diff of the parsed time stamps).
#include "silo/acquisition/import.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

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

const fs::path realdata = fs::path(SILO_IMPORTS_DIR);  // copies of the third-party files, with licences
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
  const auto p = write_file("clock.tsv",
                            "Time\tLoad [g]\n23:59:59.900\t100\n23:59:59.950\t101\n00:00:00.000\t102\n"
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
  EXPECT_NE(reason(write_file("prose.txt", "This is a letter.\nIt has words, and more words.\nBye\n"))
                .find("not a delimited table"),
            std::string::npos);
  EXPECT_NE(reason(write_file("one.csv", "t,x\n0,1\n")).find("at least 2"), std::string::npos);
  EXPECT_NE(reason(write_file("back.csv", "t,x\n0,1\n2,1\n1,1\n3,1\n2.5,1\n")).find("goes backwards"),
            std::string::npos);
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
  EXPECT_EQ(rep.duplicate_stamps, 10088u);              // numpy: (diff == 0).sum()
  EXPECT_NEAR(rep.median_interval_s, 0.0096619, 1e-6);  // numpy: median of positive diffs
  EXPECT_EQ(rep.gaps, 297u);                            // numpy: (diff > 3 * median).sum()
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
        EXPECT_TRUE(name.ends_with(".md") || name.ends_with(".yml") || name.starts_with("LICENSE"))
            << name << ": " << msg;
      }
    }
  }
  EXPECT_EQ(read, 5u);     // 4 .csv recordings or curves and mass_flow.csv
  EXPECT_EQ(refused, 6u);  // 2 digitized curves, metadata_setup.yml and 3 licences
}

TEST(Import, RealDigitizedCurvesWithOptions) {
  sa::ImportOptions sorted;
  sorted.sort_by_time = true;
  auto h = sa::import_table(realdata / "dem_engine_digitized/heightSarno2018.dat", sorted);
  EXPECT_TRUE(h.report.sorted);
  EXPECT_EQ(h.report.rows, 402u);             // numpy.loadtxt: 402 rows
  EXPECT_EQ(h.report.backwards, 56u);         // numpy: (diff < 0).sum()
  EXPECT_EQ(h.report.duplicate_stamps, 21u);  // numpy: (diff(sort(t)) == 0).sum()
  sa::ImportOptions one;
  one.where = {{"series", "expCyl"}};
  auto c = sa::import_table(realdata / "dem_engine_digitized/hopper_discharge_digitized.csv", one);
  EXPECT_EQ(c.report.time_column, "time_s");
  EXPECT_EQ(c.run.raw->channels.at(0).name, "discharged_mass_percent");
  EXPECT_DOUBLE_EQ(c.run.raw->channels.at(0).values.back(), 94.18);
}

TEST(Import, ColumnMapTakesScaleAndOffsetButCountsTakeNeither) {
  const auto m = sa::parse_column_map("basal_force=volts:N:2.5:-0.25");
  EXPECT_EQ(m.column, "volts");
  EXPECT_DOUBLE_EQ(m.scale, 2.5);
  EXPECT_DOUBLE_EQ(m.offset, -0.25);
  EXPECT_TRUE(sa::parse_column_map("discharged_mass=3:counts").counts());
  EXPECT_THROW(sa::parse_column_map("discharged_mass=3:counts:1e-5"), silo::ConfigError);
  EXPECT_THROW(sa::parse_column_map("x=a:N:1:nan"), silo::ConfigError);
  EXPECT_THROW(sa::parse_column_map("x=a:N:1:0:5"), silo::ConfigError);
  sa::ImportOptions o;
  o.columns = {sa::parse_column_map("basal_force=v:N:2:0.5")};
  auto r = sa::import_table(write_file("offset.csv", "t,v\n0,1\n0.5,2\n1,3\n"), o);
  EXPECT_EQ(r.run.raw->channels.at(0).values, (std::vector<double>{2.5, 4.5, 6.5}));
}

TEST(Import, EmptyAndNonFiniteCellsAreKeptAsMissingAndLoggedWithTheirLines) {
  std::string text = "time_s,force,mass\n";
  for (int i = 0; i < 100; ++i) {
    std::string force = std::to_string(i), mass = std::to_string(0.01 * i);
    if (i == 10) force = "";
    if (i == 11) force = "NaN";
    if (i == 40) mass = "inf";
    if (i == 41) mass = "-Infinity";
    if (i == 70) mass = "NA";
    text += std::to_string(0.001 * i) + "," + force + "," + mass + "\n";
  }
  auto r = sa::import_table(write_file("missing.csv", text));
  EXPECT_EQ(r.report.missing_values, 5u);
  EXPECT_EQ(r.report.rows, 100u);  // nothing dropped
  EXPECT_EQ(r.report.malformed_lines, 0u);
  const auto& force = r.run.raw->channels.at(0).values;
  const auto& mass = r.run.raw->channels.at(1).values;
  EXPECT_TRUE(std::isnan(force[10]) && std::isnan(force[11]));
  EXPECT_TRUE(std::isnan(mass[40]) && std::isnan(mass[41]) && std::isnan(mass[70]));
  EXPECT_DOUBLE_EQ(force[12], 12.0);
  std::vector<std::string> details;
  for (const auto& e : r.run.events)
    if (e.kind == "missing_value") details.push_back(e.detail);
  ASSERT_EQ(details.size(), 3u);  // force 12-13, mass 42-43, mass 72 (file lines)
  EXPECT_EQ(details[0].rfind("lines 12-13: 'force'", 0), 0u) << details[0];
  EXPECT_EQ(details[1].rfind("lines 42-43: 'mass'", 0), 0u) << details[1];
  EXPECT_EQ(details[2].rfind("line 72: 'mass'", 0), 0u) << details[2];
  EXPECT_NE(sa::format_report(r.report).find("missing values 5"), std::string::npos);
}

TEST(Import, TooManyMissingCellsAreRefusedNamingTheColumnAndTheFirstLine) {
  std::string text = "t,load\n";
  for (int i = 0; i < 100; ++i) text += std::to_string(i) + "," + (i % 10 == 3 ? std::string("nan") : "1.5") + "\n";
  const auto p = write_file("holes.csv", text);
  try {
    sa::import_table(p);
    FAIL() << "10 % missing cells imported";
  } catch (const silo::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("holes.csv"), std::string::npos) << msg;
    EXPECT_NE(msg.find("column 'load'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("10 empty or non-finite cells of 100"), std::string::npos) << msg;
    EXPECT_NE(msg.find("first at line 5"), std::string::npos) << msg;
  }
  sa::ImportOptions lenient;
  lenient.max_missing_fraction = 0.2;
  EXPECT_EQ(sa::import_table(p, lenient).report.missing_values, 10u);
}

TEST(Import, CountsStayCountsAndALoadCellRecordAddsTheValues) {
  const auto p = write_file("counts.csv",
                            "time_s,bottom_counts,scale_counts\n0.000,7000,-3000\n0.001,7400,-2000\n"
                            "0.002,,-1000\n0.003,8200,1000\n");
  sa::ImportOptions o;
  o.columns = {sa::parse_column_map("basal_force=bottom_counts:counts"),
               sa::parse_column_map("discharged_mass=scale_counts:counts")};
  o.max_missing_fraction = 0.5;  // one cell of four
  auto plain = sa::import_table(p, o);
  const auto& b = plain.run.raw->channels.at(0);
  EXPECT_EQ(b.unit, "count");
  EXPECT_TRUE(b.values.empty());
  EXPECT_EQ(b.counts, (std::vector<std::int32_t>{7000, 7400, silo::results::missing_count, 8200}));
  EXPECT_TRUE(plain.run.metadata.calibrations.empty());

  silo::calibration_record::LoadCell scale;
  scale.id = "scale-a";
  scale.channel = "discharged_mass";
  scale.quantity = "mass";
  scale.unit = "kg";
  scale.gain = 1e-5;
  scale.offset = 0.03;
  o.load_cells = {{scale, "scale.toml"}};
  auto cal = sa::import_table(p, o);
  const auto& m = cal.run.raw->channels.at(1);
  EXPECT_EQ(m.unit, "kg");
  EXPECT_EQ(m.calibration_id, "scale-a");
  EXPECT_EQ(m.counts, (std::vector<std::int32_t>{-3000, -2000, -1000, 1000}));
  ASSERT_EQ(m.values.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(m.values[i], 1e-5 * m.counts[i] + 0.03);
  ASSERT_EQ(cal.run.metadata.calibrations.size(), 1u);
  EXPECT_EQ(cal.run.metadata.calibrations[0].id, "scale-a");
  EXPECT_EQ(cal.run.raw->channels.at(0).unit, "count");  // no record for the basal cell

  // A record for a channel that is not imported, or imported as values, is a usage error.
  auto wrong = o;
  wrong.load_cells[0].first.channel = "other";
  EXPECT_THROW(sa::import_table(p, wrong), silo::ConfigError);
  auto values = o;
  values.columns[1] = sa::parse_column_map("discharged_mass=scale_counts:kg");
  EXPECT_THROW(sa::import_table(p, values), silo::ConfigError);
  // Counts are integers.
  const auto frac = write_file("frac.csv", "t,c\n0,1\n1,2.5\n2,3\n");
  try {
    sa::ImportOptions counts;
    counts.columns = {sa::parse_column_map("basal_force=c:counts")};
    sa::import_table(frac, counts);
    FAIL() << "a fractional count imported";
  } catch (const silo::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("line 3: '2.5' in column 'c' is not an integer count"), std::string::npos)
        << e.what();
  }
}
