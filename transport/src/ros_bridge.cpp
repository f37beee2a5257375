// RosSink (ros_bridge.hpp): the service's results on the ROS 2 topics, next to imucal/*.
#include <imucal/transport/ros_bridge.hpp>

#include <imucal/estimator/units.hpp>
#include <imucal/service/text.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>

namespace imucal::transport {

namespace {

constexpr std::uint8_t bit(Channel c) { return static_cast<std::uint8_t>(c); }

/// pattern with every "{sensor_id}" replaced by id.
std::string expandFrameId(std::string_view pattern, std::string_view id) {
  constexpr std::string_view kKey = "{sensor_id}";
  std::string out;
  for (std::size_t i = 0; i < pattern.size();) {
    if (pattern.substr(i, kKey.size()) == kKey) {
      out += id;
      i += kKey.size();
    } else {
      out += pattern[i++];
    }
  }
  return out;
}

/// The ROS name of `leaf` in namespace ns ("/" has no trailing token).
std::string inNamespace(const std::string& ns, std::string_view leaf) {
  std::string n = ns;
  if (n.empty() || n.back() != '/') n += '/';
  n += leaf;
  return n;
}

void putCovariance(const Mat3& c, RosCovariance& out) {
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) {
      // The upper triangle mirrored: exactly symmetric whatever the rounding of the sums.
      out[static_cast<std::size_t>(3 * r + k)] = r <= k ? c(r, k) : c(k, r);
    }
  }
}

}  // namespace

std::optional<std::string> RosSinkOptions::validate() const {
  // A probe id: every id is made a valid token by expandRosNamespace, so the pattern decides.
  const RosNamespace probe = expandRosNamespace(ros_namespace, "imu0");
  if (auto why = rosNameProblem(probe.name)) {
    return "the ROS namespace '" + ros_namespace + "' is not a ROS name: with sensor id imu0 it gives " + *why;
  }
  if (frame_id.empty()) return "the frame id is empty";
  return std::nullopt;
}

/// The accel or mag calibration in use, prepared for the covariance of a corrected vector c
/// (imucal units, g or µT): c = scale·A·d, d = m − b.
struct EllipsoidTerms {
  bool valid = false;
  Mat3 fixed = Mat3::Zero();   ///< k²·(σ̂²·A·Aᵀ + A·diag(b_std²)·Aᵀ) [SI²]
  Mat3 d_of_c = Mat3::Zero();  ///< d = d_of_c·c: A⁻¹/scale (zero if A is singular)
  Mat3 a_var = Mat3::Zero();   ///< k²·A_std² per entry [SI² per sensor unit²]

  void set(const Calibration& cal, const Quality& q, double scale, double unit) {
    const double k = unit * scale;
    const double k2 = k * k;
    const Mat3 bn = cal.A * cal.b_std.asDiagonal();
    fixed = k2 * (q.residual * q.residual * (cal.A * cal.A.transpose()) + bn * bn.transpose());
    bool invertible = false;
    double det = 0.0;
    Mat3 inv;
    cal.A.computeInverseAndDetWithCheck(inv, det, invertible);
    d_of_c = invertible && inv.allFinite() && scale > 0.0 ? Mat3(inv / scale) : Mat3::Zero();
    a_var = k2 * cal.A_std.cwiseAbs2();
    valid = fixed.allFinite() && a_var.allFinite();
  }

  /// The covariance of the corrected vector c [SI²].
  [[nodiscard]] Mat3 covariance(const Vec3& c) const {
    const Vec3 d = d_of_c * c;
    Mat3 cov = fixed;
    for (int i = 0; i < 3; ++i) {
      for (int j = i; j < 3; ++j) {
        // ∂c/∂A_ij for a symmetric A (A_ij = A_ji is one parameter).
        Vec3 g = Vec3::Zero();
        g(i) += d(j);
        if (j != i) g(j) += d(i);
        cov += a_var(i, j) * (g * g.transpose());
      }
    }
    return cov;
  }
};

/// Whether a sensor-data writer has readers, as last looked up (steady clock [ns]).
struct RosSink::Matched {
  bool readers = false;
  std::int64_t next_check_ns = std::numeric_limits<std::int64_t>::min();
};

