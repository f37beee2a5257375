#pragma once
/// Coverage of the directions: which part of the sphere of corrected directions the data reach.
/// One definition for every method: the online ellipsoid keeps these cells sample by sample, the
/// batch fits compute them over the corrected training directions (fitEllipsoid, EllipsoidFit::coverage).
///
/// The directions are binned in a cube map: 6 faces (±x, ±y, ±z, by the largest component) of
/// 3×3 cells each, 54 cells. A cell is seen when it holds at least `min_weight` samples. The
/// coverage is the smaller of the fraction of cells seen and 3·λ_min of the second moment of the
/// directions (1 for a sphere or a hemisphere, near 0 for a circle or a thin band), clamped to [0, 1].
#include <imucal/estimator/types.hpp>

#include <array>
#include <span>
#include <string>

namespace imucal {

inline constexpr int kDirectionCells = 54;
/// Samples a cell needs to count as seen (online: OnlineEllipsoidOptions::coverage_min_weight).
inline constexpr double kCoverageMinWeight = 3.0;
/// Below this coverage a fit is extrapolated over much of the sphere (online: the default
/// OnlineEllipsoidOptions::calibrated_coverage, the coverage it needs to be `calibrated`).
inline constexpr double kSufficientCoverage = 0.5;

/// The cell [0, 54) of a direction (any non-zero length): face·9 + 3·row + column, faces in the
/// order +x, −x, +y, −y, +z, −z.
[[nodiscard]] int directionCell(const Vec3& u);

/// min(cells seen / 54, spread), spread = 3·λ_min clamped to [0, 1] by the caller.
[[nodiscard]] double coverageFraction(const std::array<double, kDirectionCells>& cells, double min_weight,
                                      double spread);

/// The faces the cells lack, in words: "−x never reached" for a face none of whose 9 cells is
/// seen, "+z seen in 2 of 9 cells" for one seen in at most 3; comma-separated, empty when every
/// face has more.
[[nodiscard]] std::string missingDirections(const std::array<double, kDirectionCells>& cells, double min_weight);

struct DirectionCoverage {
  double fraction = 0.0;  ///< coverage [0, 1] (header comment)
  int cells_seen = 0;     ///< of kDirectionCells
  double spread = 0.0;    ///< 3·λ_min of the directions' second moment, in [0, 1]
  std::string missing;    ///< missingDirections() of the cells
  bool never_reached = false;  ///< a face has no cell seen
};

/// The coverage of the directions A·(m − b) (samples that correct to 0 or non-finite are left
/// out). A cell is seen from min_weight samples; 0 (the default) takes kCoverageMinWeight, or
/// N/108 (at least 1) for fewer than 324 samples N, so that a short full tumble (2 samples a
/// cell on average at N = 100) is not taken for a partial one.
[[nodiscard]] DirectionCoverage directionCoverage(std::span<const Vec3> m, const Mat3& A, const Vec3& b,
                                                  double min_weight = 0.0);

}  // namespace imucal
