// Issue 20, item 1: `imucal apply PARAMS FILE` (app/cmd_apply.cpp) and `imucal two-point --out`
// (app/cmd_two_point.cpp), end to end on the built executable. Real recordings:
// ../shared/data/real (README there); those tests skip where it is absent.
#include <gtest/gtest.h>

#include <imucal/hardware/sample_csv.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli_harness.hpp"
#include "real_data.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using imucal::test::readFile;
using imucal::test::writeFile;

class CliApply : public imucal::test::CliTest {
 protected:
  Json runJson(const std::vector<std::string>& args) { return runJsonAs<Json>(args); }
};

double relative(double a, double b) { return std::fabs(a - b) / std::max(std::fabs(b), 1e-300); }

void expectSameStats(const Json& got, const Json& want, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(got.at("n"), want.at("n"));
  for (const char* k : {"mean", "std", "min", "max"}) {
    EXPECT_LE(relative(got.at(k).get<double>(), want.at(k).get<double>()), 1e-12)
        << k << ": " << got.at(k) << " vs " << want.at(k);
  }
}

// Acceptance: apply of a params file on its own training file gives calibrate's "after" norms.
TEST_F(CliApply, ReproducesCalibratesAfterNormsOnItsTrainingFile) {
  const std::string s = file("s.csv").string();
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "1500", "--seed", "20", "--out", s}).exit_code, 0);
  for (const char* method : {"naive", "lab", "mle"}) {
    SCOPED_TRACE(method);
    const std::string p = file(std::string("p_") + method + ".json").string();
    const Json c = runJson({"calibrate", s, "--method", method, "--field", "47.644", "--out", p, "--json"});
    const Json a = runJson({"apply", p, s, "--json"});
    for (const char* sensor : {"accel", "mag"}) {
      SCOPED_TRACE(sensor);
      ASSERT_TRUE(a.contains(sensor)) << a.dump(2);
      EXPECT_EQ(a[sensor]["method"], method);
      expectSameStats(a[sensor]["after"], c[sensor]["methods"][method]["train"], "after");
      expectSameStats(a[sensor]["before"], c[sensor]["raw"]["train"], "before");
      EXPECT_EQ(a[sensor]["corrected_unit"], std::string(sensor) == "accel" ? "g" : "uT");
    }
  }
}

TEST_F(CliApply, OutWritesTheCorrectedSamplesWithAPlainHeaderLine) {
  const std::string s = file("s.csv").string();
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "800", "--seed", "21", "--out", s}).exit_code, 0);
  const std::string p = file("p.json").string();
  ASSERT_EQ(run({"calibrate", s, "--method", "mle", "--out", p}).exit_code, 0);
  const std::string out = file("corrected.csv").string();
  const Json a = runJson({"apply", p, s, "--out", out, "--json"});
  const std::string text = readFile(out);
  // The first line is the header (csv.DictReader, numpy.genfromtxt(names=True) read it as such).
  EXPECT_EQ(text.substr(0, text.find('\n')), "t,ax,ay,az,mx,my,mz");
  imucal::hw::CsvOptions o;
  o.scale.accel_range_g = 16;
  auto log = imucal::hw::readSampleCsv(out, o);
  ASSERT_TRUE(log.ok()) << log.error().describe();
  ASSERT_EQ(log.value().samples.size(), 800U);
  // Their norms are the "after" norms (the values are written exactly: shortest round trip).
  std::vector<double> na, nm;
  for (const imucal::Sample& x : log.value().samples) {
    na.push_back(x.accel_g.norm());
    nm.push_back(x.mag_uT.norm());
  }
  auto mean = [](const std::vector<double>& v) {
    double sum = 0.0;
    for (double x : v) sum += x;
    return sum / static_cast<double>(v.size());
  };
  EXPECT_LE(relative(mean(na), a["accel"]["after"]["mean"].get<double>()), 1e-13);
  EXPECT_LE(relative(mean(nm), a["mag"]["after"]["mean"].get<double>()), 1e-13);
  // The same time stamps as the input.
  auto in = imucal::hw::readSampleCsv(s, o);
  ASSERT_TRUE(in.ok());
  EXPECT_EQ(log.value().samples[799].t_ns, in.value().samples[799].t_ns);
}

