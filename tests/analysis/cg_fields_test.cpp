// Coarse-grained fields on packings with known answers (docs/coarse-graining.md, "Tests").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <random>

#include "silo/analysis/cg/coarse_grain.hpp"
#include "silo/core/error.hpp"

namespace cg = silo::analysis::cg;
using silo::results::Snapshot;
using std::numbers::pi;

namespace {

constexpr double d = 0.004;  // grain diameter (m)
constexpr double rho_p = 1000;
const double m = rho_p * pi / 6 * d * d * d;

void add_particle(Snapshot& s, double x, double y, double z, double vx = 0, double vy = 0, double vz = 0) {
  s.id.push_back(s.id.size());
  s.position.insert(s.position.end(), {x, y, z});
  s.velocity.insert(s.velocity.end(), {vx, vy, vz});
  s.angular_velocity.insert(s.angular_velocity.end(), {0, 0, 0});
  s.radius.push_back(d / 2);
  s.mass.push_back(m);
}

void add_contact(Snapshot& s, std::int64_t i, std::int64_t j, std::array<double, 3> f, std::array<double, 3> b) {
  s.contact_i.push_back(i);
  s.contact_j.push_back(j);
  s.contact_force.insert(s.contact_force.end(), f.begin(), f.end());
  s.branch_vector.insert(s.branch_vector.end(), b.begin(), b.end());
  const double* p = &s.position[3 * static_cast<std::size_t>(i)];
  s.contact_point.insert(s.contact_point.end(), {p[0] - b[0] / 2, p[1] - b[1] / 2, p[2] - b[2] / 2});
  s.contact_overlap.push_back(0);
}

// Simple cubic lattice of spacing a = d: columns at (i a, j a) inside radius rc, layers k = 0..nz-1 at
// z = (k + 1/2) a. Frictionless and static under gravity: the contact below grain k carries the weight
// of the grains above it (and of k), the bottom one rests on the plate (wall 0).
Snapshot static_column(double rc, int nz, double g) {
  Snapshot s;
  const double a = d;
  const int n = static_cast<int>(rc / a) + 1;
  for (int i = -n; i <= n; ++i)
    for (int j = -n; j <= n; ++j) {
      if (std::hypot(i * a, j * a) > rc) continue;
      const auto first = static_cast<std::int64_t>(s.particles());
      for (int k = 0; k < nz; ++k) add_particle(s, i * a, j * a, (k + 0.5) * a);
      add_contact(s, first, -1, {0, 0, nz * m * g}, {0, 0, a / 2});
      for (int k = 1; k < nz; ++k) add_contact(s, first + k, first + k - 1, {0, 0, (nz - k) * m * g}, {0, 0, a});
    }
  return s;
}

const silo::results::Field& field(const silo::results::FieldSet& fs, const std::string& name) {
  const auto* f = fs.find(name);
  EXPECT_NE(f, nullptr) << name;
  return *f;
}

cg::CgSettings settings_for(const Snapshot& s, cg::Geometry geom, double r_max, double z_min, double z_max,
                            double spacing = d / 4, double width = silo::not_given, double cutoff = silo::not_given) {
  cg::CgOptions o;
  o.width = width;
  o.cutoff = cutoff;
  o.geometry = geom;
  o.r_max = r_max;
  o.z_min = z_min;
  o.z_max = z_max;
  o.spacing = spacing;
  return cg::resolve(o, s);
}

silo::results::FieldSet fields_of(const Snapshot& s, const cg::CgSettings& st) {
  const cg::CoarseGrainer grainer(st);
  return cg::make_field_set(st, {grainer.accumulate(s)});
}

}  // namespace

