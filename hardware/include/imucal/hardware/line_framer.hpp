#pragma once
/// Cuts a byte stream (a serial line, read in chunks of any size) into text lines.
///
/// - A line ends at LF, CR or CRLF (CRLF is one terminator, also when CR and LF arrive in
///   different reads). The terminator is not part of the line.
/// - Garbage: a line holding a byte that is not printable ASCII or a tab (line noise at power-up,
///   a baud mismatch, a NUL) is delivered as `garbled`: the consumer counts it as malformed and
///   never parses it. Bytes are never dropped from inside a line, because that could turn
///   "12\xff3" into a different valid number.
/// - A line longer than max_line_bytes is delivered once as `overlong` (its first max_line_bytes
///   bytes), and the rest up to the next terminator is discarded.
/// - reset() discards a partial line (a disconnect) and says whether there was one.
/// - With sync (the state after construction and after reset(true)), bytes up to the first
///   terminator are discarded as a fragment: after a (re)connect the first bytes may be the tail
///   of a line cut in the middle, which could otherwise parse as a different valid sample.
/// No allocation after construction: lines are views into the framer's buffer, valid until the
/// next call of push().
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace imucal::hw {

enum class FramedKind : std::uint8_t {
  line,      ///< a complete line of text
  garbled,   ///< a complete line holding non-text bytes
  overlong,  ///< a line cut at max_line_bytes
  fragment,  ///< bytes before the first terminator after sync (discarded, reported for counting)
};

struct FramedLine {
  FramedKind kind = FramedKind::line;
  std::string_view text;
};

class LineFramer {
 public:
  explicit LineFramer(std::size_t max_line_bytes = 1024, bool sync = false);

  /// Feeds bytes; calls on_line(const FramedLine&) for every line they complete.
  template <class OnLine>
  void push(std::span<const char> bytes, OnLine&& on_line) {
    for (const char c : bytes) {
      if (c == '\n' || c == '\r') {
        const bool crlf_tail = c == '\n' && last_was_cr_;
        last_was_cr_ = c == '\r';
        if (crlf_tail) continue;
        FramedLine out;
        if (syncing_) {
          syncing_ = false;
          if (size_ == 0 && !dropping_) continue;  // the stream starts at a line boundary
          out.kind = FramedKind::fragment;
        } else if (dropping_) {
          dropping_ = false;
          size_ = 0;
          garbled_ = false;
          continue;  // the overlong line was already reported
        } else {
          out.kind = garbled_ ? FramedKind::garbled : FramedKind::line;
        }
        out.text = std::string_view(buf_.data(), size_);
        on_line(out);
        size_ = 0;
        garbled_ = false;
        dropping_ = false;
        continue;
      }
      last_was_cr_ = false;
      if (dropping_) continue;
      const auto u = static_cast<unsigned char>(c);
      if (!(u == '\t' || (u >= 0x20 && u < 0x7f))) garbled_ = true;
      if (size_ == buf_.size()) {
        if (!syncing_) on_line(FramedLine{FramedKind::overlong, std::string_view(buf_.data(), size_)});
        dropping_ = true;
        continue;
      }
      buf_[size_++] = c;
    }
  }

  /// Discards a partial line; true if there was one. With sync, the next bytes up to a
  /// terminator are discarded as a fragment.
  bool reset(bool sync);

  /// Bytes of the partial line held now.
  [[nodiscard]] std::size_t pending() const { return size_; }

 private:
  std::string buf_;
  std::size_t size_ = 0;
  bool garbled_ = false;
  bool dropping_ = false;   ///< inside an overlong line (or an overlong fragment)
  bool syncing_ = false;
  bool last_was_cr_ = false;
};

}  // namespace imucal::hw
