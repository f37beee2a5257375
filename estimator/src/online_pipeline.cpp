#include <imucal/estimator/online_pipeline.hpp>

#include <imucal/estimator/calibration.hpp>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <string>

namespace imucal {

namespace {

/// Standard deviation of a corrected direction [rad]: the noise relative to the radius.
double directionStd(const OnlineEstimate& e) {
  return std::max(1e-3, e.noise_sigma / e.cal.sensorRadius());
}

// The calibrations' errors reach the gyro filter as consider parameters with the ellipsoid's
// parameter covariance (no white floor: the error depends on the attitude and does not average).

/// The accelerometer's stillness threshold: a window std well above the estimated noise [g].
double accelStillStd(const OnlineEstimate& e) { return std::max(0.02, 1.6 * e.noise_sigma); }

}  // namespace

OnlineEllipsoidOptions OnlineSettings::accelOptions() const {
  OnlineEllipsoidOptions eo;
  eo.forgetting_time_s = forgetting_time_s;
  eo.radius = accel_radius;
  return eo;
}

OnlineEllipsoidOptions OnlineSettings::magOptions() const {
  OnlineEllipsoidOptions eo = accelOptions();
  eo.radius = mag_radius;
  eo.bias_walk = mag_bias_walk;  // the hard iron drifts more than an accel offset
  eo.bias_wander = mag_bias_wander;
  return eo;
}

std::optional<std::string> OnlineSettings::validate() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  const auto nonneg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!positive(accel_radius)) return "accel_radius must be a finite number above 0 (" + std::to_string(accel_radius) + ")";
  if (!positive(mag_radius)) return "mag_radius must be a finite number above 0 (" + std::to_string(mag_radius) + ")";
  if (!positive(rate_hz)) return "rate_hz must be a finite number above 0 (" + std::to_string(rate_hz) + ")";
  if (!positive(gyro_noise_dps)) {
    return "gyro_noise_dps must be a finite number above 0 (" + std::to_string(gyro_noise_dps) + ")";
  }
  if (!nonneg(forgetting_time_s)) {
    return "forgetting_time_s must be 0 (none) or a finite positive time (" + std::to_string(forgetting_time_s) + ")";
  }
  if (!nonneg(gyro_replay_s)) {
    return "gyro_replay_s must be 0 (none) or a finite positive time (" + std::to_string(gyro_replay_s) + ")";
  }
  if (!nonneg(mag_bias_walk) || !nonneg(mag_bias_wander)) return "mag_bias_walk and mag_bias_wander must be finite and >= 0";
  if (auto why = gyro_temperature_options.validate()) return "gyro temperature model: " + *why;
  if (auto why = accelOptions().validate()) return "accel ellipsoid: " + *why;
  if (auto why = magOptions().validate()) return "mag ellipsoid: " + *why;
  return std::nullopt;
}

OnlinePipeline::OnlinePipeline(const OnlineSettings& settings, std::uint8_t channels)
    : settings_(settings) {
  assert(!settings.validate());
  addChannels(channels);
}

void OnlinePipeline::addChannels(std::uint8_t channels) {
  channels_ = static_cast<std::uint8_t>(channels_ | channels);
  const auto has = [this](Channel c) { return (channels_ & static_cast<std::uint8_t>(c)) != 0; };
  if (has(Channel::accel) && !run_.accel) run_.accel.emplace(settings_.accelOptions());
  if (has(Channel::mag) && !run_.mag) run_.mag.emplace(settings_.magOptions());
  want_gyro_ = has(Channel::gyro) && has(Channel::accel);
}

void OnlinePipeline::startGyro() {
  // The gyro filter needs calibrated directions: it starts once the accelerometer (and the
  // magnetometer, when there is one) is calibrated, with their direction noise as estimated.
  const bool accel_ok = run_.accel->estimate().state == OnlineState::calibrated;
  const bool mag_ok = !run_.mag || run_.mag->estimate().state == OnlineState::calibrated;
  if (!accel_ok || !mag_ok) return;
  GyroFilterOptions go;
  go.gyro_noise_dps = settings_.gyro_noise_dps;
  go.stillness.nominal_rate_hz = settings_.rate_hz;
  go.stillness.accel_std_max_g = accelStillStd(run_.accel->estimate());
  go.accel_direction_std_rad = directionStd(run_.accel->estimate());
  if (run_.mag) {
    go.mag_direction_std_rad = directionStd(run_.mag->estimate());
  }
  go.use_mag = run_.mag.has_value();
  auto g = GyroFilter::create(go, run_.accel->estimate().cal,
                              run_.mag ? run_.mag->estimate().cal : EllipsoidCalibration{});
  if (!g) return;
  run_.gyro.emplace(std::move(g).value());
  run_.gyro->setAccelCalibration(run_.accel->estimate().cal, 0.0, run_.accel->estimate().covariance);
  if (run_.mag) {
    run_.gyro->setMagCalibration(run_.mag->estimate().cal, 0.0, run_.mag->estimate().covariance);
  }
  run_.gyro_start_sample = samples_;
  accel_handed_ = run_.accel->revision();
  if (run_.mag) mag_handed_ = run_.mag->revision();
}

