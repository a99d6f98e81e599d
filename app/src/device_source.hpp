#pragma once
// Where the rig's frames come from, as the CLI names it: one struct and one opener shared by
// `silo acquire` and `silo calibrate load-cell`, so both read a serial device, a TCP stream
// (HOST:PORT, parsed and checked by acquisition::open_tcp) and a raw byte log alike. The simulated
// sources differ (a whole rig, a calibration bench) and each command builds its own.
#include <memory>
#include <string>

#include "silo/acquisition/source.hpp"
#include "silo/core/error.hpp"

namespace silo::app {

struct DeviceSource {
  std::string serial;      // --port (acquire), --device (calibrate load-cell)
  std::string tcp;         // --tcp HOST:PORT
  std::string replay;      // --replay FILE, a raw byte log (silo acquire --raw-log)
  unsigned baud = 921600;  // of the serial device (ignored by USB CDC and ptys)
  double replay_rate = 0;  // bytes/s of --replay; 0: as fast as possible
  bool simulate = false;   // --simulate

  // A source whose --replay is paced at `bytes_per_second` unless the user says otherwise.
  static DeviceSource paced(double bytes_per_second) {
    DeviceSource s;
    s.replay_rate = bytes_per_second;
    return s;
  }

  // How many of the sources were given (a command wants one, or one or none).
  int given() const { return !serial.empty() + !tcp.empty() + !replay.empty() + simulate; }

  // Opens the one non-simulated source given.
  std::unique_ptr<acquisition::ByteSource> open() const {
    if (!serial.empty()) return acquisition::open_serial({serial, baud});
    if (!tcp.empty()) return acquisition::open_tcp(tcp);
    if (!replay.empty()) return acquisition::open_replay(replay, replay_rate);
    throw ConfigError("no device source given (a serial device, --tcp HOST:PORT or --replay FILE)");
  }
};

}  // namespace silo::app
