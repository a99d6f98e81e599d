// The results format: round trips of every group, rejection of bad files, atomic writes, and the
// SWMR stream writer surviving a killed writer.
#include "silo/core/results.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>

#include "detail/read_check.hpp"
#include "silo/core/error.hpp"
#include "silo/core/names.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace silo;
using namespace silo::results;

namespace {

results::Run sample_run() {
  results::Run run;
  auto& md = run.metadata;
  md.source = Source::simulation;
  md.title = "round trip";
  md.operator_name = "T. Tester";
  md.date = "2026-12-13T08:00:00Z";
  md.notes = "a note, with unicode: phi = \xCF\x86";
  md.material = "dem spheres";
  md.grain_diameter = 9.2e-3;
  md.polydispersity = 0.1;
  md.particle_density = 1000;
  md.unit_grain_mass = 4.08e-4;
  md.unit_grain_mass_sem = 1e-6;
  md.youngs_modulus = 1.25e5;
  md.poisson_ratio = 0.45;
  md.restitution = 0.5;
  md.friction = 0.03;
  md.silo_diameter = 0.144;
  md.orifice_diameter = 0.0598;
  md.silo_height = 0.8;
  md.fill_protocol = "mu_F=0.5";
  md.fill_height = 0.6;
  md.packing_fraction = 0.63;
  md.filling_friction = 0.5;
  md.dem.set("engine", "silo-dem");
  md.dem.set("time_step", 2e-5, "s");
  md.dem.set("seed", 42, "1");
  md.extra.set("smoothing", "bartlett width 1 s");
  md.extra.set("smoothing_width", 1.0, "s");
  md.derived_from = {"a.h5", "b.h5"};
  CalibrationRef cal;
  cal.id = "basal-1";
  cal.kind = "load_cell";
  cal.channel = "basal_force";
  cal.date = "2026-12-01";
  cal.file = "basal.toml";
  cal.parameters.set("gain", 1.5e-6, "N/count");
  md.calibrations.push_back(cal);

  RawRecording raw;
  raw.nominal_rate_hz = 1000;
  raw.device = "simulated";
  for (int i = 0; i < 5000; ++i) {
    raw.time.push_back(i * 1e-3);
    raw.sequence.push_back(static_cast<std::uint32_t>(i));
    raw.status.push_back(static_cast<std::uint8_t>(i % 3));
  }
  RawChannel fb{names::basal_force_channel, "force", "N", {}, {}, "basal-1"};
  RawChannel dm{names::discharged_mass_channel, "mass", "kg", {}, {}, ""};
  for (int i = 0; i < 5000; ++i) {
    fb.counts.push_back(100000 - i);
    fb.values.push_back(0.15 * (100000 - i));
    dm.counts.push_back(-i);
  }
  raw.channels = {fb, dm};
  raw.attributes.set("adc", "ADS1256");
  run.raw = raw;

  Table d;
  std::vector<double> t, q;
  for (int i = 0; i < 100; ++i) {
    t.push_back(0.1 * i);
    q.push_back(0.1 - 1e-4 * i);
  }
  d.set(names::time, units::second, t);
  d.set(names::flow_rate, units::kg_per_s, q);
  d.set(std::string(names::flow_rate) + names::std_suffix, units::kg_per_s, std::vector<double>(100, 0.01));
  d.attributes.set("abscissa", "time");
  d.attributes.set("weight_of_column", 12.5, "N");
  run.discharge = d;

  Table f;
  f.set(names::fill_height, "m", {0.1, 0.2, 0.3});
  f.set(names::basal_force, "N", {10, 18, 24});
  run.filling = f;

  Table orifice;
  orifice.set(names::fill_height, "m", {0.5, 0.4});
  orifice.set("stress_zz_normalized", "1", {0.7, 0.6});
  run.tables["orifice"] = orifice;

  run.events = {Event{1.5, 1500, "sequence_gap", 3, "frames 1500-1502 missing"},
                Event{not_given, -1, "repair", 1, std::string(300, 'x')}};

  FieldSet fs;
  fs.name = "snapshot_fields";
  fs.geometry = "rz";
  fs.axes = {Axis{"z", "m", {0, 0.01, 0.02}}, Axis{"r", "m", {0, 0.005}}};
  fs.frame_time = {1.0, 2.0};
  fs.frame_fill_height = {0.5, 0.45};
  Field phi{"packing_fraction", "1", {}};
  for (int i = 0; i < 12; ++i) phi.data.push_back(0.01 * i);
  fs.fields = {phi};
  fs.attributes.set("kernel", "gaussian");
  fs.attributes.set("width", 4.6e-3, "m");
  run.fields = {fs};

  Snapshot s;
  s.time = 0.5;
  s.step = 25000;
  s.fill_height = 0.4;
  s.id = {7, 8};
  s.position = {0, 0, 0.01, 0, 0, 0.019};
  s.velocity = {0, 0, -0.1, 0, 0, -0.2};
  s.angular_velocity = {1, 2, 3, 4, 5, 6};
  s.radius = {0.005, 0.0046};
  s.mass = {5e-4, 4e-4};
  s.contact_i = {1, 0};
  s.contact_j = {0, -2};
  s.contact_force = {0, 0, 0.01, 0, 0, 0.02};
  s.branch_vector = {0, 0, 0.009, 0, 0, 0.005};
  s.contact_point = {0, 0, 0.0145, 0, 0, 0};
  s.contact_overlap = {1e-4, 2e-5};
  run.snapshots = {s, s};
  run.snapshots[1].step = 50000;

  FitRecord fit;
  fit.name = "beverloo";
  fit.model = "Q = C rho_b sqrt(g) (D - k d)^(5/2)";
  fit.termination = silo::results::Termination::converged;
  fit.message = "Function tolerance reached";
  fit.iterations = 7;
  fit.num_residuals = 12;
  fit.initial_cost = 3.5;
  fit.final_cost = 0.02;
  fit.parameters = {FitParameter{"C", "1", 0.58, 0.01, 0, 2, false},
                    FitParameter{"k", "1", 1.5, 0.1, not_given, not_given, true}};
  fit.correlation = {1, -0.8, -0.8, 1};
  fit.residuals.set("orifice_diameter", "m", {0.02, 0.03});
  fit.residuals.set("residual", "kg/s", {0.001, -0.001});
  silo::results::Table design;
  design.set("log10_youngs_modulus", "1", {4.9, 5.3, 5.6});
  design.set("used", "1", {1, 0, 1});
  design.attributes.set("note", "one clogged");
  fit.tables.emplace_back("design", design);
  run.fits = {fit};
  return run;
}

}  // namespace

