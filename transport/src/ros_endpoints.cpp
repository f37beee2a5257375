// The endpoints of the ROS 2 topics (ros.hpp, idl/ros2.idl): per message, the idlc struct, the
// QoS of ROS's profiles, and the conversions; ROS's naming rules.
#include <imucal/transport/ros.hpp>

#include <imucal/estimator/units.hpp>

#include <cmath>
#include <limits>

#include "endpoint_impl.hpp"
#include "ros2.h"

namespace imucal::transport {

std::optional<RosTime> rosTimeFromNs(std::int64_t ns) {
  constexpr std::int64_t kNsPerS = 1'000'000'000;
  std::int64_t sec = ns / kNsPerS;
  std::int64_t rem = ns % kNsPerS;
  if (rem < 0) {
    rem += kNsPerS;
    --sec;
  }
  if (sec < std::numeric_limits<std::int32_t>::min() || sec > std::numeric_limits<std::int32_t>::max()) {
    return std::nullopt;
  }
  return RosTime{static_cast<std::int32_t>(sec), static_cast<std::uint32_t>(rem)};
}

double rosFromImucalUnits(Sensor kind) {
  switch (kind) {
    case Sensor::accel: return kStandardGravity;
    case Sensor::gyro: return kDegToRad;
    case Sensor::mag: return 1e-6;
  }
  return 1.0;
}

std::string rosTopic(std::string_view name) {
  std::string t = "rt";
  if (name.empty() || name.front() != '/') t += '/';
  t += name;
  return t;
}

namespace {

bool rosNameChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
}
bool digit(char c) { return c >= '0' && c <= '9'; }

}  // namespace

std::optional<std::string> rosNameProblem(std::string_view name) {
  const std::string quoted = "'" + std::string(name) + "'";
  if (name.empty() || name.front() != '/') return quoted + " does not start with '/'";
  if (name.size() > 1 && name.back() == '/') return quoted + " ends with '/'";
  for (std::size_t i = 0; i < name.size(); ++i) {
    const char c = name[i];
    if (c == '/') {
      if (i + 1 < name.size() && name[i + 1] == '/') return quoted + " has an empty token ('//')";
      if (i + 1 < name.size() && digit(name[i + 1])) return quoted + ": a token starts with a digit";
    } else if (!rosNameChar(c)) {
      return quoted + " holds '" + std::string(1, c) + "' (a ROS name has only letters, digits, '_' and '/')";
    }
  }
  return std::nullopt;
}

RosNamespace expandRosNamespace(std::string_view pattern, std::string_view sensor_id) {
  constexpr std::string_view kKey = "{sensor_id}";
  std::string id;
  id.reserve(sensor_id.size() + 1);
  for (const char c : sensor_id) id += rosNameChar(c) ? c : '_';
  RosNamespace out;
  out.changed = id != sensor_id;
  for (std::size_t i = 0; i < pattern.size();) {
    if (pattern.substr(i, kKey.size()) == kKey) {
      // A token must not start with a digit: "_9dof" for "9dof" at the start of a token.
      if (!id.empty() && digit(id.front()) && (out.name.empty() || out.name.back() == '/')) {
        out.name += '_';
        out.changed = true;
      }
      out.name += id;
      i += kKey.size();
    } else {
      out.name += pattern[i++];
    }
  }
  return out;
}

