#pragma once
/// Unit conversions used by more than one layer, defined once. imucal's sample units are g,
/// deg/s, µT, °C and int64 ns (types.hpp); the estimators work in rad internally.
#include <numbers>

namespace imucal {

inline constexpr double kDegToRad = std::numbers::pi / 180.0;  ///< [rad per deg]
inline constexpr double kRadToDeg = 180.0 / std::numbers::pi;  ///< [deg per rad]
/// Standard gravity (CGPM 1901), the m/s² in one g [m/s² per g].
inline constexpr double kStandardGravity = 9.80665;
/// Gyro noise figures per hour: a rate in deg/h is deg/s × kSecondsPerHour; an angle random walk
/// in deg/√h is deg/√s × kSqrtSecondsPerHour; a rate random walk in deg/h/√h is deg/s/√s × both.
inline constexpr double kSecondsPerHour = 3600.0;    ///< [s per h]
inline constexpr double kSqrtSecondsPerHour = 60.0;  ///< √(3600 s/h) [√s per √h]

}  // namespace imucal
