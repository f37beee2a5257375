#pragma once
/// Online gyroscope bias and per-axis scale: an error-state Kalman filter of attitude, bias and
/// scale aided by the calibrated accelerometer and magnetometer (issue 3, requirement 3).
///
/// State and units
/// ---------------
///   nominal:  q_wb (unit quaternion, body → world), b [deg/s], s (per-axis scale) [1]
///   error:    δx = (δθ [rad], δb [deg/s], δs [1]) ∈ R⁹,   q_wb = q̂_wb ⊗ Exp(δθ) (body-frame,
///             right perturbation), b = b̂ + δb, s = ŝ + δs;  P = Cov(δx) (9×9).
///
/// Gyro model (exact inverse of the simulator's gyro = diag(s)·ω̄ + b + n):
///     ω_b = k · diag(s)⁻¹ · (g − b),     k = π/180  [rad/s],
/// where g is the gyro sample at t_k and ω_b the mean body rate over (t_{k−1}, t_k].
///
/// Prediction with each gyro sample, Δt = (t_k − t_{k−1})·1e−9 s:
///     q̂ ← q̂ ⊗ Exp(ω̂·Δt),   b̂, ŝ unchanged,
///     δθ' = Exp(−φ)·δθ + J_r(φ)·Δt·(∂ω/∂b·δb + ∂ω/∂s·δs) + J_r(φ)·Δt·k·diag(ŝ)⁻¹·n,   φ = ω̂Δt,
///     ∂ω/∂b = −k·diag(1/ŝ),   ∂ω/∂s = −k·diag((g − b̂)/ŝ²),
/// b and s are random walks (bias_walk, scale_walk). P is propagated by blocks: only the three
/// attitude rows of F = [[Φ, F_b, F_s], [0, I, 0], [0, 0, I]] differ from the identity.
/// Δt <= 0 or > max_dt_s is rejected (counted; for a gap the clock is re-anchored, nothing else).
///
/// Direction updates (calibrated sensors, unit vectors):
///     z = c/|c|,  c = A·(m − b_cal),    h(q) = R_wbᵀ·u_w,    H_θ = [h]×   (∂h/∂δθ),
/// projected on an orthonormal basis E = (e1, e2) of the tangent plane at h (the radial part of
/// z − h is second order and carries no information): y = E·(z − h), H = E·H_θ, R = σ_dir²·I₂.
/// The accelerometer's specific force is used only when | |c|/radius − 1 | <= accel_norm_tolerance
/// (no linear acceleration); u_w = e_z of the filter's world frame.
///
/// World frame and the magnetometer. The filter's world frame is defined by the data: e_z along
/// the measured gravity (the accelerometer's specific force at rest) and e_x along the horizontal
/// part of the field, so the field direction is u_m = (√(1 − c²), 0, c) with c = cos(angle between
/// gravity and field). c is rotation invariant, so it is learnt online as the running mean of
/// (a·m)/(r_a·r_m) over accepted calibrated pairs (unbiased: the two noises are independent and
/// zero-mean), and the attitude is initialised TRIAD-style from the first accepted pair. Using the
/// full field direction (rather than only its part perpendicular to gravity) keeps the model a
/// function of the state alone, with an exact Jacobian; disturbances are caught by the magnitude
/// check | |c|/radius − 1 | <= mag_norm_tolerance and by the innovation gate. Without a
/// magnetometer the heading is unobservable and its variance grows; bias and scale about the
/// vertical then depend on the motion turning that axis away from vertical.
///
/// Stillness. A StillnessDetector runs on the raw samples. When it commits a still period, its
/// mean is applied once as a pseudo-measurement of b (R = diag(stderr²)); for each later sample of
/// the committed period a zero-rate update z = g, h = b, R = diag(s²) (s: the period's sample
/// std, at least gyro_noise_dps/4) is applied and the prediction uses ω = 0 (no gyro noise enters
/// the attitude, so the sample is used once). A zero-rate innovation outside the gate (the motion
/// restarted) falls back to the ordinary prediction.
///
/// Lost attitude: after reset_after_rejections consecutive gated gravity directions (a jump, a
/// long gap) the attitude restarts from the current pair (TRIAD), keeping bias and scale.
///
/// Every update is gated: NIS = yᵀS⁻¹y <= direction_gate_chi2 (2 dof) or bias_gate_chi2 (3 dof),
/// S factorised by Cholesky, never inverted. R is diagonal, so the rows are then applied as
/// sequential scalar updates, each in Joseph form (I − khᵀ)P(I − khᵀ)ᵀ + r·kkᵀ written out as two
/// rank-one corrections per column (only the three non-zero entries of each h are used), then P is
/// re-symmetrised. The accel and mag directions are gated separately against the prior and their
/// accepted rows applied in one sequence. After each correction the error is reset to the new
/// nominal, P_θ· ← G·P_θ·, G = I − ½[δθ]×. A rejected measurement (non-finite, norm, gate, failed
/// factorisation, or a non-positive diagonal after the update) leaves state and covariance
/// untouched and is counted.
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/stillness.hpp>
#include <imucal/estimator/types.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>

