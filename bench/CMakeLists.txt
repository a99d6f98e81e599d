# Benchmarks: physics validation and performance, never part of the timed test suite (bench/README.md).
find_package(benchmark QUIET)

# The built-in DEM on a reduced silo (bench/README-simulation.md).
add_executable(dem_bench dem_bench.cpp)
target_link_libraries(dem_bench PRIVATE silo::simulation silo::build_flags)
