// The gyro bias over temperature in the service (issue 18, item 5): the accepted gyro params
// carry the model and correct a sample at any temperature of the ramp; the state file keeps the
// model (an exact round trip) and loads files written before it.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/units.hpp>
#include <imucal/simulation/scenario.hpp>

#include <string>
#include <utility>

#include <imucal/service/service.hpp>
#include <imucal/service/state_file.hpp>

namespace imucal::service {
namespace {

class LastParams final : public ServiceSink {
 public:
  void onParams(const ParamsUpdate& p) override { last[index(p.kind)] = *p.accepted; }
  void onStatus(const StatusUpdate& /*s*/) override {}
  void onCorrected(std::string_view /*sensor_id*/, const CorrectedSample& /*c*/) override {}
  std::array<Accepted, 3> last;
};

/// The document with the checksum the reader computes for its content (as in test_service.cpp).
nlohmann::json withContentChecksum(nlohmann::json doc) {
  doc["checksum"] = "fnv1a64:0000000000000000";
  const auto mismatch = decodeState(doc.dump(), "s.json");
  if (mismatch.ok()) return doc;
  const std::string& msg = mismatch.error();
  const std::size_t from = msg.find("content ");
  if (from == std::string::npos) return doc;
  doc["checksum"] = msg.substr(from + 8, msg.find(')', from + 8) - from - 8);
  return doc;
}

struct Ramp {
  sim::ScenarioOptions options;
  sim::GyroTruth gyro;
};

/// The temperature ramp case (10-minute ramp) through a service; returns the truth.
Ramp runRamp(Service& svc, std::uint64_t seed) {
  Ramp r{sim::temperatureRampScenario(600.0), {}};
  r.options.base.seed = seed;
  auto gen = sim::ScenarioGenerator::create(r.options);
  EXPECT_TRUE(gen.ok());
  sim::ScenarioGenerator g = std::move(gen).value();
  r.gyro = g.gyro();
  while (!g.done()) svc.update("imu0", g.next().sample);
  return r;
}

TEST(ServiceTemperature, AcceptedGyroParamsCorrectEveryTemperatureOfTheRamp) {
  LastParams sink;
  Service svc(ServiceOptions{}, sink);
  const Ramp r = runRamp(svc, 5);
  const Accepted& a = sink.last[index(Sensor::gyro)];
  ASSERT_TRUE(a.valid);
  const Calibration& c = a.est.cal;
  EXPECT_NEAR(c.gyro_temp_ref_c, 20.0, 1.0);
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(c.gyro_temp_slope_std_dps_per_c(i), 0.0);
    EXPECT_NEAR(c.gyro_temp_slope_dps_per_c(i), 0.02, 4.0 * c.gyro_temp_slope_std_dps_per_c(i));
  }
  // A still device at 20 °C and at 40 °C: the corrected rate is zero within 0.01 deg/s. Without
  // the temperature terms (the bias alone) one end would be off by about 0.2 deg/s.
  Correction k;
  k.cal[index(Sensor::gyro)] = &c;
  for (double T : {20.0, 30.0, 40.0}) {
    Sample s;
    s.gyro_dps = r.gyro.bias_dps + r.options.gyro.bias_tempco_dps_per_c * (T - 20.0);
    s.temp_c = T;
    s.set(Channel::gyro);
    s.set(Channel::temp);
    const CorrectedSample out = correct(s, k);
    EXPECT_LT((out.gyro_rad_s / kDegToRad).cwiseAbs().maxCoeff(), 0.01) << "at " << T << " °C";
  }
}

TEST(ServiceTemperature, StateKeepsTheModelExactlyAndLoadsFilesWithoutIt) {
  LastParams sink;
  Service svc(ServiceOptions{}, sink);
  (void)runRamp(svc, 6);
  const ServiceState st = svc.saveState();
  ASSERT_TRUE(st.sensors.at(0).gyro_temp.has_value());
  EXPECT_TRUE(st.sensors.at(0).gyro_temp->referenced);
  const std::string text = encodeState(st).value();
  auto dec = decodeState(text, "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  EXPECT_EQ(encodeState(dec.value()).value(), text);
  const GyroTemperatureState& t = *dec.value().sensors.at(0).gyro_temp;
  EXPECT_EQ(t.x, st.sensors.at(0).gyro_temp->x);
  EXPECT_EQ(t.P, st.sensors.at(0).gyro_temp->P);
  EXPECT_EQ(t.counters, st.sensors.at(0).gyro_temp->counters);
  EXPECT_EQ(dec.value().sensors.at(0).accepted[index(Sensor::gyro)].est.cal,
            st.sensors.at(0).accepted[index(Sensor::gyro)].est.cal);
  Service resumed(ServiceOptions{}, sink);
  ASSERT_FALSE(resumed.restore(dec.value()).has_value());
  ASSERT_TRUE(resumed.pipeline("imu0")->run().gyro_temp.has_value());
  EXPECT_EQ(resumed.pipeline("imu0")->run().gyro_temp->saveState().x, t.x);

  // A broken model is refused with its place.
  nlohmann::json bad = nlohmann::json::parse(text);
  bad["sensors"][0]["estimator"]["gyro_temp"]["P"][1] = 5.0;  // P(1, 0) ≠ P(0, 1)
  auto r = decodeState(withContentChecksum(bad).dump(), "s.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("gyro_temp"), std::string::npos) << r.error();
  EXPECT_NE(r.error().find("symmetric"), std::string::npos) << r.error();

  // A file written before issue 18: no model, no temperature fields in the calibrations.
  nlohmann::json older = nlohmann::json::parse(text);
  for (auto& sensor : older["sensors"]) {
    ASSERT_EQ(sensor["estimator"].erase("gyro_temp"), 1U);
    for (auto& kind : sensor["accepted"]) {
      auto& e = kind["estimate"];
      ASSERT_EQ(e.erase("gyro_temp_ref_c") + e.erase("gyro_temp_slope_dps_per_c") +
                    e.erase("gyro_temp_slope_std_dps_per_c"),
                3U);
    }
  }
  dec = decodeState(withContentChecksum(older).dump(), "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  EXPECT_FALSE(dec.value().sensors.at(0).gyro_temp.has_value());
  EXPECT_EQ(dec.value().sensors.at(0).accepted[index(Sensor::gyro)].est.cal.gyro_temp_slope_dps_per_c, Vec3::Zero());
  Service old_file(ServiceOptions{}, sink);
  EXPECT_FALSE(old_file.restore(dec.value()).has_value());
}

}  // namespace
}  // namespace imucal::service
