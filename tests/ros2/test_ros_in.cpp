// The ros2: source end to end (issue 19, Acceptance): ros_ref_talker, built from the reference
// IDL (../shared/ros2/ros2_msgs.idl), plays the simulator's service scenario as a ROS 2 driver
// would (SI units, 200 Hz Imu, 50 Hz MagneticField, stamps in ROS time, frame_id imu_link) into
// `imucal run --source ros2:/imu/data_raw,/imu/mag`; the accepted accel and mag calibrations
// converge to the simulator's truth by the rule of the imucal/raw convergence test
// (tests/app/test_cli_run_dds.cpp: every bias axis within 4 of its standard deviations), under
// the frame_id as sensor id; injected bad samples are dropped, counted and warned about once.
// And `record --source ros2:...` writes a sample file that replays. Domains 180..189.
#include <gtest/gtest.h>

#include <imucal/estimator/units.hpp>
#include <imucal/simulation/scenario.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cinttypes>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <sys/wait.h>

#include "cli_harness.hpp"

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace std::chrono_literals;
using imucal::test::Child;
using imucal::test::Finished;
using imucal::test::readFile;
using imucal::test::signalChild;
using imucal::test::waitChild;

constexpr std::int64_t kT0 = 1'766'000'000'123'456'789;  // ROS time of the first sample [ns since the epoch]
constexpr std::int64_t kImuPeriod = 5'000'000;            // 200 Hz [ns]
constexpr std::int64_t kMagOffset = 1'000'000;            // the mag 1 ms after every 4th IMU sample [ns]

std::string stampText(std::int64_t ns) {
  return std::to_string(ns / 1'000'000'000) + " " + std::to_string(ns % 1'000'000'000);
}
std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}
std::string imuLine(std::int64_t t, const std::string& frame, const imucal::Vec3& a_ms2, const imucal::Vec3& w_rad_s,
                    const std::string& ax = "") {
  return "imu " + stampText(t) + " " + frame + " " + (ax.empty() ? num(a_ms2.x()) : ax) + " " + num(a_ms2.y()) + " " +
         num(a_ms2.z()) + " " + num(w_rad_s.x()) + " " + num(w_rad_s.y()) + " " + num(w_rad_s.z()) + "\n";
}
std::string magLine(std::int64_t t, const std::string& frame, const imucal::Vec3& b_T) {
  return "mag " + stampText(t) + " " + frame + " " + num(b_T.x()) + " " + num(b_T.y()) + " " + num(b_T.z()) + "\n";
}

