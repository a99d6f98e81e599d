silo_add_test(calibration_tests
  SOURCES
    load_cell_test.cpp
    grain_mass_test.cpp
    mass_height_test.cpp
    uncertainty_test.cpp
    cli_test.cpp
    live_load_cell_test.cpp
  LIBS silo::calibration PkgConfig::GSL
  LABELS calibration)
# numpy.polyfit is the independent implementation the fits are checked against.
target_compile_definitions(calibration_tests PRIVATE SILO_PYTHON3="${SILO_PYTHON3}")
silo_add_test(demfit_tests SOURCES dem_fit_test.cpp LIBS silo::dem_fit LABELS demfit TIMEOUT 300)
