# Benchmarks: physics validation and performance, never part of the timed test suite (bench/README.md).
find_package(benchmark QUIET)
