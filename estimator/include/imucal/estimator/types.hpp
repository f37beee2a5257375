#pragma once
/// The fixed-size Eigen types and the sample type that every layer of imucal shares. Every
/// matrix, vector and quaternion alias of imucal is defined here and nowhere else.
///
/// Units are part of the names: accelerometer in g, gyroscope in deg/s, magnetometer in µT,
/// temperature in °C, time as int64 nanoseconds. Whatever a file or device delivers is converted
/// into these units at the edge (hardware/, simulation/), never inside the estimators
/// (conversions: units.hpp).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>

namespace imucal {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec9 = Eigen::Matrix<double, 9, 1>;    ///< e.g. the ellipsoid parameters θ = (b, T)
using Vec10 = Eigen::Matrix<double, 10, 1>;  ///< e.g. the algebraic quadric's coefficients
using Vec18 = Eigen::Matrix<double, 18, 1>;
using Row9 = Eigen::Matrix<double, 1, 9>;
using Mat2 = Eigen::Matrix2d;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat9 = Eigen::Matrix<double, 9, 9>;
using Mat10 = Eigen::Matrix<double, 10, 10>;
using Mat34 = Eigen::Matrix<double, 3, 4>;
using Mat43 = Eigen::Matrix<double, 4, 3>;
/// Unit quaternion of a rotation (so3.hpp); q_wb maps body-frame vectors to the world frame.
using Quat = Eigen::Quaterniond;

/// Which channels a sample carries (bit set).
enum class Channel : std::uint8_t {
  time = 1U << 0U,
  accel = 1U << 1U,
  gyro = 1U << 2U,
  mag = 1U << 3U,
  temp = 1U << 4U,
};

/// The three vector sensors of a 9-DOF IMU.
enum class Sensor : std::uint8_t { accel, gyro, mag };

/// One IMU sample in engineering units.
struct Sample {
  std::int64_t t_ns = 0;        ///< time stamp [ns]; meaningful only if has(Channel::time)
  Vec3 accel_g = Vec3::Zero();  ///< specific force [g]
  Vec3 gyro_dps = Vec3::Zero(); ///< angular rate [deg/s]
  Vec3 mag_uT = Vec3::Zero();   ///< magnetic flux density [µT]
  double temp_c = 0.0;          ///< die temperature [°C]
  std::uint8_t present = 0;     ///< bit set of Channel

  [[nodiscard]] bool has(Channel c) const { return (present & static_cast<std::uint8_t>(c)) != 0; }
  void set(Channel c) { present = static_cast<std::uint8_t>(present | static_cast<std::uint8_t>(c)); }

  /// The vector of one sensor, in that sensor's unit.
  [[nodiscard]] const Vec3& vec(Sensor s) const {
    return s == Sensor::accel ? accel_g : (s == Sensor::gyro ? gyro_dps : mag_uT);
  }
  [[nodiscard]] Vec3& vec(Sensor s) {
    return s == Sensor::accel ? accel_g : (s == Sensor::gyro ? gyro_dps : mag_uT);
  }
};

[[nodiscard]] constexpr Channel channelOf(Sensor s) {
  return s == Sensor::accel ? Channel::accel : (s == Sensor::gyro ? Channel::gyro : Channel::mag);
}
[[nodiscard]] constexpr const char* name(Sensor s) {
  return s == Sensor::accel ? "accel" : (s == Sensor::gyro ? "gyro" : "mag");
}
[[nodiscard]] constexpr const char* unit(Sensor s) {
  return s == Sensor::accel ? "g" : (s == Sensor::gyro ? "deg/s" : "uT");
}

}  // namespace imucal
