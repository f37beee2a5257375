#pragma once
/// The ROS 2 topics, on plain Cyclone DDS (issue 19, docs/ros2.md, idl/ros2.idl): the messages
/// sensor_msgs/Imu, sensor_msgs/MagneticField and imucal_msgs/Calibration as C++ structs, their
/// typed endpoints, and ROS's naming rules.
///
///   topic (NS: a ROS namespace)  type                                    QoS
///   rt/NS/imu/data_raw            sensor_msgs::msg::dds_::Imu_            BEST_EFFORT, VOLATILE, KEEP_LAST 5
///   rt/NS/imu/mag                 sensor_msgs::msg::dds_::MagneticField_  BEST_EFFORT, VOLATILE, KEEP_LAST 5
///   rt/NS/calibration/KIND        imucal_msgs::msg::dds_::Calibration_    RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1
///
/// All keyless, XCDR1 (classic CDR), no type information needed: what rmw_cyclonedds uses, so
/// ROS 2 nodes and tools see these topics. Every endpoint is given its topic name
/// (EndpointOptions::topic, from rosTopic()).
#include <imucal/transport/endpoints.hpp>

#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/types.hpp>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace imucal::transport {

/// builtin_interfaces/Time: ROS time, seconds and nanoseconds since the Unix epoch.
struct RosTime {
  std::int32_t sec = 0;
  std::uint32_t nanosec = 0;
  friend bool operator==(const RosTime&, const RosTime&) = default;
};
/// ns since the epoch as a RosTime (floor: a negative time has nanosec in [0, 1e9)); nullopt
/// beyond the range of int32 seconds.
[[nodiscard]] std::optional<RosTime> rosTimeFromNs(std::int64_t ns);
/// The RosTime in ns (exact for every RosTime).
[[nodiscard]] constexpr std::int64_t nsFromRosTime(RosTime t) {
  return static_cast<std::int64_t>(t.sec) * 1'000'000'000 + static_cast<std::int64_t>(t.nanosec);
}

/// Row-major 3×3 covariance as ROS carries it (element 3·row + col); all zeros = unknown;
/// element 0 = −1: not provided.
using RosCovariance = std::array<double, 9>;
/// The covariance that says "not provided": {−1, 0, …}.
[[nodiscard]] constexpr RosCovariance rosNotProvided() { return {-1.0, 0, 0, 0, 0, 0, 0, 0, 0}; }

/// sensor_msgs/Imu, in SI (REP 103).
struct RosImuMessage {
  RosTime stamp;
  std::string frame_id;
  std::array<double, 4> orientation{0.0, 0.0, 0.0, 1.0};  ///< x, y, z, w
  RosCovariance orientation_covariance{};
  Vec3 angular_velocity = Vec3::Zero();                    ///< [rad/s]
  RosCovariance angular_velocity_covariance{};             ///< [(rad/s)²]
  Vec3 linear_acceleration = Vec3::Zero();                 ///< specific force [m/s²]
  RosCovariance linear_acceleration_covariance{};          ///< [(m/s²)²]
  friend bool operator==(const RosImuMessage&, const RosImuMessage&) = default;
};

/// sensor_msgs/MagneticField, in SI.
struct RosMagMessage {
  RosTime stamp;
  std::string frame_id;
  Vec3 magnetic_field = Vec3::Zero();      ///< [T]
  RosCovariance magnetic_field_covariance{};  ///< [T²]
  friend bool operator==(const RosMagMessage&, const RosMagMessage&) = default;
};

/// imucal_msgs/Calibration (ros/imucal_msgs/msg/Calibration.msg). `cal` and `quality` are in
/// imucal's units (g, deg/s, µT, as everywhere in C++); the endpoint converts them to SI on the
/// wire and back (rosFromImucalUnits()).
struct RosCalibrationMessage {
  RosTime stamp;         ///< sample time of the acceptance
  std::string frame_id;
  std::string sensor_id;
  Sensor kind = Sensor::accel;
  std::uint32_t version = 0;
  Calibration cal;
  Quality quality;
  friend bool operator==(const RosCalibrationMessage&, const RosCalibrationMessage&) = default;
};

/// The SI value of one imucal unit of `kind`'s readings: 9.80665 (m/s² per g), π/180 (rad/s
/// per deg/s) or 1e-6 (T per µT).
[[nodiscard]] double rosFromImucalUnits(Sensor kind);

/// The DDS topic of the ROS name `name`: "rt" + name, a relative name (no leading '/') taken as
/// relative to the root namespace, as ROS resolves it for a node in "/".
[[nodiscard]] std::string rosTopic(std::string_view name);

/// Why `name` is not a valid absolute ROS 2 name (rcl's rules: '/' then tokens of
/// [A-Za-z0-9_] separated by single '/', no token starting with a digit, no trailing '/'), or
/// nullopt.
[[nodiscard]] std::optional<std::string> rosNameProblem(std::string_view name);

/// A ROS namespace from a pattern whose "{sensor_id}" is replaced by `sensor_id`: characters a
/// ROS name cannot hold become '_', and a token that would start with a digit gets a leading '_'
/// ("imu-0.a" → "imu_0_a"; "/x/{sensor_id}" with "9dof" → "/x/_9dof"). `changed` says whether
/// the sensor id had to be altered.
struct RosNamespace {
  std::string name;
  bool changed = false;
};
[[nodiscard]] RosNamespace expandRosNamespace(std::string_view pattern, std::string_view sensor_id);

using RosImuWriter = Writer<RosImuMessage>;
using RosImuReader = Reader<RosImuMessage>;
using RosMagWriter = Writer<RosMagMessage>;
using RosMagReader = Reader<RosMagMessage>;
using RosCalibrationWriter = Writer<RosCalibrationMessage>;
using RosCalibrationReader = Reader<RosCalibrationMessage>;

extern template class Writer<RosImuMessage>;
extern template class Writer<RosMagMessage>;
extern template class Writer<RosCalibrationMessage>;
extern template class Reader<RosImuMessage>;
extern template class Reader<RosMagMessage>;
extern template class Reader<RosCalibrationMessage>;

}  // namespace imucal::transport
