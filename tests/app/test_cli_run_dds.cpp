// Cross-process integration of the service over DDS on loopback (issue 4, Acceptance):
// `imucal simulate --publish --sensors 10` + `imucal run --source dds` converge to the
// simulator's truth for all 10 sensors, and a late-joining `imucal echo params` receives the
// current calibration of every sensor at once (TRANSIENT_LOCAL, KEEP_LAST 1 per key). Every
// process uses the repository's loopback configuration (CYCLONEDDS_URI) and a domain of its own.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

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

class RunDds : public imucal::test::CliTest {
 protected:
  void SetUp() override {
    CliTest::SetUp();
    live_.reserve(16);  // start() hands out references into live_
    ::setenv("CYCLONEDDS_URI", "file://" IMUCAL_SOURCE_DIR "/config/cyclonedds-loopback.xml", 1);
  }
  void TearDown() override {
    for (Child& p : live_) {
      if (p.pid > 0) {
        signalChild(p.pid, SIGKILL);
        waitChild(p);
      }
    }
    CliTest::TearDown();
  }
  Child& start(const std::vector<std::string>& args) {
    EXPECT_LT(live_.size(), live_.capacity());
    live_.push_back(CliTest::start(args));
    return live_.back();
  }
  /// The last params message per "sensor/kind" in a file of JSON lines.
  static std::map<std::string, json> lastParams(const fs::path& p) {
    std::map<std::string, json> out;
    std::istringstream in(readFile(p));
    for (std::string line; std::getline(in, line);) {
      if (line.empty()) continue;
      const json j = json::parse(line);
      if (j.at("topic") != "params") continue;
      out[j.at("sensor_id").get<std::string>() + "/" + j.at("kind").get<std::string>()] = j;
    }
    return out;
  }
  std::vector<Child> live_;
};

TEST_F(RunDds, TenSimulatedSensorsConvergeToTheirTruthAndALateEchoGetsEveryCalibration) {
  const std::string domain = "131";
  const fs::path truth_file = dir_ / "truth.json";
  const fs::path state = dir_ / "state.json";
  Child& run = start({"run", "--source", "dds", "--domain", domain, "--state", state.string()});
  // 10 sensors of the service scenario at 50 Hz for 40 s of real time (2000 samples each, the
  // first 40 s of the tumble: enough for accel and mag of seeds 1..10), once the reader is matched.
  Child& sim = start({"simulate", "--publish", "--sensors", "10", "--rate", "50", "--duration", "40",
                      "--domain", domain, "--truth", truth_file.string(), "--wait-for-reader"});
  const Finished se = waitChild(sim);
  ASSERT_EQ(se.exit_code, 0) << readFile(sim.err);
  std::this_thread::sleep_for(500ms);  // the last samples through the service

  // A late joiner: it starts after every params message was written and still gets them all.
  Child& echo = start({"echo", "params", "--json", "--domain", domain, "--timeout", "3"});
  const Finished ee = waitChild(echo);
  ASSERT_EQ(ee.exit_code, 0) << readFile(echo.err);
  ASSERT_EQ(signalChild(run.pid, SIGTERM), 0);
  const Finished re = waitChild(run);
  EXPECT_EQ(re.exit_code, 0) << readFile(run.err);
  const std::string run_err = readFile(run.err);
  EXPECT_NE(run_err.find("imucal/raw (10 sensors)"), std::string::npos) << run_err;

  const json truth = json::parse(readFile(truth_file));
  const auto params = lastParams(echo.out);
  for (int i = 0; i < 10; ++i) {
    const std::string id = "sim" + std::to_string(i);
    for (const char* kind : {"accel", "mag"}) {
      const auto it = params.find(id + "/" + kind);
      ASSERT_NE(it, params.end()) << id << " " << kind << " missing; echo got:\n" << readFile(echo.out);
      const json& cal = it->second.at("cal");
      const json& t = truth.at("sensors").at(id).at(kind);
      for (int k = 0; k < 3; ++k) {
        const double b = cal.at("b").at(k).get<double>();
        const double sd = cal.at("b_std").at(k).get<double>();
        const double bt = t.at("b").at(k).get<double>();
        EXPECT_GT(sd, 0.0);
        EXPECT_LE(std::abs(b - bt), 4.0 * sd) << id << " " << kind << " axis " << k << ": " << b << " vs " << bt
                                               << " (std " << sd << ")";
      }
      EXPECT_GE(it->second.at("version").get<int>(), 1);
    }
  }
  // The state file holds all 10 sensors.
  const json st = json::parse(readFile(state));
  EXPECT_EQ(st.at("sensors").size(), 10U);
}

}  // namespace