namespace imucal {

using Quat = Eigen::Quaterniond;
using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat9 = Eigen::Matrix<double, 9, 9>;

namespace gyro {

/// Exp: R³ → unit quaternions, Exp(θ) = [cos(|θ|/2), sin(|θ|/2)·θ/|θ|] (series below 1e−8 rad).
[[nodiscard]] Quat expQuat(const Vec3& theta_rad);
/// Log: the inverse of expQuat on unit quaternions (the shorter rotation) [rad].
[[nodiscard]] Vec3 logQuat(const Quat& q);
/// [v]×, the cross-product matrix: [v]×·w = v × w.
[[nodiscard]] Mat3 skew(const Vec3& v);
/// Right Jacobian of SO(3): Exp(φ + δ) ≈ Exp(φ)·Exp(J_r(φ)·δ).
[[nodiscard]] Mat3 rightJacobian(const Vec3& phi_rad);

/// ω_b = k·diag(s)⁻¹·(g − b) [rad/s]; optional Jacobians ∂ω/∂b [rad/s per deg/s], ∂ω/∂s [rad/s].
[[nodiscard]] Vec3 bodyRate(const Vec3& gyro_dps, const Vec3& bias_dps, const Vec3& scale,
                            Mat3* d_bias = nullptr, Mat3* d_scale = nullptr);

/// h = R_wbᵀ·u_w, a world direction seen in the body; optional H = ∂h/∂δθ for q = q̂ ⊗ Exp(δθ).
[[nodiscard]] Vec3 bodyDirection(const Quat& q_wb, const Vec3& u_w, Mat3* d_theta = nullptr);

/// The error-state transition of one prediction step: q' = q ⊗ Exp(bodyRate(g, b, s)·Δt).
/// Returns q̂'; Φ = ∂δθ'/∂δθ, F_b = ∂δθ'/∂δb, F_s = ∂δθ'/∂δs.
[[nodiscard]] Quat propagate(const Quat& q_wb, const Vec3& gyro_dps, const Vec3& bias_dps,
                             const Vec3& scale, double dt_s, Mat3* phi = nullptr,
                             Mat3* f_bias = nullptr, Mat3* f_scale = nullptr);

}  // namespace gyro

struct GyroFilterOptions {
  double gyro_noise_dps = 0.1;             ///< white gyro noise σ per axis per sample [deg/s]
  double bias_walk_dps_per_sqrt_s = 1e-4;  ///< bias random walk [deg/s/√s]
  double scale_walk_per_sqrt_s = 1e-6;     ///< scale random walk [1/√s]
  double initial_bias_std_dps = 3.0;       ///< prior σ of each bias component [deg/s]
  double initial_scale_std = 0.05;         ///< prior σ of each scale factor [1]
  double initial_attitude_std_rad = 0.2;   ///< σ of the TRIAD initial attitude per axis [rad]
  double accel_direction_std_rad = 0.02;   ///< σ of the calibrated gravity direction [rad]
  double mag_direction_std_rad = 0.03;     ///< σ of the calibrated field direction [rad]
  double accel_norm_tolerance = 0.1;       ///< accept accel when | |a|/r − 1 | <= this [1]
  double mag_norm_tolerance = 0.15;        ///< accept mag when | |m|/r − 1 | <= this [1]
  double direction_gate_chi2 = 13.82;      ///< accel/mag innovation gate, χ²₂ at 99.9 % [1]
  double bias_gate_chi2 = 16.27;           ///< still-bias/zero-rate gate, χ²₃ at 99.9 % [1]
  double max_dt_s = 0.5;                   ///< larger time steps are gaps [s]
  /// After this many consecutive gravity directions rejected by the gate the attitude is taken
  /// as lost and restarted from the current accel/mag pair (TRIAD) [samples].
  int reset_after_rejections = 100;
  bool use_mag = true;                     ///< use the magnetometer's field direction
  bool use_stillness = true;               ///< use the stillness detector's bias
  StillnessOptions stillness;              ///< options of the internal stillness detector