void OnlinePipeline::hold(const Sample& s) {
  // A sample the filter rejects whole (a NaN or infinity in any channel, a rate beyond its range)
  // leaves it as it was and is only counted: it is not held (the filter counts what it is given).
  if (nonFiniteChannels(s) != 0 ||
      (s.has(Channel::gyro) && !(s.gyro_dps.cwiseAbs().maxCoeff() <= GyroFilterOptions{}.max_rate_dps))) {
    return;
  }
  if (held_cap_ == 0) {
    const double n = std::ceil(settings_.gyro_replay_s * settings_.rate_hz);
    held_cap_ = static_cast<std::size_t>(std::min(n, static_cast<double>(OnlineSettings::kMaxHeldSamples)));
    if (held_cap_ == 0) return;
    // Grown geometrically up to held_cap_ (a dozen allocations at most, none once full): a
    // service with many sensors that send a few samples each holds only what they sent.
    held_.reserve(std::min<std::size_t>(held_cap_, 256));
  }
  HeldSample h;
  h.t_ns = s.t_ns;
  h.accel = {static_cast<float>(s.accel_g.x()), static_cast<float>(s.accel_g.y()), static_cast<float>(s.accel_g.z())};
  h.gyro = {static_cast<float>(s.gyro_dps.x()), static_cast<float>(s.gyro_dps.y()), static_cast<float>(s.gyro_dps.z())};
  h.mag = {static_cast<float>(s.mag_uT.x()), static_cast<float>(s.mag_uT.y()), static_cast<float>(s.mag_uT.z())};
  h.temp_c = static_cast<float>(s.temp_c);
  h.present = s.present;
  // An accel or mag vector beyond the float range would turn infinite and make the filter reject
  // the whole sample; it fails the filter's norm check anyway, so it is held as absent.
  constexpr double kFloatMax = 3.4e38;
  if (s.accel_g.cwiseAbs().maxCoeff() > kFloatMax) h.present &= static_cast<std::uint8_t>(~static_cast<std::uint8_t>(Channel::accel));
  if (s.mag_uT.cwiseAbs().maxCoeff() > kFloatMax) h.present &= static_cast<std::uint8_t>(~static_cast<std::uint8_t>(Channel::mag));
  if (held_.size() < held_cap_) {
    held_.push_back(h);
  } else {
    held_[held_head_] = h;
    held_head_ = (held_head_ + 1) % held_.size();
  }
}

void OnlinePipeline::replayHeld() {
  const std::size_t n = held_.size();
  for (std::size_t k = 0; k < n; ++k) {
    const HeldSample& h = held_[(held_head_ + k) % n];
    Sample s;
    s.t_ns = h.t_ns;
    s.accel_g = Vec3(h.accel[0], h.accel[1], h.accel[2]);
    s.gyro_dps = Vec3(h.gyro[0], h.gyro[1], h.gyro[2]);
    s.mag_uT = Vec3(h.mag[0], h.mag[1], h.mag[2]);
    s.temp_c = h.temp_c;
    s.present = h.present;
    (void)run_.gyro->update(s);
  }
  std::vector<HeldSample>().swap(held_);  // freed: the filter runs live from now on
  held_head_ = 0;
  held_cap_ = 0;
}

bool OnlinePipeline::moved(Sensor k, PipelineChanges* ch) {
  const OnlineEllipsoid& e = k == Sensor::accel ? *run_.accel : *run_.mag;
  const auto i = static_cast<std::size_t>(k);
  const bool restarted = e.counters().restarts != seen_restarts_[i];
  const bool m = e.revision() != seen_revision_[i] || restarted;
  if (ch != nullptr) {
    ch->ellipsoid[i] = m;
    ch->restart[i] = restarted;
  }
  seen_revision_[i] = e.revision();
  seen_restarts_[i] = e.counters().restarts;
  return m;
}

