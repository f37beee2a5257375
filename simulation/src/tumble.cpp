// The tumble and 2D ellipse simulators; the model equations are in the public header.
#include <imucal/simulation/tumble.hpp>

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "detail.hpp"

namespace imucal::sim {
using namespace detail;  // NOLINT: the shared internals of this folder

std::optional<std::string> TumbleOptions::validate() const {
  if (samples < 1) return "samples must be >= 1";
  if (!finite(rate_hz) || rate_hz <= 0) return "rate_hz must be > 0";
  if (!finite(noise_fraction) || noise_fraction < 0) return "noise_fraction must be >= 0";
  if (!finite(gravity_world_g) || gravity_world_g.norm() <= 0) return "gravity_world_g must be finite and non-zero";
  if (!finite(field_world_uT) || field_world_uT.norm() <= 0) return "field_world_uT must be finite and non-zero";
  if (!finite(accel_lsb_per_g) || accel_lsb_per_g <= 0) return "accel_lsb_per_g must be > 0";
  if (!finite(mag_lsb_per_uT) || mag_lsb_per_uT <= 0) return "mag_lsb_per_uT must be > 0";
  if (!finite(distortion_scale) || distortion_scale < 0 || distortion_scale >= 1) {
    return "distortion_scale must be in [0, 1)";
  }
  if (!finite(distortion_cross) || distortion_cross < 0 || distortion_cross >= 1) {
    return "distortion_cross must be in [0, 1)";
  }
  if (!finite(bias_fraction) || bias_fraction < 0) return "bias_fraction must be >= 0";
  if (accel_truth) {
    if (auto e = validateTruth(*accel_truth, "accel_truth")) return e;
  }
  if (mag_truth) {
    if (auto e = validateTruth(*mag_truth, "mag_truth")) return e;
  }
  if (path == Path::smooth) {
    if (!finite(smooth_rate_rms_dps) || smooth_rate_rms_dps < 0) return "smooth_rate_rms_dps must be >= 0";
    if (smooth_components < 1) return "smooth_components must be >= 1";
    if (!finite(smooth_freq_min_hz) || !finite(smooth_freq_max_hz) || smooth_freq_min_hz <= 0 ||
        smooth_freq_max_hz < smooth_freq_min_hz) {
      return "need 0 < smooth_freq_min_hz <= smooth_freq_max_hz";
    }
    if (smooth_freq_max_hz >= 0.5 * rate_hz) return "smooth_freq_max_hz must be below rate_hz / 2";
    if (smooth_substeps < 1) return "smooth_substeps must be >= 1";
    if (!finite(gyro_bias_max_dps) || gyro_bias_max_dps < 0) return "gyro_bias_max_dps must be >= 0";
    if (!finite(gyro_scale_error_max) || gyro_scale_error_max < 0 || gyro_scale_error_max >= 1) {
      return "gyro_scale_error_max must be in [0, 1)";
    }
    if (!finite(gyro_noise_dps) || gyro_noise_dps < 0) return "gyro_noise_dps must be >= 0";
    if (gyro_truth) {
      const GyroTruth& g = *gyro_truth;
      if (!finite(g.bias_dps) || !finite(g.scale)) return "gyro_truth: non-finite bias or scale";
      if ((g.scale.array() == 0.0).any()) return "gyro_truth: scale must be non-zero";
      if (!finite(g.noise_dps) || g.noise_dps < 0) return "gyro_truth: noise_dps must be >= 0";
      if (!finite(g.lsb_per_unit) || g.lsb_per_unit <= 0) return "gyro_truth: lsb_per_unit must be > 0";
    }
  }
  return std::nullopt;
}

std::vector<Quat> randomAttitudes(std::size_t n, std::uint64_t seed, Coverage coverage,
                                  const Vec3& up_world) {
  assert(up_world.norm() > 0 && "randomAttitudes: up_world must be non-zero");
  Rng rng(seed, Stream::path);
  const Vec3 up = up_world.normalized();
  std::vector<Quat> q;
  q.reserve(n);
  while (q.size() < n) {
    Quat q_wb = rng.uniformRotation();
    if (coverage == Coverage::hemisphere) {
      const double gz = (q_wb.conjugate() * up).z();
      if (gz == 0.0) continue;  // measure zero; redraw rather than sit on the boundary
      if (gz < 0.0) q_wb = q_wb * flipX();
    }
    q.push_back(q_wb);
  }
  return q;
}

struct TumbleGenerator::Impl {
  explicit Impl(const TumbleOptions& o)
      : opt(o),
        path_rng(o.seed, Stream::path),
        noise_a(o.seed, Stream::accel_noise),
        noise_m(o.seed, Stream::mag_noise),
        noise_g(o.seed, Stream::gyro_noise) {
    Rng ra(o.seed, Stream::accel_truth);
    Rng rm(o.seed, Stream::mag_truth);
    accel = o.accel_truth ? *o.accel_truth : drawTruth(ra, o.gravity_world_g, o, o.accel_lsb_per_g);
    mag = o.mag_truth ? *o.mag_truth : drawTruth(rm, o.field_world_uT, o, o.mag_lsb_per_uT);
    up_w = accel.v_world.normalized();
    dt = 1.0 / o.rate_hz;
    if (o.path == Path::smooth) {
      Rng rg(o.seed, Stream::gyro_truth);
      gyro = o.gyro_truth ? *o.gyro_truth : drawGyroTruth(rg, o);
      rate.emplace(path_rng, o);
      q = path_rng.uniformRotation();  // the attitude at t = −Δt
      if (o.coverage == Coverage::hemisphere && (q.conjugate() * up_w).z() <= 0.0) q = q * flipX();
    }
  }