TEST(CgFields, DefaultsFollowTheGrains) {
  Snapshot s;
  add_particle(s, 0, 0, 0.01);
  add_particle(s, 0.01, 0, 0.02);
  const cg::CgSettings st = cg::resolve({}, s);
  EXPECT_DOUBLE_EQ(st.width, d / 2);
  EXPECT_DOUBLE_EQ(st.cutoff, 1.5 * d);
  EXPECT_DOUBLE_EQ(st.spacing, d / 4);
  EXPECT_NEAR(st.particle_density, rho_p, 1e-9);
  EXPECT_NEAR(st.grid.r.back(), 0.01 + d / 2, d / 4);
  EXPECT_NEAR(st.grid.z.front(), 0.01 - d / 2, 1e-12);
  cg::CgOptions bad;
  bad.width = -1;
  EXPECT_THROW(cg::resolve(bad, s), silo::ConfigError);
}

// The integral of rho over a box far from the walls equals the mass inside. The box faces lie midway
// between lattice planes and span whole lattice periods, so the kernel's spill-over in and out cancels.
// The node sum is a quadrature of rho: with the cutoff at 5 w the kernel has no visible jump and the
// sum is spectrally accurate (at 3 w the jump of 1.1 % of the peak costs ~1e-3 at spacing d/8).
TEST(CgFields, DensityIntegratesToTheMassInABox) {
  Snapshot s;
  for (int i = -6; i <= 6; ++i)
    for (int j = -6; j <= 6; ++j)
      for (int k = 0; k < 12; ++k) add_particle(s, i * d, j * d, (k + 0.5) * d);
  const cg::CgSettings st = settings_for(s, cg::Geometry::xyz, 6.5 * d, 0, 12 * d, d / 4, d / 2, 2.5 * d);
  const auto fs = fields_of(s, st);
  const auto& rho = field(fs, "density").data;
  // Box [-2.5d, 2.5d]^2 x [3d, 9d]: 5 x 5 x 6 grains. Node sum with half weights on the faces.
  const auto& g = st.grid;
  double mass = 0;
  auto weight = [](double v, double lo, double hi) {
    const double tol = 1e-9 * d;
    if (v < lo - tol || v > hi + tol) return 0.0;
    return (std::abs(v - lo) < tol || std::abs(v - hi) < tol) ? 0.5 : 1.0;
  };
  const double h = st.spacing;
  for (std::size_t iz = 0; iz < g.z.size(); ++iz)
    for (std::size_t iy = 0; iy < g.y.size(); ++iy)
      for (std::size_t ix = 0; ix < g.x.size(); ++ix) {
        const double wgt =
            weight(g.x[ix], -2.5 * d, 2.5 * d) * weight(g.y[iy], -2.5 * d, 2.5 * d) * weight(g.z[iz], 3 * d, 9 * d);
        if (wgt > 0) mass += wgt * h * h * h * rho[(iz * g.y.size() + iy) * g.x.size() + ix];
      }
  EXPECT_NEAR(mass / (150 * m), 1.0, 1e-4);
}

// In rz the total mass of a random gas, integrated with the volume element 2 pi R dR dZ.
TEST(CgFields, RingFieldsConserveMass) {
  Snapshot s;
  std::mt19937 gen(5);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 3000; ++i) {
    const double r = 5 * d * std::sqrt(u(gen)), th = 2 * pi * u(gen);
    add_particle(s, r * std::cos(th), r * std::sin(th), 10 * d * u(gen));
  }
  const cg::CgSettings st = settings_for(s, cg::Geometry::rz, 7 * d, -2 * d, 12 * d, d / 8);
  const auto fs = fields_of(s, st);
  const auto& rho = field(fs, "density").data;
  const double h = st.spacing;
  double mass = 0;
  for (std::size_t iz = 0; iz < st.grid.z.size(); ++iz)
    for (std::size_t ir = 0; ir < st.grid.r.size(); ++ir) {
      const double R = st.grid.r[ir];
      // Annulus [R - h/2, R + h/2] (the axis node: the disk of radius h/2).
      const double area = pi * (std::pow(R + h / 2, 2) - std::pow(std::max(R - h / 2, 0.0), 2));
      mass += area * h * rho[iz * st.grid.r.size() + ir];
    }
  EXPECT_NEAR(mass / (3000 * m), 1.0, 1e-3);
}

