#pragma once
// Helpers shared by the fuzz targets (tests/fuzz/README in docs/testing.md, "Fuzzing").
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace silo::fuzz {

// The readers under test take a path, so each input is written to a file of this process's own
// (one per target and process, so parallel fuzzers and ctest jobs do not collide).
inline std::filesystem::path input_file(const char* extension) {
  static const std::filesystem::path dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    return std::filesystem::path(tmp && *tmp ? tmp : "/tmp");
  }();
  return dir / ("silo_fuzz_" + std::to_string(::getpid()) + extension);
}

inline std::filesystem::path write_input(const std::uint8_t* data, std::size_t size, const char* extension) {
  const auto path = input_file(extension);
  // Removed when the process ends (one file per process, rewritten for every input).
  static const struct Cleanup {
    std::filesystem::path p;
    ~Cleanup() {
      std::error_code ec;
      std::filesystem::remove(p, ec);
    }
  } cleanup{path};
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace silo::fuzz
