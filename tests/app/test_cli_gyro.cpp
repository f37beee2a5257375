// End-to-end specifications of `imucal gyro bias|drift|allan|scale` and
// `imucal simulate --case stationary|rotation` (issue 6). Each test runs the built executable in a
// folder of its own. Simulated truth (simulation/gyro_cases.hpp): white noise σ = N/√dt with
// N = 0.6 deg/√h, i.e. σ = 0.1 deg/s at 100 Hz; tolerances follow from σ and the sample counts.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli_harness.hpp"
#include "normal.hpp"
#include "real_data.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

using RunResult = imucal::test::Finished;
using imucal::test::readFile;
using imucal::test::writeFile;
using imucal::Vec3;

constexpr double kSigma100Hz = 0.6 / 60.0 * 10.0;  // deg/s per sample at 100 Hz

class CliGyro : public imucal::test::CliTest {
 protected:
  /// Runs a command that must succeed and print JSON; returns the parsed document.
  Json runJson(const std::vector<std::string>& args) { return runJsonAs<Json>(args); }
};


TEST_F(CliGyro, BiasJsonRecoversTheSimulatedBias) {
  const fs::path log = file("still.csv");
  const fs::path truth = file("truth.json");
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "60", "--rate", "100", "--seed",
                 "3", "--out", log.string(), "--truth", truth.string()})
                .exit_code,
            0);
  const Json t = Json::parse(readFile(truth));
  const Json j = runJson({"gyro", "bias", log.string(), "--window", "0", "--json"});
  ASSERT_TRUE(j.contains("bias_dps") && j.contains("stderr_dps")) << j.dump();
  EXPECT_EQ(j["samples"].get<int>(), 6000);
  EXPECT_NEAR(j["rate_hz"].get<double>(), 100.0, 1e-6);
  for (std::size_t a = 0; a < 3; ++a) {
    // The truth's mean bias over the same 60 s; 4 standard errors of 6000 samples.
    EXPECT_NEAR(j["bias_dps"][a].get<double>(), t["gyro"]["bias_mean_dps"][a].get<double>(),
                4.0 * kSigma100Hz / std::sqrt(6000.0));
    EXPECT_NEAR(j["stderr_dps"][a].get<double>(), kSigma100Hz / std::sqrt(6000.0),
                0.1 * kSigma100Hz / std::sqrt(6000.0));
  }
}

TEST_F(CliGyro, AllanJsonHasTheIssueKeysAndRecoversTheArw) {
  const fs::path log = file("still.csv");
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "900", "--rate", "100",
                 "--seed", "4", "--out", log.string()})
                .exit_code,
            0);
  const Json j = runJson({"gyro", "allan", log.string(), "--json"});
  for (const char* k : {"tau_s", "adev_dps", "arw_deg_per_sqrt_h", "bias_instability_deg_per_h",
                        "rrw_deg_per_h_per_sqrt_h"}) {
    ASSERT_TRUE(j.contains(k)) << k;
  }
  const std::size_t n_tau = j["tau_s"].size();
  ASSERT_GT(n_tau, 40U);  // 10 per decade from 0.01 s to 450 s
  ASSERT_EQ(j["adev_dps"].size(), 3U);
  for (std::size_t a = 0; a < 3; ++a) {
    EXPECT_EQ(j["adev_dps"][a].size(), n_tau);
    // 15 min at 100 Hz: edf ≈ 1350 at τ = 1 s, ±3 % per point; the issue's 10 %.
    EXPECT_NEAR(j["arw_deg_per_sqrt_h"][a].get<double>(), 0.6, 0.06) << a;
  }
  EXPECT_EQ(j["bias_instability_deg_per_h"].size(), 3U);
  EXPECT_EQ(j["rrw_deg_per_h_per_sqrt_h"].size(), 3U);
}

