#include <imucal/service/service.hpp>

#include <imucal/service/text.hpp>

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

namespace imucal::service {

namespace {

constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::min();

constexpr std::uint8_t bit(Channel c) { return static_cast<std::uint8_t>(c); }

/// The accel/mag estimate (standard deviations from the covariance of θ).
CalibrationEstimate fromEllipsoid(const OnlineEllipsoid& e) {
  return {calibrationOf(e.estimate()), qualityOf(e.estimate()), 0};
}

/// The gyro estimate with the temperature model its input was pre-corrected by (gyro_temperature.hpp).
CalibrationEstimate fromGyro(const GyroFilter& g, const std::optional<GyroTemperature>& t) {
  CalibrationEstimate k;
  k.cal = calibrationOf(g.estimate(), t ? &*t : nullptr);
  k.quality.samples = static_cast<double>(g.counters().predictions);
  return k;
}

/// Largest |new − old| / std_new over the parameters of the kind.
double largestMove(Sensor k, const Calibration& cand, const Calibration& acc) {
  double worst = 0.0;
  const auto move = [&worst](double a, double b, double sd) {
    const double d = std::abs(a - b);
    worst = std::max(worst, sd > 0.0 ? d / sd : (d > 0.0 ? std::numeric_limits<double>::infinity() : 0.0));
  };
  if (k == Sensor::gyro) {
    for (int i = 0; i < 3; ++i) {
      move(cand.gyro_bias_dps(i), acc.gyro_bias_dps(i), cand.gyro_bias_std_dps(i));
      move(cand.gyro_scale(i), acc.gyro_scale(i), cand.gyro_scale_std(i));
      move(cand.gyro_temp_slope_dps_per_c(i), acc.gyro_temp_slope_dps_per_c(i), cand.gyro_temp_slope_std_dps_per_c(i));
    }
    return worst;
  }
  for (int i = 0; i < 3; ++i) {
    move(cand.b(i), acc.b(i), cand.b_std(i));
    for (int j = i; j < 3; ++j) move(cand.A(i, j), acc.A(i, j), cand.A_std(i, j));
  }
  return worst;
}

const OnlineEllipsoid* ellipsoidOf(const OnlineRun& run, Sensor k) {
  if (k == Sensor::accel) return run.accel ? &*run.accel : nullptr;
  if (k == Sensor::mag) return run.mag ? &*run.mag : nullptr;
  return nullptr;
}

/// The present channels of s with a finite component beyond the full scale fs, as Channel bits
/// (NaN and infinity are nonFiniteChannels').
std::uint8_t outOfRangeChannels(const Sample& s, const FullScale& fs) {
  std::uint8_t far = 0;
  const auto check = [&](Channel c, const Vec3& v, double max) {
    if (s.has(c) && v.allFinite() && v.cwiseAbs().maxCoeff() > max) far = static_cast<std::uint8_t>(far | bit(c));
  };
  check(Channel::accel, s.accel_g, fs.accel_g);
  check(Channel::gyro, s.gyro_dps, fs.gyro_dps);
  check(Channel::mag, s.mag_uT, fs.mag_uT);
  return far;
}

/// Stamps the service handles, raw and after its offset [ns]: within ±(2^62 − 1) (±146 years),
/// so the difference of any two is an int64 (the pipeline's and the service's time steps).
constexpr std::int64_t kMaxStamp_ns = (std::int64_t{1} << 62) - 1;
bool stampOk(std::int64_t t) { return t >= -kMaxStamp_ns && t <= kMaxStamp_ns; }

/// t − since ≥ period without overflow (t, since within kMaxStamp_ns; since may be kNever).
bool elapsed(std::int64_t t, std::int64_t since, std::int64_t period) {
  std::int64_t d = 0;
  if (__builtin_sub_overflow(t, since, &d)) return t > since;
  return d >= period;
}

/// The estimator's latest restart with its stamp in the source's time (the pipeline's time less
/// the offset the service adds after a clock jump), if any.
std::optional<RestartEvent> restartInSourceTime(const OnlineEllipsoid& e, std::int64_t offset_ns) {
  std::optional<RestartEvent> r = e.lastRestart();
  if (r && !__builtin_sub_overflow(r->t_ns, offset_ns, &r->t_ns)) return r;
  return e.lastRestart();
}

/// corrected mag [µT] = A·(m − b)·scale: the field asked for, or the ellipsoid's own size in µT.
double magScale(const Calibration& c, double field_uT) {
  return (field_uT > 0.0 ? field_uT : c.ellipsoid().sensorRadius()) / c.radius;
}

}  // namespace

struct Service::Imu {
  Imu(std::string id_, std::uint8_t ch, const OnlineSettings& settings) : id(std::move(id_)), pipe(settings, ch) {}
  std::string id;
  OnlinePipeline pipe;  ///< its channels(): those seen so far (a channel may appear later)
  std::array<Accepted, 3> acc;
  std::int64_t last_status_ns = kNever;
  std::int64_t last_gyro_ns = kNever;
  std::int64_t last_t_ns = kNever;  ///< pipeline time of the last sample
  std::int64_t offset_ns = 0;       ///< added to the sample's time (time jumps backwards, restarts)
  double mag_scale = 1.0;           ///< corrected mag [µT] = A·(m − b)·mag_scale
  std::uint64_t nonfinite = 0;      ///< samples with a NaN or infinity (the estimators reject them)
  std::uint64_t out_of_range = 0;   ///< samples with a channel left out as out of range
  std::int64_t last_seen_ns = 0;    ///< the service's clock at its last sample (idle expiry)
  bool unsaved = true;              ///< changed since the last saveChanged()
  bool in_saved = false;            ///< in the last saveChanged()
  [[nodiscard]] bool calibrated() const { return acc[0].valid || acc[1].valid || acc[2].valid; }
  /// The sensor is estimated here (the gyro filter also needs the accelerometer).
  [[nodiscard]] bool has(Sensor k) const {
    const std::uint8_t channels = pipe.channels();
    const bool own = (channels & bit(channelOf(k))) != 0;
    return k == Sensor::gyro ? own && (channels & bit(Channel::accel)) != 0 : own;
  }
};

std::optional<std::string> ServiceOptions::validate() const {
  if (auto why = online.validate()) return why;
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(change_fraction)) return "change_fraction must be a finite number above 0";
  if (!positive(status_period_s) || !positive(gyro_decide_period_s) || status_period_s > 1e6 ||
      gyro_decide_period_s > 1e6) {
    return "status_period_s and gyro_decide_period_s must be above 0 and at most 1e6 s [s]";
  }
  if (!positive(gyro_gate.bias_std_max_dps) || !positive(gyro_gate.scale_std_max)) {
    return "the gyro gate's bias and scale std thresholds must be finite and above 0";
  }
  if (!std::isfinite(mag_field_uT) || mag_field_uT < 0.0) return "mag_field_uT must be 0 (the ellipsoid's size) or above";
  if (!positive(full_scale.accel_g) || !positive(full_scale.gyro_dps) || !positive(full_scale.mag_uT)) {
    return "the full scale of every kind must be finite and above 0 [g, deg/s, uT]";
  }
  if (max_sensors < 1) return "max_sensors must be at least 1";
  const auto nonneg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!nonneg(idle_uncalibrated_s) || !nonneg(idle_calibrated_s)) {
    return "the idle times must be finite and 0 (never) or above [s]";
  }
  if (save_min_samples < 0) return "save_min_samples must be 0 or above";
  return std::nullopt;
}

