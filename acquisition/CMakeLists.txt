# silo::acquisition (docs/architecture.md for what it may link).
silo_add_module(acquisition
  SOURCES
    src/module.cpp
  PUBLIC_DEPS silo::core
  PRIVATE_DEPS PkgConfig::SERIALPORT tomlplusplus::tomlplusplus Threads::Threads)