TEST_F(CliGyro, DriftJsonReportsDegreesPerHourPerAxis) {
  const fs::path log = file("still.csv");
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "600", "--rate", "50",
                 "--seed", "5", "--out", log.string()})
                .exit_code,
            0);
  const Json j = runJson({"gyro", "drift", log.string(), "--window", "60", "--json"});
  ASSERT_TRUE(j.contains("drift_deg_per_h") && j.contains("t_s") && j.contains("bias_dps"));
  EXPECT_EQ(j["t_s"].size(), 10U);
  EXPECT_EQ(j["bias_dps"][0].size(), 10U);
  EXPECT_EQ(j["drift_deg_per_h"].size(), 3U);
}

// Issue 20, item 5: the lab's Part 5 subtracts the bias of a separate 10 s capture, not the first
// 10 s of the hour.
TEST_F(CliGyro, DriftSubtractsTheGivenBiasOrTheMeanOfABiasFile) {
  const fs::path log = file("still.csv");
  const fs::path truth = file("truth.json");
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "600", "--rate", "100", "--seed", "7",
                 "--out", log.string(), "--truth", truth.string()})
                .exit_code,
            0);
  const Json t = Json::parse(readFile(truth));
  const Json& mean = t["gyro"]["bias_mean_dps"];
  const std::string b = std::to_string(mean[0].get<double>()) + "," + std::to_string(mean[1].get<double>()) + "," +
                        std::to_string(mean[2].get<double>());
  const Json j = runJson({"gyro", "drift", log.string(), "--bias", b, "--json"});
  EXPECT_EQ(j["bias_subtracted"]["source"], "option");
  EXPECT_TRUE(j["reference_s"].is_null());
  // With the true mean bias subtracted only the white noise's mean is left: 3600 s/h times
  // σ/√N (0.1 deg/s, N = 60 000) is 1.5 deg/h; 5 of those, plus the temperature term's mean
  // (0.002 deg/s/degC times at most 1/6 degC: 0.6 deg/h) and the 6-digit --bias text.
  for (std::size_t a = 0; a < 3; ++a) {
    EXPECT_NEAR(j["reference_bias_dps"][a].get<double>(), mean[a].get<double>(), 1e-6);
    EXPECT_NEAR(j["drift_deg_per_h"][a].get<double>(), 0.0, 5.0 * 3600.0 * kSigma100Hz / std::sqrt(60000.0) + 0.6 + 0.004)
        << a;
  }
  // A bias file of constant readings b: the same result as --bias b, and said in the output.
  std::string capture = "t,gx,gy,gz\n";
  for (int k = 0; k < 200; ++k) capture += std::to_string(k * 0.01) + "," + b + "\n";
  writeFile(file("capture.csv"), capture);
  const Json f = runJson({"gyro", "drift", log.string(), "--bias-file", file("capture.csv").string(), "--json"});
  EXPECT_EQ(f["bias_subtracted"]["source"], "file");
  EXPECT_EQ(f["bias_subtracted"]["samples"], 200);
  for (std::size_t a = 0; a < 3; ++a) {
    EXPECT_NEAR(f["drift_deg_per_h"][a].get<double>(), j["drift_deg_per_h"][a].get<double>(), 1e-9) << a;
  }
  const RunResult text = run({"gyro", "drift", log.string(), "--bias-file", file("capture.csv").string()});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("bias subtracted: the mean of " + file("capture.csv").string() + " (200 samples"),
            std::string::npos)
      << text.out;
  // One bias at a time.
  EXPECT_EQ(run({"gyro", "drift", log.string(), "--bias", b, "--bias-file", file("capture.csv").string()}).exit_code, 2);
  EXPECT_EQ(run({"gyro", "drift", log.string(), "--reference", "5", "--bias", b}).exit_code, 2);
}

