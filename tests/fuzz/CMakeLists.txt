# Fuzz targets for every parser of outside input (docs/testing.md, "Fuzzing").
# With SILO_FUZZ (preset fuzz, clang): libFuzzer executables, run by tests/fuzz/run.sh.
# Otherwise (the normal suite): the same targets with a replay main, run once over each seed corpus.
set(SILO_FUZZ_TARGETS
  frame_parser=silo::acquisition
  line_parser=silo::acquisition
  import=silo::acquisition
  silo_config=silo::simulation
  calibration_record=silo::core
  results=silo::core
  liggghts_dump=silo::simulation)

# Extra seeds: the small real third-party files of data_samples/imports (import only).
set(SILO_FUZZ_EXTRA_SEEDS_import
  ${PROJECT_SOURCE_DIR}/data_samples/imports/dropletdetective
  ${PROJECT_SOURCE_DIR}/data_samples/imports/dem_engine_digitized)

foreach(entry ${SILO_FUZZ_TARGETS})
  string(REPLACE "=" ";" parts ${entry})
  list(GET parts 0 name)
  list(GET parts 1 lib)
  set(target fuzz_${name})
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(SILO_FUZZ)
    add_executable(${target} fuzz_${name}.cpp)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
    target_compile_definitions(${target} PRIVATE SILO_LIBFUZZER=1)
  else()
    add_executable(${target} fuzz_${name}.cpp driver_main.cpp)
    set(seeds ${corpus})
    foreach(dir ${SILO_FUZZ_EXTRA_SEEDS_${name}})
      if(IS_DIRECTORY ${dir})
        list(APPEND seeds ${dir})
      endif()
    endforeach()
    add_test(NAME fuzz.${name}.corpus COMMAND ${target} ${seeds})
    set_tests_properties(fuzz.${name}.corpus PROPERTIES LABELS "fuzz" TIMEOUT 120
                         ENVIRONMENT "TMPDIR=${CMAKE_CURRENT_BINARY_DIR}")
  endif()
  target_link_libraries(${target} PRIVATE ${lib} silo::build_flags)
endforeach()
# fuzz_results sets the reader's check process to repeat failed reads (core/src/detail/read_check.hpp).
target_include_directories(fuzz_results PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
