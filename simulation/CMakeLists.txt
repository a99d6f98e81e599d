# silo::simulation (docs/architecture.md for what it may link).
silo_add_module(simulation
  SOURCES
    src/contact_model.cpp
    src/dem.cpp
    src/deposition.cpp
    src/silo_run.cpp
    src/silo_config.cpp
  PUBLIC_DEPS silo::core Eigen3::Eigen
  PRIVATE_DEPS OpenMP::OpenMP_CXX tomlplusplus::tomlplusplus)
