#pragma once
// Small helpers shared by tests: a temporary folder and running a shell command.
#include <cstdio>
#include <cstdlib>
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

#ifdef SILO_PYTHON3
// Whether the tests' python3 imports every module of `modules` ("numpy, scipy.signal"). A missing
// reference is a skip; once it is installed, a reference script that fails is a test failure.
inline bool python_has(const std::string& modules) {
  const std::string python = SILO_PYTHON3;
  if (python.empty()) return false;
  return std::system((python + " -c 'import " + modules + "' >/dev/null 2>&1").c_str()) == 0;
}
#endif

// The whole text of a file ("" when it cannot be read).
inline std::string read_text(const std::filesystem::path& p) {
  std::FILE* f = std::fopen(p.c_str(), "rb");
  if (!f) return {};
  std::string out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
  std::fclose(f);
  return out;
}

#ifdef SILO_CLI
// The silo binary run in `dir` as a user runs it: exit code, standard output and error apart.
struct SiloRun {
  int code = -1;
  std::string out, err;
};
inline SiloRun run_silo(const std::string& args, const std::filesystem::path& dir) {
  const std::string cmd = "cd '" + dir.string() + "' && " + SILO_CLI + " " + args + " >out.txt 2>err.txt";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_text(dir / "out.txt"), read_text(dir / "err.txt")};
}
#endif
