#pragma once
// Small statistical helpers for the simulator's tests: bounds derived from the sampling
// distribution, so that a wrong model fails and a right one passes for any fixed seed with
// overwhelming probability.
#include <imucal/estimator/types.hpp>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <span>
#include <utility>

namespace imucal::test {

/// Two-sided band [lo, hi] of a chi-square variable with k degrees of freedom at the normal
/// quantile z (z = 3.29: 99.9 %), by the Wilson–Hilferty cube-root approximation.
inline std::pair<double, double> chiSquareBand(double k, double z) {
  const double c = 2.0 / (9.0 * k);
  const auto q = [&](double zz) { return k * std::pow(1.0 - c + zz * std::sqrt(c), 3.0); };
  return {q(-z), q(z)};
}

/// Index of an equal-area cell of the unit sphere: n_z bands equal in z (Archimedes: equal
/// z-intervals have equal area) times n_lon equal longitude sectors.
inline int sphereCell(const Vec3& u, int n_z, int n_lon) {
  const Vec3 d = u.normalized();
  const int iz = std::clamp(static_cast<int>((d.z() + 1.0) / 2.0 * n_z), 0, n_z - 1);
  const double lon = std::atan2(d.y(), d.x()) + std::numbers::pi;  // [0, 2π]
  const int il = std::clamp(static_cast<int>(lon / (2.0 * std::numbers::pi) * n_lon), 0, n_lon - 1);
  return iz * n_lon + il;
}

/// Fraction of the cells of the upper half (z > 0) or of the whole sphere that are hit.
inline double cellCoverage(std::span<const Vec3> dirs, int n_z, int n_lon, bool upper_half_only) {
  std::set<int> hit;
  for (const Vec3& d : dirs) hit.insert(sphereCell(d, n_z, n_lon));
  const int total = upper_half_only ? (n_z / 2) * n_lon : n_z * n_lon;
  return static_cast<double>(hit.size()) / total;
}

/// Rotation angle between two attitudes [rad].
inline double angleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.angularDistance(b);
}

}  // namespace imucal::test
