# Benchmarks: physics validation and performance, never part of the timed test suite (bench/README.md).
find_package(benchmark QUIET)

# Calibration: coverage of the reported uncertainties over many draws (bench/README-calibration.md).
add_executable(calibration_coverage calibration_coverage.cpp)
target_link_libraries(calibration_coverage PRIVATE silo::calibration PkgConfig::GSL silo::build_flags)
