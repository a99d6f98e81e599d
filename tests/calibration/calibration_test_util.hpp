#pragma once
// Helpers for the calibration tests: temporary files and running Debian's python3 (numpy).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "test_util.hpp"  // tests/support: TempDir

namespace silo::calibration::test {

// A fresh path inside one temporary folder per test process, removed at exit (TempDir).
inline std::filesystem::path temp_path(const std::string& name) {
  static TempDir root;
  static std::atomic<int> counter{0};
  const auto dir = root.path / std::to_string(counter++);
  std::filesystem::create_directories(dir);
  return dir / name;
}

inline std::filesystem::path write_file(const std::string& name, const std::string& text) {
  const auto p = temp_path(name);
  std::ofstream(p) << text;
  return p;
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs `python3 script args` and returns its stdout; empty when python3 with numpy is unavailable.
inline std::string run_python(const std::string& script, const std::string& args) {
  const std::string python = SILO_PYTHON3;
  if (python.empty()) return {};
  const auto py = write_file("check.py", script);
  const auto out = temp_path("out.txt");
  const std::string cmd = python + " " + py.string() + " " + args + " > " + out.string() + " 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    ADD_FAILURE() << "python failed: " << slurp(out);
    return {};
  }
  return slurp(out);
}

}  // namespace silo::calibration::test