// With conserve_source_mass, a single grain near the axis keeps its mass exactly (the default
// normalisation at the field ring loses up to ~2 % for such an isolated grain).
TEST(CgFields, SourceNormalisationConservesAnIsolatedGrain) {
  for (double rho0 : {0.0, 0.3 * d, 1.0 * d, 4.0 * d}) {
    Snapshot s;
    add_particle(s, rho0, 0, 0);
    cg::CgOptions o;
    o.r_max = 7 * d;
    o.z_min = -3 * d;
    o.z_max = 3 * d;
    o.spacing = d / 16;
    o.conserve_source_mass = true;
    const cg::CgSettings st = cg::resolve(o, s);
    const auto fs = fields_of(s, st);
    const auto& rho = field(fs, "density").data;
    const double h = st.spacing;
    double mass = 0;
    for (std::size_t iz = 0; iz < st.grid.z.size(); ++iz)
      for (std::size_t ir = 0; ir < st.grid.r.size(); ++ir) {
        const double R = st.grid.r[ir];
        mass +=
            pi * (std::pow(R + h / 2, 2) - std::pow(std::max(R - h / 2, 0.0), 2)) * h * rho[iz * st.grid.r.size() + ir];
      }
    EXPECT_NEAR(mass / m, 1.0, 3e-3) << "rho0 = " << rho0;
  }
}

TEST(CgFields, UniformVelocityIsRecoveredExactly) {
  Snapshot s;
  std::mt19937 gen(11);
  std::uniform_real_distribution<double> u(-4 * d, 4 * d);
  for (int i = 0; i < 800; ++i) add_particle(s, u(gen), u(gen), 4 * d + u(gen), 0.1, -0.2, 0.3);
  {
    const cg::CgSettings st = settings_for(s, cg::Geometry::xyz, 5 * d, 0, 8 * d, d / 2);
    const auto fs = fields_of(s, st);
    const auto& phi = field(fs, "packing_fraction").data;
    std::size_t checked = 0;
    for (std::size_t k = 0; k < phi.size(); ++k) {
      if (!(phi[k] > 1e-3)) continue;
      ++checked;
      EXPECT_NEAR(field(fs, "velocity_x").data[k], 0.1, 1e-12);
      EXPECT_NEAR(field(fs, "velocity_y").data[k], -0.2, 1e-12);
      EXPECT_NEAR(field(fs, "velocity_z").data[k], 0.3, 1e-12);
      EXPECT_NEAR(field(fs, "kinetic_stress_xx").data[k], 0.0, 1e-12 * field(fs, "density").data[k]);
    }
    EXPECT_GT(checked, 1000u);
  }
  // rz: an axial velocity gives V_z exactly and V_r = V_theta = 0.
  for (std::size_t i = 0; i < s.particles(); ++i) s.velocity[3 * i] = s.velocity[3 * i + 1] = 0;
  const cg::CgSettings st = settings_for(s, cg::Geometry::rz, 5 * d, 0, 8 * d);
  const auto fs = fields_of(s, st);
  const auto& phi = field(fs, "packing_fraction").data;
  for (std::size_t k = 0; k < phi.size(); ++k) {
    if (!(phi[k] > 1e-3)) {
      EXPECT_TRUE(std::isnan(field(fs, "velocity_z").data[k]));
      continue;
    }
    EXPECT_NEAR(field(fs, "velocity_z").data[k], 0.3, 1e-12);
    EXPECT_EQ(field(fs, "velocity_r").data[k], 0.0);
    EXPECT_NEAR(field(fs, "kinetic_stress_zz").data[k], 0.0, 1e-11 * field(fs, "density").data[k]);
  }
}

