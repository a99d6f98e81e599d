#pragma once
// Byte sources for the recorder: a serial device (POSIX termios; USB serial adapters and
// pseudo-terminals alike), a TCP stream, the replay of a recorded raw byte file, and the built-in
// simulated device (simulated_device.hpp). Opening throws DeviceError; reading never throws.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace silo::acquisition {

enum class ReadStatus {
  data,     // bytes were read
  timeout,  // nothing within the timeout (a silent device)
  hangup,   // the other end is gone for now (unplugged pty: reads as "no data" too)
  end,      // a finite source is exhausted (replay, closed TCP stream)
  error,    // an I/O error; message says which
};

struct ReadResult {
  ReadStatus status = ReadStatus::timeout;
  std::size_t bytes = 0;
  std::string message;
};

class ByteSource {
 public:
  virtual ~ByteSource() = default;
  // Reads up to buffer.size() bytes, waiting at most `timeout`.
  virtual ReadResult read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) = 0;
  // One line for the results file's `device` attribute ("serial /dev/ttyACM0 921600 baud").
  virtual std::string describe() const = 0;
};

struct SerialOptions {
  std::string port;        // /dev/ttyACM0, /dev/ttyUSB0, /dev/pts/N
  unsigned baud = 921600;  // ignored by USB CDC devices and ptys
};
std::unique_ptr<ByteSource> open_serial(const SerialOptions& options);

// host:port
std::unique_ptr<ByteSource> open_tcp(const std::string& host, unsigned port);
// "HOST:PORT" as given to --tcp (the port 1..65535, the last ':' splits, so "[::1]:5000" works):
// opens it; a malformed text is a ConfigError naming it.
std::unique_ptr<ByteSource> open_tcp(const std::string& host_port);

// A recorded raw byte stream (e.g. written by `silo acquire --raw-log`). `bytes_per_second` > 0
// paces the replay like the original device; 0 replays as fast as the recorder takes it.
std::unique_ptr<ByteSource> open_replay(const std::filesystem::path& file, double bytes_per_second = 0);

// Serial ports the system knows (libserialport), with a description, e.g. for `silo acquire --list`.
struct PortInfo {
  std::string name;
  std::string description;
};
std::vector<PortInfo> list_serial_ports();

}  // namespace silo::acquisition
