#pragma once
/// Online gyroscope bias and per-axis scale: an error-state Kalman filter of attitude, bias,
/// scale and the misalignment of the calibrated accelerometer and magnetometer frames relative to
/// the gyro, aided by the calibrated accelerometer and magnetometer. Design notes, measurements
/// and the history of the model: docs/online_gyro.md.
///
/// State and units
/// ---------------
///   nominal:  q_wb (unit quaternion, gyro/body frame → world), b [deg/s], s (per-axis scale) [1],
///             R_a, R_m (rotations body → calibrated accel / mag frame) [1]
///   error:    δx = (δθ [rad], δb [deg/s], δs [1], δα_a [rad], δα_m [rad], δc [1]) ∈ R¹⁶
///             (kGyroStates), c the cosine of the angle between gravity and the field (see
///             "World frame"), q_wb = q̂_wb ⊗ Exp(δθ) (right perturbation, so3.hpp), b = b̂ + δb,
///             s = ŝ + δs, R_a = Exp(δα_a)·R̂_a, R_m = Exp(δα_m)·R̂_m (left perturbations);
///             P = Cov(δx).
///
/// Why the misalignments. An ellipsoid fit determines A only up to a rotation (the fit is of
/// AᵀA; imucal reports the symmetric A), so a calibration estimated from a tumble gives vectors
/// c = A·(m − b_cal) = R·v_b in a frame rotated by an unobservable R from the sensor's true axes,
/// differently for accel and mag. Taken as the gyro frame, that rotation turns every body rate ω
/// into a rate error (R − I)·ω, which the bias and scale would absorb. R_a and R_m are constant
/// unknowns (no process noise); the gyro integrates rates in its own frame, so they are
/// observable as soon as the device turns about two different axes. A new calibration handed over
/// with setAccelCalibration()/setMagCalibration() changes the frame by the rotation part of
/// M = A_new·A_old⁻¹ (first order: vee((M − Mᵀ)/2)), which is composed into R̂ so that the
/// state stays continuous.
///
/// Gyro model (exact inverse of the simulator's gyro = diag(s)·ω̄ + b + n):
///     ω_b = k · diag(s)⁻¹ · (g − b),     k = kDegToRad = π/180  [rad/s],
/// where g is the gyro sample at t_k and ω_b the mean body rate over (t_{k−1}, t_k].
///
/// Prediction, every gyro sample (Δt = (t_k − t_{k−1})·1e−9 s): the nominal attitude
///     q̂ ← q̂ ⊗ Exp(ω̂·Δt)          (so3::expSeries: no trigonometry per sample),
/// with the per-step error transition
///     δθ' = Exp(−φ)·δθ + J_r(φ)·Δt·(∂ω/∂b·δb + ∂ω/∂s·δs) + J_r(φ)·Δt·k·diag(ŝ)⁻¹·n,   φ = ω̂Δt,
///     ∂ω/∂b = −k·diag(1/ŝ),   ∂ω/∂s = −k·diag((g − b̂)/ŝ²)    (gyro::propagate).
/// The covariance is propagated once per update interval (update_interval_s) with the accumulated
/// transition of its K samples. With R_j the nominal rotation after sample j of the interval (R_0
/// at its start) the product of the steps telescopes,
///     Φ_K···Φ_{j+1} = R_Kᵀ·R_j,  and  R_j·J_r(φ_j) = R_{j−½} + O(φ²) ≈ ½(R_{j−1} + R_j),
/// so the interval's transition is
///     Φ = R_Kᵀ·R_0,   F_b = −k·R_Kᵀ·(Σ_j Δt_j·R_{j−½})·diag(1/ŝ),
///     F_s = −k·R_Kᵀ·(Σ_j Δt_j·R_{j−½}·diag(g_j − b̂))·diag(1/ŝ²),
///     Q_θ = R_Kᵀ·(Σ_j (kσ_gΔt_j)²·R_j·diag(1/ŝ²)·R_jᵀ)·R_K  ≼  Σ_j (kσ_gΔt_j)²·max_i(1/ŝ_i²)·I,
/// the isotropic majorant being used (conservative by the scale anisotropy, ~6 % of the variance
/// for ±3 % scale errors). b̂ and ŝ do not change within the interval (only a correction changes
/// them, at its end). Only the three attitude rows of F = [[Φ, F_b, F_s, 0, 0, 0], [0, I, …]]
/// differ from the identity. b and s are random walks (bias_walk, scale_walk). Δt <= 0 or
/// > max_dt_s is rejected (counted; for a gap the clock is re-anchored, nothing else).
///
/// Direction updates (calibrated unit vectors), once per update interval:
///     z_j = c_j/|c_j|,  c = A·(m − b_cal),   h(x) = R_a·R_wbᵀ·u_w,
///     ∂h/∂δθ = R̂_a·[R̂_wbᵀu_w]×,   ∂h/∂δα_a = −[ĥ]×
/// (likewise for the magnetometer with R_m, δα_m). The accepted samples of the interval are
/// averaged in the world frame as the nominal attitude sees them, w̄ = mean_j R_j·R̂_aᵀ·z_j, and
/// used as one measurement at the interval's end, z̄ = R̂_a·R_Kᵀ·w̄/|w̄|, with the noise of a
/// mean, σ_dir²/n: to first order z_j = R_aR_jᵀu_w + [·]×δθ_j + n_j with δθ_j = R_jᵀR_K·δθ_K (the
/// bias's effect on δθ within one interval is neglected), so w̄ carries the information of the
/// n samples. Only the two components of z̄ − ĥ in the tangent plane of ĥ carry information:
/// y = E·(z̄ − ĥ), H = E·∂h/∂δx, R = (σ_dir²/n + floor²)·I₂, E = (e1, e2) an orthonormal tangent
/// basis, floor the option's calibration floor. The accelerometer's specific force is used only
/// when | |c|/radius − 1 | <= accel_norm_tolerance (no linear acceleration); u_w = e_z of the
/// filter's world frame.
///
/// World frame and the magnetometer. The filter's world frame is defined by the data: e_z along
/// the measured gravity and e_x along the horizontal part of the field, so the field direction is
/// u_m = (√(1 − c²), 0, c) with c = cos(angle between gravity and field), a state (δc, prior σ
/// initial_dip_std around the first pair's ẑ_a·ẑ_m), observed by the mag rows through
/// ∂h/∂c = R_m·R_wbᵀ·(−c/√(1 − c²), 0, 1). The attitude is initialised TRIAD-style from the first
/// accepted pair. Disturbances are caught by the magnitude check | |c|/radius − 1 | <=
/// mag_norm_tolerance and by the innovation gate. Without a magnetometer the heading is
/// unobservable and its variance grows; bias and scale about the vertical then depend on the
/// motion turning that axis away from vertical.
///
/// Calibration errors (consider parameters, Schmidt–Kalman). The calibrations are estimates: with
/// θ = (b, T), A = radius·T, estimated as θ̂ = θ + ε, a corrected direction is
///     ẑ(θ̂) = ẑ(θ) + J(ẑ)·ε,   J(ẑ) = (I − ẑẑᵀ)·[ −T | ∂(δT·T⁻¹ẑ)/∂δT_sym ]   (3×9),
/// an error that depends on the attitude and does not average out over intervals (so a white
/// floor per interval would leave the bias over-confident). Given the ellipsoid's covariance C of
/// θ (setAccelCalibration(cal, floor, C)), ε_a and ε_m (18 parameters) are consider states: they
/// enter every direction row as h_c = eᵢᵀ·J(z̄) (J at the interval's mean measured direction),
/// P keeps their cross-covariance P_xc (16×18, GyroCrossCovariance), their covariance C is never
/// reduced (their estimate stays 0; the ellipsoid, not this filter, estimates them). Per row,
/// with PHx = P·h_x + P_xc·h_c, PHc = P_xcᵀ·h_x + C·h_c, σ² = h_xᵀ·PHx + h_cᵀ·PHc + r:
///     k = PHx/σ²,  P ← P − σ²·kkᵀ,  P_xc ← P_xc − k·PHcᵀ;
/// the gates use the same σ² (S = H_x·PHx + H_c·PHc + R). The attitude rows of P_xc are
/// propagated with F_θ and reset with G like those of P. A new calibration maps the cross-
/// covariance by ε_new = L_new·L_old⁻¹·ε_old (a congruence, so the joint covariance stays PD).
///
/// Stillness. A StillnessDetector runs on the raw samples. When it commits a still period, its
/// mean is applied once as a pseudo-measurement of b (R = diag(stderr²)); later samples of the
/// committed period are zero-rate samples: the prediction uses ω = 0 (no gyro noise enters the
/// attitude, so the sample is used once) and the interval's mean gyro is one measurement
/// z = mean g, h = b, R = diag(s²)/n (s: the period's sample std, at least gyro_noise_dps/4). A
/// sample whose Σ_i (g_i − b̂_i)²/(P_bb,ii + s_i²) exceeds bias_gate_chi2 (the motion restarted; a
/// per-axis test, the bias correlations are neglected in this gate) falls back to the ordinary
/// prediction.
///
/// Range and non-finite values. A sample with a NaN or infinity, or a gyro component beyond
/// ±max_rate_dps, is rejected whole before anything else (counted; the state, the clock and the
/// stillness detector untouched, so the next sample integrates over both intervals). A single
/// rate of 10¹⁰ deg/s among the first samples moved the bias by 10–150 of its std after 60 s
/// (docs/online_gyro.md). A covariance propagation or correction whose result is not finite (or
/// whose nominal scale would not stay positive) is refused and counted as rejected_numerical.
///
/// Lost attitude: after reset_after_rejections gravity-direction samples in a row rejected by the
/// gate the attitude restarts from the current pair (TRIAD), keeping bias, scale, misalignments.
///
/// Numerics. Every update is gated: NIS = yᵀS⁻¹y <= direction_gate_chi2 (2 dof) or bias_gate_chi2
/// (3 dof), S factorised by Cholesky, never inverted; each group is gated against the prior, the
/// accepted rows are then applied as sequential scalar updates (R is diagonal). For the optimal
/// gain k = P·h/σ², σ² = hᵀPh + r, the Joseph form (I − khᵀ)P(I − khᵀ)ᵀ + r·kkᵀ equals
/// P − σ²·kkᵀ exactly; it is evaluated in that form (one rank-one correction, about 2·16² flops per
/// row), σ² checked > 0, P re-symmetrised after the interval's rows and its diagonal checked.
/// After each correction the error is reset to the new nominal, P_θ· ← G·P_θ·, G = I − ½[δθ]×.
/// A rejected measurement (non-finite, norm, gate, failed factorisation, or a non-positive
/// diagonal after the update) leaves state and covariance untouched and is counted. Per-sample
/// status: a direction or zero-rate sample is `accumulated` into the interval; the sample that
/// closes the interval reports the interval's outcome. Counters count samples.
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/so3.hpp>
#include <imucal/estimator/stillness.hpp>
#include <imucal/estimator/types.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>