// Static frictionless column: sigma_zz = rho_b g (h - z), rho_b = m / a^3, away from top, plate and wall.
// A simple cubic lattice modulates the fields with amplitude ~ 2 exp(-2 pi^2 w^2 / a^2) per direction
// (3-5 % on the axis for w = d/2, which a random packing does not have); w = 0.75 d makes it 1e-5.
TEST(CgFields, StaticColumnRecoversHydrostaticStress) {
  const double g = 9.81;
  const int nz = 30;
  const double rc = 6 * d, top = nz * d, rho_b = m / (d * d * d);
  const Snapshot s = static_column(rc, nz, g);
  const cg::CgSettings st = settings_for(s, cg::Geometry::rz, rc + d, 0, top, d / 4, 0.75 * d);
  const auto fs = fields_of(s, st);
  const auto& szz = field(fs, "stress_zz").data;
  const auto& srr = field(fs, "stress_rr").data;
  const auto& p = field(fs, "pressure").data;
  const auto& phi = field(fs, "packing_fraction").data;
  const std::size_t nr = st.grid.r.size();
  double worst = 0, worst_phi = 0;
  for (std::size_t iz = 0; iz < st.grid.z.size(); ++iz) {
    const double z = st.grid.z[iz];
    if (z < 3 * d || z > top - 5 * d) continue;
    for (std::size_t ir = 0; ir < nr; ++ir) {
      if (st.grid.r[ir] > rc - 2.5 * d) continue;
      const std::size_t k = iz * nr + ir;
      const double expect = rho_b * g * (top - z);
      worst = std::max(worst, std::abs(szz[k] / expect - 1));
      EXPECT_NEAR(srr[k], 0.0, 1e-9 * expect);
      EXPECT_NEAR(p[k], szz[k] / 3, 1e-9 * expect);
      worst_phi = std::max(worst_phi, std::abs(phi[k] / (pi / 6) - 1));
    }
  }
  EXPECT_LT(worst, 0.03) << "sigma_zz relative error";
  if (std::getenv("CG_VERBOSE")) std::printf("column rz: sigma_zz worst %.2e, phi worst %.2e\n", worst, worst_phi);
  EXPECT_LT(worst_phi, 0.03) << "packing fraction relative error";
  EXPECT_EQ(*fs.attributes.get_text("stress_sign_convention"), "compression_positive");
}

TEST(CgFields, StaticColumnInCartesianGeometry) {
  const double g = 9.81;
  const int nz = 14;
  const double rc = 3.5 * d, top = nz * d, rho_b = m / (d * d * d);
  const Snapshot s = static_column(rc, nz, g);
  const cg::CgSettings st = settings_for(s, cg::Geometry::xyz, rc, 0, top, d / 4, 0.75 * d);
  const auto fs = fields_of(s, st);
  const auto& szz = field(fs, "stress_zz").data;
  const auto& sxz = field(fs, "stress_xz").data;
  const auto& g_ = st.grid;
  double worst = 0;
  for (std::size_t iz = 0; iz < g_.z.size(); ++iz) {
    const double z = g_.z[iz];
    if (z < 3 * d || z > top - 4 * d) continue;
    for (std::size_t iy = 0; iy < g_.y.size(); ++iy)
      for (std::size_t ix = 0; ix < g_.x.size(); ++ix) {
        if (std::hypot(g_.x[ix], g_.y[iy]) > rc - 2.5 * d) continue;
        const std::size_t k = (iz * g_.y.size() + iy) * g_.x.size() + ix;
        const double expect = rho_b * g * (top - z);
        worst = std::max(worst, std::abs(szz[k] / expect - 1));
        EXPECT_EQ(sxz[k], 0.0);
      }
  }
  EXPECT_LT(worst, 0.03);
  if (std::getenv("CG_VERBOSE")) std::printf("column xyz: sigma_zz worst %.2e\n", worst);
}

