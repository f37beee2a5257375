#include <imucal/transport/service_bridge.hpp>

#include <imucal/version.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace imucal::transport {

DdsSink::DdsSink(Participant& participant, bool reliable_corrected, const WriterOwnership& ownership)
    : params_(participant, {}, ownership),
      status_(participant, {}, ownership),
      corrected_(participant,
                 EndpointOptions{reliable_corrected ? std::optional<bool>(true) : std::nullopt, std::nullopt, {}},
                 ownership) {
  sm_.writer.assign(kVersionText, std::min(std::strlen(kVersionText), kMaxWriterLength));  // the same on every status
}

void DdsSink::onParams(const service::ParamsUpdate& p) {
  if (quiet_) return;
  pm_.sensor_id.assign(p.sensor_id);
  pm_.kind = p.kind;
  pm_.cal = p.accepted->est.cal;
  pm_.quality = p.accepted->est.quality;
  pm_.version = static_cast<std::uint32_t>(p.accepted->version);
  pm_.stamp_ns = p.accepted->est.stamp_ns;
  survive([&] { params_.write(pm_); });
}

void DdsSink::onStatus(const service::StatusUpdate& s) {
  if (quiet_) return;
  sm_.sensor_id.assign(s.sensor_id);
  sm_.kind = s.kind;
  sm_.stamp_ns = s.estimate->stamp_ns;
  sm_.state = s.state;
  sm_.reason.assign(s.reason.substr(0, kMaxReasonLength));
  sm_.estimate = s.estimate->cal;
  sm_.quality = s.estimate->quality;
  sm_.accepted_version = static_cast<std::uint32_t>(s.version);
  sm_.restarts = static_cast<std::uint32_t>(std::min<std::uint64_t>(s.restarts, UINT32_MAX));
  if (s.last_restart != nullptr) {
    sm_.restart_stamp_ns = s.last_restart->t_ns;
    sm_.restart_cause.assign(name(s.last_restart->cause));
    sm_.restart_reason.assign(s.last_restart->reason);  // cut to the IDL's bound by the writer
  } else {
    sm_.restart_stamp_ns = 0;
    sm_.restart_cause.clear();
    sm_.restart_reason.clear();
  }
  survive([&] { status_.write(sm_); });
}

void DdsSink::onCorrected(std::string_view sensor_id, const CorrectedSample& c) {
  cm_.sensor_id.assign(sensor_id);
  cm_.sample = c;
  survive([&] { corrected_.write(cm_); });
}

void DdsSink::flush() {
  survive([&] {
    corrected_.flush();
    params_.flush();
    status_.flush();
  });
}

service::RunLoopResult runDdsLoop(service::Service& svc, RawReader& reader, const service::RunLoopOptions& o,
                                  service::RunStop& stop) {
  using Clock = std::chrono::steady_clock;
  // Who processes a raw sample (docs/service.md): Cyclone calls the reader's listener on its
  // receive thread once per sample it delivers. A sample that finds the receive thread rested
  // (at least kMinIdle since the listener last returned: it had gone back to an empty socket) is
  // taken, corrected, written, flushed and then learnt right there: no hand-off to another
  // thread, lowest latency. A sample that follows the last return at once came in while that
  // thread was busy, so more may be queued behind it: the listener only wakes this thread,
  // which takes whatever has arrived in batches and flushes the corrected samples once per
  // batch, so the receive thread keeps receiving (else the socket overflows and the reliable
  // raw topic slows to its repair rate) and the batched writes leave in few datagrams.
  constexpr Clock::duration kMinIdle = std::chrono::microseconds(10);
  constexpr auto kWait = std::chrono::milliseconds(5);  // bounds a wake-up lost in a race
  service::RunLoopResult res;
  service::LoopKeeper keeper(svc, o, res);
  const auto start = Clock::now();
  std::mutex m;  // the service, res, batch, failure
  std::condition_variable cv;
  std::atomic<bool> pending{false};  // the listener saw data that nobody has taken yet
  std::atomic<Clock::rep> last_return{0};  // when the listener last returned
  std::vector<RawMessage> batch;
  batch.reserve(256);
  std::optional<std::string> failure;
  // Takes everything available, runs it through the service, flushes; called with m held.
  auto drain = [&] {
    bool any = false;
    while (!failure) {
      pending.store(false, std::memory_order_relaxed);
      batch.clear();
      try {
        if (reader.take(batch, 256) == 0) break;
      } catch (const std::exception& e) {
        failure = std::string("imucal/raw: ") + e.what();
        break;
      }
      try {
        const bool lone = batch.size() == 1;  // its corrected vector leaves before the estimators run
        for (const RawMessage& s : batch) {
          svc.update(s.sensor_id, s.sample, 0, lone);
          ++res.samples;
        }
      } catch (const std::exception& e) {  // never through Cyclone's C frames (the listener)
        failure = std::string("service: ") + e.what();
        break;
      }
      any = true;
    }
    if (any) svc.flush();
  };
  auto nowTicks = [] { return Clock::now().time_since_epoch().count(); };
  reader.onDataAvailable([&] {
    pending.store(true, std::memory_order_release);
    bool drained = false;
    if (Clock::duration(nowTicks() - last_return.load(std::memory_order_relaxed)) >= kMinIdle) {
      std::unique_lock<std::mutex> lock(m, std::try_to_lock);
      if (lock.owns_lock()) {
        drain();
        drained = true;
      }
    }
    if (!drained) cv.notify_one();  // cheap while this thread is busy draining (no waiter)
    last_return.store(nowTicks(), std::memory_order_relaxed);
  });
  {
    std::unique_lock<std::mutex> lock(m);
    while (!stop.stopped() && !failure) {
      if (o.duration_s > 0.0 && Clock::now() - start >= std::chrono::duration<double>(o.duration_s)) break;
      drain();  // also a sweep: data that arrived before the listener was set, or a lost wake-up
      if (!keeper.poll()) break;
      cv.wait_for(lock, kWait, [&] { return pending.load(std::memory_order_acquire) || stop.stopped(); });
    }
  }
  reader.onDataAvailable(nullptr);  // returns once a call in progress has ended
  if (failure) {
    res.ok = false;
    res.error = *failure;
  }
  res.stopped = stop.stopped();
  if (res.ok) (void)keeper.save();
  if (o.on_tick) o.on_tick(svc, true);
  return res;
}

}  // namespace imucal::transport
