# silo::analysis (docs/architecture.md for what it may link).
silo_add_module(analysis
  SOURCES
    src/module.cpp
    src/analyze_run.cpp
    src/average.cpp
    src/discharge.cpp
    src/fits.cpp
    src/fill_height.cpp
    src/repair.cpp
    src/smoothing.cpp
    src/spectrum.cpp
  PUBLIC_DEPS silo::core Eigen3::Eigen
  PRIVATE_DEPS PkgConfig::FFTW3 PkgConfig::GSL Ceres::ceres)
