// silo cg end to end on a synthetic run: fields, orifice table, K fit, VTK, and one-line errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numbers>

#include "silo/core/results.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using silo::results::Snapshot;

namespace {

constexpr double d = 0.004, rho_p = 1000, g = 9.81;

// Columns of a simple cubic lattice in a silo of radius 5 d. Columns outside the orifice (D = 3 d) rest
// on the plate with hydrostatic chain forces; those above it carry a load that peaks kL layers above
// the orifice and falls towards it (an arch), so p(z) on the axis has its maximum at about kL d.
Snapshot column(int nz, int kL, double t) {
  Snapshot s;
  s.time = t;
  s.fill_height = nz * d;
  const double m = rho_p * std::numbers::pi / 6 * d * d * d;
  for (int i = -5; i <= 5; ++i)
    for (int j = -5; j <= 5; ++j) {
      if (std::hypot(i, j) > 4.5) continue;
      const bool over_orifice = std::hypot(i, j) * d < 1.5 * d;
      const auto first = static_cast<std::int64_t>(s.radius.size());
      for (int k = 0; k < nz; ++k) {
        s.id.push_back(s.id.size());
        s.position.insert(s.position.end(), {i * d, j * d, (k + 0.5) * d});
        s.velocity.insert(s.velocity.end(), {0, 0, over_orifice ? -0.05 : -0.01});
        s.radius.push_back(d / 2);
        s.mass.push_back(m);
      }
      auto contact = [&](std::int64_t a, std::int64_t b, double fz, double bz) {
        s.contact_i.push_back(a);
        s.contact_j.push_back(b);
        s.contact_force.insert(s.contact_force.end(), {0, 0, fz});
        s.branch_vector.insert(s.branch_vector.end(), {0, 0, bz});
      };
      if (!over_orifice) contact(first, -1, nz * m * g, d / 2);
      for (int k = 1; k < nz; ++k) {
        double f = (nz - k) * m * g;
        if (over_orifice && k < kL) f = (nz - kL) * m * g * k / kL;
        contact(first + k, first + k - 1, f, d);
      }
    }
  return s;
}

}  // namespace

