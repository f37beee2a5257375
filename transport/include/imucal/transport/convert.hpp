#pragma once
/// From estimator results to topic messages (the only place that knows both).
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/gyro_filter.hpp>
#include <imucal/estimator/online_ellipsoid.hpp>
#include <imucal/transport/messages.hpp>

#include <optional>
#include <string>

namespace imucal::transport {

/// A, b, radius and their standard deviations (A = radius·T, the covariance of θ = (b, T)).
[[nodiscard]] Calibration calibrationOf(const OnlineEstimate& estimate);
/// A fixed calibration (no standard deviations).
[[nodiscard]] Calibration calibrationOf(const EllipsoidCalibration& cal);
/// Gyro bias, scale and their standard deviations (A = I, b = 0, radius 0).
[[nodiscard]] Calibration calibrationOf(const GyroEstimate& estimate);
/// coverage, residual = σ̂, samples.
[[nodiscard]] Quality qualityOf(const OnlineEstimate& estimate);
/// The status of an accel or mag estimator (accepted_version left 0).
[[nodiscard]] StatusMessage statusOf(const std::string& sensor_id, Sensor kind,
                                     std::int64_t stamp_ns, const OnlineEstimate& estimate);

/// The calibrations in use for one sensor; unset ones pass their channel through uncorrected
/// (accepted false).
struct Correction {
  std::optional<EllipsoidCalibration> accel;
  std::optional<EllipsoidCalibration> mag;
  std::optional<Vec3> gyro_bias_dps;
  std::optional<Vec3> gyro_scale;  ///< unset: 1
  bool accel_accepted = false;
  bool gyro_accepted = false;
  bool mag_accepted = false;
};

/// The corrected vectors of one raw sample: accel A·(m − b) [g] and its unit vector, gyro
/// (g − bias)/scale in rad/s, mag A·(m − b) [µT] and its unit vector (zero vector: unit 0).
[[nodiscard]] CorrectedMessage correct(const RawMessage& raw, const Correction& correction);
void correct(const RawMessage& raw, const Correction& correction, CorrectedMessage& out);

}  // namespace imucal::transport
