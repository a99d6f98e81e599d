#include "silo/acquisition/source.hpp"

#include <fcntl.h>
#include <libserialport.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <thread>

#include "silo/core/error.hpp"

namespace silo::acquisition {

namespace {

std::string errno_text(int err) { return std::strerror(err); }

// Polls one descriptor and reads what is there. EIO / POLLHUP / read()==0 on a tty are "hangup":
// for a pty whose master closed and for an unplugged adapter alike, the recorder's watchdog decides.
ReadResult poll_read(int fd, std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout, bool is_tty) {
  pollfd p{fd, POLLIN, 0};
  const int r = ::poll(&p, 1, static_cast<int>(timeout.count()));
  if (r == 0) return {ReadStatus::timeout, 0, {}};
  if (r < 0) {
    if (errno == EINTR) return {ReadStatus::timeout, 0, {}};
    return {ReadStatus::error, 0, "poll: " + errno_text(errno)};
  }
  const ssize_t n = ::read(fd, buffer.data(), buffer.size());
  if (n > 0) return {ReadStatus::data, static_cast<std::size_t>(n), {}};
  if (n == 0) return {is_tty ? ReadStatus::hangup : ReadStatus::end, 0, is_tty ? "hang-up" : "end of stream"};
  if (errno == EAGAIN || errno == EINTR) return {ReadStatus::timeout, 0, {}};
  if (errno == EIO || errno == ENODEV || errno == ENXIO) return {ReadStatus::hangup, 0, errno_text(errno)};
  return {ReadStatus::error, 0, "read: " + errno_text(errno)};
}

speed_t baud_constant(unsigned baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 921600: return B921600;
    case 1000000: return B1000000;
    case 2000000: return B2000000;
    case 3000000: return B3000000;
    case 4000000: return B4000000;
    default: return B0;
  }
}

class FdSource : public ByteSource {
 public:
  FdSource(int fd, std::string description, bool is_tty)
      : fd_(fd), description_(std::move(description)), is_tty_(is_tty) {}
  ~FdSource() override {
    if (fd_ >= 0) ::close(fd_);
  }
  FdSource(const FdSource&) = delete;
  FdSource& operator=(const FdSource&) = delete;
  ReadResult read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) override {
    ReadResult r = poll_read(fd_, buffer, timeout, is_tty_);
    if (r.status == ReadStatus::hangup) {
      // A hung-up tty polls readable forever: wait out the timeout instead of spinning.
      std::this_thread::sleep_for(timeout);
    }
    return r;
  }
  std::string describe() const override { return description_; }

 private:
  int fd_;
  std::string description_;
  bool is_tty_;
};

class ReplaySource : public ByteSource {
 public:
  ReplaySource(const std::filesystem::path& file, double bytes_per_second)
      : in_(file, std::ios::binary), file_(file), rate_(bytes_per_second), start_(std::chrono::steady_clock::now()) {
    if (!in_) throw DeviceError("cannot open replay file " + file.string());
  }
  ReadResult read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) override {
    std::size_t want = buffer.size();
    if (rate_ > 0) {
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
      const auto allowed = static_cast<std::uint64_t>(elapsed * rate_);
      if (allowed <= sent_) {
        std::this_thread::sleep_for(std::min(timeout, std::chrono::milliseconds(2)));
        return {ReadStatus::timeout, 0, {}};
      }
      want = std::min<std::size_t>(want, static_cast<std::size_t>(allowed - sent_));
    }
    in_.read(reinterpret_cast<char*>(buffer.data()), static_cast<std::streamsize>(want));
    const auto n = static_cast<std::size_t>(in_.gcount());
    sent_ += n;
    if (n == 0) return {ReadStatus::end, 0, "end of replay file"};
    return {ReadStatus::data, n, {}};
  }
  std::string describe() const override { return "replay " + file_.string(); }

 private:
  std::ifstream in_;
  std::filesystem::path file_;
  double rate_;
  std::chrono::steady_clock::time_point start_;
  std::uint64_t sent_ = 0;
};

}  // namespace

std::unique_ptr<ByteSource> open_serial(const SerialOptions& options) {
  const int fd = ::open(options.port.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) throw DeviceError("cannot open serial port " + options.port + ": " + errno_text(errno));
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) {
    const int err = errno;
    ::close(fd);
    throw DeviceError(options.port + " is not a serial device: " + errno_text(err));
  }
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  const speed_t speed = baud_constant(options.baud);
  if (speed == B0) {
    ::close(fd);
    throw DeviceError("unsupported baud rate " + std::to_string(options.baud) + " for " + options.port);
  }
  ::cfsetispeed(&tio, speed);
  ::cfsetospeed(&tio, speed);
  if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
    const int err = errno;
    ::close(fd);
    throw DeviceError("cannot configure " + options.port + ": " + errno_text(err));
  }
  ::tcflush(fd, TCIFLUSH);  // drop what the line discipline held before raw mode
  return std::make_unique<FdSource>(fd, "serial " + options.port + " " + std::to_string(options.baud) + " baud", true);
}

std::unique_ptr<ByteSource> open_tcp(const std::string& host_port) {
  const auto colon = host_port.rfind(':');
  const auto bad = [&] { return ConfigError("--tcp wants HOST:PORT, got '" + host_port + "'"); };
  if (colon == std::string::npos || colon == 0 || colon + 1 == host_port.size()) throw bad();
  const std::string digits = host_port.substr(colon + 1);
  if (digits.size() > 5 || digits.find_first_not_of("0123456789") != std::string::npos) throw bad();
  const unsigned long port = std::stoul(digits);
  if (port == 0 || port > 65535) throw bad();
  std::string host = host_port.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  return open_tcp(host, static_cast<unsigned>(port));
}

std::unique_ptr<ByteSource> open_tcp(const std::string& host, unsigned port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const std::string service = std::to_string(port);
  if (const int e = ::getaddrinfo(host.c_str(), service.c_str(), &hints, &res); e != 0) {
    throw DeviceError("cannot resolve " + host + ": " + ::gai_strerror(e));
  }
  int fd = -1;
  int last_errno = 0;
  for (addrinfo* a = res; a != nullptr; a = a->ai_next) {
    fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    if (::connect(fd, a->ai_addr, a->ai_addrlen) == 0) break;
    last_errno = errno;
    ::close(fd);
    fd = -1;
  }
  ::freeaddrinfo(res);
  if (fd < 0) throw DeviceError("cannot connect to " + host + ":" + service + ": " + errno_text(last_errno));
  return std::make_unique<FdSource>(fd, "tcp " + host + ":" + service, false);
}

std::unique_ptr<ByteSource> open_replay(const std::filesystem::path& file, double bytes_per_second) {
  return std::make_unique<ReplaySource>(file, bytes_per_second);
}

std::vector<PortInfo> list_serial_ports() {
  std::vector<PortInfo> out;
  sp_port** ports = nullptr;
  if (sp_list_ports(&ports) != SP_OK) return out;
  for (sp_port** p = ports; *p != nullptr; ++p) {
    const char* desc = sp_get_port_description(*p);
    out.push_back(PortInfo{sp_get_port_name(*p), desc ? desc : ""});
  }
  sp_free_port_list(ports);
  return out;
}

}  // namespace silo::acquisition
