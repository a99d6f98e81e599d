#include "detail/read_check.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string>

#include "silo/core/error.hpp"

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(undefined_behavior_sanitizer)
#define SILO_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define SILO_SANITIZED 1
#endif
#ifdef SILO_SANITIZED
#include <sanitizer/common_interface_defs.h>
#endif

namespace silo::results::detail {

namespace {
bool g_in_child = false;  // set in the child: its own reads are not checked again

constexpr int kChildOk = 0;
constexpr int kChildSiloError = 3;  // silo's own error: the parent repeats the read and reports it

[[noreturn]] void run_child(const std::function<void()>& read, unsigned seconds) {
  g_in_child = true;
  // The child dies of what it meets: the default action for crashes (not the handlers of a
  // sanitizer or fuzzer, which would report the parent's input as crashing), and SIGALRM ends it.
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT, SIGALRM}) signal(sig, SIG_DFL);
#ifdef SILO_SANITIZED
  __sanitizer_set_death_callback(nullptr);
#endif
  if (std::getenv("SILO_READ_CHECK_QUIET")) {
    const int null = open("/dev/null", O_WRONLY);
    if (null >= 0) dup2(null, STDERR_FILENO);
  }
  alarm(seconds);
  int code = kChildOk;
  try {
    read();
  } catch (const silo::Error&) {
    code = kChildSiloError;
  } catch (...) {
    code = kChildSiloError;  // std::bad_alloc and the like: the parent meets them too
  }
  _exit(code);  // no atexit handlers, no stdio flush, no HDF5 shutdown of the parent's files
}
}  // namespace

unsigned read_check_seconds(std::uintmax_t bytes) {
  return 60u + static_cast<unsigned>(bytes / (100u * 1024u * 1024u)) * 10u;
}

void check_read_in_child(const std::filesystem::path& path, const std::function<void()>& read, unsigned seconds) {
  if (g_in_child) return;
  if (seconds == 0) {
    std::error_code ec;
    const auto bytes = std::filesystem::file_size(path, ec);
    seconds = read_check_seconds(ec ? 0 : bytes);
  }
  const pid_t pid = fork();
  if (pid < 0) return;  // no process to spare: read directly, as without the check
  if (pid == 0) run_child(read, seconds);
  int status = 0;
  pid_t r;
  do {
    r = waitpid(pid, &status, 0);
  } while (r < 0 && errno == EINTR);
  if (r < 0) return;
  const std::string name = path.string();
  if (WIFEXITED(status)) {
    const int code = WEXITSTATUS(status);
    if (code == kChildOk || code == kChildSiloError) return;
    throw FormatError(name + ": damaged HDF5 file: reading it failed inside the HDF5 library (check process exit code " +
                      std::to_string(code) + "); nothing was read");
  }
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    switch (sig) {
      case SIGALRM:
        throw FormatError(name + ": damaged HDF5 file: reading it did not finish within " + std::to_string(seconds) +
                          " s (or the disk is very slow); nothing was read");
      case SIGSEGV:
      case SIGBUS:
      case SIGFPE:
      case SIGILL:
      case SIGABRT:
        throw FormatError(name + ": damaged HDF5 file: reading it crashed the HDF5 library (" + strsignal(sig) +
                          ", in a separate check process); nothing was read");
      default:
        throw FormatError(name + ": reading was stopped (" + std::string(strsignal(sig)) + ")");
    }
  }
}

}  // namespace silo::results::detail
