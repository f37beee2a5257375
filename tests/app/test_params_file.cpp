// The params reader of app/offline/params_file (imucal apply, calibrate --params), in process:
// what paramsJson and paramsEntryJson write reads back to the same doubles, and whatever the
// bytes, an error naming the file and the field, never an exception.
#include <gtest/gtest.h>

#include "calibrate.hpp"
#include "params_file.hpp"

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <optional>
#include <span>
#include <string>
#include <vector>
#include <unistd.h>

namespace imucal::app {
namespace {

namespace fs = std::filesystem;

const std::string kGood =
    R"({"format": "imucal.params/1", "writer": "imucal test",
        "units": {"accel": "g", "mag": "uT"},
        "accel": {"A": [[1.02, 0.01, 0], [0.01, 0.98, 0], [0, 0, 1]], "b": [0.01, -0.02, 0.03],
                  "radius": 1.0, "method": "lab", "samples": 1000, "residual_rms": 0.01},
        "mag": {"A": [[0.9, 0, 0], [0, 1.1, 0], [0, 0, 1]], "b": [10, 20, 30], "radius": 47.8,
                "method": "mle", "b_std": [0.1, 0.2, 0.3]},
        "gyro": {"bias": [0.5, -0.25, 0.125], "scale": [1, 1.01, 0.99], "state": "calibrated",
                 "temperature": {"ref_c": 21.5, "slope": [0.02, -0.01, 0.005]}}})";

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

void expectRefused(const std::string& text, const std::string& expect) {
  auto r = parseParams(text, "p.json");
  ASSERT_FALSE(r.ok()) << expect;
  EXPECT_NE(r.error().find(expect), std::string::npos) << r.error();
}

TEST(ParamsFile, AValidFileIsRead) {
  auto r = parseParams(kGood, "p.json");
  ASSERT_TRUE(r.ok()) << r.error();
  const ParamsFile& f = r.value();
  EXPECT_EQ(f.writer, "imucal test");
  ASSERT_TRUE(f.accel && f.mag && f.gyro);
  EXPECT_EQ(f.accel->cal.A(1, 0), 0.01);
  EXPECT_EQ(f.accel->cal.A(1, 1), 0.98);
  EXPECT_EQ(f.accel->cal.b(1), -0.02);
  EXPECT_EQ(f.accel->method, "lab");
  EXPECT_EQ(f.accel->unit, "g");
  EXPECT_EQ(f.accel->radius_unit, "g");
  EXPECT_EQ(f.accel->samples, std::size_t{1000});
  EXPECT_EQ(f.mag->cal.radius, 47.8);
  EXPECT_EQ(f.mag->radius_unit, "uT");  // no radius_unit, radius != 1: uT
  EXPECT_EQ(f.mag->cal.b_std(2), 0.3);
  EXPECT_EQ(f.gyro->cal.gyro_bias_dps(1), -0.25);
  EXPECT_EQ(f.gyro->cal.gyro_scale(2), 0.99);
  EXPECT_EQ(f.gyro->cal.gyro_temp_ref_c, 21.5);
  EXPECT_EQ(f.gyro->cal.gyro_temp_slope_dps_per_c(0), 0.02);
  EXPECT_EQ(f.gyro->unit, "deg/s");
  EXPECT_EQ(f.ellipsoid(Sensor::mag), &*f.mag);
  EXPECT_EQ(f.ellipsoid(Sensor::gyro), nullptr);
  // A magnetometer of radius 1 without radius_unit (calibrate without --field, imucal <= 0.2).
  auto one = parseParams(replaced(kGood, "\"radius\": 47.8", "\"radius\": 1"), "p.json");
  ASSERT_TRUE(one.ok()) << one.error();
  EXPECT_EQ(one.value().mag->radius_unit, "field units");
}

