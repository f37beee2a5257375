// `imucal run --ros` seen from ROS 2 (issue 19, acceptance): a subscriber built from the reference
// transcription of the ROS types (ros_ref_listener, its own process: it cannot share one with
// imucal::transport) receives NS/imu/data_raw and NS/imu/mag on the loopback configuration; the
// values equal imucal/corrected converted to SI; one Imu sample's raw bytes equal an independent
// classic-CDR encoding; a late-joining reader of NS/calibration/* gets all three calibrations with
// the versions of imucal/params. Domains 170 and 171.
#include <imucal/estimator/units.hpp>
#include <imucal/transport/endpoints.hpp>
#include <imucal/transport/ros.hpp>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <csignal>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cli_harness.hpp"

namespace imucal {
namespace {

using nlohmann::json;
using test::CliTest;
using test::Finished;
using transport::EndpointOptions;

const std::string kListener = IMUCAL_TEST_BINARY_DIR "/ros_ref_listener";

std::int64_t systemNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// Classic CDR (XCDR1), little-endian, as ../shared/ros2/README.md lays it out: the encapsulation
/// header 00 01 00 00, then the fields with each primitive aligned to its size relative to the
/// first byte after the header; a string is a uint32 length that counts its NUL, its bytes, NUL.
class Cdr {
 public:
  void u32(std::uint32_t v) { put(&v, 4); }
  void i32(std::int32_t v) { put(&v, 4); }
  void f64(double v) { put(&v, 8); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size() + 1));
    body_.insert(body_.end(), s.begin(), s.end());
    body_.push_back(0);
  }
  [[nodiscard]] std::string hex() const {
    std::string h = "00010000";
    char b[4];
    for (unsigned char c : body_) {
      std::snprintf(b, sizeof b, "%02x", c);
      h += b;
    }
    return h;
  }

 private:
  void put(const void* v, std::size_t n) {
    while (body_.size() % n != 0) body_.push_back(0);
    unsigned char b[8];
    std::memcpy(b, v, n);  // little-endian host (x86-64, aarch64): asserted below
    body_.insert(body_.end(), b, b + n);
  }
  std::vector<unsigned char> body_;
};

/// sensor_msgs/Imu in classic CDR from the values a subscriber decoded (a JSON line of the listener).
std::string encodeImu(const json& m) {
  Cdr c;
  c.i32(m["sec"].get<std::int32_t>());
  c.u32(m["nanosec"].get<std::uint32_t>());
  c.str(m["frame_id"].get<std::string>());
  for (const char* f : {"orientation", "orientation_covariance", "angular_velocity", "angular_velocity_covariance",
                        "linear_acceleration", "linear_acceleration_covariance"}) {
    for (const json& v : m[f]) c.f64(v.get<double>());
  }
  return c.hex();
}

/// A ROS covariance (9 numbers) is symmetric and positive semi-definite.
void expectSymmetricPsd(const json& cov, const std::string& what) {
  ASSERT_EQ(cov.size(), 9U) << what;
  Mat3 c;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) c(r, k) = cov[static_cast<std::size_t>(3 * r + k)].get<double>();
  }
  EXPECT_EQ(c, c.transpose()) << what << ": not symmetric\n" << c;
  const Vec3 ev = Eigen::SelfAdjointEigenSolver<Mat3>(c).eigenvalues();
  EXPECT_GE(ev.minCoeff(), -1e-12 * std::max(1e-300, ev.cwiseAbs().maxCoeff())) << what << ": not PSD\n" << c;
  EXPECT_GT(ev.maxCoeff(), 0.0) << what << ": zero (unknown)";
}

Vec3 vec(const json& a) { return Vec3(a[0].get<double>(), a[1].get<double>(), a[2].get<double>()); }

bool near(const Vec3& a, const Vec3& b, double rel = 1e-12) {
  return (a - b).cwiseAbs().maxCoeff() <= rel * std::max(a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff());
}

std::int64_t rosNs(const json& m) {
  return static_cast<std::int64_t>(m["sec"].get<std::int32_t>()) * 1'000'000'000 + m["nanosec"].get<std::int64_t>();
}

/// The listener's JSON lines.
std::vector<json> lines(const std::string& text) {
  std::vector<json> out;
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    const std::string line = text.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (!line.empty()) {
      json j = json::parse(line, nullptr, false);
      EXPECT_FALSE(j.is_discarded()) << "not JSON: " << line;
      if (!j.is_discarded()) out.push_back(std::move(j));
    }
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return out;
}