TEST(Results, RoundTripOfEveryGroup) {
  TempDir dir;
  const fs::path p = dir.path / "run.h5";
  const results::Run in = sample_run();
  write(p, in);
  const results::Run out = read(p);

  const auto& a = in.metadata;
  const auto& b = out.metadata;
  EXPECT_EQ(b.source, Source::simulation);
  EXPECT_FALSE(b.run_id.empty());
  EXPECT_FALSE(b.created_utc.empty());
  EXPECT_NE(b.software_version.find("silo "), std::string::npos);
  EXPECT_EQ(b.title, a.title);
  EXPECT_EQ(b.operator_name, a.operator_name);
  EXPECT_EQ(b.notes, a.notes);
  EXPECT_EQ(b.material, a.material);
  EXPECT_EQ(b.fill_protocol, a.fill_protocol);
  EXPECT_DOUBLE_EQ(b.grain_diameter, a.grain_diameter);
  EXPECT_DOUBLE_EQ(b.youngs_modulus, a.youngs_modulus);
  EXPECT_DOUBLE_EQ(b.unit_grain_mass_sem, a.unit_grain_mass_sem);
  EXPECT_DOUBLE_EQ(b.silo_diameter, a.silo_diameter);
  EXPECT_DOUBLE_EQ(b.orifice_diameter, a.orifice_diameter);
  EXPECT_DOUBLE_EQ(b.filling_friction, a.filling_friction);
  EXPECT_TRUE(std::isnan(b.pour_rate));  // not given stays not given
  EXPECT_EQ(b.dem.get_text("engine"), "silo-dem");
  EXPECT_DOUBLE_EQ(*b.dem.get("time_step"), 2e-5);
  EXPECT_EQ(b.dem.quantities.at("time_step").unit, "s");
  EXPECT_EQ(b.extra.get_text("smoothing"), "bartlett width 1 s");
  EXPECT_EQ(b.derived_from, a.derived_from);
  ASSERT_EQ(b.calibrations.size(), 1u);
  EXPECT_EQ(b.calibrations[0].id, "basal-1");
  EXPECT_EQ(b.calibrations[0].channel, "basal_force");
  EXPECT_DOUBLE_EQ(*b.calibrations[0].parameters.get("gain"), 1.5e-6);

  ASSERT_TRUE(out.raw);
  EXPECT_EQ(out.raw->frames(), 5000u);
  EXPECT_EQ(out.raw->time, in.raw->time);
  EXPECT_EQ(out.raw->sequence, in.raw->sequence);
  EXPECT_EQ(out.raw->status, in.raw->status);
  EXPECT_EQ(out.raw->nominal_rate_hz, 1000);
  EXPECT_EQ(out.raw->device, "simulated");
  EXPECT_EQ(out.raw->attributes.get_text("adc"), "ADS1256");
  ASSERT_EQ(out.raw->channels.size(), 2u);
  EXPECT_EQ(out.raw->channels[0].counts, in.raw->channels[0].counts);
  EXPECT_EQ(out.raw->channels[0].values, in.raw->channels[0].values);
  EXPECT_EQ(out.raw->channels[0].unit, "N");
  EXPECT_EQ(out.raw->channels[0].calibration_id, "basal-1");
  EXPECT_TRUE(out.raw->channels[1].values.empty());
  EXPECT_EQ(out.raw->channels[1].counts, in.raw->channels[1].counts);

  ASSERT_TRUE(out.discharge);
  ASSERT_EQ(out.discharge->columns.size(), 3u);
  EXPECT_EQ(out.discharge->columns[1].name, "flow_rate");  // order kept
  EXPECT_EQ(out.discharge->at("flow_rate").unit, "kg/s");
  EXPECT_EQ(out.discharge->at("flow_rate").values, in.discharge->at("flow_rate").values);
  EXPECT_EQ(out.discharge->attributes.get_text("abscissa"), "time");
  EXPECT_DOUBLE_EQ(*out.discharge->attributes.get("weight_of_column"), 12.5);
  ASSERT_TRUE(out.filling);
  EXPECT_EQ(out.filling->at("basal_force").values, (std::vector<double>{10, 18, 24}));
  ASSERT_EQ(out.tables.count("orifice"), 1u);
  EXPECT_EQ(out.tables.at("orifice").at("stress_zz_normalized").values, (std::vector<double>{0.7, 0.6}));

  ASSERT_EQ(out.events.size(), 2u);
  EXPECT_EQ(out.events[0].kind, "sequence_gap");
  EXPECT_EQ(out.events[0].sample_index, 1500);
  EXPECT_EQ(out.events[0].count, 3);
  EXPECT_EQ(out.events[0].detail, "frames 1500-1502 missing");
  EXPECT_TRUE(std::isnan(out.events[1].time));
  EXPECT_EQ(out.events[1].detail.size(), event_detail_length - 1);  // cut, documented

  ASSERT_EQ(out.fields.size(), 1u);
  const auto& fs = out.fields[0];
  EXPECT_EQ(fs.geometry, "rz");
  ASSERT_EQ(fs.axes.size(), 2u);
  EXPECT_EQ(fs.axes[0].name, "z");
  EXPECT_EQ(fs.axes[1].values, (std::vector<double>{0, 0.005}));
  EXPECT_EQ(fs.frame_fill_height, (std::vector<double>{0.5, 0.45}));
  EXPECT_EQ(fs.fields[0].data, in.fields[0].fields[0].data);
  EXPECT_EQ(fs.attributes.get_text("kernel"), "gaussian");

  ASSERT_EQ(out.snapshots.size(), 2u);
  const auto& s = out.snapshots[1];
  EXPECT_EQ(s.step, 50000);
  EXPECT_DOUBLE_EQ(s.fill_height, 0.4);
  EXPECT_EQ(s.id, in.snapshots[1].id);
  EXPECT_EQ(s.position, in.snapshots[1].position);
  EXPECT_EQ(s.angular_velocity, in.snapshots[1].angular_velocity);
  EXPECT_EQ(s.contact_j, in.snapshots[1].contact_j);
  EXPECT_EQ(s.contact_force, in.snapshots[1].contact_force);
  EXPECT_EQ(s.branch_vector, in.snapshots[1].branch_vector);
  EXPECT_EQ(s.contact_overlap, in.snapshots[1].contact_overlap);

  ASSERT_EQ(out.fits.size(), 1u);
  const auto& fit = out.fits[0];
  EXPECT_EQ(fit.termination, silo::results::Termination::converged);
  EXPECT_EQ(fit.iterations, 7);
  EXPECT_DOUBLE_EQ(fit.final_cost, 0.02);
  ASSERT_EQ(fit.parameters.size(), 2u);
  EXPECT_EQ(fit.parameters[0].name, "C");
  EXPECT_DOUBLE_EQ(fit.parameters[0].std_error, 0.01);
  EXPECT_DOUBLE_EQ(fit.parameters[0].upper, 2);
  EXPECT_TRUE(std::isnan(fit.parameters[1].lower));
  EXPECT_TRUE(fit.parameters[1].fixed);
  EXPECT_EQ(fit.correlation, in.fits[0].correlation);
  EXPECT_EQ(fit.residuals.at("residual").values, (std::vector<double>{0.001, -0.001}));
  ASSERT_EQ(fit.tables.size(), 1u);  // a further table of the fit, and not the parameters or residuals
  ASSERT_NE(fit.table("design"), nullptr);
  EXPECT_EQ(fit.table("design")->at("used").values, (std::vector<double>{1, 0, 1}));
  EXPECT_EQ(fit.table("design")->attributes.get_text("note").value_or(""), "one clogged");
  EXPECT_EQ(fit.table("surface"), nullptr);

  auto sum = summarize(p);
  EXPECT_EQ(sum.version_major, format_major);
  EXPECT_EQ(sum.raw_frames, 5000u);
  EXPECT_EQ(sum.discharge_rows, 100u);
  EXPECT_EQ(sum.snapshots, 2u);
  EXPECT_EQ(sum.events, 2u);
  EXPECT_EQ(snapshot_count(p), 2u);
  EXPECT_EQ(read_snapshot(p, 0).step, 25000);
  EXPECT_THROW(read_snapshot(p, 2), FormatError);

  ReadOptions lean;
  lean.raw = lean.snapshots = lean.fields = false;
  results::Run light = read(p, lean);
  EXPECT_FALSE(light.raw);
  EXPECT_TRUE(light.snapshots.empty());
  EXPECT_TRUE(light.discharge);
}

