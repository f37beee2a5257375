#pragma once
// The online trace CSV that `imucal calibrate --method online --trace FILE` writes (app/online.cpp):
// one row per sensor every K samples with the estimate and its standard deviations, and a row
// (state "restart", with its cause and reason) at every restart of an ellipsoid estimator.
#include <imucal/estimator/result.hpp>

#include <array>
#include <cstddef>
#include <iosfwd>
#include <string>
#include <vector>

namespace imucal::app::report {

struct TraceRow {
  double t_s = 0.0;
  std::string sensor;  ///< accel, mag or gyro
  std::string state;   ///< collecting, converging, calibrated (gyro: collecting, estimating)
  double samples = 0.0;
  double coverage = 0.0;  ///< fraction of the sphere cells hit (accel, mag); NaN for gyro
  double noise_sigma = 0.0;
  std::array<double, 3> b{};      ///< bias [sensor unit]
  std::array<double, 3> b_std{};  ///< its 1-σ
  std::array<double, 9> A{};      ///< row-major (accel, mag); NaN for gyro
  std::array<double, 3> s{};      ///< gyro scale; NaN otherwise
  std::array<double, 3> s_std{};
  /// A row with state "restart" (accel, mag): the estimator restarted at t_s; why.
  std::string cause;   ///< gate_run, change or diverged
  std::string reason;  ///< in words (commas written as ';')
  [[nodiscard]] bool isRestart() const { return state == "restart"; }
};

/// Whether a header line is that of a trace (it names the sensor and state columns).
[[nodiscard]] bool isTraceHeader(const std::string& line);

/// Reads a trace; columns are found by their names in the header, empty fields are NaN. Errors
/// carry the file (where) and the line number.
[[nodiscard]] Result<std::vector<TraceRow>, std::string> readTrace(std::istream& in,
                                                                   const std::string& where);
[[nodiscard]] Result<std::vector<TraceRow>, std::string> readTraceFile(const std::string& path);

/// The first line of a file that is neither empty nor a `#` comment (empty if none).
[[nodiscard]] std::string firstDataLine(const std::string& path);

}  // namespace imucal::app::report
