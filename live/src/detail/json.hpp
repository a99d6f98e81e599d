#pragma once
// A few helpers to write JSON by hand: the page's data are flat arrays of numbers.
#include <charconv>
#include <cmath>
#include <span>
#include <string>
#include <string_view>

namespace silo::live::detail {

inline void append_number(std::string& out, double v, int precision = 7) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buf[32];
  // precision 0: the shortest representation that round-trips
  const auto r = precision > 0 ? std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, precision)
                               : std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

inline void append_array(std::string& out, std::span<const double> values, int precision = 7) {
  out += '[';
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i) out += ',';
    append_number(out, values[i], precision);
  }
  out += ']';
}

inline void append_string(std::string& out, std::string_view s) {
  out += '"';
  for (const char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  out += '"';
}

// "key": (with a leading comma unless first)
inline void append_key(std::string& out, std::string_view key, bool first = false) {
  if (!first) out += ',';
  append_string(out, key);
  out += ':';
}

}  // namespace silo::live::detail
