# The executable as a user runs it: help, version, info, export, bad arguments and bad files.
add_test(NAME cli.help COMMAND silo --help)
add_test(NAME cli.version COMMAND silo --version)
set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "^silo [0-9]+\\.[0-9]+\\.[0-9]+")
set_tests_properties(cli.help cli.version PROPERTIES LABELS cli)

silo_add_test(cli_tests
  SOURCES cli_test.cpp foreign_logger_test.cpp recover_test.cpp
  LIBS silo::core
  LABELS cli)
add_dependencies(cli_tests silo)

# The bad-input sweep of every subcommand (issue 12): missing, empty, wrong-kind and truncated inputs,
# a read-only output folder, a full disk, contradictory options.
silo_add_test(cli_bad_input_tests
  SOURCES bad_input_test.cpp
  LIBS silo::core
  LABELS cli
  TIMEOUT 300)
add_dependencies(cli_bad_input_tests silo)