TEST_F(CliGyro, RealHourDriftWithTheTenSecondCaptureMatchesAnIndependentComputation) {
  // xzhou: GYRO_DATA.csv is the 10 s bias capture, GYRO_1HR.csv the hour (counts, 131 LSB/(deg/s),
  // no time column: 50 Hz). drift = 3600 s/h * (mean of the hour - mean of the capture) [deg/h].
  IMUCAL_REAL_DATA_OR_SKIP(hour, "mpu9250-xzhou-2020/GYRO_1HR.csv");
  IMUCAL_REAL_DATA_OR_SKIP(capture, "mpu9250-xzhou-2020/GYRO_DATA.csv");
  auto means = [](const fs::path& p, std::size_t expect) {
    std::ifstream in(p);
    std::string line;
    std::array<double, 3> sum{0, 0, 0};
    std::size_t n = 0;
    while (std::getline(in, line)) {
      int v[3];
      if (std::sscanf(line.c_str(), "%d,%d,%d", &v[0], &v[1], &v[2]) == 3) {
        for (int a = 0; a < 3; ++a) sum[static_cast<std::size_t>(a)] += v[a];
        ++n;
      }
    }
    EXPECT_EQ(n, expect) << p;
    for (double& x : sum) x /= static_cast<double>(n) * 131.0;
    return sum;
  };
  const auto mh = means(hour, 180001);
  const auto mc = means(capture, 501);
  const Json j = runJson({"gyro", "drift", hour.string(), "--device", "mpu9250", "--columns", "gx,gy,gz",
                          "--bias-file", capture.string(), "--json"});
  const Json first10 = runJson({"gyro", "drift", hour.string(), "--device", "mpu9250", "--columns", "gx,gy,gz", "--json"});
  for (std::size_t a = 0; a < 3; ++a) {
    EXPECT_NEAR(j["reference_bias_dps"][a].get<double>(), mc[a], 1e-9) << a;
    EXPECT_NEAR(j["drift_deg_per_h"][a].get<double>(), 3600.0 * (mh[a] - mc[a]), 1e-6) << a;
  }
  // The issue's numbers: x -145 (not -137) and z +192 (not +32) deg/h.
  EXPECT_NEAR(j["drift_deg_per_h"][0].get<double>(), -145.2, 0.1);
  EXPECT_NEAR(j["drift_deg_per_h"][2].get<double>(), 191.9, 0.1);
  EXPECT_NEAR(first10["drift_deg_per_h"][0].get<double>(), -137.2, 0.1);
  EXPECT_NEAR(first10["drift_deg_per_h"][2].get<double>(), 32.4, 0.1);
}

TEST_F(CliGyro, ScaleJsonFindsEveryRotationAndTheTrueScale) {
  const fs::path log = file("rot.csv");
  const fs::path truth = file("truth.json");
  ASSERT_EQ(run({"simulate", "--case", "rotation", "--rate", "100", "--seed", "6", "--out",
                 log.string(), "--truth", truth.string()})
                .exit_code,
            0);
  const Json t = Json::parse(readFile(truth));
  const Json j = runJson({"gyro", "scale", log.string(), "--angle", "180", "--json"});
  ASSERT_TRUE(j.contains("bias_dps") && j.contains("rotations") && j.contains("scale"));
  const Json& rot = j["rotations"];
  const Json& tr = t["gyro"]["rotations"];
  ASSERT_EQ(rot.size(), tr.size());
  for (std::size_t i = 0; i < rot.size(); ++i) {
    EXPECT_EQ(rot[i]["axis"], tr[i]["axis"]);
    EXPECT_DOUBLE_EQ(rot[i]["angle_deg"].get<double>(), tr[i]["angle_deg"].get<double>());
    for (const char* k : {"integrated_deg", "scale", "peak_rate_dps"}) {
      EXPECT_TRUE(rot[i].contains(k)) << k;
    }
  }
  // Per axis the mean of two rotations of 2..4 s; the integrated angle's error is about
  // σ·dt·√n ⊕ σ_b·T (≈ 0.06° + 0.02°): 4σ of K is < 0.002. Take 0.003.
  for (std::size_t a = 0; a < 3; ++a) {
    EXPECT_NEAR(j["scale"][a].get<double>(), t["gyro"]["scale"][a].get<double>(), 0.003) << a;
  }
}

TEST_F(CliGyro, HelpTextsGiveTheUnits) {
  const auto allan = run({"gyro", "allan", "--help"});
  EXPECT_EQ(allan.exit_code, 0);
  EXPECT_NE(allan.out.find("deg/sqrt(h)"), std::string::npos) << allan.out;
  EXPECT_NE(allan.out.find("deg/h"), std::string::npos);
  const auto scale = run({"gyro", "scale", "--help"});
  EXPECT_NE(scale.out.find("[deg]"), std::string::npos) << scale.out;
  const auto bias = run({"gyro", "bias", "--help"});
  EXPECT_NE(bias.out.find("[deg/s]"), std::string::npos) << bias.out;
  EXPECT_NE(bias.out.find("--skip"), std::string::npos);
}

