# silo::core: units, names, time series, errors and the results format (HDF5, private).
find_package(Git QUIET)
set(SILO_GIT_REVISION "unknown")
if(GIT_FOUND AND EXISTS ${PROJECT_SOURCE_DIR}/.git)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE SILO_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(NOT SILO_GIT_REVISION)
    set(SILO_GIT_REVISION "unknown")
  endif()
endif()
configure_file(${PROJECT_SOURCE_DIR}/cmake/version.hpp.in
               ${CMAKE_CURRENT_BINARY_DIR}/generated/silo/core/version.hpp @ONLY)

silo_add_module(core
  SOURCES
    src/time_series.cpp
    src/numerics.cpp
    src/results_types.cpp
    src/results_read.cpp
    src/results_write.cpp
    src/results_stream.cpp
    src/calibration_record.cpp
    src/detail/h5.cpp
    src/detail/heap_guard.cpp
    src/detail/read_check.cpp
    src/detail/layout.cpp
  PRIVATE_DEPS silo_hdf5 tomlplusplus::tomlplusplus PkgConfig::GSL)
target_include_directories(silo_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/generated>)
