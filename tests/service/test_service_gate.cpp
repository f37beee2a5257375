// The service's input gate (issue 17; service/src/service.cpp, docs/service.md "Limits and bad
// input"), in process: the sensor id rule and its escaping, bad ids dropped, counted and told
// once each, the full scale per kind, stamps at the int64 limits, the sensor cap and the idle
// expiry on an injected clock, what the state file keeps, and the memory bound of a flood of ids.
#include <gtest/gtest.h>

#include <imucal/simulation/scenario.hpp>

#include <cstdio>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include <imucal/service/service.hpp>
#include <imucal/service/text.hpp>
#include <imucal/service/state_file.hpp>

#include "scenario_steps.hpp"

namespace imucal::service {
namespace {

/// A plausible 9-DOF sample at t [ns] (the values do not matter here, only that the gate keeps them).
Sample plain(std::int64_t t_ns) {
  Sample s;
  s.t_ns = t_ns;
  s.accel_g = Vec3(0.0, 0.0, 1.0);
  s.gyro_dps = Vec3(0.1, -0.2, 0.3);
  s.mag_uT = Vec3(20.0, 5.0, -40.0);
  s.present = static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel) |
              static_cast<std::uint8_t>(Channel::gyro) | static_cast<std::uint8_t>(Channel::mag);
  return s;
}

/// The state round trip every test ends with: what is saved loads again and restores.
void expectStateReloads(const Service& svc, const ServiceOptions& o) {
  const ServiceState st = svc.saveState();
  const auto encoded = encodeState(st);
  ASSERT_TRUE(encoded.ok()) << encoded.error();
  const auto decoded = decodeState(encoded.value(), "s.json");
  ASSERT_TRUE(decoded.ok()) << decoded.error();
  NullSink sink;
  Service again(o, sink);
  const auto why = again.restore(decoded.value());
  EXPECT_FALSE(why.has_value()) << why.value_or("");
  EXPECT_EQ(again.sensors(), st.sensors.size());
}

TEST(SensorId, OneToSixtyThreeBytesOfUtf8WithoutControlCharacters) {
  for (const std::string& good : {std::string("imu0"), std::string("capteur-\xc3\xa9"), std::string(63, 'x'),
                                  std::string("\xf0\x9f\x9b\xb0 sat"), std::string("a b/c:d")}) {
    EXPECT_FALSE(checkSensorId(good).has_value()) << good;
  }
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"", "empty"},
      {std::string(64, 'x'), "64 bytes"},
      {"ba\xff", "not valid UTF-8 (byte 3)"},
      {"\xc0\xaf", "not valid UTF-8"},          // overlong '/'
      {"\xed\xa0\x80", "not valid UTF-8"},      // a surrogate
      {"\xf4\x90\x80\x80", "not valid UTF-8"},  // beyond U+10FFFF
      {"\xe2\x82", "not valid UTF-8"},          // truncated
      {"a\x1b[2J", "control character (byte 2)"},
      {std::string("a\0b", 3), "control character"},
      {"a\x7f", "control character"},
      {"a\xc2\x85", "control character"},  // C1 (NEL)
  };
  for (const auto& [id, why] : bad) {
    const auto got = checkSensorId(id);
    ASSERT_TRUE(got.has_value()) << terminalSafe(id);
    EXPECT_NE(got->find(why), std::string::npos) << *got;
    EXPECT_NE(got->find("1..63 bytes"), std::string::npos) << *got;  // the rule is said
    for (char c : *got) EXPECT_TRUE(static_cast<unsigned char>(c) >= 0x20 && c != 0x7f) << terminalSafe(*got);
  }
  EXPECT_EQ(terminalSafe("a\x1b[2J\xff\\z\xc3\xa9"), "a\\x1b[2J\\xff\\z\xc3\xa9");
  EXPECT_EQ(terminalSafe(std::string("\0\xc2\x85", 3)), "\\x00\\xc2\\x85");
}

