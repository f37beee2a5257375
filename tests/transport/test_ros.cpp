// The ROS 2 endpoints (transport/ros.hpp) in one process: ROS names and time, exact round trips of
// sensor_msgs/Imu, sensor_msgs/MagneticField and imucal_msgs/Calibration on per-sensor topic
// names, the calibration in SI on the wire, and the latched calibration for a late joiner.
// Domains 162..169 (one per test) with the embedded loopback configuration.
#include <gtest/gtest.h>

#include <imucal/estimator/units.hpp>
#include <imucal/transport/transport.hpp>

#include <dds/dds.h>

#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "ros2.h"

#include "dds_take.hpp"

namespace {

using namespace imucal;
using namespace imucal::transport;
using namespace std::chrono_literals;

constexpr std::uint32_t kDomainBase = 162;

using imucal::test::takeN;

TEST(RosNames, TopicsAndNamespaces) {
  EXPECT_EQ(rosTopic("/imu/data_raw"), "rt/imu/data_raw");
  EXPECT_EQ(rosTopic("imu/mag"), "rt/imu/mag");  // relative to "/"
  EXPECT_FALSE(rosNameProblem("/imucal/imu0"));
  EXPECT_FALSE(rosNameProblem("/"));
  EXPECT_TRUE(rosNameProblem("imucal"));        // not absolute
  EXPECT_TRUE(rosNameProblem("/imucal/"));      // trailing '/'
  EXPECT_TRUE(rosNameProblem("/a//b"));         // empty token
  EXPECT_TRUE(rosNameProblem("/a/9b"));         // a token starting with a digit
  EXPECT_TRUE(rosNameProblem("/a-b"));          // not a name character

  const RosNamespace plain = expandRosNamespace("/imucal/{sensor_id}", "imu0");
  EXPECT_EQ(plain.name, "/imucal/imu0");
  EXPECT_FALSE(plain.changed);
  const RosNamespace odd = expandRosNamespace("/imucal/{sensor_id}", "imu-0.a");
  EXPECT_EQ(odd.name, "/imucal/imu_0_a");
  EXPECT_TRUE(odd.changed);
  const RosNamespace digit = expandRosNamespace("/x/{sensor_id}/y", "9dof");
  EXPECT_EQ(digit.name, "/x/_9dof/y");
  EXPECT_TRUE(digit.changed);
  EXPECT_FALSE(rosNameProblem(digit.name));
  EXPECT_EQ(expandRosNamespace("/robot/imu", "imu0").name, "/robot/imu");  // no placeholder
}

TEST(RosTime, FromAndToNanoseconds) {
  const auto t = rosTimeFromNs(1'766'300'000'123'456'789);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->sec, 1'766'300'000);
  EXPECT_EQ(t->nanosec, 123'456'789U);
  EXPECT_EQ(nsFromRosTime(*t), 1'766'300'000'123'456'789);
  const auto neg = rosTimeFromNs(-1);  // floor: -1 s + 999 999 999 ns
  ASSERT_TRUE(neg);
  EXPECT_EQ(neg->sec, -1);
  EXPECT_EQ(neg->nanosec, 999'999'999U);
  EXPECT_EQ(nsFromRosTime(*neg), -1);
  EXPECT_FALSE(rosTimeFromNs(std::int64_t{1} << 62));  // beyond int32 seconds (year 2038+ ... 146 years)
}

TEST(RosEndpoints, ImuAndMagRoundTripOnPerSensorTopics) {
  Participant p(kDomainBase + 0);
  const std::string imu_topic = rosTopic(expandRosNamespace("/imucal/{sensor_id}", "imu0").name + "/imu/data_raw");
  const std::string mag_topic = rosTopic("/imucal/imu0/imu/mag");
  EXPECT_EQ(imu_topic, "rt/imucal/imu0/imu/data_raw");
  RosImuReader ir(p, {.reliable = std::nullopt, .depth = 64, .topic = imu_topic});
  RosMagReader mr(p, {.reliable = std::nullopt, .depth = 64, .topic = mag_topic});
  RosImuWriter iw(p, {.reliable = std::nullopt, .depth = std::nullopt, .topic = imu_topic});
  RosMagWriter mw(p, {.reliable = std::nullopt, .depth = std::nullopt, .topic = mag_topic});
  // A reader of another sensor's topic sees nothing of imu0.
  RosImuReader other(p, {.reliable = std::nullopt, .depth = 64, .topic = rosTopic("/imucal/imu1/imu/data_raw")});
  ASSERT_TRUE(iw.waitForReaders(1, 5s));
  ASSERT_TRUE(mw.waitForReaders(1, 5s));

  std::mt19937_64 rng(19);
  std::normal_distribution<double> n(0.0, 3.0);
  RosImuMessage im;
  im.stamp = {1'766'300'000, 42};
  im.frame_id = "imu_link";
  im.orientation_covariance = rosNotProvided();
  im.angular_velocity = Vec3(n(rng), n(rng), n(rng));
  im.linear_acceleration = Vec3(n(rng), n(rng), 9.81);
  for (std::size_t i = 0; i < 9; ++i) {
    im.angular_velocity_covariance[i] = n(rng);
    im.linear_acceleration_covariance[i] = n(rng);
  }
  RosMagMessage mm;
  mm.stamp = {1'766'300'000, 43};
  mm.frame_id = std::string(300, 'f');  // unbounded in ROS
  mm.magnetic_field = Vec3(2e-5, -3e-6, 4.1e-5);
  mm.magnetic_field_covariance = {1e-14, 0, 0, 0, 1e-14, 0, 0, 0, 2e-14};
  // BEST_EFFORT on loopback: write a few until one arrives (the first may precede matching).
  std::vector<RosImuMessage> gi;
  std::vector<RosMagMessage> gm;
  for (int i = 0; i < 50 && (gi.empty() || gm.empty()); ++i) {
    iw.write(im);
    mw.write(mm);
    ir.takeWait(gi, 100ms);
    mr.takeWait(gm, 100ms);
  }
  ASSERT_FALSE(gi.empty());
  ASSERT_FALSE(gm.empty());
  EXPECT_EQ(gi.front(), im);
  EXPECT_EQ(gm.front(), mm);
  std::vector<RosImuMessage> none;
  EXPECT_EQ(other.take(none), 0U);
}

TEST(RosEndpoints, CalibrationIsSiOnTheWireAndLatchedForALateJoiner) {
  Participant p(kDomainBase + 1);
  const std::string topic = rosTopic("/imucal/imu0/calibration/accel");
  RosCalibrationWriter w(p, {.reliable = std::nullopt, .depth = std::nullopt, .topic = topic});
  RosCalibrationMessage m;
  m.stamp = {1'766'300'001, 7};
  m.frame_id = "imu0";
  m.sensor_id = "imu0";
  m.kind = Sensor::accel;
  m.version = 3;
  m.cal.A = Mat3::Identity() * 1.01;
  m.cal.b = Vec3(0.02, -0.01, 0.03);  // [g]
  m.cal.radius = 1.0;
  m.cal.b_std = Vec3(1e-3, 2e-3, 3e-3);
  m.quality = {0.8, 0.004, 5000.0};
  w.write(m);  // before any reader: a late joiner gets it (TRANSIENT_LOCAL, KEEP_LAST 1)

  RosCalibrationReader r(p, {.reliable = std::nullopt, .depth = std::nullopt, .topic = topic});
  const auto got = takeN(r, 1);
  ASSERT_EQ(got.size(), 1U);
  const RosCalibrationMessage& g = got.front();
  EXPECT_EQ(g.sensor_id, "imu0");
  EXPECT_EQ(g.version, 3U);
  EXPECT_EQ(g.kind, Sensor::accel);
  for (int i = 0; i < 3; ++i) {  // × 9.80665 on the wire and back: equal to rounding
    EXPECT_NEAR(g.cal.b[i], m.cal.b[i], 1e-15);
    EXPECT_NEAR(g.cal.b_std[i], m.cal.b_std[i], 1e-16);
  }
  EXPECT_NEAR(g.cal.radius, 1.0, 1e-15);
  EXPECT_NEAR(g.quality.residual, 0.004, 1e-17);
  EXPECT_TRUE(g.cal.A == m.cal.A);

  // The wire itself, through the idlc struct: SI (m/s²), the kind as Calibration.msg's constant.
  const dds_entity_t raw_topic =
      dds_create_topic(p.handle(), &imucal_msgs_msg_dds__Calibration__desc, topic.c_str(), nullptr, nullptr);
  ASSERT_GT(raw_topic, 0);
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  const dds_entity_t raw_reader = dds_create_reader(p.handle(), raw_topic, q, nullptr);
  dds_delete_qos(q);
  ASSERT_GT(raw_reader, 0);
  imucal_msgs_msg_dds__Calibration_ sample{};
  void* ptr = &sample;
  dds_sample_info_t info{};
  int n = 0;
  for (int i = 0; i < 100 && n <= 0; ++i) {
    n = dds_take(raw_reader, &ptr, &info, 1, 1);
    if (n <= 0) std::this_thread::sleep_for(20ms);
  }
  ASSERT_EQ(n, 1);
  EXPECT_EQ(sample.kind, imucal_msgs_msg_Calibration_Constants_KIND_ACCEL);
  EXPECT_DOUBLE_EQ(sample.bias[0], 0.02 * kStandardGravity);
  EXPECT_DOUBLE_EQ(sample.radius, kStandardGravity);
  EXPECT_STREQ(sample.sensor_id, "imu0");
  dds_sample_free(&sample, &imucal_msgs_msg_dds__Calibration__desc, DDS_FREE_CONTENTS);
  dds_delete(raw_reader);
}

}  // namespace
