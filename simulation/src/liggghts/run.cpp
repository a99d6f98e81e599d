// Running a deck locally: mpirun -np N liggghts -in in.silo, in the deck folder.
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "silo/core/error.hpp"
#include "silo/simulation/liggghts.hpp"

namespace silo::simulation::liggghts {

namespace fs = std::filesystem;

namespace {

std::string find_on_path(const std::string& name) {
  if (name.find('/') != std::string::npos) return fs::exists(name) ? name : std::string();
  const char* path = std::getenv("PATH");
  if (!path) return {};
  std::stringstream dirs(path);
  for (std::string dir; std::getline(dirs, dir, ':');) {
    if (dir.empty()) continue;
    const fs::path p = fs::path(dir) / name;
    if (fs::exists(p) && ::access(p.c_str(), X_OK) == 0) return p.string();
  }
  return {};
}

std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return q + "'";
}

// The first LIGGGHTS "ERROR" line of a log or screen file, if any.
std::string first_error(const fs::path& file) {
  std::ifstream in(file);
  for (std::string l; std::getline(in, l);)
    if (l.rfind("ERROR", 0) == 0) return l;
  return {};
}

// The first non-empty line of a file (mpirun's own complaint), shortened to one line.
std::string first_line(const fs::path& file) {
  std::ifstream in(file);
  for (std::string l; std::getline(in, l);)
    if (l.find_first_not_of(" \t\r") != std::string::npos) return l.size() > 160 ? l.substr(0, 160) + "..." : l;
  return {};
}

}  // namespace

bool available(const std::string& executable) { return !find_on_path(executable).empty(); }

double run_deck(const fs::path& directory, const RunOptions& o) {
  if (o.processes < 1) throw ConfigError("--np must be >= 1");
  if (!fs::exists(directory / "in.silo"))
    throw InputError(directory.string() + ": no in.silo here; write a deck with `silo simulate --engine liggghts`");
  if (!available(o.executable))
    throw ConfigError(o.executable + " not found on PATH; install with scripts/setup.sh --with-liggghts");
  if (!available(o.mpirun))
    throw ConfigError(o.mpirun + " not found on PATH; install with scripts/setup.sh --with-liggghts (openmpi-bin)");
  // A rerun starts clean: a dump or log line left from an earlier run would be imported as this one's.
  for (const char* f : {"log.liggghts", "screen.txt", "mpirun.txt", "discharge.txt"}) fs::remove(directory / f);
  if (fs::is_directory(directory / "dump"))
    for (const auto& e : fs::directory_iterator(directory / "dump"))
      if (e.path().extension() == ".txt") fs::remove(e.path());
  fs::create_directories(directory / "dump");
  std::string cmd = "cd " + quoted(fs::absolute(directory).string()) + " && " + quoted(o.mpirun);
  if (::geteuid() == 0) cmd += " --allow-run-as-root";
  cmd += " -np " + std::to_string(o.processes) + " " + quoted(o.executable) + " -in in.silo -log log.liggghts";
  if (o.quiet) cmd += " -screen screen.txt > mpirun.txt 2>&1";
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(cmd.c_str());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (status != 0) {
    std::string why = first_error(directory / "log.liggghts");
    if (why.empty()) why = first_error(directory / "screen.txt");
    fs::path see = directory / "log.liggghts";
    if (!fs::exists(see)) see = directory / (o.quiet ? "mpirun.txt" : "screen.txt");
    if (why.empty() && o.quiet) why = first_line(directory / "mpirun.txt");
    if (why.empty() && WIFEXITED(status)) why = "exit status " + std::to_string(WEXITSTATUS(status));
    if (why.empty()) why = "terminated";
    throw NumericalError("LIGGGHTS failed in " + directory.string() + " (" + why + "); see " + see.string());
  }
  return seconds;
}

}  // namespace silo::simulation::liggghts
