// Issue 20, item 1: `imucal apply PARAMS FILE` (app/cmd_apply.cpp) and `imucal two-point --out`
// (app/cmd_two_point.cpp), end to end on the built executable. Real recordings:
// ../shared/data/real (README there); those tests skip where it is absent.
#include <gtest/gtest.h>

#include <imucal/hardware/sample_csv.hpp>

#include <nlohmann/json.hpp>

#include <cctype>
#include <cmath>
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
  EXPECT_NE(bad.err.find("mag: the readings of " + c + " corrected by the params have a median length of"), std::string::npos) << bad.err;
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

  // A calibration whose radius the readings are not corrected to (here 7x the field).
  writeFile(file("e.json"), R"({"format": "imucal.params/1", "mag": {"A": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    "b": [0, 0, 0], "radius": 357}})");
  const auto shell = run({"apply", file("e.json").string(), s});
  EXPECT_EQ(shell.exit_code, 1) << shell.err;
  EXPECT_NE(shell.err.find("corrected by the params have a median length of"), std::string::npos) << shell.err;
  EXPECT_NE(shell.err.find("uT where the params' radius is 357 uT"), std::string::npos) << shell.err;
  // A static capture of a sensor with a large bias (|b| > radius) is its own units: applied. The
  // mean length of its readings (about 10 uT here) is far from a tumble's (60 uT), which no longer
  // matters.
  writeFile(file("big_bias.json"), R"({"format": "imucal.params/1", "mag": {"A": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    "b": [40, 5, -3], "radius": 47.8, "raw_norm": {"n": 800, "mean": 59.66, "std": 20, "min": 5, "max": 95}}})");
  writeFile(file("static.csv"), "mx,my,mz\n" + std::string("-7.8,5,-3\n-7.7,5.1,-3\n-7.9,4.9,-3.1\n"));
  const auto still = run({"apply", file("big_bias.json").string(), file("static.csv").string()});
  EXPECT_EQ(still.exit_code, 0) << still.err;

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

namespace {

class CliTwoPointOut : public imucal::test::CliTest {
 protected:
  Json runJson(const std::vector<std::string>& args) { return runJsonAs<Json>(args); }
  Json readJson(const fs::path& p) { return Json::parse(readFile(p)); }
};

// A sensor read m_j = scale_j u_j + offset_j (no cross-coupling): its six captures (axis j up,
// then down, 200 rows with seeded noise) and a tumble of exact unit vectors through the same model.
struct AxisModel {
  double offset[3] = {0.03, -0.02, 0.05};
  double scale[3] = {1.02, 0.97, 1.01};
};

void writeCaptures(const fs::path& dir, const AxisModel& m) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 0.003);
  const char* names[3] = {"x", "y", "z"};
  for (int j = 0; j < 3; ++j) {
    for (int sign : {1, -1}) {
      std::ostringstream os;
      os.precision(17);
      os << "ax,ay,az\n";
      for (int k = 0; k < 200; ++k) {
        double v[3];
        for (int i = 0; i < 3; ++i) v[i] = m.scale[i] * (i == j ? sign : 0) + m.offset[i] + n(rng);
        os << v[0] << ',' << v[1] << ',' << v[2] << '\n';
      }
      writeFile(dir / (std::string(names[j]) + (sign > 0 ? "_up.csv" : "_down.csv")), os.str());
    }
  }
}

std::vector<std::string> threeAxes(const fs::path& dir) {
  std::vector<std::string> args;
  for (const char* a : {"x", "y", "z"}) {
    args.push_back(std::string("--") + a);
    args.push_back((dir / (std::string(a) + "_up.csv")).string() + "," + (dir / (std::string(a) + "_down.csv")).string());
  }
  return args;
}

