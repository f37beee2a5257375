#pragma once
// Reading an imucal.params/1 file back (calibrate --out, two-point --out): per sensor the
// calibration it holds, read as safely as the truth file (json_io.hpp's readTruth): at most
// 4 MiB (service::kMaxSmallJsonBytes) and 64 levels of nesting, every problem an error that names
// the file and the field, never an exception. A non-finite number, a singular or ill-conditioned
// A, a radius <= 0 or a gyro scale of 0 is refused. The format: docs/formats.md.
#include "json_io.hpp"

#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/statistics.hpp>

#include <filesystem>
#include <optional>
#include <string>

namespace imucal::app {

/// One accel or mag entry: corrected = A (m - b), |corrected| ~ radius.
struct SensorParams {
  Sensor sensor = Sensor::accel;
  Calibration cal;            ///< A, b, radius; b_std when the file has it (mle); the rest identity
  std::string method;         ///< "mle", "lab", "naive", "online", "two-point", ... ("" when absent)
  std::string unit;           ///< of the readings m and of b: "g" (accel) or "uT" (mag)
  std::string radius_unit;    ///< of the corrected vectors: "g", "uT" or "field units"
  std::optional<std::size_t> samples;   ///< training samples, when the file says
  std::optional<double> residual_rms;   ///< [sensor unit], when the file says
  /// |m| of the training readings [sensor unit] (n, mean, std, min, max), when the file says
  /// (calibrate --out): apply compares it with the file it corrects to catch other units.
  std::optional<NormStats> raw_norm;
};

/// The gyro entry: true rate = (reading - (bias + slope (T - ref_c))) / scale [deg/s].
struct GyroParams {
  Calibration cal;     ///< gyro_bias_dps, gyro_scale, their std, the temperature model
  std::string unit;    ///< "deg/s"
  std::string state;   ///< the online filter's state when written ("calibrated"), "" when absent
};

struct ParamsFile {
  std::string writer;  ///< "imucal 0.2.0 (git ...)", "" when absent
  std::optional<SensorParams> accel;
  std::optional<SensorParams> mag;
  std::optional<GyroParams> gyro;
  /// accel or mag (nullptr when the file has none; nullptr for gyro).
  [[nodiscard]] const SensorParams* ellipsoid(Sensor s) const;
};

/// Parses the text of a params file; every error starts with `where` (the file name).
[[nodiscard]] Result<ParamsFile, std::string> parseParams(const std::string& text, const std::string& where);
/// Reads and parses a params file (errors name the file and the field).
[[nodiscard]] Result<ParamsFile, std::string> readParamsFile(const std::filesystem::path& path);

/// The JSON entry of one accel or mag calibration, in the params file's shape (A as 3 rows,
/// b, radius, radius_unit, Atilde, Btilde, method, and samples / residual_rms when known): what
/// parseParams reads back.
[[nodiscard]] Json paramsEntryJson(const SensorParams& p);

}  // namespace imucal::app
