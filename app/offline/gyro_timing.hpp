#pragma once
// How the gyro commands and the report find a log's sample interval and sample times.
#include <imucal/estimator/result.hpp>
#include <imucal/hardware/sample_csv.hpp>

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace imucal::app {

struct GyroTiming {
  std::vector<double> t_s;      ///< per sample [s] from 0: the time stamps, or k·dt
  double dt_s = 0.0;            ///< nominal sample interval [s]
  std::string rate_source;      ///< how dt was found, for messages and reports
  std::size_t irregular = 0;    ///< time steps off the median by more than half of it
  std::optional<std::size_t> not_increasing;  ///< first sample k with t[k+1] <= t[k] (then t = k·dt)
};

/// dt from --rate, else --duration (samples / duration), else the median step of the file's
/// time stamps, else 50 Hz; t_s from the time stamps only in the third case and only while they
/// increase. An error (with the file name) when the time stamps' median step is not positive.
[[nodiscard]] Result<GyroTiming, std::string> gyroTiming(const std::string& file,
                                                         const hw::SampleLog& log,
                                                         std::optional<double> rate_hz,
                                                         std::optional<double> duration_s);

}  // namespace imucal::app