/// Waits for a child at most `limit`; kills it (SIGKILL, a test failure) beyond.
Finished waitFor(Child& c, std::chrono::seconds limit, const char* what) {
  const auto exited = [&c] {
    siginfo_t info{};
    return ::waitid(P_PID, static_cast<id_t>(c.pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == c.pid;
  };
  const auto end = std::chrono::steady_clock::now() + limit;
  while (c.pid > 0 && !exited() && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(50ms);
  if (c.pid > 0 && !exited()) {
    ADD_FAILURE() << what << " did not end within " << limit.count() << " s: killed";
    signalChild(c.pid, SIGKILL);
  }
  return waitChild(c);
}

std::size_t occurrences(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

class RosIn : public imucal::test::CliTest {
 protected:
  void SetUp() override {
    if (IMUCAL_ROS2_REFERENCE == 0) GTEST_SKIP() << "../shared/ros2/ros2_msgs.idl is absent: no reference peer";
    CliTest::SetUp();
    ::unsetenv("CYCLONEDDS_URI");  // imucal and the peer use the loopback configuration they embed
  }
  void TearDown() override {
    for (Child* c : {&talker_, &run_, &other_}) {
      if (c->pid > 0) {
        signalChild(c->pid, SIGKILL);
        waitChild(*c);
      }
    }
    if (IMUCAL_ROS2_REFERENCE != 0) CliTest::TearDown();
  }
  Child startTalker(const std::string& domain, const std::string& mag_topic, const fs::path& file, double speed) {
    imucal::test::Redirect io;
    io.out = dir_ / "talker.out";
    io.err = dir_ / "talker.err";
    return imucal::test::spawnChild(
        {IMUCAL_TEST_BINARY_DIR "/ros_ref_talker", domain, "/imu/data_raw", mag_topic, file.string(), num(speed)}, io);
  }
  Child talker_, run_, other_;
};

/// The scenario as the driver's messages: 200 Hz Imu, a MagneticField 1 ms after every 4th.
struct Played {
  std::string text;
  imucal::sim::SensorTruth accel, mag;
  std::vector<imucal::sim::ScenarioStep> steps;
};
Played scenarioAsRos(std::uint64_t seed, double seconds, bool bad) {
  imucal::sim::ScenarioOptions so = imucal::sim::defaultServiceScenario();
  so.base.seed = seed;
  so.base.rate_hz = 200.0;
  so.duration_s = seconds;
  auto gen = imucal::sim::ScenarioGenerator::create(so);
  EXPECT_TRUE(gen.ok());
  imucal::sim::ScenarioGenerator g = std::move(gen).value();
  Played p;
  p.accel = g.accel();
  p.mag = g.mag();
  const std::string frame = "imu_link";
  for (std::size_t k = 0; !g.done(); ++k) {
    const imucal::sim::ScenarioStep st = g.next();
    const std::int64_t t = kT0 + static_cast<std::int64_t>(k) * kImuPeriod;
    const imucal::Vec3 a = st.sample.accel_g * imucal::kStandardGravity;
    const imucal::Vec3 w = st.sample.gyro_dps * imucal::kDegToRad;
    p.text += imuLine(t, frame, a, w);
    if (k % 4 == 0) p.text += magLine(t + kMagOffset, frame, st.sample.mag_uT * 1e-6);
    if (bad) {
      if (k == 1000 || k == 3000) p.text += imuLine(t + 2'000'000, frame, a, w, "nan");  // NaN
      if (k == 1500) p.text += imuLine(0, frame, a, w);                                 // stamp 0
      if (k == 2000) p.text += magLine(t + 2'000'000, frame, st.sample.mag_uT);          // µT on a tesla field
      if (k == 2500) p.text += magLine(0, frame, st.sample.mag_uT * 1e-6);               // stamp 0
    }
    p.steps.push_back(st);
  }
  return p;
}

TEST_F(RosIn, ASimulatedDriverConvergesToTheTruthUnderItsFrameIdAndBadSamplesAreDroppedCountedAndWarnedOnce) {
  const std::string domain = "181";
  const Played p = scenarioAsRos(1, 40.0, true);
  const fs::path file = dir_ / "driver.txt";
  imucal::test::writeFile(file, p.text);

  run_ = start({"run", "--source", "ros2:/imu/data_raw,imu/mag", "--domain", domain});
  // 40 s of the scenario at 8x real time (5 s), once both readers are matched.
  talker_ = startTalker(domain, "/imu/mag", file, 8.0);
  const Finished te = waitFor(talker_, 60s, "ros_ref_talker");
  ASSERT_EQ(te.exit_code, 0) << te.err;
  EXPECT_NE(te.out.find("sent 10005"), std::string::npos) << te.out;  // 8000 + 2000 + 5 bad
  std::this_thread::sleep_for(500ms);  // the last samples through the service

  other_ = start({"echo", "params", "--json", "--domain", domain, "--timeout", "3"});
  const Finished ee = waitFor(other_, 30s, "echo params");
  ASSERT_EQ(ee.exit_code, 0) << ee.err;
  ASSERT_EQ(signalChild(run_.pid, SIGTERM), 0);
  const Finished re = waitFor(run_, 30s, "imucal run");
  EXPECT_EQ(re.exit_code, 0) << re.err;

  // The sensor id is the frame_id; every bias axis within 4 standard deviations of the truth.
  std::map<std::string, json> params;
  std::istringstream in(ee.out);
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    const json j = json::parse(line);
    params[j.at("sensor_id").get<std::string>() + "/" + j.at("kind").get<std::string>()] = j;
  }
  for (const char* kind : {"accel", "mag"}) {
    const auto it = params.find(std::string("imu_link/") + kind);
    ASSERT_NE(it, params.end()) << kind << " of imu_link missing; echo got:\n" << ee.out << "\nrun said:\n" << re.err;
    const json& cal = it->second.at("cal");
    const imucal::sim::SensorTruth& t = std::string(kind) == "accel" ? p.accel : p.mag;
    for (int k = 0; k < 3; ++k) {
      const double b = cal.at("b").at(k).get<double>();
      const double sd = cal.at("b_std").at(k).get<double>();
      EXPECT_GT(sd, 0.0);
      EXPECT_LE(std::abs(b - t.b(k)), 4.0 * sd) << kind << " axis " << k << ": " << b << " vs " << t.b(k) << " (std " << sd << ")";
    }
  }
  EXPECT_EQ(params.size(), 3U) << "one sensor, three kinds:\n" << ee.out;

  // The exit summary counts the bad samples; each cause is warned about once.
  const std::string& err = re.err;
  EXPECT_NE(err.find("from ros2:/imu/data_raw,/imu/mag"), std::string::npos) << err;
  EXPECT_NE(err.find("2 with NaN/inf"), std::string::npos) << err;
  EXPECT_NE(err.find("2 stamped 0"), std::string::npos) << err;
  EXPECT_NE(err.find("1 beyond any sensor's range"), std::string::npos) << err;
  EXPECT_EQ(occurrences(err, "NaN or inf in linear_acceleration"), 1U) << err;
  EXPECT_EQ(occurrences(err, "/imu/data_raw: header.stamp is 0 (the driver does not fill the header)"), 1U) << err;
  EXPECT_EQ(occurrences(err, "/imu/mag: header.stamp is 0 (the driver does not fill the header)"), 1U) << err;
  EXPECT_EQ(occurrences(err, "1e4x too large: the driver publishes uT or gauss, not tesla"), 1U) << err;
  EXPECT_EQ(err.find("out of order"), std::string::npos) << err;
  EXPECT_EQ(err.find("mag unpaired"), std::string::npos) << err;
  // Every IMU sample but the few held back at the end (at most window = 0.1 s of them) reached
  // the service; BEST_EFFORT on loopback may lose a handful.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(err, m, std::regex("imucal run: ([0-9]+) samples from ros2:"))) << err;
  const std::size_t samples = std::stoul(m[1].str());
  EXPECT_GE(samples, 8000U - 21U - 40U) << err;
  EXPECT_LE(samples, 8000U) << err;
}

TEST_F(RosIn, ARecordedRosStreamHoldsThePairedSamplesInImucalUnitsAndReplays) {
  const std::string domain = "182";
  const Played p = scenarioAsRos(2, 3.0, false);
  const fs::path file = dir_ / "driver.txt";
  imucal::test::writeFile(file, p.text);
  const fs::path rec = dir_ / "rec.csv";
  run_ = start({"record", "--source", "ros2:/imu/data_raw,/imu/mag", "--domain", domain, "--out", rec.string(),
                "--samples", "100"});
  talker_ = startTalker(domain, "/imu/mag", file, 1.0);
  const Finished te = waitFor(talker_, 60s, "ros_ref_talker");
  ASSERT_EQ(te.exit_code, 0) << te.err;
  const Finished re = waitFor(run_, 30s, "imucal record");
  ASSERT_EQ(re.exit_code, 0) << re.err;
  EXPECT_NE(re.err.find("recorded 100 samples from ros2:/imu/data_raw,/imu/mag"), std::string::npos) << re.err;

  // Every line is a published IMU sample with its mag (every 4th), converted to g, deg/s, µT.
  std::istringstream in(readFile(rec));
  std::size_t lines = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#' || line[0] == 't') continue;
    double v[10];
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1], &v[2], &v[3], &v[4],
                          &v[5], &v[6], &v[7], &v[8], &v[9]),
              10)
        << line;
    const std::string t_text = line.substr(0, line.find(','));
    const std::int64_t t_ns = std::stoll(t_text.substr(0, t_text.find('.'))) * 1'000'000'000 +
                              std::stoll(t_text.substr(t_text.find('.') + 1));
    const std::int64_t k = (t_ns - kT0) / kImuPeriod;
    ASSERT_EQ(t_ns, kT0 + k * kImuPeriod) << line;
    ASSERT_EQ(k % 4, 0) << "only the samples with a mag: " << line;
    ASSERT_LT(static_cast<std::size_t>(k), p.steps.size());
    const imucal::Sample& s = p.steps[static_cast<std::size_t>(k)].sample;
    for (int i = 0; i < 3; ++i) {  // SI and back, as the talker's file and the source convert
      EXPECT_NEAR(v[1 + i], s.accel_g(i) * imucal::kStandardGravity / imucal::kStandardGravity, 1e-12) << line;
      EXPECT_NEAR(v[4 + i], s.gyro_dps(i) * imucal::kDegToRad * imucal::kRadToDeg, 1e-10) << line;
      EXPECT_NEAR(v[7 + i], s.mag_uT(i) * 1e-6 * 1e6, 1e-9) << line;
    }
    ++lines;
  }
  EXPECT_EQ(lines, 100U);

  other_ = start({"run", "--source", "replay:" + rec.string(), "--speed", "max", "--domain", domain});
  const Finished pe = waitFor(other_, 60s, "imucal run --source replay");
  EXPECT_EQ(pe.exit_code, 0) << pe.err;
  EXPECT_NE(pe.err.find("100 samples from replay:"), std::string::npos) << pe.err;
}