TEST(ServiceGate, BadIdsAreDroppedCountedAndToldOnceEachWithoutReachingTheTerminal) {
  ServiceOptions o;
  std::vector<std::string> told;
  o.on_notice = [&told](const std::string& s) { told.push_back(s); };
  NullSink sink;
  Service svc(o, sink);
  const std::vector<std::string> bad = {"", "ba\xff", "a\x1b[2Jb", std::string(64, 'y')};
  std::int64_t t = 0;
  for (int rep = 0; rep < 100; ++rep) {
    for (const std::string& id : bad) svc.update(id, plain(t));
    svc.update("imu0", plain(t));
    t += 10'000'000;
  }
  EXPECT_EQ(svc.sensors(), 1U);
  EXPECT_EQ(svc.drops().bad_id, 400U);
  EXPECT_EQ(svc.dropped(), 400U);
  ASSERT_EQ(told.size(), bad.size());  // once per id, not per sample
  for (const std::string& line : told) {
    for (char c : line) EXPECT_TRUE(static_cast<unsigned char>(c) >= 0x20 && c != 0x7f) << terminalSafe(line);
  }
  EXPECT_NE(told[1].find("'ba\\xff'"), std::string::npos) << told[1];
  EXPECT_NE(told[2].find("'a\\x1b[2Jb'"), std::string::npos) << told[2];
  // Many distinct bad ids: counted, told at most kReportedIds times in all.
  for (int i = 0; i < 100; ++i) svc.update("bad\x01" + std::to_string(i), plain(t));
  EXPECT_EQ(svc.drops().bad_id, 500U);
  EXPECT_EQ(told.size(), Service::kReportedIds);
  EXPECT_NE(told.back().find("further bad ids are counted"), std::string::npos) << told.back();
  expectStateReloads(svc, o);
}

TEST(ServiceGate, TheFullScaleIsPerKindAndConfigurable) {
  EXPECT_EQ(ServiceOptions{}.full_scale, (FullScale{16.0, 2000.0, 4900.0}));
  // Beyond the default full scale by a little: left out and counted; inside a wider one: kept.
  for (const bool wide : {false, true}) {
    ServiceOptions o;
    if (wide) o.full_scale = {32.0, 4000.0, 10000.0};
    NullSink sink;
    Service svc(o, sink);
    std::int64_t t = 0;
    for (const auto& edit : std::vector<void (*)(Sample&)>{
             [](Sample& s) { s.accel_g(0) = 16.5; }, [](Sample& s) { s.gyro_dps(1) = -2001.0; },
             [](Sample& s) { s.mag_uT(2) = 4901.0; }, [](Sample& s) { s.accel_g(2) = -16.0; },
             [](Sample& s) { s.mag_uT(0) = 4900.0; }}) {
      Sample s = plain(t);
      edit(s);
      svc.update("imu0", s);
      t += 10'000'000;
    }
    EXPECT_EQ(svc.summary().front().out_of_range, wide ? 0U : 3U) << wide;  // ±full scale itself is a reading
    EXPECT_EQ(svc.pipeline("imu0")->samples(), 5);
  }
  ServiceOptions o;
  for (double bad : {0.0, -16.0, std::numeric_limits<double>::infinity(), std::nan("")}) {
    o.full_scale = {};
    o.full_scale.mag_uT = bad;
    EXPECT_NE(o.validate().value_or("").find("full scale"), std::string::npos) << bad;
  }
  o = ServiceOptions{};
  o.max_sensors = 0;
  EXPECT_NE(o.validate().value_or("").find("max_sensors"), std::string::npos);
  o = ServiceOptions{};
  o.idle_uncalibrated_s = -1.0;
  EXPECT_NE(o.validate().value_or("").find("idle"), std::string::npos);
}

TEST(ServiceGate, TheSimulatorStaysInsideTheDefaultFullScale) {
  // Every kind of the default service scenario (tumble, disturbance, drifting hard iron) within
  // the defaults with a margin: nothing of a real run is left out.
  const FullScale fs;
  double accel = 0, gyro = 0, mag = 0;
  for (const auto& st : scenario(7, 300.0)) {
    accel = std::max(accel, st.sample.accel_g.cwiseAbs().maxCoeff());
    gyro = std::max(gyro, st.sample.gyro_dps.cwiseAbs().maxCoeff());
    mag = std::max(mag, st.sample.mag_uT.cwiseAbs().maxCoeff());
  }
  EXPECT_LT(accel, fs.accel_g / 2);
  EXPECT_LT(gyro, fs.gyro_dps / 2);
  EXPECT_LT(mag, fs.mag_uT / 2);
}

