// The ros2: source (ros_source.hpp): a ROS 2 driver's Imu and MagneticField topics as samples.
#include <imucal/transport/ros_source.hpp>

#include <imucal/estimator/units.hpp>
#include <imucal/hardware/waker.hpp>
#include <imucal/service/imu_mag_pairer.hpp>
#include <imucal/service/sources.hpp>
#include <imucal/service/text.hpp>
#include <imucal/transport/participant.hpp>
#include <imucal/transport/ros.hpp>

#include <algorithm>
#include <array>
#include <bitset>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <optional>
#include <vector>

namespace imucal::transport {

namespace {

constexpr double kGyroMaxRadS = 35.0;                       ///< ~2005 deg/s: beyond a 2000 deg/s gyro [rad/s]
constexpr double kAccelMaxMs2 = 16.0 * kStandardGravity;    ///< 16 g [m/s²]
constexpr double kMagMaxT = 0.01;                           ///< 10 mT, 200× the Earth's field [T]
constexpr double kTeslaToMicro = 1e6;                       ///< [µT per T]
constexpr std::size_t kNormWindow = 32;                     ///< messages of the mean |accel|
constexpr double kAccelInG_lo = 0.5, kAccelInG_hi = 2.5;    ///< a mean |accel| in g, read as m/s² [m/s²]
constexpr auto kWaitSlice = std::chrono::milliseconds(20);  ///< the longest wait before stop() is seen
/// Nothing taken for this long [host time]: the IMU samples still waiting for the mag stream are
/// released as they are (the end of a stream holds back no samples).
constexpr auto kFlushQuiet = std::chrono::milliseconds(500);

/// The causes of dropped input, each reported once.
enum class Cause : std::uint8_t {
  imu_no_stamp, mag_no_stamp, imu_nonfinite, mag_nonfinite, gyro_units, accel_range, accel_in_g,
  mag_units, bad_frame_id, imu_frame_changed, mag_frame_changed, imu_empty, imu_stale, mag_stale,
  mag_late, mag_surplus, mag_unpaired, count
};

std::string fmt(double v, const char* f = "%.4g") {
  char b[48];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

bool finite(const Vec3& v) { return v.allFinite(); }

/// "/a/b" for "a/b" and "/a/b".
std::string absoluteName(std::string_view name) {
  std::string out;
  if (name.empty() || name.front() != '/') out += '/';
  out += name;
  return out;
}

}  // namespace

std::optional<std::string> parseRosSourceSpec(std::string_view text, RosSourceOptions& o) {
  const std::size_t q = text.find('?');
  const std::string_view topics = text.substr(0, q);
  if (topics.empty()) return "ros2: no topic (ros2:IMU_TOPIC[,MAG_TOPIC], e.g. ros2:/imu/data_raw,/imu/mag)";
  const std::size_t comma = topics.find(',');
  const std::string_view imu = topics.substr(0, comma);
  const std::string_view mag = comma == std::string_view::npos ? std::string_view{} : topics.substr(comma + 1);
  if (mag.find(',') != std::string_view::npos) return "ros2: at most two topics (IMU_TOPIC,MAG_TOPIC)";
  if (imu.empty()) return "ros2: the IMU topic is empty";
  if (comma != std::string_view::npos && mag.empty()) return "ros2: the magnetometer topic after ',' is empty";
  o.imu_topic = absoluteName(imu);
  if (auto why = rosNameProblem(o.imu_topic)) return "ros2: IMU topic " + *why;
  if (!mag.empty()) {
    o.mag_topic = absoluteName(mag);
    if (auto why = rosNameProblem(o.mag_topic)) return "ros2: magnetometer topic " + *why;
    if (o.mag_topic == o.imu_topic) return "ros2: the IMU and magnetometer topics are the same (" + o.imu_topic + ")";
  }
  if (q == std::string_view::npos) return std::nullopt;
  auto params = service::parseSourceOptions(text.substr(q + 1));
  if (!params) return "ros2: " + params.error();
  for (const auto& [key, value] : params.value()) {
    try {
      std::size_t used = 0;
      if (key == "window") {
        o.window_s = std::stod(value, &used);
        if (used != value.size() || !(o.window_s > 0.0 && o.window_s <= 10.0)) throw std::invalid_argument("");
      } else if (key == "depth") {
        o.depth = std::stoi(value, &used);
        if (used != value.size() || o.depth < 1 || o.depth > 100000) throw std::invalid_argument("");
      } else {
        return "ros2: unknown option '" + key + "' (window=S, depth=N)";
      }
    } catch (const std::exception&) {
      return "ros2: " + key + "='" + value +
             "': " + (key == "window" ? "a hold window in s, 0 < window <= 10" : "a reader depth, 1..100000");
    }
  }
  return std::nullopt;
}

std::string rosSourceHelp() {
  return "  ros2:IMU_TOPIC[,MAG_TOPIC][?window=0.1&depth=256]   a ROS 2 driver's topics over DDS\n"
         "      (sensor_msgs/Imu and sensor_msgs/MagneticField, BEST_EFFORT, on --domain, e.g.\n"
         "      ros2:/imu/data_raw,/imu/mag); m/s2 -> g, rad/s -> deg/s, T -> uT; stamps from\n"
         "      header.stamp (ns since the epoch); sensor id --sensor-id, else the frame_id.\n"
         "      Each mag sample goes once to the IMU sample nearest in time; an IMU sample waits\n"
         "      for the mag stream at most window s of sample time. Dropped, counted and warned\n"
         "      about once: stamp 0, NaN/inf, gyro > 35 rad/s, accel > 16 g or a mean |accel|\n"
         "      near 1 m/s2 (g?), mag > 0.01 T (uT or gauss?), a frame_id that changes or is no\n"
         "      sensor id, stamps going back, mag samples no IMU sample takes. A live source:\n"
         "      --speed does not pace it.\n";
}

struct RosSource::Impl {
  RosSourceOptions o;
  hw::Waker waker;
  std::optional<Participant> participant;
  std::optional<RosImuReader> imu;
  std::optional<RosMagReader> mag;
  service::ImuMagPairer pairer;
  std::string imu_dds, mag_dds;       ///< the DDS topic names
  std::vector<RosImuMessage> imu_in;  ///< taken, not yet given to the pairer
  std::vector<RosMagMessage> mag_in;
  std::size_t imu_pos = 0, mag_pos = 0;
  std::optional<std::string> imu_frame, mag_frame;  ///< each stream's first accepted frame_id
  std::string id;                                   ///< sensorId()
  std::array<double, kNormWindow> norms{};          ///< the latest |accel| [m/s²]
  std::size_t norm_n = 0, norm_next = 0;
  std::bitset<static_cast<std::size_t>(Cause::count)> warned;
  hw::SourceStatus st;  ///< this thread's copy
  mutable std::mutex mutex;
  hw::SourceStatus shared;  ///< status(): st as of the last sync
  std::chrono::steady_clock::time_point last_sample = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_taken = std::chrono::steady_clock::now();