namespace imucal {

/// The gyro filter's error state (δθ, δb, δs, δα_a, δα_m, δc) and its covariance.
inline constexpr int kGyroStates = 16;
using GyroStateVec = Eigen::Matrix<double, kGyroStates, 1>;
using GyroCovariance = Eigen::Matrix<double, kGyroStates, kGyroStates>;
/// Its cross-covariance with the accel (columns 0–8) and mag (9–17) calibration errors.
using GyroCrossCovariance = Eigen::Matrix<double, kGyroStates, 18>;

namespace gyro {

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
  /// Bias random walk [deg/s/√s]; the default is the service scenario's (simulation/scenario.hpp,
  /// 2·10⁻⁴): a smaller value than the device's makes the bias std over-confident between still
  /// periods (docs/online_gyro.md, 24 h stability).
  double bias_walk_dps_per_sqrt_s = 2e-4;
  double scale_walk_per_sqrt_s = 1e-6;     ///< scale random walk [1/√s]
  double initial_bias_std_dps = 3.0;       ///< prior σ of each bias component [deg/s]
  double initial_scale_std = 0.05;         ///< prior σ of each scale factor [1]
  double initial_attitude_std_rad = 0.2;   ///< σ of the TRIAD initial attitude per axis [rad]
  double accel_direction_std_rad = 0.02;   ///< σ of the calibrated gravity direction [rad]
  double mag_direction_std_rad = 0.03;     ///< σ of the calibrated field direction [rad]
  /// σ of the systematic direction error of the accel / mag calibration (an estimated A and b
  /// distort the corrected directions by a fixed, attitude-dependent error that averaging does
  /// not reduce): each interval's direction noise is σ_dir²/n + floor² [rad].
  double accel_direction_floor_rad = 0.0;
  double mag_direction_floor_rad = 0.0;
  /// Prior σ of each component of the accel and mag frame misalignments δα_a, δα_m [rad].
  double initial_misalignment_std_rad = 0.05;
  /// Prior σ of the dip state c = cos(gravity, field) around its first measured value [1].
  double initial_dip_std = 0.1;
  /// Estimate R_a and R_m (else they stay at identity and their states are not updated).
  bool estimate_misalignment = true;
  /// The covariance is propagated and the direction and zero-rate updates are applied once per
  /// this interval, with the interval's accumulated transition and averaged measurements [s].
  double update_interval_s = 0.1;
  double accel_norm_tolerance = 0.1;       ///< accept accel when | |a|/r − 1 | <= this [1]
  double mag_norm_tolerance = 0.15;        ///< accept mag when | |m|/r − 1 | <= this [1]
  double direction_gate_chi2 = 13.82;      ///< accel/mag innovation gate, χ²₂ at 99.9 % [1]
  double bias_gate_chi2 = 16.27;           ///< still-bias/zero-rate gate, χ²₃ at 99.9 % [1]
  double max_dt_s = 0.5;                   ///< larger time steps are gaps [s]
  /// A sample with a gyro component beyond ± this is rejected whole (counted in rejected_range):
  /// no gyroscope reads more (the widest MEMS full scale is ±4000 deg/s), and one such rate
  /// turns the attitude by a random angle that ruins bias and scale (header comment, Range)
  /// [deg/s].
  double max_rate_dps = 4000.0;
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
  rejected_range,       ///< a gyro component beyond ±max_rate_dps (the whole sample is rejected)
  rejected_dt,          ///< Δt <= 0 or > max_dt_s
  rejected_norm,        ///< | |v|/r − 1 | above the tolerance
  rejected_gate,        ///< NIS above the gate (direction_gate_chi2 or bias_gate_chi2)
  rejected_numerical,   ///< Cholesky of S failed, or the updated covariance was not positive
  accumulated,          ///< taken into the current update interval (applied at its end)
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
  std::int64_t rejected_range = 0;       ///< whole samples rejected for a rate beyond max_rate_dps
};

struct GyroEstimate {
  bool initialised = false;
  Vec3 bias_dps = Vec3::Zero();       ///< b̂ [deg/s]
  Vec3 bias_std_dps = Vec3::Zero();   ///< √diag(P_bb) [deg/s]
  Vec3 scale = Vec3::Ones();          ///< ŝ [1]
  Vec3 scale_std = Vec3::Zero();      ///< √diag(P_ss) [1]
  Quat q_wb = Quat::Identity();       ///< attitude in the filter's world frame (see header)
  Vec3 attitude_std_rad = Vec3::Zero();  ///< √diag(P_θθ), body-frame axes [rad]
  Vec3 accel_misalignment_rad = Vec3::Zero();  ///< Log(R̂_a): body → calibrated accel frame [rad]
  Vec3 accel_misalignment_std_rad = Vec3::Zero();
  Vec3 mag_misalignment_rad = Vec3::Zero();    ///< Log(R̂_m): body → calibrated mag frame [rad]
  Vec3 mag_misalignment_std_rad = Vec3::Zero();
  double field_cos_dip = 0.0;         ///< c = cos(gravity, field) learnt so far [1]
};

/// What a GyroFilter needs to resume (GyroFilter::saveState / restore): its options (with the
/// floors the calibrations brought), calibrations, nominal state, covariance, the consider
/// parameters (the calibrations' error covariances and their cross-covariance with the state),
/// learnt dip and counters. The stillness detector's window and the open update interval are
/// not kept: a restored filter starts a new interval and a new stillness window with its next
/// sample.
struct GyroFilterState {
  GyroFilterOptions options;
  EllipsoidCalibration accel_cal, mag_cal;
  bool initialised = false;
  bool have_time = false;
  std::int64_t last_t_ns = 0;
  Quat q_wb = Quat::Identity();
  Vec3 bias_dps = Vec3::Zero();
  Vec3 scale = Vec3::Ones();
  Mat3 R_a = Mat3::Identity();
  Mat3 R_m = Mat3::Identity();
  GyroCovariance P = GyroCovariance::Zero();
  bool consider = false;  ///< a calibration covariance was given (setAccel/MagCalibration)
  GyroCrossCovariance P_xc = GyroCrossCovariance::Zero();
  Mat9 C_accel = Mat9::Zero();  ///< Cov(ε_a) in the order of packEllipsoid
  Mat9 C_mag = Mat9::Zero();    ///< Cov(ε_m)
  double dip_sum = 0.0;
  std::int64_t dip_n = 0;
  GyroFilterCounters counters;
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

