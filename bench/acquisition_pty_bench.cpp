// Acquisition benchmarks through a real pseudo-terminal pair, with `silo acquire --port` as a
// separate process on the slave side (the real serial path):
//   throughput  frames pushed as fast as the pty takes them; sustained rate, loss, duplicates
//   cpu         the recorder's CPU share (user + system, from wait4) at a paced 1 kHz
//   soak        3.6 million frames (one hour at 1 kHz of device time, sent faster than real time):
//               every sequence number exactly once
// Usage: acquisition_pty_bench [throughput|cpu|soak|all] [--frames N] [--seconds S] [--dir DIR]
// Prints a markdown table (bench/README-acquisition.md).
#include <fcntl.h>
#include <pty.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "silo/acquisition/protocol.hpp"
#include "silo/core/results.hpp"

extern char** environ;
namespace fs = std::filesystem;
namespace sa = silo::acquisition;
namespace sr = silo::results;
using Clock = std::chrono::steady_clock;

namespace {

sa::Frame make_frame(std::uint32_t seq) {
  sa::Frame f;
  f.sequence = seq;
  f.t_us = seq * 1000u;  // 1 kHz device time, whatever the sending rate
  f.channels = 2;
  f.counts[0] = static_cast<std::int32_t>((seq * 2654435761u) % 16000000u) - 8000000;
  f.counts[1] = static_cast<std::int32_t>(seq % 4000000u) * 2 - 4000000;
  return f;
}

struct Pty {
  int master = -1, slave = -1;
  std::string name;
  Pty() {
    char buf[128];
    if (::openpty(&master, &slave, buf, nullptr, nullptr) != 0) {
      std::perror("openpty");
      std::exit(1);
    }
    name = buf;
    // Not inherited by the recorder process: its only end must be the slave it opens itself.
    ::fcntl(master, F_SETFD, FD_CLOEXEC);
    ::fcntl(slave, F_SETFD, FD_CLOEXEC);
    termios t{};
    ::tcgetattr(slave, &t);
    ::cfmakeraw(&t);
    ::tcsetattr(slave, TCSANOW, &t);
  }
  ~Pty() {
    ::close(master);
    ::close(slave);
  }
  void write_all(const std::uint8_t* p, std::size_t n) const {
    while (n > 0) {
      const ssize_t w = ::write(master, p, n);
      if (w <= 0) {
        std::perror("write");
        std::exit(1);
      }
      p += w;
      n -= static_cast<std::size_t>(w);
    }
  }
};

pid_t spawn_acquire(const Pty& pty, const fs::path& out) {
  std::vector<std::string> args = {SILO_CLI, "acquire", "--port", pty.name, "-o", out.string(), "--quiet",
                                   "--silence-timeout", "5"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawn(&pid, SILO_CLI, nullptr, nullptr, argv.data(), environ) != 0) {
    std::perror("posix_spawn");
    std::exit(1);
  }
  const fs::path partial = sr::partial_path_for(out);
  while (!fs::exists(partial)) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  return pid;
}

struct Finished {
  int status = 0;
  double cpu_s = 0;
};

Finished stop_and_wait(pid_t pid) {
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // let it drain the pty
  ::kill(pid, SIGINT);
  Finished f;
  rusage ru{};
  ::wait4(pid, &f.status, 0, &ru);
  f.cpu_s = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
            1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  return f;
}

struct Check {
  std::uint64_t frames = 0, missing = 0, duplicates = 0, wrong = 0;
};

// Every sequence number 0..n-1 exactly once, in order, with the counts that were sent.
Check check_file(const fs::path& out, std::uint32_t n) {
  Check c;
  const auto run = sr::read(out);
  const auto& seq = run.raw->sequence;
  const auto* a = run.raw->find("basal_force");
  const auto* b = run.raw->find("discharged_mass");
  c.frames = seq.size();
  std::vector<std::uint8_t> seen(n, 0);
  for (std::size_t i = 0; i < seq.size(); ++i) {
    if (seq[i] >= n) {
      ++c.wrong;
      continue;
    }
    if (seen[seq[i]]++) ++c.duplicates;
    const auto ref = make_frame(seq[i]);
    if (a->counts[i] != ref.counts[0] || b->counts[i] != ref.counts[1]) ++c.wrong;
  }
  for (std::uint32_t s = 0; s < n; ++s) c.missing += seen[s] == 0;
  return c;
}

// Sends n frames; rate_hz = 0: as fast as the pty takes them. Returns the sending time (s).
double emit(const Pty& pty, std::uint32_t n, double rate_hz) {
  std::vector<std::uint8_t> buf;
  buf.reserve(1 << 16);
  const auto start = Clock::now();
  std::uint32_t next = 0;
  while (next < n) {
    std::uint32_t until = n;
    if (rate_hz > 0) {
      const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
      until = std::min<std::uint32_t>(n, static_cast<std::uint32_t>(elapsed * rate_hz) + 1);
    } else {
      until = std::min<std::uint32_t>(n, next + 1024);
    }
    buf.clear();
    for (; next < until; ++next) sa::encode_frame(make_frame(next), buf);
    pty.write_all(buf.data(), buf.size());
    if (rate_hz > 0) std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void row(const char* what, std::uint32_t n, double seconds, double rate, const Check& c, const std::string& extra) {
  std::printf("| %-10s | %9u | %8.2f | %10.0f | %7llu | %7llu | %6llu | %s |\n", what, n, seconds, rate,
              static_cast<unsigned long long>(c.missing), static_cast<unsigned long long>(c.duplicates),
              static_cast<unsigned long long>(c.wrong), extra.c_str());
  std::fflush(stdout);
}

void throughput(const fs::path& dir, std::uint32_t n) {
  Pty pty;
  const fs::path out = dir / "throughput.h5";
  const pid_t pid = spawn_acquire(pty, out);
  const double t = emit(pty, n, 0);
  const auto f = stop_and_wait(pid);
  const auto c = check_file(out, n);
  row("throughput", n, t, n / t, c,
      "exit " + std::to_string(WEXITSTATUS(f.status)) + ", recorder CPU " + std::to_string(f.cpu_s / t * 100).substr(0, 5) +
          " % of a core");
  fs::remove(out);
}

void cpu_at_1khz(const fs::path& dir, double seconds) {
  Pty pty;
  const fs::path out = dir / "cpu.h5";
  const pid_t pid = spawn_acquire(pty, out);
  const auto n = static_cast<std::uint32_t>(seconds * 1000);
  const double t = emit(pty, n, 1000);
  const auto f = stop_and_wait(pid);
  const auto c = check_file(out, n);
  char extra[128];
  std::snprintf(extra, sizeof extra, "recorder CPU %.2f %% of a core (%.3f s user+sys over %.1f s)",
                100 * f.cpu_s / (t + 0.3), f.cpu_s, t + 0.3);
  row("cpu 1 kHz", n, t, n / t, c, extra);
  fs::remove(out);
}

void soak(const fs::path& dir, std::uint32_t n) {
  Pty pty;
  const fs::path out = dir / "soak.h5";
  const pid_t pid = spawn_acquire(pty, out);
  const double t = emit(pty, n, 0);
  const auto f = stop_and_wait(pid);
  const auto c = check_file(out, n);
  row("soak", n, t, n / t, c,
      "file " + std::to_string(fs::file_size(out) >> 20) + " MiB, exit " + std::to_string(WEXITSTATUS(f.status)));
  fs::remove(out);
}

}  // namespace

int main(int argc, char** argv) {
  std::string what = argc > 1 ? argv[1] : "all";
  std::uint32_t frames = 0;
  double seconds = 10;
  fs::path dir = fs::temp_directory_path() / "silo_acquisition_bench";
  for (int i = 2; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--frames")) frames = static_cast<std::uint32_t>(std::stoul(argv[i + 1]));
    if (!std::strcmp(argv[i], "--seconds")) seconds = std::stod(argv[i + 1]);
    if (!std::strcmp(argv[i], "--dir")) dir = argv[i + 1];
  }
  fs::create_directories(dir);
  std::printf("| test       |    frames | send (s) | frames/s   | missing | dupl.   | wrong  | notes |\n");
  std::printf("|------------|-----------|----------|------------|---------|---------|--------|-------|\n");
  if (what == "throughput" || what == "all") throughput(dir, frames ? frames : 1000000);
  if (what == "cpu" || what == "all") cpu_at_1khz(dir, seconds);
  if (what == "soak" || what == "all") soak(dir, frames && what == "soak" ? frames : 3600000);
  return 0;
}
