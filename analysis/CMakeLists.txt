# silo::analysis: signal processing, discharge curves, averages, fits, coarse-graining, figures.
silo_add_module(analysis
  SOURCES
    src/analyze_run.cpp
    src/average.cpp
    src/discharge.cpp
    src/fits.cpp
    src/fill_height.cpp
    src/repair.cpp
    src/smoothing.cpp
    src/spectrum.cpp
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
