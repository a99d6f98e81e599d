# The silo CLI: one subcommand per file, thin over the libraries.
add_executable(silo
  src/main.cpp
  src/cmd_info.cpp
  src/cmd_export.cpp
  src/cmd_recover.cpp
  src/cmd_simulate.cpp
  src/cmd_liggghts.cpp
  src/cmd_acquire.cpp
  src/cmd_import.cpp
  src/cmd_cg.cpp
  src/cmd_plot.cpp
  src/cmd_calibrate.cpp
  src/cmd_analyze.cpp
  src/cmd_average.cpp
  src/cmd_fit.cpp
  src/cmd_inspect.cpp
  src/cmd_fit_dem.cpp
  src/cmd_view.cpp
)
target_include_directories(silo PRIVATE src)
target_link_libraries(silo PRIVATE silo::core silo::acquisition silo::simulation silo::analysis
                      silo::calibration silo::dem_fit silo::live CLI11::CLI11 silo::build_flags)
