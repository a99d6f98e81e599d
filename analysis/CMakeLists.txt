# silo::analysis (docs/architecture.md for what it may link).
silo_add_module(analysis
  SOURCES
    src/module.cpp
    src/cg/kernel.cpp
    src/cg/coarse_grain.cpp
    src/cg/orifice.cpp
    src/cg/vtk.cpp
    src/plot/gnuplot.cpp
    src/plot/common.cpp
    src/plot/discharge.cpp
    src/plot/fields.cpp
    src/plot/fit_report.cpp
  PUBLIC_DEPS silo::core Eigen3::Eigen
  PRIVATE_DEPS PkgConfig::FFTW3 PkgConfig::GSL Ceres::ceres)