TEST(ParamsFile, WhatCalibrateWritesReadsBackToTheSameDoubles) {
  CalibrationReport report;
  SensorReport s;
  s.sensor = Sensor::mag;
  s.radius = 47.835;
  s.radius_unit = "uT";
  MethodResult m;
  m.method = EllipsoidMethod::mle;
  EllipsoidFit fit;
  fit.method = EllipsoidMethod::mle;
  fit.cal.A << 0.1 / 3.0, 1e-17, -2.0 / 7.0, 1e-17, std::sqrt(2.0), 0.0, -2.0 / 7.0, 0.0, 1.0 / 3.0;
  fit.cal.b = Vec3(-12.345678901234567, 1.0 / 3.0, 8.6e-5);
  fit.cal.radius = 47.835;
  fit.samples = 42;
  m.fit = fit;
  s.methods.push_back(m);
  report.sensors.push_back(s);
  const std::string text = dumpJson(paramsJson(report, {}), 2);
  auto r = parseParams(text, "p.json");
  ASSERT_TRUE(r.ok()) << r.error() << "\n" << text;
  ASSERT_TRUE(r.value().mag);
  EXPECT_FALSE(r.value().accel);
  EXPECT_EQ(r.value().mag->cal.A, fit.cal.A);  // bit for bit: apply reproduces calibrate exactly
  EXPECT_EQ(r.value().mag->cal.b, fit.cal.b);
  EXPECT_EQ(r.value().mag->cal.radius, 47.835);
  EXPECT_EQ(r.value().mag->radius_unit, "uT");
  EXPECT_EQ(r.value().mag->method, "mle");
  EXPECT_EQ(r.value().mag->samples, std::size_t{42});

  // paramsEntryJson (two-point --out) reads back too.
  SensorParams p = *r.value().mag;
  p.method = "two-point";
  p.radius_unit = "field units";
  Json doc = {{"format", "imucal.params/1"}, {"mag", paramsEntryJson(p)}};
  auto back = parseParams(dumpJson(doc), "q.json");
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(back.value().mag->cal.A, fit.cal.A);
  EXPECT_EQ(back.value().mag->method, "two-point");
  EXPECT_EQ(back.value().mag->radius_unit, "field units");
}

TEST(ParamsFile, HostileDocumentsAreRefusedNamingTheFileAndTheField) {
  expectRefused(replaced(kGood, "1.02", "1e999"), "p.json: accel.A[0][0]: 1e999 is beyond the range of a double (line 3, column 26)");
  expectRefused("{\"format\":\"imucal.params/1\",\"x\":" + std::string(100000, '[') + std::string(100000, ']') + "}",
                "nested deeper than 64 levels");
  expectRefused(replaced(kGood, "\"imucal.params/1\"", "5"), "p.json: not an imucal.params/1 file");
  expectRefused(replaced(kGood, "\"imucal.params/1\"", "\"imucal.calibration-report/1\""),
                "that is calibrate --json's report; calibrate --out writes the params");
  expectRefused("[1, 2]", "p.json: not an imucal.params/1 file");
  expectRefused(R"({"format": "imucal.params/1", "writer": "x"})", "p.json: holds no calibration");
  // A flat A[9] (the old echo --json shape) is named as such.
  expectRefused(replaced(kGood, "[[1.02, 0.01, 0], [0.01, 0.98, 0], [0, 0, 1]]", "[1.02, 0.01, 0, 0.01, 0.98, 0, 0, 0, 1]"),
                "p.json: accel.A: 9 numbers in one row; a params file has A as 3 rows of 3 numbers");
  expectRefused(replaced(kGood, "[0.01, 0.98, 0]", "[0.01, \"0.98\", 0]"), "p.json: accel.A row 1: element 1 is not a finite number");
  // Singular A: refused (it cannot be a calibration; apply would flatten the data).
  expectRefused(replaced(kGood, "[[0.9, 0, 0], [0, 1.1, 0], [0, 0, 1]]", "[[1, 2, 3], [2, 4, 6], [0, 0, 1]]"),
                "p.json: mag.A: singular (singular values");
  expectRefused(replaced(kGood, "[[0.9, 0, 0], [0, 1.1, 0], [0, 0, 1]]", "[[0, 0, 0], [0, 0, 0], [0, 0, 0]]"),
                "p.json: mag.A: singular");
  expectRefused(replaced(kGood, "\"b\": [10, 20, 30]", "\"c\": 1"), "p.json: mag: missing \"b\"");
  expectRefused(replaced(kGood, "\"radius\": 47.8", "\"radius\": -47.8"), "p.json: mag.radius: -47.8 is not > 0");
  expectRefused(replaced(kGood, "\"radius\": 47.8", "\"radius\": \"47.8uT\""), "p.json: mag.radius: not a finite number");
  expectRefused(replaced(kGood, "\"method\": \"lab\"", "\"method\": 3"), "p.json: accel.method: expected a string");
  expectRefused(replaced(kGood, "\"samples\": 1000", "\"samples\": -5"), "p.json: accel.samples: not a count");
  expectRefused(replaced(kGood, "\"mag\": {", "\"mag\": 7, \"m\": {"), "p.json: mag: expected an object");
  expectRefused(replaced(kGood, "\"units\": {\"accel\": \"g\", \"mag\": \"uT\"}", "\"units\": \"g\""),
                "p.json: units: expected an object");
  expectRefused(replaced(kGood, "\"scale\": [1, 1.01, 0.99]", "\"scale\": [1, 0, 0.99]"), "p.json: gyro.scale: element 1 is 0");
  expectRefused(replaced(kGood, "\"bias\": [0.5, -0.25, 0.125]", "\"bias\": [0.5, -0.25]"),
                "p.json: gyro.bias: expected an array of 3 numbers");
  expectRefused(replaced(kGood, "\"ref_c\": 21.5", "\"ref\": 21.5"), "p.json: gyro.temperature: missing \"ref_c\"");
  for (std::size_t cut : {std::size_t{0}, std::size_t{1}, kGood.size() / 2, kGood.size() - 1}) {
    expectRefused(kGood.substr(0, cut), "p.json: not valid JSON (truncated or corrupt?)");
  }
}

