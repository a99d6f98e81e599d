// Fuzz target: `silo import` (CSV, TSV, ';' and space separated logs). Anything but a silo::Error is
// a bug: a crash, or a std:: exception escaping as "internal error".
#include <cstddef>
#include <cstdint>

#include "fuzz_util.hpp"
#include "silo/acquisition/import.hpp"
#include "silo/core/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = silo::fuzz::write_input(data, size, ".csv");
  silo::acquisition::ImportOptions options;
  // A few option sets chosen by the input's length, so they are all exercised.
  switch (size % 4) {
    case 1: options.sort_by_time = true; break;
    case 2: options.transposed = true; break;
    case 3: options.time_format = silo::acquisition::TimeFormat::wall_clock; break;
    default: break;
  }
  try {
    const auto result = silo::acquisition::import_table(path, options);
    (void)silo::acquisition::format_report(result.report);
  } catch (const silo::Error&) {
  }
  return 0;
}
