silo_add_test(cg_tests
  SOURCES cg_kernel_test.cpp cg_fields_test.cpp cg_orifice_test.cpp cg_cli_test.cpp
  LIBS silo::analysis PkgConfig::GSL
  LABELS cg)
silo_add_test(plot_tests
  SOURCES plot_test.cpp
  LIBS silo::analysis
  LABELS plot)
add_dependencies(plot_tests silo)
add_executable(plot_gallery_data plot_gallery_data.cpp)
target_link_libraries(plot_gallery_data PRIVATE silo::core silo::build_flags)
