// Fuzz target: the LIGGGHTS "dump custom" / "dump local" reader.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "fuzz_util.hpp"
#include "silo/core/error.hpp"
#include "silo/simulation/liggghts.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = silo::fuzz::write_input(data, size, ".dump");
  try {
    const auto frame = silo::simulation::liggghts::read_dump(path);
    for (const auto& row : frame.rows)
      if (row.size() != frame.columns.size()) std::abort();  // every row as wide as the header
  } catch (const silo::Error&) {
  }
  return 0;
}
