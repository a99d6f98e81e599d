#include "silo/core/calibration_record.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "silo/core/error.hpp"
#include "test_util.hpp"

namespace cr = silo::calibration_record;
namespace fs = std::filesystem;

TEST(CalibrationRecord, LoadCellRoundTripAndUncertainty) {
  TempDir dir;
  cr::LoadCell c;
  c.id = "basal-a";
  c.channel = "basal_force";
  c.date = "2026-12-13";
  c.quantity = "force";
  c.unit = "N";
  c.gain = 2e-5;
  c.offset = -0.3;
  c.gain_se = 1e-8;
  c.offset_se = 1e-3;
  c.gain_offset_cov = -5e-12;
  c.points = 12;
  cr::write(dir.path / "basal.toml", c);
  auto back = cr::read_load_cell(dir.path / "basal.toml");
  EXPECT_EQ(back.id, "basal-a");
  EXPECT_DOUBLE_EQ(back.gain, 2e-5);
  EXPECT_DOUBLE_EQ(back.offset, -0.3);
  EXPECT_EQ(back.points, 12);
  EXPECT_DOUBLE_EQ(back.apply(1e5), 1.7);
  // var = x^2 s_g^2 + s_o^2 + 2 x cov
  const double x = 1e5;
  EXPECT_NEAR(back.apply_sigma(x), std::sqrt(x * x * 1e-16 + 1e-6 + 2 * x * -5e-12), 1e-15);
  auto ref = cr::to_ref(back, dir.path / "basal.toml");
  EXPECT_EQ(ref.kind, "load_cell");
  EXPECT_EQ(ref.channel, "basal_force");
  EXPECT_DOUBLE_EQ(*ref.parameters.get("gain"), 2e-5);
}

TEST(CalibrationRecord, CubicMassHeightRefusesExtrapolation) {
  TempDir dir;
  cr::MassHeight m;
  m.id = "hydrogel-mh";
  m.kind = "cubic";
  m.coefficients = {0.01, 0.05, -1e-3, 1e-5};
  m.mass_min = 0.5;
  m.mass_max = 8;
  cr::write(dir.path / "mh.toml", m);
  auto back = cr::read_mass_height(dir.path / "mh.toml");
  EXPECT_NEAR(back.height(2.0), 0.01 + 0.1 - 4e-3 + 8e-5, 1e-15);
  EXPECT_THROW(back.height(9.0), silo::ConfigError);
  EXPECT_NO_THROW(back.height(9.0, true));
}

TEST(CalibrationRecord, LinearMassHeightIsTheCylinderVolume) {
  cr::MassHeight m;
  m.kind = "linear";
  m.silo_diameter = 0.144;
  m.particle_density = 1000;
  m.packing_fraction = 0.6;
  const double area = M_PI * 0.144 * 0.144 / 4;
  EXPECT_NEAR(m.height(1000 * 0.6 * area * 0.5), 0.5, 1e-14);
}

TEST(CalibrationRecord, MalformedRecordsNameFileLineAndKey) {
  TempDir dir;
  auto expect_error = [&](const std::string& text, const std::string& needle) {
    const fs::path p = dir.path / "bad.toml";
    std::ofstream(p) << text;
    try {
      cr::read(p);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const silo::InputError& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.rfind(p.string(), 0), 0u) << m;
      EXPECT_NE(m.find(needle), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  };
  expect_error(
      "kind = \"load_cell\"\nid = \"x\"\nchannel = \"basal_force\"\nquantity = \"force\"\nunit = \"N\"\n"
      "gain = \"abc\"\noffset = 0\n",
      ":6: key 'gain' must be a number");
  expect_error("kind = \"load_cell\"\nid = \"x\"\n", "missing key 'channel'");
  expect_error("kind = [1,\n", ":1");  // TOML syntax error with its line
  expect_error("kind = \"thermometer\"\n", "key 'kind' must be");
  expect_error("kind = \"grain_mass\"\nid = \"g\"\nmass = -1.0\n", "key 'mass' must be positive");
  expect_error(
      "kind = \"mass_height\"\nid = \"m\"\ntype = \"cubic\"\ncoefficients = [1.0, 2.0]\nmass_min = 0.0\nmass_max = "
      "1.0\n",
      "must have 4 numbers");
  // A float where an integer belongs (the fuzzer's -8.9e31 was undefined behaviour inside toml++).
  expect_error("version = -88888888888888888888888888888888.0\n", "key 'version' must be an integer");
  expect_error("version = 1.0\n", "key 'version' must be an integer");
  expect_error("version = 9999999999\n", "key 'version' is out of range");
  EXPECT_THROW(cr::read(dir.path / "missing.toml"), silo::InputError);
  EXPECT_THROW(cr::read_grain_mass(dir.path / "bad.toml"), silo::InputError);
}
