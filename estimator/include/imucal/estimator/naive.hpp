#pragma once
/// Naive per-axis calibration: an offset and a scale per axis, no cross-coupling.
///
/// Model (per axis j, independently):
///
///     corrected_j = (m_j − offset_j) / scale_j,
///
/// with offset in sensor units and scale in sensor units per reference unit, so a corrected vector
/// is in reference units (g for an accelerometer, µT for a magnetometer, or 1).
///
/// (a) Two-point, from static captures with axis j pointing up and then down against a reference
///     component r_j (1 g for an accelerometer; for a magnetometer the component of the local
///     field along that axis in µT, given by the user):
///         offset_j = (up_j + down_j) / 2,   scale_j = (up_j − down_j) / (2·r_j).
///     A negative scale means the axis reads the reference with the opposite sign (swapped
///     captures or an inverted mounting); it is returned as is.
/// (b) From tumble data, with robust extremes: lo_j, hi_j are the p-th and (100 − p)-th
///     percentiles of axis j (p = 1 % by default, p = 0 gives the raw min and max):
///         offset_j = (hi_j + lo_j) / 2,   scale_j = (hi_j − lo_j) / 2 / radius.
///     Percentiles use linear interpolation between order statistics (Hyndman & Fan 1996,
///     definition 7, NumPy's default): with the sorted values x_(0..n−1) and h = (n − 1)·p/100,
///     P(p) = x_(⌊h⌋) + (h − ⌊h⌋)·(x_(⌊h⌋+1) − x_(⌊h⌋)).
///     The percentiles are not pushed back out: for directions uniform on the sphere each
///     coordinate is uniform on [−1, 1] (Archimedes), so the p-th percentiles sit at
///     ±(1 − 2p/100) of the true half-range and the scale comes out (1 − 2p/100) too small
///     (2 % at p = 1 %); real tumbles are not uniform, so no fixed correction is applied.
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/fit_error.hpp>
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <cstddef>
#include <span>

namespace imucal {

struct AxisCalibration {
  Vec3 offset = Vec3::Zero();  ///< offset_j [sensor unit]
  Vec3 scale = Vec3::Ones();   ///< scale_j [sensor unit per reference unit]

  /// corrected_j = (m_j − offset_j) / scale_j [reference unit].
  [[nodiscard]] Vec3 correct(const Vec3& m) const { return (m - offset).cwiseQuotient(scale); }
};

/// The same correction in the common form corrected = A·(m − b): A = diag(1/scale), b = offset,
/// radius as given. No extra factor of radius enters A because scale is already per reference
/// unit: |correct(m)| ≈ radius when radius is the reference magnitude in the unit the scales were
/// made against (the `radius` passed to naiveFromExtremes, or |v| for two-point captures).
[[nodiscard]] EllipsoidCalibration toEllipsoidCalibration(const AxisCalibration& cal,
                                                          double radius);

/// One axis of a two-point calibration, with 1-σ standard errors propagated from the standard
/// errors of the two means (sample std with N−1, divided by √n).
struct TwoPointAxis {
  double offset = 0.0;      ///< (up + down)/2 [sensor unit]
  double scale = 1.0;       ///< (up − down)/(2r) [sensor unit per reference unit]
  double offset_std = 0.0;  ///< sqrt(se_up² + se_down²)/2
  double scale_std = 0.0;   ///< sqrt(se_up² + se_down²)/(2|r|)
  double up_mean = 0.0;     ///< mean of the up samples [sensor unit]
  double down_mean = 0.0;   ///< mean of the down samples [sensor unit]
  std::size_t n_up = 0;
  std::size_t n_down = 0;
};

/// Two-point calibration of one axis from its up and down sample sets.
/// Errors: too_few_samples (fewer than 2 samples in a set: no standard error), non_finite,
/// invalid_options (reference not finite or zero), clustered (the two means are equal).
[[nodiscard]] Result<TwoPointAxis, FitError> twoPointAxis(std::span<const double> up,
                                                          std::span<const double> down,
                                                          double reference);

/// Two-point calibration of all three axes from the mean readings: up(j), down(j) are the means of
/// axis j pointing up and down, reference(j) the reference component along that axis.
/// Errors: non_finite, invalid_options (a zero or non-finite reference), clustered (up == down).
[[nodiscard]] Result<AxisCalibration, FitError> twoPointFromMeans(const Vec3& up, const Vec3& down,
                                                                  const Vec3& reference);

/// Per-axis robust extremes of tumble data.
struct AxisExtremes {
  Vec3 lo = Vec3::Zero();  ///< p-th percentile of each axis [sensor unit]
  Vec3 hi = Vec3::Zero();  ///< (100 − p)-th percentile of each axis [sensor unit]
};

/// Minimum number of samples for the extremes-based calibration (its 6 parameters).
inline constexpr std::size_t kNaiveMinSamples = 6;

/// Per-axis p-th and (100 − p)-th percentiles, p in [0, 50) percent.
/// Errors: invalid_options (p out of range), too_few_samples (< kNaiveMinSamples), non_finite.
[[nodiscard]] Result<AxisExtremes, FitError> axisExtremes(std::span<const Vec3> m,
                                                          double percentile_pct = 1.0);

/// Offsets and scales from the per-axis robust extremes (model (b) above).
/// Errors: those of axisExtremes, invalid_options (radius not finite or <= 0), clustered (an axis
/// whose extremes coincide).
[[nodiscard]] Result<AxisCalibration, FitError> naiveFromExtremes(std::span<const Vec3> m,
                                                                  double radius,
                                                                  double percentile_pct = 1.0);

/// The p-th percentile (0 <= p <= 100) of the values by the definition above; reorders `values`
/// (nth_element). Preconditions: values non-empty and finite.
[[nodiscard]] double percentile(std::span<double> values, double p);

}  // namespace imucal