TEST(ServiceGate, StampsAtTheInt64LimitsAreDroppedAndCountedAndTimeGoesOn) {
  // Near ±9.2e18 ns, raw + offset and raw − last overflowed int64 (undefined behaviour; the
  // fuzzer's UBSan build reports it without the gate). Such stamps are dropped and counted;
  // the sensor goes on with the next good stamp.
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min();
  NullSink sink;
  ServiceOptions o;
  Service svc(o, sink);
  std::int64_t t = 1'000'000'000;
  for (int i = 0; i < 50; ++i, t += 10'000'000) svc.update("imu0", plain(t));
  svc.update("imu0", plain(0));  // backwards: the service's offset is now positive
  const std::int64_t before = svc.pipeline("imu0")->samples();
  for (std::int64_t bad : {kMax, kMax - 5, kMin, kMin + 1, std::int64_t{1} << 62, -(std::int64_t{1} << 62)}) {
    svc.update("imu0", plain(bad));
  }
  EXPECT_EQ(svc.drops().bad_stamp, 6U);
  EXPECT_EQ(svc.pipeline("imu0")->samples(), before);
  // One just inside the bound with the offset added leaves it: dropped too.
  svc.update("imu0", plain((std::int64_t{1} << 62) - 2));
  EXPECT_EQ(svc.drops().bad_stamp, 7U);
  for (int i = 0; i < 10; ++i, t += 10'000'000) svc.update("imu0", plain(t));
  EXPECT_EQ(svc.pipeline("imu0")->samples(), before + 10);
  // A new sensor may start anywhere inside the bound, also near it.
  svc.update("imu1", plain((std::int64_t{1} << 62) - 1));
  svc.update("imu1", plain((std::int64_t{1} << 62) - 1));  // the same stamp again: one step later is beyond
  EXPECT_EQ(svc.pipeline("imu1")->samples(), 1);
  EXPECT_EQ(svc.drops().bad_stamp, 8U);
  expectStateReloads(svc, o);
}

TEST(ServiceGate, NewIdsBeyondTheCapAreRefusedUntilAnIdleSensorIsForgotten) {
  std::int64_t now = 0;  // the service's clock [ns]
  ServiceOptions o;
  o.max_sensors = 3;
  o.clock_ns = [&now] { return now; };
  std::vector<std::string> told;
  o.on_notice = [&told](const std::string& s) { told.push_back(s); };
  NullSink sink;
  Service svc(o, sink);
  // imu0 calibrates (its accel is accepted), imu1 and imu2 send a few samples.
  const auto steps = scenario(3, 70.0);
  for (const auto& st : steps) svc.update("imu0", st.sample);
  ASSERT_TRUE(svc.accepted("imu0", Sensor::accel)->valid);
  svc.update("imu1", plain(0));
  svc.update("imu2", plain(0));
  for (int i = 0; i < 20; ++i) svc.update("new" + std::to_string(i % 4), plain(i));
  EXPECT_EQ(svc.sensors(), 3U);
  EXPECT_EQ(svc.drops().over_cap, 20U);
  ASSERT_FALSE(told.empty());
  EXPECT_NE(told.front().find("'new0' refused: 3 sensors are live"), std::string::npos) << told.front();
  EXPECT_LE(told.size(), Service::kReportedIds);
  // 299 s later nothing is idle yet; at 301 s imu1 and imu2 (no calibration) are, imu0 is not.
  now += 299'000'000'000;
  svc.update("new0", plain(100));
  EXPECT_EQ(svc.drops().over_cap, 21U);
  now += 2'000'000'000;
  svc.update("new0", plain(200));
  EXPECT_EQ(svc.drops().expired, 2U);
  EXPECT_EQ(svc.sensors(), 2U);
  EXPECT_NE(svc.pipeline("new0"), nullptr);
  EXPECT_EQ(svc.pipeline("imu1"), nullptr);
  now += 1'000'000'000'000;  // 1000 s more: the calibrated imu0 stays by default (new0 goes)
  svc.update("new1", plain(300));
  EXPECT_NE(svc.pipeline("imu0"), nullptr);
  EXPECT_EQ(svc.pipeline("new0"), nullptr);
  expectStateReloads(svc, o);
  // With idle_calibrated_s, a calibrated sensor goes too.
  o.idle_calibrated_s = 10.0;
  Service svc2(o, sink);
  for (const auto& st : steps) svc2.update("imu0", st.sample);
  ASSERT_TRUE(svc2.accepted("imu0", Sensor::accel)->valid);
  now += 11'000'000'000;
  EXPECT_EQ(svc2.expireIdle(), 1U);
  EXPECT_EQ(svc2.sensors(), 0U);
}

