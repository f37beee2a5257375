#pragma once
/// Synthetic tumble data with known truth: the test oracle of imucal.
///
/// Frames and conventions
/// ----------------------
///  - World frame w: the frame in which the reference vectors are given (the lab's gravity
///    [0, 0, 1] g, the Earth's field in NED [22.770, 5.329, 41.510] µT).
///  - Body frame b: the sensor axes. The attitude is q_wb (rotates body vectors into the world),
///    R_bw = R_wb^T, and a world vector is seen in the body as v_b = R_bw·v_w.
///  - The sensor sits at the centre of rotation and does not translate: the accelerometer sees
///    only gravity (no centripetal or linear acceleration), as in the lab's model.
///
/// Accelerometer and magnetometer model (the lab's)
/// ------------------------------------------------
///     m = D·v_b + b + n,     v_b = R_bw·v_w,     n ~ N(0, σ² I₃),
/// then, when quantisation is on, m ← round(m·L)/L with L the sensitivity [LSB per unit] and the
/// count clamped to the 16-bit range [−32767, 32767]. The ideal correction is A = D⁻¹, bias b,
/// radius |v_w|: A·(m − b) = v_b + A·n.
/// The lab draws, independently for each sensor, with U a fresh uniform [0, 1) draw per entry:
///     D = I + s·diag(U − 0.5) + c·(U − 0.5)₃ₓ₃     (s = 0.2, c = 0.04),
///     b_i = f·(2U − 1)·|v_w|           (f = 0.5, i.e. b_i ~ U(−0.5, 0.5)·|v_w|),
///     σ = 0.05·|v_w|.
///
/// Smooth path
/// -----------
/// The random part of the body rate is, per axis i, ω_i(t) = Σ_j A_ij·sin(2π f_ij t + φ_ij)
/// (TumbleOptions::smooth_*; the A_ij are scaled so that the time-mean of |ω|² is
/// smooth_rate_rms_dps²). The attitude starts uniformly random at t = −Δt and is integrated with
/// smooth_substeps midpoint steps per sample, q ← q ⊗ Exp(ω(t + h/2)·h); that discrete path *is*
/// the truth (q_wb), and the gyro is derived from it as below, so gyro and attitude agree exactly.
///
/// Gyroscope model (smooth path only)
/// ----------------------------------
///     gyro_k = diag(scale)·ω̄_k + bias + n_k,   n_k ~ N(0, noise² I₃)   [deg/s]
/// where ω̄_k is the *mean body rate over the interval ending at sample k*: the constant body
/// rate that carries the attitude of sample k−1 into that of sample k in Δt = 1/rate_hz,
///     q_wb,k = q_wb,k−1 ⊗ Exp(ω̄_k·Δt),     Exp(θ) = [cos(|θ|/2), sin(|θ|/2)·θ/|θ|] (so3::exp).
/// Integrating the noise-free, bias- and scale-corrected gyro with this recursion from q_wb,0
/// reproduces the attitude to rounding error; equivalently v_b,k = Exp(−ω̄_k·Δt)·v_b,k−1.
/// (Sample 0's rate is the mean over the interval before t = 0, so it is as meaningful as any
/// other.) Quantised, when quantisation is on, to the gyro's own sensitivity (default ±2000 deg/s
/// full scale, 16.4 LSB per deg/s). A bias random walk, angle random walk and temperature are
/// the streaming scenario's effects (scenario.hpp).
///
/// Randomness
/// ----------
/// std::mt19937_64 (its output sequence is fixed by the C++ standard), seeded per purpose
/// (accel truth, mag truth, gyro truth, path, each sensor's noise) from TumbleOptions::seed
/// through SplitMix64, so that e.g. overriding the accel truth or changing the sample count leaves
/// every other draw unchanged (a longer tumble extends a shorter one with the same seed).
/// Uniform and normal variates are made by hand from the raw 64-bit output (53-bit uniforms,
/// Marsaglia's polar method), not by std:: distributions, whose output differs between standard
/// libraries; only libm's last-bit differences (std::log, std::sin, ...) can make results differ
/// between toolchains. Same seed → identical data on this toolchain; no std::random_device.
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace imucal::sim {

/// Truth of one vector sensor (accelerometer or magnetometer): m = D·R_bw·v_world + b + n.
struct SensorTruth {
  Mat3 D = Mat3::Identity();      ///< distortion (scale, cross-coupling, soft iron) [1]
  Vec3 b = Vec3::Zero();          ///< bias / hard iron [sensor unit]
  Vec3 v_world = Vec3::UnitZ();   ///< reference vector in the world frame [sensor unit]
  double noise_sigma = 0.0;       ///< white noise σ per axis [sensor unit]
  double lsb_per_unit = 1.0;      ///< sensitivity used for quantisation [LSB per sensor unit]

  /// The ideal calibration: corrected = A·(m − b) with A = D⁻¹, |corrected| = radius().
  [[nodiscard]] Mat3 idealA() const { return D.inverse(); }
  [[nodiscard]] double radius() const { return v_world.norm(); }
};

/// Truth of the gyroscope: gyro = diag(scale)·ω̄_b + bias + n [deg/s].
struct GyroTruth {
  Vec3 bias_dps = Vec3::Zero();   ///< constant bias [deg/s]
  Vec3 scale = Vec3::Ones();      ///< per-axis scale factor [1]
  double noise_dps = 0.0;         ///< white noise σ per axis per sample [deg/s]
  double lsb_per_unit = 16.4;     ///< sensitivity for quantisation [LSB per deg/s] (±2000 deg/s)
};

enum class Coverage {
  full,        ///< attitudes over all of SO(3)
  /// Never upside down: the body-frame gravity direction has z > 0 in every sample. The random
  /// path is uniform on that half; the smooth path is turned back by a barrier rate
  /// ω_s = k(g_z)·(e_z × g_b) below g_z = 0.25, and in practice stays above g_z ≈ 0.05.
  hemisphere,
};

enum class Path {
  random,  ///< independent uniformly random attitudes (the lab's CreateRandomAttitude); no gyro
  smooth,  ///< a smooth random rotation sampled at rate_hz, with consistent gyro samples
};

struct TumbleOptions {
  std::size_t samples = 1000;     ///< number of samples (>= 1)
  std::uint64_t seed = 1;         ///< seeds every random draw
  Coverage coverage = Coverage::full;
  Path path = Path::random;
  double rate_hz = 50.0;          ///< sample rate; t_ns = round(k·1e9/rate_hz) on both paths [Hz]
  double noise_fraction = 0.05;   ///< σ of accel and mag noise as a fraction of |v_world| [1]
  bool quantise = true;           ///< round to whole counts of lsb_per_unit (and clamp to 16 bit)
  Vec3 gravity_world_g{0.0, 0.0, 1.0};              ///< reference for the accelerometer [g]
  Vec3 field_world_uT{22.770, 5.329, 41.510};      ///< reference for the magnetometer, NED [µT]
  double accel_lsb_per_g = 16383.5;                 ///< the lab's accel sensitivity [LSB/g]
  double mag_lsb_per_uT = 1.0 / 0.15;               ///< AK8963 16-bit [LSB/µT]
  double distortion_scale = 0.2;  ///< s in D = I + s·diag(U−0.5) + c·(U−0.5)₃ₓ₃ [1]
  double distortion_cross = 0.04; ///< c in the same formula [1]
  double bias_fraction = 0.5;     ///< bias per axis ~ U(−f, f)·|v_world| [1]

  /// Fix the truth instead of drawing it. Everything is then taken from the override, including
  /// its v_world (which replaces gravity_world_g / field_world_uT), noise_sigma and lsb_per_unit.
  /// Coverage::hemisphere always refers to the accelerometer's v_world direction.
  std::optional<SensorTruth> accel_truth;
  std::optional<SensorTruth> mag_truth;

  // --- smooth path only ---------------------------------------------------------------------
  /// RMS of |ω_b| of the random part of the motion [deg/s]. The rate of each axis is a sum of
  /// smooth_components sinusoids with random frequency in [smooth_freq_min_hz, smooth_freq_max_hz],
  /// random phase and Rayleigh-distributed amplitude.
  /// The defaults make a one-minute tumble hit about 90 % (at least 70 %) of 100 equal-area cells
  /// of the sphere of body-gravity directions.
  double smooth_rate_rms_dps = 75.0;
  int smooth_components = 6;
  double smooth_freq_min_hz = 0.02;
  double smooth_freq_max_hz = 0.2;
  int smooth_substeps = 8;        ///< integration substeps per sample period (midpoint rule)
  /// Gyro truth draws: bias_i ~ U(−max, max), scale_i = 1 + U(−max, max), white noise σ.
  double gyro_bias_max_dps = 2.0;
  double gyro_scale_error_max = 0.03;
  double gyro_noise_dps = 0.1;
  std::optional<GyroTruth> gyro_truth;  ///< fix the gyro truth instead of drawing it

  /// Empty when valid, else why not.
  [[nodiscard]] std::optional<std::string> validate() const;
};

struct TumbleData {
  /// Samples with accel and mag (and time) present; the smooth path also carries gyro.
  std::vector<Sample> samples;
  SensorTruth accel;                 ///< accelerometer truth, v_world = gravity_world_g
  SensorTruth mag;                   ///< magnetometer truth, v_world = field_world_uT
  std::optional<GyroTruth> gyro;     ///< present on the smooth path
  double rate_hz = 0.0;              ///< sample rate [Hz]; Δt = 1/rate_hz is exact
  /// Per-sample truth, aligned with samples:
  std::vector<Quat> q_wb;            ///< attitude (body → world)
  std::vector<Vec3> accel_body_true; ///< noise-free R_bw·gravity_world_g [g]
  std::vector<Vec3> mag_body_true;   ///< noise-free R_bw·field_world_uT [µT]
  std::vector<Vec3> omega_body_true_dps;  ///< smooth path: the true ω̄_b,k [deg/s]; else empty
};

/// Simulates a tumble of options.samples samples. Fails (with the reason) when the options are
/// invalid. Identical to taking options.samples steps of a TumbleGenerator.
[[nodiscard]] Result<TumbleData, std::string> simulateTumble(const TumbleOptions& options);

/// One step of a TumbleGenerator: a sample and its per-sample truth.
struct TumbleStep {
  Sample sample;
  Quat q_wb = Quat::Identity();            ///< attitude (body → world)
  Vec3 accel_body_true = Vec3::Zero();     ///< noise-free R_bw·accel v_world [g]
  Vec3 mag_body_true = Vec3::Zero();       ///< noise-free R_bw·mag v_world [µT]
  Vec3 omega_body_true_dps = Vec3::Zero(); ///< smooth path: ω̄_b of this sample [deg/s]; else 0
};

/// The same tumble as simulateTumble, one sample at a time in constant memory, for streams longer
/// than is sensible to hold (hours at 100 Hz). options.samples is ignored: next() can be called
/// without limit (t_ns = round(k·1e9/rate_hz) is exact while below 2^53 ns, about 104 days).
/// Move-only.
class TumbleGenerator {
 public:
  [[nodiscard]] static Result<TumbleGenerator, std::string> create(const TumbleOptions& options);

  TumbleGenerator(TumbleGenerator&&) noexcept;
  TumbleGenerator& operator=(TumbleGenerator&&) noexcept;
  TumbleGenerator(const TumbleGenerator&) = delete;
  TumbleGenerator& operator=(const TumbleGenerator&) = delete;
  ~TumbleGenerator();

  /// The next sample (index index() before the call) and its truth.
  [[nodiscard]] TumbleStep next();
  [[nodiscard]] std::size_t index() const;  ///< number of samples generated so far

  [[nodiscard]] const SensorTruth& accel() const;
  [[nodiscard]] const SensorTruth& mag() const;
  [[nodiscard]] const std::optional<GyroTruth>& gyro() const;
  [[nodiscard]] double rateHz() const;

 private:
  struct Impl;
  explicit TumbleGenerator(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// Uniformly distributed random attitudes (Haar measure on SO(3)): each a normalised 4D
/// standard normal vector, as a unit quaternion with w >= 0. With Coverage::hemisphere, an
/// attitude whose body-frame image of `up_world` has z <= 0 is composed with a half turn about
/// the body x axis (left-invariance keeps the result uniform on that half). These are the
/// attitudes of Path::random (same seed, same attitudes). up_world must be non-zero.
[[nodiscard]] std::vector<Quat> randomAttitudes(std::size_t n, std::uint64_t seed,
                                                Coverage coverage = Coverage::full,
                                                const Vec3& up_world = Vec3::UnitZ());

// ------------------------------------------------------------------------------------------------
// 2D ellipse: the lab's hypothetical 2D sensor.
//
//     p = c + R(θ)·(ρ·a·cos φ, ρ·b·sin φ) + n,    n ~ N(0, σ² I₂),   φ ~ U(φ₀, φ₀ + arc)
//
// so that the noise-free points satisfy (x'/a)² + (y'/b)² = ρ² with (x', y') = R(θ)ᵀ·(p − c),
// i.e. (x − x0)²/a² + (y − y0)²/b² = ρ² when θ = 0.
struct Ellipse2dTruth {
  Vec2 center = Vec2::Zero();       ///< (x0, y0) [unit]
  Vec2 semi_axes = Vec2::Ones();    ///< (a, b) [1] (scale of the unit circle per axis)
  double rotation_rad = 0.0;        ///< θ, rotation of the axes about the centre [rad]
  double radius = 1.0;              ///< ρ (the R of the lab's equation) [unit]
  double noise_sigma = 0.0;         ///< σ per axis [unit]
};

struct Ellipse2dOptions {
  std::size_t samples = 500;        ///< (>= 1)
  std::uint64_t seed = 1;
  Vec2 center{0.3, -0.2};
  Vec2 semi_axes{1.2, 0.8};
  double rotation_rad = 0.0;
  double radius = 1.0;
  double noise_sigma = 0.01;
  double arc_start_rad = 0.0;       ///< φ₀
  double arc_rad = 2.0 * 3.14159265358979323846;  ///< arc covered, (0, 2π]

  [[nodiscard]] std::optional<std::string> validate() const;
};

struct Ellipse2dData {
  std::vector<Vec2> points;         ///< noisy points
  std::vector<Vec2> points_true;    ///< the same points without noise
  Ellipse2dTruth truth;
};

[[nodiscard]] Result<Ellipse2dData, std::string> simulateEllipse2d(const Ellipse2dOptions& options);

}  // namespace imucal::sim