  Impl(RosSourceOptions opts, service::ImuMagPairerOptions po) : o(std::move(opts)), pairer(po) {}

  /// Tells what(), once per cause (the text is only made then: no allocation per bad message).
  template <class Text>
  void warn(Cause c, Text what) {
    const auto bit = static_cast<std::size_t>(c);
    if (warned.test(bit)) return;
    warned.set(bit);
    st.detail = what();
    if (o.on_notice) o.on_notice(describe() + ": " + st.detail);
  }
  [[nodiscard]] std::string describe() const {
    return "ros2:" + o.imu_topic + (o.mag_topic.empty() ? "" : "," + o.mag_topic);
  }
  void sync() {
    std::lock_guard lock(mutex);
    shared = st;
  }

  /// The frame rule of one stream (ros_source.hpp); false: the message is dropped.
  bool frameOk(const std::string& frame, bool imu_stream) {
    std::optional<std::string>& locked = imu_stream ? imu_frame : mag_frame;
    const std::string& topic = imu_stream ? o.imu_topic : o.mag_topic;
    if (!locked) {
      if (imu_stream && o.sensor_id.empty()) {
        if (auto why = service::checkSensorId(frame)) {
          ++st.bad_frame;
          warn(Cause::bad_frame_id, [&] {
            return std::string(topic + ": the frame_id is not usable as a sensor id (" + *why +
                               "): its messages are dropped; give --sensor-id");
          });
          return false;
        }
        id = frame;
      }
      locked = frame;
      return true;
    }
    if (frame == *locked) return true;
    ++st.bad_frame;
    warn(imu_stream ? Cause::imu_frame_changed : Cause::mag_frame_changed, [&] {
      return topic + ": frame_id '" + service::terminalSafe(frame) + "' after '" + service::terminalSafe(*locked) +
             "' (a second sensor on the topic?): only '" + service::terminalSafe(*locked) +
             "' is used, the others are dropped";
    });
    return false;
  }