TEST_F(CliTwoPointOut, ThreeAxesInOneCommandWriteADiagonalCalibrationThatApplyUses) {
  const AxisModel model;
  writeCaptures(dir_, model);
  std::vector<std::string> args{"two-point", "--out", file("p.json").string(), "--json"};
  for (const std::string& s : threeAxes(dir_)) args.push_back(s);
  const Json j = runJson(args);
  ASSERT_TRUE(j.contains("axes")) << j.dump(2);
  EXPECT_EQ(j["complete"], true);
  const Json p = readJson(file("p.json"));
  ASSERT_TRUE(p.contains("accel")) << p.dump(2);
  EXPECT_EQ(p["accel"]["method"], "two-point");
  EXPECT_EQ(p["accel"]["radius"], 1.0);
  EXPECT_EQ(p["accel"]["radius_unit"], "g");
  for (int i = 0; i < 3; ++i) {
    const Json& axis = j["axes"][std::string(1, static_cast<char>('x' + i))];
    // The params are the estimator's offsets and scales: A = diag(1/scale), b = offset.
    EXPECT_EQ(p["accel"]["b"][i].get<double>(), axis["offset"].get<double>());
    EXPECT_EQ(p["accel"]["A"][i][i].get<double>(), 1.0 / axis["scale"].get<double>());
    for (int k = 0; k < 3; ++k) {
      if (k != i) {
        EXPECT_EQ(p["accel"]["A"][i][k].get<double>(), 0.0);
      }
    }
    // 200 + 200 rows of noise 0.003 g: 4 standard errors are 0.0006 g.
    EXPECT_NEAR(axis["offset"].get<double>(), model.offset[i], 6e-4);
    EXPECT_NEAR(axis["scale"].get<double>(), model.scale[i], 6e-4);
  }
  // A noise-free tumble through the model (directions from a seeded generator), corrected with
  // the exact parameters, would have |.| = 1; with the estimated ones within their error.
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n(0.0, 1.0);
  std::ostringstream os;
  os.precision(17);
  os << "ax,ay,az\n";
  for (int k = 0; k < 500; ++k) {
    double u[3] = {n(rng), n(rng), n(rng)};
    const double len = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (int i = 0; i < 3; ++i) os << (i ? "," : "") << model.scale[i] * u[i] / len + model.offset[i];
    os << '\n';
  }
  writeFile(file("tumble.csv"), os.str());
  const Json a = runJson({"apply", file("p.json").string(), file("tumble.csv").string(), "--json"});
  EXPECT_EQ(a["accel"]["method"], "two-point");
  EXPECT_NEAR(a["accel"]["after"]["mean"].get<double>(), 1.0, 1.5e-3);
  EXPECT_LT(a["accel"]["after"]["std"].get<double>(), 1e-3);
  EXPECT_GT(a["accel"]["before"]["std"].get<double>(), 0.02);
}

