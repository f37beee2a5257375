// Issue 18 end to end: `imucal calibrate --method online` on a log whose hard iron steps (the
// mag estimator restarts) traces, counts and lists each restart, and reports the last accepted
// calibration when the estimator has not been accepted again, saying so; `imucal report` draws
// each restart in the online figure. And `calibrate --method all` never fails because one
// method refused: each method's outcome, exit 0 whenever mle succeeded.
#include <gtest/gtest.h>

#include <imucal/hardware/sample_file.hpp>
#include <imucal/simulation/scenario.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cli_harness.hpp"
#include "real_data.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using imucal::test::readFile;

class CliRestarts : public imucal::test::CliTest {
 protected:
  /// A smooth tumble at 50 Hz: 120 s, then the hard iron steps by 0.41 of the field (in one
  /// sample), then `after_s` more. Writes t, accel, gyro and mag; returns the truth of the first
  /// and of the last sample's hard iron [µT].
  std::pair<imucal::Vec3, imucal::Vec3> writeStep(const fs::path& out, double after_s, std::uint64_t seed) {
    imucal::sim::ScenarioOptions so;
    so.base.seed = seed;
    so.base.rate_hz = 50.0;
    so.segments = {imucal::sim::Segment::tumble(120.0), imucal::sim::Segment::tumble(after_s)};
    so.hard_iron_drift = imucal::sim::HardIronDrift{120.0, 0.02, imucal::Vec3(15.0, -10.0, 8.0)};
    auto gen = imucal::sim::ScenarioGenerator::create(so);
    EXPECT_TRUE(gen.ok()) << gen.error();
    imucal::sim::ScenarioGenerator g = std::move(gen).value();
    std::vector<imucal::Sample> samples;
    imucal::Vec3 first = imucal::Vec3::Zero(), last = imucal::Vec3::Zero();
    while (!g.done()) {
      const imucal::sim::ScenarioStep st = g.next();
      if (samples.empty()) first = st.mag_bias_uT;
      last = st.mag_bias_uT;
      samples.push_back(st.sample);
    }
    std::ofstream f(out, std::ios::trunc);
    const std::uint8_t ch = static_cast<std::uint8_t>(imucal::Channel::time) | static_cast<std::uint8_t>(imucal::Channel::accel) |
                            static_cast<std::uint8_t>(imucal::Channel::gyro) | static_cast<std::uint8_t>(imucal::Channel::mag);
    EXPECT_TRUE(imucal::hw::writeSampleCsv(f, samples, ch).ok());
    return {first, last};
  }
};

