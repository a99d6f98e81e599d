#pragma once
// Small helpers shared by tests: a temporary folder and running a shell command.
#include <cstdio>
#include <filesystem>
#include <random>
#include <stdexcept>
#include <string>

struct TempDir {
  std::filesystem::path path;
  TempDir() {
    std::random_device rd;
    path = std::filesystem::temp_directory_path() / ("silo-test-" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::permissions(path, std::filesystem::perms::owner_all, ec);
    std::filesystem::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

// Runs a command through the shell and returns its standard output.
inline std::string run_command(const std::string& cmd, int* exit_code = nullptr) {
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) throw std::runtime_error("cannot run " + cmd);
  std::string out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  int st = ::pclose(p);
  if (exit_code) *exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return out;
}

// A command's exit status (128 + signal when killed) and its standard output and error together.
struct CommandRun {
  int status = -1;
  std::string output;
};
inline CommandRun run_shell(const std::string& cmd) {
  CommandRun r;
  r.output = run_command(cmd + " 2>&1", &r.status);
  return r;
}
