silo_add_test(core_tests
  SOURCES
    time_series_test.cpp
    results_test.cpp
    calibration_record_test.cpp
  LIBS silo::core
  LABELS core)
