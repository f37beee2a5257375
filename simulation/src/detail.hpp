#pragma once
// Internal to simulation/: the random streams, rotation helpers, truth draws and the smooth path
// shared by the tumble and scenario generators (moved verbatim from tumble.cpp, so every seed
// keeps producing the same data; Exp and Log are the estimator's so3.hpp, bit-identical to the
// copies they replaced). The model equations are in the public headers.
#include <imucal/estimator/so3.hpp>
#include <imucal/estimator/units.hpp>
#include <imucal/simulation/tumble.hpp>

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace imucal::sim::detail {


constexpr double kPi = std::numbers::pi;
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
  // scenario effects (scenario.hpp)
  gyro_bias_walk = 10,
  hard_iron_walk = 11,
  temp_noise = 12,
};

// SplitMix64 (Steele, Lea & Flood 2014): decorrelates the per-stream seeds.
inline std::uint64_t splitMix64(std::uint64_t x) {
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

/// The half turn about body x: v_b → diag(1, −1, −1)·v_b.
inline Quat flipX() { return Quat(0.0, 1.0, 0.0, 0.0); }

inline double quantise(double x, double lsb_per_unit) {
  const double count = std::clamp(std::round(x * lsb_per_unit), -kMaxCount, kMaxCount);
  return count / lsb_per_unit;
}

inline Vec3 quantise(const Vec3& x, double lsb_per_unit) {
  return Vec3(quantise(x.x(), lsb_per_unit), quantise(x.y(), lsb_per_unit),
              quantise(x.z(), lsb_per_unit));
}

inline bool finite(double x) { return std::isfinite(x); }
template <class M>
inline bool finite(const Eigen::MatrixBase<M>& m) {
  return m.allFinite();
}

inline std::optional<std::string> validateTruth(const SensorTruth& t, const char* what) {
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
inline SensorTruth drawTruth(Rng& rng, const Vec3& v_world, const TumbleOptions& o, double lsb) {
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

inline GyroTruth drawGyroTruth(Rng& rng, const TumbleOptions& o) {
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
    const double target = o.smooth_rate_rms_dps / kRadToDeg;
    const double f = ms > 0 ? target / std::sqrt(ms) : 0.0;
    for (double& a : amp_) a *= f;
    k_ = k;
    sd_.assign(amp_.size(), 0.0);
    cd_.assign(amp_.size(), 0.0);
  }

  /// ω at the m midpoints t0 + (j + ½)·h, j = 0..m−1. One sin/cos per component at the first
  /// midpoint, then the angle-addition recurrence (error ~m·1e-16, restarted every call).
  /// sin(ω·h) and cos(ω·h) depend on h only and are cached (bit-identical to recomputing them).
  void midpoints(double t0, double h, int m, std::vector<Vec3>& out) const {
    out.assign(static_cast<std::size_t>(m), Vec3::Zero());
    if (h != cached_h_) {
      for (std::size_t n = 0; n < amp_.size(); ++n) {
        const double w = 2.0 * kPi * freq_[n];
        sd_[n] = std::sin(w * h);
        cd_[n] = std::cos(w * h);
      }
      cached_h_ = h;
    }
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < k_; ++j) {
        const std::size_t n = static_cast<std::size_t>(i * k_ + j);
        const double w = 2.0 * kPi * freq_[n];
        double sn = std::sin(w * (t0 + 0.5 * h) + phase_[n]);
        double cs = std::cos(w * (t0 + 0.5 * h) + phase_[n]);
        const double sd = sd_[n];
        const double cd = cd_[n];
        for (std::size_t q = 0; q < out.size(); ++q) {
          out[q](i) += amp_[n] * sn;
          const double sn1 = sn * cd + cs * sd;
          cs = cs * cd - sn * sd;
          sn = sn1;
        }
      }
    }
  }

  /// Heap bytes held (capacity of the component tables); fixed after construction.
  [[nodiscard]] std::size_t heapBytes() const {
    return (amp_.capacity() + freq_.capacity() + phase_.capacity() + sd_.capacity() +
            cd_.capacity()) * sizeof(double);
  }

 private:
  std::vector<double> amp_, freq_, phase_;
  mutable std::vector<double> sd_, cd_;  // sin(ω·h), cos(ω·h) of cached_h_
  mutable double cached_h_ = std::numeric_limits<double>::quiet_NaN();
  int k_ = 0;
};

/// Hemisphere barrier: adds ω_s = k·(e_z × g_b), which turns g_b towards +z
/// (ġ_b = g_b × ω ⇒ ġ_z gains k·(1 − g_z²)). Active below g_z = margin with k ramping as s²,
/// s = (margin − g_z)/margin; at g_z = 0 k exceeds |ω_random|, so ġ_z > 0 there and the body
/// gravity never crosses into z <= 0 (up to the substep's discretisation, which is checked).
inline Vec3 hemisphereSteer(const Vec3& g_b_unit, const Vec3& omega_rand) {
  constexpr double kMargin = 0.25;
  constexpr double kFloor = 0.3;  // [rad/s]
  const double gz = g_b_unit.z();
  if (gz >= kMargin) return Vec3::Zero();
  const double s = (kMargin - gz) / kMargin;
  const double k = s * s * (kFloor + 1.5 * omega_rand.norm());
  return k * Vec3::UnitZ().cross(g_b_unit);
}

/// One sample interval of the smooth path, from t0 = t_{k−1} over Δt = dt in m midpoint substeps:
/// q ← q ⊗ Exp(ω(t + h/2)·h) (the hemisphere barrier uses the attitude at the start of each
/// substep). Returns ω̄_k, the constant body rate that carries q_{k−1} into q_k in Δt [rad/s].
inline Vec3 smoothInterval(const SmoothRate& rate, Quat& q, double t0, double dt, int m,
                           bool hemisphere, const Vec3& up_w, std::vector<Vec3>& w_mid) {
  const double h = dt / m;
  rate.midpoints(t0, h, m, w_mid);
  const Quat q_prev = q;
  for (const Vec3& w_rand : w_mid) {
    Vec3 w = w_rand;
    if (hemisphere) w += hemisphereSteer(q.conjugate() * up_w, w_rand);
    q = q * so3::exp(w * h);
    q.normalize();
  }
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return so3::log(q_prev.conjugate() * q) / dt;
}

}  // namespace imucal::sim::detail