// Params made from raw counts read as if they were engineering units, applied to the same
// counts read properly (--device): the readings are a factor 6.7 away from the params' ellipsoid.
TEST_F(CliApply, AParamsFileInOtherUnitsThanTheSamplesIsRefused) {
  const std::string s = file("s.csv").string();
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "800", "--seed", "22", "--out", s}).exit_code, 0);
  auto log = imucal::hw::readSampleCsv(s, {});
  ASSERT_TRUE(log.ok());
  std::ostringstream counts;
  counts << "mx,my,mz\n";
  for (const imucal::Sample& x : log.value().samples) {  // AK8963 16-bit: 0.15 uT/LSB
    counts << std::lround(x.mag_uT(0) / 0.15) << ',' << std::lround(x.mag_uT(1) / 0.15) << ','
           << std::lround(x.mag_uT(2) / 0.15) << '\n';
  }
  writeFile(file("counts.csv"), counts.str());
  const std::string c = file("counts.csv").string();
  const std::string p = file("p.json").string();
  ASSERT_EQ(run({"calibrate", c, "--method", "lab", "--out", p}).exit_code, 0);  // counts read as uT
  const auto bad = run({"apply", p, c, "--device", "mpu9250"});
  EXPECT_EQ(bad.exit_code, 1) << bad.err;
  EXPECT_NE(bad.err.find("mag: the readings of " + c + " have a me"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("the params and the file are not in the same units"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("--force applies them anyway"), std::string::npos) << bad.err;
  EXPECT_EQ(run({"apply", p, c, "--device", "mpu9250", "--force"}).exit_code, 0);
  EXPECT_EQ(run({"apply", p, c}).exit_code, 0);  // read as they were made: fine
  // The reverse: params in uT applied to counts read as uT.
  const std::string pu = file("pu.json").string();
  ASSERT_EQ(run({"calibrate", c, "--device", "mpu9250", "--method", "lab", "--out", pu}).exit_code, 0);
  const auto reverse = run({"apply", pu, c});
  EXPECT_EQ(reverse.exit_code, 1) << reverse.err;
  EXPECT_NE(reverse.err.find("the params and the file are not in the same units"), std::string::npos) << reverse.err;
  EXPECT_EQ(run({"apply", pu, c, "--device", "mpu9250"}).exit_code, 0);

  // Each of the two checks alone: readings of ~50 uT are on an ellipsoid of radius 50 uT about 0,
  // but a factor 7 from the training readings' mean length.
  writeFile(file("t.json"), R"({"format": "imucal.params/1", "mag": {"A": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    "b": [0, 0, 0], "radius": 50, "raw_norm": {"n": 800, "mean": 357, "std": 100, "min": 10, "max": 600}}})");
  const auto training = run({"apply", file("t.json").string(), s});
  EXPECT_EQ(training.exit_code, 1) << training.err;
  EXPECT_NE(training.err.find("have a mean length of"), std::string::npos) << training.err;
  EXPECT_NE(training.err.find("uT where the training readings of the params had 357 uT"), std::string::npos) << training.err;
  writeFile(file("e.json"), R"({"format": "imucal.params/1", "mag": {"A": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    "b": [0, 0, 0], "radius": 357}})");
  const auto shell = run({"apply", file("e.json").string(), s});
  EXPECT_EQ(shell.exit_code, 1) << shell.err;
  EXPECT_NE(shell.err.find("uT where the params' ellipsoid lies 357 to 357 uT from the origin"), std::string::npos)
      << shell.err;

  // A calibration whose stated unit is not imucal's.
  writeFile(file("q.json"), R"({"format": "imucal.params/1", "units": {"accel": "m/s^2"},
    "accel": {"A": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "b": [0, 0, 0], "radius": 9.80665}})");
  const auto unit = run({"apply", file("q.json").string(), s});
  EXPECT_EQ(unit.exit_code, 1);
  EXPECT_NE(unit.err.find("the accel calibration is in 'm/s^2', but imucal reads the samples in g"), std::string::npos)
      << unit.err;
}

TEST_F(CliApply, TheGyroCalibrationIsAppliedWithItsTemperatureModel) {
  // bias(T) = bias + slope (T - 20): at 24 C the bias is (2, 0, 0.5) deg/s (binary-exact numbers).
  writeFile(file("g.json"), R"({"format": "imucal.params/1",
    "gyro": {"bias": [1, -0.5, 0.25], "scale": [2, 1, 0.5],
             "temperature": {"ref_c": 20, "slope": [0.25, 0.125, 0.0625]}}})");
  writeFile(file("g.csv"), "gx,gy,gz,temp\n4,0,1.5,24\n6,0,0.5,24\n");
  const std::string out = file("o.csv").string();
  const Json a = runJson({"apply", file("g.json").string(), file("g.csv").string(), "--json", "--out", out});
  // (4 - 2)/2 = 1, (0 - 0)/1 = 0, (1.5 - 0.5)/0.5 = 2: |.| = sqrt(5); then (2, 0, 0): 2.
  EXPECT_NEAR(a["gyro"]["after"]["min"].get<double>(), 2.0, 1e-12);
  EXPECT_NEAR(a["gyro"]["after"]["max"].get<double>(), std::sqrt(5.0), 1e-12);
  EXPECT_EQ(a["gyro"]["corrected_unit"], "deg/s");
  const std::string text = readFile(out);
  EXPECT_EQ(text.substr(0, text.find('\n')), "gx,gy,gz,temp");
  EXPECT_NE(text.find("\n1,0,2,24\n2,0,0,24"), std::string::npos) << text;
}

TEST_F(CliApply, ErrorsNameTheFileAndTheSensor) {
  writeFile(file("a.csv"), "ax,ay,az\n1,0,0\n0,1,0\n0,0,1\n");
  writeFile(file("m.json"), R"({"format": "imucal.params/1",
    "mag": {"A": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "b": [0, 0, 0], "radius": 1}})");
  const auto none = run({"apply", file("m.json").string(), file("a.csv").string()});
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_NE(none.err.find(file("a.csv").string() + " has no mag columns"), std::string::npos) << none.err;
  EXPECT_NE(none.err.find("holds no accel calibration: accel is passed through uncorrected"), std::string::npos) << none.err;
  EXPECT_NE(none.err.find("have no sensor in common"), std::string::npos) << none.err;
  writeFile(file("bad.json"), R"({"format": "imucal.params/1", "accel": {"A": [1, 0, 0, 0, 1, 0, 0, 0, 1]}})");
  const auto bad = run({"apply", file("bad.json").string(), file("a.csv").string()});
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find(file("bad.json").string() + ": accel.A: 9 numbers in one row"), std::string::npos) << bad.err;
  const auto clash = run({"apply", file("m.json").string(), file("a.csv").string(), "--out", file("a.csv").string()});
  EXPECT_EQ(clash.exit_code, 2);
  EXPECT_NE(clash.err.find("is the same file as FILE"), std::string::npos) << clash.err;
  EXPECT_EQ(readFile(file("a.csv")), "ax,ay,az\n1,0,0\n0,1,0\n0,0,1\n");
  const auto help = run({"apply", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("imucal apply"), std::string::npos);
  EXPECT_NE(help.out.find("--units"), std::string::npos);
}

}  // namespace