namespace detail {

namespace {

void putTime(RosTime t, builtin_interfaces_msg_dds__Time_& d) {
  d.sec = t.sec;
  d.nanosec = t.nanosec;
}
void getTime(const builtin_interfaces_msg_dds__Time_& d, RosTime& t) {
  t.sec = d.sec;
  t.nanosec = d.nanosec;
}
/// Points the IDL's unbounded string at s (valid while the message is being written).
char* borrow(const std::string& s) { return const_cast<char*>(s.c_str()); }
void getText(const char* src, std::string& dst) {
  if (src == nullptr) {
    dst.clear();
  } else {
    dst.assign(src);
  }
}
void putVector(const Vec3& v, geometry_msgs_msg_dds__Vector3_& d) {
  d.x = v.x();
  d.y = v.y();
  d.z = v.z();
}
void getVector(const geometry_msgs_msg_dds__Vector3_& d, Vec3& v) { v = Vec3(d.x, d.y, d.z); }
void putCov(const RosCovariance& c, double (&d)[9]) {
  for (std::size_t i = 0; i < 9; ++i) d[i] = c[i];
}
void getCov(const double (&d)[9], RosCovariance& c) {
  for (std::size_t i = 0; i < 9; ++i) c[i] = d[i];
}
void scaleVec(double (&v)[3], double s) {
  for (double& x : v) x *= s;
}

/// The ROS 2 sensor-data profile (SensorDataQoS) and the latched one.
constexpr QosDefaults kSensorData{false, false, 5, 5, true};
constexpr QosDefaults kLatched{true, true, 1, 1, true};

}  // namespace

template <>
struct Traits<RosImuMessage> {
  using Idl = sensor_msgs_msg_dds__Imu_;
  static const dds_topic_descriptor_t* descriptor() { return &sensor_msgs_msg_dds__Imu__desc; }
  static constexpr const char* topic = "rt/imu/data_raw";
  static constexpr QosDefaults qos = kSensorData;
  static void toIdl(const RosImuMessage& m, Idl& d) {
    putTime(m.stamp, d.header.stamp);
    d.header.frame_id = borrow(m.frame_id);
    d.orientation.x = m.orientation[0];
    d.orientation.y = m.orientation[1];
    d.orientation.z = m.orientation[2];
    d.orientation.w = m.orientation[3];
    putCov(m.orientation_covariance, d.orientation_covariance);
    putVector(m.angular_velocity, d.angular_velocity);
    putCov(m.angular_velocity_covariance, d.angular_velocity_covariance);
    putVector(m.linear_acceleration, d.linear_acceleration);
    putCov(m.linear_acceleration_covariance, d.linear_acceleration_covariance);
  }
  static void fromIdl(const Idl& d, RosImuMessage& m) {
    getTime(d.header.stamp, m.stamp);
    getText(d.header.frame_id, m.frame_id);
    m.orientation = {d.orientation.x, d.orientation.y, d.orientation.z, d.orientation.w};
    getCov(d.orientation_covariance, m.orientation_covariance);
    getVector(d.angular_velocity, m.angular_velocity);
    getCov(d.angular_velocity_covariance, m.angular_velocity_covariance);
    getVector(d.linear_acceleration, m.linear_acceleration);
    getCov(d.linear_acceleration_covariance, m.linear_acceleration_covariance);
  }
};

template <>
struct Traits<RosMagMessage> {
  using Idl = sensor_msgs_msg_dds__MagneticField_;
  static const dds_topic_descriptor_t* descriptor() { return &sensor_msgs_msg_dds__MagneticField__desc; }
  static constexpr const char* topic = "rt/imu/mag";
  static constexpr QosDefaults qos = kSensorData;
  static void toIdl(const RosMagMessage& m, Idl& d) {
    putTime(m.stamp, d.header.stamp);
    d.header.frame_id = borrow(m.frame_id);
    putVector(m.magnetic_field, d.magnetic_field);
    putCov(m.magnetic_field_covariance, d.magnetic_field_covariance);
  }
  static void fromIdl(const Idl& d, RosMagMessage& m) {
    getTime(d.header.stamp, m.stamp);
    getText(d.header.frame_id, m.frame_id);
    getVector(d.magnetic_field, m.magnetic_field);
    getCov(d.magnetic_field_covariance, m.magnetic_field_covariance);
  }
};

template <>
struct Traits<RosCalibrationMessage> {
  using Idl = imucal_msgs_msg_dds__Calibration_;
  static const dds_topic_descriptor_t* descriptor() { return &imucal_msgs_msg_dds__Calibration__desc; }
  static constexpr const char* topic = "rt/imucal/calibration";
  static constexpr QosDefaults qos = kLatched;
  static std::uint8_t kindCode(Sensor s) {  // Calibration.msg's KIND_*
    switch (s) {
      case Sensor::accel: return imucal_msgs_msg_Calibration_Constants_KIND_ACCEL;
      case Sensor::gyro: return imucal_msgs_msg_Calibration_Constants_KIND_GYRO;
      case Sensor::mag: return imucal_msgs_msg_Calibration_Constants_KIND_MAG;
    }
    return 0;
  }
  static Sensor kindOf(std::uint8_t code) {
    return code == imucal_msgs_msg_Calibration_Constants_KIND_GYRO  ? Sensor::gyro
           : code == imucal_msgs_msg_Calibration_Constants_KIND_MAG ? Sensor::mag
                                                                    : Sensor::accel;
  }
  static void toIdl(const RosCalibrationMessage& m, Idl& d) {
    putTime(m.stamp, d.header.stamp);
    d.header.frame_id = borrow(m.frame_id);
    d.sensor_id = borrow(m.sensor_id);
    d.kind = kindCode(m.kind);
    d.version = m.version;
    const Calibration& c = m.cal;
    const double s = rosFromImucalUnits(m.kind);  // reading units → SI
    const double g = kDegToRad;                   // the gyro fields: deg/s → rad/s
    putMat(c.A, d.matrix);
    putVec(c.b * s, d.bias);
    d.radius = c.radius * s;
    putMat(c.A_std, d.matrix_std);
    putVec(c.b_std * s, d.bias_std);
    putVec(c.gyro_bias_dps * g, d.gyro_bias);
    putVec(c.gyro_scale, d.gyro_scale);
    putVec(c.gyro_bias_std_dps * g, d.gyro_bias_std);
    putVec(c.gyro_scale_std, d.gyro_scale_std);
    d.gyro_temp_ref = c.gyro_temp_ref_c;
    putVec(c.gyro_temp_slope_dps_per_c * g, d.gyro_temp_slope);
    putVec(c.gyro_temp_slope_std_dps_per_c * g, d.gyro_temp_slope_std);
    d.coverage = m.quality.coverage;
    d.residual = m.quality.residual * s;
    d.samples = m.quality.samples;
  }
  static void fromIdl(const Idl& d, RosCalibrationMessage& m) {
    getTime(d.header.stamp, m.stamp);
    getText(d.header.frame_id, m.frame_id);
    getText(d.sensor_id, m.sensor_id);
    m.kind = kindOf(d.kind);
    m.version = d.version;
    Calibration& c = m.cal;
    const double s = 1.0 / rosFromImucalUnits(m.kind);  // SI → reading units
    const double g = kRadToDeg;
    Idl t = d;  // scaled copies of the arrays (the strings are not touched)
    scaleVec(t.bias, s);
    scaleVec(t.bias_std, s);
    scaleVec(t.gyro_bias, g);
    scaleVec(t.gyro_bias_std, g);
    scaleVec(t.gyro_temp_slope, g);
    scaleVec(t.gyro_temp_slope_std, g);
    getMat(t.matrix, c.A);
    getVec(t.bias, c.b);
    c.radius = d.radius * s;
    getMat(t.matrix_std, c.A_std);
    getVec(t.bias_std, c.b_std);
    getVec(t.gyro_bias, c.gyro_bias_dps);
    getVec(t.gyro_scale, c.gyro_scale);
    getVec(t.gyro_bias_std, c.gyro_bias_std_dps);
    getVec(t.gyro_scale_std, c.gyro_scale_std);
    c.gyro_temp_ref_c = d.gyro_temp_ref;
    getVec(t.gyro_temp_slope, c.gyro_temp_slope_dps_per_c);
    getVec(t.gyro_temp_slope_std, c.gyro_temp_slope_std_dps_per_c);
    m.quality.coverage = d.coverage;
    m.quality.residual = d.residual * s;
    m.quality.samples = d.samples;
  }
};

}  // namespace detail

template class Writer<RosImuMessage>;
template class Writer<RosMagMessage>;
template class Writer<RosCalibrationMessage>;
template class Reader<RosImuMessage>;
template class Reader<RosMagMessage>;
template class Reader<RosCalibrationMessage>;

}  // namespace imucal::transport
