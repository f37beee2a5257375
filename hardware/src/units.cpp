#include <imucal/hardware/units.hpp>

#include "csv_detail.hpp"

#include <cmath>
#include <limits>
#include <string>

namespace imucal::hw {
namespace {

bool positiveFinite(double v) { return std::isfinite(v) && v > 0.0; }

}  // namespace

std::optional<std::string> ScaleOptions::validate() const {
  if (accel_lsb_per_g) {
    if (!positiveFinite(*accel_lsb_per_g)) return "accel LSB per g must be positive and finite";
    if (accel_range_g <= 0) return "accel range must be positive";
  } else if (accel_range_g != 2 && accel_range_g != 4 && accel_range_g != 8 && accel_range_g != 16) {
    return "accel range must be 2, 4, 8 or 16 g (got " + std::to_string(accel_range_g) + ")";
  }
  if (gyro_lsb_per_dps) {
    if (!positiveFinite(*gyro_lsb_per_dps)) return "gyro LSB per deg/s must be positive and finite";
    if (gyro_range_dps <= 0) return "gyro range must be positive";
  } else if (gyro_range_dps != 250 && gyro_range_dps != 500 && gyro_range_dps != 1000 &&
             gyro_range_dps != 2000) {
    return "gyro range must be 250, 500, 1000 or 2000 deg/s (got " + std::to_string(gyro_range_dps) + ")";
  }
  if (mag_lsb_per_uT) {
    if (!positiveFinite(*mag_lsb_per_uT)) return "mag LSB per uT must be positive and finite";
  } else if (mag_bits != 14 && mag_bits != 16) {
    return "mag bits must be 14 or 16 (got " + std::to_string(mag_bits) + ")";
  }
  if (!positiveFinite(mag_range_uT)) return "mag range must be positive and finite";
  return std::nullopt;
}

std::optional<ScaleOptions> devicePreset(std::string_view name) {
  const std::string n = detail::lowerCopy(detail::trim(name));
  ScaleOptions o;
  o.units = Units::raw;
  if (n == "mpu9250" || n == "mpu-9250" || n == "icm20948" || n == "icm-20948") return o;
  if (n == "bno055") {
    o.accel_range_g = 4;
    o.accel_lsb_per_g = 1000.0;
    o.gyro_range_dps = 2000;
    o.gyro_lsb_per_dps = 16.0;
    o.mag_lsb_per_uT = 16.0;
    o.mag_range_uT = 2500.0;
    return o;
  }
  return std::nullopt;
}

namespace detail {

Conversion conversionFor(Sensor s, const ScaleOptions& o) {
  Conversion c;
  switch (s) {
    case Sensor::accel:
      c.factor = o.accel_lsb_per_g.value_or(
          o.accel_range_g == 2 ? 16384.0 : o.accel_range_g == 4 ? 8192.0 : o.accel_range_g == 8 ? 4096.0 : 2048.0);
      c.full_scale = o.accel_range_g;
      c.raw_full_scale = c.full_scale;
      break;
    case Sensor::gyro:
      c.factor = o.gyro_lsb_per_dps.value_or(o.gyro_range_dps == 250    ? 131.0
                                             : o.gyro_range_dps == 500  ? 65.5
                                             : o.gyro_range_dps == 1000 ? 32.8
                                                                        : 16.4);
      c.full_scale = o.gyro_range_dps;
      c.raw_full_scale = c.full_scale;
      break;
    case Sensor::mag:
      c.full_scale = o.mag_range_uT;
      if (o.mag_lsb_per_uT) {
        c.factor = *o.mag_lsb_per_uT;
        c.raw_full_scale = c.full_scale;
      } else {
        // AK8963 µT/LSB; its counts clip at the register limits, so the bits decide in raw units.
        c.factor = o.mag_bits == 14 ? 0.6 : 0.15;
        c.multiply = true;
        c.raw_full_scale = std::numeric_limits<double>::infinity();
        if (o.mag_bits == 14) {
          c.count_hi = 8190;
          c.count_lo = -8190;
        }
      }
      break;
  }
  return c;
}

}  // namespace detail
}  // namespace imucal::hw
