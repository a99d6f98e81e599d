# silo::simulation (docs/architecture.md for what it may link).
# The DEM engine in parts (docs/dem-model.md, "The engine in parts"): the step loop and force pass
# (dem.cpp), the neighbour list, the pair slots and their history, the wall types, the pair kernel.
set(silo_dem_sources
  src/dem/dem.cpp
  src/dem/neighbour_list.cpp
  src/dem/contact_history.cpp
  src/dem/walls.cpp
  src/dem/wall_side_cylinder.cpp
  src/dem/wall_bottom_plate.cpp
  src/dem/wall_lid.cpp
  src/dem/wall_hopper_cone.cpp
  src/dem/pair_kernel.cpp)
silo_add_module(simulation
  SOURCES
    src/contact_model.cpp
    ${silo_dem_sources}
    src/deposition.cpp
    src/silo_run.cpp
    src/silo_config.cpp
    src/liggghts/config.cpp
    src/liggghts/deck.cpp
    src/liggghts/import.cpp
    src/liggghts/run.cpp
  PUBLIC_DEPS silo::core
  PRIVATE_DEPS OpenMP::OpenMP_CXX tomlplusplus::tomlplusplus)
# The pair kernel's loop (src/dem/pair_kernel_loop.inc, hertz_mindlin_batch) vectorises only when sqrt
# need not set errno and floating-point operations may be if-converted (no traps: IEEE defaults, flags
# unread); no contraction into fused multiply-adds, so that every build and every instruction set
# gives the same results bit for bit. None of the three changes a computed value. The same for every
# part of the engine, so that a wall or the integrator rounds alike in every build.
set(silo_exact_fp "-fno-math-errno;-fno-trapping-math;-ffp-contract=off")
set_source_files_properties(${silo_dem_sources} PROPERTIES COMPILE_OPTIONS "${silo_exact_fp}")
# The same loop for AVX2 and AVX-512 (8 contacts per instruction), chosen at run time by CPUID.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_sources(silo_simulation PRIVATE src/dem/pair_kernel_avx2.cpp src/dem/pair_kernel_avx512.cpp)
  set_source_files_properties(src/dem/pair_kernel_avx2.cpp PROPERTIES COMPILE_OPTIONS "${silo_exact_fp};-mavx2")
  set_source_files_properties(src/dem/pair_kernel_avx512.cpp PROPERTIES COMPILE_OPTIONS
                              "${silo_exact_fp};-mavx512f;-mavx512dq;-mavx512vl;-mprefer-vector-width=512")
  target_compile_definitions(silo_simulation PRIVATE SILO_PAIR_KERNEL_X86)
endif()
