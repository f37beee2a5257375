#include <imucal/service/text.hpp>

#include <string>

namespace imucal::service {

namespace {

void appendHex(std::string& out, unsigned char b) {
  static constexpr char kHex[] = "0123456789abcdef";
  out += "\\x";
  out += kHex[b >> 4U];
  out += kHex[b & 0xFU];
}

}  // namespace

std::ptrdiff_t utf8SequenceLength(std::string_view s) {
  const auto b0 = static_cast<unsigned char>(s[0]);
  if (b0 < 0x80) return 1;
  std::size_t len = 0;
  unsigned char lo = 0x80;  // the range of the second byte
  unsigned char hi = 0xBF;
  if (b0 >= 0xC2 && b0 <= 0xDF) {
    len = 2;
  } else if (b0 >= 0xE0 && b0 <= 0xEF) {
    len = 3;
    if (b0 == 0xE0) lo = 0xA0;  // no overlong form
    if (b0 == 0xED) hi = 0x9F;  // no surrogates
  } else if (b0 >= 0xF0 && b0 <= 0xF4) {
    len = 4;
    if (b0 == 0xF0) lo = 0x90;
    if (b0 == 0xF4) hi = 0x8F;  // at most U+10FFFF
  } else {
    return 0;
  }
  for (std::size_t i = 1; i < len; ++i) {
    if (i >= s.size()) return kUtf8Incomplete;
    const auto b = static_cast<unsigned char>(s[i]);
    if (b < (i == 1 ? lo : 0x80) || b > (i == 1 ? hi : 0xBF)) return 0;
  }
  return static_cast<std::ptrdiff_t>(len);
}

bool isControlSequence(std::string_view s, std::ptrdiff_t n) {
  const auto b = static_cast<unsigned char>(s[0]);
  if (n == 1) return b < 0x20 || b == 0x7F;
  return n == 2 && b == 0xC2 && static_cast<unsigned char>(s[1]) <= 0x9F;  // U+0080..U+009F
}

std::size_t appendTerminalSafe(std::string& out, std::string_view s, bool keep_line_breaks, bool hold) {
  std::size_t i = 0;
  while (i < s.size()) {
    const std::string_view rest = s.substr(i);
    const auto b = static_cast<unsigned char>(rest[0]);
    std::ptrdiff_t n = utf8SequenceLength(rest);
    if (n == kUtf8Incomplete) {
      if (hold) return rest.size();
      n = 0;
    }
    if (n == 0) {
      appendHex(out, b);
      n = 1;
    } else if (isControlSequence(rest, n) && !(keep_line_breaks && (b == '\n' || b == '\t'))) {
      for (std::ptrdiff_t k = 0; k < n; ++k) appendHex(out, static_cast<unsigned char>(rest[static_cast<std::size_t>(k)]));
    } else {
      out.append(rest.substr(0, static_cast<std::size_t>(n)));
    }
    i += static_cast<std::size_t>(n);
  }
  return 0;
}

std::string terminalSafe(std::string_view text, bool keep_line_breaks) {
  std::string out;
  out.reserve(text.size());
  appendTerminalSafe(out, text, keep_line_breaks, false);
  return out;
}


std::optional<std::string> checkSensorId(std::string_view id) {
  // Built only for a refused id: a valid one allocates nothing (every DDS write checks its id).
  const auto rule = [] {
    return ": a sensor id has 1.." + std::to_string(kMaxSensorIdBytes) + " bytes of UTF-8 without control characters";
  };
  if (id.empty()) return "sensor id is empty" + rule();
  if (id.size() > kMaxSensorIdBytes) {
    return "sensor id '" + terminalSafe(id.substr(0, kMaxSensorIdBytes)) + "...' has " + std::to_string(id.size()) +
           " bytes" + rule();
  }
  for (std::size_t i = 0; i < id.size();) {
    const std::ptrdiff_t n = utf8SequenceLength(id.substr(i));
    if (n <= 0) return "sensor id '" + terminalSafe(id) + "' is not valid UTF-8 (byte " + std::to_string(i + 1) + ")" + rule();
    if (isControlSequence(id.substr(i), n)) {
      return "sensor id '" + terminalSafe(id) + "' has a control character (byte " + std::to_string(i + 1) + ")" + rule();
    }
    i += static_cast<std::size_t>(n);
  }
  return std::nullopt;
}

}  // namespace imucal::service
