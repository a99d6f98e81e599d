add_test(NAME architecture.layering COMMAND ${SILO_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/check_layering.py ${PROJECT_SOURCE_DIR})
set_tests_properties(architecture.layering PROPERTIES LABELS architecture)
