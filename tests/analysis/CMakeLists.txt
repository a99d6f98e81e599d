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
silo_add_test(analysis_tests
  SOURCES
    analyze_cli_test.cpp
    average_test.cpp
    discharge_test.cpp
    fit_cli_test.cpp
    fits_test.cpp
    outside_discharge_test.cpp
    smoothing_test.cpp
    spectrum_test.cpp
  LIBS silo::analysis
  LABELS analysis)
target_compile_definitions(analysis_tests PRIVATE
  SILO_ANALYSIS_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
add_dependencies(analysis_tests silo)
# The whole chain on a tiny real DEM silo (silo simulate + silo cg): p(z) grows with depth, peaks above z = 0.
silo_add_test(cg_dem_tests
  SOURCES cg_dem_silo_test.cpp
  LIBS silo::core
  LABELS cg)
add_dependencies(cg_dem_tests silo)
