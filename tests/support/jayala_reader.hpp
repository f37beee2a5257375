#pragma once
// The reader of mpu9250-jayala-2020 (../shared/data/real; README there): six files of one integer
// per line (accelx.txt … magz.txt), their rows matching. Shared by the real-data tests and
// bench/study_real_data, which must read the log the same way. Header-only, no test framework.
#include <imucal/estimator/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

namespace imucal::test {

/// jayala's six one-column files joined row by row, in counts: accel 16384 LSB/g (a sample with
/// a component on the int16 rails is saturated and dropped), mag 0.15 µT/LSB; stamped at the
/// firmware's 50 Hz (sample i at i·20 ms). Rows beyond the shortest file are ignored. None, with
/// the file in `error`, when a file cannot be opened.
inline std::optional<std::vector<Sample>> readJayala(const std::filesystem::path& dir, std::string& error) {
  const char* names[6] = {"accelx.txt", "accely.txt", "accelz.txt", "magx.txt", "magy.txt", "magz.txt"};
  std::vector<std::vector<double>> cols(6);
  for (std::size_t k = 0; k < 6; ++k) {
    std::ifstream in(dir / names[k]);
    if (!in) {
      error = (dir / names[k]).string() + ": cannot open";
      return std::nullopt;
    }
    double v = 0;
    while (in >> v) cols[k].push_back(v);
  }
  std::size_t n = cols[0].size();
  for (const auto& col : cols) n = std::min(n, col.size());
  std::vector<Sample> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    bool saturated = false;
    for (std::size_t k = 0; k < 3; ++k) saturated = saturated || std::abs(cols[k][i]) >= 32767;
    if (saturated) continue;
    Sample s;
    s.accel_g = Vec3(cols[0][i], cols[1][i], cols[2][i]) / 16384.0;
    s.mag_uT = Vec3(cols[3][i], cols[4][i], cols[5][i]) * 0.15;
    s.t_ns = static_cast<std::int64_t>(i) * 20'000'000;
    s.set(Channel::accel);
    s.set(Channel::mag);
    s.set(Channel::time);
    out.push_back(s);
  }
  return out;
}

}  // namespace imucal::test
