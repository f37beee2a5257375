#pragma once
// Text from inputs (sensor ids from DDS, CSV cells and header names, file names) made safe for a
// terminal: a CSV cell or a sensor id holding ESC [2J must not clear the screen of whoever reads
// the message. One rule for the whole project (the service's notices and id checks, the readers'
// error messages, and app's TerminalSafeBuf in front of std::cout and std::cerr):
//
// valid UTF-8 printable text is kept as it is; every other byte is shown as \xnn (two lower-case
// hex digits): the C0 controls (bytes 0x00..0x1F, tab and line feed kept when asked), DEL (0x7F),
// the C1 controls (U+0080..U+009F, which some terminals take as ESC-sequences, shown as the two
// bytes of their UTF-8 form) and every byte that is not part of a valid UTF-8 sequence (RFC 3629:
// a stray continuation byte, a truncated or overlong sequence, a surrogate, a code point beyond
// U+10FFFF).
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace imucal::service {

/// utf8SequenceLength(): s ends inside a sequence that is valid so far.
inline constexpr std::ptrdiff_t kUtf8Incomplete = -1;

/// The length of the valid UTF-8 sequence at the start of s (1..4; s not empty), 0 when its first
/// byte does not start one, kUtf8Incomplete when s ends inside a sequence valid so far.
[[nodiscard]] std::ptrdiff_t utf8SequenceLength(std::string_view s);

/// Whether the valid sequence of n bytes at the start of s is a control character (C0, DEL, C1).
[[nodiscard]] bool isControlSequence(std::string_view s, std::ptrdiff_t n);

/// Appends s escaped (the rule above) to out. keep_line_breaks: tab and line feed as they are.
/// hold: an unfinished sequence at the end is not written, and its length is returned (else 0).
std::size_t appendTerminalSafe(std::string& out, std::string_view s, bool keep_line_breaks, bool hold);

/// `text` escaped by the rule above.
[[nodiscard]] std::string terminalSafe(std::string_view text, bool keep_line_breaks = false);

/// sensor_id: 1..63 bytes (the IDL's string<63>).
inline constexpr std::size_t kMaxSensorIdBytes = 63;

/// Why `id` cannot be a sensor id (the service's, the state file's and --sensor-id's rule:
/// 1..63 bytes of valid UTF-8 (no overlong form, no surrogate) without control characters
/// (C0, DEL, C1)), or nothing. The reason quotes the id escaped (terminalSafe).
[[nodiscard]] std::optional<std::string> checkSensorId(std::string_view id);

}  // namespace imucal::service
