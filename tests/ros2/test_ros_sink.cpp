// RosSink (transport/ros_bridge.hpp) in one process, readers of imucal::transport's ROS endpoints
// beside it: what is published when, the covariances against a numerical propagation of the
// calibration's uncertainty, the stamps, the altered-id notice, and the bound on its per-sensor
// state when the service forgets sensors. Domains 172 and 173.
#include <imucal/estimator/units.hpp>
#include <imucal/service/service.hpp>
#include <imucal/transport/ros_bridge.hpp>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <random>
#include <string>
#include <vector>

#include "allocation_counter.hpp"  // one file of this binary

namespace imucal {
namespace {

using transport::EndpointOptions;
using transport::RosImuMessage;
using transport::RosMagMessage;
using transport::RosSink;
using transport::RosSinkOptions;

constexpr std::int64_t kFakeNow = 1'766'000'000'123'456'789;  // a system clock in 2025 [ns]

transport::Participant& participant() {
  static transport::Participant p = [] {
    ::unsetenv("CYCLONEDDS_URI");
    return transport::Participant(172);
  }();
  return p;
}

RosSinkOptions fakeClock(std::int64_t* now) {
  RosSinkOptions o;
  o.system_clock_ns = [now] { return *now; };
  return o;
}

EndpointOptions topic(const std::string& t) { return EndpointOptions{std::nullopt, 64, t}; }  // KEEP_LAST 64

/// An accepted accel/mag calibration with standard deviations (mag: the same shape in µT).
service::Accepted accepted(std::uint64_t version, std::int64_t stamp_ns, double unit) {
  service::Accepted a;
  a.valid = a.current = true;
  a.version = version;
  a.est.stamp_ns = stamp_ns;
  Calibration& c = a.est.cal;
  c.A << 1.02, 0.03, -0.01, 0.03, 0.97, 0.02, -0.01, 0.02, 1.05;
  c.b = Vec3(0.1, -0.2, 0.05) * unit;
  c.radius = unit;
  c.A_std << 0.004, 0.002, 0.001, 0.002, 0.003, 0.0015, 0.001, 0.0015, 0.005;
  c.b_std = Vec3(0.003, 0.004, 0.002) * unit;
  a.est.quality.residual = 0.05 * unit;
  a.est.quality.coverage = 0.8;
  return a;
}

service::Accepted acceptedGyro(std::uint64_t version) {
  service::Accepted a;
  a.valid = a.current = true;
  a.version = version;
  a.est.cal.gyro_bias_dps = Vec3(0.5, -1.0, 0.2);
  a.est.cal.gyro_scale = Vec3(1.01, 0.98, 1.02);
  a.est.cal.gyro_bias_std_dps = Vec3(0.01, 0.02, 0.015);
  a.est.cal.gyro_scale_std = Vec3(0.002, 0.001, 0.003);
  return a;
}

CorrectedSample sample(std::int64_t t_ns, std::uint8_t present, std::array<bool, 3> acc) {
  CorrectedSample c;
  c.t_ns = t_ns;
  c.present = present;
  c.accel_g = Vec3(0.1, -0.2, 0.97);
  c.gyro_rad_s = Vec3(0.3, -0.1, 0.05);
  c.mag_uT = Vec3(20.0, 5.0, 40.0);
  c.accepted = acc;
  return c;
}

constexpr std::uint8_t kAll = static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel) |
                              static_cast<std::uint8_t>(Channel::gyro) | static_cast<std::uint8_t>(Channel::mag);
constexpr std::uint8_t kAccelOnly = static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel);

Mat3 fromRos(const transport::RosCovariance& c) {
  Mat3 m;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) m(r, k) = c[static_cast<std::size_t>(3 * r + k)];
  return m;
}