TEST(CgCli, CoarseGrainsARunAndFitsK) {
  TempDir tmp;
  silo::results::Run run;
  run.metadata.source = silo::results::Source::simulation;
  run.metadata.run_id = "synthetic-1";
  run.metadata.grain_diameter = d;
  run.metadata.particle_density = rho_p;
  run.metadata.orifice_diameter = 3 * d;
  run.metadata.silo_diameter = 10 * d;
  silo::results::Table dis;
  std::vector<double> t, q, h;
  for (int k = 0; k <= 40; ++k) {
    t.push_back(0.1 * k);
    q.push_back(0.02 - 0.0003 * k);
    h.push_back((40 - k) * d);
  }
  dis.set("time", "s", t);
  dis.set("flow_rate", "kg/s", q);
  dis.set("fill_height", "m", h);
  run.discharge = dis;
  for (int k = 0; k < 5; ++k) run.snapshots.push_back(column(40 - 3 * k, 6, 0.3 * k));
  const fs::path in = tmp.path / "run.h5", out = tmp.path / "cg.h5", vtk = tmp.path / "vtk";
  silo::results::write(in, run);

  int code = -1;
  const std::string log = run_command(
      std::string(SILO_CLI) + " cg " + in.string() + " -o " + out.string() + " --vtk " + vtk.string() + " 2>&1", &code);
  ASSERT_EQ(code, 0) << log;
  if (std::getenv("CG_VERBOSE")) std::printf("%s", log.c_str());
  EXPECT_NE(log.find("K(D) ="), std::string::npos) << log;
  const auto res = silo::results::read(out);
  ASSERT_EQ(res.fields.size(), 1u);
  const auto& fsets = res.fields[0];
  EXPECT_EQ(fsets.geometry, "rz");
  EXPECT_EQ(fsets.frames(), 5u);
  EXPECT_EQ(*fsets.attributes.get_text("stress_sign_convention"), "compression_positive");
  ASSERT_EQ(res.metadata.derived_from.size(), 1u);
  EXPECT_NE(res.metadata.derived_from[0].find("synthetic-1"), std::string::npos);
  ASSERT_TRUE(res.discharge.has_value());
  ASSERT_EQ(res.tables.count("orifice"), 1u);
  const auto& o = res.tables.at("orifice");
  ASSERT_EQ(o.rows(), 5u);
  for (double L : o.at("pressure_max_height").values) {
    EXPECT_GT(L, 3 * d);
    EXPECT_LT(L, 9 * d);
  }
  for (double g_ : o.at("pressure_gradient").values) EXPECT_GT(g_, 0);
  ASSERT_EQ(res.fits.size(), 1u);
  EXPECT_EQ(res.fits[0].name, "flow_rate_model");
  EXPECT_EQ(res.fits[0].termination, silo::results::Termination::converged);
  EXPECT_GT(res.fits[0].parameters.at(0).value, 0);
  EXPECT_TRUE(fs::exists(vtk / "fields_0004.vtk"));
  EXPECT_TRUE(fs::exists(vtk / "particles_0000.vtk"));

  // A file without snapshots: a one-line error, exit 1, no output.
  silo::results::Run empty;
  empty.metadata.run_id = "empty";
  const fs::path none = tmp.path / "none.h5", out2 = tmp.path / "cg2.h5";
  silo::results::write(none, empty);
  const std::string err =
      run_command(std::string(SILO_CLI) + " cg " + none.string() + " -o " + out2.string() + " 2>&1", &code);
  EXPECT_EQ(code, 1);
  if (std::getenv("CG_VERBOSE")) std::printf("%s", err.c_str());
  EXPECT_EQ(err.rfind("silo: error: ", 0), 0u) << err;
  EXPECT_NE(err.find("no snapshots"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out2));
  // A height window needs its size.
  run_command(std::string(SILO_CLI) + " cg " + in.string() + " -o " + out2.string() + " --window height 2>&1", &code);
  EXPECT_EQ(code, 1);

  // Two runs averaged in height windows: source average, both cited.
  run.metadata.run_id = "synthetic-2";
  const fs::path in2 = tmp.path / "run2.h5", avg = tmp.path / "avg.h5";
  silo::results::write(in2, run);
  run_command(std::string(SILO_CLI) + " cg " + in.string() + " " + in2.string() + " -o " + avg.string() +
                  " --window height --window-size 0.024 --no-orifice 2>&1",
              &code);
  ASSERT_EQ(code, 0);
  const auto a = silo::results::read(avg);
  EXPECT_EQ(a.metadata.source, silo::results::Source::average);
  EXPECT_EQ(a.metadata.derived_from.size(), 2u);
  ASSERT_EQ(a.fields.size(), 1u);
  EXPECT_EQ(a.fields[0].frames(), 3u);  // h = 0.16, 0.148 | 0.136, 0.124 | 0.112 in windows of 0.024 m
  EXPECT_EQ(a.tables.count("orifice"), 0u);
  // Runs of different orifice sizes are not averaged.
  run.metadata.orifice_diameter = 4 * d;
  silo::results::write(in2, run);
  const std::string e2 = run_command(std::string(SILO_CLI) + " cg " + in.string() + " " + in2.string() + " -o " +
                                         (tmp.path / "x.h5").string() + " 2>&1",
                                     &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(e2.find("differs"), std::string::npos) << e2;
}

namespace {

// What a DEM run leaves after its flow stopped: grains heaped at the side wall (|i, j| > 3.5 d), none
// over the orifice, with the mid-column "height" the 8-bin estimate reads for such a heap.
Snapshot remnant(double t, double fill_height) {
  Snapshot s;
  s.time = t;
  s.fill_height = fill_height;
  const double m = rho_p * std::numbers::pi / 6 * d * d * d;
  for (int i = -5; i <= 5; ++i)
    for (int j = -5; j <= 5; ++j) {
      if (std::hypot(i, j) > 4.5 || std::hypot(i, j) < 3.5) continue;
      for (int k = 0; k < 3; ++k) {
        s.id.push_back(s.id.size());
        s.position.insert(s.position.end(), {i * d, j * d, (k + 0.5) * d});
        s.velocity.insert(s.velocity.end(), {0, 0, 0});
        s.radius.push_back(d / 2);
        s.mass.push_back(m);
      }
    }
  return s;
}

// A run with snapshots and a /discharge table every 0.1 s up to t_end: h(t) and Q(t).
template <typename H, typename Q>
silo::results::Run synthetic_run(const std::string& id, double t_end, H h, Q q) {
  silo::results::Run run;
  run.metadata.source = silo::results::Source::simulation;
  run.metadata.run_id = id;
  run.metadata.grain_diameter = d;
  run.metadata.particle_density = rho_p;
  run.metadata.orifice_diameter = 3 * d;
  run.metadata.silo_diameter = 10 * d;
  std::vector<double> t, hs, qs;
  for (int k = 0; k * 0.1 <= t_end + 1e-9; ++k) {
    t.push_back(0.1 * k);
    hs.push_back(h(0.1 * k));
    qs.push_back(q(0.1 * k));
  }
  silo::results::Table dis;
  dis.set("time", "s", t);
  dis.set("flow_rate", "kg/s", qs);
  dis.set("fill_height", "m", hs);
  run.discharge = dis;
  return run;
}

}  // namespace

// The D/d = 6.5 window of bench/cg_silo.sh at h = 1.47 D_silo: after a run's flow stopped, the grains
// left at the wall keep an 8-bin height of a column in mid-discharge, and a crater lifts the height
// during the flow; those snapshots landed in the windows of a full column (phi(0) = 0.14 there).
// Height windows now take each snapshot's height as its run's lowest so far and none after the flow.
TEST(CgCli, HeightWindowsLeaveOutSnapshotsAfterTheFlowStopped) {
  TempDir tmp;
  // Drains h = 0.16 - 0.04 t with Q = 0.1 h until t = 1 s, then stops; the remnant reads h = 0.15.
  auto run = synthetic_run(
      "remnant", 3.0, [](double t) { return t <= 1.0 + 1e-9 ? 0.16 - 0.04 * t : 0.15; },
      [](double t) { return t <= 1.0 + 1e-9 ? 0.1 * (0.16 - 0.04 * t) : 0.0; });
  for (int k = 0; k < 4; ++k) run.snapshots.push_back(column(40 - 3 * k, 6, 0.3 * k));  // h = 0.16 .. 0.124
  Snapshot crater = column(30, 6, 0.95);
  crater.fill_height = 0.146;  // rose again during the flow: held at 0.124
  run.snapshots.push_back(crater);
  run.snapshots.push_back(remnant(2.0, 0.15));
  run.snapshots.push_back(remnant(2.5, 0.147));
  const fs::path in = tmp.path / "run.h5", out = tmp.path / "cg.h5";
  silo::results::write(in, run);
  int code = -1;
  const std::string log = run_command(std::string(SILO_CLI) + " cg " + in.string() + " -o " + out.string() +
                                          " --window height --window-size 0.024 2>&1",
                                      &code);
  ASSERT_EQ(code, 0) << log;
  EXPECT_NE(log.find("2 snapshot(s) after the flow stopped"), std::string::npos) << log;
  EXPECT_NE(log.find("1 held"), std::string::npos) << log;
  const auto res = silo::results::read(out);
  ASSERT_EQ(res.fields.size(), 1u);
  const auto& f = res.fields[0];
  ASSERT_EQ(f.frames(), 2u);  // [0.144, 0.168): t = 0, 0.3; [0.12, 0.144): t = 0.6, 0.9, 0.95
  EXPECT_NEAR(f.frame_time[0], 0.15, 1e-12);
  EXPECT_NEAR(f.frame_fill_height[0], 0.154, 1e-12);
  EXPECT_NEAR(f.frame_time[1], (0.6 + 0.9 + 0.95) / 3, 1e-12);
  EXPECT_NEAR(f.frame_fill_height[1], (0.136 + 0.124 + 0.124) / 3, 1e-12);
  const auto& o = res.tables.at("orifice");
  ASSERT_EQ(o.rows(), 2u);
  // The grains over the orifice of the full column, not half of them (remnant frames have none).
  const auto& phi0 = o.at("packing_fraction_orifice").values;
  EXPECT_GT(phi0[0], 0.8 * phi0[1]);
  EXPECT_NEAR(o.at("flow_rate").values[0], 0.1 * 0.154, 1e-9);
}

// Height windows averaged over runs that reach a height at different times: Q of each run at the
// window's height. Run A drains in 1 s and stops, run B drains three times slower; at h = 0.136 m the
// window's mean time (1.2 s) lies after A stopped, where the old lookup at the mean time read Q_A = 0
// (mean 0.0036 kg/s instead of 0.0102 kg/s).
TEST(CgCli, HeightWindowsOfSeveralRunsReadEachRunsQAtTheHeight) {
  TempDir tmp;
  auto a = synthetic_run(
      "fast", 3.0, [](double t) { return t <= 1.0 + 1e-9 ? 0.16 - 0.04 * t : 0.12; },
      [](double t) { return t <= 1.0 + 1e-9 ? 0.1 * (0.16 - 0.04 * t) : 0.0; });
  auto b = synthetic_run(
      "slow", 3.0, [](double t) { return 0.16 - 0.04 / 3 * t; }, [](double t) { return 0.05 * (0.16 - 0.04 / 3 * t); });
  for (int k = 0; k < 3; ++k) {
    a.snapshots.push_back(column(40 - 3 * k, 6, 0.3 * k));  // h = 0.16, 0.148, 0.136 at 0, 0.3, 0.6 s
    b.snapshots.push_back(column(40 - 3 * k, 6, 0.9 * k));  // the same heights at 0, 0.9, 1.8 s
  }
  const fs::path ina = tmp.path / "a.h5", inb = tmp.path / "b.h5", out = tmp.path / "cg.h5";
  silo::results::write(ina, a);
  silo::results::write(inb, b);
  int code = -1;
  const std::string log = run_command(std::string(SILO_CLI) + " cg " + ina.string() + " " + inb.string() + " -o " +
                                          out.string() + " --window height --window-size 0.024 2>&1",
                                      &code);
  ASSERT_EQ(code, 0) << log;
  const auto res = silo::results::read(out);
  const auto& o = res.tables.at("orifice");
  ASSERT_EQ(o.rows(), 2u);
  const auto& h = o.at("fill_height").values;
  EXPECT_NEAR(h[0], 0.154, 1e-12);
  EXPECT_NEAR(h[1], 0.136, 1e-12);
  EXPECT_NEAR(o.at("time").values[1], 1.2, 1e-12);
  // Q = (0.1 h + 0.05 h) / 2 at the window's height; its standard error over the two runs |Q_A - Q_B| / 2.
  const auto& q = o.at("flow_rate").values;
  EXPECT_NEAR(q[0], 0.075 * 0.154, 1e-9);
  EXPECT_NEAR(q[1], 0.075 * 0.136, 1e-9);
  ASSERT_TRUE(o.has("flow_rate_err"));
  EXPECT_NEAR(o.at("flow_rate_err").values[1], 0.025 * 0.136, 1e-9);
}
