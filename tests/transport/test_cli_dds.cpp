// Cross-process DDS tests of the command line on loopback (issue 4): `imucal simulate --publish`
// to `imucal echo raw` with the exact simulated values, a late-joining `imucal echo params` that
// receives the current params of every key from a running publisher, and echo's timeout and
// usage errors, and echo's bound on keys. Each test has its own DDS domain (113..129).
#include <gtest/gtest.h>

#include <imucal/simulation/scenario.hpp>
#include <imucal/transport/messages.hpp>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "cli_harness.hpp"
#include "params_fixture.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Json = nlohmann::json;

using imucal::test::Child;
using imucal::test::kImucal;
using imucal::test::readFile;
using imucal::test::signalChild;
const std::string kHelper = IMUCAL_TEST_BINARY_DIR "/publish_params_helper";

/// The exit status of the child, 128 + the signal that ended it, or -1.
int waitExit(Child& c) {
  const imucal::test::Finished f = imucal::test::waitChild(c);
  return f.signal != 0 ? 128 + f.signal : f.exit_code;
}

/// Each test in a folder of its own; its children inherit stdin.
class DdsCli : public imucal::test::CliTest {
 protected:
  /// Starts argv (argv[0] a path) with stdout and stderr to the files `out` and `err` of the folder.
  Child spawn(const std::vector<std::string>& argv, const std::string& out, const std::string& err) {
    return imucal::test::spawnChild(argv, {"", file(out), file(err)});
  }
  /// publish_params_helper on the domain for `sensors` sensors, once it says "ready" (a failed
  /// assertion when it does not within 10 s); its output in pub.out and pub.err.
  Child startParamsPublisher(const std::string& domain, int sensors) {
    Child pub = spawn({kHelper, domain, std::to_string(sensors), "30"}, "pub.out", "pub.err");
    EXPECT_GT(pub.pid, 0);
    for (int i = 0; i < 500 && readFile(pub.out).find("ready") == std::string::npos; ++i) {
      std::this_thread::sleep_for(20ms);
    }
    EXPECT_NE(readFile(pub.out).find("ready"), std::string::npos) << readFile(pub.err);
    return pub;
  }
  /// Runs `imucal echo` with argv (after "echo") to its end, output in echo.out and echo.err,
  /// then stops the publisher (SIGTERM: it must exit 0); echo's exit status.
  int echoThenStop(Child& pub, std::vector<std::string> argv) {
    argv.insert(argv.begin(), {kImucal, "echo"});
    Child echo = spawn(argv, "echo.out", "echo.err");
    const int rc = waitExit(echo);
    signalChild(pub.pid, SIGTERM);
    EXPECT_EQ(waitExit(pub), 0) << readFile(pub.err);
    return rc;
  }
};

std::vector<std::string> lines(const fs::path& p) {
  std::vector<std::string> v;
  std::ifstream in(p);
  for (std::string l; std::getline(in, l);) {
    if (!l.empty()) v.push_back(l);
  }
  return v;
}

imucal::Vec3 vec(const Json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

TEST_F(DdsCli, EchoTimesOutWithAClearMessageWhenNothingArrives) {
  Child c = spawn({kImucal, "echo", "params", "--domain", "113", "--timeout", "0.5"},
                  "out", "err");
  ASSERT_GT(c.pid, 0);
  EXPECT_EQ(waitExit(c), 1);
  const std::string err = readFile(c.err);
  EXPECT_NE(err.find("nothing received on imucal/params within 0.5 s (DDS domain 113"),
            std::string::npos)
      << err;
  EXPECT_TRUE(lines(c.out).empty());
}

TEST_F(DdsCli, EchoUsageErrors) {
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{kImucal, "echo", "bogus"},
        std::vector<std::string>{kImucal, "echo", "raw", "--domain", "231"},
        std::vector<std::string>{kImucal, "echo", "raw", "--batch"},  // --batch is for corrected
        std::vector<std::string>{kImucal, "run", "--source", "dds", "--corrected", "bogus"},
        std::vector<std::string>{kImucal, "run", "--source", "dds", "--batch-ms", "5"},  // needs batch|both
        std::vector<std::string>{kImucal, "run", "--source", "dds", "--corrected", "batch", "--batch-ms", "-1"},
        std::vector<std::string>{kImucal, "run", "--source", "dds", "--corrected", "batch", "--batch-ms", "5000"},
        std::vector<std::string>{kImucal, "echo"}}) {
    Child c = spawn(args, "out", "err");
    EXPECT_EQ(waitExit(c), 2) << args.back();
  }
}