// Isotropic compression of a simple cubic lattice: bonds along x, y, z with repulsive force F give
// sigma_aa = F / a^2 in every direction, so sigma_rr = sigma_tt = sigma_zz = p = F / a^2 in rz.
TEST(CgFields, IsotropicLatticeStressInRingGeometry) {
  Snapshot s;
  const int n = 8, nz = 12;
  const double F = 0.05;
  std::map<std::array<int, 3>, std::int64_t> index;
  for (int i = -n; i <= n; ++i)
    for (int j = -n; j <= n; ++j)
      for (int k = 0; k < nz; ++k) {
        index[{i, j, k}] = static_cast<std::int64_t>(s.particles());
        add_particle(s, i * d, j * d, k * d);
      }
  for (const auto& [ijk, a] : index) {
    const std::array<int, 3> nb[3] = {
        {ijk[0] - 1, ijk[1], ijk[2]}, {ijk[0], ijk[1] - 1, ijk[2]}, {ijk[0], ijk[1], ijk[2] - 1}};
    for (int dir = 0; dir < 3; ++dir) {
      auto it = index.find(nb[dir]);
      if (it == index.end()) continue;
      std::array<double, 3> b{0, 0, 0}, f{0, 0, 0};
      b[static_cast<std::size_t>(dir)] = d;  // r_i - r_j points from the neighbour to i
      f[static_cast<std::size_t>(dir)] = F;  // repulsion pushes i away from j
      add_contact(s, a, it->second, f, b);
    }
  }
  const cg::CgSettings st = settings_for(s, cg::Geometry::rz, 8 * d, 0, (nz - 1) * d, d / 4, 0.75 * d);
  const auto fs = fields_of(s, st);
  const std::size_t nr = st.grid.r.size();
  const double expect = F / (d * d);
  double worst = 0;
  for (std::size_t iz = 0; iz < st.grid.z.size(); ++iz) {
    const double z = st.grid.z[iz];
    if (z < 3 * d || z > (nz - 4) * d) continue;
    for (std::size_t ir = 0; ir < nr; ++ir) {
      if (st.grid.r[ir] > 5 * d) continue;
      const std::size_t k = iz * nr + ir;
      for (const char* c : {"stress_rr", "stress_tt", "stress_zz", "pressure"})
        worst = std::max(worst, std::abs(field(fs, c).data[k] / expect - 1));
      EXPECT_NEAR(field(fs, "stress_rz").data[k], 0.0, 1e-9 * expect);
    }
  }
  EXPECT_LT(worst, 0.03);
  if (std::getenv("CG_VERBOSE")) std::printf("isotropic lattice rz: worst %.2e\n", worst);
}

// The default contact evaluation (4 Gauss-Legendre points, deposited on a d/8 mesh) against direct
// summation with 48 points: the worst node differs by < 1.5 % of the largest value (the cutoff jump dominates it).
TEST(CgFields, RingLineIntegralIsConverged) {
  Snapshot s;
  std::mt19937 gen(13);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 200; ++i) add_particle(s, 3 * d * u(gen), 3 * d * u(gen), 5 * d + 3 * d * u(gen));
  for (std::int64_t i = 0; i + 1 < 200; ++i) {
    std::array<double, 3> b{u(gen), u(gen), u(gen)};
    const double len = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    for (double& x : b) x *= d / len;
    add_contact(s, i, i + 1, {u(gen), u(gen), u(gen)}, b);
  }
  cg::CgOptions o;
  o.r_max = 6 * d;
  o.z_min = 0;
  o.z_max = 10 * d;
  o.line_points = 48;
  o.contact_mesh_spacing = 0;  // direct summation
  const cg::CgSettings fine = cg::resolve(o, s);
  o.contact_mesh_spacing = silo::not_given;  // the default: deposit onto a mesh of spacing d/8
  o.line_points = std::getenv("CG_POINTS") ? std::atoi(std::getenv("CG_POINTS")) : 4;
  const cg::CgSettings coarse = cg::resolve(o, s);
  const auto a = fields_of(s, fine), b = fields_of(s, coarse);
  for (const char* c : {"contact_stress_rr", "contact_stress_zz", "contact_stress_rz", "contact_stress_tt"}) {
    const auto& x = field(a, c).data;
    const auto& y = field(b, c).data;
    double scale = 0, diff = 0;
    for (std::size_t k = 0; k < x.size(); ++k) {
      scale = std::max(scale, std::abs(x[k]));
      diff = std::max(diff, std::abs(x[k] - y[k]));
    }
    EXPECT_LT(diff / scale, 0.015) << c;
    if (std::getenv("CG_VERBOSE")) std::printf("%s: %d-point max error %.2e of max\n", c, o.line_points, diff / scale);
  }
}