  /// Checks and converts one Imu message and gives it to the pairer.
  void feed(const RosImuMessage& m) {
    if (m.stamp.sec == 0 && m.stamp.nanosec == 0) {
      ++st.no_stamp;
      warn(Cause::imu_no_stamp, [&] {
        return std::string(o.imu_topic + ": header.stamp is 0 (the driver does not fill the header): dropped");
      });
      return;
    }
    const bool has_accel = m.linear_acceleration_covariance[0] != -1.0;
    const bool has_gyro = m.angular_velocity_covariance[0] != -1.0;
    if (!has_accel && !has_gyro) {
      ++st.malformed;
      st.last_malformed = "an Imu message with neither linear_acceleration nor angular_velocity (covariance[0] = -1)";
      warn(Cause::imu_empty, [&] { return std::string(o.imu_topic + ": " + st.last_malformed + ": dropped"); });
      return;
    }
    if ((has_accel && !finite(m.linear_acceleration)) || (has_gyro && !finite(m.angular_velocity))) {
      ++st.nonfinite;
      warn(Cause::imu_nonfinite, [&] {
        return std::string(o.imu_topic +
                           ": NaN or inf in linear_acceleration or angular_velocity "
                           "(a driver's placeholder for a failed reading?): dropped");
      });
      return;
    }
    if (has_gyro && m.angular_velocity.cwiseAbs().maxCoeff() > kGyroMaxRadS) {
      ++st.implausible;
      warn(Cause::gyro_units, [&] {
        return std::string(o.imu_topic + ": angular_velocity " + fmt(m.angular_velocity.cwiseAbs().maxCoeff()) +
                           " rad/s is beyond 35 rad/s (2000 deg/s): the driver publishes deg/s, not rad/s? "
                           "Dropped");
      });
      return;
    }
    if (has_accel) {
      const double a_max = m.linear_acceleration.cwiseAbs().maxCoeff();
      if (a_max > kAccelMaxMs2) {
        ++st.implausible;
        warn(Cause::accel_range, [&] {
          return std::string(o.imu_topic + ": linear_acceleration " + fmt(a_max) +
                             " m/s2 is beyond 16 g (157 m/s2): not in m/s2 (mg or raw counts?): dropped");
        });
        return;
      }
      norms[norm_next] = m.linear_acceleration.norm();
      norm_next = (norm_next + 1) % kNormWindow;
      norm_n = std::min(norm_n + 1, kNormWindow);
      double sum = 0.0;
      for (std::size_t k = 0; k < norm_n; ++k) sum += norms[k];
      const double mean = sum / static_cast<double>(norm_n);
      if (mean >= kAccelInG_lo && mean <= kAccelInG_hi) {
        ++st.implausible;
        warn(Cause::accel_in_g, [&] {
          return std::string(o.imu_topic + ": linear_acceleration averages " + fmt(mean, "%.3g") +
                             " m/s2 in magnitude (about 1: the driver publishes g, not m/s2?): dropped "
                             "while the mean of the last 32 stays within 0.5..2.5 m/s2");
        });
        return;
      }
    }
    if (!frameOk(m.frame_id, true)) return;
    std::uint8_t ch = 0;
    if (has_accel) ch |= static_cast<std::uint8_t>(Channel::accel);
    if (has_gyro) ch |= static_cast<std::uint8_t>(Channel::gyro);
    const Vec3 accel_g = has_accel ? Vec3(m.linear_acceleration / kStandardGravity) : Vec3::Zero();
    const Vec3 gyro_dps = has_gyro ? Vec3(m.angular_velocity * kRadToDeg) : Vec3::Zero();
    (void)pairer.pushImu(nsFromRosTime(m.stamp), ch, accel_g, gyro_dps);
  }