/// The covariance of c = k·A·(m − b) by central differences over θ = (noise n on m, b, the 6
/// entries of the symmetric A), Σ_θ = diag(σ², b_std², A_std²): an independent propagation.
Mat3 numericCovariance(const Calibration& cal, double sigma, const Vec3& d, double k) {
  const auto corrected = [&](const Vec3& n, const Vec3& db, const Mat3& dA) { return Vec3(k * (cal.A + dA) * (d + n - db)); };
  Mat3 cov = Mat3::Zero();
  const double h = 1e-6;
  const auto add = [&](const Vec3& col, double var) { cov += var * col * col.transpose(); };
  for (int i = 0; i < 3; ++i) {
    Vec3 e = Vec3::Zero();
    e(i) = h;
    add((corrected(e, Vec3::Zero(), Mat3::Zero()) - corrected(-e, Vec3::Zero(), Mat3::Zero())) / (2 * h), sigma * sigma);
    add((corrected(Vec3::Zero(), e, Mat3::Zero()) - corrected(Vec3::Zero(), -e, Mat3::Zero())) / (2 * h),
        cal.b_std(i) * cal.b_std(i));
    for (int j = i; j < 3; ++j) {
      Mat3 E = Mat3::Zero();
      E(i, j) = E(j, i) = h;
      add((corrected(Vec3::Zero(), Vec3::Zero(), E) - corrected(Vec3::Zero(), Vec3::Zero(), -E)) / (2 * h),
          cal.A_std(i, j) * cal.A_std(i, j));
    }
  }
  return cov;
}

void expectPsd(const Mat3& c) {
  EXPECT_EQ(c, c.transpose());
  const Vec3 ev = Eigen::SelfAdjointEigenSolver<Mat3>(c).eigenvalues();
  EXPECT_GE(ev.minCoeff(), 0.0) << c;
}

TEST(RosSink, PublishesTheImuOnlyWhenAccelAndGyroAreAccepted) {
  service::NullSink inner;
  std::int64_t now = kFakeNow;
  RosSink sink(participant(), inner, fakeClock(&now));
  transport::RosImuReader imu(participant(), topic("rt/imucal/gate/imu/data_raw"));
  transport::RosMagReader mag(participant(), topic("rt/imucal/gate/imu/mag"));
  std::vector<RosImuMessage> got;
  std::vector<RosMagMessage> got_mag;

  sink.onCorrected("gate", sample(0, kAll, {false, false, false}));
  const service::Accepted a = accepted(1, 0, 1.0);
  sink.onParams(service::ParamsUpdate{"gate", Sensor::accel, &a, 1.0});
  sink.onCorrected("gate", sample(20'000'000, kAll, {true, false, false}));  // gyro not yet accepted
  EXPECT_EQ(imu.take(got), 0U);
  EXPECT_EQ(mag.take(got_mag), 0U);

  const service::Accepted g = acceptedGyro(1);
  sink.onParams(service::ParamsUpdate{"gate", Sensor::gyro, &g, 1.0});
  sink.onCorrected("gate", sample(40'000'000, kAll, {true, true, false}));
  ASSERT_EQ(imu.take(got), 1U);
  EXPECT_EQ(mag.take(got_mag), 0U) << "mag not accepted";
  EXPECT_EQ(got[0].orientation_covariance, transport::rosNotProvided());
  EXPECT_EQ(got[0].linear_acceleration, kStandardGravity * Vec3(0.1, -0.2, 0.97));
  EXPECT_EQ(got[0].angular_velocity, Vec3(0.3, -0.1, 0.05));
  EXPECT_EQ(got[0].frame_id, "gate");

  // A sample that lacks the gyro this sensor has carried (a NaN left out): no Imu.
  CorrectedSample lacking = sample(60'000'000, kAll, {true, true, false});
  lacking.present = static_cast<std::uint8_t>(kAll & ~static_cast<std::uint8_t>(Channel::gyro));
  sink.onCorrected("gate", lacking);
  EXPECT_EQ(imu.take(got), 0U);
  EXPECT_EQ(sink.counters().imu, 1U);
}

TEST(RosSink, AllocatesNothingPerSampleOnceTheWritersExist) {
  service::NullSink inner;
  std::int64_t now = kFakeNow;
  RosSink sink(participant(), inner, fakeClock(&now));
  transport::RosImuReader imu(participant(), topic("rt/imucal/alloc/imu/data_raw"));
  transport::RosMagReader mag(participant(), topic("rt/imucal/alloc/imu/mag"));
  const service::Accepted a = accepted(1, 0, 1.0);
  const service::Accepted m = accepted(1, 0, 48.0);
  const service::Accepted g = acceptedGyro(1);
  sink.onParams(service::ParamsUpdate{"alloc", Sensor::accel, &a, 1.0});
  sink.onParams(service::ParamsUpdate{"alloc", Sensor::mag, &m, 1.0});
  sink.onParams(service::ParamsUpdate{"alloc", Sensor::gyro, &g, 1.0});
  sink.onCorrected("alloc", sample(0, kAll, {true, true, true}));  // makes the writers
  sink.flush();
  std::vector<RosImuMessage> got;
  got.reserve(16);
  ASSERT_EQ(imu.take(got), 1U);
  got.clear();
  const std::size_t before = imucal::test::allocations();
  for (int i = 1; i <= 1000; ++i) {
    sink.onCorrected("alloc", sample(std::int64_t{i} * 20'000'000, kAll, {true, true, true}));
    sink.flush();
  }
  EXPECT_EQ(imucal::test::allocations() - before, 0U);
  EXPECT_EQ(sink.counters().imu, 1001U);
  EXPECT_EQ(sink.counters().mag, 1001U);
}