  /// The next attitude and, on the smooth path, its mean body rate over the step [rad/s].
  void advance(Quat& q_wb, Vec3& omega_rad) {
    if (opt.path == Path::random) {
      for (;;) {  // as randomAttitudes()
        q_wb = path_rng.uniformRotation();
        if (opt.coverage == Coverage::full) break;
        const double gz = (q_wb.conjugate() * up_w).z();
        if (gz == 0.0) continue;
        if (gz < 0.0) q_wb = q_wb * flipX();
        break;
      }
      omega_rad.setZero();
      return;
    }
    const double t0 = (static_cast<double>(k) - 1.0) * dt;
    omega_rad = smoothInterval(*rate, q, t0, dt, opt.smooth_substeps,
                               opt.coverage == Coverage::hemisphere, up_w, w_mid);
    q_wb = q;
  }

  TumbleStep next() {
    TumbleStep st;
    Vec3 omega_rad;
    advance(st.q_wb, omega_rad);
    const Mat3 R_bw = st.q_wb.conjugate().toRotationMatrix();
    st.accel_body_true = R_bw * accel.v_world;
    st.mag_body_true = R_bw * mag.v_world;
    assert(opt.coverage == Coverage::full || st.accel_body_true.z() > 0.0);

    Sample& s = st.sample;
    s.t_ns = std::llround(static_cast<double>(k) * 1e9 / opt.rate_hz);
    s.accel_g = accel.D * st.accel_body_true + accel.b + accel.noise_sigma * noise_a.normal3();
    s.mag_uT = mag.D * st.mag_body_true + mag.b + mag.noise_sigma * noise_m.normal3();
    if (opt.quantise) {
      s.accel_g = quantise(s.accel_g, accel.lsb_per_unit);
      s.mag_uT = quantise(s.mag_uT, mag.lsb_per_unit);
    }
    s.set(Channel::time);
    s.set(Channel::accel);
    s.set(Channel::mag);
    if (gyro) {
      st.omega_body_true_dps = omega_rad * kRadToDeg;
      s.gyro_dps = gyro->scale.cwiseProduct(st.omega_body_true_dps) + gyro->bias_dps +
                   gyro->noise_dps * noise_g.normal3();
      if (opt.quantise) s.gyro_dps = quantise(s.gyro_dps, gyro->lsb_per_unit);
      s.set(Channel::gyro);
    }
    ++k;
    return st;
  }