// Kinetic stress of a gas of known temperature: sigma^k_aa = rho <v'^2> = rho T (T = kT/m), with a
// drift that must not count.
TEST(CgFields, KineticStressOfAGas) {
  Snapshot s;
  std::mt19937 gen(17);
  std::uniform_real_distribution<double> u(0, 1);
  const double sigma_v = 0.2;  // m/s per component
  std::normal_distribution<double> v(0, sigma_v);
  const int n = 40000;
  for (int i = 0; i < n; ++i) {
    const double r = 6 * d * std::sqrt(u(gen)), th = 2 * pi * u(gen);
    add_particle(s, r * std::cos(th), r * std::sin(th), 12 * d * u(gen), v(gen), v(gen),
                 v(gen) - 0.5);  // axial drift (a Cartesian one is not axisymmetric)
  }
  const cg::CgSettings st = settings_for(s, cg::Geometry::rz, 6 * d, 0, 12 * d);
  const auto fs = fields_of(s, st);
  const std::size_t nr = st.grid.r.size();
  double sum[3] = {0, 0, 0}, rho_sum = 0, off = 0;
  for (std::size_t iz = 0; iz < st.grid.z.size(); ++iz) {
    const double z = st.grid.z[iz];
    if (z < 3 * d || z > 9 * d) continue;
    for (std::size_t ir = 0; ir < nr; ++ir) {
      const double R = st.grid.r[ir];
      if (R < 1 * d || R > 4 * d) continue;
      const std::size_t k = iz * nr + ir;
      const double rho = field(fs, "density").data[k];
      rho_sum += rho;
      sum[0] += field(fs, "kinetic_stress_rr").data[k];
      sum[1] += field(fs, "kinetic_stress_tt").data[k];
      sum[2] += field(fs, "kinetic_stress_zz").data[k];
      off += field(fs, "kinetic_stress_rz").data[k];
    }
  }
  for (double x : sum) EXPECT_NEAR(x / (rho_sum * sigma_v * sigma_v), 1.0, 0.03);
  EXPECT_NEAR(off / (rho_sum * sigma_v * sigma_v), 0.0, 0.03);
}

// The same in Cartesian geometry, with a drift in x (here it is a uniform mean velocity) and
// anisotropic temperatures: sigma^k = rho diag(Tx, Ty, Tz).
TEST(CgFields, KineticStressOfAnAnisotropicGasCartesian) {
  Snapshot s;
  std::mt19937 gen(19);
  std::uniform_real_distribution<double> u(-3 * d, 3 * d);
  const double sv[3] = {0.1, 0.2, 0.3};
  std::normal_distribution<double> vx(0.4, sv[0]), vy(0, sv[1]), vz(-0.2, sv[2]);
  for (int i = 0; i < 20000; ++i) add_particle(s, u(gen), u(gen), 3 * d + u(gen), vx(gen), vy(gen), vz(gen));
  const cg::CgSettings st = settings_for(s, cg::Geometry::xyz, 3 * d, 0, 6 * d, d / 2);
  const auto fs = fields_of(s, st);
  const auto& g = st.grid;
  double sum[3] = {0, 0, 0}, rho_sum = 0, off = 0;
  const char* names[3] = {"kinetic_stress_xx", "kinetic_stress_yy", "kinetic_stress_zz"};
  for (std::size_t iz = 0; iz < g.z.size(); ++iz)
    for (std::size_t iy = 0; iy < g.y.size(); ++iy)
      for (std::size_t ix = 0; ix < g.x.size(); ++ix) {
        if (std::abs(g.x[ix]) > 1.5 * d || std::abs(g.y[iy]) > 1.5 * d || std::abs(g.z[iz] - 3 * d) > 1.5 * d) continue;
        const std::size_t k = (iz * g.y.size() + iy) * g.x.size() + ix;
        rho_sum += field(fs, "density").data[k];
        for (int a = 0; a < 3; ++a) sum[a] += field(fs, names[a]).data[k];
        off += field(fs, "kinetic_stress_xz").data[k];
      }
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(sum[a] / (rho_sum * sv[a] * sv[a]), 1.0, 0.04) << names[a];
    if (std::getenv("CG_VERBOSE")) std::printf("%s / (rho T): %.4f\n", names[a], sum[a] / (rho_sum * sv[a] * sv[a]));
  }
  EXPECT_NEAR(off / (rho_sum * sv[0] * sv[2]), 0.0, 0.04);
}

