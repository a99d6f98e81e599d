silo_add_test(core_tests
  SOURCES
    time_series_test.cpp
    numerics_test.cpp
    results_test.cpp
    calibration_record_test.cpp
  LIBS silo::core
  LABELS core)
# The read check (core/src/detail/read_check.hpp) is tested directly: its crashes are made up.
target_include_directories(core_tests PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
