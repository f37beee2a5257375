#pragma once
// An independent Cramér–Rao bound for the bias of an ellipsoid calibration, for tests and the
// efficiency study. It does not use the estimator's residual: it differentiates the sensor model
//     m = D·v + b + n,   n ~ N(0, σ²·I),   v = |v|·u with unknown unit directions u,
// with respect to (D, b) and projects each sample's information onto the surface normal, since
// a displacement along the surface is absorbed by the unknown u. The rotation D → R·D is
// unobservable, so the 12×12 information is singular; its pseudo-inverse gives the bound of the
// identifiable functions, the bias among them.
#include <imucal/estimator/types.hpp>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <span>

namespace imucal::test {

/// Cramér–Rao covariance bound (3×3) of the bias b for the noise-free body vectors v_true.
inline Mat3 biasCramerRao(const Mat3& D, std::span<const Vec3> v_true, double sigma) {
  using Vec12 = Eigen::Matrix<double, 12, 1>;
  using Mat12 = Eigen::Matrix<double, 12, 12>;
  Mat12 F = Mat12::Zero();
  const Mat3 Dinv_T = D.inverse().transpose();
  for (const Vec3& v : v_true) {
    const Vec3 n = (Dinv_T * v).normalized();  // normal of the ellipsoid at D·v + b
    Vec12 g;
    for (int k = 0; k < 3; ++k) {
      for (int l = 0; l < 3; ++l) g(3 * k + l) = n(k) * v(l);  // ∂(nᵀm)/∂D_kl
    }
    g.tail<3>() = n;  // ∂(nᵀm)/∂b
    F += g * g.transpose();
  }
  F /= sigma * sigma;
  const Eigen::SelfAdjointEigenSolver<Mat12> es(F);
  const double tol = 1e-9 * es.eigenvalues().maxCoeff();
  Eigen::Matrix<double, 12, 1> inv = Eigen::Matrix<double, 12, 1>::Zero();
  for (int i = 0; i < 12; ++i) {
    if (es.eigenvalues()(i) > tol) inv(i) = 1.0 / es.eigenvalues()(i);
  }
  const Mat12 Fpinv = es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
  return Fpinv.bottomRightCorner<3, 3>();
}

}  // namespace imucal::test
