#include "dds_sink.hpp"

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace imucal::app {

namespace {

Sensor sensorOf(Kind k) {
  return k == Kind::accel ? Sensor::accel : (k == Kind::gyro ? Sensor::gyro : Sensor::mag);
}

void fill(transport::Calibration& c, transport::Quality& q, Kind k, const KindEstimate& e) {
  if (k == Kind::gyro) {
    c.A = Mat3::Identity();
    c.b = Vec3::Zero();
    c.radius = 0.0;
    c.A_std = Mat3::Zero();
    c.b_std = Vec3::Zero();
  } else {
    c.A = e.cal.A;
    c.b = e.cal.b;
    c.radius = e.cal.radius;
    c.A_std = e.A_std;
    c.b_std = e.b_std;
  }
  c.gyro_bias_dps = e.gyro_bias_dps;
  c.gyro_scale = e.gyro_scale;
  c.gyro_bias_std_dps = e.gyro_bias_std_dps;
  c.gyro_scale_std = e.gyro_scale_std;
  q.coverage = e.quality.coverage;
  q.residual = e.quality.residual;
  q.samples = e.quality.samples;
}

}  // namespace

DdsSink::DdsSink(transport::Participant& participant, bool reliable_corrected)
    : params_(participant),
      status_(participant),
      corrected_(participant, transport::EndpointOptions{reliable_corrected ? std::optional<bool>(true) : std::nullopt,
                                                         std::nullopt}) {}

void DdsSink::failed(const std::exception& e) {
  if (errors_++ == 0) first_error_ = e.what();
}

void DdsSink::onParams(const ParamsUpdate& p) {
  pm_.sensor_id.assign(p.sensor_id);
  pm_.kind = sensorOf(p.kind);
  fill(pm_.cal, pm_.quality, p.kind, p.accepted->est);
  pm_.version = static_cast<std::uint32_t>(p.accepted->version);
  pm_.stamp_ns = p.accepted->est.stamp_ns;
  try {
    params_.write(pm_);
  } catch (const std::exception& e) {
    failed(e);
  }
}

void DdsSink::onStatus(const StatusUpdate& s) {
  sm_.sensor_id.assign(s.sensor_id);
  sm_.kind = sensorOf(s.kind);
  sm_.stamp_ns = s.estimate->stamp_ns;
  sm_.state = s.state;
  sm_.reason.assign(s.reason.substr(0, transport::kMaxReasonLength));
  fill(sm_.estimate, sm_.quality, s.kind, *s.estimate);
  sm_.accepted_version = static_cast<std::uint32_t>(s.version);
  try {
    status_.write(sm_);
  } catch (const std::exception& e) {
    failed(e);
  }
}

void DdsSink::onCorrected(const CorrectedSample& c) {
  cm_.sensor_id.assign(c.sensor_id);
  cm_.stamp_ns = c.stamp_ns;
  cm_.accel_g = c.accel_g;
  cm_.accel_unit = c.accel_unit;
  cm_.gyro_rad_s = c.gyro_rad_s;
  cm_.mag_uT = c.mag_uT;
  cm_.mag_unit = c.mag_unit;
  cm_.present = c.present;
  cm_.accel_accepted = c.accepted[0];
  cm_.gyro_accepted = c.accepted[1];
  cm_.mag_accepted = c.accepted[2];
  try {
    corrected_.write(cm_);
  } catch (const std::exception& e) {
    failed(e);
  }
}

void DdsSink::flush() {
  try {
    corrected_.flush();
    params_.flush();
    status_.flush();
  } catch (const std::exception& e) {
    failed(e);
  }
}

RunLoopResult runDdsLoop(Service& service, transport::RawReader& reader, const RunLoopOptions& o,
                         RunStop& stop) {
  using Clock = std::chrono::steady_clock;
  // Flush rule for the corrected samples (batched writes): at once when the last flush is older
  // than kQuiet (a sample after a pause: lowest latency), else after kBatch samples, else by
  // this thread within about kGather. Cyclone calls the listener once per sample as it delivers
  // a packet, so flushing on every call would send one datagram per sample (docs/dds.md).
  constexpr auto kQuiet = std::chrono::microseconds(200);
  constexpr auto kGather = std::chrono::milliseconds(1);
  constexpr std::size_t kBatch = 64;
  RunLoopResult res;
  LoopKeeper keeper(service, o, res);
  const auto start = Clock::now();
  std::mutex m;  // everything below; the listener runs on Cyclone's receive thread
  std::condition_variable cv;
  std::vector<transport::RawMessage> batch;
  batch.reserve(256);
  std::optional<std::string> failure;
  std::size_t unflushed = 0;
  Clock::time_point last_flush = start;
  bool wake_armed = false;  // this thread waits and wants to hear of unflushed samples
  auto flush = [&](Clock::time_point now) {
    service.flush();
    unflushed = 0;
    last_flush = now;
  };
  // Takes everything available and runs it through the service; called with m held.
  auto drain = [&] {
    while (!failure) {
      batch.clear();
      try {
        if (reader.take(batch, 256) == 0) break;
      } catch (const std::exception& e) {
        failure = std::string("imucal/raw: ") + e.what();
        cv.notify_all();
        break;
      }
      for (const transport::RawMessage& s : batch) {
        service.update(s.sensor_id, s.sample);
        ++res.samples;
      }
      unflushed += batch.size();
    }
  };
  reader.onDataAvailable([&] {
    const std::lock_guard<std::mutex> lock(m);
    const auto before = last_flush;
    drain();
    if (unflushed == 0) return;
    const auto now = Clock::now();
    if (unflushed >= kBatch || now - before >= kQuiet) {
      flush(now);
    } else if (wake_armed) {
      wake_armed = false;
      cv.notify_one();
    }
  });
  {
    std::unique_lock<std::mutex> lock(m);
    while (!stop.stopped() && !failure) {
      if (o.duration_s > 0.0 && Clock::now() - start >= std::chrono::duration<double>(o.duration_s)) break;
      drain();  // a sweep: data that arrived before the listener was set, or a missed notification
      if (unflushed > 0) flush(Clock::now());
      if (!keeper.poll()) break;
      wake_armed = true;
      cv.wait_for(lock, std::chrono::milliseconds(50),
                  [&] { return unflushed > 0 || failure.has_value() || stop.stopped(); });
      wake_armed = false;
      if (unflushed > 0) cv.wait_for(lock, kGather, [&] { return failure.has_value() || stop.stopped(); });
    }
    if (unflushed > 0) flush(Clock::now());
  }
  reader.onDataAvailable(nullptr);  // returns once a call in progress has ended
  if (failure) {
    res.ok = false;
    res.error = *failure;
  }
  res.stopped = stop.stopped();
  if (res.ok) (void)keeper.save();
  if (o.on_tick) o.on_tick(service, true);
  return res;
}

}  // namespace imucal::app
