// imucal::transport in one process: RAII and error mapping, exact round trips of every topic,
// TRANSIENT_LOCAL late joiners and KEEP_LAST 1 per key, QoS compatibility, and the conversions.
// Every test uses its own DDS domain (ctest runs tests in parallel) with the embedded loopback
// configuration.
#include <gtest/gtest.h>

#include <imucal/transport/transport.hpp>

#include <dds/dds.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <limits>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <fstream>
#include <map>
#include <mutex>
#include <numbers>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "eigen_near.hpp"

#include "dds_take.hpp"

namespace {

using namespace imucal;
using namespace imucal::transport;
using namespace std::chrono_literals;

// Domains 100..129, 160 and 161 belong to the transport tests; one per test (and 180: issue 21's).
constexpr std::uint32_t kDomainBase = 100;
constexpr std::uint32_t kConfigDomain = 160;  // TunedConfigAsksForABufferTheKernelGrants only
constexpr std::uint32_t kFirstWaitDomain = 161;  // FirstWaitSeesWhatArrivedBeforeIt only

using imucal::test::takeN;

Vec3 randVec(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 10.0);
  return {n(rng), n(rng), n(rng)};
}
Mat3 randMat(std::mt19937_64& rng) {
  Mat3 m;
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = std::normal_distribution<double>(0.0, 1.0)(rng);
  return m;
}
Calibration randCal(std::mt19937_64& rng) {
  Calibration c;
  c.A = randMat(rng);
  c.b = randVec(rng);
  c.radius = 47.25;
  c.A_std = randMat(rng);
  c.b_std = randVec(rng);
  c.gyro_bias_dps = randVec(rng);
  c.gyro_scale = randVec(rng);
  c.gyro_bias_std_dps = randVec(rng);
  c.gyro_scale_std = randVec(rng);
  c.gyro_temp_ref_c = 23.625;
  c.gyro_temp_slope_dps_per_c = randVec(rng);
  c.gyro_temp_slope_std_dps_per_c = randVec(rng);
  return c;
}

TEST(TransportConfig, EmbeddedConfigIsTheRepositoryFileAndPinsLoopback) {
  std::ifstream f(IMUCAL_SOURCE_DIR "/config/cyclonedds-loopback.xml");
  ASSERT_TRUE(f) << "config/cyclonedds-loopback.xml not found";
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_EQ(loopbackConfig(), ss.str());
  const std::string_view c = loopbackConfig();
  EXPECT_NE(c.find("<NetworkInterface name=\"lo\"/>"), std::string_view::npos);
  EXPECT_NE(c.find("<AllowMulticast>false</AllowMulticast>"), std::string_view::npos);
  EXPECT_NE(c.find("<Peer address=\"127.0.0.1\"/>"), std::string_view::npos);
}

TEST(TransportConfig, TunedConfigAsksForABufferTheKernelGrants) {
  std::ifstream f("/proc/sys/net/core/rmem_max");
  std::uint64_t rmem_max = 0;
  if (!(f >> rmem_max)) GTEST_SKIP() << "/proc/sys/net/core/rmem_max is not readable here";
  const std::uint64_t want = std::min<std::uint64_t>(4u << 20, rmem_max);
  ASSERT_EQ(receiveBufferRequest(), want);
  const std::string c = tunedLoopbackConfig();
  EXPECT_NE(c.find("<SocketReceiveBufferSize min=\"" + std::to_string(want) + "B\"/>"), std::string::npos) << c;
  // Still the loopback settings, and a domain Cyclone accepts (it refuses one whose explicit
  // minimum it cannot get: the request must not exceed the kernel's limit).
  EXPECT_NE(c.find("<NetworkInterface name=\"lo\"/>"), std::string::npos);
  EXPECT_NE(c.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos);
  EXPECT_NO_THROW(Participant(kConfigDomain, c));
  // Asking for more than the kernel can grant (2 × rmem_max) is refused: the check above can fail.
  std::string too_big = c;
  const std::string at = "min=\"" + std::to_string(want) + "B\"";
  too_big.replace(too_big.find(at), at.size(), "min=\"" + std::to_string(4 * rmem_max + 4096) + "B\"");
  EXPECT_THROW(Participant(kConfigDomain, too_big), Error);
}

