#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/ellipsoid_mle.hpp>
#include <imucal/estimator/units.hpp>

#include <cmath>

namespace imucal {

namespace {

constexpr std::uint8_t bit(Channel c) { return static_cast<std::uint8_t>(c); }

/// √variance, or 0 where the variance is not a finite positive number (never a NaN downstream).
double stdOf(double variance) { return std::isfinite(variance) && variance > 0.0 ? std::sqrt(variance) : 0.0; }

/// v / |v|, or zero for a zero (or overflowing) vector.
Vec3 unitOf(const Vec3& v) {
  const double n = v.norm();
  return n > 0.0 && std::isfinite(n) ? Vec3(v / n) : Vec3::Zero();
}

}  // namespace

Calibration calibrationOf(const EllipsoidCalibration& cal) {
  Calibration c;
  c.A = cal.A;
  c.b = cal.b;
  c.radius = cal.radius;
  return c;
}

Calibration calibrationOf(const OnlineEstimate& e) {
  Calibration c = calibrationOf(e.cal);
  Vec9 sd;
  for (int i = 0; i < 9; ++i) sd(i) = stdOf(e.covariance(i, i));
  Mat3 t_std;
  Vec3 b_std;
  unpackEllipsoid(sd, t_std, b_std);  // θ = (b, T), T symmetric
  c.b_std = b_std;
  c.A_std = std::abs(e.cal.radius) * t_std;
  return c;
}

Calibration calibrationOf(const GyroEstimate& g) {
  Calibration c;
  c.gyro_bias_dps = g.bias_dps;
  c.gyro_bias_std_dps = g.bias_std_dps;
  c.gyro_scale = g.scale;
  c.gyro_scale_std = g.scale_std;
  return c;
}

Calibration calibrationOf(const GyroEstimate& g, const GyroTemperature* t) {
  Calibration c = calibrationOf(g);
  if (t == nullptr || !t->estimate().referenced) return c;
  const GyroTemperatureEstimate e = t->estimate();
  c.gyro_bias_dps += t->offset();
  c.gyro_temp_ref_c = e.ref_c;
  c.gyro_temp_slope_dps_per_c = e.slope_dps_per_c;
  c.gyro_temp_slope_std_dps_per_c = e.slope_std_dps_per_c;
  return c;
}

Quality qualityOf(const OnlineEstimate& e) { return {e.coverage, e.noise_sigma, e.samples}; }

bool CorrectedSample::allAccepted() const {
  for (Sensor s : kSensors) {
    if (has(channelOf(s)) && !accepted[index(s)]) return false;
  }
  return true;
}

std::uint8_t nonFiniteChannels(const Sample& s) {
  std::uint8_t bad = 0;
  const auto check = [&](Channel c, bool finite) {
    if (s.has(c) && !finite) bad = static_cast<std::uint8_t>(bad | bit(c));
  };
  check(Channel::accel, s.accel_g.allFinite());
  check(Channel::gyro, s.gyro_dps.allFinite());
  check(Channel::mag, s.mag_uT.allFinite());
  check(Channel::temp, std::isfinite(s.temp_c));
  return bad;
}

Vec3 correctedGyroDps(const Calibration& gyro, const Sample& raw) {
  const bool temp = raw.has(Channel::temp) && std::isfinite(raw.temp_c);
  return (raw.gyro_dps - (temp ? gyroBiasAt(gyro, raw.temp_c) : gyro.gyro_bias_dps)).cwiseQuotient(gyro.gyro_scale);
}

CorrectedSample correct(const Sample& raw, const Correction& k) {
  CorrectedSample c;
  c.t_ns = raw.t_ns;
  // A channel with a NaN or infinity is left out (its bit cleared), as the estimators leave the
  // sample out: a subscriber never receives a non-finite vector.
  c.present = static_cast<std::uint8_t>(raw.present & ~nonFiniteChannels(raw));
  const Calibration* accel = k.cal[index(Sensor::accel)];
  const Calibration* gyro = k.cal[index(Sensor::gyro)];
  const Calibration* mag = k.cal[index(Sensor::mag)];
  if (c.has(Channel::accel)) {
    c.accepted[index(Sensor::accel)] = accel != nullptr;
    c.accel_g = accel != nullptr ? Vec3(accel->A * (raw.accel_g - accel->b)) : raw.accel_g;
    c.accel_unit = unitOf(c.accel_g);
  }
  if (c.has(Channel::gyro)) {
    c.accepted[index(Sensor::gyro)] = gyro != nullptr;
    const Vec3 dps = gyro != nullptr ? correctedGyroDps(*gyro, raw) : raw.gyro_dps;
    c.gyro_rad_s = kDegToRad * dps;
  }
  if (c.has(Channel::mag)) {
    c.accepted[index(Sensor::mag)] = mag != nullptr;
    c.mag_uT = mag != nullptr ? Vec3(mag->A * (raw.mag_uT - mag->b) * k.mag_scale) : raw.mag_uT;
    c.mag_unit = unitOf(c.mag_uT);
  }
  return c;
}

}  // namespace imucal
