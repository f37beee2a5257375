// runDdsLoop (transport/src/service_bridge.cpp) in process: raw samples written on a DDS domain reach the service
// once each, in order per sensor, whichever path takes them (the listener's inline path after a
// pause, the service thread's batches in a stream). Domain 135, loopback configuration.
#include <gtest/gtest.h>

#include <imucal/simulation/scenario.hpp>
#include <imucal/transport/transport.hpp>

#include <chrono>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <imucal/service/run_loop.hpp>
#include <imucal/transport/service_bridge.hpp>

namespace {

using namespace std::chrono_literals;
using imucal::Sample;
namespace svc = imucal::service;
namespace tp = imucal::transport;

/// Records the stamps of the corrected samples per sensor and counts flushes.
class RecordingSink final : public svc::ServiceSink {
 public:
  void onParams(const svc::ParamsUpdate&) override {}
  void onStatus(const svc::StatusUpdate&) override {}
  void onCorrected(std::string_view sensor_id, const imucal::CorrectedSample& c) override {
    const std::lock_guard<std::mutex> lock(m_);
    stamps_[std::string(sensor_id)].push_back(c.t_ns);
    ++total_;
  }
  void flush() override {
    const std::lock_guard<std::mutex> lock(m_);
    ++flushes_;
  }
  std::size_t total() {
    const std::lock_guard<std::mutex> lock(m_);
    return total_;
  }
  std::map<std::string, std::vector<std::int64_t>> stamps() {
    const std::lock_guard<std::mutex> lock(m_);
    return stamps_;
  }
  std::size_t flushes() {
    const std::lock_guard<std::mutex> lock(m_);
    return flushes_;
  }