TEST_F(DdsCli, SimulatePublishToEchoRawAcrossProcessesExactValues) {
  const fs::path truth = file("truth.json");
  Child pub = spawn({kImucal, "simulate", "--publish", "--sensors", "3", "--rate", "100",
                     "--duration", "20", "--domain", "114", "--seed", "5", "--truth",
                     truth.string()},
                    "pub.out", "pub.err");
  ASSERT_GT(pub.pid, 0);
  Child echo = spawn({kImucal, "echo", "raw", "--sensor-id", "sim2", "--count", "25", "--json",
                      "--domain", "114", "--timeout", "15"},
                     "echo.out", "echo.err");
  ASSERT_GT(echo.pid, 0);
  const int echo_rc = waitExit(echo);
  signalChild(pub.pid, SIGTERM);
  EXPECT_EQ(waitExit(pub), 0) << readFile(pub.err);
  ASSERT_EQ(echo_rc, 0) << readFile(echo.err);
  EXPECT_NE(readFile(pub.err).find("stopped by a signal"), std::string::npos) << readFile(pub.err);

  // sim2 is the service scenario with seed 5 + 2 at 100 Hz: every printed sample is exactly the
  // generator's sample of that index (JSON carries doubles losslessly).
  imucal::sim::ScenarioOptions so = imucal::sim::defaultServiceScenario();
  so.base.seed = 7;
  so.base.rate_hz = 100.0;
  auto gen = imucal::sim::ScenarioGenerator::create(so);
  ASSERT_TRUE(gen);
  std::vector<imucal::Sample> expected;
  const auto rows = lines(echo.out);
  ASSERT_EQ(rows.size(), 25U);
  std::int64_t last = -1;
  for (const std::string& row : rows) {
    const Json j = Json::parse(row);
    EXPECT_EQ(j["topic"], "raw");
    EXPECT_EQ(j["sensor_id"], "sim2");
    const std::int64_t t = j["stamp_ns"].get<std::int64_t>();
    EXPECT_GT(t, last);  // in order (reliable)
    last = t;
    const auto k = static_cast<std::size_t>(std::llround(static_cast<double>(t) * 100.0 / 1e9));
    while (expected.size() <= k) expected.push_back(gen.value().next().sample);
    const imucal::Sample& s = expected[k];
    EXPECT_EQ(t, s.t_ns);
    EXPECT_EQ(vec(j["accel"]), s.accel_g);
    EXPECT_EQ(vec(j["gyro"]), s.gyro_dps);
    EXPECT_EQ(vec(j["mag"]), s.mag_uT);
    EXPECT_EQ(j["temperature"].get<double>(), s.temp_c);
    EXPECT_EQ(j["present"].get<int>(), s.present);
  }

  // The truth file: one entry per sensor, the generator's own truth.
  const Json tj = Json::parse(readFile(truth));
  EXPECT_EQ(tj["format"], "imucal.truth-sensors/1");
  ASSERT_EQ(tj["sensors"].size(), 3U);
  const Json& t2 = tj["sensors"]["sim2"];
  EXPECT_EQ(t2["seed"].get<int>(), 7);
  const auto& accel = gen.value().accel();
  for (int r = 0; r < 3; ++r) {
    EXPECT_EQ(vec(t2["accel"]["D"][r]), accel.D.row(r).transpose());
  }
  EXPECT_EQ(vec(t2["accel"]["b"]), accel.b);
  EXPECT_EQ(vec(t2["mag"]["b"]), gen.value().mag().b);
  EXPECT_EQ(vec(t2["gyro"]["bias_dps"]), gen.value().gyro().bias_dps);
}

// Issue 21: `run --corrected both` publishes every corrected sample on imucal/corrected and in a
// batch on imucal/corrected_batch; `echo corrected --batch` prints each sample of each batch as
// the very line `echo corrected` prints for it (JSON doubles are exact). Domain 205.
TEST_F(DdsCli, EchoOfTheBatchTopicPrintsTheSameSamplesAsThePerSampleTopic) {
  const std::string domain = "205";
  Child run = spawn({kImucal, "run", "--source", "dds", "--corrected", "both", "--batch-ms", "20", "--domain", domain},
                    "run.out", "run.err");
  ASSERT_GT(run.pid, 0);
  Child one = spawn({kImucal, "echo", "corrected", "--json", "--count", "400", "--domain", domain, "--timeout", "30"},
                    "one.out", "one.err");
  Child batch = spawn({kImucal, "echo", "corrected", "--batch", "--json", "--count", "400", "--domain", domain,
                       "--timeout", "30"},
                      "batch.out", "batch.err");
  ASSERT_GT(one.pid, 0);
  ASSERT_GT(batch.pid, 0);
  std::this_thread::sleep_for(1500ms);  // both echoes matched before the samples (else a few are missed: tolerated below)
  Child pub = spawn({kImucal, "simulate", "--publish", "--sensors", "2", "--rate", "100", "--duration", "12",
                     "--domain", domain, "--seed", "3", "--wait-for-reader"},
                    "pub.out", "pub.err");
  ASSERT_GT(pub.pid, 0);
  EXPECT_EQ(waitExit(one), 0) << readFile(one.err);
  EXPECT_EQ(waitExit(batch), 0) << readFile(batch.err);
  signalChild(pub.pid, SIGTERM);
  waitExit(pub);
  signalChild(run.pid, SIGTERM);
  EXPECT_EQ(waitExit(run), 0) << readFile(run.err);

  std::map<std::pair<std::string, std::int64_t>, std::string> by_sample;
  for (const std::string& row : lines(one.out)) {
    const Json j = Json::parse(row);
    by_sample[{j["sensor_id"].get<std::string>(), j["stamp_ns"].get<std::int64_t>()}] = row;
  }
  const auto rows = lines(batch.out);
  ASSERT_EQ(rows.size(), 400U);
  std::size_t same = 0;
  std::map<std::string, std::int64_t> last;
  for (const std::string& row : rows) {
    const Json j = Json::parse(row);
    EXPECT_EQ(j["topic"], "corrected");
    const std::string id = j["sensor_id"].get<std::string>();
    const std::int64_t t = j["stamp_ns"].get<std::int64_t>();
    EXPECT_TRUE(id == "sim0" || id == "sim1") << row;
    if (last.count(id) != 0) {
      EXPECT_EQ(t - last[id], 10'000'000) << row;  // every sample, in order (100 Hz)
    }
    last[id] = t;
    const auto it = by_sample.find({id, t});
    if (it == by_sample.end()) continue;  // not among the 400 the other echo printed
    EXPECT_EQ(row, it->second);
    ++same;
  }
  EXPECT_GE(same, 300U);  // both start at the first samples, give or take discovery
}

