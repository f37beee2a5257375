#pragma once
/// Stillness detector and gyroscope bias from still periods (used by the gyro filter,
/// gyro_filter.hpp).
///
/// Model
/// -----
/// While the sensor does not rotate, the gyroscope reads g_k = b + n_k with n_k white,
/// n_k ~ N(0, σ² I₃) [deg/s]; the mean of N still samples estimates b with standard error σ/√N.
///
/// Detection
/// ---------
/// Over a sliding window of the last W samples (W = round(window_s · nominal_rate_hz), fixed at
/// construction) the detector keeps per-axis sums of (x − r) and (x − r)² for the gyro and the
/// accelerometer, where r is a reference value. The window is still when, per axis,
///     std(gyro) ≤ gyro_std_max_dps,  |mean(gyro)| ≤ gyro_mean_max_dps  (a plausible bias),
///     std(accel) ≤ accel_std_max_g,
/// and, when every window sample carries a temperature, |T_newest − T_oldest| ≤ temp_change_max_c.
/// Cost is O(1) per sample. Numerics: sums relative to a reference keep var = S₂/W − (S₁/W)² free
/// of cancellation; once per window (every W samples, amortised O(1)) the sums are recomputed
/// exactly from the ring buffer relative to the newest sample, so add/subtract round-off cannot
/// accumulate over a 24-hour stream.
///
/// Still period and commit
/// -----------------------
/// A still period starts with the first still window (its W samples belong to the period) and
/// lasts while every window stays still. Over the period the gyro mean and variance are kept by
/// Welford's recursion (stable over arbitrarily long periods). Once the period has lasted
/// commit_after_s (measured from its first sample's t_ns) the bias is committed: its mean, the
/// per-axis sample standard deviation s and the standard error s/√N. The committed value keeps
/// refining with each further still sample and stays available after the motion resumes.
///
/// Rejections: a sample without gyro and accel, with a non-finite gyro, accel (or present
/// temperature) value, or whose t_ns is not after the previous one, is rejected and counted; the
/// detector state is untouched. A gap longer than max_gap_s restarts the window.
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace imucal {

struct StillnessOptions {
  double window_s = 1.0;            ///< length of the sliding window [s] (> 0)
  double nominal_rate_hz = 100.0;   ///< sizes the window: W = round(window_s·rate), W >= 5 [Hz]
  double gyro_std_max_dps = 0.35;   ///< per-axis gyro standard deviation in the window [deg/s]
  double gyro_mean_max_dps = 10.0;  ///< per-axis |gyro mean| in the window (bias bound) [deg/s]
  double accel_std_max_g = 0.02;    ///< per-axis accelerometer standard deviation [g]
  double temp_change_max_c = 0.5;   ///< |T_newest − T_oldest| over the window [°C]
  double commit_after_s = 3.0;      ///< still time before the bias is committed [s] (>= window)
  double max_gap_s = 0.5;           ///< a larger time step restarts the window [s]

  /// Empty when valid, else why not.
  [[nodiscard]] std::optional<std::string> validate() const;
  /// The window length in samples that these options give.
  [[nodiscard]] std::size_t windowSamples() const;
};

/// What one update() found.
enum class StillnessStatus : std::uint8_t {
  rejected_nonfinite,  ///< a present value was NaN or infinite (state untouched)
  rejected_missing,    ///< the sample lacks gyro or accel (state untouched)
  rejected_time,       ///< t_ns not after the previous sample's (state untouched)
  filling,             ///< the window is not yet full
  moving,              ///< the window is not still
  settling,            ///< still, but not yet for commit_after_s
  committed,           ///< still and committed: StillnessDetector::bias() is this period's
};
[[nodiscard]] const char* name(StillnessStatus s);

/// A gyroscope bias measured over a still period.
struct StillBias {
  Vec3 bias_dps = Vec3::Zero();    ///< mean gyro over the period [deg/s]
  Vec3 std_dps = Vec3::Zero();     ///< per-axis sample standard deviation s [deg/s]
  Vec3 stderr_dps = Vec3::Zero();  ///< standard error of the mean, s/√N [deg/s]
  std::int64_t samples = 0;        ///< N
  std::int64_t t_begin_ns = 0;     ///< first sample of the period [ns]
  std::int64_t t_end_ns = 0;       ///< last sample used [ns]
};

struct StillnessCounters {
  std::int64_t samples = 0;             ///< samples accepted
  std::int64_t rejected_nonfinite = 0;
  std::int64_t rejected_missing = 0;
  std::int64_t rejected_time = 0;
  std::int64_t gaps = 0;                ///< window restarts after a gap > max_gap_s
  std::int64_t commits = 0;             ///< still periods that reached the commit time
};

class StillnessDetector {
 public:
  /// Fails with the reason when the options are invalid.
  [[nodiscard]] static Result<StillnessDetector, std::string> create(const StillnessOptions& options);

  /// Feeds one sample (raw gyro [deg/s] and accel [g]; temperature [°C] when present).
  StillnessStatus update(const Sample& s);

  /// True while the current window is still.
  [[nodiscard]] bool isStill() const { return in_period_; }
  /// True when the current still period has reached its commit time.
  [[nodiscard]] bool isCommitted() const { return in_period_ && period_committed_; }
  /// The bias of the most recent committed still period (refined while it lasts).
  [[nodiscard]] const std::optional<StillBias>& bias() const { return bias_; }
  /// Mean and standard deviation of the gyro in the current window [deg/s] (window full only).
  [[nodiscard]] Vec3 windowGyroMean() const;
  [[nodiscard]] Vec3 windowGyroStd() const;
  [[nodiscard]] Vec3 windowAccelStd() const;
  [[nodiscard]] const StillnessCounters& counters() const { return counters_; }
  [[nodiscard]] const StillnessOptions& options() const { return options_; }
  /// Forgets the window and the current still period (the committed bias stays).
  void restart();

 private:
  struct Entry {
    Vec3 gyro;
    Vec3 accel;
    double temp_c;
    bool has_temp;
    std::int64_t t_ns;
  };
  explicit StillnessDetector(const StillnessOptions& options);
  void rebuildSums();
  [[nodiscard]] bool windowStill() const;
  void publish();

  StillnessOptions options_;
  std::vector<Entry> ring_;   // fixed capacity W, allocated once
  std::size_t head_ = 0;      // index of the oldest entry
  std::size_t count_ = 0;
  std::size_t since_rebuild_ = 0;
  std::size_t temp_missing_ = 0;  // entries in the window without temperature
  Vec3 ref_gyro_ = Vec3::Zero(), ref_accel_ = Vec3::Zero();
  Vec3 s1_gyro_ = Vec3::Zero(), s2_gyro_ = Vec3::Zero();
  Vec3 s1_accel_ = Vec3::Zero(), s2_accel_ = Vec3::Zero();
  bool have_last_ = false;
  std::int64_t last_t_ns_ = 0;
  // Still period (Welford).
  bool in_period_ = false;
  bool period_committed_ = false;
  std::int64_t period_n_ = 0;
  std::int64_t period_t0_ns_ = 0;
  Vec3 period_mean_ = Vec3::Zero();
  Vec3 period_m2_ = Vec3::Zero();
  std::optional<StillBias> bias_;
  StillnessCounters counters_;
};

}  // namespace imucal
