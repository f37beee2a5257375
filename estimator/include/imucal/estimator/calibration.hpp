#pragma once
/// The calibration vocabulary that every layer shares: the service decides and versions these,
/// the state file saves them, transport puts them on imucal/params, imucal/status and
/// imucal/corrected (idl/imucal.idl has the same fields), and benchmarks time the same correct().
///
/// Models (sensor units: accel g, gyro deg/s, mag µT):
///   accel, mag: corrected = A·(m − b), |corrected| ≈ radius (A symmetric);
///   gyro:       true rate = (reading − bias(T)) / scale, per axis, with the bias over the die
///               temperature T bias(T) = bias + slope·(T − T_ref) (gyro_temperature.hpp; a sample
///               without a temperature is corrected with bias alone).
/// Both are the identity at their defaults (A = I, b = 0; bias 0, scale 1).
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/gyro_filter.hpp>
#include <imucal/estimator/gyro_temperature.hpp>
#include <imucal/estimator/online_ellipsoid.hpp>
#include <imucal/estimator/types.hpp>

#include <array>
#include <cstddef>
#include <cstdint>

namespace imucal {

/// The index of per-sensor arrays (std::array<T, 3> in Sensor order: accel, gyro, mag).
[[nodiscard]] constexpr std::size_t index(Sensor s) { return static_cast<std::size_t>(s); }
inline constexpr std::array<Sensor, 3> kSensors{Sensor::accel, Sensor::gyro, Sensor::mag};

/// A calibration of one sensor with its 1σ standard deviations. An accel or mag calibration uses
/// A, b and radius (the gyro fields stay at their identity); a gyro calibration uses the gyro
/// fields (A = I, b = 0, radius = 0). A standard deviation is 0 where it is unknown, never NaN.
struct Calibration {
  Mat3 A = Mat3::Identity();  ///< [radius unit per sensor unit]
  Vec3 b = Vec3::Zero();      ///< [sensor unit]
  double radius = 0.0;        ///< |corrected| [g, µT or 1]; 0 for gyro
  Mat3 A_std = Mat3::Zero();  ///< of each entry of A (symmetric like A)
  Vec3 b_std = Vec3::Zero();  ///< [sensor unit]
  Vec3 gyro_bias_dps = Vec3::Zero();
  Vec3 gyro_scale = Vec3::Ones();  ///< [1]
  Vec3 gyro_bias_std_dps = Vec3::Zero();
  Vec3 gyro_scale_std = Vec3::Zero();
  /// The gyro bias over temperature: bias(T) = gyro_bias_dps + slope·(T − ref); slope 0 (and ref
  /// 0) without a temperature model. gyro_bias_std_dps is the std at the temperature of the estimate.
  double gyro_temp_ref_c = 0.0;                    ///< T0 [°C]
  Vec3 gyro_temp_slope_dps_per_c = Vec3::Zero();   ///< b1 [deg/s/°C]
  Vec3 gyro_temp_slope_std_dps_per_c = Vec3::Zero();

  /// A, b and radius as the batch fits give them.
  [[nodiscard]] EllipsoidCalibration ellipsoid() const { return {A, b, radius}; }
  friend bool operator==(const Calibration&, const Calibration&) = default;
};

/// How well the data determine an estimate.
struct Quality {
  double coverage = 0.0;  ///< fraction of directions seen [0, 1] (gyro: 0)
  double residual = 0.0;  ///< estimated noise σ̂ [sensor unit] (gyro: 0)
  double samples = 0.0;   ///< effective samples (gyro: filter predictions)
  friend bool operator==(const Quality&, const Quality&) = default;
};

/// A calibration with its quality at a sample time: the accepted one, or the current estimate.
struct CalibrationEstimate {
  Calibration cal;
  Quality quality;
  std::int64_t stamp_ns = 0;  ///< sample time of the estimate [ns]
  friend bool operator==(const CalibrationEstimate&, const CalibrationEstimate&) = default;
};

/// A fixed accel or mag calibration (no standard deviations).
[[nodiscard]] Calibration calibrationOf(const EllipsoidCalibration& cal);
/// A, b, radius and their standard deviations from the covariance of θ = (b, T), A = radius·T
/// (packEllipsoid's order).
[[nodiscard]] Calibration calibrationOf(const OnlineEstimate& estimate);
/// Gyro bias, scale and their standard deviations.
[[nodiscard]] Calibration calibrationOf(const GyroEstimate& estimate);
/// The same with the temperature model whose pre-correction the filter's input had: bias
/// b_filter + o at T0, slope b1 and its std (gyro_temperature.hpp). A model without a
/// measurement yet (not referenced) adds nothing.
[[nodiscard]] Calibration calibrationOf(const GyroEstimate& estimate, const GyroTemperature* temperature);
/// The gyro bias of a calibration at a temperature [deg/s] (bias + slope·(T − ref)).
[[nodiscard]] inline Vec3 gyroBiasAt(const Calibration& c, double temp_c) {
  return c.gyro_bias_dps + c.gyro_temp_slope_dps_per_c * (temp_c - c.gyro_temp_ref_c);
}
/// coverage, residual = σ̂, effective samples.
[[nodiscard]] Quality qualityOf(const OnlineEstimate& estimate);

/// One sample corrected. A channel that the raw sample lacks, or whose value is NaN or infinite,
/// is absent: its bit is clear in `present` and its vectors are zero.
struct CorrectedSample {
  std::int64_t t_ns = 0;         ///< the raw sample's stamp [ns]
  std::uint8_t present = 0;      ///< Channel bits (time included when the raw sample has it)
  Vec3 accel_g = Vec3::Zero();   ///< A·(m − b) [g]
  Vec3 accel_unit = Vec3::Zero();  ///< accel_g / |accel_g| (zero for a zero vector)
  Vec3 gyro_rad_s = Vec3::Zero();  ///< (reading − bias)/scale [rad/s]
  Vec3 mag_uT = Vec3::Zero();      ///< A·(m − b)·mag_scale [µT]
  Vec3 mag_unit = Vec3::Zero();
  /// By Sensor: a calibration was applied (else the raw value was passed through).
  std::array<bool, 3> accepted{};
  [[nodiscard]] bool has(Channel c) const { return (present & static_cast<std::uint8_t>(c)) != 0; }
  /// Every present sensor is corrected.
  [[nodiscard]] bool allAccepted() const;
  friend bool operator==(const CorrectedSample&, const CorrectedSample&) = default;
};

/// The calibrations to apply to a sample, by Sensor; a null one passes its channel through.
struct Correction {
  std::array<const Calibration*, 3> cal{};
  /// corrected mag [µT] = A·(m − b)·mag_scale (the service keeps the sensor's own scale, A·(m − b)
  /// being of size radius).
  double mag_scale = 1.0;
};

/// The present channels of s that hold a NaN or an infinity, as Channel bits.
[[nodiscard]] std::uint8_t nonFiniteChannels(const Sample& s);

/// raw's gyro corrected by a gyro calibration [deg/s]: (ω − bias)/scale, the bias at the sample's
/// temperature when it has one (gyroBiasAt), else the bias at T0.
[[nodiscard]] Vec3 correctedGyroDps(const Calibration& gyro, const Sample& raw);

/// The sample corrected with each calibration given. Non-finite channels are left out.
[[nodiscard]] CorrectedSample correct(const Sample& raw, const Correction& correction);

}  // namespace imucal