TEST(ServiceGate, TheStateKeepsCalibratedSensorsAndOnlyTheLongestOthers) {
  ServiceOptions o;
  o.save_min_samples = 10;
  o.save_uncalibrated_max = 2;
  NullSink sink;
  Service svc(o, sink);
  for (const auto& st : scenario(5, 70.0)) svc.update("cal", st.sample);
  ASSERT_TRUE(svc.accepted("cal", Sensor::accel)->valid);
  const std::vector<std::pair<std::string, int>> others = {{"n5", 5}, {"n20", 20}, {"n40", 40}, {"n30", 30}, {"n9", 9}};
  for (const auto& [id, n] : others) {
    for (int i = 0; i < n; ++i) svc.update(id, plain(std::int64_t{i} * 10'000'000));
  }
  std::vector<std::string> saved;
  for (const SensorState& s : svc.saveState().sensors) saved.push_back(s.id);
  EXPECT_EQ(saved, (std::vector<std::string>{"cal", "n40", "n30"}));  // in order of first sight
  expectStateReloads(svc, o);
  // The defaults: an uncalibrated sensor is saved from 10 samples on, at most 128 of them.
  Service svc2(ServiceOptions{}, sink);
  for (int i = 0; i < 9; ++i) svc2.update("short", plain(std::int64_t{i} * 10'000'000));
  EXPECT_TRUE(svc2.saveState().sensors.empty());
  svc2.update("short", plain(std::int64_t{9} * 10'000'000));
  EXPECT_EQ(svc2.saveState().sensors.size(), 1U);
  for (int id = 0; id < 200; ++id) {
    for (int i = 0; i < 10; ++i) svc2.update("s" + std::to_string(id), plain(std::int64_t{i} * 10'000'000));
  }
  EXPECT_EQ(svc2.saveState().sensors.size(), 128U);
}

/// The resident set of this process [bytes] (/proc/self/statm).
std::size_t residentBytes() {
  std::ifstream in("/proc/self/statm");
  std::size_t pages = 0, resident = 0;
  in >> pages >> resident;
  return resident * static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
}

TEST(ServiceGate, AFloodOfDistinctIdsKeepsMemoryAndTheStateFileBounded) {
  // Issue 17's acceptance: 20 000 distinct ids at 20 000 samples/s for 30 s of sample time
  // (600 000 samples, fed as fast as they go) with the default options. Without the cap each new
  // id cost ~35 KB (700 MB here) and ~13 KB of state JSON (260 MB).
  const std::size_t rss0 = residentBytes();
  ServiceOptions o;
  NullSink sink;
  Service svc(o, sink);
  constexpr int kIds = 20000;
  constexpr std::int64_t kStep_ns = 50'000;  // 20 000 samples/s
  std::vector<std::string> ids;
  for (int i = 0; i < kIds; ++i) ids.push_back("flood-" + std::to_string(i));
  std::mt19937_64 rng(17);
  std::normal_distribution<double> n(0.0, 1.0);
  for (std::int64_t k = 0; k < 30 * 20000; ++k) {
    Sample s = plain(k * kStep_ns);
    s.accel_g = Vec3(n(rng), n(rng), n(rng)).normalized();
    svc.update(ids[static_cast<std::size_t>(k % kIds)], s);
  }
  const std::size_t rss1 = residentBytes();
  EXPECT_EQ(svc.sensors(), o.max_sensors);
  EXPECT_EQ(svc.drops().over_cap, 30U * (kIds - o.max_sensors));
  EXPECT_LT(rss1, std::size_t{100} << 20U) << "RSS " << static_cast<double>(rss1) / 1e6 << " MB (before "
                                            << static_cast<double>(rss0) / 1e6 << " MB)";
  const ServiceState saved = svc.saveState();
  EXPECT_EQ(saved.sensors.size(), o.save_uncalibrated_max);  // none calibrated, each with 30 samples
  const std::string state = encodeState(saved).value();
  EXPECT_LT(state.size(), std::size_t{10} << 20U) << static_cast<double>(state.size()) / 1e6 << " MB";
  std::printf("flood: RSS %.1f MB -> %.1f MB, %zu sensors live, state %.3f MB\n", static_cast<double>(rss0) / 1e6,
              static_cast<double>(rss1) / 1e6,
              svc.sensors(), static_cast<double>(state.size()) / 1e6);
}

}  // namespace
}  // namespace imucal::service