TEST_F(CliGyro, RawCountsWithATruncatedLastLineNeedSkipBad) {
  // An MPU-9250 log as the lab's board prints it: counts at 131 LSB/(deg/s), CRLF, no header,
  // the last line cut off.
  std::string text;
  long sum[3] = {0, 0, 0};
  for (int k = 0; k < 200; ++k) {
    const long v[3] = {-380 + k % 9, 150 - k % 5, 10 + k % 3};
    for (int a = 0; a < 3; ++a) sum[a] += v[a];
    text += std::to_string(v[0]) + "," + std::to_string(v[1]) + "," + std::to_string(v[2]) + "\r\n";
  }
  text += "-3,,";
  const fs::path log = file("raw.csv");
  writeFile(log, text);
  const auto bad = run({"gyro", "bias", log.string(), "--device", "mpu9250", "--columns",
                        "gx,gy,gz", "--window", "0"});
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("raw.csv:201"), std::string::npos) << bad.err;
  const Json j = runJson({"gyro", "bias", log.string(), "--device", "mpu9250", "--columns",
                          "gx,gy,gz", "--window", "0", "--skip-bad", "--json"});
  for (std::size_t a = 0; a < 3; ++a) {
    EXPECT_NEAR(j["bias_dps"][a].get<double>(), static_cast<double>(sum[a]) / 200.0 / 131.0, 1e-12);
  }
}

TEST_F(CliGyro, RealTenSecondLogBiasIsTheMeanOfItsCounts) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "mpu9250-xzhou-2020/GYRO_DATA.csv");
  // An independent mean of the file's counts (CRLF, no header, all rows complete).
  std::ifstream in(path);
  std::string line;
  double sum[3] = {0, 0, 0};
  int n = 0;
  while (std::getline(in, line)) {
    int v[3];
    if (std::sscanf(line.c_str(), "%d,%d,%d", &v[0], &v[1], &v[2]) == 3) {
      for (int a = 0; a < 3; ++a) sum[a] += v[a];
      ++n;
    }
  }
  ASSERT_EQ(n, 501);
  const Json j = runJson({"gyro", "bias", path.string(), "--device", "mpu9250", "--columns",
                          "gx,gy,gz", "--window", "0", "--json"});
  EXPECT_EQ(j["samples"].get<int>(), n);
  for (std::size_t a = 0; a < 3; ++a) {
    EXPECT_NEAR(j["bias_dps"][a].get<double>(), sum[a] / n / 131.0, 1e-9);
  }
}

TEST_F(CliGyro, RealRotationLogsFindOneRotationAboutTheNamedAxis) {
  IMUCAL_REAL_DATA_OR_SKIP(z, "icm20948-jsantiago-2021/Lab3_part6_gyro_Z_-180.csv");
  const Json j = runJson({"gyro", "scale", z.string(), "--device", "icm20948", "--columns",
                          "gx,gy,gz", "--angle", "180", "--json"});
  ASSERT_GE(j["rotations"].size(), 1U) << j.dump();
  for (const Json& r : j["rotations"]) EXPECT_EQ(r["axis"], "z");
}

TEST_F(CliGyro, RealHandSwingsAreSplitIntoOneRotationPerSwing) {
  // part6_gyroX90.csv: a hand swinging about x, 0 → +90 → −90 → ... → 0, with short pauses:
  // seven swings (90, then five of 180, then 90) alternating in sign, all about x.
  IMUCAL_REAL_DATA_OR_SKIP(x90, "mpu9250-xzhou-2020/part6_gyroX90.csv");
  const Json j = runJson({"gyro", "scale", x90.string(), "--device", "mpu9250", "--columns",
                          "gx,gy,gz", "--angle", "90,180,180,180,180,180,90", "--json"});
  ASSERT_EQ(j["rotations"].size(), 7U) << j.dump();
  for (std::size_t i = 0; i < 7; ++i) {
    EXPECT_EQ(j["rotations"][i]["axis"], "x");
    EXPECT_EQ(j["rotations"][i]["integrated_deg"].get<double>() > 0.0, i % 2 == 0) << i;
  }
  EXPECT_TRUE(j["scale"][1].is_null());
  EXPECT_TRUE(j["scale"][2].is_null());
}