  void feed(const RosMagMessage& m) {
    if (m.stamp.sec == 0 && m.stamp.nanosec == 0) {
      ++st.no_stamp;
      warn(Cause::mag_no_stamp, [&] {
        return std::string(o.mag_topic + ": header.stamp is 0 (the driver does not fill the header): dropped");
      });
      return;
    }
    if (!finite(m.magnetic_field)) {
      ++st.nonfinite;
      warn(Cause::mag_nonfinite, [&] {
        return std::string(o.mag_topic + ": NaN or inf in magnetic_field (a failed or overflowed reading?): dropped");
      });
      return;
    }
    if (const double b = m.magnetic_field.cwiseAbs().maxCoeff(); b > kMagMaxT) {
      ++st.implausible;
      warn(Cause::mag_units, [&] {
        return std::string(o.mag_topic + ": magnetic_field " + fmt(b) +
                           " T is beyond 0.01 T (the Earth's field is about 5e-5 T; 1e4x too large: the driver "
                           "publishes uT or gauss, not tesla): dropped");
      });
      return;
    }
    if (!frameOk(m.frame_id, false)) return;
    (void)pairer.pushMag(nsFromRosTime(m.stamp), m.magnetic_field * kTeslaToMicro);
  }

  /// The pairer's drops into the status, each cause reported once.
  void pairerCounts() {
    const service::ImuMagPairerCounts& c = pairer.counts();
    st.out_of_order = c.imu_stale + c.mag_stale;
    st.unpaired = c.mag_late + c.mag_surplus + c.mag_unpaired + c.imu_overflow;
    if (c.imu_stale > 0) {
      warn(Cause::imu_stale, [&] {
        return std::string(o.imu_topic +
                           ": a header.stamp not after the one before: dropped (messages out of "
                           "order, repeated, or two publishers on the topic?)");
      });
    }
    if (c.mag_stale > 0) {
      warn(Cause::mag_stale, [&] {
        return std::string(o.mag_topic +
                           ": a header.stamp not after the one before: dropped (messages out of "
                           "order, repeated, or two publishers on the topic?)");
      });
    }
    if (c.mag_late > 0) {
      warn(Cause::mag_late, [&] {
        return std::string(o.mag_topic + ": a magnetometer sample stamped more than window=" + fmt(o.window_s) +
                           " s before the IMU samples then arriving: dropped (the two clocks differ, or the "
                           "mag arrives late: raise window=)");
      });
    }
    if (c.mag_surplus > 0) {
      warn(Cause::mag_surplus, [&] {
        return std::string(o.mag_topic +
                           ": more magnetometer than IMU samples: each IMU sample takes only the "
                           "nearest mag sample, the others are dropped");
      });
    }
    if (c.mag_unpaired > 0) {
      warn(Cause::mag_unpaired, [&] {
        return std::string(o.mag_topic + ": magnetometer samples with no IMU sample within window=" + fmt(o.window_s) +
                           " s: dropped (is the IMU topic publishing?)");
      });
    }
  }

  /// Gives the pairer the earlier of the two streams' next messages; false when none is staged.
  bool feedOne() {
    const bool have_imu = imu_pos < imu_in.size();
    const bool have_mag = mag_pos < mag_in.size();
    if (!have_imu && !have_mag) return false;
    const bool take_imu =
        have_imu && (!have_mag || nsFromRosTime(imu_in[imu_pos].stamp) <= nsFromRosTime(mag_in[mag_pos].stamp));
    if (take_imu) {
      feed(imu_in[imu_pos++]);
    } else {
      feed(mag_in[mag_pos++]);
    }
    pairerCounts();
    return true;
  }

