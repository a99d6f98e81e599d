silo_add_test(core_tests
  SOURCES time_series_test.cpp
  LIBS silo::core
  LABELS core)
