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
