# Benchmarks: physics validation and performance, never part of the timed test suite (bench/README.md).
find_package(benchmark QUIET)

# The built-in DEM on a reduced silo (bench/README-simulation.md).
add_executable(dem_bench dem_bench.cpp)
target_link_libraries(dem_bench PRIVATE silo::simulation silo::build_flags)
# Acquisition through a pty pair with `silo acquire` as the recorder (bench/README-acquisition.md).
add_executable(acquisition_pty_bench acquisition_pty_bench.cpp)
target_link_libraries(acquisition_pty_bench PRIVATE silo::acquisition silo::core silo::build_flags)
target_compile_definitions(acquisition_pty_bench PRIVATE SILO_CLI="$<TARGET_FILE:silo>")
add_dependencies(acquisition_pty_bench silo)
# Coarse-graining timing (bench/README-cg.md).
add_executable(cg_bench cg_bench.cpp)
target_link_libraries(cg_bench PRIVATE silo::analysis silo::build_flags)

# Calibration: coverage of the reported uncertainties over many draws (bench/README-calibration.md).
add_executable(calibration_coverage calibration_coverage.cpp)
target_link_libraries(calibration_coverage PRIVATE silo::calibration PkgConfig::GSL silo::build_flags)
