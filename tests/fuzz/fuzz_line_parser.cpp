// Fuzz target: the ASCII line form of the wire protocol ("seq,t_us,ch0,...\n"), whole and chunked.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "silo/acquisition/parser.hpp"

using namespace silo::acquisition;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::size_t chunk = 1 + data[0] % 23;
  ParserOptions options;
  options.format = WireFormat::ascii;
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
    if (samples[i].frame.sequence != whole.samples[i].frame.sequence ||
        samples[i].frame.counts != whole.samples[i].frame.counts)
      std::abort();
  if (parser.counters().frames != samples.size()) std::abort();
  return 0;
}
