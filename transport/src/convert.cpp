#include <imucal/transport/convert.hpp>

#include <cmath>
#include <numbers>

namespace imucal::transport {

namespace {
double stdOf(double variance) {
  return std::isfinite(variance) && variance > 0.0 ? std::sqrt(variance) : 0.0;
}
void withUnit(const Vec3& v, Vec3& value, Vec3& unit) {
  value = v;
  const double n = v.norm();
  unit = n > 0.0 && std::isfinite(n) ? Vec3(v / n) : Vec3::Zero();
}
constexpr std::uint8_t bit(Channel c) { return static_cast<std::uint8_t>(c); }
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
  // θ = (b_x, b_y, b_z, T_xx, T_xy, T_xz, T_yy, T_yz, T_zz) (packEllipsoid), A = radius·T.
  const Mat9& P = e.covariance;
  for (int i = 0; i < 3; ++i) c.b_std(i) = stdOf(P(i, i));
  constexpr int kRow[6] = {0, 0, 0, 1, 1, 2};
  constexpr int kCol[6] = {0, 1, 2, 1, 2, 2};
  for (int k = 0; k < 6; ++k) {
    const double s = std::abs(e.cal.radius) * stdOf(P(3 + k, 3 + k));
    c.A_std(kRow[k], kCol[k]) = s;
    c.A_std(kCol[k], kRow[k]) = s;
  }
  return c;
}

Calibration calibrationOf(const GyroEstimate& g) {
  Calibration c;
  c.radius = 0.0;
  c.gyro_bias_dps = g.bias_dps;
  c.gyro_bias_std_dps = g.bias_std_dps;
  c.gyro_scale = g.scale;
  c.gyro_scale_std = g.scale_std;
  return c;
}

Quality qualityOf(const OnlineEstimate& e) { return {e.coverage, e.noise_sigma, e.samples}; }

StatusMessage statusOf(const std::string& sensor_id, Sensor kind, std::int64_t stamp_ns,
                       const OnlineEstimate& e) {
  StatusMessage m;
  m.sensor_id = sensor_id;
  m.kind = kind;
  m.stamp_ns = stamp_ns;
  m.state = e.state;
  m.reason = e.reason;
  m.quality = qualityOf(e);
  m.estimate = calibrationOf(e);
  return m;
}

void correct(const RawMessage& raw, const Correction& k, CorrectedMessage& out) {
  const Sample& s = raw.sample;
  out.sensor_id = raw.sensor_id;
  out.stamp_ns = s.t_ns;
  out.present = static_cast<std::uint8_t>(
      s.present & (bit(Channel::time) | bit(Channel::accel) | bit(Channel::gyro) | bit(Channel::mag)));
  out.accel_accepted = k.accel && k.accel_accepted;
  out.gyro_accepted = k.gyro_bias_dps && k.gyro_accepted;
  out.mag_accepted = k.mag && k.mag_accepted;
  if (s.has(Channel::accel)) {
    withUnit(k.accel ? k.accel->correct(s.accel_g) : s.accel_g, out.accel_g, out.accel_unit);
  } else {
    out.accel_g.setZero();
    out.accel_unit.setZero();
  }
  if (s.has(Channel::gyro)) {
    Vec3 g = s.gyro_dps;
    if (k.gyro_bias_dps) g -= *k.gyro_bias_dps;
    if (k.gyro_scale) g = g.cwiseQuotient(*k.gyro_scale);
    out.gyro_rad_s = g * (std::numbers::pi / 180.0);
  } else {
    out.gyro_rad_s.setZero();
  }
  if (s.has(Channel::mag)) {
    withUnit(k.mag ? k.mag->correct(s.mag_uT) : s.mag_uT, out.mag_uT, out.mag_unit);
  } else {
    out.mag_uT.setZero();
    out.mag_unit.setZero();
  }
}

CorrectedMessage correct(const RawMessage& raw, const Correction& correction) {
  CorrectedMessage m;
  correct(raw, correction, m);
  return m;
}

}  // namespace imucal::transport