Service::Service(const ServiceOptions& options, ServiceSink& sink) : options_(options), sink_(sink) {
  assert(!options.validate());
}
Service::~Service() = default;

std::int64_t Service::now() const {
  if (options_.clock_ns) return options_.clock_ns();
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void Service::notice(const std::string& what) const {
  if (options_.on_notice) options_.on_notice(what);
}

Service::Imu* Service::sensorFor(std::string_view id, std::uint8_t channels) {
  if (last_ != nullptr && last_->id == id) return last_;
  auto it = sensors_.find(std::string(id));
  if (it != sensors_.end()) {
    last_ = it->second.get();
    return last_;
  }
  // A new id: checked once here (an id in sensors_ passed), refused ids counted per sample and
  // told once each, for the first kReportedIds.
  if (auto why = checkSensorId(id)) {
    ++drops_.bad_id;
    const std::string key(id.substr(0, kMaxSensorIdBytes + 1));
    if (reported_bad_.size() < kReportedIds &&
        std::find(reported_bad_.begin(), reported_bad_.end(), key) == reported_bad_.end()) {
      reported_bad_.push_back(key);
      notice(*why + "; its samples are dropped and counted" +
             (reported_bad_.size() == kReportedIds ? " (further bad ids are counted, not told)" : ""));
    }
    return nullptr;
  }
  if (options_.owns && !options_.owns(id)) {  // another shard's: no state, not counted as refused
    ++drops_.other_shard;
    return nullptr;
  }
  if (order_.size() >= options_.max_sensors) {
    // Room from idle sensors, at most once a second of the service's clock (a sweep is O(sensors)).
    const std::int64_t t = now();
    if (elapsed(t, last_sweep_ns_, 1'000'000'000) || drops_.over_cap == 0) {
      last_sweep_ns_ = t;
      expireIdle();
    }
    if (order_.size() >= options_.max_sensors) {
      if (drops_.over_cap == 0 || reported_over_cap_ < kReportedIds) {
        ++reported_over_cap_;
        notice("sensor id '" + terminalSafe(id) + "' refused: " + std::to_string(options_.max_sensors) +
               " sensors are live (--max-sensors); its samples are dropped and counted" +
               (reported_over_cap_ == kReportedIds ? " (further refused ids are counted, not told)" : ""));
      }
      ++drops_.over_cap;
      return nullptr;
    }
  }
  const std::uint8_t ch = static_cast<std::uint8_t>(channels | bit(Channel::time));
  auto s = std::make_unique<Imu>(std::string(id), ch, options_.online);
  if (!adopted_.empty()) {  // what the owner published before this sensor's first sample here
    if (auto ad = adopted_.find(s->id); ad != adopted_.end()) {
      s->acc = ad->second;
      if (s->acc[index(Sensor::mag)].valid) s->mag_scale = magScale(s->acc[index(Sensor::mag)].est.cal, options_.mag_field_uT);
      adopted_.erase(ad);
    }
  }
  Imu* p = s.get();
  sensors_.emplace(p->id, std::move(s));
  order_.push_back(p);
  last_ = p;
  return p;
}

std::size_t Service::expireIdle() {
  const std::int64_t t = now();
  const auto idle = [&](const Imu& s) {
    const double limit_s = s.calibrated() ? options_.idle_calibrated_s : options_.idle_uncalibrated_s;
    return limit_s > 0.0 && elapsed(t, s.last_seen_ns, static_cast<std::int64_t>(std::min(limit_s, 9e9) * 1e9));
  };
  std::size_t gone = 0;
  std::erase_if(order_, [&](Imu* s) {
    if (!idle(*s)) return false;
    if (last_ == s) last_ = nullptr;
    sink_.onForgotten(s->id);
    sensors_.erase(sensors_.find(s->id));  // deletes *s
    ++gone;
    return true;
  });
  drops_.expired += gone;
  return gone;
}

void Service::update(std::string_view sensor_id, const Sample& raw, std::uint8_t channels, bool flush_corrected) {
  if (!raw.has(Channel::time)) {
    ++drops_.no_stamp;
    return;
  }
  if (!stampOk(raw.t_ns)) {
    ++drops_.bad_stamp;
    return;
  }
  Imu* const found = sensorFor(sensor_id, channels != 0 ? channels : raw.present);
  if (found == nullptr) return;
  Imu& s = *found;
  s.unsaved = true;  // its estimators change (saveChanged)
  // The pipeline needs increasing time: a stamp at or before the last one (a restarted source,
  // a clock reset) continues one nominal step after it. A stamp whose time would leave
  // ±kMaxStamp_ns is dropped (counted).
  std::int64_t t = 0;
  if (__builtin_add_overflow(raw.t_ns, s.offset_ns, &t) || !stampOk(t)) {
    ++drops_.bad_stamp;
    return;
  }
  std::int64_t offset = s.offset_ns;
  if (s.last_t_ns != kNever && t <= s.last_t_ns) {
    const auto step = static_cast<std::int64_t>(1e9 / options_.online.rate_hz);
    if (__builtin_add_overflow(s.last_t_ns, step, &t) || !stampOk(t) || __builtin_sub_overflow(t, raw.t_ns, &offset)) {
      ++drops_.bad_stamp;
      return;
    }
  }
  s.offset_ns = offset;
  s.last_t_ns = t;
  s.last_seen_ns = now();
  if (elapsed(s.last_seen_ns, last_sweep_ns_, 1'000'000'000)) {
    last_sweep_ns_ = s.last_seen_ns;
    (void)expireIdle();  // never s: it was seen just now
  }
  // A channel beyond its full scale is left out here, before the estimators and the correction
  // (a NaN reaches the estimators, which reject and count it).
  Sample in = raw;
  if (const std::uint8_t far = outOfRangeChannels(raw, options_.full_scale); far != 0) {
    in.present = static_cast<std::uint8_t>(in.present & ~far);
    ++s.out_of_range;
  }
  Sample x = in;
  x.t_ns = t;
  // Corrected with the calibration accepted before this sample, and sent before the estimators
  // take it: its latency does not include theirs (a solve every 25..100 samples).
  // A channel correct() left out holds a NaN or an infinity: the estimators reject the sample
  // (and count it) too.
  if (correct(s, in) != 0) ++s.nonfinite;
  if (flush_corrected) sink_.flush();
  const PipelineChanges changed = s.pipe.update(x);
  const OnlineRun& run = s.pipe.run();
  // A solve, a restart, or the drift model's covariance growth at rest (which can end `calibrated`).
  if (changed.changed(Sensor::accel)) decideEllipsoid(s, Sensor::accel, raw.t_ns);
  if (changed.changed(Sensor::mag)) decideEllipsoid(s, Sensor::mag, raw.t_ns);
  if (changed.restarted(Sensor::accel) || changed.restarted(Sensor::mag)) {
    // Told now, not at the next period: a notice per restart and a status report with it.
    if (changed.restarted(Sensor::accel)) noticeRestart(s, Sensor::accel);
    if (changed.restarted(Sensor::mag)) noticeRestart(s, Sensor::mag);
    s.last_status_ns = kNever;
  }
  if (run.gyro && (s.last_gyro_ns == kNever || raw.t_ns < s.last_gyro_ns ||
                   elapsed(raw.t_ns, s.last_gyro_ns, static_cast<std::int64_t>(options_.gyro_decide_period_s * 1e9)))) {
    s.last_gyro_ns = raw.t_ns;
    decideGyro(s, raw.t_ns);
  }
  if (s.last_status_ns == kNever || raw.t_ns < s.last_status_ns ||
      elapsed(raw.t_ns, s.last_status_ns, static_cast<std::int64_t>(options_.status_period_s * 1e9))) {
    s.last_status_ns = raw.t_ns;
    emitStatus(s, raw.t_ns);
  }
}

void Service::decideEllipsoid(Imu& s, Sensor k, std::int64_t t_ns) {
  if (following_) return;  // the owner decides (adopt())
  const OnlineEllipsoid* e = ellipsoidOf(s.pipe.run(), k);
  Accepted& a = s.acc[index(k)];
  bool changed = false;
  if (e->estimate().state == OnlineState::calibrated) {
    CalibrationEstimate cand = fromEllipsoid(*e);
    cand.stamp_ns = t_ns;
    if (!a.valid || !a.current || largestMove(k, cand.cal, a.est.cal) > options_.change_fraction) {
      a.valid = true;
      a.current = true;
      a.est = cand;
      changed = true;
    }
  } else if (a.valid && a.current) {
    a.current = false;  // keeps the accepted calibration in use, marked as no longer confirmed
    changed = true;
  }
  if (!changed) return;
  nextVersion(s, k, a);
  ++changes_;
  if (k == Sensor::mag) s.mag_scale = magScale(a.est.cal, options_.mag_field_uT);
  sink_.onParams(ParamsUpdate{s.id, k, &a, k == Sensor::mag ? s.mag_scale : 1.0});
}

void Service::noticeRestart(const Imu& s, Sensor k) {
  const OnlineEllipsoid* e = ellipsoidOf(s.pipe.run(), k);
  if (e == nullptr || !e->lastRestart() || reported_restarts_ >= kReportedRestarts) return;
  ++reported_restarts_;
  const RestartEvent& r = *e->lastRestart();
  char t[40];
  std::snprintf(t, sizeof t, "%.3f", static_cast<double>(r.t_ns - s.offset_ns) * 1e-9);
  const Accepted& a = s.acc[index(k)];
  notice("sensor '" + terminalSafe(s.id) + "' " + name(k) + ": the estimator restarted at t = " + t + " s (" +
         name(r.cause) + "): " + terminalSafe(r.reason) +
         (a.valid ? "; the accepted calibration (version " + std::to_string(a.version) +
                        ") stays in use, marked not current, until a new one passes"
                  : "") +
         (reported_restarts_ == kReportedRestarts ? " (further restarts are counted, not told)" : ""));
}

void Service::decideGyro(Imu& s, std::int64_t t_ns) {
  if (following_) return;
  const GyroFilter& g = *s.pipe.run().gyro;
  Accepted& a = s.acc[index(Sensor::gyro)];
  const GyroEstimate e = g.estimate();
  const bool good = gyroVerdict(e, options_.gyro_gate).state == OnlineState::calibrated;
  bool changed = false;
  if (good) {
    CalibrationEstimate cand = fromGyro(g, s.pipe.run().gyro_temp);
    cand.stamp_ns = t_ns;
    if (!a.valid || !a.current || largestMove(Sensor::gyro, cand.cal, a.est.cal) > options_.change_fraction) {
      a.valid = true;
      a.current = true;
      a.est = cand;
      changed = true;
    }
  } else if (a.valid && a.current) {
    a.current = false;
    changed = true;
  }
  if (!changed) return;
  nextVersion(s, Sensor::gyro, a);
  ++changes_;
  sink_.onParams(ParamsUpdate{s.id, Sensor::gyro, &a, 1.0});
}

std::uint8_t Service::correct(const Imu& s, const Sample& raw) {
  Correction k;
  for (Sensor kind : kSensors) {
    const Accepted& a = s.acc[index(kind)];
    if (a.valid) k.cal[index(kind)] = &a.est.cal;
  }
  k.mag_scale = s.mag_scale;
  const CorrectedSample c = imucal::correct(raw, k);
  sink_.onCorrected(s.id, c);
  return static_cast<std::uint8_t>(raw.present & ~c.present);
}

void Service::emitStatus(Imu& s, std::int64_t t_ns) {
  const OnlineRun& run = s.pipe.run();
  for (Sensor k : kSensors) {
    if (!s.has(k)) continue;
    CalibrationEstimate est;
    OnlineState state = OnlineState::collecting;
    std::string gyro_reason;
    std::string_view reason;  // into the estimator's own text (no copy: issue 21's hot path)
    std::uint64_t restarts = 0;
    std::optional<RestartEvent> last;
    if (const OnlineEllipsoid* e = ellipsoidOf(run, k)) {
      est = fromEllipsoid(*e);
      state = e->estimate().state;
      reason = e->estimate().reason;
      restarts = e->counters().restarts;
      last = restartInSourceTime(*e, s.offset_ns);
    } else if (k == Sensor::gyro) {
      if (!run.gyro) {
        reason = run.mag ? "waiting for the accelerometer and magnetometer calibrations"
                         : "waiting for the accelerometer calibration";
      } else {
        est = fromGyro(*run.gyro, run.gyro_temp);
        GyroVerdict v = gyroVerdict(run.gyro->estimate(), options_.gyro_gate);
        state = v.state;
        gyro_reason = std::move(v.reason);
        reason = gyro_reason;
      }
    }
    est.stamp_ns = t_ns;
    sink_.onStatus(StatusUpdate{s.id, k, state, reason, &est, s.acc[index(k)].version, restarts,
                                last ? &*last : nullptr});
  }
}

void Service::finish() {
  for (Imu* s : order_) {
    s->unsaved = true;
    s->pipe.finish();
    for (Sensor k : {Sensor::accel, Sensor::mag}) {
      if (ellipsoidOf(s->pipe.run(), k) != nullptr) decideEllipsoid(*s, k, s->last_t_ns - s->offset_ns);
    }
    if (s->pipe.run().gyro) decideGyro(*s, s->last_t_ns - s->offset_ns);
    emitStatus(*s, s->last_t_ns - s->offset_ns);
  }
}

std::vector<Service::Imu*> Service::savedSensors() const {
  // Every sensor with an accepted calibration; of the others, those with save_min_samples
  // samples, at most save_uncalibrated_max of them (the most samples first): a stream of ids
  // that never calibrate cannot grow the file (~13 KB of JSON per sensor).
  std::vector<const Imu*> unsure;
  for (const Imu* s : order_) {
    if (!s->calibrated() && s->pipe.samples() >= options_.save_min_samples) unsure.push_back(s);
  }
  if (unsure.size() > options_.save_uncalibrated_max) {
    std::nth_element(unsure.begin(), unsure.begin() + static_cast<std::ptrdiff_t>(options_.save_uncalibrated_max),
                     unsure.end(), [](const Imu* a, const Imu* b) { return a->pipe.samples() > b->pipe.samples(); });
    unsure.resize(options_.save_uncalibrated_max);
  }
  std::sort(unsure.begin(), unsure.end());
  std::vector<Imu*> out;
  for (Imu* s : order_) {
    if (s->calibrated() || std::binary_search(unsure.begin(), unsure.end(), s)) out.push_back(s);
  }
  return out;
}

SensorState Service::snapshotOf(const Imu& s) {
  SensorState ss;
  ss.id = s.id;
  ss.channels = s.pipe.channels();
  ss.samples = s.pipe.samples();
  ss.accepted = s.acc;
  const OnlineRun& run = s.pipe.run();
  if (run.accel) ss.accel = run.accel->saveState();
  if (run.mag) ss.mag = run.mag->saveState();
  if (run.gyro) ss.gyro = run.gyro->saveState();
  if (run.gyro_temp) ss.gyro_temp = run.gyro_temp->saveState();
  ss.gyro_start_sample = run.gyro_start_sample;
  return ss;
}

ServiceState Service::saveState() const {
  ServiceState st;
  st.settings = options_.online;
  for (const Imu* s : savedSensors()) st.sensors.push_back(snapshotOf(*s));
  return st;
}

StateDelta Service::saveChanged(bool all) {
  StateDelta d;
  d.settings = options_.online;
  const std::vector<Imu*> saved = savedSensors();  // a subsequence of order_
  std::size_t j = 0;
  for (Imu* s : order_) {
    const bool in = j < saved.size() && saved[j] == s;
    if (in) {
      ++j;
      d.ids.push_back(s->id);
      if (all || s->unsaved || !s->in_saved) d.changed.push_back(snapshotOf(*s));
    }
    s->in_saved = in;
    s->unsaved = false;
  }
  return d;
}

std::optional<std::string> Service::restore(const ServiceState& state) {
  const OnlineSettings& a = state.settings;
  const OnlineSettings& b = options_.online;
  if (a.accel_radius != b.accel_radius || a.mag_radius != b.mag_radius ||
      a.forgetting_time_s != b.forgetting_time_s) {
    return "saved with accel radius " + std::to_string(a.accel_radius) + ", mag radius " +
           std::to_string(a.mag_radius) + ", forgetting " + std::to_string(a.forgetting_time_s) +
           " s; this run has " + std::to_string(b.accel_radius) + ", " + std::to_string(b.mag_radius) +
           ", " + std::to_string(b.forgetting_time_s) + " s";
  }
  if (!sensors_.empty()) return "restore() after samples";
  if (state.sensors.size() > options_.max_sensors) {
    return "the state holds " + std::to_string(state.sensors.size()) + " sensors, more than the " +
           std::to_string(options_.max_sensors) + " allowed (--max-sensors)";
  }
  std::vector<std::unique_ptr<Imu>> made;
  const std::int64_t t_now = now();
  std::size_t other_shard = 0;
  for (const SensorState& ss : state.sensors) {
    if (auto why = checkSensorId(ss.id)) return *why;
    if (options_.owns && !options_.owns(ss.id)) {  // another shard runs it now
      ++other_shard;
      continue;
    }
    auto s = std::make_unique<Imu>(ss.id, ss.channels, options_.online);
    s->last_seen_ns = t_now;  // idle from the start of this run
    const std::string where = "sensor " + ss.id + ": ";
    OnlineRun run = std::move(s->pipe.release());
    if (run.accel.has_value() != ss.accel.has_value() || run.mag.has_value() != ss.mag.has_value()) {
      return where + "the estimators saved do not match its channels";
    }
    if (ss.gyro && !s->has(Sensor::gyro)) return where + "a gyro filter state without gyro channels";
    if (run.accel) {
      if (auto why = run.accel->restoreState(*ss.accel)) return where + "accel estimator: " + *why;
    }
    if (run.mag) {
      if (auto why = run.mag->restoreState(*ss.mag)) return where + "mag estimator: " + *why;
    }
    std::int64_t last_t = kNever;
    if (ss.accel && ss.accel->have_t) last_t = std::max(last_t, ss.accel->last_t_ns);
    if (ss.mag && ss.mag->have_t) last_t = std::max(last_t, ss.mag->last_t_ns);
    if (ss.gyro) {
      auto g = GyroFilter::restore(*ss.gyro);
      if (!g) return where + "gyro filter: " + g.error();
      run.gyro.emplace(std::move(g).value());
      if (ss.gyro->have_time) last_t = std::max(last_t, ss.gyro->last_t_ns);
    }
    if (ss.gyro_temp) {
      if (!ss.gyro) return where + "a gyro temperature model without a gyro filter";
      auto t = GyroTemperature::restore(*ss.gyro_temp);
      if (!t) return where + "gyro temperature model: " + t.error();
      run.gyro_temp.emplace(std::move(t).value());
    }
    run.gyro_start_sample = ss.gyro_start_sample;
    s->pipe.restore(std::move(run), ss.samples);
    s->acc = ss.accepted;
    const Accepted& m = s->acc[index(Sensor::mag)];
    if (m.valid) s->mag_scale = magScale(m.est.cal, options_.mag_field_uT);
    s->last_t_ns = last_t;
    made.push_back(std::move(s));
  }
  for (std::size_t i = 0; i < made.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (made[j]->id == made[i]->id) return "sensor id '" + terminalSafe(made[i]->id) + "' twice";
    }
  }
  for (auto& s : made) {
    Imu* p = s.get();
    sensors_.emplace(p->id, std::move(s));
    order_.push_back(p);
  }
  if (other_shard != 0) {
    notice(std::to_string(other_shard) + " sensor(s) of the state are not in this shard: left out (and out of the next save)");
  }
  return std::nullopt;
}

void Service::nextVersion(const Imu& s, Sensor k, Accepted& a) const {
  a.version = std::max(a.version, seenVersion(s.id, k)) + 1;
}

void Service::seenVersion(std::string_view sensor_id, Sensor k, std::uint64_t version) {
  if (version == 0 || version >= kMaxSeenVersion || checkSensorId(sensor_id)) return;
  if (options_.owns && !options_.owns(sensor_id)) return;
  auto it = seen_.find(std::string(sensor_id));
  if (it == seen_.end()) {
    if (seen_.size() >= 4 * options_.max_sensors) return;
    it = seen_.emplace(std::string(sensor_id), std::array<std::uint64_t, 3>{}).first;
  }
  std::uint64_t& v = it->second[index(k)];
  v = std::max(v, version);
}

void Service::adopt(std::string_view sensor_id, Sensor k, const CalibrationEstimate& est, std::uint64_t version) {
  if (version == 0 || version >= kMaxSeenVersion || checkSensorId(sensor_id)) return;
  if (options_.owns && !options_.owns(sensor_id)) return;
  seenVersion(sensor_id, k, version);
  Accepted* a = nullptr;
  Imu* s = nullptr;
  if (auto it = sensors_.find(std::string(sensor_id)); it != sensors_.end()) {
    s = it->second.get();
    a = &s->acc[index(k)];
  } else if (auto p = adopted_.find(std::string(sensor_id)); p != adopted_.end()) {
    a = &p->second[index(k)];
  } else if (adopted_.size() < 4 * options_.max_sensors) {
    a = &adopted_.emplace(std::string(sensor_id), std::array<Accepted, 3>{}).first->second[index(k)];
  }
  if (a == nullptr) return;
  if (a->valid && a->version > version) return;  // this one is newer
  a->valid = true;
  a->current = true;
  a->est = est;
  a->version = version;
  if (s != nullptr && k == Sensor::mag) s->mag_scale = magScale(a->est.cal, options_.mag_field_uT);
  ++changes_;
}

std::uint64_t Service::seenVersion(std::string_view sensor_id, Sensor k) const {
  if (seen_.empty()) return 0;
  auto it = seen_.find(std::string(sensor_id));
  return it == seen_.end() ? 0 : it->second[index(k)];
}

std::size_t Service::takeOver() {
  following_ = false;
  std::size_t n = 0;
  for (Imu* s : order_) {
    for (Sensor k : kSensors) {
      Accepted& a = s->acc[index(k)];
      if (!a.valid) continue;
      nextVersion(*s, k, a);
      ++changes_;
      ++n;
      sink_.onParams(ParamsUpdate{s->id, k, &a, k == Sensor::mag ? s->mag_scale : 1.0});
    }
    s->last_status_ns = kNever;  // a status report with the next sample
  }
  return n;
}

void Service::publishAccepted() {
  for (Imu* s : order_) {
    for (Sensor k : kSensors) {
      if (Accepted& a = s->acc[index(k)]; a.valid && seenVersion(s->id, k) >= a.version) nextVersion(*s, k, a);
      if (s->acc[index(k)].valid) {
        sink_.onParams(ParamsUpdate{s->id, k, &s->acc[index(k)], k == Sensor::mag ? s->mag_scale : 1.0});
      }
    }
  }
}

std::vector<SensorSummary> Service::summary() const {
  std::vector<SensorSummary> out;
  for (const Imu* s : order_) {
    SensorSummary m;
    m.id = s->id;
    m.samples = s->pipe.samples();
    m.nonfinite = s->nonfinite;
    m.out_of_range = s->out_of_range;
    const OnlineRun& run = s->pipe.run();
    for (Sensor k : kSensors) {
      m.present[index(k)] = s->has(k);
      m.version[index(k)] = s->acc[index(k)].version;
    }
    for (Sensor k : {Sensor::accel, Sensor::mag}) {
      if (const OnlineEllipsoid* e = ellipsoidOf(run, k)) {
        m.restarts[index(k)] = e->counters().restarts;
        m.last_restart[index(k)] = restartInSourceTime(*e, s->offset_ns);
      }
    }
    if (run.accel) {
      m.state[0] = run.accel->estimate().state;
      m.accel_coverage = run.accel->estimate().coverage;
      m.accel_residual = run.accel->estimate().noise_sigma;
    }
    if (run.mag) {
      m.state[2] = run.mag->estimate().state;
      m.mag_coverage = run.mag->estimate().coverage;
      m.mag_residual = run.mag->estimate().noise_sigma;
    }
    if (run.gyro) {
      m.state[1] = gyroVerdict(run.gyro->estimate(), options_.gyro_gate).state;
    }
    out.push_back(m);
  }
  return out;
}

const Accepted* Service::accepted(std::string_view sensor_id, Sensor k) const {
  auto it = sensors_.find(std::string(sensor_id));
  return it == sensors_.end() ? nullptr : &it->second->acc[index(k)];
}

const OnlinePipeline* Service::pipeline(std::string_view sensor_id) const {
  auto it = sensors_.find(std::string(sensor_id));
  return it == sensors_.end() ? nullptr : &it->second->pipe;
}

}  // namespace imucal::service