PipelineChanges OnlinePipeline::update(const Sample& s) {
  PipelineChanges ch;
  // A channel appears with its first finite value (a NaN-only channel gets no estimator).
  if ((s.present & ~channels_) != 0) addChannels(static_cast<std::uint8_t>(s.present & ~nonFiniteChannels(s)));
  if (run_.accel && s.has(Channel::accel)) (void)run_.accel->update(s.accel_g, s.t_ns);
  if (run_.mag && s.has(Channel::mag)) (void)run_.mag->update(s.mag_uT, s.t_ns);
  if (want_gyro_ && !run_.gyro) {
    startGyro();
    ch.gyro_started = run_.gyro.has_value();
    if (!run_.gyro) hold(s);
  }
  if (run_.gyro) {
    // Keep the filter's calibrations current: hand them over after each new solve, and when the
    // covariance grew with the drift model while no sample was accepted (revision()).
    if (run_.accel->revision() != accel_handed_) {
      accel_handed_ = run_.accel->revision();
      run_.gyro->setAccelCalibration(run_.accel->estimate().cal, 0.0,
                                     run_.accel->estimate().covariance);
      ch.gyro_handover = true;
    }
    // (A magnetometer that appeared after the filter started is not used by it.)
    if (run_.mag && run_.gyro->options().use_mag && run_.mag->revision() != mag_handed_) {
      mag_handed_ = run_.mag->revision();
      run_.gyro->setMagCalibration(run_.mag->estimate().cal, 0.0, run_.mag->estimate().covariance);
      ch.gyro_handover = true;
    }
    if (ch.gyro_started) replayHeld();
    if (s.has(Channel::temp) && std::isfinite(s.temp_c)) {
      last_temp_c_ = s.temp_c;
      have_temp_ = true;
      if (settings_.gyro_temperature && !run_.gyro_temp) {
        run_.gyro_temp.emplace(GyroTemperature::create(settings_.gyro_temperature_options).value());
      }
    }
    if (run_.gyro_temp && have_temp_ && s.has(Channel::gyro)) {
      Sample pre = s;  // the filter sees what the temperature model leaves
      pre.gyro_dps -= run_.gyro_temp->correction(last_temp_c_);
      (void)run_.gyro->update(pre);
      temperaturePairs(s);
    } else {
      (void)run_.gyro->update(s);
    }
  }
  if (run_.accel) (void)moved(Sensor::accel, &ch);
  if (run_.mag) (void)moved(Sensor::mag, &ch);
  ++samples_;
  return ch;
}

void OnlinePipeline::baseline(const Sample& s) {
  TemperaturePairs& p = pairs_;
  const GyroEstimate e = run_.gyro->estimate();
  if (!e.initialised) return;
  p.moving = true;
  p.t_base = s.t_ns;
  p.b_base = e.bias_dps;
  p.P_base = run_.gyro->covariance().block<3, 3>(3, 3);
  p.moving_temp_sum = 0.0;
  p.moving_n = 0;
}

void OnlinePipeline::filterPair(const Sample& s) {
  GyroTemperature& m = *run_.gyro_temp;
  TemperaturePairs& p = pairs_;
  if (p.moving_n == 0) return;
  const GyroEstimate e = run_.gyro->estimate();
  const double walk = run_.gyro->options().bias_walk_dps_per_sqrt_s;
  const double dt_s = static_cast<double>(s.t_ns - p.t_base) * 1e-9;
  const auto info = newInformation(p.b_base, p.P_base, e.bias_dps, run_.gyro->covariance().block<3, 3>(3, 3),
                                   walk * walk * dt_s, m.options().filter_pair_max_std_dps);
  if (!info) {
    ++m.counters().filter_uninformative;
    return;
  }
  const double temp = p.moving_temp_sum / static_cast<double>(p.moving_n);
  ++m.counters().filter_pairs;
  // The filter's bias is of the pre-corrected rate; the raw bias adds c(T) (constant over the stretch).
  (void)m.update(temp, info->z_dps + m.correction(temp), info->R, s.t_ns, last_temp_c_);
}

