#pragma once
// A pseudo-terminal pair in raw mode for the tests that drive `silo acquire --port` as a device
// would: the test writes frames to `master`, the recorder opens `name` (the slave) itself.
#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

struct PtyPair {
  int master = -1, slave = -1;
  std::string name;
  PtyPair() {
    char buf[128];
    if (::openpty(&master, &slave, buf, nullptr, nullptr) != 0) throw std::runtime_error("openpty failed");
    name = buf;
    // Not inherited by the recorder process: its only end must be the slave it opens itself.
    ::fcntl(master, F_SETFD, FD_CLOEXEC);
    ::fcntl(slave, F_SETFD, FD_CLOEXEC);
    termios t{};
    ::tcgetattr(slave, &t);
    ::cfmakeraw(&t);
    ::tcsetattr(slave, TCSANOW, &t);
  }
  ~PtyPair() {
    close_master();
    if (slave >= 0) ::close(slave);
  }
  PtyPair(const PtyPair&) = delete;
  PtyPair& operator=(const PtyPair&) = delete;
  void close_master() {
    if (master >= 0) ::close(master);
    master = -1;
  }
  // Writes every byte (false when the other end has gone).
  bool write_all(const std::vector<std::uint8_t>& bytes) const {
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(master, bytes.data() + done, bytes.size() - done);
      if (n <= 0) return false;
      done += static_cast<std::size_t>(n);
    }
    return true;
  }
};
