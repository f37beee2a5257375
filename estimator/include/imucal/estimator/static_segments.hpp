#pragma once
/// Static / moving segments of a sampled vector signal.
///
/// One detector serves the gyroscope (rotation logs: static periods around each rotation) and the
/// accelerometer and magnetometer (two-point captures: the part where the sensor lay still).
///
/// Model
/// -----
/// While the sensor is static, axis j reads x_j,k = c_j + n_j,k with n white, std σ_j.
/// σ_j is estimated robustly from the first differences, which remove c_j and any slow drift and
/// are dominated by static samples even in a log with a lot of motion:
///     σ̂_j = 1.4826 · median(|Δx_j − median(Δx_j)|) / √2,
/// (1.4826·MAD is σ for a normal variable; Δx has variance 2σ²), bounded below by the signal's
/// quantum q_j (the smallest non-zero |Δx_j|: one count of a raw log), because a quantised
/// static signal often has a MAD of zero.
///
/// Over a centred window of W = max(3, round(window_s · rate_hz)) samples each sample gets the
/// window's per-axis mean m_j,k and standard deviation s_j,k. Sample k is static when, for every
/// axis, s_j,k ≤ std_factor · σ̂_j and, in rate mode (a gyroscope: static means reading the
/// bias), also |m_j,k − r_j| ≤ mean_factor · σ̂_j with r_j the median of axis j over the log (the
/// bias, for a log that is static more than half of the time; else give `reference`). A rotation
/// at a constant rate has a small window std, which is why the gyroscope needs the mean test.
/// For white noise the window std exceeds 2σ with negligible probability for W ≥ 10
/// (its relative spread is about 1/√(2(W−1))).
///
/// Runs of static samples shorter than min_static_s become moving (a pause in a hand rotation is
/// not a static period); the centred window already widens every moving run by W/2 on each side,
/// so the motion's slow start and end stay out of the static periods.
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace imucal {

struct StaticSegmentOptions {
  double window_s = 0.5;       ///< centred window of the moving statistics [s] (> 0)
  double min_static_s = 1.0;   ///< shorter static runs count as moving [s] (>= 0)
  double std_factor = 2.0;     ///< static: window std ≤ std_factor·σ̂ per axis (> 0)
  double mean_factor = 4.0;    ///< rate mode: |window mean − reference| ≤ mean_factor·σ̂ (> 0)
  bool rate_mode = false;      ///< also require the window mean at the reference (gyroscope)
  std::optional<Vec3> reference;    ///< rate mode: the static level; default the per-axis median
  std::optional<Vec3> noise_sigma;  ///< σ per axis [signal unit]; default estimated (see above)

  /// Empty when valid, else why not.
  [[nodiscard]] std::optional<std::string> validate() const;
};

/// One run of samples [begin, end) of the same kind.
struct SignalSegment {
  std::size_t begin = 0;       ///< first sample index
  std::size_t end = 0;         ///< one past the last sample index
  bool is_static = false;
  Vec3 mean = Vec3::Zero();    ///< per-axis mean over the segment [signal unit]
  Vec3 std = Vec3::Zero();     ///< per-axis sample standard deviation (N−1) [signal unit]

  [[nodiscard]] std::size_t size() const { return end - begin; }
};

struct StaticSegmentation {
  std::vector<SignalSegment> segments;  ///< in order, covering every sample, kinds alternating
  Vec3 noise_sigma = Vec3::Zero();      ///< σ̂ used [signal unit]
  Vec3 reference = Vec3::Zero();        ///< rate mode: the static level used [signal unit]
  std::size_t window = 0;               ///< W [samples]
  std::vector<bool> is_static;          ///< per sample, after the min_static_s rule

  [[nodiscard]] std::size_t staticCount() const;
  [[nodiscard]] std::size_t movingCount() const;
};

/// Segments a signal sampled at rate_hz. Errors: fewer than 3 samples, a non-finite value,
/// a rate that is not positive and finite, invalid options.
[[nodiscard]] Result<StaticSegmentation, std::string> detectStaticSegments(
    std::span<const Vec3> x, double rate_hz, const StaticSegmentOptions& options);

/// The indices of the static samples only (for two-point captures).
[[nodiscard]] std::vector<std::size_t> staticIndices(const StaticSegmentation& s);

}  // namespace imucal
