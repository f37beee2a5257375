#include "terminal_text.hpp"

#include <iostream>

namespace imucal::app {

namespace {

constexpr std::ptrdiff_t kIncomplete = -1;

/// The length of the valid UTF-8 sequence at the start of s (1..4), 0 when its first byte does
/// not start one, kIncomplete when s ends inside a sequence that is valid so far (RFC 3629:
/// no overlong forms, no surrogates, nothing beyond U+10FFFF).
std::ptrdiff_t sequenceLength(std::string_view s) {
  const auto b0 = static_cast<unsigned char>(s[0]);
  if (b0 < 0x80) return 1;
  std::size_t len = 0;
  unsigned char lo = 0x80;  // the range of the second byte
  unsigned char hi = 0xBF;
  if (b0 >= 0xC2 && b0 <= 0xDF) {
    len = 2;
  } else if (b0 >= 0xE0 && b0 <= 0xEF) {
    len = 3;
    if (b0 == 0xE0) lo = 0xA0;
    if (b0 == 0xED) hi = 0x9F;
  } else if (b0 >= 0xF0 && b0 <= 0xF4) {
    len = 4;
    if (b0 == 0xF0) lo = 0x90;
    if (b0 == 0xF4) hi = 0x8F;
  } else {
    return 0;
  }
  for (std::size_t i = 1; i < len; ++i) {
    if (i >= s.size()) return kIncomplete;
    const auto b = static_cast<unsigned char>(s[i]);
    if (b < (i == 1 ? lo : 0x80) || b > (i == 1 ? hi : 0xBF)) return 0;
  }
  return static_cast<std::ptrdiff_t>(len);
}

void appendHex(std::string& out, unsigned char b) {
  static constexpr char kHex[] = "0123456789abcdef";
  out += "\\x";
  out += kHex[b >> 4];
  out += kHex[b & 0xF];
}

/// Escapes s into out; with hold, an unfinished sequence at the end is not written: its length
/// is returned (0 otherwise).
std::size_t escapeInto(std::string& out, std::string_view s, bool keep_line_breaks, bool hold) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto b = static_cast<unsigned char>(s[i]);
    std::ptrdiff_t n = sequenceLength(s.substr(i));
    if (n == kIncomplete) {
      if (hold) return s.size() - i;
      n = 0;
    }
    if (n == 1) {
      if ((b < 0x20 && !(keep_line_breaks && (b == '\n' || b == '\t'))) || b == 0x7F) {
        appendHex(out, b);
      } else {
        out += static_cast<char>(b);
      }
    } else if (n == 2 && b == 0xC2 && static_cast<unsigned char>(s[i + 1]) <= 0x9F) {
      appendHex(out, b);  // a C1 control, U+0080..U+009F
      appendHex(out, static_cast<unsigned char>(s[i + 1]));
    } else if (n > 1) {
      out.append(s.substr(i, static_cast<std::size_t>(n)));
    } else {
      appendHex(out, b);
      n = 1;
    }
    i += static_cast<std::size_t>(n);
  }
  return 0;
}

}  // namespace

std::string terminalSafe(std::string_view text, bool keep_line_breaks) {
  std::string out;
  out.reserve(text.size());
  escapeInto(out, text, keep_line_breaks, false);
  return out;
}

TerminalSafeBuf::~TerminalSafeBuf() {
  if (!held_.empty()) {
    const std::string rest = terminalSafe(held_, true);
    out_->sputn(rest.data(), static_cast<std::streamsize>(rest.size()));
    out_->pubsync();
  }
}

bool TerminalSafeBuf::put(std::string_view s) {
  const std::lock_guard<std::mutex> lock(mutex_);
  std::string in;
  if (!held_.empty()) {
    in = held_;
    in.append(s);
    s = in;
  }
  std::string out;
  out.reserve(s.size());
  const std::size_t held = escapeInto(out, s, true, true);
  held_.assign(s.substr(s.size() - held));
  return out_->sputn(out.data(), static_cast<std::streamsize>(out.size())) ==
         static_cast<std::streamsize>(out.size());
}

TerminalSafeBuf::int_type TerminalSafeBuf::overflow(int_type ch) {
  if (traits_type::eq_int_type(ch, traits_type::eof())) return traits_type::not_eof(ch);
  const char c = traits_type::to_char_type(ch);
  return put(std::string_view(&c, 1)) ? ch : traits_type::eof();
}

std::streamsize TerminalSafeBuf::xsputn(const char* s, std::streamsize n) {
  return put(std::string_view(s, static_cast<std::size_t>(n))) ? n : 0;
}

int TerminalSafeBuf::sync() { return out_->pubsync(); }

TerminalSafeStreams::TerminalSafeStreams()
    : cout_old_(std::cout.rdbuf()), cerr_old_(std::cerr.rdbuf()), cout_buf_(cout_old_), cerr_buf_(cerr_old_) {
  std::cout.rdbuf(&cout_buf_);
  std::cerr.rdbuf(&cerr_buf_);
}

TerminalSafeStreams::~TerminalSafeStreams() {
  std::cout.flush();
  std::cerr.flush();
  std::cout.rdbuf(cout_old_);
  std::cerr.rdbuf(cerr_old_);
}

}  // namespace imucal::app
