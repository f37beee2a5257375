// The per-sample path of `imucal run --source dds` allocates nothing in steady state (issue 21;
// what allocates is a few words of the estimators per sensor and second, bounded below):
// a raw sample taken from imucal/raw (Reader::take into a reused vector, as runDdsLoop's drain
// does), the service (lookup, correction, estimators, accept decisions, status every second of
// sample time) and the DdsSink writing imucal/corrected or imucal/corrected_batch and flushing.
// Counted: every C++ allocation (operator new) of this program, Cyclone's own (C, malloc) not.
// Sensor ids of up to 15 bytes (libstdc++'s short-string buffer; a longer id is one allocation
// per sample where a message copies it). Domain 200 (cost: 180 and 200..209).
#include <gtest/gtest.h>

#include <imucal/simulation/scenario.hpp>
#include <imucal/transport/transport.hpp>

#include <string>
#include <vector>

#include <imucal/service/service.hpp>
#include <imucal/transport/service_bridge.hpp>

#include "allocation_counter.hpp"  // one file of this binary

namespace {

using imucal::Sample;
namespace svc = imucal::service;
namespace tp = imucal::transport;

constexpr int kSensors = 20;

/// The service scenario of sensor i (seed 40 + i) at 100 Hz, n samples.
std::vector<std::vector<Sample>> streams(std::size_t n) {
  std::vector<std::vector<Sample>> v(kSensors);
  for (int i = 0; i < kSensors; ++i) {
    imucal::sim::ScenarioOptions so = imucal::sim::defaultServiceScenario();
    so.base.seed = 40 + static_cast<std::uint64_t>(i);
    so.base.rate_hz = 100.0;
    auto g = imucal::sim::ScenarioGenerator::create(so);
    EXPECT_TRUE(g) << g.error();
    for (std::size_t k = 0; k < n; ++k) v[static_cast<std::size_t>(i)].push_back(g.value().next().sample);
  }
  return v;
}

/// Samples [from, to) of every sensor through raw writer -> reader -> service -> sink, 50 at a
/// time (runDdsLoop's drain: take, update, flush); how many C++ allocations that made.
std::size_t run(const std::vector<std::vector<Sample>>& data, const std::vector<std::string>& ids,
                tp::RawWriter& w, tp::RawReader& r, svc::Service& service, std::vector<tp::RawMessage>& batch,
                std::size_t from, std::size_t to, std::size_t& processed) {
  tp::RawMessage m;
  m.sensor_id.reserve(15);
  const std::size_t before = imucal::test::allocations();
  for (std::size_t k = from; k < to; ++k) {
    for (std::size_t i = 0; i < ids.size(); ++i) {
      m.sensor_id.assign(ids[i]);
      m.sample = data[i][k];
      w.write(m);
    }
    if ((k + 1) % 5 != 0 && k + 1 != to) continue;
    while (true) {
      batch.clear();
      if (r.take(batch, 256) == 0) break;
      for (const tp::RawMessage& s : batch) {
        service.update(s.sensor_id, s.sample, 0, batch.size() == 1);
        ++processed;
      }
      service.flush();
    }
  }
  return imucal::test::allocations() - before;
}

class HotPath : public ::testing::TestWithParam<tp::CorrectedOutput> {};

TEST_P(HotPath, TakeServiceAndWriteAllocateNothingInSteadyState) {
  const std::vector<std::vector<Sample>> data = streams(6000);  // 60 s per sensor
  std::vector<std::string> ids;
  for (int i = 0; i < kSensors; ++i) ids.push_back("sim" + std::to_string(i));
  tp::Participant p(200 + static_cast<std::uint32_t>(GetParam()));
  tp::RawReader r(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});  // KEEP_ALL: nothing dropped
  tp::RawWriter w(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  tp::DdsSink sink(p, tp::DdsSinkOptions{.corrected = GetParam()});
  // A subscriber of each corrected topic, so that the writers serialise and deliver.
  tp::CorrectedReader cr(p, {.reliable = std::nullopt, .depth = 1, .topic = {}});
  tp::CorrectedBatchReader cbr(p, {.reliable = std::nullopt, .depth = 1, .topic = {}});
  svc::ServiceOptions so;
  so.online.rate_hz = 100.0;
  svc::Service service(so, sink);
  std::vector<tp::RawMessage> batch;
  batch.reserve(256);
  std::size_t processed = 0;
  // Warm-up: 30 s of sample time (every sensor calibrates, every buffer reaches its size).
  (void)run(data, ids, w, r, service, batch, 0, 3000, processed);
  ASSERT_EQ(processed, 3000U * kSensors);
  // Steady state: 30 s more, with solves, accept decisions and 30 status reports per sensor.
  const std::size_t allocs = run(data, ids, w, r, service, batch, 3000, 6000, processed);
  ASSERT_EQ(processed, 6000U * kSensors);
  for (const svc::SensorSummary& s : service.summary()) {
    EXPECT_EQ(s.samples, 6000) << s.id;
    EXPECT_EQ(s.state[0], imucal::OnlineState::calibrated) << s.id;  // the path under test decided things
  }
  EXPECT_EQ(sink.errors(), 0U) << sink.firstError();
  // What still allocates is the estimators' words, not the per-sample path: the gyro gate's
  // verdict (a reason string, at each decision and status report: twice a second of sample time
  // per sensor) and an ellipsoid's state reason at a solve; 1468 here (2.4 per sensor and second),
  // bounded by 4 per sensor and second of sample time. Before issue 21 it was 248 471 (4.1 per
  // sample: checkSensorId built its error text for every id it passed, at every write, and the
  // status copied each reason).
  const std::size_t seconds = 30;
  EXPECT_LE(allocs, 4 * kSensors * seconds) << "C++ allocations in " << 3000 * kSensors << " samples";
}

INSTANTIATE_TEST_SUITE_P(Corrected, HotPath,
                         ::testing::Values(tp::CorrectedOutput::sample, tp::CorrectedOutput::batch),
                         [](const auto& p) { return std::string(tp::name(p.param)); });

}  // namespace