void OnlinePipeline::temperaturePairs(const Sample& s) {
  GyroTemperature& m = *run_.gyro_temp;
  const GyroTemperatureOptions& o = m.options();
  TemperaturePairs& p = pairs_;
  if (!s.gyro_dps.allFinite() || !s.has(Channel::temp) || !std::isfinite(s.temp_c)) return;
  const auto ns = [](double t_s) { return static_cast<std::int64_t>(t_s * 1e9); };
  if (run_.gyro->stillness().isStill()) {
    if (p.moving && s.t_ns - p.t_base >= ns(o.moving_min_s)) filterPair(s);
    p.moving = false;
    if (p.n == 0) {
      p.ref = s.gyro_dps;
      p.s1.setZero();
      p.s2.setZero();
      p.temp_sum = 0.0;
      p.t_first = s.t_ns;
    }
    const Vec3 d = s.gyro_dps - p.ref;
    p.s1 += d;
    p.s2 += d.cwiseProduct(d);
    p.temp_sum += s.temp_c;
    ++p.n;
    if (p.n >= 2 && s.t_ns - p.t_first >= ns(o.still_chunk_s)) {
      const double n = static_cast<double>(p.n);
      const Vec3 mean = p.s1 / n;
      const Vec3 var = ((p.s2 / n - mean.cwiseProduct(mean)) * (n / (n - 1.0))).cwiseMax(0.0);
      const Vec3 r = (var / n).cwiseMax(o.still_floor_dps * o.still_floor_dps);
      ++m.counters().still_pairs;
      (void)m.update(p.temp_sum / n, p.ref + mean, r.asDiagonal(), s.t_ns, s.temp_c);
      p.n = 0;
    }
    return;
  }
  p.n = 0;  // a chunk cut short by motion gives nothing
  if (!p.moving) {
    baseline(s);
    return;
  }
  p.moving_temp_sum += s.temp_c;
  ++p.moving_n;
  if (s.t_ns - p.t_base >= ns(o.moving_interval_s)) {
    filterPair(s);
    baseline(s);
  }
}

void OnlinePipeline::restore(OnlineRun run, std::int64_t samples) {
  run_ = std::move(run);
  samples_ = samples;
  pairs_ = {};
  std::vector<HeldSample>().swap(held_);  // samples held before belong to another run
  held_head_ = 0;
  held_cap_ = 0;
  if (run_.accel) {
    accel_handed_ = run_.accel->revision();
    (void)moved(Sensor::accel);
  }
  if (run_.mag) {
    mag_handed_ = run_.mag->revision();
    (void)moved(Sensor::mag);
  }
}

void OnlinePipeline::finish() {
  if (run_.accel) {
    (void)run_.accel->solve();
    (void)moved(Sensor::accel);
  }
  if (run_.mag) {
    (void)run_.mag->solve();
    (void)moved(Sensor::mag);
  }
}

OnlineRun runOnline(std::span<const Sample> samples, const OnlineSettings& settings,
                    const OnlineObserver& observer) {
  std::uint8_t channels = 0;
  for (const Sample& s : samples) channels |= s.present;
  OnlinePipeline pipe(settings, channels);
  const double dt_ns = 1e9 / settings.rate_hz;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    Sample s = samples[i];
    if (!s.has(Channel::time)) {
      s.t_ns = static_cast<std::int64_t>(static_cast<double>(i) * dt_ns);
      s.set(Channel::time);
    }
    (void)pipe.update(s);
    if (observer) observer(i, s, pipe.run());
  }
  pipe.finish();
  return pipe.release();
}

GyroVerdict gyroVerdict(const GyroEstimate& g, const GyroGate& gate) {
  if (!g.initialised) return {OnlineState::collecting, "waiting for a usable accelerometer sample"};
  if (!g.bias_dps.allFinite() || !g.scale.allFinite() || !g.bias_std_dps.allFinite() ||
      !g.scale_std.allFinite() || g.scale.minCoeff() <= 0.0) {
    return {OnlineState::converging, "the estimate is not finite or a scale is not positive"};
  }
  if (g.bias_std_dps.maxCoeff() > gate.bias_std_max_dps) {
    return {OnlineState::converging, "bias not yet determined (std " + std::to_string(g.bias_std_dps.maxCoeff()) +
                                         " > " + std::to_string(gate.bias_std_max_dps) +
                                         " deg/s): keep moving or hold still"};
  }
  if (g.scale_std.maxCoeff() > gate.scale_std_max) {
    return {OnlineState::converging, "scale not yet determined (std " + std::to_string(g.scale_std.maxCoeff()) +
                                         " > " + std::to_string(gate.scale_std_max) + "): rotate about every axis"};
  }
  return {OnlineState::calibrated, "bias and scale std meet the thresholds"};
}

}  // namespace imucal
