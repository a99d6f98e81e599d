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
# analysis: the processing chain against numpy/scipy (bench/README-analysis.md)
add_executable(analysis_bench analysis_bench.cpp)
target_link_libraries(analysis_bench PRIVATE silo::analysis silo::build_flags)
find_program(SILO_BENCH_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
target_compile_definitions(analysis_bench PRIVATE SILO_PYTHON3="${SILO_BENCH_PYTHON3}"
                           SILO_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
# The DEM calibration: the twin experiment (bench/README-demfit.md).
add_executable(demfit_twin demfit_twin.cpp)
target_link_libraries(demfit_twin PRIVATE silo::dem_fit silo::build_flags)
# Coarse-graining of a reduced soft DEM silo: the paper's p(z), dp/L and K(D) (bench/cg_silo.sh, README-cg.md).
add_executable(cg_silo_report cg_silo_report.cpp)
target_link_libraries(cg_silo_report PRIVATE silo::core silo::build_flags)
