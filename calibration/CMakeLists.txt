# silo::calibration (docs/architecture.md for what it may link; docs/calibration.md for what it does).
silo_add_module(calibration
  SOURCES
    src/csv.cpp
    src/dem_fit.cpp
    src/dem_fit_run.cpp
    src/fit.cpp
    src/grain_mass.cpp
    src/live_load_cell.cpp
    src/load_cell.cpp
    src/mass_height.cpp
    src/uncertainty.cpp
  PUBLIC_DEPS silo::core silo::analysis silo::acquisition silo::simulation
  PRIVATE_DEPS Ceres::ceres PkgConfig::GSL tomlplusplus::tomlplusplus)