 private:
  std::mutex m_;
  std::map<std::string, std::vector<std::int64_t>> stamps_;
  std::size_t total_ = 0;
  std::size_t flushes_ = 0;
};

std::vector<Sample> simulated(std::size_t n) {
  imucal::sim::ScenarioOptions so = imucal::sim::defaultServiceScenario();
  so.base.seed = 11;
  so.base.rate_hz = 100.0;
  auto g = imucal::sim::ScenarioGenerator::create(so);
  EXPECT_TRUE(g) << g.error();
  std::vector<Sample> v;
  for (std::size_t k = 0; k < n; ++k) v.push_back(g.value().next().sample);
  return v;
}

TEST(DdsSink, AStatusCarriesTheEstimatorsRestartCountAndItsLatestRestart) {
  // Issue 18: the service's StatusUpdate (restarts, last_restart) reaches imucal/status.
  tp::Participant p(136);
  tp::StatusReader r(p);
  tp::DdsSink sink(p, false);
  imucal::CalibrationEstimate est;
  est.stamp_ns = 61'000'000'000;
  const imucal::RestartEvent ev{60'980'000'000, imucal::RestartCause::gate_run,
                                "the field changed: 500 samples in a row failed the gate; calibrating again"};
  sink.onStatus(svc::StatusUpdate{"imu0", imucal::Sensor::mag, imucal::OnlineState::collecting, ev.reason, &est, 4, 2, &ev});
  sink.onStatus(svc::StatusUpdate{"imu0", imucal::Sensor::accel, imucal::OnlineState::calibrated, "ok", &est, 1, 0, nullptr});
  sink.flush();
  std::vector<tp::StatusMessage> got;
  const auto end = std::chrono::steady_clock::now() + 5s;
  while (got.size() < 2 && std::chrono::steady_clock::now() < end) r.takeWait(got, 100ms);
  ASSERT_EQ(got.size(), 2U);
  for (const tp::StatusMessage& m : got) {
    if (m.kind == imucal::Sensor::mag) {
      EXPECT_EQ(m.restarts, 2U);
      EXPECT_EQ(m.restart_stamp_ns, ev.t_ns);
      EXPECT_EQ(m.restart_cause, "gate_run");
      EXPECT_EQ(m.restart_reason, ev.reason);
      EXPECT_EQ(m.accepted_version, 4U);
    } else {
      EXPECT_EQ(m.restarts, 0U);
      EXPECT_EQ(m.restart_stamp_ns, 0);
      EXPECT_EQ(m.restart_cause, "");
      EXPECT_EQ(m.restart_reason, "");
    }
  }
}

imucal::CorrectedSample correctedAt(std::int64_t t_ns) {
  imucal::CorrectedSample c;
  c.t_ns = t_ns;
  c.accel_g = imucal::Vec3(0.0, 0.0, 1.0);
  c.present = 3;
  return c;
}

/// The samples (sensor_id, stamp) of the corrected batches available now, and how many batches.
std::vector<std::pair<std::string, std::int64_t>> takeBatches(tp::CorrectedBatchReader& r, std::size_t& batches) {
  std::vector<tp::CorrectedBatchMessage> got;
  r.take(got);
  batches = got.size();
  std::vector<std::pair<std::string, std::int64_t>> v;
  for (const auto& b : got) {
    EXPECT_EQ(b.group, "all");
    for (const auto& c : b.samples) v.emplace_back(c.sensor_id, c.sample.t_ns);
  }
  return v;
}

// Issue 21, the batch's bound: a corrected sample is held at most batch_hold of the sink's clock
// (it leaves at the first flush at or after it), a full batch (256) leaves at once, and a held
// batch leaves at sendHeld(). A reader in the same process receives a write at once (Cyclone
// delivers locally in dds_write), so no wait is involved: the clock is the test's. Domain 203.
TEST(DdsSink, ACorrectedBatchIsHeldAtMostBatchHoldAndAFullOneLeavesAtOnce) {
  tp::Participant p(203);
  tp::CorrectedBatchReader r(p, {.reliable = true, .depth = 0, .topic = {}});
  tp::CorrectedReader one(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  std::int64_t now_ns = 1'000'000'000;
  tp::DdsSink sink(p, tp::DdsSinkOptions{.reliable_corrected = true,
                                         .corrected = tp::CorrectedOutput::batch,
                                         .batch_hold = 20ms,
                                         .batch_group = "all",
                                         .clock_ns = [&] { return now_ns; }});
  std::size_t batches = 0;
  sink.onCorrected("a", correctedAt(1));
  now_ns += 5'000'000;
  sink.onCorrected("b", correctedAt(2));
  sink.flush();
  EXPECT_TRUE(takeBatches(r, batches).empty());
  now_ns += 14'999'999;  // 1 ns short of 20 ms after the first sample
  sink.flush();
  EXPECT_TRUE(takeBatches(r, batches).empty());
  EXPECT_EQ(sink.held(), 2U);
  now_ns += 1;
  sink.flush();
  auto got = takeBatches(r, batches);
  EXPECT_EQ(batches, 1U);
  EXPECT_EQ(got, (std::vector<std::pair<std::string, std::int64_t>>{{"a", 1}, {"b", 2}}));
  EXPECT_EQ(sink.held(), 0U);
  // The next batch's 20 ms count from its own first sample.
  sink.onCorrected("c", correctedAt(3));
  now_ns += 19'000'000;
  sink.flush();
  EXPECT_TRUE(takeBatches(r, batches).empty());
  // Full: the 256th sample sends the batch without a flush, the 257th starts the next one.
  for (std::int64_t k = 0; k < 256; ++k) sink.onCorrected("d", correctedAt(100 + k));
  got = takeBatches(r, batches);
  EXPECT_EQ(batches, 1U);
  ASSERT_EQ(got.size(), tp::kCorrectedBatchMax);
  EXPECT_EQ(got.front(), (std::pair<std::string, std::int64_t>{"c", 3}));
  EXPECT_EQ(got.back(), (std::pair<std::string, std::int64_t>{"d", 354}));
  EXPECT_EQ(sink.held(), 1U);
  sink.sendHeld();  // the end of a run: whatever is held, due or not
  got = takeBatches(r, batches);
  EXPECT_EQ(got, (std::vector<std::pair<std::string, std::int64_t>>{{"d", 355}}));
  // --corrected batch writes nothing on imucal/corrected.
  std::vector<tp::CorrectedMessage> singles;
  EXPECT_EQ(one.take(singles), 0U);
  EXPECT_EQ(sink.errors(), 0U) << sink.firstError();
}

// --corrected both: every sample on both topics; none: on neither; batch_hold 0: a batch at
// every flush. Domain 204.
TEST(DdsSink, BothPublishesEverySampleOnBothTopicsAndNoneOnNeither) {
  tp::Participant p(204);
  tp::CorrectedBatchReader r(p, {.reliable = true, .depth = 0, .topic = {}});
  tp::CorrectedReader one(p, {.reliable = true, .depth = 0, .topic = {}});
  std::size_t batches = 0;
  {
    tp::DdsSink both(p, tp::DdsSinkOptions{.reliable_corrected = true, .corrected = tp::CorrectedOutput::both});
    for (std::int64_t k = 0; k < 5; ++k) both.onCorrected("x", correctedAt(k));
    both.flush();
    EXPECT_EQ(takeBatches(r, batches).size(), 5U);
    EXPECT_EQ(batches, 1U);
    std::vector<tp::CorrectedMessage> singles;
    EXPECT_EQ(one.take(singles), 5U);
  }
  {
    tp::DdsSink none(p, tp::DdsSinkOptions{.reliable_corrected = true, .corrected = tp::CorrectedOutput::none});
    for (std::int64_t k = 0; k < 5; ++k) none.onCorrected("x", correctedAt(k));
    none.flush();
    EXPECT_TRUE(takeBatches(r, batches).empty());
    std::vector<tp::CorrectedMessage> singles;
    EXPECT_EQ(one.take(singles), 0U);
  }
  const tp::DdsSinkOptions no_group{.corrected = tp::CorrectedOutput::batch, .batch_group = ""};
  EXPECT_THROW(tp::DdsSink(p, no_group), tp::Error);
  EXPECT_EQ(tp::parseCorrectedOutput("batch"), tp::CorrectedOutput::batch);
  EXPECT_EQ(tp::parseCorrectedOutput("Batch"), std::nullopt);
}

// Issue 21: runDdsLoop with imucal/raw_batch: every entry of every batch reaches the service
// once, in order per sensor, next to samples of imucal/raw. Domain 206.
TEST(DdsLoop, EveryEntryOfRawBatchesIsCorrectedOnceInOrder) {
  tp::Participant p(206);
  tp::RawReader reader(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  tp::RawBatchReader batches(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  tp::RawWriter writer(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  tp::RawBatchWriter batch_writer(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  RecordingSink sink;
  svc::ServiceOptions so;
  so.online.rate_hz = 100.0;
  svc::Service service(so, sink);
  svc::RunStop stop;
  svc::RunLoopOptions o;
  svc::RunLoopResult res;
  std::thread loop([&] { res = tp::runDdsLoop(service, reader, o, stop, &batches); });

  const std::vector<Sample> data = simulated(600);
  std::size_t written = 0;
  tp::RawBatchMessage b;
  for (std::size_t k = 0; k < data.size(); ++k) {
    for (const char* id : {"a", "b", "c"}) b.samples.push_back(tp::RawMessage{id, data[k]});
    if (b.samples.size() + 3 > tp::kRawBatchMax || k % 50 == 49) {  // batches of 150 and 255 samples
      batch_writer.write(b);
      written += b.samples.size();
      b.samples.clear();
    }
    if (k % 100 == 0) std::this_thread::sleep_for(2ms);  // some batches alone (the listener's path)
    writer.write(tp::RawMessage{"single", data[k]});
    ++written;
  }
  batch_writer.write(b);
  written += b.samples.size();
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (sink.total() < written && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(10ms);
  stop.stop();
  loop.join();

  EXPECT_TRUE(res.ok) << res.error;
  EXPECT_EQ(res.samples, written);
  const auto stamps = sink.stamps();
  ASSERT_EQ(stamps.size(), 4U);
  for (const auto& [id, v] : stamps) {
    ASSERT_EQ(v.size(), data.size()) << id;
    for (std::size_t k = 0; k < data.size(); ++k) ASSERT_EQ(v[k], data[k].t_ns) << id << " sample " << k;
  }
}

TEST(DdsLoop, EverySampleOfASlowStreamAndOfABurstIsCorrectedOnceInOrder) {
  tp::Participant p(135);
  tp::RawReader reader(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});  // KEEP_ALL: nothing dropped
  tp::RawWriter writer(p, {.reliable = std::nullopt, .depth = 0, .topic = {}});
  RecordingSink sink;
  svc::ServiceOptions so;
  so.online.rate_hz = 100.0;
  svc::Service service(so, sink);
  svc::RunStop stop;
  svc::RunLoopOptions o;
  svc::RunLoopResult res;
  std::thread loop([&] { res = tp::runDdsLoop(service, reader, o, stop); });

  const std::vector<Sample> data = simulated(1000);
  std::size_t written = 0;
  // Slow: one sample every 2 ms (each after a pause: the listener's inline path).
  for (std::size_t k = 0; k < 30; ++k) {
    writer.write(tp::RawMessage{"slow", data[k]});
    ++written;
    std::this_thread::sleep_for(2ms);
  }
  // Burst: three sensors interleaved as fast as the writer goes (the batched path).
  for (std::size_t k = 0; k < data.size(); ++k) {
    for (const char* id : {"a", "b", "c"}) {
      writer.write(tp::RawMessage{id, data[k]});
      ++written;
    }
  }
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (sink.total() < written && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(10ms);
  stop.stop();
  loop.join();

  EXPECT_TRUE(res.ok) << res.error;
  EXPECT_EQ(res.samples, written);
  EXPECT_EQ(sink.total(), written);
  const auto stamps = sink.stamps();
  ASSERT_EQ(stamps.size(), 4U);
  for (const auto& [id, v] : stamps) {
    const std::size_t n = id == "slow" ? 30 : data.size();
    ASSERT_EQ(v.size(), n) << id;
    for (std::size_t k = 0; k < n; ++k) ASSERT_EQ(v[k], data[k].t_ns) << id << " sample " << k;
  }
  // Every corrected sample was flushed: at least one flush, and at most two per batch (a lone
  // sample's corrected vector is flushed before the estimators run, and the batch's params and
  // status after them), so at most two per sample however the samples fell into batches (CI
  // once saw 3112 flushes for 3030 samples: lone samples on a slow machine).
  EXPECT_GE(sink.flushes(), 1U);
  EXPECT_LE(sink.flushes(), 2 * written);
}

}  // namespace
