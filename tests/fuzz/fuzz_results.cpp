// Fuzz target: the results-format reader. A mutated HDF5 file must give a FormatError, not a crash.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "detail/read_check.hpp"
#include "fuzz_util.hpp"
#include "silo/core/error.hpp"
#include "silo/core/results.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // libhdf5 crashes on some damaged files inside silo's check process (core/src/detail/read_check.hpp),
  // which the reader turns into a FormatError; the child's sanitizer report is not a finding here.
  // Under libFuzzer the parent repeats reads that failed with silo's own error, so that libFuzzer
  // sees silo's reader run on them (read_check.hpp). The replay in ctest reads as silo does: a
  // repeated read of the huge-size regression input would touch 4 GB without the check process's
  // address-space limit.
  static const bool setup = [] {
    setenv("SILO_READ_CHECK_QUIET", "1", 1);
#ifdef SILO_LIBFUZZER
    silo::results::detail::set_repeat_failed_reads(true);
#endif
    return true;
  }();
  (void)setup;
  const auto path = silo::fuzz::write_input(data, size, ".h5");
  try {
    (void)silo::results::summarize(path);
  } catch (const silo::Error&) {
  }
  try {
    const auto run = silo::results::read(path);
    for (std::size_t i = 0; i < silo::results::snapshot_count(path) && i < 2; ++i)
      (void)silo::results::read_snapshot(path, i);
  } catch (const silo::Error&) {
  }
  return 0;
}
