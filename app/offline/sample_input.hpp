#pragma once
// Reading the sample files of the offline jobs: the reader's options as the commands take them,
// loading a whole file with its drop counts and progress, and hints that its units look wrong.
#include <imucal/hardware/sample_csv.hpp>

#include <optional>
#include <string>
#include <vector>

namespace imucal::app {

struct InputOptions {
  std::string units;          ///< eng | raw; empty: raw with --device, else eng
  std::string device;         ///< mpu9250 | icm20948 | bno055 (raw scale presets)
  /// Full-scale ranges. When not given: the MPU-9250 power-on ranges (2 g, 250 deg/s) for raw
  /// counts, and the widest (16 g, 2000 deg/s) for engineering units, so that saturation is only
  /// flagged where a value cannot be real.
  std::optional<int> accel_range_g;
  std::optional<int> gyro_range_dps;
  int mag_bits = 16;
  std::optional<double> accel_lsb_per_g;
  std::optional<double> gyro_lsb_per_dps;
  std::optional<double> mag_lsb_per_uT;
  std::string columns;        ///< comma-separated, for files without a header
  bool skip_bad = false;
  bool keep_zero_rows = false;
};

/// The reader's options, or why they are invalid.
[[nodiscard]] Result<hw::CsvOptions, std::string> csvOptions(const InputOptions& opt);

/// Reads a whole sample file and prints what was dropped, on stderr, as one line prefixed by the
/// file name. Errors carry the file and line; a file without a single sample is an error.
[[nodiscard]] Result<hw::SampleLog, std::string> loadSamples(const std::string& path,
                                                             const InputOptions& opt);
/// The same with the reader's options already made (e.g. with partial_axes set).
[[nodiscard]] Result<hw::SampleLog, std::string> loadSamples(const std::string& path,
                                                             const hw::CsvOptions& csv);

/// Warnings that a log's units look wrong (loadSamples prints them): every sample saturated, an
/// accelerometer whose median length is far from 1 g, a magnetometer far from the Earth's field,
/// a median time step outside 1 Hz .. 10 kHz.
[[nodiscard]] std::vector<std::string> unitHints(const hw::SampleLog& log);

}  // namespace imucal::app
