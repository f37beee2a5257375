// The gyro entry of the params and report JSON (app/offline/calibrate.cpp) with the temperature
// model (issue 18, item 5): its fields are there, with the values given, only when there is a model.
#include <gtest/gtest.h>

#include "calibrate.hpp"

#include <string>

namespace imucal::app {
namespace {

CalibrationReport gyroReport(bool with_model) {
  CalibrationReport r;
  GyroReport g;
  g.estimate.initialised = true;
  g.estimate.bias_dps = Vec3(0.5, -0.25, 0.125);
  g.verdict.state = OnlineState::calibrated;
  if (with_model) {
    GyroTemperatureEstimate t;
    t.referenced = true;
    t.ref_c = 21.5;
    t.slope_dps_per_c = Vec3(0.02, -0.01, 0.005);
    t.slope_std_dps_per_c = Vec3(0.001, 0.002, 0.003);
    t.temp_min_c = 21.0;
    t.temp_max_c = 38.25;
    g.temperature = t;
    g.temperature_counters.still_pairs = 7;
    g.temperature_counters.filter_pairs = 3;
    g.temperature_counters.applied = 9;
    g.temperature_counters.rejected_gate = 1;
  }
  r.gyro = g;
  return r;
}

TEST(ParamsJson, GyroTemperatureModelIsWrittenWithItsStd) {
  const Json j = paramsJson(gyroReport(true), {});
  ASSERT_TRUE(j.contains("gyro"));
  const Json& t = j.at("gyro").at("temperature");
  EXPECT_EQ(t.at("ref_c"), 21.5);
  EXPECT_EQ(t.at("slope"), Json::array({0.02, -0.01, 0.005}));
  EXPECT_EQ(t.at("slope_std"), Json::array({0.001, 0.002, 0.003}));
  EXPECT_EQ(t.at("range_c"), Json::array({21.0, 38.25}));
  EXPECT_EQ(t.at("pairs").at("still"), 7);
  EXPECT_EQ(t.at("pairs").at("filter"), 3);
  EXPECT_EQ(t.at("pairs").at("rejected"), 1);
  EXPECT_NE(j.at("gyro").at("model").get<std::string>().find("slope"), std::string::npos);
  EXPECT_EQ(j.at("gyro").at("bias"), Json::array({0.5, -0.25, 0.125}));
  EXPECT_TRUE(reportJson(gyroReport(true)).at("gyro").contains("temperature"));
}

TEST(ParamsJson, NoTemperatureBlockWithoutAModel) {
  const Json j = paramsJson(gyroReport(false), {});
  ASSERT_TRUE(j.contains("gyro"));
  EXPECT_FALSE(j.at("gyro").contains("temperature"));
  EXPECT_EQ(j.at("gyro").at("model").get<std::string>().find("slope"), std::string::npos);
}

}  // namespace
}  // namespace imucal::app
