#include "input.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"

namespace imucal::app {

void addInputOptions(CLI::App& cmd, InputOptions& opt) {
  cmd.add_option("--units", opt.units,
                 "Units of the values in the file: eng (t s, accel g, gyro deg/s, mag uT, temp "
                 "degC) or raw (integer sensor counts, converted by the ranges below)")
      ->check(CLI::IsMember({"eng", "raw"}))
      ->capture_default_str();
  cmd.add_option("--device", opt.device,
                 "Raw-count scale preset: mpu9250, icm20948 (accel 16384 LSB/g at 2 g, gyro 131 "
                 "LSB/(deg/s) at 250 deg/s, mag 0.15 uT/LSB) or bno055 (1 mg/LSB, 16 LSB/(deg/s), "
                 "16 LSB/uT); explicit options below override it")
      ->check(CLI::IsMember({"mpu9250", "icm20948", "bno055"}));
  cmd.add_option("--accel-range", opt.accel_range_g, "Accelerometer full scale [g]: 2, 4, 8 or 16 (default 2 for raw counts, 16 for g)")
      ->check(CLI::IsMember({2, 4, 8, 16}));
  cmd.add_option("--gyro-range", opt.gyro_range_dps,
                 "Gyroscope full scale [deg/s]: 250, 500, 1000 or 2000 (default 250 for raw counts, 2000 for deg/s)")
      ->check(CLI::IsMember({250, 500, 1000, 2000}));
  cmd.add_option("--mag-bits", opt.mag_bits,
                 "AK8963 magnetometer resolution: 16 (0.15 uT/LSB) or 14 (0.6 uT/LSB)")
      ->check(CLI::IsMember({14, 16}))
      ->capture_default_str();
  cmd.add_option("--accel-lsb-per-g", opt.accel_lsb_per_g,
                 "Accelerometer sensitivity [LSB/g], for other sensors");
  cmd.add_option("--gyro-lsb-per-dps", opt.gyro_lsb_per_dps,
                 "Gyroscope sensitivity [LSB per deg/s], for other sensors");
  cmd.add_option("--mag-lsb-per-uT", opt.mag_lsb_per_uT,
                 "Magnetometer sensitivity [LSB/uT], for other sensors");
  cmd.add_option("--columns", opt.columns,
                 "Column names of a file without a header, comma-separated, from t (s), t_ms, "
                 "ax,ay,az, gx,gy,gz, mx,my,mz, temp; _ skips a column (e.g. mx,my,mz)");
  cmd.add_flag("--skip-bad", opt.skip_bad,
               "Skip and count malformed lines instead of stopping at the first");
  cmd.add_flag("--keep-zero-rows", opt.keep_zero_rows,
               "Keep rows whose every sensor value is 0 (dropped by default as a logger artefact; "
               "real readings in a coarsely quantised still capture)");
}


namespace {
/// The option's text as a finite double, or why not.
std::string parseFinite(const std::string& text, double& v) {
  if (!CLI::detail::lexical_cast(text, v)) return "not a number: '" + text + "'";
  if (!std::isfinite(v)) return "not a finite number: '" + text + "'";
  return {};
}
}  // namespace

CLI::Validator finiteRange(double lo, double hi) {
  const std::string range = "[" + shortNumber(lo) + ", " + shortNumber(hi) + "]";
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        double v = 0.0;
        if (std::string why = parseFinite(text, v); !why.empty()) return why;
        return v < lo || v > hi ? text + " is not in " + range : std::string();
      },
      range);
}

CLI::Validator finitePositive() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        double v = 0.0;
        if (std::string why = parseFinite(text, v); !why.empty()) return why;
        return v > 0.0 ? std::string() : text + " is not above 0";
      },
      "> 0");
}

}  // namespace imucal::app