TEST(TransportErrors, BadDomainAndBadConfigAreErrorsNotCrashes) {
  try {
    Participant p(231);
    FAIL() << "domain 231 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("231"), std::string::npos) << e.what();
  }
  // An interface that does not exist: Cyclone refuses the domain; the code is mapped.
  try {
    Participant p(kDomainBase + 1,
                  "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface "
                  "name=\"imucal_no_such_if\"/></Interfaces><AllowMulticast>false</AllowMulticast>"
                  "</General></Domain></CycloneDDS>");
    FAIL() << "a missing interface was accepted";
  } catch (const Error& e) {
    EXPECT_LT(e.code(), 0);
    EXPECT_NE(std::string(e.what()).find("creating DDS domain 101"), std::string::npos) << e.what();
  }
  // An unknown element (beside the loopback settings, so that a Cyclone that accepted it would
  // still stay on loopback).
  EXPECT_THROW(Participant(kDomainBase + 1,
                           "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface "
                           "name=\"lo\"/></Interfaces><AllowMulticast>false</AllowMulticast></General>"
                           "<Bogus>1</Bogus></Domain></CycloneDDS>"),
               Error);
  // Nothing was left behind: the domain can now be created with the good config.
  EXPECT_NO_THROW(Participant(kDomainBase + 1));
}

TEST(TransportErrors, SameDomainTwiceSharesItButADifferentConfigIsRefused) {
  Participant a(kDomainBase + 2);
  Participant b(kDomainBase + 2);  // shares the domain
  EXPECT_NE(a.handle(), b.handle());
  EXPECT_THROW(Participant(kDomainBase + 2, std::string(loopbackConfig()) + "<!-- other -->"), Error);
}

TEST(TransportErrors, BadSensorIdIsRefusedByTheWriter) {
  Participant p(kDomainBase + 3);
  RawWriter w(p);
  RawMessage m;
  m.sensor_id = "";
  EXPECT_THROW(w.write(m), Error);
  m.sensor_id = std::string(kMaxSensorIdLength + 1, 'x');
  EXPECT_THROW(w.write(m), Error);
  m.sensor_id = std::string(kMaxSensorIdLength, 'x');
  EXPECT_NO_THROW(w.write(m));
  EXPECT_THROW(RawWriter(p, {.reliable = std::nullopt, .depth = -1, .topic = {}}), Error);
}

TEST(TransportRaii, DeletingTheParticipantDeletesItsChildren) {
  std::int32_t writer_handle = 0;
  std::int32_t reader_handle = 0;
  {
    auto p = std::make_unique<Participant>(kDomainBase + 4);
    ParamsWriter w(*p);
    ParamsReader r(*p);
    writer_handle = w.handle();
    reader_handle = r.handle();
    EXPECT_EQ(dds_get_parent(writer_handle) > 0, true);
    p.reset();  // the participant goes first
    EXPECT_LT(dds_get_parent(writer_handle), 0);
    EXPECT_LT(dds_get_parent(reader_handle), 0);
    ParamsMessage m;
    m.sensor_id = "s";
    EXPECT_THROW(w.write(m), Error);
  }  // the endpoints' destructors release stale handles silently
  // Moves transfer ownership: the moved-from object deletes nothing.
  Participant p(kDomainBase + 4);
  RawWriter a(p);
  const std::int32_t h = a.handle();
  RawWriter b(std::move(a));
  EXPECT_EQ(b.handle(), h);
  EXPECT_EQ(a.handle(), 0);  // NOLINT(bugprone-use-after-move): checking the moved-from state
  EXPECT_GT(dds_get_parent(h), 0);
}

TEST(TransportRoundTrip, RawEveryFieldExact) {
  Participant p(kDomainBase + 5);
  RawReader r(p);
  RawWriter w(p);
  std::mt19937_64 rng(5);
  std::vector<RawMessage> sent;
  for (int i = 0; i < 20; ++i) {
    RawMessage m;
    m.sensor_id = "imu-" + std::to_string(i % 3) + "/x_y";
    m.sample.t_ns = 1'700'000'000'123'456'789LL + i;
    m.sample.accel_g = randVec(rng);
    m.sample.gyro_dps = randVec(rng);
    m.sample.mag_uT = randVec(rng);
    m.sample.temp_c = -12.125 + i;
    m.sample.present = static_cast<std::uint8_t>(i % 32);
    sent.push_back(m);
    w.write(m);
  }
  auto got = takeN(r, sent.size());
  ASSERT_EQ(got.size(), sent.size());
  // Order is kept per key; compare per key.
  for (const char* id : {"imu-0/x_y", "imu-1/x_y", "imu-2/x_y"}) {
    std::vector<RawMessage> a, b;
    for (auto& m : sent) if (m.sensor_id == id) a.push_back(m);
    for (auto& m : got) if (m.sensor_id == id) b.push_back(m);
    EXPECT_EQ(a, b) << id;
  }
}

