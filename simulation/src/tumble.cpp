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

namespace imucal::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegPerRad = 180.0 / kPi;
constexpr double kMaxCount = 32767.0;  // 16-bit signed sensor registers, symmetric clamp

// One independent random stream per purpose, so that fixing one truth or changing the number of
// samples does not shift any other draw.
enum class Stream : std::uint64_t {
  accel_truth = 1,
  mag_truth = 2,
  gyro_truth = 3,
  path = 4,
  accel_noise = 5,
  mag_noise = 6,
  gyro_noise = 7,
  ellipse_angle = 8,
  ellipse_noise = 9,
};

// SplitMix64 (Steele, Lea & Flood 2014): decorrelates the per-stream seeds.
std::uint64_t splitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27U)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31U);
}

// Portable variates from std::mt19937_64, whose raw output is fixed by the standard.
class Rng {
 public:
  Rng(std::uint64_t seed, Stream stream)
      : gen_(splitMix64(seed ^ splitMix64(static_cast<std::uint64_t>(stream)))) {}

  /// Uniform on [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(gen_() >> 11U) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

  /// Standard normal, Marsaglia's polar method (uses the spare value of each pair).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u = 0;
    double v = 0;
    double s = 0;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }
  Vec3 normal3() {
    Vec3 n;
    n.x() = normal();
    n.y() = normal();
    n.z() = normal();
    return n;
  }

  /// Haar-uniform rotation: a normalised 4D standard normal vector, with w >= 0.
  Quat uniformRotation() {
    Eigen::Vector4d x;
    double n2 = 0;
    do {
      for (int i = 0; i < 4; ++i) x(i) = normal();
      n2 = x.squaredNorm();
    } while (n2 < 1e-12);
    x /= std::sqrt(n2);
    if (x(0) < 0) x = -x;
    return Quat(x(0), x(1), x(2), x(3));
  }

 private:
  std::mt19937_64 gen_;
  double spare_ = 0;
  bool has_spare_ = false;
};

/// Exp: rotation vector θ [rad] → unit quaternion (cos(|θ|/2), sin(|θ|/2)·θ/|θ|).
Quat expQ(const Vec3& theta) {
  const double a = theta.norm();
  if (a < 1e-8) {  // second-order series; exact to rounding at this size
    Quat q(1.0 - a * a / 8.0, 0.5 * theta.x(), 0.5 * theta.y(), 0.5 * theta.z());
    q.normalize();
    return q;
  }
  const double s = std::sin(0.5 * a) / a;
  return Quat(std::cos(0.5 * a), s * theta.x(), s * theta.y(), s * theta.z());
}

/// Log: unit quaternion → rotation vector [rad] of the shortest rotation, |θ| <= π.
Vec3 logQ(Quat q) {
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Vec3 v = q.vec();
  const double s = v.norm();
  if (s < 1e-10) return (2.0 / q.w()) * v;
  return (2.0 * std::atan2(s, q.w()) / s) * v;
}

/// The half turn about body x: v_b → diag(1, −1, −1)·v_b.
Quat flipX() { return Quat(0.0, 1.0, 0.0, 0.0); }

double quantise(double x, double lsb_per_unit) {
  const double count = std::clamp(std::round(x * lsb_per_unit), -kMaxCount, kMaxCount);
  return count / lsb_per_unit;
}

Vec3 quantise(const Vec3& x, double lsb_per_unit) {
  return Vec3(quantise(x.x(), lsb_per_unit), quantise(x.y(), lsb_per_unit),
              quantise(x.z(), lsb_per_unit));
}

bool finite(double x) { return std::isfinite(x); }
template <class M>
bool finite(const Eigen::MatrixBase<M>& m) {
  return m.allFinite();
}

std::optional<std::string> validateTruth(const SensorTruth& t, const char* what) {
  const std::string w = what;
  if (!finite(t.D) || !finite(t.b) || !finite(t.v_world)) return w + ": non-finite D, b or v_world";
  if (t.v_world.norm() <= 0) return w + ": v_world is zero";
  // |det D| / ‖D‖³ is scale-free and 0 exactly for a singular D.
  const double scale = t.D.norm();
  if (!(std::abs(t.D.determinant()) > 1e-12 * scale * scale * scale)) return w + ": D is singular";
  if (!finite(t.noise_sigma) || t.noise_sigma < 0) return w + ": noise_sigma must be >= 0";
  if (!finite(t.lsb_per_unit) || t.lsb_per_unit <= 0) return w + ": lsb_per_unit must be > 0";
  return std::nullopt;
}

/// The lab's draw: D = I + s·diag(U−0.5) + c·(U−0.5)₃ₓ₃, b_i = f·(2U−1)·|v|, σ = k·|v|.
SensorTruth drawTruth(Rng& rng, const Vec3& v_world, const TumbleOptions& o, double lsb) {
  SensorTruth t;
  t.v_world = v_world;
  const double r = v_world.norm();
  Mat3 D = Mat3::Identity();
  for (int i = 0; i < 3; ++i) D(i, i) += o.distortion_scale * (rng.uniform() - 0.5);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) D(i, j) += o.distortion_cross * (rng.uniform() - 0.5);
  }
  t.D = D;
  for (int i = 0; i < 3; ++i) t.b(i) = o.bias_fraction * (2.0 * rng.uniform() - 1.0) * r;
  t.noise_sigma = o.noise_fraction * r;
  t.lsb_per_unit = lsb;
  return t;
}