TEST(CgFields, WindowsAverageSnapshotsAndRuns) {
  Snapshot s;
  for (int i = 0; i < 50; ++i) add_particle(s, 0.001 * i, 0, 0.01);
  const cg::CgSettings st = settings_for(s, cg::Geometry::rz, 0.06, 0, 0.02, 0.002);
  const cg::CoarseGrainer grainer(st);
  cg::FrameAverager by_height({cg::WindowKind::fill_height, 0.01, 0});
  for (int run = 0; run < 2; ++run)
    for (int k = 0; k < 4; ++k) {
      s.time = 0.1 * k;
      s.fill_height = 0.035 - 0.006 * k;  // windows [0.03,0.04): k=0; [0.02,0.03): k=1,2; [0.01,0.02): k=3
      for (auto& vz : s.velocity) vz = 0;
      for (std::size_t i = 0; i < s.particles(); ++i) s.velocity[3 * i + 2] = -(k + 1.0);
      EXPECT_TRUE(by_height.add(grainer.accumulate(s), static_cast<std::size_t>(k), s.time, s.fill_height));
    }
  const auto frames = by_height.frames();
  ASSERT_EQ(frames.size(), 3u);
  const auto fs = cg::make_field_set(st, frames);
  EXPECT_EQ(fs.frames(), 3u);
  EXPECT_NEAR(fs.frame_fill_height[0], 0.035, 1e-12);  // discharge order: highest first
  EXPECT_NEAR(fs.frame_fill_height[1], 0.026, 1e-12);
  EXPECT_NEAR(fs.frame_time[1], 0.15, 1e-12);
  // Frame 1 averages v_z = -2 and -3 over two runs: V_z = -2.5. Each snapshot moves as a whole, so
  // about its own local velocity (the paper's, the default) there is no kinetic stress; about the
  // frame's pooled V the spread of the snapshots' V is: rho Var(V) = 0.25 rho.
  const std::size_t np = st.grid.points();
  const std::size_t k = np + (st.grid.z.size() / 2) * st.grid.r.size() + 5;
  EXPECT_NEAR(fs.find("velocity_z")->data[k], -2.5, 1e-12);
  EXPECT_NEAR(fs.find("kinetic_stress_zz")->data[k] / fs.find("density")->data[k], 0.0, 1e-9);
  EXPECT_NE(fs.attributes.get_text("kinetic_stress").value_or("").find("per_snapshot"), std::string::npos);
  cg::CgSettings pooled = st;
  pooled.kinetic_stress = cg::KineticStress::pooled;
  const auto fp = cg::make_field_set(pooled, frames);
  EXPECT_NEAR(fp.find("kinetic_stress_zz")->data[k] / fp.find("density")->data[k], 0.25, 1e-9);
  EXPECT_NEAR(fp.find("pressure")->data[k] - fs.find("pressure")->data[k], 0.25 / 3 * fs.find("density")->data[k],
              1e-9 * fs.find("density")->data[k]);
  s.fill_height = silo::not_given;
  EXPECT_FALSE(by_height.add(grainer.accumulate(s), 0, 0, s.fill_height));
}