TEST_F(DdsCli, LateEchoParamsReceivesTheCurrentParamsOfEveryKey) {
  constexpr int kSensors = 4;
  Child pub = startParamsPublisher("115", kSensors);
  ASSERT_FALSE(HasFailure());
  // Everything was published before echo started.
  const int rc =
      echoThenStop(pub, {"params", "--count", std::to_string(3 * kSensors), "--json", "--domain", "115", "--timeout", "15"});
  ASSERT_EQ(rc, 0) << readFile(file("echo.err"));
  std::set<std::pair<std::string, std::string>> keys;
  for (const std::string& row : lines(file("echo.out"))) {
    const Json j = Json::parse(row);
    const std::string id = j["sensor_id"];
    const std::string kind = j["kind"];
    keys.emplace(id, kind);
    const int sensor = std::stoi(id.substr(1));
    const imucal::Sensor k = kind == "accel" ? imucal::Sensor::accel
                             : kind == "gyro" ? imucal::Sensor::gyro
                                              : imucal::Sensor::mag;
    const auto want = imucal::test::expectedParams(sensor, k, 2);  // the latest version only
    EXPECT_EQ(j["version"].get<std::uint32_t>(), 2U) << row;
    EXPECT_EQ(j["stamp_ns"].get<std::int64_t>(), want.stamp_ns);
    EXPECT_EQ(j["quality"]["coverage"].get<double>(), want.quality.coverage);
    EXPECT_EQ(j["quality"]["samples"].get<double>(), want.quality.samples);
    if (k == imucal::Sensor::gyro) {
      EXPECT_EQ(vec(j["cal"]["gyro_bias_dps"]), want.cal.gyro_bias_dps);
      EXPECT_EQ(vec(j["cal"]["gyro_scale"]), want.cal.gyro_scale);
    } else {
      EXPECT_EQ(vec(j["cal"]["b"]), want.cal.b);
      EXPECT_EQ(j["cal"]["radius"].get<double>(), want.cal.radius);
      // A as 3 rows of 3 numbers, the params file's shape (issue 20: it was a flat A[9]).
      ASSERT_EQ(j["cal"]["A"].size(), 3U) << row;
      for (int i = 0; i < 9; ++i) EXPECT_EQ(j["cal"]["A"][i / 3][i % 3].get<double>(), want.cal.A(i / 3, i % 3));
      ASSERT_EQ(j["cal"]["A_std"].size(), 3U) << row;
      for (int i = 0; i < 9; ++i) EXPECT_EQ(j["cal"]["A_std"][i / 3][i % 3].get<double>(), want.cal.A_std(i / 3, i % 3));
    }
  }
  EXPECT_EQ(keys.size(), static_cast<std::size_t>(3 * kSensors));
}

TEST_F(DdsCli, EchoWithMaxKeysHoldsThatManyKeysAndCountsTheMessagesOfTheOthers) {
  constexpr int kSensors = 4;  // 12 keys, each with its latest params for a late joiner
  Child pub = startParamsPublisher("116", kSensors);
  ASSERT_FALSE(HasFailure());
  const int rc = echoThenStop(pub, {"params", "--max-keys", "5", "--json", "--domain", "116", "--timeout", "3"});
  const std::string err = readFile(file("echo.err"));
  ASSERT_EQ(rc, 0) << err;
  std::set<std::pair<std::string, std::string>> keys;
  for (const std::string& row : lines(file("echo.out"))) {
    const Json j = Json::parse(row);
    keys.emplace(j["sensor_id"], j["kind"]);
  }
  EXPECT_EQ(keys.size(), 5U) << readFile(file("echo.out"));
  EXPECT_NE(err.find("imucal echo: 7 message(s) of new keys dropped while 5 keys were held (--max-keys)"), std::string::npos)
      << err;
}

}  // namespace
