#include "online.hpp"

#include <algorithm>
#include <ostream>

namespace imucal::app {

namespace {

void traceHeader(std::ostream& out) {
  out << "# imucal online trace: per sensor every K samples; accel in g, mag in uT, gyro in "
         "deg/s; *_std are 1-sigma standard deviations\n"
         "t,sensor,state,samples,coverage,noise_sigma,bx,by,bz,bx_std,by_std,bz_std,"
         "A00,A01,A02,A10,A11,A12,A20,A21,A22,sx,sy,sz,sx_std,sy_std,sz_std\n";
}

void traceEllipsoid(std::ostream& out, double t_s, const char* sensor, const OnlineEllipsoid& e) {
  const OnlineEstimate& s = e.estimate();
  out << t_s << ',' << sensor << ',' << name(s.state) << ',' << e.counters().applied << ',' << s.coverage << ','
      << s.noise_sigma;
  for (int i = 0; i < 3; ++i) out << ',' << s.cal.b(i);
  for (int i = 0; i < 3; ++i) out << ',' << s.bias_std(i);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out << ',' << s.cal.A(i, j);
  }
  out << ",,,,,,\n";
}

void traceGyro(std::ostream& out, double t_s, const GyroFilter& g) {
  const GyroEstimate s = g.estimate();
  out << t_s << ",gyro," << (s.initialised ? "estimating" : "collecting") << ','
      << g.counters().predictions << ",,";
  for (int i = 0; i < 3; ++i) out << ',' << s.bias_dps(i);
  for (int i = 0; i < 3; ++i) out << ',' << s.bias_std_dps(i);
  out << ",,,,,,,,,";
  for (int i = 0; i < 3; ++i) out << ',' << s.scale(i);
  for (int i = 0; i < 3; ++i) out << ',' << s.scale_std(i);
  out << '\n';
}

/// Standard deviation of a corrected direction [rad]: the noise relative to the radius.
double directionStd(const OnlineEstimate& e) {
  return std::max(1e-3, e.noise_sigma / e.cal.sensorRadius());
}

}  // namespace

OnlineRun runOnline(std::span<const Sample> samples, const OnlineSettings& settings,
                    std::ostream* trace) {
  OnlineRun run;
  std::uint8_t channels = 0;
  for (const Sample& s : samples) channels |= s.present;
  const auto has = [channels](Channel c) { return (channels & static_cast<std::uint8_t>(c)) != 0; };
  OnlineEllipsoidOptions eo;
  eo.forgetting_time_s = settings.forgetting_time_s;
  if (has(Channel::accel)) {
    eo.radius = settings.accel_radius;
    run.accel.emplace(eo);
  }
  if (has(Channel::mag)) {
    eo.radius = settings.mag_radius;
    run.mag.emplace(eo);
  }
  const bool want_gyro = has(Channel::gyro) && has(Channel::accel);
  if (trace != nullptr) traceHeader(*trace);
  const double dt_ns = 1e9 / settings.rate_hz;
  std::uint64_t accel_solves = 0;
  std::uint64_t mag_solves = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    Sample s = samples[i];
    if (!s.has(Channel::time)) {
      s.t_ns = static_cast<std::int64_t>(static_cast<double>(i) * dt_ns);
      s.set(Channel::time);
    }
    if (run.accel && s.has(Channel::accel)) {
      (void)run.accel->update(s.accel_g, s.t_ns);
    }
    if (run.mag && s.has(Channel::mag)) {
      (void)run.mag->update(s.mag_uT, s.t_ns);
    }
    if (want_gyro && !run.gyro) {
      // The gyro filter needs calibrated directions: it starts once the accelerometer (and the
      // magnetometer, when there is one) is calibrated, with their direction noise as estimated.
      const bool accel_ok = run.accel->estimate().state == OnlineState::calibrated;
      const bool mag_ok = !run.mag || run.mag->estimate().state == OnlineState::calibrated;
      if (accel_ok && mag_ok) {
        GyroFilterOptions go;
        go.accel_direction_std_rad = directionStd(run.accel->estimate());
        if (run.mag) go.mag_direction_std_rad = directionStd(run.mag->estimate());
        go.use_mag = run.mag.has_value();
        auto g = GyroFilter::create(go, run.accel->estimate().cal,
                                    run.mag ? run.mag->estimate().cal : EllipsoidCalibration{});
        if (g) run.gyro.emplace(std::move(g).value());
      }
    }
    if (run.gyro) {
      // Keep the filter's calibrations current: hand them over after each new solve.
      if (run.accel->counters().solves != accel_solves) {
        accel_solves = run.accel->counters().solves;
        run.gyro->setAccelCalibration(run.accel->estimate().cal);
      }
      if (run.mag && run.mag->counters().solves != mag_solves) {
        mag_solves = run.mag->counters().solves;
        run.gyro->setMagCalibration(run.mag->estimate().cal);
      }
      (void)run.gyro->update(s);
    }
    if (trace != nullptr && (i + 1) % settings.trace_every == 0) {
      const double t_s = static_cast<double>(s.t_ns) * 1e-9;
      if (run.accel) traceEllipsoid(*trace, t_s, "accel", *run.accel);
      if (run.mag) traceEllipsoid(*trace, t_s, "mag", *run.mag);
      if (run.gyro) traceGyro(*trace, t_s, *run.gyro);
    }
  }
  if (run.accel) (void)run.accel->solve();
  if (run.mag) (void)run.mag->solve();
  return run;
}

}  // namespace imucal::app