TEST(RosSink, ATopicWithoutSubscriberIsNotWritten) {
  service::NullSink inner;
  std::int64_t now = kFakeNow;
  RosSink sink(participant(), inner, fakeClock(&now));
  transport::RosImuReader imu(participant(), topic("rt/imucal/half/imu/data_raw"));  // no mag reader
  const service::Accepted a = accepted(1, 0, 1.0);
  const service::Accepted m = accepted(1, 0, 48.0);
  const service::Accepted g = acceptedGyro(1);
  sink.onParams(service::ParamsUpdate{"half", Sensor::accel, &a, 1.0});
  sink.onParams(service::ParamsUpdate{"half", Sensor::mag, &m, 1.0});
  sink.onParams(service::ParamsUpdate{"half", Sensor::gyro, &g, 1.0});
  for (int i = 0; i < 10; ++i) sink.onCorrected("half", sample(std::int64_t{i} * 20'000'000, kAll, {true, true, true}));
  EXPECT_EQ(sink.counters().imu, 10U);
  EXPECT_EQ(sink.counters().mag, 0U);
  EXPECT_EQ(sink.counters().unread, 10U);
  EXPECT_EQ(sink.counters().calibrations, 3U) << "the latched calibrations are written for late joiners";
}

TEST(RosSink, AnAccelOnlySensorSendsItsRateAsNotProvided) {
  service::NullSink inner;
  std::int64_t now = kFakeNow;
  RosSink sink(participant(), inner, fakeClock(&now));
  transport::RosImuReader imu(participant(), topic("rt/imucal/acc/imu/data_raw"));
  const service::Accepted a = accepted(1, 0, 1.0);
  sink.onParams(service::ParamsUpdate{"acc", Sensor::accel, &a, 1.0});
  sink.onCorrected("acc", sample(0, kAccelOnly, {true, false, false}));
  std::vector<RosImuMessage> got;
  ASSERT_EQ(imu.take(got), 1U);
  EXPECT_EQ(got[0].angular_velocity_covariance, transport::rosNotProvided());
  EXPECT_EQ(got[0].angular_velocity, Vec3::Zero());
  EXPECT_GT(got[0].linear_acceleration_covariance[0], 0.0);
}

