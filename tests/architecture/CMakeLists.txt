# Checks of the repository itself: the module graph, the formatting, the CLI reference.
add_test(NAME architecture.layering COMMAND ${SILO_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/check_layering.py ${PROJECT_SOURCE_DIR})
set_tests_properties(architecture.layering PROPERTIES LABELS architecture)

# Debian 12's clang-format 14 (scripts/setup.sh --with-lint): another version formats differently.
find_program(SILO_CLANG_FORMAT NAMES clang-format-14 clang-format)
if(SILO_CLANG_FORMAT)
  add_test(NAME lint.format COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_format.sh ${SILO_CLANG_FORMAT})
else()
  # Reported as skipped (not passed) where clang-format is not installed.
  add_test(NAME lint.format COMMAND sh -c "echo 'clang-format not found: scripts/setup.sh --with-lint'; exit 77")
  set_tests_properties(lint.format PROPERTIES SKIP_RETURN_CODE 77)
endif()
set_tests_properties(lint.format PROPERTIES LABELS lint)

# docs/cli.md's option reference is generated from the binary's --help: fail when it was not regenerated.
add_test(NAME docs.cli_reference
         COMMAND ${SILO_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/cli_reference.py --check $<TARGET_FILE:silo>
                 ${PROJECT_SOURCE_DIR}/docs/cli.md)
set_tests_properties(docs.cli_reference PROPERTIES LABELS docs)
