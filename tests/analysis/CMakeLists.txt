silo_add_test(analysis_tests
  SOURCES
    analyze_cli_test.cpp
    average_test.cpp
    discharge_test.cpp
    fit_cli_test.cpp
    fits_test.cpp
    smoothing_test.cpp
    spectrum_test.cpp
  LIBS silo::analysis
  LABELS analysis)
target_compile_definitions(analysis_tests PRIVATE
  SILO_ANALYSIS_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
add_dependencies(analysis_tests silo)
