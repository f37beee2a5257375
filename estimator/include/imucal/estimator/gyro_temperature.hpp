#pragma once
/// Gyro bias over temperature, learned online (docs/gyro.md, "Gyro bias over temperature").
///
/// Model, per axis (rates in deg/s, temperatures in °C):
///     b(T) = b0 + b1·(T − T0),   x = (b0, b1) ∈ R⁶ (b0 of x, y, z, then b1 of x, y, z),
/// T0 the temperature of the first measurement (fixed from then on). A linear model rather than
/// CHRE's temperature bins: a MEMS gyro's bias is close to linear over the few tens of °C a
/// device sees, a slope extrapolates to temperatures not seen yet (bins do not), and two
/// coefficients per axis have an honest covariance from few measurements.
///
/// Measurements: pairs (T, z, R), z = b(T) + v, v ~ N(0, R), R a 3×3 covariance [deg/s²], from
/// still periods (the mean rate over a still chunk) and from the gyro filter's bias estimate
/// (OnlinePipeline makes them; see there how successive filter estimates are decorrelated).
/// Recursive weighted least squares with the covariance P of x:
///     H = [I₃  (T − T0)·I₃],  S = H·P·Hᵀ + R,  K = P·Hᵀ·S⁻¹,  x ← x + K·(z − H·x),  P ← P − K·S·Kᵀ,
/// S factorised by Cholesky (never inverted), P re-symmetrised and its diagonal checked. Between
/// measurements b0 is a random walk: P_b0 += q²·Δt·I (bias_walk_dps_per_sqrt_s = q), so that a
/// bias drift that is not temperature does not make the model over-confident. A measurement that
/// is not finite, whose NIS = yᵀS⁻¹y exceeds gate_chi2 (3 dof), or whose update would not leave P
/// positive leaves the state untouched and is counted.
///
/// The pre-correction. The gyro filter's random-walk bias tracks what the model leaves: the
/// pipeline subtracts c(T) = o + b1·(T − T0) from every gyro sample before the filter. When an
/// update changes b1, the offset o takes the change at the current temperature T_now,
///     o ← o + (b1_old − b1_new)·(T_now − T0),
/// so that c(T_now) is continuous and the filter sees no step (it could follow one only at its
/// slow random walk). The bias of the raw gyro is then b_filter + c(T), and the calibration
/// published (calibrationOf) has bias b_filter + o at T0 and slope b1.
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <cstdint>
#include <optional>
#include <string>

namespace imucal {

struct GyroTemperatureOptions {
  double initial_bias_std_dps = 3.0;           ///< prior σ of b0 per axis [deg/s]
  double initial_slope_std_dps_per_c = 0.1;    ///< prior σ of b1 per axis [deg/s/°C]
  double bias_walk_dps_per_sqrt_s = 2e-4;      ///< random walk of b0 between measurements [deg/s/√s]
  double gate_chi2 = 16.27;                    ///< NIS gate, χ²₃ at 99.9 % [1]
  // How OnlinePipeline makes the pairs.
  double still_chunk_s = 10.0;      ///< a still period gives one pair per this much still time [s]
  double still_floor_dps = 0.001;   ///< floor of a still pair's std per axis (correlated noise) [deg/s]
  double moving_interval_s = 60.0;  ///< a moving stretch gives a filter pair after this long [s]
  double moving_min_s = 10.0;       ///< shorter moving stretches give no filter pair [s]
  /// A filter pair is used only when its decorrelated std is at most this on every axis [deg/s].
  double filter_pair_max_std_dps = 0.05;

