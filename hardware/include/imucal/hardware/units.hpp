#pragma once
/// Units of a sample's sensor values as a file or a serial line carries them, device presets,
/// and the conversion from raw sensor counts to imucal's engineering units (g, deg/s, µT).
///
/// With Units::raw the sensor values (ax..mz) are integer sensor counts, converted with the
/// full-scale settings in ScaleOptions (MPU-9250 by default); time and temperature are always in
/// their own units.
///
/// Saturation (a parsed sample is then dropped and counted; each case has a test in
/// tests/hardware/): any sensor component at or beyond its full scale.
/// - Engineering units: |value| >= accel_range_g, gyro_range_dps or mag_range_uT.
/// - Raw units: a count on the int16 rails (>= 32767 or <= -32768); for accel and gyro also a
///   converted value at or beyond the range (a BNO055 at ±4 g clips at 4000 counts); for an
///   AK8963 in 14-bit mode |count| >= 8190 (its measurement range); for a magnetometer with an
///   explicit mag_lsb_per_uT also a converted value at or beyond mag_range_uT.
#include <imucal/estimator/types.hpp>

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace imucal::hw {

/// What the sensor columns of a file hold.
enum class Units : std::uint8_t {
  engineering,  ///< g, deg/s, µT
  raw,          ///< integer sensor counts, converted with ScaleOptions
};

/// Full-scale settings: how counts convert to engineering units, and where a sensor saturates.
///
/// Defaults are the MPU-9250 (InvenSense datasheet rev 1.1, tables 1-2; AK8963 section 3.3):
///   accel ±2|4|8|16 g        -> 16384 | 8192 | 4096 | 2048 LSB/g
///   gyro  ±250|500|1000|2000 -> 131 | 65.5 | 32.8 | 16.4 LSB/(deg/s)
///   mag   16-bit | 14-bit    -> 0.15 | 0.6 µT/LSB, range ±4912 µT
/// The explicit *_lsb_* options override the tables (other sensors; see devicePreset()). The
/// ranges still set the saturation limits.
struct ScaleOptions {
  Units units = Units::engineering;
  int accel_range_g = 2;       ///< full scale [g]; 2, 4, 8 or 16 unless accel_lsb_per_g is given
  int gyro_range_dps = 250;    ///< full scale [deg/s]; 250, 500, 1000 or 2000 unless overridden
  int mag_bits = 16;           ///< AK8963 output resolution: 16 or 14
  double mag_range_uT = 4912.0;  ///< magnetometer full scale [µT]
  std::optional<double> accel_lsb_per_g;   ///< [LSB/g], overrides the accel table
  std::optional<double> gyro_lsb_per_dps;  ///< [LSB/(deg/s)], overrides the gyro table
  std::optional<double> mag_lsb_per_uT;    ///< [LSB/µT], overrides the AK8963 resolution

  /// Why these options are unusable, or nullopt when they are fine.
  [[nodiscard]] std::optional<std::string> validate() const;
};

/// Named raw-count presets (units = raw):
///   "mpu9250"  : the defaults above (±2 g, ±250 deg/s, AK8963 16-bit 0.15 µT/LSB);
///   "icm20948" : the same (its AK09916 magnetometer is also 0.15 µT/LSB);
///   "bno055"   : accel 1000 LSB/g (1 mg/LSB) at ±4 g, gyro 16 LSB/(deg/s) at ±2000 deg/s,
///                mag 16 LSB/µT at ±2500 µT (Bosch BNO055 datasheet 3.6.4, default unit settings).
/// Case-insensitive; nullopt for an unknown name.
[[nodiscard]] std::optional<ScaleOptions> devicePreset(std::string_view name);

/// The MPU-9250 raw-count preset (ScaleOptions with units = raw).
[[nodiscard]] inline ScaleOptions rawCounts() {
  ScaleOptions s;
  s.units = Units::raw;
  return s;
}

namespace detail {
/// How one sensor's counts convert to engineering units, and its saturation limit.
struct Conversion {
  double factor = 1.0;       ///< engineering = multiply ? count * factor : count / factor
  bool multiply = false;     ///< (µT/LSB tables multiply, LSB/unit tables divide: exact as quoted)
  double full_scale = 0.0;   ///< engineering units: saturated at |value| >= full_scale
  double raw_full_scale = 0.0;       ///< raw units: saturated at |converted| >= this, or
  std::int64_t count_hi = 32767;     ///<   at count >= count_hi, or
  std::int64_t count_lo = -32768;    ///<   at count <= count_lo

  /// A count in engineering units.
  [[nodiscard]] double toEngineering(std::int64_t count) const {
    return multiply ? static_cast<double>(count) * factor : static_cast<double>(count) / factor;
  }
  /// An engineering value in counts, unrounded.
  [[nodiscard]] double toCounts(double value) const {
    return multiply ? value / factor : value * factor;
  }
  /// The saturation rule for a value read in engineering units.
  [[nodiscard]] bool saturated(double value) const { return std::fabs(value) >= full_scale; }
  /// The saturation rule for a count and its converted value (raw units).
  [[nodiscard]] bool saturatedRaw(std::int64_t count, double value) const {
    return std::fabs(value) >= raw_full_scale || count >= count_hi || count <= count_lo;
  }
};

/// The conversion of one sensor under `scale`, which must pass ScaleOptions::validate().
[[nodiscard]] Conversion conversionFor(Sensor sensor, const ScaleOptions& scale);
}  // namespace detail

}  // namespace imucal::hw
