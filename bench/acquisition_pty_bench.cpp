// Acquisition benchmarks through a real pseudo-terminal pair, with `silo acquire --port` as a
// separate process on the slave side (the real serial path):
//   throughput  frames pushed as fast as the pty takes them; sustained rate, loss, duplicates
//   cpu         the recorder's CPU share (user + system, from wait4) at a paced 1 kHz
//   soak        3.6 million frames (one hour at 1 kHz of device time, sent faster than real time):
//               every sequence number exactly once
//   serve       the cost of `--serve` (docs/live-view.md): the cpu run without it, then with it and
//               --pages N headless chromium pages open (the difference is the server's share)
// Usage: acquisition_pty_bench [throughput|cpu|soak|serve|all] [--frames N] [--seconds S] [--dir DIR]
//                              [--pages N] [--repeat R]
// Prints a markdown table (bench/README-acquisition.md).
#include <fcntl.h>
#include <netinet/in.h>
#include <pty.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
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

pid_t spawn(const std::vector<std::string>& args_in, bool quiet_output = false) {
  std::vector<std::string> args = args_in;
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  if (quiet_output) {
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  }
  pid_t pid = -1;
  if (posix_spawn(&pid, args[0].c_str(), &fa, nullptr, argv.data(), environ) != 0) {
    std::perror("posix_spawn");
    std::exit(1);
  }
  posix_spawn_file_actions_destroy(&fa);
  return pid;
}

pid_t spawn_acquire(const Pty& pty, const fs::path& out, const std::vector<std::string>& extra = {},
                    const char* silence_timeout = "5") {
  std::vector<std::string> args = {SILO_CLI,  "acquire",           "--port",       pty.name, "-o", out.string(),
                                   "--quiet", "--silence-timeout", silence_timeout};
  args.insert(args.end(), extra.begin(), extra.end());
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

// Open pages of a --serve recorder ("pages" in /api/status); -1 when it does not answer.
int open_pages(int port) {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  int pages = -1;
  if (::connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
    const char req[] = "GET /api/status HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n";
    if (::write(s, req, sizeof req - 1) > 0) {
      std::string reply;
      char buf[4096];
      for (ssize_t r; (r = ::read(s, buf, sizeof buf)) > 0;) reply.append(buf, static_cast<std::size_t>(r));
      const auto at = reply.find("\"pages\":");
      if (at != std::string::npos) pages = std::atoi(reply.c_str() + at + 8);
    }
  }
  ::close(s);
  return pages;
}

// CPU seconds (user + system) of the process's threads named `name` (/proc/PID/task/*/stat).
double thread_cpu_s(pid_t pid, const std::string& name) {
  double ticks = 0;
  std::error_code ec;
  for (const auto& task : fs::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
    std::FILE* f = std::fopen((task.path() / "stat").c_str(), "r");
    if (!f) continue;
    char buf[1024];
    const std::size_t n = std::fread(buf, 1, sizeof buf - 1, f);
    std::fclose(f);
    buf[n] = 0;
    const std::string stat(buf);
    const auto open = stat.find('('), close = stat.rfind(')');
    if (open == std::string::npos || close == std::string::npos || stat.substr(open + 1, close - open - 1) != name)
      continue;
    // After ") ": state is field 3; utime and stime are fields 14 and 15.
    unsigned long utime = 0, stime = 0;
    const char* p = buf + close + 2;
    for (int field = 3; field < 14 && *p; ++field) p = std::strchr(p, ' ') + 1;
    std::sscanf(p, "%lu %lu", &utime, &stime);
    ticks += static_cast<double>(utime + stime);
  }
  return ticks / static_cast<double>(::sysconf(_SC_CLK_TCK));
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
      "exit " + std::to_string(WEXITSTATUS(f.status)) + ", recorder CPU " +
          std::to_string(f.cpu_s / t * 100).substr(0, 5) + " % of a core");
  fs::remove(out);
}

