# silo::calibration: the sensors (load cells, unit grain mass, mass-height); docs/calibration.md.
# docs/architecture.md for what it may link. The DEM fit is silo::dem_fit.
silo_add_module(calibration
  SOURCES
    src/csv.cpp
    src/grain_mass.cpp
    src/live_load_cell.cpp
    src/load_cell.cpp
    src/mass_height.cpp
    src/uncertainty.cpp
  PUBLIC_DEPS silo::core silo::acquisition
  PRIVATE_DEPS PkgConfig::GSL tomlplusplus::tomlplusplus)
