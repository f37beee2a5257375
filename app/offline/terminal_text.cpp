#include "terminal_text.hpp"

#include <iostream>

namespace imucal::app {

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
  const std::size_t held = service::appendTerminalSafe(out, s, true, true);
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
