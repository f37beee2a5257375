#pragma once
// Text from inputs (sensor ids from DDS, CSV cells and header names, file names) made safe for a
// terminal: a CSV cell holding ESC [2J must not clear the screen of whoever reads the error.
//
// The rule is service/text.hpp's terminalSafe().
//
// main() puts TerminalSafeBuf in front of std::cout and std::cerr, so every message of every
// layer (hardware, service, transport errors quote their input raw) is escaped in the one place
// where they are all printed; tab and line feed pass there (messages have several lines).
// The control sequences imucal draws on purpose (the live status of run, the progress bar) go
// through stdio (fputs to stderr), not through these streams.
#include <imucal/service/text.hpp>

#include <mutex>
#include <streambuf>
#include <string>
#include <string_view>

namespace imucal::app {

using service::terminalSafe;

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
