# Benchmarks: physics validation and performance, never part of the timed test suite (bench/README.md).
find_package(benchmark QUIET)

# The built-in DEM on a reduced silo (bench/README-simulation.md).
add_executable(dem_bench dem_bench.cpp)
target_link_libraries(dem_bench PRIVATE silo::simulation silo::build_flags)
# Calibration: coverage of the reported uncertainties over many draws (bench/README-calibration.md).
add_executable(calibration_coverage calibration_coverage.cpp)
target_link_libraries(calibration_coverage PRIVATE silo::calibration PkgConfig::GSL silo::build_flags)
