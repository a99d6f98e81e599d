cmake_minimum_required(VERSION 3.25)

# HDF5's CMake module needs the C language enabled.
project(silo VERSION 0.1.0
        DESCRIPTION "Granular silo discharge: experiments, DEM and their comparison"
        LANGUAGES C CXX)

if(PROJECT_SOURCE_DIR STREQUAL PROJECT_BINARY_DIR)
  message(FATAL_ERROR "In-source builds are not supported: use a preset (cmake --preset dev).")
endif()

option(SILO_WERROR "Treat warnings as errors (CI)" OFF)
option(SILO_SANITIZERS "Build with address and undefined-behaviour sanitizers" OFF)
option(SILO_BUILD_TESTS "Build the test suite" ${PROJECT_IS_TOP_LEVEL})
option(SILO_BUILD_BENCH "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(SiloDependencies)
include(SiloModule)

# Modules in layer order: nothing may link a module listed after it (docs/architecture.md).
add_subdirectory(core)
add_subdirectory(acquisition)
add_subdirectory(simulation)
add_subdirectory(analysis)
add_subdirectory(calibration)
add_subdirectory(dem_fit)
add_subdirectory(live)
add_subdirectory(app)

if(SILO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
elseif(SILO_FUZZ)
  add_subdirectory(tests/fuzz)  # preset fuzz: only the libFuzzer targets (tests/fuzz/run.sh)
endif()
if(SILO_BUILD_BENCH)
  add_subdirectory(bench)
endif()