  /// Empty when valid, else why not.
  [[nodiscard]] std::optional<std::string> validate() const;
};

/// Outcome of one measurement or prediction within GyroFilter::update().
enum class GyroUpdateStatus : std::uint8_t {
  applied,
  absent,               ///< channel not in the sample, disabled, or not applicable now
  not_initialised,      ///< waiting for the first accepted accelerometer sample
  rejected_nonfinite,   ///< NaN or infinity in the sample (the whole sample is rejected)
  rejected_dt,          ///< Δt <= 0 or > max_dt_s
  rejected_norm,        ///< | |v|/r − 1 | above the tolerance
  rejected_gate,        ///< NIS above the gate (direction_gate_chi2 or bias_gate_chi2)
  rejected_numerical,   ///< Cholesky of S failed, or the updated covariance was not positive
};
[[nodiscard]] const char* name(GyroUpdateStatus s);

/// What update() did with one sample.
struct GyroStepReport {
  GyroUpdateStatus predict = GyroUpdateStatus::absent;
  GyroUpdateStatus accel = GyroUpdateStatus::absent;
  GyroUpdateStatus mag = GyroUpdateStatus::absent;
  GyroUpdateStatus stillness = GyroUpdateStatus::absent;  ///< pseudo-measurement or zero-rate
  StillnessStatus detector = StillnessStatus::filling;
};

struct GyroFilterCounters {
  std::int64_t samples = 0;              ///< samples offered
  std::int64_t rejected_nonfinite = 0;   ///< whole samples rejected for NaN/inf
  std::int64_t predictions = 0;          ///< gyro predictions applied (incl. zero-rate ones)
  std::int64_t rejected_dt = 0;
  std::int64_t accel_applied = 0, accel_rejected_norm = 0, accel_rejected_gate = 0;
  std::int64_t mag_applied = 0, mag_rejected_norm = 0, mag_rejected_gate = 0;
  std::int64_t still_bias_applied = 0;   ///< committed still-period means applied
  std::int64_t zero_rate_applied = 0, zero_rate_rejected_gate = 0;
  std::int64_t rejected_numerical = 0;   ///< failed Cholesky or non-positive covariance
  std::int64_t attitude_resets = 0;      ///< restarts after reset_after_rejections gated accels
};

struct GyroEstimate {
  bool initialised = false;
  Vec3 bias_dps = Vec3::Zero();       ///< b̂ [deg/s]
  Vec3 bias_std_dps = Vec3::Zero();   ///< √diag(P_bb) [deg/s]
  Vec3 scale = Vec3::Ones();          ///< ŝ [1]
  Vec3 scale_std = Vec3::Zero();      ///< √diag(P_ss) [1]
  Quat q_wb = Quat::Identity();       ///< attitude in the filter's world frame (see header)
  Vec3 attitude_std_rad = Vec3::Zero();  ///< √diag(P_θθ), body-frame axes [rad]
  double field_cos_dip = 0.0;         ///< c = cos(gravity, field) learnt so far [1]
};

class GyroFilter {
 public:
  /// Fails with the reason when the options are invalid. The calibrations map raw accel [g]
  /// and mag [µT] to corrected vectors of magnitude ≈ radius (EllipsoidCalibration::correct).
  [[nodiscard]] static Result<GyroFilter, std::string> create(
      const GyroFilterOptions& options, const EllipsoidCalibration& accel_cal = {},
      const EllipsoidCalibration& mag_cal = {});