/// Waits (at most timeout) until the file holds `what`.
bool waitForText(const std::filesystem::path& p, const std::string& what, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (test::readFile(p).find(what) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

class RosOut : public CliTest {
 protected:
  void SetUp() override {
    CliTest::SetUp();
    ::unsetenv("CYCLONEDDS_URI");  // the loopback configuration, here and in the children
  }
};

TEST_F(RosOut, OptionsWithoutRosOrABadNamespaceAreUsageErrors) {
  Finished r = run({"run", "--ros-namespace", "/x", "--duration", "1"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--ros-namespace needs --ros"), std::string::npos) << r.err;
  r = run({"run", "--frame-id", "imu_link", "--duration", "1"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--frame-id needs --ros"), std::string::npos) << r.err;
  r = run({"run", "--ros", "--ros-namespace", "/robot/9{sensor_id}", "--duration", "1"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--ros-namespace"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("starts with a digit"), std::string::npos) << r.err;
  r = run({"run", "--ros", "--ros-namespace", "imucal", "--duration", "1"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("does not start with '/'"), std::string::npos) << r.err;
}

TEST_F(RosOut, ImuAndMagEqualCorrectedInSiWithStampsFrameAndCovariances) {
#if !IMUCAL_ROS2_REFERENCE
  GTEST_SKIP() << "../shared/ros2/ros2_msgs.idl is absent: no reference ROS 2 subscriber to test against";
#else
  {
    const std::uint16_t one = 1;
    unsigned char b = 0;
    std::memcpy(&b, &one, 1);
    ASSERT_EQ(b, 1) << "the CDR encoder of this test assumes a little-endian host";
  }
  constexpr int kDomain = 170;
  transport::Participant participant(kDomain);
  transport::CorrectedReader corrected(participant, EndpointOptions{std::nullopt, 0, {}});  // KEEP_ALL
  std::map<std::int64_t, CorrectedSample> by_stamp;  // imucal/corrected of imu0, by t_ns
  std::mutex m;
  std::atomic<bool> stop{false};
  std::thread taker([&] {
    std::vector<transport::CorrectedMessage> got;
    while (!stop.load()) {
      got.clear();
      corrected.takeWait(got, std::chrono::milliseconds(50), 4096);
      const std::lock_guard<std::mutex> lock(m);
      for (const auto& c : got) {
        if (c.sensor_id == "imu0") by_stamp[c.sample.t_ns] = c.sample;
      }
    }
  });

  const std::string ns = "/robot/imu0";  // from --ros-namespace /robot/{sensor_id}
  test::Redirect io;
  io.out = file("listener.stdout");
  io.err = file("listener.stderr");
  test::Child listener = test::spawnChild({kListener, "--domain", std::to_string(kDomain), "--imu",
                                           "rt" + ns + "/imu/data_raw", "--mag", "rt" + ns + "/imu/mag", "--count",
                                           "200", "--timeout", "60"},
                                          io);
  ASSERT_TRUE(waitForText(io.out, "\"ready\"", std::chrono::seconds(30))) << test::readFile(io.err);

  const std::int64_t sys_before = systemNowNs();
  // The service scenario at 20× real time: accel, mag and gyro accepted by ~32 s of sample time,
  // then ~1400 samples of each topic.
  Finished r = run({"run", "--source", "sim?seed=3", "--ros", "--ros-namespace", "/robot/{sensor_id}", "--frame-id",
                    "{sensor_id}_link", "--domain", std::to_string(kDomain), "--duration", "60", "--speed", "20"});
  const std::int64_t sys_after = systemNowNs();
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const Finished l = test::waitChild(listener);
  stop.store(true);
  taker.join();
  EXPECT_EQ(l.exit_code, 0) << l.err;
  EXPECT_NE(r.err.find("ROS: "), std::string::npos) << r.err;

  std::vector<json> imu, mag;
  json imu_match, mag_match;
  for (json& j : lines(l.out)) {
    if (j["event"] == "matched") {
      (j["type_name"] == "sensor_msgs::msg::dds_::Imu_" ? imu_match : mag_match) = j;
    } else if (j["event"] == "sample") {
      (j["topic"] == "imu" ? imu : mag).push_back(j);
    }
  }
  // Topic and type names, QoS and representation of the writers the subscriber matched.
  ASSERT_FALSE(imu_match.is_null()) << l.out;
  ASSERT_FALSE(mag_match.is_null()) << l.out;
  EXPECT_EQ(imu_match["topic"], "rt/robot/imu0/imu/data_raw");
  EXPECT_EQ(mag_match["topic"], "rt/robot/imu0/imu/mag");
  EXPECT_EQ(mag_match["type_name"], "sensor_msgs::msg::dds_::MagneticField_");
  for (const json* mm : {&imu_match, &mag_match}) {
    EXPECT_EQ((*mm)["reliability"], "best_effort") << *mm;
    EXPECT_EQ((*mm)["durability"], "volatile") << *mm;
    EXPECT_EQ((*mm)["data_representation"], json::array({0})) << *mm;  // XCDR1 only
  }
  ASSERT_GE(imu.size(), 200U) << l.out.substr(0, 2000);
  ASSERT_GE(mag.size(), 200U);

  // Pair the first Imu sample with its corrected sample by value (the stamp offset is the system
  // clock at the first sample, not known here), then every sample by stamp with that offset.
  const std::lock_guard<std::mutex> lock(m);
  ASSERT_GT(by_stamp.size(), 1000U);
  std::optional<std::int64_t> offset;
  for (const auto& [t, c] : by_stamp) {
    if (c.accepted[0] && c.accepted[1] && near(kStandardGravity * c.accel_g, vec(imu[0]["linear_acceleration"])) &&
        near(c.gyro_rad_s, vec(imu[0]["angular_velocity"]))) {
      offset = rosNs(imu[0]) - t;
      break;
    }
  }
  ASSERT_TRUE(offset) << "no imucal/corrected sample has the values of the first Imu: " << imu[0];
  // Relative stamps (the simulator's, from t = 0): the system clock at the first sample + t_ns.
  EXPECT_GE(*offset, sys_before);
  EXPECT_LE(*offset, sys_after);
  std::size_t matched = 0;
  const auto check = [&](const json& s, bool is_imu) {
    EXPECT_EQ(s["frame_id"], "imu0_link");
    const auto it = by_stamp.find(rosNs(s) - *offset);
    if (it == by_stamp.end()) return;  // a BEST_EFFORT imucal/corrected sample this test missed
    ++matched;
    const CorrectedSample& c = it->second;
    if (is_imu) {
      EXPECT_TRUE(c.accepted[0] && c.accepted[1]) << "an Imu of a sample without accepted accel and gyro";
      EXPECT_TRUE(near(vec(s["linear_acceleration"]), kStandardGravity * c.accel_g)) << s;
      EXPECT_TRUE(near(vec(s["angular_velocity"]), c.gyro_rad_s)) << s;
      EXPECT_EQ(s["orientation_covariance"][0], -1.0);
      EXPECT_EQ(s["orientation"], json::array({0.0, 0.0, 0.0, 1.0}));
      expectSymmetricPsd(s["linear_acceleration_covariance"], "linear_acceleration_covariance");
      expectSymmetricPsd(s["angular_velocity_covariance"], "angular_velocity_covariance");
      // The noise term dominates: σ = 5 % of 1 g per axis (the scenario's) through A ≈ D⁻¹
      // (|D − I| ≤ 0.12 per entry), so each variance is within a factor 2 of (0.05·9.80665)².
      const double s2 = std::pow(0.05 * kStandardGravity, 2);
      for (std::size_t i : {0U, 4U, 8U}) {
        EXPECT_GT(s["linear_acceleration_covariance"][i].get<double>(), 0.5 * s2);
        EXPECT_LT(s["linear_acceleration_covariance"][i].get<double>(), 2.0 * s2);
        // The gyro's white noise, 0.1 deg/s, and a bias std below the accept gate.
        EXPECT_GT(s["angular_velocity_covariance"][i].get<double>(), 0.5 * std::pow(0.1 * kDegToRad, 2));
        EXPECT_LT(s["angular_velocity_covariance"][i].get<double>(), std::pow(1.0 * kDegToRad, 2));
      }
    } else {
      EXPECT_TRUE(c.accepted[2]);
      EXPECT_TRUE(near(vec(s["magnetic_field"]), 1e-6 * c.mag_uT)) << s;
      expectSymmetricPsd(s["magnetic_field_covariance"], "magnetic_field_covariance");
      // σ = 5 % of |F| = 48.0 µT, at the sensor's own scale: within a factor 3.
      const double s2 = std::pow(0.05 * 48.0e-6, 2);
      for (std::size_t i : {0U, 4U, 8U}) {
        EXPECT_GT(s["magnetic_field_covariance"][i].get<double>(), s2 / 3);
        EXPECT_LT(s["magnetic_field_covariance"][i].get<double>(), 3 * s2);
      }
    }
  };
  for (const json& s : imu) check(s, true);
  // Specific force in m/s²: |a| ≈ 9.81 on average (E|a|² = g² + 3σ² with σ = 0.49 m/s²).
  double norm_sum = 0.0;
  for (const json& s : imu) norm_sum += vec(s["linear_acceleration"]).norm();
  EXPECT_NEAR(norm_sum / static_cast<double>(imu.size()), kStandardGravity, 0.3);
  const std::size_t imu_matched = matched;
  matched = 0;
  for (const json& s : mag) check(s, false);
  // imucal/corrected is BEST_EFFORT too: allow for a few samples lost on loopback.
  EXPECT_GE(imu_matched, imu.size() * 9 / 10);
  EXPECT_GE(matched, mag.size() * 9 / 10);

  // One Imu sample taken raw (dds_takecdr): its bytes are the classic CDR of its values.
  std::size_t raw = 0;
  for (const json& s : imu) {
    if (!s.contains("cdr")) continue;
    ++raw;
    EXPECT_EQ(s["cdr"].get<std::string>().substr(0, 8), "00010000") << "not XCDR1 little-endian";
    EXPECT_EQ(s["cdr"].get<std::string>(), encodeImu(s));
  }
  EXPECT_EQ(raw, 1U);
#endif
}

TEST_F(RosOut, LateJoinerAfterResumeGetsEveryCurrentCalibration) {
#if !IMUCAL_ROS2_REFERENCE
  GTEST_SKIP() << "../shared/ros2/ros2_msgs.idl is absent (this test runs with the ROS 2 tests)";
#else
  constexpr int kDomain = 171;
  const std::string state = file("state.json").string();
  // A calibrated state (accel, mag and gyro accepted), then a run that resumes from it and waits
  // for raw samples on DDS: it announces the three calibrations before any reader exists.
  Finished r = run({"run", "--source", "sim?seed=5", "--state", state, "--domain", std::to_string(kDomain),
                    "--duration", "120", "--speed", "max"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::int64_t sys_before = systemNowNs();
  test::Child svc = start({"run", "--source", "dds", "--state", state, "--ros", "--domain", std::to_string(kDomain),
                           "--duration", "60"});
  ASSERT_TRUE(waitForText(svc.err, "resumed from", std::chrono::seconds(30))) << test::readFile(svc.err);

  transport::Participant participant(kDomain);
  transport::ParamsReader params(participant);
  std::map<Sensor, transport::ParamsMessage> want;
  std::map<Sensor, transport::RosCalibrationMessage> got;
  std::vector<transport::RosCalibrationReader> readers;
  for (const char* kind : {"accel", "gyro", "mag"}) {
    readers.emplace_back(participant, EndpointOptions{std::nullopt, std::nullopt,
                                                      std::string("rt/imucal/imu0/calibration/") + kind});
  }
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while ((want.size() < 3 || got.size() < 3) && std::chrono::steady_clock::now() < end) {
    std::vector<transport::ParamsMessage> p;
    params.takeWait(p, std::chrono::milliseconds(50));
    for (auto& x : p) want[x.kind] = x;
    for (auto& rd : readers) {
      std::vector<transport::RosCalibrationMessage> c;
      rd.take(c);
      for (auto& x : c) got[x.kind] = x;
    }
  }
  const std::int64_t sys_after = systemNowNs();
  ASSERT_EQ(test::signalChild(svc.pid, SIGTERM), 0);
  const Finished f = test::waitChild(svc);
  EXPECT_EQ(f.exit_code, 0) << f.err;
  ASSERT_EQ(want.size(), 3U) << "imucal/params: " << want.size() << " kinds";
  ASSERT_EQ(got.size(), 3U) << "calibration topics: " << got.size() << " kinds\n" << f.err;
  for (Sensor k : kSensors) {
    SCOPED_TRACE(name(k));
    const transport::ParamsMessage& p = want.at(k);
    const transport::RosCalibrationMessage& c = got.at(k);
    EXPECT_GE(p.version, 1U);
    EXPECT_EQ(c.version, p.version);
    EXPECT_EQ(c.sensor_id, "imu0");
    EXPECT_EQ(c.frame_id, "imu0");
    EXPECT_EQ(c.kind, k);
    // Back in imucal's units (the reader's conversion from SI): the calibration of imucal/params.
    EXPECT_TRUE(c.cal.A.isApprox(p.cal.A, 1e-12));
    EXPECT_TRUE(near(c.cal.b, p.cal.b));
    EXPECT_TRUE(near(c.cal.gyro_bias_dps, p.cal.gyro_bias_dps));
    EXPECT_TRUE(near(c.cal.gyro_scale, p.cal.gyro_scale));
    EXPECT_NEAR(c.quality.residual, p.quality.residual, 1e-12 * p.quality.residual);
    // A relative stamp announced before the first sample: the system clock at the announcement.
    const std::int64_t t = transport::nsFromRosTime(c.stamp);
    EXPECT_GE(t, sys_before);
    EXPECT_LE(t, sys_after);
  }
#endif
}

}  // namespace
}  // namespace imucal
