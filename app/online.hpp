#pragma once
// The online estimators run over a recorded log sample by sample, as the service will run them
// on a live stream: accelerometer and magnetometer ellipsoids (recursive ALS) and the gyro
// filter (attitude, bias, scale), the latter using the calibrations as they become available.
#include <imucal/estimator/gyro_filter.hpp>
#include <imucal/estimator/online_ellipsoid.hpp>

#include <iosfwd>
#include <optional>
#include <span>

namespace imucal::app {

struct OnlineSettings {
  double accel_radius = 1.0;  ///< [g]
  double mag_radius = 1.0;    ///< [µT] or 1 (field units)
  double rate_hz = 50.0;      ///< for logs without a time column
  double forgetting_time_s = 0.0;
  std::size_t trace_every = 50;  ///< samples between trace rows
};

struct OnlineRun {
  std::optional<OnlineEllipsoid> accel;
  std::optional<OnlineEllipsoid> mag;
  std::optional<GyroFilter> gyro;
};

/// Runs every estimator the samples have data for. With trace, writes a CSV row per sensor every
/// trace_every samples: the estimate and its standard deviations.
[[nodiscard]] OnlineRun runOnline(std::span<const Sample> samples, const OnlineSettings& settings,
                                  std::ostream* trace);

}  // namespace imucal::app