TEST(TransportRoundTrip, ParamsStatusCorrectedEveryFieldExact) {
  Participant p(kDomainBase + 6);
  std::mt19937_64 rng(6);
  {
    ParamsReader r(p);
    ParamsWriter w(p);
    ParamsMessage m{"imu7", Sensor::mag, randCal(rng), {0.75, 0.0625, 12345.5}, 42, -7};
    w.write(m);
    auto got = takeN(r, 1);
    ASSERT_EQ(got.size(), 1U);
    EXPECT_EQ(got[0], m);
  }
  {
    StatusReader r(p);
    StatusWriter w(p);
    StatusMessage m{"imu7", Sensor::mag, 99, OnlineState::converging,
                    "bias std 0.3 > 0.02 (units: deg/s); coverage 40 %", {0.4, 0.01, 77.0},
                    randCal(rng), 3, "imucal 0.2.0 (git 1a2b3c4)",
                    // The restart fields (issue 18): count, stamp, cause, reason.
                    2, -5'000'000'007, "change",
                    "new data disagree with the calibration: the CUSUM of r²/σ̂² − 3 reached 101"};
    w.write(m);
    StatusMessage long_reason = m;
    long_reason.sensor_id = "imu8";
    long_reason.reason = std::string(400, 'r');
    long_reason.writer = std::string(100, 'w');
    long_reason.restart_cause = std::string(40, 'c');
    // 200 two-byte characters: cut at 254 bytes, never inside a character.
    long_reason.restart_reason.clear();
    for (int i = 0; i < 200; ++i) long_reason.restart_reason += "é";
    w.write(long_reason);
    auto got = takeN(r, 2);
    ASSERT_EQ(got.size(), 2U);
    EXPECT_EQ(got[0], m);
    EXPECT_EQ(got[1].reason, std::string(kMaxReasonLength, 'r'));
    EXPECT_EQ(got[1].writer, std::string(kMaxWriterLength, 'w'));
    EXPECT_EQ(got[1].restart_cause, std::string(kMaxCauseLength, 'c'));
    EXPECT_EQ(got[1].restart_reason, long_reason.restart_reason.substr(0, 254));
  }
  {
    CorrectedReader r(p, {.reliable = true, .depth = std::nullopt, .topic = {}});
    CorrectedWriter w(p, {.reliable = true, .depth = std::nullopt, .topic = {}});
    CorrectedMessage m;
    m.sensor_id = "imu7";
    m.sample.t_ns = 123;
    m.sample.accel_g = randVec(rng);
    m.sample.accel_unit = randVec(rng);
    m.sample.gyro_rad_s = randVec(rng);
    m.sample.mag_uT = randVec(rng);
    m.sample.mag_unit = randVec(rng);
    m.sample.present = 15;
    m.sample.accepted = {true, false, true};
    w.write(m);
    auto got = takeN(r, 1);
    ASSERT_EQ(got.size(), 1U);
    EXPECT_EQ(got[0], m);
  }
}

/// Every double of a CorrectedSample, in order (bitwise comparison: NaN payloads, -0).
std::vector<double> doublesOf(const CorrectedSample& c) {
  std::vector<double> v;
  for (const Vec3* x : {&c.accel_g, &c.accel_unit, &c.gyro_rad_s, &c.mag_uT, &c.mag_unit}) {
    v.insert(v.end(), {x->x(), x->y(), x->z()});
  }
  return v;
}

