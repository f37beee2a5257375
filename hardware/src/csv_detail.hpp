#pragma once
// Internal to hardware/: the text helpers and the error constructor that units.cpp,
// line_parser.cpp and sample_file.cpp share. ASCII only and independent of the locale.
#include <imucal/hardware/line_parser.hpp>

#include <string>
#include <string_view>
#include <utility>

namespace imucal::hw::detail {

inline char lower(char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; }

inline std::string lowerCopy(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = lower(c);
  return out;
}

inline bool isBlank(char c) { return c == ' ' || c == '\t'; }

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (isBlank(s.front()) || s.front() == '\r' || s.front() == '\n')) s.remove_prefix(1);
  while (!s.empty() && (isBlank(s.back()) || s.back() == '\r' || s.back() == '\n')) s.remove_suffix(1);
  return s;
}

/// An error without file or line (a caller that knows them fills them in).
inline CsvError makeError(CsvError::Code code, std::string message) {
  CsvError e;
  e.code = code;
  e.message = std::move(message);
  return e;
}

}  // namespace imucal::hw::detail