// The paced 1 kHz run; with pages > 0 the recorder serves its page (--serve) and that many headless
// chromium pages stay open on it for the whole run.
struct CpuRun {
  double share = 0;         // % of a core over the recorder's life
  double cpu_s = 0;         // user + system
  double send_s = 0;        // the paced 1 kHz part
  double server_cpu_s = 0;  // the server's own threads ("silo-live"), read just before the stop
};
CpuRun cpu_at_1khz(const fs::path& dir, double seconds, int pages = -1) {
  Pty pty;
  const fs::path out = dir / "cpu.h5";
  const int port = 18000 + static_cast<int>(::getpid() % 2000);
  std::vector<std::string> extra;
  if (pages >= 0) {
    extra = {"--serve", "127.0.0.1:" + std::to_string(port), "--serve-linger", "0"};
  }
  const auto born = Clock::now();
  // The pages may take a while to start on a loaded machine: the watchdog waits for them.
  const pid_t pid = spawn_acquire(pty, out, extra, pages > 0 ? "60" : "5");
  std::vector<pid_t> browsers;
  for (int k = 0; k < pages; ++k) {
    const fs::path profile = dir / ("chromium-" + std::to_string(k));
    fs::remove_all(profile);
    browsers.push_back(spawn({"/usr/bin/chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                              "--no-first-run", "--disable-background-networking", "--disable-component-update",
                              "--disable-sync", "--user-data-dir=" + profile.string(), "--remote-debugging-port=0",
                              "--window-size=1200,1000", "http://127.0.0.1:" + std::to_string(port) + "/"},
                             true));
  }
  // Every page must be open (its event stream connected) before the frames flow.
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  while (pages > 0 && open_pages(port) < pages && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  if (pages > 0 && open_pages(port) < pages) {
    std::fprintf(stderr, "serve: only %d of %d pages connected\n", open_pages(port), pages);
    std::exit(1);
  }
  const auto n = static_cast<std::uint32_t>(seconds * 1000);
  const double t = emit(pty, n, 1000);
  const int pages_at_end = pages > 0 ? open_pages(port) : 0;
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // as stop_and_wait: the drain
  const double server_cpu = pages >= 0 ? thread_cpu_s(pid, "silo-live") : 0;
  const auto f = stop_and_wait(pid);
  const double lifetime = std::chrono::duration<double>(Clock::now() - born).count();
  for (const pid_t b : browsers) {
    ::kill(b, SIGTERM);
    ::waitpid(b, nullptr, 0);
  }
  const auto c = check_file(out, n);
  char notes[200];
  // Over the recorder's whole life (start-up, waiting for the pages, the run, the drain).
  const double share = 100 * f.cpu_s / lifetime;
  std::snprintf(notes, sizeof notes, "recorder CPU %.2f %% of a core (%.3f s user+sys over %.1f s)%s", share, f.cpu_s,
                lifetime,
                pages < 0 ? ""
                          : (", --serve, " + std::to_string(pages_at_end) + " pages open at the end; server threads " +
                             std::to_string(server_cpu).substr(0, 5) + " s")
                                .c_str());
  row(pages < 0 ? "cpu 1 kHz" : ("serve " + std::to_string(pages) + " pg").c_str(), n, t, n / t, c, notes);
  fs::remove(out);
  return {share, f.cpu_s, t, server_cpu};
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
  int pages = 2, repeat = 3;
  for (int i = 2; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--pages")) pages = std::stoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--repeat")) repeat = std::stoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--frames")) frames = static_cast<std::uint32_t>(std::stoul(argv[i + 1]));
    if (!std::strcmp(argv[i], "--seconds")) seconds = std::stod(argv[i + 1]);
    if (!std::strcmp(argv[i], "--dir")) dir = argv[i + 1];
  }
  fs::create_directories(dir);
  std::printf("| test       |    frames | send (s) | frames/s   | missing | dupl.   | wrong  | notes |\n");
  std::printf("|------------|-----------|----------|------------|---------|---------|--------|-------|\n");
  if (what == "throughput" || what == "all") throughput(dir, frames ? frames : 1000000);
  if (what == "cpu" || what == "all") cpu_at_1khz(dir, seconds);  // share over the recorder's life
  if (what == "soak" || what == "all") soak(dir, frames && what == "soak" ? frames : 3600000);
  if (what == "serve") {
    // Alternating runs, so that a change of the machine's load hits both sides alike.
    double without = 0, with = 0, extra_cpu = 0, send = 0, server = 0;
    for (int r = 0; r < repeat; ++r) {
      const auto a = cpu_at_1khz(dir, seconds);
      const auto b = cpu_at_1khz(dir, seconds, pages);
      without += a.share;
      with += b.share;
      extra_cpu += b.cpu_s - a.cpu_s;
      send += a.send_s;
      server += b.server_cpu_s;
    }
    std::printf(
        "\nmean over %d pairs: %.2f %% of a core without --serve, %.2f %% with it and %d page(s) open "
        "(shares of each recorder's life)\n",
        repeat, without / repeat, with / repeat, pages);
    // The bound: every extra CPU second of the --serve run (serving the page to each browser, the
    // recorder idling while they load, the pump, the streams) charged to the 1 kHz part alone.
    std::printf("extra CPU of the --serve runs: %.3f s per %.0f s at 1 kHz = at most %.2f %% of a core\n",
                extra_cpu / repeat, send / repeat, 100 * extra_cpu / send);
    std::printf(
        "the server's own threads (silo-live: pump, listener, page streams): %.3f s per %.0f s = %.2f %% "
        "of a core\n",
        server / repeat, send / repeat, 100 * server / send);
  }
  return 0;
}
