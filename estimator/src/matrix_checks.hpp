#pragma once
// Checks of covariance matrices shared by the estimators' restore paths (internal to
// estimator/src).
#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>

namespace imucal::detail {

/// Finite, symmetric to 1e−12 of max(floor, max|m_ij|), and its Cholesky factorisation succeeds.
/// floor 0: relative to the largest entry (GyroFilter's P); 1: at least 1e−12 absolute (the
/// gyro temperature model's P, whose entries may be far below 1).
template <class M>
bool symmetricPositiveDefinite(const M& m, double floor = 0.0) {
  if (!m.allFinite()) return false;
  const double scale = std::max(floor, m.cwiseAbs().maxCoeff());
  if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale) return false;
  return Eigen::LLT<M>(m).info() == Eigen::Success;
}

}  // namespace imucal::detail
