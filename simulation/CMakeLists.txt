# silo::simulation (docs/architecture.md for what it may link).
silo_add_module(simulation
  SOURCES
    src/contact_model.cpp
    src/dem.cpp
    src/deposition.cpp
    src/silo_run.cpp
    src/silo_config.cpp
    src/liggghts/config.cpp
    src/liggghts/deck.cpp
    src/liggghts/import.cpp
    src/liggghts/run.cpp
  PUBLIC_DEPS silo::core Eigen3::Eigen
  PRIVATE_DEPS OpenMP::OpenMP_CXX tomlplusplus::tomlplusplus)
# The pair kernel's loop (src/hertz_mindlin.hpp, hertz_mindlin_batch) vectorises only when sqrt need
# not set errno and floating-point operations may be if-converted (no traps: IEEE defaults, flags
# unread); no contraction into fused multiply-adds, so that a build with -march=... gives the same
# results bit for bit as the baseline x86-64 one. None of the three changes a computed value.
set_source_files_properties(src/dem.cpp PROPERTIES COMPILE_OPTIONS
                            "-fno-math-errno;-fno-trapping-math;-ffp-contract=off")