TEST(Results, NoTemporaryFilesRemain) {
  TempDir dir;
  write(dir.path / "a.h5", sample_run());
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path)) ++n;
  EXPECT_EQ(n, 1u);
}

TEST(Results, InvalidTableIsRefusedAndLeavesNoFile) {
  TempDir dir;
  results::Run run = sample_run();
  run.discharge->columns[1].values.pop_back();  // ragged table
  const fs::path p = dir.path / "bad.h5";
  try {
    write(p, run);
    FAIL() << "a ragged table must be refused";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("flow_rate"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(dir.path)) << "no half-written file may remain";
}

TEST(Results, InterruptedWriterLeavesNoFile) {
  TempDir dir;
  const fs::path p = dir.path / "sim.h5";
  {
    Writer w(p);
    w.write_metadata(sample_run().metadata);
    w.append_snapshot(sample_run().snapshots[0]);
    // destroyed without commit, as when the simulation throws or is interrupted
  }
  EXPECT_FALSE(fs::exists(p));
  EXPECT_TRUE(fs::is_empty(dir.path));
}

TEST(Results, WriterKilledMidWayLeavesNoFinalFile) {
  TempDir dir;
  const fs::path p = dir.path / "killed.h5";
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    Writer w(p);
    w.write_metadata(sample_run().metadata);
    ::kill(::getpid(), SIGKILL);
    _exit(0);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_FALSE(fs::exists(p)) << "only a hidden temporary may remain, never the final name";
}

TEST(Results, UnknownMajorVersionIsRejected) {
  TempDir dir;
  const fs::path p = dir.path / "future.h5";
  write(p, sample_run());
  ASSERT_EQ(std::system((std::string(SILO_PYTHON3) + " -c \"import h5py; f = h5py.File('" + p.string() +
                         "', 'r+'); f.attrs['format_version_major'] = 2; f.attrs['format_version'] = '2.0'\"")
                            .c_str()),
            0);
  try {
    read(p);
    FAIL() << "major version 2 must be refused";
  } catch (const FormatError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(p.string()), std::string::npos) << m;
    EXPECT_NE(m.find("version 2.0 is not supported"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << "one line: " << m;
  }
}

TEST(Results, BadFilesGiveOneLineErrorsNamingTheFile) {
  TempDir dir;
  const fs::path good = dir.path / "good.h5";
  write(good, sample_run());

  const fs::path text = dir.path / "notes.h5";
  std::ofstream(text) << "this is not HDF5\n";
  const fs::path empty = dir.path / "empty.h5";
  std::ofstream(empty).close();
  const fs::path truncated = dir.path / "truncated.h5";
  {
    std::ifstream in(good, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  }
  const fs::path foreign = dir.path / "foreign.h5";
  ASSERT_EQ(std::system((std::string(SILO_PYTHON3) + " -c \"import h5py; h5py.File('" + foreign.string() +
                         "', 'w').create_dataset('x', data=[1, 2])\"")
                            .c_str()),
            0);

  for (const auto& [p, why] : std::vector<std::pair<fs::path, std::string>>{{text, "not an HDF5"},
                                                                            {empty, "empty file"},
                                                                            {truncated, ""},
                                                                            {foreign, "not a silo results file"},
                                                                            {dir.path / "missing.h5", "no such file"},
                                                                            {dir.path, "folder"}}) {
    try {
      read(p);
      ADD_FAILURE() << p << " was accepted";
    } catch (const FormatError& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.rfind(p.string(), 0), 0u) << "names the file first: " << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
      if (!why.empty()) {
        EXPECT_NE(m.find(why), std::string::npos) << m;
      }
    }
  }
}

namespace {

// Reads p in a child process and reports how it went: "error: <message>" for a FormatError,
// "accepted", "crash" or "hang" (no answer within 20 s; the child is killed).
std::string read_in_child(const fs::path& p) {
  int fds[2];
  if (pipe(fds) != 0) return "pipe failed";
  pid_t pid = fork();
  if (pid < 0) return "fork failed";
  if (pid == 0) {
    close(fds[0]);
    std::string answer = "accepted";
    try {
      (void)summarize(p);
      (void)read(p);
    } catch (const FormatError& e) {
      answer = std::string("error: ") + e.what();
    }
    (void)!::write(fds[1], answer.data(), answer.size());
    _exit(0);
  }
  close(fds[1]);
  int status = 0;
  bool done = false;
  for (int i = 0; i < 200 && !done; ++i) {
    done = waitpid(pid, &status, WNOHANG) == pid;
    if (!done) usleep(100000);
  }
  if (!done) {
    ::kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    close(fds[0]);
    return "hang";
  }
  std::string answer;
  char buf[512];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) answer.append(buf, static_cast<std::size_t>(n));
  close(fds[0]);
  if (!WIFEXITED(status)) return "crash";
  return answer;
}

// A copy of src with the first global heap collection's first object header changed: its index
// and size set as given (the collection starts with "GCOL", objects follow its 16-byte header).
fs::path with_heap_object(const fs::path& src, const fs::path& dst, std::uint16_t index, std::uint64_t size) {
  std::ifstream in(src, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  const auto at = bytes.find("GCOL\x01", 0, 5);
  EXPECT_NE(at, std::string::npos) << "a results file keeps its text attributes in a global heap";
  if (at == std::string::npos) return dst;
  const std::size_t obj = at + 16;
  bytes[obj] = static_cast<char>(index & 0xff);
  bytes[obj + 1] = static_cast<char>(index >> 8);
  for (int i = 0; i < 8; ++i)
    bytes[obj + 8 + static_cast<std::size_t>(i)] = static_cast<char>((size >> (8 * i)) & 0xff);
  std::ofstream(dst, std::ios::binary) << bytes;
  return dst;
}

}  // namespace

// HDF5 1.10 loops forever on a global heap object of size 0 (tests/fuzz found it: a results file
// with one integer changed). silo's reader checks the heap first and refuses the file.
TEST(Results, DamagedGlobalHeapIsAnErrorNotAHang) {
  TempDir dir;
  const fs::path good = dir.path / "good.h5";
  write(good, sample_run());
  EXPECT_EQ(read_in_child(good), "accepted");

  const auto zero = with_heap_object(good, dir.path / "zero.h5", 0, 0);
  const std::string m = read_in_child(zero);
  EXPECT_EQ(m.rfind("error: " + zero.string() + ": damaged file: global heap collection at byte ", 0), 0u) << m;
  EXPECT_NE(m.find("free-space object of size 0"), std::string::npos) << m;
  EXPECT_EQ(m.find('\n'), std::string::npos) << m;

  const auto huge = with_heap_object(good, dir.path / "huge.h5", 1, std::uint64_t{1} << 40);
  const std::string h = read_in_child(huge);
  EXPECT_EQ(h.rfind("error: " + huge.string() + ": damaged file: ", 0), 0u) << h;
  EXPECT_NE(h.find("more than the collection holds"), std::string::npos) << h;

  // The file the fuzzer found (a recording imported by `silo import`, one size changed to 768).
  const fs::path found = fs::path(SILO_SOURCE_DIR) / "tests/fuzz/corpus/results/regression-global-heap-loop.h5";
  const std::string f = read_in_child(found);
  EXPECT_EQ(f.rfind("error: " + found.string() + ": damaged file: global heap collection at byte 2048", 0), 0u) << f;
}

TEST(Results, UnwritableFolderGivesClearError) {
  TempDir dir;
  EXPECT_THROW(write(dir.path / "no" / "such" / "dir.h5", sample_run()), FormatError);
  if (::geteuid() != 0) {  // root writes anywhere
    fs::permissions(dir.path, fs::perms::owner_read | fs::perms::owner_exec);
    EXPECT_THROW(write(dir.path / "x.h5", sample_run()), FormatError);
    fs::permissions(dir.path, fs::perms::owner_all);
  }
}

TEST(Results, ForeignReaderSeesVersionAndUnitsWithH5dump) {
  TempDir dir;
  const fs::path p = dir.path / "run.h5";
  write(p, sample_run());
  const std::string out = run_command("h5dump -A " + p.string());
  EXPECT_NE(out.find("ATTRIBUTE \"format_version\""), std::string::npos);
  EXPECT_NE(out.find("\"1.0\""), std::string::npos);
  EXPECT_NE(out.find("\"silo-results\""), std::string::npos);
  // Every dataset block must carry a unit attribute.
  std::size_t datasets = 0, pos = 0;
  while ((pos = out.find("DATASET \"", pos)) != std::string::npos) {
    const std::size_t end = out.find("DATASET \"", pos + 1);
    const std::string block = out.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    const std::string name = block.substr(9, block.find('"', 9) - 9);
    EXPECT_NE(block.find("ATTRIBUTE \"unit\""), std::string::npos) << "dataset without unit: " << name;
    ++datasets;
    pos += 1;
  }
  EXPECT_GT(datasets, 50u);
}

TEST(Results, ForeignReaderH5pyFollowsTheSpec) {
  TempDir dir;
  const fs::path p = dir.path / "run.h5";
  write(p, sample_run());
  // What docs/results-format.md promises, checked by an independent reader.
  const std::string script =
      "import h5py, sys\n"
      "f = h5py.File(sys.argv[1], 'r')\n"
      "assert f.attrs['format_name'] == 'silo-results'\n"
      "assert int(f.attrs['format_version_major']) == 1\n"
      "assert f.attrs['source'] == 'simulation'\n"
      "d = f['discharge']\n"
      "assert list(d.attrs['columns']) == ['time', 'flow_rate', 'flow_rate_std']\n"
      "assert d['flow_rate'].attrs['unit'] == 'kg/s'\n"
      "assert abs(d['flow_rate'][0] - 0.1) < 1e-15\n"
      "assert f['metadata/silo_diameter'][()] == 0.144 and f['metadata/silo_diameter'].attrs['unit'] == 'm'\n"
      "assert f['raw/basal_force/counts'].dtype.kind == 'i'\n"
      "assert f['raw/basal_force/value'].attrs['unit'] == 'N'\n"
      "assert f['snapshots/000001/position'].shape == (2, 3)\n"
      "assert list(f['snapshots/000001/contact_j'][:]) == [0, -2]\n"
      "assert f['fields/snapshot_fields/data/packing_fraction'].shape == (2, 3, 2)\n"
      "assert f['events/kind'][0].decode() == 'sequence_gap'\n"
      "assert f['fits/beverloo/parameters/C'].attrs['std_error'] == 0.01\n"
      "def visit(name, obj):\n"
      "    if isinstance(obj, h5py.Dataset): assert 'unit' in obj.attrs, name\n"
      "f.visititems(visit)\n"
      "print('ok')\n";
  const fs::path py = dir.path / "check.py";
  std::ofstream(py) << script;
  EXPECT_EQ(run_command(std::string(SILO_PYTHON3) + " " + py.string() + " " + p.string() + " 2>&1"), "ok\n");
}

// ---- the SWMR stream writer -----------------------------------------------------------------

namespace {
StreamLayout two_cells() {
  StreamLayout l;
  l.nominal_rate_hz = 1000;
  l.device = "test";
  l.channel_names = {"basal_force", "discharged_mass"};
  l.channel_quantities = {"force", "mass"};
  l.channel_units = {"N", "kg"};
  l.calibrated = {true, false};
  l.calibration_ids = {"basal-1", ""};
  l.chunk_frames = 256;
  return l;
}

void append_frames(StreamWriter& w, std::uint32_t first, std::uint32_t n) {
  std::vector<double> t, v;
  std::vector<std::uint32_t> seq;
  std::vector<std::uint8_t> st;
  std::vector<std::int32_t> c;
  for (std::uint32_t i = first; i < first + n; ++i) {
    t.push_back(i * 1e-3);
    seq.push_back(i);
    st.push_back(0);
    c.push_back(static_cast<std::int32_t>(i));
    c.push_back(-static_cast<std::int32_t>(i));
    v.push_back(i * 0.5);
    v.push_back(0);
  }
  w.append(t, seq, st, c, v);
}
}  // namespace

TEST(StreamWriter, ClosedRecordingIsACompleteResultsFile) {
  TempDir dir;
  const fs::path p = dir.path / "rec.h5";
  Metadata md;
  md.material = "peas";
  {
    StreamWriter w(p, md, two_cells());
    append_frames(w, 0, 700);
    w.append_event(Event{0.3, 300, "crc_error", 1, "frame 300: CRC mismatch"});
    w.flush();
    EXPECT_TRUE(fs::exists(partial_path_for(p)));
    // another process reads the growing file while it is being written
    results::Run live = read(partial_path_for(p));
    ASSERT_TRUE(live.raw);
    EXPECT_EQ(live.raw->frames(), 700u);
    append_frames(w, 700, 1300);
    w.close();
  }
  EXPECT_FALSE(fs::exists(partial_path_for(p)));
  results::Run r = read(p);
  EXPECT_EQ(r.metadata.material, "peas");
  ASSERT_TRUE(r.raw);
  ASSERT_EQ(r.raw->frames(), 2000u);
  for (std::uint32_t i = 0; i < 2000; ++i) ASSERT_EQ(r.raw->sequence[i], i);
  EXPECT_EQ(r.raw->channels[0].counts[1999], 1999);
  EXPECT_EQ(r.raw->channels[1].counts[1999], -1999);
  EXPECT_DOUBLE_EQ(r.raw->channels[0].values[1000], 500.0);
  EXPECT_TRUE(r.raw->channels[1].values.empty());
  EXPECT_EQ(r.raw->channels[0].calibration_id, "basal-1");
  ASSERT_EQ(r.events.size(), 1u);
  EXPECT_EQ(r.events[0].kind, "crc_error");
  EXPECT_EQ(run_command("h5dump -a /recording " + p.string() + " | grep -c complete"), "1\n");
}

TEST(StreamWriter, SigkilledWriterKeepsEverythingUpToTheLastFlush) {
  TempDir dir;
  const fs::path p = dir.path / "rec.h5";
  int pipefd[2];
  ASSERT_EQ(pipe(pipefd), 0);
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    close(pipefd[0]);
    StreamWriter w(p, Metadata{}, two_cells());
    append_frames(w, 0, 1500);
    w.flush();
    append_frames(w, 1500, 100);  // never flushed: may be lost
    char c = 'x';
    (void)!::write(pipefd[1], &c, 1);
    for (;;) pause();
  }
  close(pipefd[1]);
  char c;
  ASSERT_EQ(::read(pipefd[0], &c, 1), 1);
  ::kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  ASSERT_FALSE(fs::exists(p));
  ASSERT_TRUE(fs::exists(partial_path_for(p)));
  results::Run r = read(partial_path_for(p));
  ASSERT_TRUE(r.raw);
  ASSERT_GE(r.raw->frames(), 1500u);
  for (std::uint32_t i = 0; i < 1500; ++i) ASSERT_EQ(r.raw->sequence[i], i);
  auto s = summarize(partial_path_for(p));
  EXPECT_TRUE(s.partial);
}

TEST(StreamWriter, RejectsAnInconsistentLayout) {
  TempDir dir;
  StreamLayout l = two_cells();
  l.channel_units.pop_back();
  EXPECT_THROW(StreamWriter(dir.path / "x.h5", Metadata{}, l), ConfigError);
  EXPECT_TRUE(fs::is_empty(dir.path));
}

// libhdf5 1.10 crashes inside the library on some damaged files (tests/fuzz/corpus/results/
// regression-hdf5-*: a heap ID past its collection, an attribute shorter than its type). Every read
// is made in a check process first; these tests drive that check with reads that crash or hang.
TEST(ReadCheck, ACrashInTheCheckProcessIsAOneLineErrorNamingTheFile) {
  const fs::path p = "/some/where/run.h5";
  try {
    results::detail::check_read_in_child(p, [] { raise(SIGSEGV); });
    FAIL() << "a crashing read passed the check";
  } catch (const FormatError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind(p.string() + ": damaged HDF5 file: reading it crashed the HDF5 library", 0), 0u) << m;
    EXPECT_NE(m.find("nothing was read"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
  EXPECT_THROW(results::detail::check_read_in_child(p, [] { std::abort(); }), FormatError);
  // A sanitizer's report ends the process with exit code 1.
  EXPECT_THROW(results::detail::check_read_in_child(p, [] { _exit(1); }), FormatError);
}

TEST(ReadCheck, AReadThatDoesNotFinishIsStoppedAtTheTimeLimit) {
  const auto t0 = std::chrono::steady_clock::now();
  try {
    results::detail::check_read_in_child(
        "hang.h5",
        [] {
          for (;;) pause();
        },
        1);
    FAIL() << "a hanging read passed the check";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("did not finish within 1 s"), std::string::npos) << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
  EXPECT_EQ(results::detail::read_check_seconds(0), 60u);
  EXPECT_EQ(results::detail::read_check_seconds(std::uintmax_t{1} << 30), 160u);
}

TEST(ReadCheck, SilosOwnErrorsComeBackUnchangedAndGoodReadsPass) {
  // silo's own error in the child is the parent's error, same kind and message, without a second read.
  try {
    results::detail::check_read_in_child("x.h5", [] { throw FormatError("x.h5: no /metadata group"); });
    FAIL() << "the child's error was lost";
  } catch (const FormatError& e) {
    EXPECT_STREQ(e.what(), "x.h5: no /metadata group");
  }
  EXPECT_THROW(results::detail::check_read_in_child("x.h5", [] { throw InputError("x.h5: no such file"); }),
               InputError);
  EXPECT_NO_THROW(results::detail::check_read_in_child("x.h5", [] {}));
  // Inside the check process a nested check does nothing (it would fork again for every read).
  EXPECT_NO_THROW(results::detail::check_read_in_child(
      "x.h5", [] { results::detail::check_read_in_child("x.h5", [] { raise(SIGSEGV); }); }));
  // The child's work does not reach the parent: the real read is the parent's own.
  int reads = 0;
  results::detail::check_read_in_child("x.h5", [&] { ++reads; });
  EXPECT_EQ(reads, 0);
}

namespace {
std::string file_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}
}  // namespace

// silo writes the HDF5 1.8 file format, whose superblock and object headers carry checksums, and
// keeps small datasets in the object headers: flipping any byte of a header is an error on reading.
TEST(Results, DamageInAnyObjectHeaderIsAnError) {
  TempDir dir;
  const fs::path good = dir.path / "good.h5";
  write(good, sample_run());
  const std::string bytes = file_bytes(good);
  ASSERT_EQ(bytes.compare(0, 8, "\x89HDF\r\n\x1a\n"), 0);
  EXPECT_GE(static_cast<int>(bytes[8]), 2) << "superblock version (0 has no checksum)";
  std::size_t headers = 0;
  for (std::size_t at = bytes.find("OHDR"); at != std::string::npos; at = bytes.find("OHDR", at + 4)) {
    ++headers;
    // A byte inside the header's messages (past the prefix: signature, version, flags, size).
    std::string damaged = bytes;
    damaged[at + 24] = static_cast<char>(damaged[at + 24] ^ 0x5a);
    const fs::path bad = dir.path / ("bad_" + std::to_string(headers) + ".h5");
    std::ofstream(bad, std::ios::binary) << damaged;
    EXPECT_THROW((void)read(bad), FormatError) << "header at byte " << at;
  }
  EXPECT_GE(headers, 10u) << "every group and dataset has a v2 object header";
}

// Files of the HDF5 1.0 format (written by silo before it checksummed, or by other tools) are
// still read, through the same check process.
TEST(Results, FilesWithoutChecksumsAreStillRead) {
  const fs::path old = fs::path(SILO_SOURCE_DIR) / "data_samples/recordings/soft_1.h5";
  ASSERT_EQ(file_bytes(old)[8], 0) << "this sample is of the 1.0 format";
  const auto run = read(old);
  ASSERT_TRUE(run.raw.has_value());
  EXPECT_EQ(summarize(old).raw_frames, run.raw->time.size());
  EXPECT_GT(run.raw->time.size(), 1000u);
}

// A results file with one size changed (the fuzzer's find) made HDF5 touch 4.2 GB and take 13 s
// before failing. The check process's address-space limit makes it fail at once (not under the
// sanitizers, which reserve terabytes of address space and so get no limit).
TEST(Results, ADamagedSizeFailsFastInsteadOfTakingGigabytes) {
  const fs::path bad = fs::path(SILO_SOURCE_DIR) / "tests/fuzz/corpus/results/regression-hdf5-huge-size.h5";
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_THROW((void)read(bad), FormatError);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
#if !defined(__SANITIZE_ADDRESS__)
  EXPECT_LT(seconds, 3.0);
#endif
  std::printf("read of the damaged file refused after %.2f s\n", seconds);
}

TEST(ReadCheck, TheFuzzTargetsModeRepeatsFailedReadsInTheParent) {
  results::detail::set_repeat_failed_reads(true);
  EXPECT_NO_THROW(results::detail::check_read_in_child("x.h5", [] { throw FormatError("x.h5: no /metadata group"); }));
  EXPECT_THROW(results::detail::check_read_in_child("x.h5", [] { raise(SIGSEGV); }), FormatError);
  results::detail::set_repeat_failed_reads(false);
  EXPECT_THROW(results::detail::check_read_in_child("x.h5", [] { throw FormatError("x.h5: no /metadata group"); }),
               FormatError);
}

TEST(Results, FitTerminationIsAVocabulary) {
  namespace sr = silo::results;
  for (auto t : {sr::Termination::converged, sr::Termination::no_convergence, sr::Termination::failure})
    EXPECT_EQ(sr::termination_from_string(sr::to_string(t)), t);
  EXPECT_EQ(sr::to_string(sr::Termination::no_convergence), "no_convergence");
  EXPECT_THROW(sr::termination_from_string("Converged"), silo::FormatError);
}
