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
  const std::string log = run_command(std::string(SILO_CLI) + " cg " + in.string() + " -o " + out.string() +
                                          " --vtk " + vtk.string() + " 2>&1",
                                      &code);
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
  EXPECT_EQ(res.fits[0].termination, "converged");
  EXPECT_GT(res.fits[0].parameters.at(0).value, 0);
  EXPECT_TRUE(fs::exists(vtk / "fields_0004.vtk"));
  EXPECT_TRUE(fs::exists(vtk / "particles_0000.vtk"));

  // A file without snapshots: a one-line error, exit 1, no output.
  silo::results::Run empty;
  empty.metadata.run_id = "empty";
  const fs::path none = tmp.path / "none.h5", out2 = tmp.path / "cg2.h5";
  silo::results::write(none, empty);
  const std::string err = run_command(std::string(SILO_CLI) + " cg " + none.string() + " -o " + out2.string() + " 2>&1", &code);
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
