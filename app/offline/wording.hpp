#pragma once
// Counts and numbers in messages, for the commands and the offline jobs alike.
#include <cstddef>
#include <string>

namespace imucal::app {

/// "1 sample", "2 samples": a count with its noun in the right number.
inline std::string counted(std::size_t n, const std::string& noun) {
  return std::to_string(n) + " " + noun + (n == 1 ? "" : "s");
}

/// "1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "103rd": n as an English ordinal.
inline std::string ordinal(std::size_t n) {
  const std::size_t tens = n % 100;
  const std::size_t ones = n % 10;
  const char* suffix = (tens >= 11 && tens <= 13) ? "th" : ones == 1 ? "st" : ones == 2 ? "nd" : ones == 3 ? "rd" : "th";
  return std::to_string(n) + suffix;
}

/// v in the shortest form that prints it (1e-09, not 0.000000).
[[nodiscard]] std::string shortNumber(double v);

}  // namespace imucal::app