TEST_F(CliTwoPointOut, AMagnetometerMadeAgainstAComponentHasTheFieldsMagnitudeAsItsRadius) {
  // Each axis captured along and against the field's down component: (m - offset)/scale has the
  // length of the whole field, so the params' radius is |B| (it was the component, 15 % short).
  const double ned[3] = {22.8257, 5.3939, 41.6909};  // uT, the lab's Santa Cruz field
  const double field = std::sqrt(ned[0] * ned[0] + ned[1] * ned[1] + ned[2] * ned[2]);
  const double offset[3] = {10.0, -5.0, 20.0}, scale[3] = {1.02, 0.97, 1.01};
  std::mt19937_64 rng(8);
  std::normal_distribution<double> n(0.0, 0.1);
  for (int j = 0; j < 3; ++j) {
    for (int sign : {1, -1}) {
      std::ostringstream os;
      os.precision(17);
      os << "mx,my,mz\n";
      for (int k = 0; k < 200; ++k) {
        for (int i = 0; i < 3; ++i) os << (i ? "," : "") << scale[i] * (i == j ? sign * ned[2] : 0.0) + offset[i] + n(rng);
        os << '\n';
      }
      writeFile(file(std::string(1, static_cast<char>('x' + j)) + (sign > 0 ? "_up.csv" : "_down.csv")), os.str());
    }
  }
  std::vector<std::string> args{"two-point", "--sensor", "mag", "--field-ned", "22.8257,5.3939,41.6909uT",
                                "--component", "down", "--out", file("p.json").string()};
  for (const std::string& a : threeAxes(dir_)) args.push_back(a);
  const auto r = run(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json p = readJson(file("p.json"));
  EXPECT_NEAR(p["mag"]["radius"].get<double>(), field, 1e-9 * field);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(p["mag"]["b"][i].get<double>(), offset[i], 0.05) << i;
  // With the component alone (--reference) the magnitude is unknown: the radius is the reference, said so.
  std::vector<std::string> bare{"two-point", "--sensor", "mag", "--reference", "41.6909uT", "--out",
                                file("q.json").string()};
  for (const std::string& a : threeAxes(dir_)) bare.push_back(a);
  const auto q = run(bare);
  ASSERT_EQ(q.exit_code, 0) << q.err;
  EXPECT_NEAR(readJson(file("q.json"))["mag"]["radius"].get<double>(), 41.6909, 1e-9);
  EXPECT_NE(q.err.find("right when each axis was captured along the whole field"), std::string::npos) << q.err;
  // Swapped captures of one axis give a negative scale: no params file that mirrors the axis.
  std::vector<std::string> swapped{"two-point", "--sensor", "mag", "--reference", "41.6909uT", "--out",
                                   file("s.json").string(), "--x", file("x_down.csv").string() + "," + file("x_up.csv").string(),
                                   "--y", file("y_up.csv").string() + "," + file("y_down.csv").string(),
                                   "--z", file("z_up.csv").string() + "," + file("z_down.csv").string()};
  const auto w = run(swapped);
  EXPECT_NE(w.exit_code, 0);
  EXPECT_NE(w.err.find("is not positive (UP reads below DOWN: swapped captures?)"), std::string::npos) << w.err;
  EXPECT_FALSE(fs::exists(file("s.json")));
}

TEST_F(CliTwoPointOut, MergeAddsAnAxisAtATimeAndKeepsTheFilesOtherCalibrations) {
  writeCaptures(dir_, AxisModel{});
  std::vector<std::string> all{"two-point", "--out", file("all.json").string()};
  for (const std::string& s : threeAxes(dir_)) all.push_back(s);
  ASSERT_EQ(run(all).exit_code, 0);
  // Start from a calibrate params file with a magnetometer: it is kept.
  const std::string sim = file("s.csv").string();
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "600", "--seed", "23", "--out", sim}).exit_code, 0);
  ASSERT_EQ(run({"calibrate", sim, "--sensor", "mag", "--method", "mle", "--out", file("p.json").string()}).exit_code, 0);
  const Json mag_before = readJson(file("p.json"))["mag"];
  const auto x = run({"two-point", file("x_up.csv").string(), file("x_down.csv").string(), "--axis", "x", "--merge",
                      file("p.json").string()});
  EXPECT_EQ(x.exit_code, 0) << x.err;
  EXPECT_NE(x.err.find("accel has the axes x of x, y, z: its calibration (A, b) is written once all three are there"),
            std::string::npos)
      << x.err;
  EXPECT_FALSE(readJson(file("p.json")).contains("accel"));
  ASSERT_EQ(run({"two-point", "--y", file("y_up.csv").string() + "," + file("y_down.csv").string(), "--merge",
                 file("p.json").string()})
                .exit_code,
            0);
  // --out with --merge: the merged file goes to --out, --merge's is left as it was.
  const std::string before_z = readFile(file("p.json"));
  ASSERT_EQ(run({"two-point", "--z", file("z_up.csv").string() + "," + file("z_down.csv").string(), "--merge",
                 file("p.json").string(), "--out", file("q.json").string()})
                .exit_code,
            0);
  EXPECT_EQ(readFile(file("p.json")), before_z);
  const Json q = readJson(file("q.json"));
  const Json one = readJson(file("all.json"));
  EXPECT_EQ(q["accel"]["A"], one["accel"]["A"]);
  EXPECT_EQ(q["accel"]["b"], one["accel"]["b"]);
  EXPECT_EQ(q["mag"], mag_before);
  EXPECT_EQ(q["format"], "imucal.params/1");
  // Replacing an axis is said.
  const auto again = run({"two-point", file("x_up.csv").string(), file("x_down.csv").string(), "--merge",
                          file("q.json").string()});
  EXPECT_EQ(again.exit_code, 0);
  EXPECT_NE(again.err.find("replacing the accel x axis it had"), std::string::npos) << again.err;
}