// The kinetic stress of a gas (random velocities of known variance T per component) with a drift that
// changes from snapshot to snapshot: about each snapshot's local velocity it is rho T, whatever the
// drift; pooled over the snapshots it adds rho Var(drift).
TEST(CgFields, KineticStressIsAboutEachSnapshotsLocalVelocity) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> u(-0.012, 0.012);
  const double T = 0.04;                                     // (m/s)^2 per component
  const std::vector<double> drift = {-0.5, 0.5, -0.5, 0.5};  // v_z drift of each snapshot: Var = 0.25
  std::vector<Snapshot> snaps;
  for (double w : drift) {
    Snapshot s;
    for (int i = 0; i < 6000; ++i) {
      double x = u(rng), y = u(rng), z = 0.012 + u(rng);
      add_particle(s, x, y, z, std::sqrt(T) * gauss(rng), std::sqrt(T) * gauss(rng), w + std::sqrt(T) * gauss(rng));
    }
    snaps.push_back(std::move(s));
  }
  cg::CgOptions o;
  o.geometry = cg::Geometry::xyz;
  o.width = 0.002;
  o.r_max = 0.012;
  o.z_min = 0;
  o.z_max = 0.024;
  o.spacing = 0.004;
  auto st = cg::resolve(o, snaps[0]);
  const cg::CoarseGrainer grainer(st);
  cg::FrameAverager all({cg::WindowKind::time, 10.0, 0});
  for (const auto& s : snaps) all.add(grainer.accumulate(s), 0, 0, silo::not_given);
  const auto frames = all.frames();
  const auto fs = cg::make_field_set(st, frames);
  st.kinetic_stress = cg::KineticStress::pooled;
  const auto fp = cg::make_field_set(st, frames);
  // Interior nodes (a kernel width inside the cube of grains), mean of kinetic_stress_zz / rho.
  double per = 0, pool = 0, xx = 0;
  int n = 0;
  const auto& g = st.grid;
  for (std::size_t iz = 0; iz < g.z.size(); ++iz)
    for (std::size_t iy = 0; iy < g.y.size(); ++iy)
      for (std::size_t ix = 0; ix < g.x.size(); ++ix) {
        if (std::fabs(g.z[iz] - 0.012) > 0.006 || std::fabs(g.y[iy]) > 0.006 || std::fabs(g.x[ix]) > 0.006) continue;
        const std::size_t k = (iz * g.y.size() + iy) * g.x.size() + ix;
        const double rho = field(fs, "density").data[k];
        per += field(fs, "kinetic_stress_zz").data[k] / rho;
        pool += field(fp, "kinetic_stress_zz").data[k] / rho;
        xx += field(fs, "kinetic_stress_xx").data[k] / rho;
        ++n;
      }
  ASSERT_GT(n, 8);
  per /= n, pool /= n, xx /= n;
  std::printf("kinetic stress / rho: per snapshot zz %.4f xx %.4f, pooled zz %.4f (T = %.2f, Var(drift) = 0.25)\n", per,
              xx, pool, T);
  EXPECT_NEAR(per, T, 0.1 * T);
  EXPECT_NEAR(xx, T, 0.1 * T);
  EXPECT_NEAR(pool - per, 0.25, 0.02);
}

TEST(CgFields, MalformedSnapshotIsAnInputError) {
  Snapshot s;
  add_particle(s, 0, 0, 0.01);
  add_particle(s, 0.004, 0, 0.01);
  add_contact(s, 0, 1, {1, 0, 0}, {-0.004, 0, 0});
  const cg::CgSettings st = cg::resolve({}, s);
  const cg::CoarseGrainer grainer(st);
  s.contact_j[0] = 7;
  EXPECT_THROW(grainer.accumulate(s, "run.h5 snapshot 3"), silo::InputError);
  s.contact_j[0] = 1;
  s.position[0] = std::nan("");
  EXPECT_THROW(grainer.accumulate(s), silo::InputError);
}
