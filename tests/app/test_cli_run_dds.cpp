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

/// Starts raw_params_writer (tests/app/raw_params_writer.cpp), which publishes one params
/// message with the sensor_id `id` from the Cyclone C API alone, and waits for its "ready".
Child startRawParamsWriter(const std::string& domain, const std::string& id, const fs::path& dir) {
  std::string hex;
  for (const unsigned char c : id) {
    static constexpr char kHex[] = "0123456789abcdef";
    hex += kHex[c >> 4];
    hex += kHex[c & 0xF];
  }
  imucal::test::Redirect io;
  io.out = dir / "writer.stdout";
  io.err = dir / "writer.stderr";
  Child w = imucal::test::spawnChild({IMUCAL_TEST_BINARY_DIR "/raw_params_writer", domain, hex, "60"}, io);
  for (int k = 0; k < 400 && readFile(io.out).find("ready") == std::string::npos; ++k) {
    std::this_thread::sleep_for(50ms);  // polled: at most 20 s for the participant and the write
  }
  EXPECT_NE(readFile(io.out).find("ready"), std::string::npos) << readFile(io.err);
  return w;
}

// Issue 17: a sensor_id from DDS that is not valid UTF-8 aborted `echo params --json` (rc 134,
// nlohmann's type_error at dump), and the human output printed its control bytes raw (a
// terminal clears its screen on ESC [2J). Both now print it: escaped as \xnn in the human line
// (µ kept), with U+FFFD for the invalid byte in the JSON, which is ASCII (\u escapes keep the
// control bytes, DEL and the C1 CSI, and µ).
TEST_F(RunDds, EchoPrintsAnIdWithControlBytesAndInvalidUtf8EscapedAndNeverAborts) {
  const std::string domain = "132";
  const std::string id = "bad\xff\x1b[2J\x07\x7f\xc2\x9b\xc2\xb5id";  // ESC, BEL, DEL, CSI (C1), µ
  Child w = startRawParamsWriter(domain, id, dir_);
  live_.push_back(w);
  Child& human = start({"echo", "params", "--domain", domain, "--count", "1", "--timeout", "20"});
  const Finished he = waitChild(human);
  EXPECT_EQ(he.exit_code, 0) << he.err;
  const std::string text = readFile(human.out);
  EXPECT_NE(text.find("params bad\\xff\\x1b[2J\\x07\\x7f\\xc2\\x9b\xc2\xb5id accel v1"), std::string::npos) << text;
  EXPECT_EQ(text.find('\x1b'), std::string::npos) << text;
  EXPECT_EQ(text.find('\xff'), std::string::npos) << text;
  EXPECT_EQ(text.find('\x07'), std::string::npos) << text;

  Child& js = start({"echo", "params", "--json", "--domain", domain, "--count", "1", "--timeout", "20"});
  const Finished je = waitChild(js);
  EXPECT_EQ(je.signal, 0) << je.err;
  ASSERT_EQ(je.exit_code, 0) << je.err;
  const json j = json::parse(readFile(js.out));
  EXPECT_EQ(j.at("sensor_id").get<std::string>(), "bad\xef\xbf\xbd\x1b[2J\x07\x7f\xc2\x9b\xc2\xb5id");  // U+FFFD for \xff
  EXPECT_EQ(j.at("kind"), "accel");
}

// Issue 17, signals from the first instruction, for the DDS source: SIGTERM at each delay of a
// fixed list from 0 to 200 ms after the start of `run --source dds --state` ends it by itself
// (exit 143 with the start-up message, or 0 once its loop runs), and the state file is then
// absent (no sample arrived, nothing to save before the loop) or valid JSON of a state. As in
// test_cli_run.cpp, a signal that finds no handler at all (still in the dynamic loader) may end
// the process; before the fix no run ever exited 143.
TEST_F(RunDds, SigtermDuringStartUpOfADdsRunExitsCleanly) {
  const std::string domain = "133";
  const fs::path state = dir_ / "state.json";
  int during_startup = 0;
  for (const int delay_ms : {0, 2, 5, 10, 20, 50, 100, 200}) {
    Child& run = start({"run", "--source", "dds", "--domain", domain, "--state", state.string()});
    ASSERT_GT(run.pid, 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    const bool handled = imucal::test::catchesSignal(run.pid, SIGTERM);
    ASSERT_EQ(signalChild(run.pid, SIGTERM), 0);
    const Finished f = waitChild(run);
    const std::string err = readFile(run.err);
    if (f.signal == SIGTERM && !handled) {
      EXPECT_FALSE(fs::exists(state)) << delay_ms << " ms";  // ended in the loader
      continue;
    }
    EXPECT_EQ(f.signal, 0) << "killed by signal " << f.signal << " at " << delay_ms << " ms: " << err;
    if (f.exit_code == 143) {
      ++during_startup;
      EXPECT_NE(err.find("imucal run: stopped by SIGTERM during start-up; state untouched"), std::string::npos)
          << delay_ms << " ms: " << err;
      EXPECT_FALSE(fs::exists(state)) << delay_ms << " ms";
    } else {
      EXPECT_EQ(f.exit_code, 0) << delay_ms << " ms: " << err;
      if (fs::exists(state)) {
        const json st = json::parse(readFile(state), nullptr, false);
        EXPECT_FALSE(st.is_discarded()) << delay_ms << " ms";
        fs::remove(state);
      }
    }
  }
  EXPECT_GT(during_startup, 0) << "no delay hit the start-up: the list does not test it";
}

}  // namespace