TEST_F(CliTwoPointOut, UsageErrorsSayWhatToGive) {
  writeCaptures(dir_, AxisModel{});
  const std::string up = file("x_up.csv").string();
  const std::string down = file("x_down.csv").string();
  const auto both = run({"two-point", up, down, "--y", up + "," + down});
  EXPECT_EQ(both.exit_code, 2);
  EXPECT_NE(both.err.find("either UP DOWN (with --axis) or --x/--y/--z UP,DOWN, not both"), std::string::npos) << both.err;
  const auto none = run({"two-point"});
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_NE(none.err.find("give the captures"), std::string::npos) << none.err;
  const auto axis = run({"two-point", "--axis", "y", "--x", up + "," + down});
  EXPECT_EQ(axis.exit_code, 2);
  EXPECT_NE(axis.err.find("--axis goes with UP DOWN"), std::string::npos) << axis.err;
  const auto clash = run({"two-point", up, down, "--out", up});
  EXPECT_EQ(clash.exit_code, 2);
  EXPECT_NE(clash.err.find("is the same file as UP"), std::string::npos) << clash.err;
  writeFile(file("not.json"), R"({"format": "imucal.truth/1"})");
  const auto merge = run({"two-point", up, down, "--merge", file("not.json").string()});
  EXPECT_EQ(merge.exit_code, 1);
  EXPECT_NE(merge.err.find("not an imucal.params/1 file (--merge adds to a params file)"), std::string::npos) << merge.err;
}

/// A one-column capture of ICM-20948 counts (a PuTTY banner, blank lines, one integer a line), in g.
std::vector<double> oneColumnCounts(const fs::path& p) {
  std::ifstream in(p);
  std::vector<double> v;
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || !(std::isdigit(static_cast<unsigned char>(line[0])) || line[0] == '-')) continue;
    v.push_back(std::stod(line) / 16384.0);  // +-2 g: 16384 LSB/g
  }
  return v;
}

