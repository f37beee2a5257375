// RosSource (transport/ros_source.hpp) in one process: the project's own ROS writers publish
// what a driver would, and the source converts, pairs and gates it. Domains 185..189 (the ros2:
// source's range, tests/ros2/CMakeLists.txt).
#include <imucal/transport/ros_source.hpp>

#include <imucal/estimator/units.hpp>
#include <imucal/transport/participant.hpp>
#include <imucal/transport/ros.hpp>

#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <vector>

namespace imucal::transport {
namespace {

using namespace std::chrono_literals;

constexpr std::int64_t kT0 = 1'766'000'000'000'000'000;  // ROS time [ns since the epoch]
constexpr std::int64_t kMs = 1'000'000;

RosImuMessage imu(std::int64_t t, const Vec3& a_ms2, const Vec3& w_rad_s, const std::string& frame = "imu_link") {
  RosImuMessage m;
  m.stamp = *rosTimeFromNs(t);
  m.frame_id = frame;
  m.orientation_covariance = rosNotProvided();
  m.linear_acceleration = a_ms2;
  m.angular_velocity = w_rad_s;
  return m;
}
RosMagMessage mag(std::int64_t t, const Vec3& b_T, const std::string& frame = "imu_link") {
  RosMagMessage m;
  m.stamp = *rosTimeFromNs(t);
  m.frame_id = frame;
  m.magnetic_field = b_T;
  return m;
}

/// A source on `domain` with writers of both topics, matched.
struct Rig {
  explicit Rig(std::uint32_t domain, std::string sensor_id = "", bool with_mag = true) : p(domain) {
    RosSourceOptions o;
    o.domain = domain;
    o.imu_topic = "/t/imu";
    o.mag_topic = with_mag ? "/t/mag" : "";
    o.sensor_id = std::move(sensor_id);
    o.on_notice = [this](const std::string& s) { notices.push_back(s); };
    auto opened = RosSource::open(o);
    EXPECT_TRUE(opened.ok());
    src = std::move(opened).value();
    EndpointOptions eo;
    eo.topic = rosTopic("/t/imu");
    imu_w.emplace(p, eo);
    EXPECT_TRUE(imu_w->waitForReaders(1, 10s));
    if (with_mag) {
      eo.topic = rosTopic("/t/mag");
      mag_w.emplace(p, eo);
      EXPECT_TRUE(mag_w->waitForReaders(1, 10s));
    }
  }
  /// Up to n samples (at most `polls` polls of 50 ms: a bound, not a timing).
  std::vector<Sample> take(std::size_t n, int polls = 100) {
    std::vector<Sample> out;
    for (int k = 0; k < polls && out.size() < n; ++k) {
      auto r = src->next(50ms);
      EXPECT_TRUE(r.ok());
      if (r.ok() && r.value()) out.push_back(*r.value());
    }
    return out;
  }
  std::size_t noticesWith(const std::string& what) const {
    std::size_t n = 0;
    for (const auto& s : notices) n += s.find(what) != std::string::npos ? 1 : 0;
    return n;
  }
  Participant p;
  std::unique_ptr<RosSource> src;
  std::optional<RosImuWriter> imu_w;
  std::optional<RosMagWriter> mag_w;
  std::vector<std::string> notices;
};

TEST(RosSource, ConvertsSiToImucalUnitsTakesTheHeaderStampAndTheFrameIdAsSensorId) {
  Rig r(185);
  EXPECT_EQ(r.src->sensorId(), "");
  const Vec3 a(1.0, -2.0, 9.80665), w(0.1, -0.2, 0.3), b(2e-5, -1e-5, 4e-5);
  r.imu_w->write(imu(kT0, a, w));
  r.mag_w->write(mag(kT0 + 1 * kMs, b));
  r.imu_w->write(imu(kT0 + 5 * kMs, a, w));
  r.mag_w->write(mag(kT0 + 6 * kMs, b));  // past the midpoint: the first IMU sample is final
  const auto got = r.take(1);
  ASSERT_EQ(got.size(), 1U);
  const Sample& s = got[0];
  EXPECT_EQ(s.t_ns, kT0);
  EXPECT_TRUE(s.has(Channel::time) && s.has(Channel::accel) && s.has(Channel::gyro) && s.has(Channel::mag));
  for (int i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(s.accel_g(i), a(i) / kStandardGravity);
    EXPECT_DOUBLE_EQ(s.gyro_dps(i), w(i) * kRadToDeg);
    EXPECT_DOUBLE_EQ(s.mag_uT(i), b(i) * 1e6);
  }
  EXPECT_NEAR(s.accel_g.z(), 1.0, 1e-15);
  EXPECT_EQ(r.src->sensorId(), "imu_link");
  EXPECT_EQ(r.src->status().state, hw::SourceState::streaming);
  EXPECT_TRUE(r.notices.empty());
}

TEST(RosSource, ImplausibleValuesAreDroppedCountedAndEachCauseIsToldOnce) {
  Rig r(186);
  const Vec3 g_up(0, 0, kStandardGravity);
  std::int64_t t = kT0;
  auto next_t = [&t] { return t += 5 * kMs; };
  for (int k = 0; k < 2; ++k) {
    r.imu_w->write(imu(next_t(), g_up, Vec3(40.0, 0, 0)));          // deg/s on a rad/s field
    r.imu_w->write(imu(next_t(), Vec3(0, 0, 200.0), Vec3::Zero()));  // beyond 16 g
    r.mag_w->write(mag(next_t(), Vec3(20.0, 0, 40.0)));             // µT on a tesla field
  }
  r.imu_w->write(imu(next_t(), g_up, Vec3::Zero(), "other_link"));  // the first good one: the id
  r.imu_w->write(imu(next_t(), g_up, Vec3::Zero(), "imu_link"));    // a second frame on the topic
  (void)r.take(1, 10);
  const hw::SourceStatus st = r.src->status();
  EXPECT_EQ(st.implausible, 6U);
  EXPECT_EQ(st.bad_frame, 1U);
  EXPECT_EQ(r.src->sensorId(), "other_link");
  EXPECT_EQ(r.noticesWith("deg/s, not rad/s?"), 1U);
  EXPECT_EQ(r.noticesWith("beyond 16 g"), 1U);
  EXPECT_EQ(r.noticesWith("1e4x too large: the driver publishes uT or gauss, not tesla"), 1U);
  EXPECT_EQ(r.noticesWith("a second sensor on the topic?"), 1U);
  EXPECT_EQ(r.notices.size(), 4U);
}

TEST(RosSource, AnAccelerometerInGIsDroppedFromItsFirstMessageUntilTheMeanIsPlausibleAgain) {
  Rig r(189, "", /*with_mag=*/false);
  std::int64_t t = kT0;
  for (int k = 0; k < 40; ++k) r.imu_w->write(imu(t += 5 * kMs, Vec3(0, 0, 1.0), Vec3::Zero()));
  EXPECT_TRUE(r.take(1, 10).empty());
  EXPECT_EQ(r.src->status().implausible, 40U);
  EXPECT_EQ(r.noticesWith("the driver publishes g, not m/s2?"), 1U);
  // Then m/s²: the mean of the last 32 |a| exceeds 2.5 m/s² from the 6th message on
  // ((6·9.81 + 26·1)/32 = 2.65; with 5: 2.35).
  for (int k = 0; k < 40; ++k) r.imu_w->write(imu(t += 5 * kMs, Vec3(0, 0, kStandardGravity), Vec3::Zero()));
  EXPECT_EQ(r.take(35).size(), 35U);
  EXPECT_EQ(r.src->status().implausible, 45U);
  EXPECT_EQ(r.notices.size(), 1U);
}

TEST(RosSource, AChannelMarkedNotProvidedIsAbsentAndAGivenSensorIdWins) {
  Rig r(187, "given");
  RosImuMessage m = imu(kT0, Vec3(0, 0, kStandardGravity), Vec3(0.1, 0, 0), "");
  m.linear_acceleration_covariance[0] = -1.0;  // an IMU without an accelerometer
  r.imu_w->write(m);
  m.stamp = *rosTimeFromNs(kT0 + 5 * kMs);
  r.imu_w->write(m);
  r.mag_w->write(mag(kT0 + 6 * kMs, Vec3(2e-5, 0, 0), ""));
  const auto got = r.take(1);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_FALSE(got[0].has(Channel::accel));
  EXPECT_TRUE(got[0].has(Channel::gyro));
  EXPECT_EQ(r.src->sensorId(), "given");  // an empty frame_id does not matter then
  EXPECT_EQ(r.src->status().bad_frame, 0U);
}

TEST(RosSource, StopMakesAWaitingNextReturnAtOnceAndEveryLaterOne) {
  Rig r(188);
  r.src->stop();
  const auto t0 = std::chrono::steady_clock::now();
  auto got = r.src->next(10s);
  ASSERT_TRUE(got.ok());
  EXPECT_FALSE(got.value());
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);  // a bound far beyond the 20 ms slice
  EXPECT_EQ(r.src->status().state, hw::SourceState::stopped);
}

TEST(RosSourceSpec, TopicsAreMadeAbsoluteAndCheckedAndBadOptionsNameTheKey) {
  RosSourceOptions o;
  EXPECT_FALSE(parseRosSourceSpec("imu/data_raw,/imu/mag?window=0.25&depth=64", o));
  EXPECT_EQ(o.imu_topic, "/imu/data_raw");
  EXPECT_EQ(o.mag_topic, "/imu/mag");
  EXPECT_DOUBLE_EQ(o.window_s, 0.25);
  EXPECT_EQ(o.depth, 64);
  RosSourceOptions p;
  EXPECT_FALSE(parseRosSourceSpec("/imu/data_raw", p));
  EXPECT_EQ(p.mag_topic, "");
  for (const char* bad : {"", "/imu/9x", "/a,/a", "/a,", "/a,/b,/c", "/a?window=0", "/a?depth=0", "/a?speed=1",
                          "/a?window=1&window=2", "/a b"}) {
    RosSourceOptions q;
    EXPECT_TRUE(parseRosSourceSpec(bad, q)) << bad;
  }
  RosSourceOptions q;
  EXPECT_NE(parseRosSourceSpec("/a?speed=1", q).value_or("").find("'speed'"), std::string::npos);
}

}  // namespace
}  // namespace imucal::transport
