// Fuzz target: the binary frame parser. The whole input is parsed at once and again in chunks cut
// where the input's first byte says; both must agree (the parser is chunking-invariant), and the
// counters must add up.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "silo/acquisition/parser.hpp"

using namespace silo::acquisition;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::size_t chunk = 1 + data[0] % 37;
  ParserOptions options;
  options.format = WireFormat::binary;
  options.expected_channels = (data[0] & 0x80) ? 2 : 0;
  options.max_events = 64;
  const std::span<const std::uint8_t> bytes(data + 1, size - 1);

  const ParseResult whole = parse_bytes(bytes, options);
  FrameParser parser(options);
  std::vector<Sample> samples;
  for (std::size_t at = 0; at < bytes.size(); at += chunk)
    parser.feed(bytes.subspan(at, std::min(chunk, bytes.size() - at)), samples);
  parser.finish();

  if (samples.size() != whole.samples.size()) std::abort();
  for (std::size_t i = 0; i < samples.size(); ++i)
    if (samples[i].frame.sequence != whole.samples[i].frame.sequence || samples[i].time_us != whole.samples[i].time_us)
      std::abort();
  const ParserCounters& c = parser.counters();
  if (c.frames != samples.size() || c.bytes != bytes.size()) std::abort();
  if (c.bytes_discarded > c.bytes) std::abort();
  if (parser.pending_bytes() != 0) std::abort();  // finish() consumes everything
  for (const Sample& s : samples)
    if (s.frame.channels < 1 || s.frame.channels > max_channels) std::abort();
  return 0;
}
