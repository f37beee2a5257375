#pragma once
// Counts and numbers in messages, for the commands and the offline jobs alike.
#include <cstddef>
#include <string>

namespace imucal::app {

/// "1 sample", "2 samples": a count with its noun in the right number.
inline std::string counted(std::size_t n, const std::string& noun) {
  return std::to_string(n) + " " + noun + (n == 1 ? "" : "s");
}

/// v in the shortest form that prints it (1e-09, not 0.000000).
[[nodiscard]] std::string shortNumber(double v);

}  // namespace imucal::app
