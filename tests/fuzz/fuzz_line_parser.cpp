// libFuzzer target: the serial path's text handling. Input byte 0 picks a column layout and
// units, byte 1 the read size; the rest is a byte stream cut into reads of that size, framed by
// LineFramer and parsed line by line by SampleLineParser, both from the header (the first line)
// and from the given columns. Properties: no crash or sanitizer report, finite samples, lines
// no longer than the framer's limit, and the framer's view of a line never contains a line end.
#include <imucal/hardware/line_framer.hpp>
#include <imucal/hardware/line_parser.hpp>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <optional>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace imucal;
  if (size < 2) return 0;
  const fuzz::Layout layout = fuzz::layoutFor(data[0]);
  const std::size_t chunk = 1 + data[1] % 64;
  data += 2;
  size -= 2;
  auto by_columns = hw::SampleLineParser::fromColumns(layout.columns, layout.scale, (data[-1] & 0x80) != 0);
  if (!by_columns) {  // a single-axis layout needs partial_axes; every layout is valid with it
    by_columns = hw::SampleLineParser::fromColumns(layout.columns, layout.scale, true);
    if (!by_columns) std::abort();
  }
  std::optional<hw::SampleLineParser> by_header;
  bool first = true;
  constexpr std::size_t kMaxLine = 256;
  hw::LineFramer framer(kMaxLine, (data[-2] & 0x80) != 0);
  const auto on_line = [&](const hw::FramedLine& l) {
    if (l.text.size() > kMaxLine) std::abort();
    if (l.text.find_first_of("\r\n") != std::string_view::npos) std::abort();
    if (l.kind != hw::FramedKind::line) return;
    if (first) {
      first = false;
      auto h = hw::SampleLineParser::fromHeader(l.text, layout.scale, true);
      if (h) by_header.emplace(std::move(h).value());
    }
    const hw::ParsedLine p = by_columns.value().parse(l.text);
    if (p.kind == hw::LineKind::sample) fuzz::requireFinite(p.sample, "fromColumns");
    if (by_header) {
      const hw::ParsedLine q = by_header->parse(l.text);
      if (q.kind == hw::LineKind::sample) fuzz::requireFinite(q.sample, "fromHeader");
    }
  };
  for (std::size_t i = 0; i < size; i += chunk) {
    const std::size_t n = std::min(chunk, size - i);
    framer.push(std::span<const char>(reinterpret_cast<const char*>(data + i), n), on_line);
  }
  framer.reset(true);
  return 0;
}
