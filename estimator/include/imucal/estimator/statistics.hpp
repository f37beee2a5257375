#pragma once
/// Statistics of calibration quality: norm statistics, histograms, and (with known truth from the
/// simulator) parameter errors that ignore what tumble data cannot observe.
///
/// Definitions
///  - NormStats over the Euclidean norms |v_i|: mean, std with the N−1 denominator (two-pass), min,
///    max. Empty input gives n = 0 and all values 0; a single value gives std = 0. Non-finite
///    inputs propagate (estimator inputs are finite by contract).
///  - Histogram: `counts.size()` equal-width bins over [lo, hi]; bin k holds
///    lo + k·w <= x < lo + (k+1)·w with w = (hi − lo)/bins, except that x == hi goes into the last
///    bin. Values outside [lo, hi] and non-finite values are counted in `outside`, never dropped
///    silently. When all values are equal (hi == lo) they all go into bin 0.
///  - rotationFreeMatrixError(A_unit, D_true, magnitude) = ‖S − I‖_F, where
///    M = A_unit·D_true·magnitude = R·S is the polar decomposition (R orthogonal, S symmetric
///    positive semi-definite). With the sensor model m = D·v + b, |v| = magnitude, and a
///    calibration A_unit that maps the ellipsoid onto the unit sphere, |A_unit·(m − b)| = 1 for
///    every v exactly when M is orthogonal; R is the rotation (or reflection) tumble data cannot
///    observe and S − I is the remaining, observable error. Since S = V·Σ·Vᵀ for the SVD
///    M = U·Σ·Vᵀ, the value equals sqrt(Σ_i (σ_i(M) − 1)²).
///  - biasError(b_est, b_true) = ‖b_est − b_true‖₂ [sensor unit].
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/types.hpp>

#include <cstddef>
#include <span>
#include <vector>

namespace imucal {

struct NormStats {
  std::size_t n = 0;  ///< number of values
  double mean = 0.0;  ///< mean norm [unit of the vectors]
  double std = 0.0;   ///< sample standard deviation, N−1 denominator [unit of the vectors]
  double min = 0.0;   ///< smallest norm
  double max = 0.0;   ///< largest norm
};

/// Statistics of plain scalar values (the same definitions as for norms).
[[nodiscard]] NormStats scalarStats(std::span<const double> x);
/// Statistics of |v_i|.
[[nodiscard]] NormStats normStats(std::span<const Vec3> v);
[[nodiscard]] NormStats normStats(std::span<const Vec2> v);
/// Statistics of |cal.correct(m_i)| = |A·(m_i − b)|.
[[nodiscard]] NormStats normStats(std::span<const Vec3> m, const EllipsoidCalibration& cal);

/// |v_i| for every vector.
[[nodiscard]] std::vector<double> norms(std::span<const Vec3> v);
[[nodiscard]] std::vector<double> norms(std::span<const Vec2> v);

struct Histogram {
  double lo = 0.0;                  ///< lower edge of bin 0
  double hi = 0.0;                  ///< upper edge of the last bin
  std::vector<std::size_t> counts;  ///< one count per bin
  std::size_t outside = 0;          ///< values outside [lo, hi] or non-finite

  [[nodiscard]] double binWidth() const {
    return counts.empty() ? 0.0 : (hi - lo) / static_cast<double>(counts.size());
  }
};

/// Histogram over the range [min(x), max(x)] of the finite values. Precondition: bins >= 1.
[[nodiscard]] Histogram histogram(std::span<const double> x, std::size_t bins);
/// Histogram over a given range. Preconditions: bins >= 1, lo <= hi, both finite.
[[nodiscard]] Histogram histogram(std::span<const double> x, std::size_t bins, double lo,
                                  double hi);

/// ‖S − I‖_F of the polar decomposition A_unit·D_true·magnitude = R·S (see above).
[[nodiscard]] double rotationFreeMatrixError(const Mat3& A_unit, const Mat3& D_true,
                                             double magnitude);

/// ‖b_est − b_true‖₂.
[[nodiscard]] double biasError(const Vec3& b_est, const Vec3& b_true);

}  // namespace imucal
