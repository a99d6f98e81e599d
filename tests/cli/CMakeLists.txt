# The executable as a user runs it: help, version, info, export, bad arguments and bad files.
add_test(NAME cli.help COMMAND silo --help)
add_test(NAME cli.version COMMAND silo --version)
set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "^silo [0-9]+\\.[0-9]+\\.[0-9]+")
set_tests_properties(cli.help cli.version PROPERTIES LABELS cli)

silo_add_test(cli_tests
  SOURCES cli_test.cpp
  LIBS silo::core
  LABELS cli)
add_dependencies(cli_tests silo)
