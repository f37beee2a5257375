#include <imucal/service/json_guard.hpp>

#include <imucal/service/text.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace imucal::service {

std::string printableBytes(std::string_view s, std::size_t max) {
  std::string out = terminalSafe(s.substr(0, max));
  if (s.size() > max) out += "...";
  return out;
}

namespace {

std::string mib(std::size_t bytes) {
  if (bytes < (std::size_t{1} << 20)) return std::to_string(bytes) + " bytes";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f MiB", static_cast<double>(bytes) / (1024.0 * 1024.0));
  return buf;
}

/// One open array or object of the scan, for the path in messages.
struct Frame {
  bool object = false;
  std::string_view key;    ///< the last key of an object (raw, as in the text)
  std::size_t index = 0;   ///< the element of an array
};

std::string pathOf(const std::vector<Frame>& stack) {
  std::string p;
  for (const Frame& f : stack) {
    if (f.object) {
      if (f.key.empty()) continue;  // before the first key
      if (!p.empty()) p += '.';
      p += printableBytes(f.key);
    } else {
      p += "[" + std::to_string(f.index) + "]";
    }
  }
  if (p.size() > 120) p = p.substr(0, 60) + "..." + p.substr(p.size() - 40);  // deep nesting
  return p.empty() ? "document" : p;
}

/// Whether the number token (JSON syntax assumed; anything else is left to the parser) can be
/// beyond double range: only when its integer digits plus its exponent pass ~308.
bool mayOverflow(std::string_view tok) {
  std::size_t i = 0;
  if (i < tok.size() && tok[i] == '-') ++i;
  long long int_digits = 0;
  while (i < tok.size() && tok[i] >= '0' && tok[i] <= '9') {
    ++int_digits;
    ++i;
  }
  while (i < tok.size() && tok[i] != 'e' && tok[i] != 'E') ++i;
  long long exponent = 0;
  if (i < tok.size()) {
    ++i;
    bool negative = false;
    if (i < tok.size() && (tok[i] == '+' || tok[i] == '-')) negative = tok[i++] == '-';
    while (i < tok.size() && tok[i] >= '0' && tok[i] <= '9') {
      if (exponent < 1'000'000) exponent = exponent * 10 + (tok[i] - '0');
      ++i;
    }
    if (negative) exponent = -exponent;
  }
  return int_digits + exponent > 300;
}

}  // namespace

Result<std::string, std::string> readBoundedFile(const std::string& path, std::size_t max_bytes) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Unexpected{path + ": cannot open: " + std::strerror(errno)};
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) return Unexpected{path + ": cannot read: " + std::strerror(errno)};
  if (S_ISDIR(st.st_mode)) return Unexpected{path + ": is a folder, not a file"};
  const auto tooLarge = [&](std::size_t have) {
    return Unexpected{path + ": " + mib(have) + " is more than the " + mib(max_bytes) +
                      " such a file may have (not one of imucal's files?)"};
  };
  if (S_ISREG(st.st_mode) && static_cast<std::size_t>(st.st_size) > max_bytes) {
    return tooLarge(static_cast<std::size_t>(st.st_size));
  }
  std::string text;
  if (S_ISREG(st.st_mode)) text.reserve(static_cast<std::size_t>(st.st_size));
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0) {
      if (errno == EINTR) continue;
      return Unexpected{path + ": read failed: " + std::strerror(errno)};
    }
    if (n == 0) break;
    text.append(buf, static_cast<std::size_t>(n));
    if (text.size() > max_bytes) return tooLarge(text.size());  // it grew, or a pipe
  }
  return text;
}

std::optional<std::string> jsonTextProblem(std::string_view text, std::size_t max_bytes, int max_depth) {
  if (text.size() > max_bytes) {
    return mib(text.size()) + " is more than the " + mib(max_bytes) + " such a file may have";
  }
  std::vector<Frame> stack;
  std::size_t line = 1, line_start = 0;
  const auto at = [&](std::size_t pos) {
    return " (line " + std::to_string(line) + ", column " + std::to_string(pos - line_start + 1) + ")";
  };
  bool expect_key = false;  // the next string is an object's key
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    switch (c) {
      case '\n':
        ++line;
        line_start = i + 1;
        break;
      case '{':
      case '[':
        if (static_cast<int>(stack.size()) >= max_depth) {
          return pathOf(stack) + ": nested deeper than " + std::to_string(max_depth) + " levels" + at(i);
        }
        stack.push_back(Frame{c == '{', {}, 0});
        expect_key = c == '{';
        break;
      case '}':
      case ']':
        if (!stack.empty()) stack.pop_back();
        expect_key = false;
        break;
      case ',':
        if (!stack.empty()) {
          if (stack.back().object) {
            expect_key = true;
          } else {
            ++stack.back().index;
          }
        }
        break;
      case '"': {
        std::size_t j = i + 1;
        while (j < text.size() && text[j] != '"') {
          if (text[j] == '\\') ++j;  // an escaped character, \" included
          ++j;
        }
        if (j >= text.size()) return std::nullopt;  // unterminated: the parser says so
        if (expect_key && !stack.empty() && stack.back().object) stack.back().key = text.substr(i + 1, j - i - 1);
        expect_key = false;
        i = j;
        break;
      }
      default:
        if (c == '-' || (c >= '0' && c <= '9')) {
          std::size_t j = i;
          while (j < text.size() && std::strchr("0123456789+-.eE", text[j]) != nullptr && text[j] != '\0') ++j;
          const std::string_view tok = text.substr(i, j - i);
          if (mayOverflow(tok)) {
            const std::string s(tok);
            if (std::isinf(std::strtod(s.c_str(), nullptr))) {
              return pathOf(stack) + ": " + printableBytes(tok) + " is beyond the range of a double" + at(i);
            }
          }
          i = j - 1;
        }
        break;
    }
  }
  return std::nullopt;
}

std::string jsonErrorText(const std::exception& e) {
  std::string_view w = e.what();
  if (!w.empty() && w.front() == '[') {
    if (const auto close = w.find("] "); close != std::string_view::npos) w.remove_prefix(close + 2);
  }
  return printableBytes(w, 400);
}

}  // namespace imucal::service
