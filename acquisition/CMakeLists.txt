# silo::acquisition: wire protocol, frame parser, byte sources, the recorder and CSV/TSV import
# (docs/acquisition-protocol.md, docs/acquisition.md).
silo_add_module(acquisition
  SOURCES
    src/protocol.cpp
    src/parser.cpp
    src/source.cpp
    src/simulated_device.cpp
    src/import.cpp
    src/recorder.cpp
    src/live_feed.cpp
    src/run_metadata.cpp
  PUBLIC_DEPS silo::core
  PRIVATE_DEPS PkgConfig::SERIALPORT tomlplusplus::tomlplusplus Threads::Threads)
