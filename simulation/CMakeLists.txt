# silo::simulation (docs/architecture.md for what it may link).
silo_add_module(simulation
  SOURCES
    src/contact_model.cpp
    src/dem.cpp
    src/pair_kernel.cpp
    src/deposition.cpp
    src/silo_run.cpp
    src/silo_config.cpp
    src/liggghts/config.cpp
    src/liggghts/deck.cpp
    src/liggghts/import.cpp
    src/liggghts/run.cpp
  PUBLIC_DEPS silo::core
  PRIVATE_DEPS OpenMP::OpenMP_CXX tomlplusplus::tomlplusplus)
# The pair kernel's loop (src/pair_kernel_loop.inc, hertz_mindlin_batch) vectorises only when sqrt
# need not set errno and floating-point operations may be if-converted (no traps: IEEE defaults, flags
# unread); no contraction into fused multiply-adds, so that every build and every instruction set
# gives the same results bit for bit. None of the three changes a computed value.
set(silo_exact_fp "-fno-math-errno;-fno-trapping-math;-ffp-contract=off")
set_source_files_properties(src/dem.cpp src/pair_kernel.cpp PROPERTIES COMPILE_OPTIONS "${silo_exact_fp}")
# The same loop for AVX2 and AVX-512 (8 contacts per instruction), chosen at run time by CPUID.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_sources(silo_simulation PRIVATE src/pair_kernel_avx2.cpp src/pair_kernel_avx512.cpp)
  set_source_files_properties(src/pair_kernel_avx2.cpp PROPERTIES COMPILE_OPTIONS "${silo_exact_fp};-mavx2")
  set_source_files_properties(src/pair_kernel_avx512.cpp PROPERTIES COMPILE_OPTIONS
                              "${silo_exact_fp};-mavx512f;-mavx512dq;-mavx512vl;-mprefer-vector-width=512")
  target_compile_definitions(silo_simulation PRIVATE SILO_PAIR_KERNEL_X86)
endif()