  /// New calibrations (e.g. after an online solve). The frame change they bring, the rotation
  /// part of A_new·A_old⁻¹, is composed into R̂_a / R̂_m (see the header comment).
  /// With floor_rad, also the calibration's systematic direction error (the options' floor).
  /// With covariance, the covariance of the calibration's parameters θ = (b, T), A = radius·T,
  /// in the order of packEllipsoid (OnlineEstimate::covariance): its errors are then carried as
  /// consider parameters (see "Calibration errors" in the header comment) and the floor should be
  /// 0. The cross-covariance with the previous calibration's errors is carried over by the
  /// congruence ε_new = L_new·L_old⁻¹·ε_old (L: Cholesky factors).
  void setAccelCalibration(const EllipsoidCalibration& cal,
                           std::optional<double> floor_rad = std::nullopt,
                           const std::optional<Mat9>& covariance = std::nullopt);
  void setMagCalibration(const EllipsoidCalibration& cal,
                         std::optional<double> floor_rad = std::nullopt,
                         const std::optional<Mat9>& covariance = std::nullopt);
  /// Cross-covariance of the error state with the accel (columns 0–8) and mag (9–17) calibration
  /// errors, and their covariances (consider parameters: never updated by the filter).
  [[nodiscard]] const GyroCrossCovariance& calibrationCrossCovariance() const {
    return P_xc_;
  }

