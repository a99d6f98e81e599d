silo_add_test(cg_tests
  SOURCES cg_kernel_test.cpp cg_fields_test.cpp cg_orifice_test.cpp cg_cli_test.cpp
  LIBS silo::analysis PkgConfig::GSL
  LABELS cg)