// Issue 21: imucal/corrected_batch carries up to 256 samples of any sensors bit for bit, in
// order, with its group; the writer refuses a batch over the bound and a bad group. Domain 180.
TEST(TransportRoundTrip, CorrectedBatchEveryFieldBitExact) {
  Participant p(180);
  CorrectedBatchReader r(p, {.reliable = true, .depth = std::nullopt, .topic = {}});
  CorrectedBatchWriter w(p, {.reliable = true, .depth = std::nullopt, .topic = {}});
  std::mt19937_64 rng(21);
  const double specials[] = {-0.0, std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::infinity(),
                             std::bit_cast<double>(std::uint64_t{0x7ff8'0000'dead'beefULL}),  // a NaN with a payload
                             -std::numeric_limits<double>::max()};
  std::vector<CorrectedBatchMessage> sent(3);
  sent[0].group = "shard 1/2 é";
  sent[1].group = std::string(63, 'g');
  sent[2].group = "all";
  for (std::size_t b = 0; b < sent.size(); ++b) {
    const std::size_t n = b == 0 ? kCorrectedBatchMax : (b == 1 ? 1 : 0);  // full, one, empty
    for (std::size_t i = 0; i < n; ++i) {
      CorrectedMessage m;
      m.sensor_id = i % 7 == 0 ? std::string(63, static_cast<char>('a' + i % 26)) : "imu-" + std::to_string(i % 40);
      m.sample.t_ns = -9'000'000'000'000'000'000LL + static_cast<std::int64_t>(i * 977);
      m.sample.accel_g = randVec(rng);
      m.sample.accel_unit = randVec(rng);
      m.sample.gyro_rad_s = randVec(rng);
      m.sample.mag_uT = randVec(rng);
      m.sample.mag_unit = randVec(rng);
      m.sample.accel_g(static_cast<int>(i % 3)) = specials[i % std::size(specials)];
      m.sample.present = static_cast<std::uint8_t>(i % 32);
      m.sample.accepted = {i % 2 == 0, i % 3 == 0, i % 5 == 0};
      sent[b].samples.push_back(m);
    }
    w.write(sent[b]);
  }
  const auto got = takeN(r, sent.size());
  ASSERT_EQ(got.size(), sent.size());
  for (const CorrectedBatchMessage& g : got) {
    const auto it = std::find_if(sent.begin(), sent.end(), [&](const auto& m) { return m.group == g.group; });
    ASSERT_NE(it, sent.end()) << g.group;
    ASSERT_EQ(g.samples.size(), it->samples.size()) << g.group;
    for (std::size_t i = 0; i < g.samples.size(); ++i) {
      const CorrectedMessage& a = it->samples[i];
      const CorrectedMessage& b = g.samples[i];
      EXPECT_EQ(b.sensor_id, a.sensor_id) << i;
      EXPECT_EQ(b.sample.t_ns, a.sample.t_ns) << i;
      EXPECT_EQ(b.sample.present, a.sample.present) << i;
      EXPECT_EQ(b.sample.accepted, a.sample.accepted) << i;
      const std::vector<double> x = doublesOf(a.sample), y = doublesOf(b.sample);
      EXPECT_EQ(std::memcmp(x.data(), y.data(), x.size() * sizeof(double)), 0) << "sample " << i << " of " << g.group;
    }
  }
  // Over the bound, and groups that are not 1..63 bytes of UTF-8: refused, nothing written.
  CorrectedBatchMessage big;
  big.samples.resize(kCorrectedBatchMax + 1, sent[0].samples[1]);
  EXPECT_THROW(w.write(big), Error);
  for (const std::string& bad : {std::string(), std::string(64, 'g'), std::string("a\xff")}) {
    CorrectedBatchMessage m;
    m.group = bad;
    EXPECT_THROW(w.write(m), Error) << bad.size();
  }
  std::vector<CorrectedBatchMessage> more;
  EXPECT_EQ(r.takeWait(more, 200ms), 0U);
}

// Issue 21: imucal/raw_batch carries up to 256 raw samples of any sensors bit for bit, in order;
// over the bound is refused. Domain 202.
TEST(TransportRoundTrip, RawBatchEveryFieldBitExact) {
  Participant p(202);
  RawBatchReader r(p);
  RawBatchWriter w(p);
  std::mt19937_64 rng(22);
  RawBatchMessage sent;
  sent.group = "gateway-3";
  for (std::size_t i = 0; i < kRawBatchMax; ++i) {
    RawMessage m;
    m.sensor_id = i % 5 == 0 ? std::string(63, 'r') : "imu-" + std::to_string(i % 33);
    m.sample.t_ns = 1'700'000'000'000'000'000LL + static_cast<std::int64_t>(i);
    m.sample.accel_g = randVec(rng);
    m.sample.gyro_dps = randVec(rng);
    m.sample.mag_uT = randVec(rng);
    m.sample.mag_uT(static_cast<int>(i % 3)) = i % 2 == 0 ? -0.0 : std::bit_cast<double>(std::uint64_t{0x7ff4'0000'0000'0001ULL});
    m.sample.temp_c = std::ldexp(1.0, -1070 + static_cast<int>(i % 5));  // subnormal
    m.sample.present = static_cast<std::uint8_t>(i % 32);
    sent.samples.push_back(m);
  }
  w.write(sent);
  const auto got = takeN(r, 1);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_EQ(got[0].group, sent.group);
  ASSERT_EQ(got[0].samples.size(), sent.samples.size());
  for (std::size_t i = 0; i < sent.samples.size(); ++i) {
    const RawMessage& a = sent.samples[i];
    const RawMessage& b = got[0].samples[i];
    EXPECT_EQ(b.sensor_id, a.sensor_id) << i;
    EXPECT_EQ(b.sample.t_ns, a.sample.t_ns) << i;
    EXPECT_EQ(b.sample.present, a.sample.present) << i;
    const double x[10] = {a.sample.accel_g.x(), a.sample.accel_g.y(), a.sample.accel_g.z(), a.sample.gyro_dps.x(),
                          a.sample.gyro_dps.y(), a.sample.gyro_dps.z(), a.sample.mag_uT.x(), a.sample.mag_uT.y(),
                          a.sample.mag_uT.z(), a.sample.temp_c};
    const double y[10] = {b.sample.accel_g.x(), b.sample.accel_g.y(), b.sample.accel_g.z(), b.sample.gyro_dps.x(),
                          b.sample.gyro_dps.y(), b.sample.gyro_dps.z(), b.sample.mag_uT.x(), b.sample.mag_uT.y(),
                          b.sample.mag_uT.z(), b.sample.temp_c};
    EXPECT_EQ(std::memcmp(x, y, sizeof x), 0) << "sample " << i;
  }
  sent.samples.push_back(sent.samples.front());
  EXPECT_THROW(w.write(sent), Error);
}

// Issue 21: one group holds a whole gateway's stream, so a raw_batch reader keeps
// kRawBatchReaderDepth batches of it for a service that is behind (raw's 256 were 0.26 s of a
// gateway's 1 ms batches, 13 ms of the few-sample batches bench_dds sent, and the service lost
// 2-3 % of the raw samples while the ellipsoids' first solves held it); one more than that
// pushes out the oldest.
// Domain 207.
TEST(TransportQos, ARawBatchReaderKeepsItsDepthOfOneGroupWhileNothingIsTaken) {
  Participant p(207);
  RawBatchReader r(p);
  RawBatchWriter w(p);
  RawBatchMessage m;
  m.group = "gateway";
  m.samples.resize(1);
  m.samples[0].sensor_id = "imu0";
  const int n = kRawBatchReaderDepth + 1;
  for (int i = 0; i < n; ++i) {  // local delivery: into the reader's history as written
    m.samples[0].sample.t_ns = i;
    w.write(m);
  }
  std::vector<RawBatchMessage> got;
  while (r.take(got, 512) > 0) {
  }
  ASSERT_EQ(got.size(), static_cast<std::size_t>(kRawBatchReaderDepth));
  EXPECT_EQ(got.front().samples.at(0).sample.t_ns, 1);  // the first one pushed out, in order after it
  EXPECT_EQ(got.back().samples.at(0).sample.t_ns, n - 1);
}

TEST(TransportQos, LateJoinerGetsTheLatestParamsOfEveryKey) {
  Participant p(kDomainBase + 7);
  ParamsWriter w(p);
  constexpr int kSensors = 20;
  const Sensor kinds[] = {Sensor::accel, Sensor::gyro, Sensor::mag};
  for (std::uint32_t version = 1; version <= 3; ++version) {
    for (int i = 0; i < kSensors; ++i) {
      for (Sensor k : kinds) {
        ParamsMessage m;
        m.sensor_id = "s" + std::to_string(i);
        m.kind = k;
        m.version = version;
        m.cal.radius = i + 0.5 * static_cast<int>(k);
        w.write(m);
      }
    }
  }
  ParamsReader late(p);  // joins after everything was written
  auto got = takeN(late, kSensors * 3);
  ASSERT_EQ(got.size(), static_cast<std::size_t>(kSensors * 3));
  std::set<std::pair<std::string, int>> keys;
  for (const auto& m : got) {
    EXPECT_EQ(m.version, 3U) << m.sensor_id << " " << name(m.kind);  // KEEP_LAST 1: the latest
    EXPECT_EQ(m.cal.radius, std::stoi(m.sensor_id.substr(1)) + 0.5 * static_cast<int>(m.kind));
    keys.emplace(m.sensor_id, static_cast<int>(m.kind));
  }
  EXPECT_EQ(keys.size(), static_cast<std::size_t>(kSensors * 3));
  std::vector<ParamsMessage> more;
  EXPECT_EQ(late.takeWait(more, 200ms), 0U) << "older versions were delivered too";
}

TEST(TransportQos, StatusKeepsTheLatestPerKeyForAReaderThatTakesLate) {
  Participant p(kDomainBase + 8);
  StatusReader r(p);
  StatusWriter w(p);
  ASSERT_TRUE(r.waitForWriters(1, 2s));
  for (int n = 0; n < 10; ++n) {
    for (const char* id : {"a", "b"}) {
      StatusMessage m;
      m.sensor_id = id;
      m.stamp_ns = n;
      w.write(m);
    }
  }
  std::this_thread::sleep_for(100ms);
  std::vector<StatusMessage> got;
  r.take(got);
  ASSERT_EQ(got.size(), 2U);
  for (const auto& m : got) EXPECT_EQ(m.stamp_ns, 9);
}

TEST(TransportQos, CorrectedBestEffortReaderMatchesBothWritersReliableReaderOnlyReliable) {
  Participant p(kDomainBase + 9);
  CorrectedWriter best_effort(p);
  CorrectedReader any(p);
  CorrectedReader reliable(p, {.reliable = true, .depth = std::nullopt, .topic = {}});
  EXPECT_TRUE(any.waitForWriters(1, 2s));
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(reliable.matchedWriters(), 0U);  // RELIABLE reader, BEST_EFFORT writer: incompatible
  CorrectedWriter rel(p, {.reliable = true, .depth = std::nullopt, .topic = {}});
  EXPECT_TRUE(reliable.waitForWriters(1, 2s));
  EXPECT_TRUE(any.waitForWriters(2, 2s));
  EXPECT_EQ(best_effort.matchedReaders(), 1U);
  EXPECT_EQ(rel.matchedReaders(), 2U);
}

TEST(TransportReader, TakeWaitTimesOutEmpty) {
  Participant p(kDomainBase + 10);
  RawReader r(p);
  std::vector<RawMessage> out;
  EXPECT_FALSE(r.wait(50ms));
  EXPECT_EQ(r.takeWait(out, 50ms), 0U);
  EXPECT_TRUE(out.empty());
}

TEST(TransportReader, TakeRespectsMaxAndAppends) {
  Participant p(kDomainBase + 11);
  RawReader r(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  RawWriter w(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  for (int i = 0; i < 600; ++i) w.write(RawMessage{"s", Sample{.t_ns = i}});
  std::vector<RawMessage> out;
  EXPECT_EQ(r.take(out, 10), 10U);
  const auto all = takeN(r, 590);
  EXPECT_EQ(all.size(), 590U);
  out.insert(out.end(), all.begin(), all.end());
  for (int i = 0; i < 600; ++i) EXPECT_EQ(out[static_cast<std::size_t>(i)].sample.t_ns, i);
}

// Domains 193 and 194: a reader's bound on keys (EndpointOptions::max_instances).
TEST(TransportReader, SamplesOfNewKeysBeyondTheBoundAreDroppedAndCountedWhileKnownKeysGoOn) {
  Participant p(193);
  constexpr std::size_t kBound = 4;
  RawReader r(p, {.reliable = std::nullopt, .depth = 0, .topic = {}, .max_instances = kBound});
  RawWriter w(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  constexpr int kIds = 10;
  constexpr int kEach = 5;
  for (int i = 0; i < kEach; ++i) {
    for (int id = 0; id < kIds; ++id) w.write(RawMessage{"k" + std::to_string(id), Sample{.t_ns = i}});
  }
  w.write(RawMessage{"k0", Sample{.t_ns = 100}});  // a key the reader holds: still taken
  const auto got = takeN(r, kBound * kEach + 1);
  std::map<std::string, int> per_key;
  for (const auto& m : got) ++per_key[m.sensor_id];
  // Local delivery is in write order, so the first kBound ids are the ones held.
  const std::map<std::string, int> expected{{"k0", kEach + 1}, {"k1", kEach}, {"k2", kEach}, {"k3", kEach}};
  EXPECT_EQ(per_key, expected);
  EXPECT_EQ(r.refusedNewKeys(), static_cast<std::uint64_t>((kIds - kBound) * kEach));
  std::vector<RawMessage> more;
  EXPECT_EQ(r.take(more), 0U);  // nothing of the refused keys was kept
}

TEST(TransportReader, KeysWhoseWritersAreGoneMakeRoomForNewOnesAfterARefusal) {
  Participant p(194);
  RawReader r(p, {.reliable = std::nullopt, .depth = 0, .topic = {}, .max_instances = 2});
  {
    RawWriter gone(p);
    gone.write(RawMessage{"a", Sample{.t_ns = 1}});
    gone.write(RawMessage{"b", Sample{.t_ns = 1}});
    ASSERT_EQ(takeN(r, 2).size(), 2U);
  }  // its instances unregistered: the reader drops them once their last (invalid) sample is taken
  RawWriter w(p);
  w.write(RawMessage{"c", Sample{.t_ns = 2}});  // the gate still knows a and b: refused
  EXPECT_EQ(r.refusedNewKeys(), 1U);
  // The take after a refusal sweeps (at most once a second): it takes the invalid samples of a
  // and b, after which the reader no longer holds them, and the gate forgets them.
  std::vector<RawMessage> out;
  EXPECT_EQ(r.take(out), 0U);
  w.write(RawMessage{"c", Sample{.t_ns = 3}});
  const auto got = takeN(r, 1);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_EQ(got[0].sensor_id, "c");
  EXPECT_EQ(got[0].sample.t_ns, 3);
  EXPECT_EQ(r.refusedNewKeys(), 1U);
}

TEST(TransportReader, FirstWaitSeesWhatArrivedBeforeIt) {
  // The waitset is made on the first wait(): samples already in the reader must wake it at once.
  Participant p(kFirstWaitDomain);
  RawReader r(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  RawWriter w(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  for (int i = 0; i < 3; ++i) w.write(RawMessage{"s", Sample{.t_ns = i}});  // local: delivered on write
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(r.wait(5s));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 4s);
  std::vector<RawMessage> out;
  EXPECT_EQ(r.take(out), 3U);
  EXPECT_FALSE(r.wait(50ms));  // taken: nothing left to wake it
  w.write(RawMessage{"s", Sample{.t_ns = 3}});
  EXPECT_TRUE(r.wait(5s));
}

TEST(TransportReader, DataAvailableListenerTakesOnTheReceiveThreadAndCanBeRemoved) {
  Participant p(kDomainBase + 12);
  RawReader r(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  RawWriter w(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  std::mutex m;
  std::condition_variable cv;
  std::vector<RawMessage> got;
  std::set<std::thread::id> threads;
  r.onDataAvailable([&] {
    const std::lock_guard<std::mutex> lock(m);
    r.take(got, 1000);
    threads.insert(std::this_thread::get_id());
    cv.notify_all();
  });
  for (int i = 0; i < 300; ++i) w.write(RawMessage{"s", Sample{.t_ns = i}});
  {
    std::unique_lock<std::mutex> lock(m);
    ASSERT_TRUE(cv.wait_for(lock, 5s, [&] { return got.size() >= 300; })) << got.size() << " of 300";
    for (int i = 0; i < 300; ++i) EXPECT_EQ(got[static_cast<std::size_t>(i)].sample.t_ns, i);
    EXPECT_FALSE(threads.empty());  // a local writer delivers on its own thread, a remote one on Cyclone's
  }
  // Removed: later samples stay in the reader for take().
  r.onDataAvailable(nullptr);
  for (int i = 300; i < 310; ++i) w.write(RawMessage{"s", Sample{.t_ns = i}});
  const auto rest = takeN(r, 10);
  ASSERT_EQ(rest.size(), 10U);
  EXPECT_EQ(rest.front().sample.t_ns, 300);
  const std::lock_guard<std::mutex> lock(m);
  EXPECT_EQ(got.size(), 300U);
}

}  // namespace