TEST_F(CliRestarts, OnlineTracesCountsAndListsEachRestartAndKeepsTheLastAcceptedCalibration) {
  const auto [b0, b1] = writeStep(file("step.csv"), 8.0, 44);
  const auto r = run({"calibrate", file("step.csv").string(), "--sensor", "mag", "--method", "online", "--trace",
                      file("trace.csv").string()});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  // The result is the calibration accepted before the step, said so.
  EXPECT_NE(r.out.find("(online: accepted at t = "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("; the estimator restarted at t = 12"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(") and has not been accepted since"), std::string::npos) << r.out;
  // Counted and listed.
  EXPECT_NE(r.out.find("mag online: 1 restart\n  t = 12"), std::string::npos) << r.out;
  // The trace has the restart's row: t, sensor, "restart", ..., cause, reason.
  const std::string trace = readFile(file("trace.csv"));
  const auto row = trace.find(",mag,restart,");
  ASSERT_NE(row, std::string::npos) << trace.substr(0, 600);
  const std::string line = trace.substr(trace.rfind('\n', row) + 1, trace.find('\n', row) - trace.rfind('\n', row) - 1);
  EXPECT_TRUE(line.find(",gate_run,") != std::string::npos || line.find(",change,") != std::string::npos) << line;
  EXPECT_EQ(std::count(line.begin(), line.end(), ','), 28) << "29 columns, as the header: " << line;
  EXPECT_GE(std::stod(line), 120.0) << line;
  // --json: the same, and the calibration is the old hard iron's, not the new one's.
  const auto j = run({"calibrate", file("step.csv").string(), "--sensor", "mag", "--method", "online", "--json"});
  ASSERT_EQ(j.exit_code, 0) << j.err;
  const Json doc = Json::parse(j.out);
  const Json& on = doc.at("mag").at("methods").at("online");
  EXPECT_EQ(on.at("status"), "ok");
  EXPECT_NE(on.at("note").get<std::string>().find("has not been accepted since"), std::string::npos);
  ASSERT_EQ(on.at("restarts").size(), 1U);
  EXPECT_GE(on.at("restarts")[0].at("t").get<double>(), 120.0);
  EXPECT_FALSE(on.at("restarts")[0].at("reason").get<std::string>().empty());
  const imucal::Vec3 b(on.at("b")[0].get<double>(), on.at("b")[1].get<double>(), on.at("b")[2].get<double>());
  EXPECT_LT((b - b0).norm(), 1.5) << "not the calibration accepted before the step";
  EXPECT_GT((b - b1).norm(), 10.0);

  // The report's online figure draws the restart: a vertical line and its cause.
  const auto rep = run({"report", file("trace.csv").string(), "--out", file("rep").string()});
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  std::string gp;
  for (const auto& e : fs::recursive_directory_iterator(file("rep"))) {
    if (e.path().filename().string().find("online_mag.gp") != std::string::npos) gp = readFile(e.path());
  }
  ASSERT_FALSE(gp.empty()) << "no online_mag.gp";
  EXPECT_NE(gp.find("set arrow from 12"), std::string::npos) << gp.substr(0, 2000);
  EXPECT_TRUE(gp.find("set label 'gate_run' at 12") != std::string::npos || gp.find("set label 'change' at 12") != std::string::npos)
      << gp.substr(0, 2000);
  EXPECT_NE(gp.find("title 'restart (1; cause at the top)'"), std::string::npos);
}

TEST_F(CliRestarts, AcceptedAgainAfterTheRestartTheResultIsTheNewCalibrationWithoutANote) {
  const auto [b0, b1] = writeStep(file("step.csv"), 150.0, 45);
  const auto j = run({"calibrate", file("step.csv").string(), "--sensor", "mag", "--method", "online", "--json"});
  ASSERT_EQ(j.exit_code, 0) << j.err;
  const Json doc = Json::parse(j.out);
  const Json& on = doc.at("mag").at("methods").at("online");
  ASSERT_EQ(on.at("status"), "ok") << on.dump();
  EXPECT_FALSE(on.contains("note")) << on.dump();
  EXPECT_GE(on.at("restarts").size(), 1U);
  const imucal::Vec3 b(on.at("b")[0].get<double>(), on.at("b")[1].get<double>(), on.at("b")[2].get<double>());
  EXPECT_LT((b - b1).norm(), 1.5);
}

TEST_F(CliRestarts, RunTellsEachRestartAndCountsItInTheExitSummary) {
  // The service over the same step (imucal run --source replay): a notice when it happens, the
  // count and the latest restart in the exit summary, and both kept in the state file.
  (void)writeStep(file("step.csv"), 8.0, 44);
  const auto r = run({"run", "--domain", "151", "--source", "replay:" + file("step.csv").string(), "--speed", "max",
                      "--sensor-id", "imu0", "--state", file("state.json").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("imucal run: sensor 'imu0' mag: the estimator restarted at t = 12"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("stays in use, marked not current, until a new one passes"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(" uT v"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(" restarts 1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("  imu0 mag: 1 restart, the latest at t = 12"), std::string::npos) << r.err;
  const Json st = Json::parse(readFile(file("state.json")));
  const Json& last = st.at("sensors").at(0).at("estimator").at("mag").at("last_restart");
  ASSERT_TRUE(last.is_object()) << last.dump();
  EXPECT_GE(last.at("t_ns").get<std::int64_t>(), 120'000'000'000);
  EXPECT_TRUE(st.at("sensors").at(0).at("estimator").at("accel").at("last_restart").is_null());
}

// --- calibrate --method all: a refusal is an outcome, not a failure of the job ------------------

TEST_F(CliRestarts, MethodAllExitsZeroAndWritesOutWhenOnlyOnlineRefusesATooShortLog) {
  // 40 samples of the lab's tumble: enough for the batch fits, fewer than online's start window.
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "40", "--seed", "3", "--out", file("short.csv").string()}).exit_code, 0);
  const auto r = run({"calibrate", file("short.csv").string(), "--out", file("p.json").string()});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.err.find("accel online refused: online: not calibrated"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("  online: refused: online: not calibrated"), std::string::npos) << r.out;
  ASSERT_TRUE(fs::exists(file("p.json"))) << r.err;
  const Json params = Json::parse(readFile(file("p.json")));
  EXPECT_EQ(params.at("accel").at("method"), "mle");
  EXPECT_EQ(params.at("mag").at("method"), "mle");
  // Without --out, and with --json: each method's status and reason; exit 0.
  const auto j = run({"calibrate", file("short.csv").string(), "--json"});
  EXPECT_EQ(j.exit_code, 0) << j.err;
  const Json doc = Json::parse(j.out);
  for (const char* s : {"accel", "mag"}) {
    const Json& m = doc.at(s).at("methods");
    EXPECT_EQ(m.at("mle").at("status"), "ok") << s;
    EXPECT_EQ(m.at("mle").at("reason"), "") << s;
    EXPECT_EQ(m.at("online").at("status"), "refused") << s;
    EXPECT_NE(m.at("online").at("reason").get<std::string>().find("not calibrated"), std::string::npos) << s;
  }
  // --method online alone: online is the method saved, so its refusal fails the job.
  const auto o = run({"calibrate", file("short.csv").string(), "--method", "online", "--out", file("o.json").string()});
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_FALSE(fs::exists(file("o.json")));
}

TEST_F(CliRestarts, MethodAllFailsWhenMleItselfIsRefused) {
  // 500 samples of one orientation: every batch fit refuses (a cluster); mle with them.
  std::ostringstream csv;
  csv << "ax,ay,az\n";
  std::mt19937_64 rng(47);
  std::normal_distribution<double> n(0.0, 0.05);
  for (int i = 0; i < 500; ++i) csv << n(rng) << ',' << n(rng) << ',' << 1.0 + n(rng) << '\n';
  std::ofstream(file("cluster.csv")) << csv.str();
  const auto j = run({"calibrate", file("cluster.csv").string(), "--json"});
  EXPECT_EQ(j.exit_code, 1) << j.err;
  const Json doc = Json::parse(j.out);
  EXPECT_EQ(doc.at("accel").at("methods").at("mle").at("status"), "refused");
  EXPECT_FALSE(doc.at("accel").at("methods").at("mle").at("reason").get<std::string>().empty());
}

TEST_F(CliRestarts, RealRecordingWhereOnlineRefusesStillCalibratesWithMle) {
  // The first half of ckexplorer's acc_log (8000 of 16000 rows) never reaches -x: online
  // refuses (35 % of directions), mle fits.
  IMUCAL_REAL_DATA_OR_SKIP(path, "ext-ckexplorer-2023/acc_log.csv");
  {
    std::ifstream in(path);
    std::ofstream out(file("half.csv"));
    std::string line;
    for (int i = 0; i < 8001 && std::getline(in, line); ++i) out << line << '\n';  // the header and 8000 rows
  }
  const auto r = run({"calibrate", file("half.csv").string(), "--sensor", "accel", "--json", "--out", file("p.json").string()});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const Json doc = Json::parse(r.out);
  const Json& m = doc.at("accel").at("methods");
  EXPECT_EQ(m.at("mle").at("status"), "ok");
  EXPECT_EQ(m.at("online").at("status"), "refused");
  EXPECT_NE(m.at("online").at("reason").get<std::string>().find("not calibrated"), std::string::npos);
  EXPECT_TRUE(fs::exists(file("p.json")));
}

TEST_F(CliRestarts, TheReadmesXzhouAccelExampleSucceeds) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "mpu9250-xzhou-2020/part8_tumble_accel_3min.csv");
  const auto r = run({"calibrate", path.string(), "--device", "mpu9250", "--columns", "ax,ay,az", "--out",
                      file("p.json").string()});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_TRUE(fs::exists(file("p.json")));
  EXPECT_NE(r.out.find("  mle "), std::string::npos) << r.out;
}

}  // namespace
