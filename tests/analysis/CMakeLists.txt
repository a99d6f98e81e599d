silo_add_test(analysis_tests
  SOURCES
    discharge_test.cpp
    smoothing_test.cpp
  LIBS silo::analysis
  LABELS analysis)
target_compile_definitions(analysis_tests PRIVATE
  SILO_PYTHON3="${SILO_PYTHON3}"
  SILO_ANALYSIS_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
