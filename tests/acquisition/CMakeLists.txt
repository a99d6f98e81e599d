silo_add_test(acquisition_tests
  SOURCES
    parser_test.cpp
    import_test.cpp
    recorder_test.cpp
  LIBS silo::acquisition
  LABELS acquisition)
