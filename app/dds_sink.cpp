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
  RunLoopResult res;
  LoopKeeper keeper(service, o, res);
  const auto start = Clock::now();
  std::mutex m;  // the service, res, batch, failure
  std::condition_variable failed_cv;
  std::vector<transport::RawMessage> batch;
  batch.reserve(256);
  std::optional<std::string> failure;
  // Takes everything available and runs it through the service; called with m held.
  auto drain = [&] {
    while (!failure) {
      batch.clear();
      try {
        if (reader.take(batch, 256) == 0) break;
      } catch (const std::exception& e) {
        failure = std::string("imucal/raw: ") + e.what();
        failed_cv.notify_all();
        break;
      }
      for (const transport::RawMessage& s : batch) {
        service.update(s.sensor_id, s.sample);
        ++res.samples;
      }
      service.flush();
    }
  };
  reader.onDataAvailable([&] {
    const std::lock_guard<std::mutex> lock(m);
    drain();
  });
  {
    std::unique_lock<std::mutex> lock(m);
    while (!stop.stopped() && !failure) {
      if (o.duration_s > 0.0 && Clock::now() - start >= std::chrono::duration<double>(o.duration_s)) break;
      drain();  // a sweep: data that arrived before the listener was set, or a missed notification
      if (!keeper.poll()) break;
      failed_cv.wait_for(lock, std::chrono::milliseconds(50));
    }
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