TEST(RosSink, CovariancesEqualTheNumericalPropagationOfTheCalibrationsUncertainty) {
  service::NullSink inner;
  std::int64_t now = kFakeNow;
  RosSink sink(participant(), inner, fakeClock(&now));
  transport::RosImuReader imu(participant(), topic("rt/imucal/cov/imu/data_raw"));
  transport::RosMagReader mag(participant(), topic("rt/imucal/cov/imu/mag"));
  const service::Accepted a = accepted(1, 0, 1.0);
  const service::Accepted m = accepted(1, 0, 48.0);
  const service::Accepted g = acceptedGyro(1);
  const double mag_scale = 1.3;  // corrected mag = A·(m − b)·mag_scale
  sink.onParams(service::ParamsUpdate{"cov", Sensor::accel, &a, 1.0});
  sink.onParams(service::ParamsUpdate{"cov", Sensor::mag, &m, mag_scale});
  sink.onParams(service::ParamsUpdate{"cov", Sensor::gyro, &g, 1.0});
  std::mt19937_64 rng(19);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    SCOPED_TRACE(trial);
    const Vec3 d_a(n(rng), n(rng), n(rng));          // m − b of the accel [g]
    const Vec3 d_m = 48.0 * Vec3(n(rng), n(rng), n(rng));  // of the mag [µT]
    CorrectedSample c = sample(std::int64_t{trial} * 20'000'000, kAll, {true, true, true});
    c.accel_g = a.est.cal.A * d_a;
    c.mag_uT = m.est.cal.A * d_m * mag_scale;
    c.gyro_rad_s = Vec3(n(rng), n(rng), n(rng));
    sink.onCorrected("cov", c);
    std::vector<RosImuMessage> gi;
    std::vector<RosMagMessage> gm;
    ASSERT_EQ(imu.take(gi), 1U);
    ASSERT_EQ(mag.take(gm), 1U);
    const Mat3 ca = fromRos(gi[0].linear_acceleration_covariance);
    const Mat3 want_a = numericCovariance(a.est.cal, a.est.quality.residual, d_a, kStandardGravity);
    EXPECT_TRUE(ca.isApprox(want_a, 1e-6)) << ca << "\nwant\n" << want_a;
    expectPsd(ca);
    const Mat3 cm = fromRos(gm[0].magnetic_field_covariance);
    const Mat3 want_m = numericCovariance(m.est.cal, m.est.quality.residual, d_m, 1e-6 * mag_scale);
    EXPECT_TRUE(cm.isApprox(want_m, 1e-6)) << cm << "\nwant\n" << want_m;
    expectPsd(cm);
    // gyro: ω = (r − b)/s per axis; no stillness estimate attached, so no white-noise term.
    const Mat3 cg = fromRos(gi[0].angular_velocity_covariance);
    for (int i = 0; i < 3; ++i) {
      const double w = c.gyro_rad_s(i) * kRadToDeg;
      const double s = g.est.cal.gyro_scale(i);
      const double want = (std::pow(g.est.cal.gyro_bias_std_dps(i), 2) + std::pow(w * g.est.cal.gyro_scale_std(i), 2)) /
                          (s * s) * kDegToRad * kDegToRad;
      EXPECT_NEAR(cg(i, i), want, 1e-12 * want);
    }
    EXPECT_EQ(cg, Mat3(cg.diagonal().asDiagonal()));
  }
}