GyroTruth drawGyroTruth(Rng& rng, const TumbleOptions& o) {
  GyroTruth g;
  for (int i = 0; i < 3; ++i) g.bias_dps(i) = o.gyro_bias_max_dps * (2.0 * rng.uniform() - 1.0);
  for (int i = 0; i < 3; ++i) g.scale(i) = 1.0 + o.gyro_scale_error_max * (2.0 * rng.uniform() - 1.0);
  g.noise_dps = o.gyro_noise_dps;
  return g;
}

/// The random part of the smooth motion: ω_i(t) = Σ_j A_ij·sin(2π f_ij t + φ_ij) [rad/s], with the
/// amplitudes normalised so that the time-average of |ω|² is smooth_rate_rms_dps².
class SmoothRate {
 public:
  SmoothRate(Rng& rng, const TumbleOptions& o) {
    const int k = o.smooth_components;
    amp_.resize(3 * k);
    freq_.resize(3 * k);
    phase_.resize(3 * k);
    double ms = 0;  // Σ A²/2
    const double lf0 = std::log(o.smooth_freq_min_hz);
    const double lf1 = std::log(o.smooth_freq_max_hz);
    for (std::size_t n = 0; n < amp_.size(); ++n) {
      // Rayleigh amplitude (the envelope of a narrow-band Gaussian process), log-uniform frequency.
      amp_[n] = std::sqrt(-2.0 * std::log(1.0 - rng.uniform()));
      freq_[n] = std::exp(rng.uniform(lf0, lf1));
      phase_[n] = rng.uniform(0.0, 2.0 * kPi);
      ms += 0.5 * amp_[n] * amp_[n];
    }
    const double target = o.smooth_rate_rms_dps / kDegPerRad;
    const double f = ms > 0 ? target / std::sqrt(ms) : 0.0;
    for (double& a : amp_) a *= f;
    k_ = k;
  }

  /// ω at the m midpoints t0 + (j + ½)·h, j = 0..m−1. One sin/cos per component at the first
  /// midpoint, then the angle-addition recurrence (error ~m·1e-16, restarted every call).
  void midpoints(double t0, double h, int m, std::vector<Vec3>& out) const {
    out.assign(static_cast<std::size_t>(m), Vec3::Zero());
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < k_; ++j) {
        const std::size_t n = static_cast<std::size_t>(i * k_ + j);
        const double w = 2.0 * kPi * freq_[n];
        double sn = std::sin(w * (t0 + 0.5 * h) + phase_[n]);
        double cs = std::cos(w * (t0 + 0.5 * h) + phase_[n]);
        const double sd = std::sin(w * h);
        const double cd = std::cos(w * h);
        for (std::size_t q = 0; q < out.size(); ++q) {
          out[q](i) += amp_[n] * sn;
          const double sn1 = sn * cd + cs * sd;
          cs = cs * cd - sn * sd;
          sn = sn1;
        }
      }
    }
  }

 private:
  std::vector<double> amp_, freq_, phase_;
  int k_ = 0;
};

/// Hemisphere barrier: adds ω_s = k·(e_z × g_b), which turns g_b towards +z
/// (ġ_b = g_b × ω ⇒ ġ_z gains k·(1 − g_z²)). Active below g_z = margin with k ramping as s²,
/// s = (margin − g_z)/margin; at g_z = 0 k exceeds |ω_random|, so ġ_z > 0 there and the body
/// gravity never crosses into z <= 0 (up to the substep's discretisation, which is checked).
Vec3 hemisphereSteer(const Vec3& g_b_unit, const Vec3& omega_rand) {
  constexpr double kMargin = 0.25;
  constexpr double kFloor = 0.3;  // [rad/s]
  const double gz = g_b_unit.z();
  if (gz >= kMargin) return Vec3::Zero();
  const double s = (kMargin - gz) / kMargin;
  const double k = s * s * (kFloor + 1.5 * omega_rand.norm());
  return k * Vec3::UnitZ().cross(g_b_unit);
}

}  // namespace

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
    const int m = opt.smooth_substeps;
    const double h = dt / m;
    const double t0 = (static_cast<double>(k) - 1.0) * dt;
    rate->midpoints(t0, h, m, w_mid);
    const Quat q_prev = q;
    for (const Vec3& w_rand : w_mid) {
      // Midpoint rule: q ← q ⊗ Exp(ω(t + h/2)·h); the barrier uses the attitude at the start.
      Vec3 w = w_rand;
      if (opt.coverage == Coverage::hemisphere) w += hemisphereSteer(q.conjugate() * up_w, w_rand);
      q = q * expQ(w * h);
      q.normalize();
    }
    if (q.w() < 0) q.coeffs() = -q.coeffs();
    q_wb = q;
    // ω̄_k: the constant body rate that carries q_{k−1} into q_k in Δt.
    omega_rad = logQ(q_prev.conjugate() * q) / dt;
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
      st.omega_body_true_dps = omega_rad * kDegPerRad;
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