  /// The estimate; the standard deviations are those of the last update interval.
  [[nodiscard]] GyroEstimate estimate() const;
  /// P of (δθ, δb, δs, δα_a, δα_m, δc) as of the last update interval.
  [[nodiscard]] const GyroCovariance& covariance() const { return P_; }
  /// True when P is symmetric (to 1e−12 relative) and its Cholesky factorisation succeeds.
  [[nodiscard]] bool covarianceIsPositiveDefinite() const;
  [[nodiscard]] const GyroFilterCounters& counters() const { return counters_; }
  [[nodiscard]] const StillnessDetector& stillness() const { return detector_; }
  [[nodiscard]] const GyroFilterOptions& options() const { return options_; }

  /// The state to persist (see GyroFilterState).
  [[nodiscard]] GyroFilterState saveState() const;
  /// A filter that resumes from a saved state; fails with the reason when the state does not
  /// hold (invalid options or calibrations, non-finite values, a non-unit attitude or rotation,
  /// a covariance that is not symmetric positive definite once initialised, a calibration error
  /// covariance that is neither zero nor symmetric positive definite).
  [[nodiscard]] static Result<GyroFilter, std::string> restore(const GyroFilterState& state);

 private:
  GyroFilter(const GyroFilterOptions& options, StillnessDetector detector,
             const EllipsoidCalibration& accel_cal, const EllipsoidCalibration& mag_cal);
  [[nodiscard]] static Quat triad(const Vec3& accel_dir, const std::optional<Vec3>& mag_dir);
  void initialise(const Vec3& accel_dir, const std::optional<Vec3>& mag_dir);
  void resetAttitude(const Vec3& accel_dir, const std::optional<Vec3>& mag_dir);
  /// Starts a new update interval at the current nominal attitude.
  void startInterval();
  /// T = A/radius and T⁻¹ of both calibrations (for the calibration Jacobian).
  void setTransforms();
  /// Cov(ε) of the accel (block 0) or mag (block 9) calibration; maps P_xc (see the header).
  /// dtheta = θ̂_new − θ̂_old (packEllipsoid order).
  void setCalibrationCovariance(int block, const Mat9& C_new, const Vec9& dtheta);
  /// setAccelCalibration / setMagCalibration on one sensor's calibration, body-frame rotation,
  /// direction-floor option and covariance block.
  void setCalibration(EllipsoidCalibration& current, Mat3& R, double& floor_option, int block,
                      const EllipsoidCalibration& cal, std::optional<double> floor_rad,
                      const std::optional<Mat9>& covariance);
  /// Prediction of the nominal attitude; accumulates the interval's transition.
  GyroUpdateStatus predict(const Sample& s, bool zero_rate);
  /// Ends the interval: propagates P, then applies the zero-rate and direction updates.
  void closeInterval(GyroStepReport& report);
  void propagateCovariance();
  /// Bias measurement z = b + v, v ~ N(0, diag(r_var)), H = [0 I 0 0 0].
  GyroUpdateStatus updateBias(const Vec3& z, const Vec3& r_var);
  /// Checks Pn, injects dx into the nominal state and resets the attitude error; P_ = Pn.
  GyroUpdateStatus commitCorrection(GyroCovariance& Pn, GyroCrossCovariance& Pxcn,
                                    const GyroStateVec& dx);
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
  Mat3 R_a_ = Mat3::Identity();  // body → calibrated accel frame
  Mat3 R_m_ = Mat3::Identity();  // body → calibrated mag frame
  GyroCovariance P_ = GyroCovariance::Zero();
  // Consider parameters: the errors ε of the accel (0–8) and mag (9–17) calibration parameters.
  GyroCrossCovariance P_xc_ = GyroCrossCovariance::Zero();
  Mat9 C_[2] = {Mat9::Zero(), Mat9::Zero()};  // Cov(ε_a), Cov(ε_m)
  Mat3 T_a_ = Mat3::Identity(), T_m_ = Mat3::Identity();        // T = A/radius
  Mat3 Tinv_a_ = Mat3::Identity(), Tinv_m_ = Mat3::Identity();  // T⁻¹
  bool consider_ = false;  // a calibration covariance was given (else P_xc_ stays 0, skipped)
  // The dip state c = dip_sum_/dip_n_, dip_n_ = 1 from the first accel/mag pair on (0 before).
  double dip_sum_ = 0.0;
  std::int64_t dip_n_ = 0;
  std::int64_t still_period_seen_ = -1;  // detector commit count already applied
  std::int64_t accel_gated_run_ = 0;      // gravity-direction samples in a row rejected by the gate
  std::uint32_t updates_since_flush_ = 0; // see flushTiny() in the source
  // The current update interval (see the header comment).
  struct Interval {
    Mat3 R0 = Mat3::Identity();     // R_wb at the start
    Mat3 Rprev = Mat3::Identity();  // R_wb after the latest sample
    Mat3 M1 = Mat3::Zero();         // Σ Δt·R_{j−½}
    Mat3 M2 = Mat3::Zero();         // Σ Δt·R_{j−½}·diag(g_j − b̂)
    Mat3 Q = Mat3::Zero();          // zero-rate steps: Σ (kσΔt)²·I
    double q_moving = 0.0;          // moving steps: Σ (kσΔt)²
    double dt_s = 0.0;              // time covered
    int steps = 0;                  // predictions (moving or zero-rate)
    Vec3 accel_w = Vec3::Zero();    // Σ R_j·R̂_aᵀ·z_j
    int accel_n = 0;
    Vec3 mag_w = Vec3::Zero();
    int mag_n = 0;
    Vec3 gyro_sum = Vec3::Zero();   // zero-rate samples: Σ g_j
    Vec3 gyro_var_sum = Vec3::Zero();  // Σ s_j²
    int gyro_n = 0;
    double dip_sum = 0.0;           // Σ a·m of the pairs (see fieldWorld())
    int dip_n = 0;
  } iv_;
  Vec3 inv_scale_ = Vec3::Ones();   // 1/ŝ, refreshed after each correction
  GyroFilterCounters counters_;
};

}  // namespace imucal
