# CLI smoke tests: the executable as a user runs it.
add_test(NAME cli.help COMMAND silo --help)
add_test(NAME cli.version COMMAND silo --version)
set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "^silo [0-9]+\\.[0-9]+\\.[0-9]+")
add_test(NAME cli.no_subcommand COMMAND silo)
set_tests_properties(cli.no_subcommand PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.unknown_option COMMAND silo info --no-such-option)
set_tests_properties(cli.unknown_option PROPERTIES WILL_FAIL TRUE)
set_tests_properties(cli.help cli.version cli.no_subcommand cli.unknown_option PROPERTIES LABELS cli)