TEST_F(RosIn, AFrameIdThatIsNoSensorIdIsRefusedUnlessSensorIdIsGiven) {
  // An empty frame_id ("-" in the talker's file): without --sensor-id nothing is calibrated and
  // the run says why; with it, the samples go to the given id.
  std::string text;
  for (int k = 0; k < 200; ++k) {
    text += imuLine(kT0 + k * kImuPeriod, "-", imucal::Vec3(0, 0, imucal::kStandardGravity), imucal::Vec3::Zero());
  }
  const fs::path file = dir_ / "driver.txt";
  imucal::test::writeFile(file, text);
  for (const bool given : {false, true}) {
    const std::string domain = given ? "184" : "183";
    std::vector<std::string> args = {"run", "--source", "ros2:/imu/data_raw", "--domain", domain};
    if (given) args.insert(args.end(), {"--sensor-id", "given"});
    run_ = start(args);
    talker_ = startTalker(domain, "-", file, 4.0);
    const Finished te = waitFor(talker_, 60s, "ros_ref_talker");
    ASSERT_EQ(te.exit_code, 0) << te.err;
    ASSERT_EQ(signalChild(run_.pid, SIGTERM), 0);
    const Finished re = waitFor(run_, 30s, "imucal run");
    EXPECT_EQ(re.exit_code, 0) << re.err;
    if (given) {
      EXPECT_NE(re.err.find("given: "), std::string::npos) << re.err;
      EXPECT_EQ(re.err.find("frame_id"), std::string::npos) << re.err;
    } else {
      EXPECT_EQ(occurrences(re.err, "the frame_id is not usable as a sensor id"), 1U) << re.err;
      EXPECT_NE(re.err.find("give --sensor-id"), std::string::npos) << re.err;
      EXPECT_NE(re.err.find("with an unusable or changed frame_id"), std::string::npos) << re.err;
    }
  }
}

}  // namespace
