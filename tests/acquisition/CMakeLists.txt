silo_add_test(acquisition_tests
  SOURCES
    parser_test.cpp
    import_test.cpp
    recorder_test.cpp
    pty_test.cpp
  LIBS silo::acquisition silo::core
  LABELS acquisition)
add_dependencies(acquisition_tests silo)
