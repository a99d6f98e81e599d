silo_add_test(acquisition_tests
  SOURCES
    parser_test.cpp
  LIBS silo::acquisition
  LABELS acquisition)
