#pragma once
// Text from inputs (sensor ids from DDS, CSV cells and header names, file names) made safe for a
// terminal: a CSV cell holding ESC [2J must not clear the screen of whoever reads the error.
//
// One rule, terminalSafe(): valid UTF-8 printable text is kept as it is; every other byte is
// shown as \xnn (two lower-case hex digits): the C0 controls (bytes 0x00..0x1F, tab and line
// feed kept when asked), DEL (0x7F), the C1 controls (U+0080..U+009F, which some terminals take
// as ESC-sequences, shown as the two bytes of their UTF-8 form) and every byte that is not part
// of a valid UTF-8 sequence (a stray continuation byte, a truncated or overlong sequence, a
// surrogate, a code point beyond U+10FFFF).
//
// main() puts TerminalSafeBuf in front of std::cout and std::cerr, so every message of every
// layer (hardware, service, transport errors quote their input raw) is escaped in the one place
// where they are all printed; tab and line feed pass there (messages have several lines).
// The control sequences imucal draws on purpose (the live status of run, the progress bar) go
// through stdio (fputs to stderr), not through these streams.
#include <mutex>
#include <streambuf>
#include <string>
#include <string_view>

namespace imucal::app {

/// `text` with every byte that is not printable valid UTF-8 shown as \xnn (above); with
/// keep_line_breaks, tab and line feed are kept as they are.
[[nodiscard]] std::string terminalSafe(std::string_view text, bool keep_line_breaks = false);

/// A stream buffer that writes what it is given to `out` through terminalSafe(text, true). A
/// UTF-8 sequence split across two writes is held (at most 3 bytes) until its end arrives;
/// whatever is held at destruction is written escaped. Writes from several threads are
/// serialised (a message from a background thread must not tear the held sequence).
class TerminalSafeBuf : public std::streambuf {
 public:
  explicit TerminalSafeBuf(std::streambuf* out) : out_(out) {}
  ~TerminalSafeBuf() override;
  TerminalSafeBuf(const TerminalSafeBuf&) = delete;
  TerminalSafeBuf& operator=(const TerminalSafeBuf&) = delete;

 protected:
  int_type overflow(int_type ch) override;
  std::streamsize xsputn(const char* s, std::streamsize n) override;
  int sync() override;

 private:
  /// Escapes held_ + [s, s+n) to out_, holding back an unfinished UTF-8 sequence at the end.
  bool put(std::string_view s);
  std::streambuf* out_;
  std::mutex mutex_;
  std::string held_;
};

/// Installs a TerminalSafeBuf in front of std::cout and std::cerr for the life of the object.
class TerminalSafeStreams {
 public:
  TerminalSafeStreams();
  ~TerminalSafeStreams();
  TerminalSafeStreams(const TerminalSafeStreams&) = delete;
  TerminalSafeStreams& operator=(const TerminalSafeStreams&) = delete;

 private:
  std::streambuf* cout_old_;
  std::streambuf* cerr_old_;
  TerminalSafeBuf cout_buf_;
  TerminalSafeBuf cerr_buf_;
};

}  // namespace imucal::app