// Acceptance (issue 20): the two-point params of the Part 4 captures applied to the tumble give
// the naive row the lab asks for (Part 8: "calibrate your sensor reading using the null shifts
// and scale factors you got from Part 4"). The lab's own files: icm20948-jsantiago-2021, the only
// recording set with the six accel captures and a tumble of the same sensor (the xzhou captures
// were never committed; README there).
TEST_F(CliTwoPointOut, PartFourCapturesAppliedToTheTumbleGiveTheLabsNaiveRow) {
  const std::string dir = "icm20948-jsantiago-2021/";
  IMUCAL_REAL_DATA_OR_SKIP(tumble, dir + "Lab3_part8_tumble1.csv");
  std::vector<std::string> args{"two-point", "--device", "icm20948", "--columns", "ax", "--out", file("p.json").string()};
  double offset[3], scale[3];
  const char* names[3] = {"X", "Y", "Z"};
  for (int j = 0; j < 3; ++j) {
    IMUCAL_REAL_DATA_OR_SKIP(up, dir + "Lab3_part4_a_" + names[j] + "_o+.csv");
    IMUCAL_REAL_DATA_OR_SKIP(down, dir + "Lab3_part4_a_" + names[j] + "_o-.csv");
    args.push_back(std::string("--") + static_cast<char>('x' + j));
    args.push_back(up.string() + "," + down.string());
    // The lab's formula from the capture means: offset = (up + down)/2, scale = (up - down)/2.
    auto mean = [](const std::vector<double>& v) {
      double s = 0.0;
      for (double x : v) s += x;
      return s / static_cast<double>(v.size());
    };
    const std::vector<double> u = oneColumnCounts(up);
    const std::vector<double> d = oneColumnCounts(down);
    ASSERT_EQ(u.size(), 1000U);
    ASSERT_EQ(d.size(), 1000U);
    offset[j] = (mean(u) + mean(d)) / 2.0;
    scale[j] = (mean(u) - mean(d)) / 2.0;
  }
  ASSERT_EQ(run(args).exit_code, 0);
  const Json a = runJson({"apply", file("p.json").string(), tumble.string(), "--device", "icm20948", "--columns",
                          "ax,ay,az,_,mx,my,mz", "--json"});
  // The tumble by hand: ax,ay,az, ,mx,my,mz counts after a banner; a row with an accel count on
  // the int16 rails (+-2 g) is dropped as the reader drops it.
  std::ifstream in(tumble);
  std::vector<double> before, after;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || !(std::isdigit(static_cast<unsigned char>(line[0])) || line[0] == '-')) continue;
    std::stringstream ss(line);
    std::string cell;
    double c[3];
    bool rail = false;
    for (int i = 0; i < 3 && std::getline(ss, cell, ','); ++i) {
      c[i] = std::stod(cell);
      rail = rail || c[i] >= 32767 || c[i] <= -32768;
    }
    if (rail) continue;
    double b2 = 0.0, a2 = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double g = c[i] / 16384.0;
      b2 += g * g;
      const double k = (g - offset[i]) / scale[i];
      a2 += k * k;
    }
    before.push_back(std::sqrt(b2));
    after.push_back(std::sqrt(a2));
  }
  auto stats = [](const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += x;
    const double m = s / static_cast<double>(v.size());
    double q = 0.0;
    for (double x : v) q += (x - m) * (x - m);
    return std::pair{m, std::sqrt(q / static_cast<double>(v.size() - 1))};
  };
  ASSERT_EQ(after.size(), 51819U);  // 51884 rows, 65 saturated (README)
  EXPECT_EQ(a["accel"]["after"]["n"], 51819);
  const auto [bm, bs] = stats(before);
  const auto [am, as] = stats(after);
  EXPECT_LE(relative(a["accel"]["before"]["mean"].get<double>(), bm), 1e-12);
  EXPECT_LE(relative(a["accel"]["before"]["std"].get<double>(), bs), 1e-10);
  EXPECT_LE(relative(a["accel"]["after"]["mean"].get<double>(), am), 1e-12);
  EXPECT_LE(relative(a["accel"]["after"]["std"].get<double>(), as), 1e-10);
  // The numbers (2026-12-21): before 1.027425 / 0.162076 g, after 1.024230 / 0.161487 g.
  EXPECT_NEAR(am, 1.024230, 5e-6);
  EXPECT_NEAR(as, 0.161487, 5e-6);
}

}  // namespace

namespace {

TEST_F(CliTwoPointOut, AnIncompleteTwoPointFileIsRefusedByApplySayingWhy) {
  writeCaptures(dir_, AxisModel{});
  ASSERT_EQ(run({"two-point", "--x", file("x_up.csv").string() + "," + file("x_down.csv").string(), "--out",
                 file("x.json").string()})
                .exit_code,
            0);
  const auto r = run({"apply", file("x.json").string(), file("x_up.csv").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("holds no calibration (no accel, mag or gyro): its two-point axes are not all there yet"),
            std::string::npos)
      << r.err;
}

}  // namespace