  /// One sample: stillness detector, prediction with the gyro, then the zero-rate or
  /// still-period update, the accelerometer update and the magnetometer update.
  GyroStepReport update(const Sample& s);

  void setAccelCalibration(const EllipsoidCalibration& cal) { accel_cal_ = cal; }
  void setMagCalibration(const EllipsoidCalibration& cal) { mag_cal_ = cal; }

  [[nodiscard]] GyroEstimate estimate() const;
  [[nodiscard]] const Mat9& covariance() const { return P_; }
  /// True when P is symmetric (to 1e−12 relative) and its Cholesky factorisation succeeds.
  [[nodiscard]] bool covarianceIsPositiveDefinite() const;
  [[nodiscard]] const GyroFilterCounters& counters() const { return counters_; }
  [[nodiscard]] const StillnessDetector& stillness() const { return detector_; }
  [[nodiscard]] const GyroFilterOptions& options() const { return options_; }

 private:
  GyroFilter(const GyroFilterOptions& options, StillnessDetector detector,
             const EllipsoidCalibration& accel_cal, const EllipsoidCalibration& mag_cal);
  [[nodiscard]] static Quat triad(const Vec3& accel_dir, const std::optional<Vec3>& mag_dir);
  void initialise(const Vec3& accel_dir, const std::optional<Vec3>& mag_dir);
  void resetAttitude(const Vec3& accel_dir, const std::optional<Vec3>& mag_dir);
  GyroUpdateStatus predict(const Sample& s, bool zero_rate);
  /// A direction measurement projected on the tangent plane: y = E·(z − h), H = E·H_θ (θ columns).
  struct DirectionRows {
    Eigen::Matrix<double, 2, 3> H;
    Eigen::Vector2d y;
    Eigen::Vector2d r;
  };
  [[nodiscard]] DirectionRows directionRows(const Vec3& z, const Vec3& u_w, double sigma) const;
  /// Gates the accel and mag directions separately, applies the accepted ones together.
  void updateDirections(const std::optional<Vec3>& z_accel, const std::optional<Vec3>& z_mag,
                        GyroStepReport& report);
  /// Bias measurement z = b + v, v ~ N(0, diag(r_var)), H = [0 I 0].
  GyroUpdateStatus updateBias(const Vec3& z, const Vec3& r_var, bool dry_run = false);
  /// Checks Pn, injects dx into the nominal state and resets the attitude error; P_ = Pn.
  GyroUpdateStatus commitCorrection(Mat9& Pn, const Vec9& dx);
  [[nodiscard]] Vec3 fieldWorld() const;

  GyroFilterOptions options_;
  StillnessDetector detector_;
  EllipsoidCalibration accel_cal_, mag_cal_;
  bool initialised_ = false;
  bool have_time_ = false;
  std::int64_t last_t_ns_ = 0;
  Quat q_wb_ = Quat::Identity();
  Vec3 bias_dps_ = Vec3::Zero();
  Vec3 scale_ = Vec3::Ones();
  Mat9 P_ = Mat9::Zero();
  double dip_sum_ = 0.0;   // Σ (a·m)/(r_a r_m)
  std::int64_t dip_n_ = 0;
  std::int64_t still_period_seen_ = -1;  // detector commit count already applied
  int accel_gated_run_ = 0;               // consecutive gravity directions rejected by the gate
  std::uint32_t updates_since_flush_ = 0; // see flushTiny() in the source
  GyroFilterCounters counters_;
};

}  // namespace imucal