struct RosSink::Stream {
  std::string ns;         ///< the sensor's ROS namespace
  bool ok = true;         ///< ns is a ROS name (else nothing is published)
  std::uint8_t seen = 0;  ///< Channel bits the sensor's samples have carried so far
  std::optional<RosImuWriter> imu;
  std::optional<RosMagWriter> mag;
  std::array<std::optional<RosCalibrationWriter>, 3> cal;
  RosImuMessage imu_msg;
  RosMagMessage mag_msg;
  RosCalibrationMessage cal_msg;
  EllipsoidTerms accel, magnet;
  bool gyro_valid = false;
  Vec3 gyro_bias_var = Vec3::Zero();   ///< [(deg/s)²]
  Vec3 gyro_scale = Vec3::Ones();
  Vec3 gyro_scale_var = Vec3::Zero();  ///< [1]
  Vec3 gyro_noise_var = Vec3::Zero();  ///< [(deg/s)²]
  Matched imu_matched, mag_matched;
  bool have_ref = false;  ///< the stamp reference is set (its first sample with a relative stamp)
  std::int64_t t0_ns = 0, sys0_ns = 0;
  bool dirty = false;
};

RosSink::RosSink(Participant& participant, service::ServiceSink& inner, RosSinkOptions options)
    : participant_(participant), inner_(inner), options_(std::move(options)) {
  if (auto why = options_.validate()) throw Error(*why, 0);
  dirty_.reserve(64);
}

RosSink::~RosSink() = default;

template <class F>
void RosSink::survive(F&& write) {
  try {
    write();
  } catch (const std::exception& e) {
    if (counters_.errors++ == 0) first_error_ = e.what();
  }
}