TEST(ParamsFile, AFileLargerThanTheBoundOrMissingIsRefusedNamingIt) {
  const fs::path dir = fs::temp_directory_path() / ("imucal_params_file_tests." + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path good = dir / "good.json";
  { std::ofstream(good.string()) << kGood; }
  auto r = readParamsFile(good);
  ASSERT_TRUE(r.ok()) << r.error();
  const fs::path big = dir / "big.json";
  { std::ofstream(big.string()) << kGood; }
  fs::resize_file(big, std::uintmax_t{5} << 20);
  r = readParamsFile(big);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), big.string() + ": 5.0 MiB is more than the 4.0 MiB such a file may have (not one of imucal's files?) (the params file)");
  r = readParamsFile(dir / "none.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find((dir / "none.json").string() + ": cannot open: No such file or directory"), std::string::npos)
      << r.error();
  fs::remove_all(dir);
}

TEST(SplitTrainValid, TheFirstFractionTrainsAndTheRestValidatesInTheFilesOrder) {
  std::vector<Sample> samples(10);
  for (std::size_t i = 0; i < samples.size(); ++i) samples[i].t_ns = static_cast<std::int64_t>(i);
  std::span<const Sample> train(samples);
  std::optional<std::span<const Sample>> valid;
  ASSERT_EQ(splitTrainValid(0.7, train, valid), "");
  ASSERT_EQ(train.size(), 7u);
  ASSERT_TRUE(valid.has_value());
  ASSERT_EQ(valid->size(), 3u);
  EXPECT_EQ(train.back().t_ns, 6);
  EXPECT_EQ(valid->front().t_ns, 7);
}

TEST(SplitTrainValid, APartOfFewerThanTwoSamplesIsAnErrorAndChangesNothing) {
  std::vector<Sample> samples(10);
  for (double f : {0.05, 0.95}) {
    std::span<const Sample> train(samples);
    std::optional<std::span<const Sample>> valid;
    const std::string why = splitTrainValid(f, train, valid);
    EXPECT_NE(why.find("both need 2 or more"), std::string::npos) << why;
    EXPECT_EQ(train.size(), 10u);
    EXPECT_FALSE(valid.has_value());
  }
}

TEST(AddGivenCalibrations, EveryFilesAccelAndMagAreAddedAndAnUnreadableFileIsTheError) {
  const fs::path dir = fs::temp_directory_path() / ("imucal_given_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path good = dir / "p.json";
  std::ofstream(good) << kGood;
  CalibrateSettings settings;
  ASSERT_EQ(addGivenCalibrations({good.string(), good.string()}, settings), "");
  ASSERT_EQ(settings.given.size(), 4u);  // accel and mag of each (the gyro is not a row)
  EXPECT_EQ(settings.given[0].label, "p.json (lab)");
  EXPECT_EQ(settings.given[1].label, "p.json (mle)");
  EXPECT_DOUBLE_EQ(settings.given[1].cal.radius, 47.8);
  const std::string why = addGivenCalibrations({(dir / "missing.json").string()}, settings);
  EXPECT_NE(why.find("missing.json"), std::string::npos) << why;
  EXPECT_EQ(settings.given.size(), 4u);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace imucal::app
