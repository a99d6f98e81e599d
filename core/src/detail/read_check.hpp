#pragma once
// Reading untrusted results files, second line of defence (the first is heap_guard): libhdf5 1.10
// trusts a damaged file's internal indices and sizes in places (a global heap ID past its
// collection's object table, an attribute whose stored size is short of its type, a half-built
// attribute table it closes), and then reads out of bounds or crashes inside the library, where no
// error code reaches silo. So every read of a results file is first made in a forked child process:
// if the child dies (a signal, a sanitizer report) or does not finish in time, the parent reports
// the file as damaged, with nothing read; if it succeeds, the parent makes the same read, which
// follows the same path. An error silo itself detects in the child (a silo::Error) is rethrown in
// the parent with the same message and kind, and the read is not repeated. The child may add
// 1 GB plus 16 times the file's size to its address space (not under the sanitizers).
#include <cstdint>
#include <filesystem>
#include <functional>

namespace silo::results::detail {

// Runs `read` (a read of `path` that may throw silo::Error) in a child process first, with a time
// limit of `seconds` (0: read_check_seconds of the file's size). Throws FormatError naming the file
// when the child crashed or timed out. Inside the child, and where fork fails, it does nothing.
// With SILO_READ_CHECK_QUIET set, the child's stderr (a sanitizer's report) goes to /dev/null.
void check_read_in_child(const std::filesystem::path& path, const std::function<void()>& read, unsigned seconds = 0);

// For the fuzz target (tests/fuzz/fuzz_results.cpp): the parent repeats a read that ended with
// silo's own error in the child, as it does a good one, so that libFuzzer sees the coverage of
// silo's reader on every input that does not crash libhdf5 (the child's coverage is not seen).
void set_repeat_failed_reads(bool repeat);

// The child's time limit for a file of `bytes` bytes: 60 s plus 10 s per 100 MB.
unsigned read_check_seconds(std::uintmax_t bytes);

}  // namespace silo::results::detail