  /// Empty when valid, else why not.
  [[nodiscard]] std::optional<std::string> validate() const;
};

enum class GyroTemperatureStatus : std::uint8_t {
  applied,
  rejected_nonfinite,  ///< a NaN or infinity in T, z or R, or R not symmetric positive definite
  rejected_gate,       ///< NIS above gate_chi2
  rejected_numerical,  ///< S not positive definite or the updated P not positive
};
[[nodiscard]] const char* name(GyroTemperatureStatus s);

struct GyroTemperatureCounters {
  std::int64_t applied = 0;
  std::int64_t rejected_nonfinite = 0;
  std::int64_t rejected_gate = 0;
  std::int64_t rejected_numerical = 0;
  // Kept by OnlinePipeline (pair making).
  std::int64_t still_pairs = 0;            ///< still chunks offered
  std::int64_t filter_pairs = 0;           ///< decorrelated filter estimates offered
  std::int64_t filter_uninformative = 0;   ///< moving stretches whose new information was too small
  friend bool operator==(const GyroTemperatureCounters&, const GyroTemperatureCounters&) = default;
};

struct GyroTemperatureEstimate {
  bool referenced = false;        ///< T0 is set (a measurement was applied)
  double ref_c = 0.0;             ///< T0 [°C]
  Vec3 bias_dps = Vec3::Zero();   ///< b0 [deg/s]
  Vec3 bias_std_dps = Vec3::Zero();
  Vec3 slope_dps_per_c = Vec3::Zero();  ///< b1 [deg/s/°C]
  Vec3 slope_std_dps_per_c = Vec3::Zero();
  double temp_min_c = 0.0;        ///< range of the applied measurements' temperatures [°C]
  double temp_max_c = 0.0;
};

/// What a GyroTemperature needs to resume.
struct GyroTemperatureState {
  GyroTemperatureOptions options;
  bool referenced = false;
  double ref_c = 0.0;
  Vec6 x = Vec6::Zero();
  Mat6 P = Mat6::Zero();
  Vec3 offset_dps = Vec3::Zero();  ///< o of the pre-correction
  bool have_time = false;
  std::int64_t last_t_ns = 0;
  double temp_min_c = 0.0, temp_max_c = 0.0;
  GyroTemperatureCounters counters;
};

/// A bias measurement with its covariance [deg/s, deg/s²].
struct BiasMeasurement {
  Vec3 z_dps = Vec3::Zero();
  Mat3 R = Mat3::Zero();
};

/// The information a filter's bias estimate gained between two times, as one measurement
/// independent of the first estimate: with the first (b₁, P₁) grown by the walk to
/// P₁' = P₁ + walk_var·I and the second (b₂, P₂),
///     Λ = P₂⁻¹ − P₁'⁻¹,   R = Λ⁻¹,   z = R·(P₂⁻¹·b₂ − P₁'⁻¹·b₁)
/// (exact for a linear Gaussian filter of a random-walk bias: the second posterior is the first,
/// propagated, times the likelihood of the new data, whose mean and covariance these are).
/// Nothing when Λ is not positive definite or some direction's std √λ_max(R) exceeds max_std_dps
/// (too little new information: the estimates are then the same information twice).
[[nodiscard]] std::optional<BiasMeasurement> newInformation(const Vec3& b1, const Mat3& P1, const Vec3& b2,
                                                            const Mat3& P2, double walk_var, double max_std_dps);

class GyroTemperature {
 public:
  [[nodiscard]] static Result<GyroTemperature, std::string> create(const GyroTemperatureOptions& options);

  /// One measurement z [deg/s] of the raw gyro's bias at temp_c, with covariance R, at t_ns;
  /// now_temp_c the current temperature (for the pre-correction's continuity).
  GyroTemperatureStatus update(double temp_c, const Vec3& z_dps, const Mat3& R, std::int64_t t_ns,
                               double now_temp_c);

  /// The pre-correction c(T) = o + b1·(T − T0) [deg/s] (zero before the first measurement).
  [[nodiscard]] Vec3 correction(double temp_c) const {
    return offset_ + x_.tail<3>() * (temp_c - ref_c_);
  }
  [[nodiscard]] const Vec3& offset() const { return offset_; }
  [[nodiscard]] GyroTemperatureEstimate estimate() const;
  [[nodiscard]] const Mat6& covariance() const { return P_; }
  [[nodiscard]] const GyroTemperatureCounters& counters() const { return counters_; }
  [[nodiscard]] GyroTemperatureCounters& counters() { return counters_; }
  [[nodiscard]] const GyroTemperatureOptions& options() const { return options_; }

  [[nodiscard]] GyroTemperatureState saveState() const;
  /// Fails with the reason when the state does not hold (invalid options, non-finite values, P
  /// not symmetric positive definite, a temperature range that is not ordered).
  [[nodiscard]] static Result<GyroTemperature, std::string> restore(const GyroTemperatureState& state);

 private:
  explicit GyroTemperature(const GyroTemperatureOptions& options);
  GyroTemperatureOptions options_;
  bool referenced_ = false;
  double ref_c_ = 0.0;
  Vec6 x_ = Vec6::Zero();
  Mat6 P_ = Mat6::Zero();
  Vec3 offset_ = Vec3::Zero();
  bool have_time_ = false;
  std::int64_t last_t_ns_ = 0;
  double temp_min_c_ = 0.0, temp_max_c_ = 0.0;
  GyroTemperatureCounters counters_;
};

}  // namespace imucal
