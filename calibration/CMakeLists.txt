# silo::calibration (docs/architecture.md for what it may link).
silo_add_module(calibration
  SOURCES
    src/module.cpp
  PUBLIC_DEPS silo::core silo::analysis silo::acquisition silo::simulation
  PRIVATE_DEPS Ceres::ceres PkgConfig::GSL tomlplusplus::tomlplusplus)
