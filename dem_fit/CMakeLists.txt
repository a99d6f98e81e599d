# silo::dem_fit: Y_m, e_n and mu of the DEM fitted to a measured discharge (docs/dem-calibration.md;
# docs/architecture.md for what it may link). Above analysis and simulation, beside calibration, so
# that sensor calibration does not link the DEM.
silo_add_module(dem_fit
  SOURCES
    src/dem_fit.cpp
    src/dem_fit_run.cpp
  PUBLIC_DEPS silo::core silo::analysis silo::simulation
  PRIVATE_DEPS Ceres::ceres)
