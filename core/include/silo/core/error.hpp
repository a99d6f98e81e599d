#pragma once
// The error types of silo. Exceptions are for I/O, configuration and bad input; the 1 kHz
// acquisition path never throws per sample (it counts, and logs events instead).
#include <stdexcept>
#include <string>

namespace silo {

// Base of every error silo reports. what() is a single line meant for the user.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Malformed outside input: a data file, a frame, a CSV line. The message names the file/line/frame.
class InputError : public Error {
 public:
  using Error::Error;
};

// A results file that cannot be read or written (not HDF5, truncated, unknown major version).
class FormatError : public Error {
 public:
  using Error::Error;
};

// An invalid option, configuration key or combination of options.
class ConfigError : public Error {
 public:
  using Error::Error;
};

// A device that cannot be opened, went silent or was unplugged.
class DeviceError : public Error {
 public:
  using Error::Error;
};

// A numerical procedure that cannot produce a meaningful answer on the data it was given.
class NumericalError : public Error {
 public:
  using Error::Error;
};

}  // namespace silo