TEST_F(CliGyro, RealSwingsThroughSaturationWarnThatTheirKIsDoubtful) {
  // Six samples of part6_gyroX90.csv sit on the ±250 deg/s rails, five of them in the swing at
  // 11.4-13.6 s: it integrates to ~152 of 180 deg, so its K is ~18 % above the others'.
  IMUCAL_REAL_DATA_OR_SKIP(x90, "mpu9250-xzhou-2020/part6_gyroX90.csv");
  const RunResult r = run({"gyro", "scale", x90.string(), "--device", "mpu9250", "--columns", "gx,gy,gz",
                          "--angle", "90,180,180,180,180,180,90"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("6 saturated samples were dropped"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("the rotations about x disagree"), std::string::npos) << r.err;
}

// Issue 20, item 5: a wrong assumed rate gave K = 0.105 (1714 deg integrated for 180) without a
// word; the rate that makes K = 1 is the assumed one divided by K.
TEST_F(CliGyro, ScaleFarFromOneWarnsAndSuggestsTheRateThatFitsTheAngle) {
  ASSERT_EQ(run({"simulate", "--case", "rotation", "--rate", "500", "--seed", "6", "--out", file("rot.csv").string()}).exit_code, 0);
  // The same samples without their time column: read at the assumed 50 Hz.
  std::ifstream in(file("rot.csv"));
  std::string line;
  std::string headerless;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line[0] == 't') continue;
    const std::size_t c = line.find(',');
    const std::size_t last = line.rfind(',');
    headerless += line.substr(c + 1, last - c - 1) + "\n";  // gx,gy,gz (no t, no temp)
  }
  writeFile(file("rot_no_t.csv"), headerless);
  const RunResult r = run({"gyro", "scale", file("rot_no_t.csv").string(), "--columns", "gx,gy,gz", "--angle", "180"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("far from 1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("The rate is 50 Hz (assumed"), std::string::npos) << r.err;
  const std::size_t would = r.err.find(" would make K = 1");
  ASSERT_NE(would, std::string::npos) << r.err;
  const std::size_t at = r.err.rfind("--rate ", would);
  ASSERT_NE(at, std::string::npos) << r.err;
  const double suggested = std::stod(r.err.substr(at + 7));
  // The true scales are 0.985..1.02, so the rate that makes the median K = 1 is 500 Hz within 2 %.
  EXPECT_NEAR(suggested, 500.0, 10.0) << r.err;
  // With that rate: no warning, K at the truth.
  const RunResult ok = run({"gyro", "scale", file("rot_no_t.csv").string(), "--columns", "gx,gy,gz", "--angle", "180",
                            "--rate", "500"});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_EQ(ok.err.find("far from 1"), std::string::npos) << ok.err;
  // The file with its time column (500 Hz from the stamps) does not warn either.
  const RunResult timed = run({"gyro", "scale", file("rot.csv").string(), "--angle", "180"});
  EXPECT_EQ(timed.err.find("warning"), std::string::npos) << timed.err;
}

TEST_F(CliGyro, ScaleWithoutAStaticPeriodNamesBiasFileAndKeepZeroRows) {
  // Turning all the time (30 deg/s about z for 12 s at 50 Hz, 360 deg) after 5 all-zero rows.
  std::string text;
  for (int k = 0; k < 5; ++k) text += "0,0,0\n";
  for (int k = 0; k < 600; ++k) text += std::to_string(0.01 * (k % 7 - 3)) + ",0.02," + std::to_string(30.0 + 0.01 * (k % 5)) + "\n";
  writeFile(file("moving.csv"), text);
  const RunResult r = run({"gyro", "scale", file("moving.csv").string(), "--columns", "gx,gy,gz", "--angle", "360"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no static period"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--bias-file FILE"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("5 all-zero rows were dropped"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--keep-zero-rows"), std::string::npos) << r.err;
  // With a bias capture it integrates: K = 360 / (30 deg/s * 12 s) within the 0.03 deg/s wiggle.
  writeFile(file("still.csv"), "0,0,0.01\n0,0,0.02\n0,0,0.03\n");
  const RunResult b = run({"gyro", "scale", file("moving.csv").string(), "--columns", "gx,gy,gz", "--angle", "360",
                           "--bias-file", file("still.csv").string(), "--json"});
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const Json j = Json::parse(b.out);
  ASSERT_EQ(j["rotations"].size(), 1U) << j.dump();
  EXPECT_NEAR(j["rotations"][0]["scale"].get<double>(), 1.0, 0.01);
}

TEST_F(CliGyro, ScalePlotDrawsKAgainstThePeakRateOfEachRotation) {
  // The lab's Part 6: "see if your scale factors change with speed".
  ASSERT_EQ(run({"simulate", "--case", "rotation", "--rate", "100", "--seed", "6", "--out", file("rot.csv").string()}).exit_code, 0);
  const RunResult r = run({"gyro", "scale", file("rot.csv").string(), "--angle", "180", "--json", "--plot",
                           file("plot").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json j = Json::parse(r.out);
  EXPECT_GT(fs::file_size(file("plot/gyro_scale_speed.png")), 1000U);
  // The figure's data: one row per rotation with its axis, |peak rate| and K as the JSON has them.
  std::istringstream csv(readFile(file("plot/gyro_scale_speed.csv")));
  std::string line;
  std::vector<std::array<double, 4>> rows;
  bool header = false;
  while (std::getline(csv, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (!header) {
      header = true;
      EXPECT_EQ(line.rfind("axis,peak_rate_dps,K,K_std", 0), 0U) << line;
      continue;
    }
    std::array<double, 4> v{};
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf", &v[0], &v[1], &v[2], &v[3]), 4) << line;
    rows.push_back(v);
  }
  ASSERT_EQ(rows.size(), j["rotations"].size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const Json& q = j["rotations"][i];
    EXPECT_EQ(rows[i][0], q["axis"] == "x" ? 0.0 : q["axis"] == "y" ? 1.0 : 2.0);
    EXPECT_NEAR(rows[i][1], std::abs(q["peak_rate_dps"].get<double>()), 1e-6 * std::abs(q["peak_rate_dps"].get<double>()));
    EXPECT_NEAR(rows[i][2], q["scale"].get<double>(), 1e-6);
  }
  // report --angle draws it too.
  const RunResult rep = run({"report", file("rot.csv").string(), "--angle", "180", "--out", file("rep").string()});
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  EXPECT_TRUE(fs::exists(file("rep/gyro_scale_speed.png")));
}

TEST_F(CliGyro, ScaleOfALogWithoutRotationsFails) {
  const fs::path log = file("still.csv");
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "20", "--out", log.string()}).exit_code, 0);
  for (const bool json : {false, true}) {
    std::vector<std::string> args{"gyro", "scale", log.string(), "--angle", "180"};
    if (json) args.emplace_back("--json");
    const RunResult r = run(args);
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find("no rotation through the known angle"), std::string::npos) << r.err;
  }
  // Clean rotations of one true scale per axis: no warning.
  ASSERT_EQ(run({"simulate", "--case", "rotation", "--rate", "100", "--seed", "6", "--out", file("rot.csv").string()}).exit_code, 0);
  const RunResult ok = run({"gyro", "scale", file("rot.csv").string(), "--angle", "180"});
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_EQ(ok.err.find("warning"), std::string::npos) << ok.err;
}

// Issue 17: a stuck gyro (every sample equal) gave "ARW 0.0000" with confidence intervals, and a
// quantised-flat one (a few values, changing far more rarely than the rate) an ARW of its steps.
// Such an axis repeats itself in more than half of its successive pairs (kAllanMaxRepeatFraction),
// which white noise of one step or more never does: it is said, and nothing is read off it.
TEST_F(CliGyro, AllanOfAStuckOrQuantisedFlatGyroSaysSoAndReportsNoArw) {
  auto log = [&](const fs::path& p, auto rate_at) {
    std::string text = "t,gx,gy,gz\n";
    for (int k = 0; k < 6000; ++k) {
      const Vec3 w = rate_at(k);
      text += std::to_string(0.01 * k) + "," + std::to_string(w(0)) + "," + std::to_string(w(1)) + "," +
              std::to_string(w(2)) + "\n";
    }
    writeFile(p, text);
  };
  log(file("stuck.csv"), [](int) { return Vec3(0.5, -0.25, 0.125); });
  // Three values, one step of 0.061 deg/s (a 16-bit part at 2000 deg/s) apart, held 100 samples.
  log(file("flat.csv"), [](int k) { return Vec3(0.061 * ((k / 100) % 3), 0.061 * ((k / 150) % 2), 0.0); });
  for (const char* name : {"stuck.csv", "flat.csv"}) {
    for (const bool json : {false, true}) {
      std::vector<std::string> args{"gyro", "allan", file(name).string()};
      if (json) args.push_back("--json");
      const RunResult r = run(args);
      EXPECT_EQ(r.exit_code, 1) << name << ": " << r.out << r.err;
      EXPECT_EQ(r.out.find("ARW"), std::string::npos) << name << ": " << r.out;
      EXPECT_EQ(r.out.find("arw"), std::string::npos) << name << ": " << r.out;
      EXPECT_NE(r.err.find("no Allan deviation, ARW or confidence interval"), std::string::npos) << name << ": " << r.err;
      EXPECT_NE(r.err.find(std::string(name) == "stuck.csv" ? "gx is stuck: all 6000 samples read 0.5 deg/s"
                                                            : "gx is flat at its resolution: 99.0 %"),
                std::string::npos)
          << r.err;
    }
  }
}

// The criterion does not refuse real noise: white noise of σ = one step q (σ = 0.1 deg/s at
// 100 Hz, rounded to q = 0.1 deg/s) repeats in Σₖ pₖ² = 27.1 % of its pairs (pₖ the chance of
// step k), and its ARW is that of σ·√(1 + 1/12) (the rounding adds q²/12): 0.6·1.041 =
// 0.625 deg/√h, within the 10 % of the simulated test above. A stuck x axis beside it is left
// out, with a warning.
TEST_F(CliGyro, AllanOfNoiseAtOneStepKeepsItsArwAndLeavesOutAStuckAxis) {
  imucal::test::Normal normal(17);
  const double q = 0.1;
  std::string text = "t,gx,gy,gz\n";
  for (int k = 0; k < 90000; ++k) {
    auto quantised = [&](double bias) { return q * std::round((bias + kSigma100Hz * normal()) / q); };
    text += std::to_string(0.01 * k) + ",0.25," + std::to_string(quantised(0.013)) + "," +
            std::to_string(quantised(-0.021)) + "\n";  // the biases below
  }
  writeFile(file("noise.csv"), text);
  const RunResult r = run({"gyro", "allan", file("noise.csv").string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: gx is stuck"), std::string::npos) << r.err;
  const Json j = Json::parse(r.out);
  EXPECT_TRUE(j["arw_deg_per_sqrt_h"][0].is_null());
  EXPECT_TRUE(j["adev_lo_dps"][0].is_null());
  EXPECT_TRUE(j["flat"][0].get<bool>());
  EXPECT_DOUBLE_EQ(j["repeat_fraction"][0].get<double>(), 1.0);
  const std::array<double, 3> bias{0.0, 0.013, -0.021};
  for (std::size_t a = 1; a < 3; ++a) {
    EXPECT_FALSE(j["flat"][a].get<bool>()) << a;
    double same_step = 0.0;  // Σₖ pₖ²: two independent readings in the same step
    for (int k = -60; k <= 60; ++k) {
      auto cdf = [&](double x) { return 0.5 * std::erfc(-(x - bias[a]) / (kSigma100Hz * std::sqrt(2.0))); };
      const double p = cdf((k + 0.5) * q) - cdf((k - 0.5) * q);
      same_step += p * p;
    }
    EXPECT_NEAR(same_step, 0.271, 0.001);
    // 90 000 pairs: the fraction's standard deviation is about 0.0015.
    EXPECT_NEAR(j["repeat_fraction"][a].get<double>(), same_step, 0.01) << a;
    EXPECT_NEAR(j["arw_deg_per_sqrt_h"][a].get<double>(), 0.6 * std::sqrt(1.0 + 1.0 / 12.0), 0.06) << a;
  }
}

TEST_F(CliGyro, TwoPointStaticKeepsOnlyTheStillPartOfEachCapture) {
  // Issue 6, item 6: a capture whose first 100 rows are the sensor being put down (±0.3 g
  // swings), then 500 still rows at +1.01 g (up) or −0.99 g (down) with seeded white noise of
  // σ = 0.002 g. With --static the means are those of the still rows.
  imucal::test::Normal normal(7);
  auto capture = [&](const fs::path& p, double level) {
    std::string text = "ax\n";
    for (int k = 0; k < 600; ++k) {
      double v = level + 0.002 * normal();
      if (k < 100) v += 0.3 * std::sin(0.5 * k);
      text += std::to_string(v) + "\n";
    }
    writeFile(p, text);
  };
  capture(file("up.csv"), 1.01);
  capture(file("down.csv"), -0.99);
  const Json all = runJson({"two-point", file("up.csv").string(), file("down.csv").string(),
                            "--sensor", "accel", "--axis", "x", "--json"});
  const Json st = runJson({"two-point", file("up.csv").string(), file("down.csv").string(),
                           "--sensor", "accel", "--axis", "x", "--static", "--json"});
  EXPECT_EQ(all["n_up"].get<int>(), 600);
  EXPECT_LE(st["n_up"].get<int>(), 500);
  EXPECT_GE(st["n_up"].get<int>(), 450);  // at most half a window (25 rows) of edge lost
  // Still rows: 4 standard errors of 450 rows are 0.0004 g.
  EXPECT_NEAR(st["up_mean"].get<double>(), 1.01, 0.0005);
  EXPECT_NEAR(st["down_mean"].get<double>(), -0.99, 0.0005);
  EXPECT_NEAR(st["offset"].get<double>(), 0.01, 0.0005);
}

}  // namespace

namespace {

class CliTwoPoint : public imucal::test::CliTest {};

TEST_F(CliTwoPoint, AnAxisTheCapturesLackAndSwappedCapturesAreNamed) {
  std::string up = "ax\n";
  std::string down = "ax\n";
  for (int k = 0; k < 50; ++k) {
    up += std::to_string(1.01 + 0.001 * (k % 3)) + "\n";
    down += std::to_string(-0.99 - 0.001 * (k % 3)) + "\n";
  }
  imucal::test::writeFile(file("up.csv"), up);
  imucal::test::writeFile(file("down.csv"), down);
  // --axis y of ax-only captures: it said "the up and down means are equal (scale 0)".
  const auto lacking = run({"two-point", file("up.csv").string(), file("down.csv").string(), "--axis", "y"});
  EXPECT_EQ(lacking.exit_code, 1) << lacking.err;
  EXPECT_NE(lacking.err.find("the files have no ay column"), std::string::npos) << lacking.err;
  // UP and DOWN swapped: a negative scale, said (it was silent).
  const auto swapped = run({"two-point", file("down.csv").string(), file("up.csv").string()});
  EXPECT_EQ(swapped.exit_code, 0) << swapped.err;
  EXPECT_NE(swapped.err.find("look swapped"), std::string::npos) << swapped.err;
  const auto right = run({"two-point", file("up.csv").string(), file("down.csv").string()});
  EXPECT_EQ(right.exit_code, 0) << right.err;
  EXPECT_EQ(right.err.find("warning"), std::string::npos) << right.err;
  // The estimator's message is not prefixed twice ("two-point: two-point:").
  imucal::test::writeFile(file("one.csv"), "ax\n1.0\n");
  const auto few = run({"two-point", file("one.csv").string(), file("down.csv").string()});
  EXPECT_EQ(few.exit_code, 1);
  EXPECT_EQ(few.err.find("two-point: two-point:"), std::string::npos) << few.err;
}

}  // namespace
