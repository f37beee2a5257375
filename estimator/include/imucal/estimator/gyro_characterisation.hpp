#pragma once
/// Gyroscope characterisation from logs: bias, bias drift, Allan deviation with noise
/// coefficients, and the scale factor by angle integration (measurements: docs/gyro.md).
///
/// Model (per axis, rates in deg/s, time in s)
/// ------------------------------------------
///     reading(t) = ω(t)/K + b(t) + n(t),        true rate ω = K·(reading − b),
/// with n white (angle random walk N: rate PSD N² [(deg/s)²/Hz], σ_sample = N/√dt), b(t) a
/// constant plus bias instability (flicker) plus a random walk (rate random walk K_rrw) and a
/// temperature term. All inputs are uniformly sampled rates at dt_s unless time stamps are given.
///
/// Allan deviation (IEEE Std 952-1997, annex C; Riley, NIST SP 1065, 2008)
/// ------------------------------------------------------------------------
/// Angle θ_k = dt·Σ_{i<k} (ω_i − ω̄) (the mean removed: it cancels in the second difference and
/// keeps θ small). For a cluster of m samples, τ = m·dt, the overlapping estimator is
///     σ²(τ) = Σ_{k=0}^{N−2m} (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2τ²(N − 2m + 1)),
/// N + 1 angle points. Cost O(N) per cluster time, O(N·points) in all. Cluster sizes are
/// log-spaced (points_per_decade) from m = 1 to m = ⌊(N−1)/2⌋.
/// Confidence interval: χ² with the equivalent degrees of freedom of white rate noise
/// (Howe, Allan & Barnes 1981, white FM, overlapping):
///     edf = (3(N−1)/(2m) − 2(N−2)/N) · 4m²/(4m² + 5),
/// σ_lo² = σ²·edf/χ²_{edf}(1 − p/2), σ_hi² = σ²·edf/χ²_{edf}(p/2), p = 1 − confidence, with the
/// Wilson–Hilferty approximation of the χ² quantiles. For other noise types this edf is an
/// approximation (it is exact in the regime where the angle random walk is read off).
///
/// Noise coefficients (IEEE 952 table C.2)
///   angle random walk:  σ(τ) = N/√τ          → N = σ(τ)·√τ over the −1/2 slope region,
///                                               reported at τ = 1 s, in deg/√h (N [deg/√h] =
///                                               60·N [deg/√s], kSqrtSecondsPerHour);
///   bias instability:   flat minimum σ_min = 0.664·B  → B = σ_min/0.664, in deg/h;
///   rate random walk:   σ(τ) = K·√(τ/3)       → K = σ(τ)·√(3/τ) over the +1/2 slope region,
///                                               in deg/h/√h (K [deg/h/√h] = 216000·K [deg/s/√s]).
/// A region is the set of points whose local log-log slope (between the neighbours two points
/// apart) is within ±slope_tolerance of −1/2 (ARW, before the minimum) or +1/2 (RRW, after it);
/// the coefficient is the edf-weighted geometric mean over the region. A coefficient the data do
/// not show (no such region; the minimum at the last point) is left empty.
///
/// Scale factor by angle integration
/// ---------------------------------
/// Static and moving segments come from detectStaticSegments() (rate mode). For each moving
/// segment, bias = the average of the means of the static segments just before and after (one of
/// them at a log's end; GyroScaleOptions::fallback_bias when there is none). The bias-corrected
/// rate is integrated (trapezoid) over the segment; the rotation axis is the axis with the largest
/// ∫|ω − b|dt. A segment that turns forth and back without a pause is split where the smoothed
/// rate about that axis changes sign; pieces smaller than merge_fraction·angle are merged into
/// their neighbour, then neighbouring pieces of the same sign are merged. Every piece of at least
/// min_fraction·angle is a rotation with K = angle/|integrated angle|; the others are reported as
/// ignored. Predicted 1-σ error of an integrated angle over n samples with white noise σ and a
/// bias error σ_b over its duration T: sqrt(n·σ²·dt² + (σ_b·T)²), σ_b = σ/√(static samples).
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/static_segments.hpp>
#include <imucal/estimator/types.hpp>

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace imucal {

// ---------------------------------------------------------------------------------------------
// Bias

struct GyroBiasOptions {
  double skip_s = 0.0;     ///< warm-up skipped at the start [s] (>= 0)
  double window_s = 10.0;  ///< averaging time after the skip [s]; 0: the rest of the log
  [[nodiscard]] std::optional<std::string> validate() const;
};

struct GyroBias {
  Vec3 bias_dps = Vec3::Zero();    ///< mean rate over the window [deg/s]
  Vec3 std_dps = Vec3::Zero();     ///< per-axis sample standard deviation (N−1) [deg/s]
  Vec3 stderr_dps = Vec3::Zero();  ///< standard error of the mean, std/√N (white noise) [deg/s]
  std::size_t first = 0;           ///< first sample used
  std::size_t samples = 0;         ///< N
  double duration_s = 0.0;         ///< N·dt [s]
};

/// Errors: dt not positive, a non-finite rate, fewer than 2 samples after the skip.
[[nodiscard]] Result<GyroBias, std::string> estimateGyroBias(std::span<const Vec3> rate_dps,
                                                             double dt_s,
                                                             const GyroBiasOptions& options);

// ---------------------------------------------------------------------------------------------
// Drift

struct GyroDriftOptions {
  double skip_s = 0.0;       ///< warm-up skipped at the start [s]
  double window_s = 60.0;    ///< moving-mean window [s] (> 0)
  double step_s = 0.0;       ///< spacing of the moving-mean points [s]; 0: window_s
  double reference_s = 10.0; ///< the bias subtracted is the mean of the first reference_s [s]
  /// The bias to subtract instead [deg/s]: the mean of a separate stationary capture, as the lab
  /// prescribes (Part 5: a 10 s capture, then the hour). reference_s is then not used.
  std::optional<Vec3> bias_dps;
  [[nodiscard]] std::optional<std::string> validate() const;
};

struct GyroDrift {
  Vec3 reference_bias_dps = Vec3::Zero();  ///< the bias subtracted: options.bias_dps, else the mean of the first reference_s after the skip [deg/s]
  std::vector<double> t_s;                 ///< centre of each moving-mean window [s from start]
  std::array<std::vector<double>, 3> bias_dps;   ///< moving mean at t_s [deg/s], per axis
  std::array<std::vector<double>, 3> angle_deg;  ///< ∫(ω − reference bias)dt at t_s [deg]
  Vec3 final_angle_deg = Vec3::Zero();     ///< ∫(ω − reference bias)dt over the whole log [deg]
  Vec3 drift_deg_per_h = Vec3::Zero();     ///< final angle / duration [deg/h]
  Vec3 bias_range_dps = Vec3::Zero();      ///< max − min of the moving mean [deg/s]
  double duration_s = 0.0;                 ///< analysed duration [s]
  std::size_t samples = 0;
};

/// Errors: dt not positive, non-finite rates, a log shorter than reference_s or window_s.
[[nodiscard]] Result<GyroDrift, std::string> analyseGyroDrift(std::span<const Vec3> rate_dps,
                                                              double dt_s,
                                                              const GyroDriftOptions& options);

// ---------------------------------------------------------------------------------------------
// Allan deviation

struct AllanOptions {
  int points_per_decade = 10;  ///< log spacing of the cluster times (>= 1)
  double confidence = 0.6827;  ///< two-sided confidence of the interval (0 < c < 1)
  double slope_tolerance = 0.2;  ///< |local slope ∓ 1/2| allowed in an ARW / RRW region
  [[nodiscard]] std::optional<std::string> validate() const;
};

/// An axis whose successive samples are exactly equal in more than this fraction of the N − 1
/// pairs shows its resolution, not its white noise: no ARW (nor any coefficient) is read off it.
/// Why one half: white noise of standard deviation σ read with a step q (one LSB) gives two
/// equal successive readings with probability Σₖ pₖ² (pₖ: the chance of step k), which tends to
/// q / (2·√π·σ) for σ ≫ q: 27 % at σ = q, 14 % at σ = 2q, and 50 % near σ = q/2 (46..52 % by
/// where the mean falls in its step). Beyond that the quantisation noise (variance q²/12, a
/// third of σ² at σ = q/2) is no longer small next to the white noise, and the short-τ Allan
/// deviation measures the step. A stuck axis (every sample equal) has the fraction 1; one that
/// changes once every k samples, 1 − 1/k.
inline constexpr double kAllanMaxRepeatFraction = 0.5;

struct AllanDeviation {
  std::vector<double> tau_s;                  ///< cluster times [s]
  std::vector<std::size_t> cluster;           ///< m: samples per cluster
  std::vector<double> edf;                    ///< equivalent degrees of freedom per τ
  std::array<std::vector<double>, 3> adev_dps;  ///< σ(τ) per axis [deg/s]
  std::array<std::vector<double>, 3> lo_dps;    ///< lower confidence bound [deg/s]
  std::array<std::vector<double>, 3> hi_dps;    ///< upper confidence bound [deg/s]
  double dt_s = 0.0;
  std::size_t samples = 0;
  /// Per axis: the fraction of the N − 1 successive pairs of samples that are exactly equal.
  std::array<double, 3> repeat_fraction{};
  /// Per axis: repeat_fraction > kAllanMaxRepeatFraction (stuck, or flat at its resolution):
  /// fitNoiseCoefficients() reads nothing off it and its confidence intervals mean nothing.
  std::array<bool, 3> flat{};
  /// Per axis: the number of distinct values, counted up to 16 (16 means 16 or more).
  std::array<std::size_t, 3> distinct_values{};
};

/// Noise coefficients read off an Allan deviation (empty where the data do not show them, and
/// on every axis that is AllanDeviation::flat).
struct NoiseCoefficients {
  std::array<std::optional<double>, 3> arw_deg_per_sqrt_h;          ///< N
  std::array<std::optional<double>, 3> bias_instability_deg_per_h;  ///< B = σ_min/0.664
  std::array<std::optional<double>, 3> bias_instability_tau_s;      ///< τ of the minimum [s]
  std::array<std::optional<double>, 3> rrw_deg_per_h_per_sqrt_h;    ///< K
};

/// Errors: dt not positive, non-finite rates, fewer than 8 samples, invalid options.
[[nodiscard]] Result<AllanDeviation, std::string> allanDeviation(std::span<const Vec3> rate_dps,
                                                                 double dt_s,
                                                                 const AllanOptions& options);

/// Precondition: options.validate() is empty, as allanDeviation() checked for the same options
/// (asserted in Debug builds); with invalid options nothing is read off (all empty).
[[nodiscard]] NoiseCoefficients fitNoiseCoefficients(const AllanDeviation& adev,
                                                     const AllanOptions& options);

/// The χ² quantile (Wilson–Hilferty approximation; relative error below 1 % for ν ≥ 3).
[[nodiscard]] double chiSquareQuantile(double p, double dof);

// ---------------------------------------------------------------------------------------------
// Scale factor

struct GyroScaleOptions {
  double angle_deg = 180.0;     ///< the known rotation angle [deg] (> 0)
  /// When not empty: the known angle of each rotation in order [deg] (a log that swings
  /// 0 → +90 → −90 → 0 holds 90, 180, 90), replacing angle_deg; the pieces of at least
  /// min_fraction × the smallest angle are the rotations, and their number must match.
  std::vector<double> angle_sequence_deg;
  double min_fraction = 0.5;    ///< a rotation integrates to at least this fraction of angle
  double merge_fraction = 0.15; ///< pieces below this fraction of angle merge with a neighbour
  double smooth_s = 0.1;        ///< moving average for the sign of the rate [s]
  std::optional<Vec3> fallback_bias_dps;  ///< bias where a rotation has no static neighbour
  StaticSegmentOptions segments = [] {
    StaticSegmentOptions s;
    s.rate_mode = true;
    return s;
  }();
  [[nodiscard]] std::optional<std::string> validate() const;
};

struct GyroRotation {
  int axis = 0;                  ///< 0, 1, 2 = x, y, z
  double angle_deg = 0.0;        ///< the known angle with the sign of the rotation [deg]
  double integrated_deg = 0.0;   ///< ∫(ω_axis − b_axis)dt [deg]
  double integrated_std_deg = 0.0;  ///< predicted 1-σ of integrated_deg (see above) [deg]
  double scale = 1.0;            ///< K = |angle| / |integrated|
  double scale_std = 0.0;        ///< K·integrated_std/|integrated|
  double peak_rate_dps = 0.0;    ///< max |ω_axis − b_axis| over the rotation [deg/s]
  Vec3 other_axes_deg = Vec3::Zero();  ///< the integrated angle on every axis [deg]
  Vec3 bias_dps = Vec3::Zero();  ///< the bias subtracted [deg/s]
  double t_begin_s = 0.0;        ///< start of the rotation [s]
  double t_end_s = 0.0;          ///< end [s]
  std::size_t begin = 0;         ///< sample indices [begin, end)
  std::size_t end = 0;
};

struct GyroScale {
  Vec3 bias_dps = Vec3::Zero();  ///< mean over every static sample [deg/s]
  std::vector<GyroRotation> rotations;
  std::array<std::optional<double>, 3> scale;  ///< mean K of the rotations about each axis
  std::vector<GyroRotation> ignored;  ///< moving pieces below min_fraction·angle
  StaticSegmentation segmentation;
};

/// t_s: the time of every sample [s], strictly increasing. Errors: sizes differ, fewer than 3
/// samples, non-finite values, invalid options, no static segment and no fallback bias, a
/// number of rotations that differs from angle_sequence_deg.
[[nodiscard]] Result<GyroScale, std::string> gyroScaleFromRotations(std::span<const Vec3> rate_dps,
                                                                    std::span<const double> t_s,
                                                                    const GyroScaleOptions& options);

}  // namespace imucal
