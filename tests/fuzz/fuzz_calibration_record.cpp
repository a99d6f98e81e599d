// Fuzz target: calibration records in TOML (load cell, grain mass, mass-height).
#include <cstddef>
#include <cstdint>

#include "fuzz_util.hpp"
#include "silo/core/calibration_record.hpp"
#include "silo/core/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = silo::fuzz::write_input(data, size, ".toml");
  try {
    const auto record = silo::calibration_record::read(path);
    (void)silo::calibration_record::to_ref(record, path);
    if (const auto* mh = std::get_if<silo::calibration_record::MassHeight>(&record)) (void)mh->height(0.1, true);
  } catch (const silo::Error&) {
  }
  return 0;
}
