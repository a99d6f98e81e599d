silo_add_test(acquisition_tests
  SOURCES
    parser_test.cpp
    import_test.cpp
    recorder_test.cpp
    pty_test.cpp
    firmware_test.cpp
    sources_test.cpp
    playback_test.cpp
  LIBS silo::acquisition silo::core
  LABELS acquisition)
add_dependencies(acquisition_tests silo)
# The firmware sketch compiles against a host stub of the Arduino API.
target_include_directories(acquisition_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/firmware_stub)
