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

const char* name(CorrectedOutput c) {
  switch (c) {
    case CorrectedOutput::sample: return "sample";
    case CorrectedOutput::batch: return "batch";
    case CorrectedOutput::both: return "both";
    case CorrectedOutput::none: return "none";
  }
  return "sample";
}

std::optional<CorrectedOutput> parseCorrectedOutput(std::string_view text) {
  for (CorrectedOutput c : {CorrectedOutput::sample, CorrectedOutput::batch, CorrectedOutput::both, CorrectedOutput::none}) {
    if (text == name(c)) return c;
  }
  return std::nullopt;
}

DdsSink::DdsSink(Participant& participant, bool reliable_corrected, const WriterOwnership& ownership)
    : DdsSink(participant, DdsSinkOptions{.reliable_corrected = reliable_corrected, .ownership = ownership}) {}

DdsSink::DdsSink(Participant& participant, DdsSinkOptions options)
    : o_(std::move(options)), params_(participant, {}, o_.ownership), status_(participant, {}, o_.ownership) {
  // Both corrected topics through the same EndpointOptions (and Traits<CorrectedBatchMessage>
  // takes Traits<CorrectedMessage>'s QoS): whatever applies to one applies to the other.
  const EndpointOptions corrected{o_.reliable_corrected ? std::optional<bool>(true) : std::nullopt, std::nullopt, {}};
  if (o_.corrected == CorrectedOutput::sample || o_.corrected == CorrectedOutput::both) {
    corrected_.emplace(participant, corrected, o_.ownership);
  }
  if (o_.corrected == CorrectedOutput::batch || o_.corrected == CorrectedOutput::both) {
    if (std::string why = sensorIdProblem(o_.batch_group); !why.empty()) throw Error("the batch group: " + why, 0);
    corrected_batch_.emplace(participant, corrected, o_.ownership);
    batch_.group = o_.batch_group;
    batch_.samples.reserve(kCorrectedBatchMax);
  }
  sm_.writer.assign(kVersionText, std::min(std::strlen(kVersionText), kMaxWriterLength));  // the same on every status
}

DdsSink::~DdsSink() { sendHeld(); }

std::int64_t DdsSink::now() const {
  if (o_.clock_ns) return o_.clock_ns();
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void DdsSink::writeBatch() {
  if (batch_.samples.empty()) return;
  survive([&] { corrected_batch_->write(batch_); });
  batch_.samples.clear();  // keeps the capacity (and a write error loses this batch, counted)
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
  if (corrected_) {
    cm_.sensor_id.assign(sensor_id);
    cm_.sample = c;
    survive([&] { corrected_->write(cm_); });
  }
  if (corrected_batch_) {
    if (batch_.samples.empty()) batch_first_ns_ = now();
    CorrectedMessage& m = batch_.samples.emplace_back();  // within the reserved capacity
    m.sensor_id.assign(sensor_id);
    m.sample = c;
    if (batch_.samples.size() == kCorrectedBatchMax) writeBatch();  // a full batch leaves at once
  }
}

void DdsSink::flush() {
  if (corrected_batch_ && !batch_.samples.empty() && now() - batch_first_ns_ >= o_.batch_hold.count()) writeBatch();
  survive([&] {
    if (corrected_batch_) corrected_batch_->flush();
    if (corrected_) corrected_->flush();
    params_.flush();
    status_.flush();
  });
}

void DdsSink::sendHeld() {
  writeBatch();
  flush();
}

service::RunLoopResult runDdsLoop(service::Service& svc, RawReader& reader, const service::RunLoopOptions& o,
                                  service::RunStop& stop, RawBatchReader* batches, std::chrono::nanoseconds tick) {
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
  // Bounds a wake-up lost in a race, and how long a held corrected batch waits without data.
  const auto kWait = std::max<std::chrono::nanoseconds>(tick, std::chrono::microseconds(100));
  service::RunLoopResult res;
  service::LoopKeeper keeper(svc, o, res);
  const auto start = Clock::now();
  std::mutex m;  // the service, res, batch, failure
  std::condition_variable cv;
  std::atomic<bool> pending{false};  // the listener saw data that nobody has taken yet
  std::atomic<Clock::rep> last_return{0};  // when the listener last returned
  std::vector<RawMessage> batch;
  batch.reserve(256);
  std::vector<RawBatchMessage> taken_batches;  // imucal/raw_batch
  taken_batches.reserve(8);
  std::optional<std::string> failure;
  // Takes up to max messages of r into out: false when none came or the take failed (failure says why).
  auto takeSome = [&](auto& r, auto& out, std::size_t max, const char* topic) {
    pending.store(false, std::memory_order_relaxed);
    out.clear();
    try {
      return r.take(out, max) > 0;
    } catch (const std::exception& e) {
      failure = std::string(topic) + ": " + e.what();
      return false;
    }
  };
  // Runs samples through the service (lone: its corrected vector leaves before the estimators
  // run): false when the service threw (failure says why).
  auto feed = [&](const std::vector<RawMessage>& samples, bool lone) {
    try {
      for (const RawMessage& s : samples) {
        svc.update(s.sensor_id, s.sample, 0, lone);
        ++res.samples;
      }
      return true;
    } catch (const std::exception& e) {  // never through Cyclone's C frames (the listener)
      failure = std::string("service: ") + e.what();
      return false;
    }
  };
  // Takes everything available, runs it through the service, flushes; called with m held.
  auto drain = [&] {
    bool any = false;
    while (!failure && takeSome(reader, batch, 256, "imucal/raw") && feed(batch, batch.size() == 1)) any = true;
    // imucal/raw_batch: a few batches at a time.
    while (batches != nullptr && !failure && takeSome(*batches, taken_batches, 8, "imucal/raw_batch")) {
      for (const RawBatchMessage& b : taken_batches) {
        if (!feed(b.samples, taken_batches.size() == 1 && b.samples.size() == 1)) break;
      }
      if (failure) break;
      any = true;
    }
    if (any) svc.flush();
    return any;
  };
  auto nowTicks = [] { return Clock::now().time_since_epoch().count(); };
  const auto on_data = [&] {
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
  };
  reader.onDataAvailable(on_data);
  if (batches != nullptr) batches->onDataAvailable(on_data);
  {
    std::unique_lock<std::mutex> lock(m);
    while (!stop.stopped() && !failure) {
      if (o.duration_s > 0.0 && Clock::now() - start >= std::chrono::duration<double>(o.duration_s)) break;
      // Also a sweep: data that arrived before the listener was set, or a lost wake-up. Without
      // data, the flush sends a held corrected batch that is due (DdsSinkOptions::batch_hold).
      if (!drain()) svc.flush();
      if (!keeper.poll()) break;
      cv.wait_for(lock, kWait, [&] { return pending.load(std::memory_order_acquire) || stop.stopped(); });
    }
  }
  reader.onDataAvailable(nullptr);  // returns once a call in progress has ended
  if (batches != nullptr) batches->onDataAvailable(nullptr);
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