  /// Takes what the readers hold; how many messages.
  std::size_t takeAll() {
    imu_in.clear();
    mag_in.clear();
    imu_pos = mag_pos = 0;
    const auto max = static_cast<std::size_t>(o.depth);
    std::size_t n = imu->take(imu_in, max);
    if (mag) n += mag->take(mag_in, max);
    if (n > 0) last_taken = std::chrono::steady_clock::now();
    return n;
  }
};

RosSource::RosSource(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RosSource::~RosSource() = default;

Result<std::unique_ptr<RosSource>, hw::SourceError> RosSource::open(RosSourceOptions options) {
  RosSourceOptions o = std::move(options);
  const std::string where = "ros2:" + o.imu_topic;
  service::ImuMagPairerOptions po;
  po.mag = !o.mag_topic.empty();
  po.hold_ns = static_cast<std::int64_t>(std::llround(o.window_s * 1e9));
  if (auto why = po.validate()) return Unexpected{hw::SourceError{hw::SourceError::Code::bad_spec, where, *why}};
  if (!o.sensor_id.empty()) {
    if (auto why = service::checkSensorId(o.sensor_id)) {
      return Unexpected{hw::SourceError{hw::SourceError::Code::bad_spec, where, "--sensor-id: " + *why}};
    }
  }
  auto impl = std::make_unique<Impl>(std::move(o), po);
  Impl& im = *impl;
  if (auto why = hw::Waker::create(im.waker)) {
    return Unexpected{hw::SourceError{hw::SourceError::Code::open_failed, where, *why}};
  }
  im.id = im.o.sensor_id;
  im.imu_dds = rosTopic(im.o.imu_topic);
  im.mag_dds = im.o.mag_topic.empty() ? "" : rosTopic(im.o.mag_topic);
  try {
    im.participant.emplace(im.o.domain);
    EndpointOptions eo;
    eo.reliable = false;  // BEST_EFFORT: matches a SensorDataQoS publisher (and a RELIABLE one)
    eo.depth = im.o.depth;
    eo.topic = im.imu_dds;
    im.imu.emplace(*im.participant, eo);
    if (!im.mag_dds.empty()) {
      eo.topic = im.mag_dds;
      im.mag.emplace(*im.participant, eo);
    }
  } catch (const std::exception& e) {
    return Unexpected{hw::SourceError{hw::SourceError::Code::open_failed, where,
                                      std::string("DDS (domain ") + std::to_string(im.o.domain) + "): " + e.what()}};
  }
  im.imu_in.reserve(static_cast<std::size_t>(im.o.depth));
  im.mag_in.reserve(static_cast<std::size_t>(im.o.depth));
  im.st.state = hw::SourceState::connecting;
  im.st.detail = "waiting for " + im.imu_dds + (im.mag_dds.empty() ? "" : " and " + im.mag_dds) + " on domain " +
                 std::to_string(im.o.domain);
  im.sync();
  return std::make_unique<RosSource>(std::move(impl));
}

Result<std::optional<Sample>, hw::SourceError> RosSource::next(std::chrono::milliseconds timeout) {
  using Clock = std::chrono::steady_clock;
  Impl& im = *impl_;
  const auto end = Clock::now() + timeout;
  for (;;) {
    if (im.waker.stopped()) {
      im.st.state = hw::SourceState::stopped;
      im.st.detail = "stopped";
      im.sync();
      return std::optional<Sample>{};
    }
    std::optional<Sample> s = im.pairer.pop();
    if (!s && im.pairer.waitingImu() > 0 && im.imu_pos == im.imu_in.size() && im.mag_pos == im.mag_in.size() &&
        Clock::now() - im.last_taken >= kFlushQuiet) {
      s = im.pairer.popAny();  // the streams went quiet: what waits goes as it is
    }
    if (s) {
      ++im.st.samples;
      if (im.st.state != hw::SourceState::streaming) {
        im.st.state = hw::SourceState::streaming;
        if (im.st.connects == 0) im.st.connects = 1;
      }
      im.last_sample = Clock::now();
      im.sync();
      return s;
    }
    if (im.feedOne()) continue;
    try {
      if (im.takeAll() > 0) continue;
      const auto now = Clock::now();
      if (now >= end) break;
      (void)im.imu->wait(std::min<Clock::duration>(end - now, kWaitSlice));
    } catch (const std::exception& e) {
      return Unexpected{hw::SourceError{hw::SourceError::Code::read_failed, im.describe(), e.what()}};
    }
  }
  // Nothing within the timeout: a stall once nothing came for stall_s.
  const auto quiet = std::chrono::duration<double>(Clock::now() - im.last_sample).count();
  if (im.st.state == hw::SourceState::streaming && quiet >= im.o.stall_s) {
    im.st.state = hw::SourceState::stalled;
    std::string why = "nothing on " + im.imu_dds + " for " + fmt(quiet, "%.1f") + " s";
    try {
      if (im.imu->matchedWriters() == 0) why += " (no publisher matched)";
    } catch (const std::exception&) {
    }
    im.st.detail = why;
  }
  im.sync();
  return std::optional<Sample>{};
}

void RosSource::stop() noexcept { impl_->waker.stop(); }

hw::SourceStatus RosSource::status() const {
  std::lock_guard lock(impl_->mutex);
  hw::SourceStatus s = impl_->shared;
  if (impl_->waker.stopped()) s.state = hw::SourceState::stopped;
  return s;
}

std::uint8_t RosSource::channels() const {
  auto c =
      static_cast<std::uint8_t>(static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel) |
                                static_cast<std::uint8_t>(Channel::gyro));
  if (impl_->mag) c |= static_cast<std::uint8_t>(Channel::mag);
  return c;
}

std::string RosSource::describe() const { return impl_->describe(); }

std::string_view RosSource::sensorId() const { return impl_->id; }

}  // namespace imucal::transport