  TumbleOptions opt;
  SensorTruth accel;
  SensorTruth mag;
  std::optional<GyroTruth> gyro;
  Vec3 up_w = Vec3::UnitZ();
  double dt = 0;
  Rng path_rng;
  Rng noise_a;
  Rng noise_m;
  Rng noise_g;
  std::optional<SmoothRate> rate;
  Quat q = Quat::Identity();
  std::vector<Vec3> w_mid;
  std::size_t k = 0;
};

Result<TumbleGenerator, std::string> TumbleGenerator::create(const TumbleOptions& options) {
  TumbleOptions o = options;
  o.samples = std::max<std::size_t>(o.samples, 1);  // ignored here
  if (auto e = o.validate()) return Unexpected(*e);
  return TumbleGenerator(std::make_unique<Impl>(o));
}

TumbleGenerator::TumbleGenerator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TumbleGenerator::TumbleGenerator(TumbleGenerator&&) noexcept = default;
TumbleGenerator& TumbleGenerator::operator=(TumbleGenerator&&) noexcept = default;
TumbleGenerator::~TumbleGenerator() = default;

TumbleStep TumbleGenerator::next() { return impl_->next(); }
std::size_t TumbleGenerator::index() const { return impl_->k; }
const SensorTruth& TumbleGenerator::accel() const { return impl_->accel; }
const SensorTruth& TumbleGenerator::mag() const { return impl_->mag; }
const std::optional<GyroTruth>& TumbleGenerator::gyro() const { return impl_->gyro; }
double TumbleGenerator::rateHz() const { return impl_->opt.rate_hz; }

Result<TumbleData, std::string> simulateTumble(const TumbleOptions& o) {
  if (auto e = o.validate()) return Unexpected(*e);
  auto gen = TumbleGenerator::create(o);
  if (!gen.ok()) return Unexpected(gen.error());
  TumbleGenerator g = std::move(gen).value();

  TumbleData d;
  d.rate_hz = o.rate_hz;
  d.accel = g.accel();
  d.mag = g.mag();
  d.gyro = g.gyro();
  const std::size_t n = o.samples;
  d.samples.reserve(n);
  d.q_wb.reserve(n);
  d.accel_body_true.reserve(n);
  d.mag_body_true.reserve(n);
  if (d.gyro) d.omega_body_true_dps.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    TumbleStep st = g.next();
    if (o.coverage == Coverage::hemisphere && !(st.accel_body_true.z() > 0.0)) {
      return Unexpected(std::string("internal: hemisphere path left the upper half"));
    }
    d.samples.push_back(st.sample);
    d.q_wb.push_back(st.q_wb);
    d.accel_body_true.push_back(st.accel_body_true);
    d.mag_body_true.push_back(st.mag_body_true);
    if (d.gyro) d.omega_body_true_dps.push_back(st.omega_body_true_dps);
  }
  return d;
}

std::optional<std::string> Ellipse2dOptions::validate() const {
  if (samples < 1) return "samples must be >= 1";
  if (!finite(center)) return "center must be finite";
  if (!finite(semi_axes) || !(semi_axes.array() > 0.0).all()) return "semi_axes must be > 0";
  if (!finite(rotation_rad)) return "rotation_rad must be finite";
  if (!finite(radius) || radius <= 0) return "radius must be > 0";
  if (!finite(noise_sigma) || noise_sigma < 0) return "noise_sigma must be >= 0";
  if (!finite(arc_start_rad)) return "arc_start_rad must be finite";
  if (!finite(arc_rad) || arc_rad <= 0 || arc_rad > 2.0 * kPi + 1e-12) return "arc_rad must be in (0, 2π]";
  return std::nullopt;
}

Result<Ellipse2dData, std::string> simulateEllipse2d(const Ellipse2dOptions& o) {
  if (auto e = o.validate()) return Unexpected(*e);
  Ellipse2dData d;
  d.truth = {o.center, o.semi_axes, o.rotation_rad, o.radius, o.noise_sigma};
  Rng ra(o.seed, Stream::ellipse_angle);
  Rng rn(o.seed, Stream::ellipse_noise);
  const double c = std::cos(o.rotation_rad);
  const double s = std::sin(o.rotation_rad);
  Mat2 R;
  R << c, -s, s, c;
  d.points.reserve(o.samples);
  d.points_true.reserve(o.samples);
  for (std::size_t k = 0; k < o.samples; ++k) {
    const double phi = o.arc_start_rad + o.arc_rad * ra.uniform();
    const Vec2 local(o.radius * o.semi_axes.x() * std::cos(phi), o.radius * o.semi_axes.y() * std::sin(phi));
    const Vec2 p = o.center + R * local;
    d.points_true.push_back(p);
    Vec2 noise;
    noise.x() = rn.normal();
    noise.y() = rn.normal();
    d.points.push_back(p + o.noise_sigma * noise);
  }
  return d;
}

}  // namespace imucal::sim