TEST(RosSink, StampsRelativeToTheFirstSampleOrAbsoluteAsTheyAre) {
  service::NullSink inner;
  std::int64_t now = kFakeNow;
  RosSink sink(participant(), inner, fakeClock(&now));
  transport::RosImuReader imu(participant(), topic("rt/imucal/st/imu/data_raw"));
  transport::RosCalibrationReader cal(participant(), topic("rt/imucal/st/calibration/accel"));
  const service::Accepted a = accepted(3, 5'000'000'000, 1.0);  // a relative stamp, before any sample
  now = kFakeNow - 7;
  sink.onParams(service::ParamsUpdate{"st", Sensor::accel, &a, 1.0});
  std::vector<transport::RosCalibrationMessage> gc;
  ASSERT_EQ(cal.take(gc), 1U);
  EXPECT_EQ(transport::nsFromRosTime(gc[0].stamp), kFakeNow - 7) << "the system clock at the announcement";
  EXPECT_EQ(gc[0].version, 3U);

  now = kFakeNow;
  // The sensor's first sample, not published (its accel is passed through uncorrected), sets the
  // reference: the system clock then.
  sink.onCorrected("st", sample(1'000'000'000, kAccelOnly, {false, false, false}));
  now = kFakeNow + 999'999;  // the clock moves on; the stamps follow the sample time
  sink.onCorrected("st", sample(1'020'000'000, kAccelOnly, {true, false, false}));
  sink.onCorrected("st", sample(1'040'000'000, kAccelOnly, {true, false, false}));
  const std::int64_t absolute = 1'700'000'000'000'000'001;  // 2023, Unix ns: used as it is
  sink.onCorrected("st", sample(absolute, kAccelOnly, {true, false, false}));
  std::vector<RosImuMessage> got;
  ASSERT_EQ(imu.take(got), 3U);
  EXPECT_EQ(transport::nsFromRosTime(got[0].stamp), kFakeNow + 20'000'000);
  EXPECT_EQ(transport::nsFromRosTime(got[1].stamp), kFakeNow + 40'000'000);
  EXPECT_EQ(transport::nsFromRosTime(got[2].stamp), absolute);

  // A later calibration with a relative stamp: converted like the samples.
  const service::Accepted b = accepted(4, 2'000'000'000, 1.0);
  sink.onParams(service::ParamsUpdate{"st", Sensor::accel, &b, 1.0});
  gc.clear();
  ASSERT_EQ(cal.take(gc), 1U);
  EXPECT_EQ(transport::nsFromRosTime(gc[0].stamp), kFakeNow + 1'000'000'000);
}

TEST(RosSink, AnAlteredSensorIdIsToldOnceAndPublishedUnderItsRosName) {
  service::NullSink inner;
  std::int64_t now = kFakeNow;
  RosSinkOptions o = fakeClock(&now);
  o.ros_namespace = "/lab/{sensor_id}";
  o.frame_id = "{sensor_id}_link";
  std::vector<std::string> notices;
  o.on_notice = [&](const std::string& s) { notices.push_back(s); };
  RosSink sink(participant(), inner, o);
  transport::RosImuReader imu(participant(), topic("rt/lab/_9dof_a/imu/data_raw"));
  const service::Accepted a = accepted(1, 0, 1.0);
  sink.onParams(service::ParamsUpdate{"9dof-a", Sensor::accel, &a, 1.0});
  sink.onCorrected("9dof-a", sample(0, kAccelOnly, {true, false, false}));
  sink.onCorrected("9dof-a", sample(20'000'000, kAccelOnly, {true, false, false}));
  ASSERT_EQ(notices.size(), 1U);
  EXPECT_NE(notices[0].find("/lab/_9dof_a"), std::string::npos) << notices[0];
  std::vector<RosImuMessage> got;
  ASSERT_EQ(imu.take(got), 2U);
  EXPECT_EQ(got[0].frame_id, "9dof-a_link");
}

TEST(RosSink, TwoSensorsInOneNamespaceAreTold) {
  service::NullSink inner;
  std::int64_t now = kFakeNow;
  RosSinkOptions o = fakeClock(&now);
  o.ros_namespace = "/imu";  // no {sensor_id}: fine for one sensor
  std::vector<std::string> notices;
  o.on_notice = [&](const std::string& s) { notices.push_back(s); };
  RosSink sink(participant(), inner, o);
  sink.onCorrected("left", sample(0, kAccelOnly, {false, false, false}));
  EXPECT_TRUE(notices.empty());
  sink.onCorrected("right", sample(0, kAccelOnly, {false, false, false}));
  ASSERT_EQ(notices.size(), 1U);
  EXPECT_NE(notices[0].find("shares the ROS namespace /imu with 'left'"), std::string::npos) << notices[0];
}

TEST(RosSink, OptionsNameWhatIsWrong) {
  RosSinkOptions o;
  EXPECT_FALSE(o.validate());
  o.ros_namespace = "/a//{sensor_id}";
  ASSERT_TRUE(o.validate());
  EXPECT_NE(o.validate()->find("'//'"), std::string::npos) << *o.validate();
  o.ros_namespace = "/";
  EXPECT_FALSE(o.validate()) << "the root namespace";
  o.frame_id.clear();
  EXPECT_TRUE(o.validate());
}

TEST(RosSink, KeepsNoMoreSensorsThanTheServiceWhenIdsCycle) {
  service::NullSink inner;
  std::int64_t now = kFakeNow;
  RosSink sink(participant(), inner, fakeClock(&now));
  service::ServiceOptions so;
  so.max_sensors = 16;
  so.idle_uncalibrated_s = 1.0;
  std::int64_t clock = 0;
  so.clock_ns = [&clock] { return clock; };
  service::Service svc(so, sink);
  sink.attach(svc);
  Sample s;
  s.present = kAll;
  s.accel_g = Vec3(0, 0, 1);
  s.mag_uT = Vec3(20, 5, 40);
  // A hostile peer: a new id every 100 ms of the service's clock, 2000 ids.
  for (int i = 0; i < 2000; ++i) {
    clock += 100'000'000;
    s.t_ns = clock;
    svc.update("id" + std::to_string(i), s);
    ASSERT_EQ(sink.streams(), svc.sensors()) << "after id " << i;  // a refused id gets no entry either
  }
  EXPECT_LE(sink.streams(), so.max_sensors);
  EXPECT_EQ(sink.streams(), svc.sensors());
  EXPECT_GT(svc.drops().expired, 1900U);
}

}  // namespace
}  // namespace imucal