std::int64_t RosSink::systemNow() const {
  if (options_.system_clock_ns) return options_.system_clock_ns();
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

const std::string* RosSink::rosNamespace(std::string_view sensor_id) const {
  const auto it = streams_.find(sensor_id);
  return it == streams_.end() ? nullptr : &it->second->ns;
}

RosSink::Stream& RosSink::streamFor(std::string_view sensor_id) {
  if (last_ != nullptr && last_->cal_msg.sensor_id == sensor_id) return *last_;
  if (const auto it = streams_.find(sensor_id); it != streams_.end()) {
    last_ = it->second.get();
    return *last_;
  }
  auto s = std::make_unique<Stream>();
  const RosNamespace ns = expandRosNamespace(options_.ros_namespace, sensor_id);
  s->ns = ns.name;
  const auto problem = rosNameProblem(s->ns);
  s->ok = !problem;
  if ((ns.changed || problem) && options_.on_notice && reported_ids_ < kReportedIds) {
    ++reported_ids_;
    options_.on_notice(
        "sensor id '" + service::terminalSafe(sensor_id) + "': " +
        (problem ? "not published on ROS topics: " + *problem
                 : "published in the ROS namespace " + s->ns +
                       " (a ROS name holds only letters, digits and '_', and no token starts with a digit)") +
        (reported_ids_ == kReportedIds ? " (further altered ids are not told)" : ""));
  }
  if (options_.on_notice && reported_ids_ < kReportedIds) {
    // Two sensors in one namespace mix their messages on the same topics (a pattern without
    // {sensor_id} and several sensors, or ids that differ only in characters ROS names lack).
    for (const auto& [other, st] : streams_) {
      if (st->ns != s->ns) continue;
      ++reported_ids_;
      options_.on_notice("sensor id '" + service::terminalSafe(sensor_id) + "' shares the ROS namespace " + s->ns +
                         " with '" + service::terminalSafe(other) +
                         "': their messages mix on the same topics (put {sensor_id} in --ros-namespace)" +
                         (reported_ids_ == kReportedIds ? " (further are not told)" : ""));
      break;
    }
  }
  const std::string frame = expandFrameId(options_.frame_id, sensor_id);
  s->imu_msg.frame_id = frame;
  s->imu_msg.orientation_covariance = rosNotProvided();
  s->mag_msg.frame_id = frame;
  s->cal_msg.frame_id = frame;
  s->cal_msg.sensor_id.assign(sensor_id);
  Stream* p = s.get();
  streams_.emplace(std::string(sensor_id), std::move(s));
  last_ = p;
  return *p;
}

std::optional<RosTime> RosSink::rosStamp(const Stream& s, std::int64_t t_ns) const {
  if (t_ns >= kAbsoluteStampNs) return rosTimeFromNs(t_ns);
  if (!s.have_ref) return rosTimeFromNs(systemNow());  // a calibration before the first sample
  std::int64_t d = 0;
  std::int64_t ns = 0;
  if (__builtin_sub_overflow(t_ns, s.t0_ns, &d) || __builtin_add_overflow(s.sys0_ns, d, &ns)) return std::nullopt;
  return rosTimeFromNs(ns);
}

void RosSink::markDirty(Stream& s) {
  if (s.dirty) return;
  s.dirty = true;
  dirty_.push_back(&s);
}

void RosSink::flushStream(Stream& s) {
  survive([&] {
    if (s.imu) s.imu->flush();
    if (s.mag) s.mag->flush();
    for (auto& w : s.cal) {
      if (w) w->flush();
    }
  });
  s.dirty = false;
}

void RosSink::refreshGyroNoise(Stream& s, std::string_view sensor_id) {
  if (svc_ == nullptr) return;
  Vec3 sigma = Vec3::Constant(svc_->options().online.gyro_noise_dps);
  if (const OnlinePipeline* p = svc_->pipeline(sensor_id); p != nullptr && p->run().gyro) {
    if (const auto& still = p->run().gyro->stillness().bias(); still && still->std_dps.allFinite()) {
      sigma = still->std_dps;
    }
  }
  s.gyro_noise_var = sigma.cwiseAbs2();
}

void RosSink::onParams(const service::ParamsUpdate& p) {
  inner_.onParams(p);
  Stream& s = streamFor(p.sensor_id);
  const Calibration& cal = p.accepted->est.cal;
  const Quality& q = p.accepted->est.quality;
  switch (p.kind) {
    case Sensor::accel: s.accel.set(cal, q, 1.0, kStandardGravity); break;
    case Sensor::mag: s.magnet.set(cal, q, p.mag_scale, 1e-6); break;
    case Sensor::gyro:
      s.gyro_valid = cal.gyro_scale.allFinite() && (cal.gyro_scale.array() != 0.0).all();
      s.gyro_bias_var = cal.gyro_bias_std_dps.cwiseAbs2();
      s.gyro_scale = cal.gyro_scale;
      s.gyro_scale_var = cal.gyro_scale_std.cwiseAbs2();
      refreshGyroNoise(s, p.sensor_id);
      break;
  }
  if (!s.ok) return;
  const auto stamp = rosStamp(s, p.accepted->est.stamp_ns);
  if (!stamp) {
    ++counters_.bad_stamp;
    return;
  }
  RosCalibrationMessage& m = s.cal_msg;
  m.stamp = *stamp;
  m.kind = p.kind;
  m.version = static_cast<std::uint32_t>(p.accepted->version);
  m.cal = cal;
  m.quality = q;
  auto& w = s.cal[index(p.kind)];
  survive([&] {
    if (!w) {
      w.emplace(participant_, EndpointOptions{std::nullopt, std::nullopt,
                                              rosTopic(inNamespace(s.ns, std::string("calibration/") + name(p.kind)))});
    }
    w->write(m);
    ++counters_.calibrations;
  });
  markDirty(s);
}

void RosSink::onStatus(const service::StatusUpdate& st) {
  inner_.onStatus(st);
  if (st.kind != Sensor::gyro) return;
  // The gyro noise from the latest still period, refreshed once per status period.
  const auto it = streams_.find(st.sensor_id);
  if (it != streams_.end()) refreshGyroNoise(*it->second, st.sensor_id);
}

namespace {

/// How often a sensor-data writer's matched readers are looked up [ns]: a sample of a topic
/// without a reader is neither converted nor written (BEST_EFFORT, VOLATILE: nobody would get
/// it), and a new subscriber is served within this time of its discovery.
constexpr std::int64_t kMatchRecheckNs = 100'000'000;

std::int64_t steadyNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

template <class W>
bool RosSink::hasReaders(std::optional<W>& w, Stream& s, std::string_view leaf, Matched& m) {
  survive([&] {
    if (!w) w.emplace(participant_, EndpointOptions{std::nullopt, std::nullopt, rosTopic(inNamespace(s.ns, leaf))});
    const std::int64_t now = steadyNs();
    if (now >= m.next_check_ns) {
      m.readers = w->matchedReaders() > 0;
      m.next_check_ns = now + kMatchRecheckNs;
    }
  });
  if (!w || !m.readers) {
    ++counters_.unread;
    return false;
  }
  return true;
}

void RosSink::onCorrected(std::string_view sensor_id, const CorrectedSample& c) {
  inner_.onCorrected(sensor_id, c);
  Stream& s = streamFor(sensor_id);
  s.seen = static_cast<std::uint8_t>(s.seen | c.present);
  if (!s.have_ref && c.t_ns < kAbsoluteStampNs) {
    // The stamp reference is the sensor's first sample, published or not.
    s.have_ref = true;
    s.t0_ns = c.t_ns;
    s.sys0_ns = systemNow();
  }
  if (!s.ok) return;
  constexpr std::size_t kA = index(Sensor::accel), kG = index(Sensor::gyro), kM = index(Sensor::mag);
  const bool has_a = c.has(Channel::accel), has_g = c.has(Channel::gyro);
  // A channel the sensor has carried but this sample lacks (left out as NaN or out of range):
  // no Imu, rather than a zero vector that a filter would take for a reading.
  const bool lacks = ((s.seen & bit(Channel::accel)) != 0 && !has_a) || ((s.seen & bit(Channel::gyro)) != 0 && !has_g);
  const bool imu = (has_a || has_g) && !lacks && (!has_a || (c.accepted[kA] && s.accel.valid)) &&
                   (!has_g || (c.accepted[kG] && s.gyro_valid));
  const bool mag = c.has(Channel::mag) && c.accepted[kM] && s.magnet.valid;
  if (!imu && !mag) return;
  const auto stamp = rosStamp(s, c.t_ns);
  if (!stamp) {
    ++counters_.bad_stamp;
    return;
  }
  if (imu && hasReaders(s.imu, s, "imu/data_raw", s.imu_matched)) {
    RosImuMessage& m = s.imu_msg;
    m.stamp = *stamp;
    if (has_a) {
      m.linear_acceleration = kStandardGravity * c.accel_g;
      putCovariance(s.accel.covariance(c.accel_g), m.linear_acceleration_covariance);
    } else {
      m.linear_acceleration.setZero();
      m.linear_acceleration_covariance = rosNotProvided();
    }
    if (has_g) {
      m.angular_velocity = c.gyro_rad_s;
      const Vec3 w_dps = c.gyro_rad_s * kRadToDeg;
      const Vec3 var_dps2 = (s.gyro_bias_var + s.gyro_noise_var + w_dps.cwiseAbs2().cwiseProduct(s.gyro_scale_var))
                                .cwiseQuotient(s.gyro_scale.cwiseAbs2());
      putCovariance(Mat3((kDegToRad * kDegToRad * var_dps2).asDiagonal()), m.angular_velocity_covariance);
    } else {
      m.angular_velocity.setZero();
      m.angular_velocity_covariance = rosNotProvided();
    }
    survive([&] {
      s.imu->write(m);
      ++counters_.imu;
    });
  }
  if (mag && hasReaders(s.mag, s, "imu/mag", s.mag_matched)) {
    RosMagMessage& m = s.mag_msg;
    m.stamp = *stamp;
    m.magnetic_field = 1e-6 * c.mag_uT;
    putCovariance(s.magnet.covariance(c.mag_uT), m.magnetic_field_covariance);
    survive([&] {
      s.mag->write(m);
      ++counters_.mag;
    });
  }
  markDirty(s);
}

void RosSink::flush() {
  inner_.flush();
  for (Stream* s : dirty_) flushStream(*s);
  dirty_.clear();
}

void RosSink::onForgotten(std::string_view sensor_id) {
  inner_.onForgotten(sensor_id);
  const auto it = streams_.find(sensor_id);
  if (it == streams_.end()) return;
  Stream* s = it->second.get();
  if (s->dirty) {
    flushStream(*s);
    std::erase(dirty_, s);
  }
  if (last_ == s) last_ = nullptr;
  streams_.erase(it);
}

}  // namespace imucal::transport
