#pragma once
/// Rotations SO(3) as unit quaternions: Exp, Log, the cross-product matrix and the right Jacobian,
/// shared by the gyro filter and the simulator.
///
/// Conventions: a rotation vector θ [rad] has angle |θ| and axis θ/|θ|; Exp(θ) is the unit
/// quaternion (cos(|θ|/2), sin(|θ|/2)·θ/|θ|) with w ≥ 0 for |θ| ≤ π. Perturbations are on the
/// right, R = R̂·Exp(δθ), and the right Jacobian is defined by
///     Exp(φ + δ) = Exp(φ)·Exp(J_r(φ)·δ + O(|δ|²)),
///     J_r(φ) = I − (1 − cos a)/a²·[φ]× + (a − sin a)/a³·[φ]×²,   a = |φ|
/// (Solà, Deray & Atchuthan 2018, "A micro Lie theory for state estimation in robotics").
/// Every function is accurate to rounding at every angle: each has an explicit series branch
/// where the closed form would divide by a tiny angle. Nothing here uses J_r⁻¹.
#include <imucal/estimator/types.hpp>

#include <cmath>

namespace imucal::so3 {

/// Below this angle [rad] exp() uses cos(a/2) ≈ 1 − a²/8, sin(a/2)/a ≈ 1/2 (then normalises);
/// the dropped terms are below 1e−17 relative, under rounding.
inline constexpr double kExpSeriesBelow = 1e-8;
/// Below this |vec(q)| log() uses θ ≈ 2·vec(q)/w; the dropped relative term |vec|²/3 is below
/// 1e−20, far under rounding.
inline constexpr double kLogSeriesBelow = 1e-10;
/// Below this angle [rad] the right Jacobian's coefficients use their series to a²; the dropped
/// terms are below 1e−22.
inline constexpr double kJacobianSeriesBelow = 1e-5;

/// [v]×, the cross-product matrix: [v]×·w = v × w.
[[nodiscard]] inline Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

/// Exp: R³ → unit quaternions, Exp(θ) = (cos(|θ|/2), sin(|θ|/2)·θ/|θ|). With jr, also the right
/// Jacobian J_r(θ) from the same sine and cosine. Exp(0) is the identity; angles above π give
/// w < 0 (the same rotation as the shorter one about −θ).
[[nodiscard]] inline Quat exp(const Vec3& theta_rad, Mat3* jr = nullptr) {
  const double a = theta_rad.norm();
  Quat q;
  double sh = 0.0, ch = 1.0;  // sin(a/2), cos(a/2), when a >= kJacobianSeriesBelow
  if (a < kExpSeriesBelow) {
    q = Quat(1.0 - a * a / 8.0, 0.5 * theta_rad.x(), 0.5 * theta_rad.y(), 0.5 * theta_rad.z());
    q.normalize();
  } else {
    sh = std::sin(0.5 * a);
    ch = std::cos(0.5 * a);
    const double s = sh / a;
    q = Quat(ch, s * theta_rad.x(), s * theta_rad.y(), s * theta_rad.z());
  }
  if (jr != nullptr) {
    // J_r = I − c1·[θ]× + c2·[θ]×², with 1 − cos a = 2·sin²(a/2) and sin a = 2·sin(a/2)·cos(a/2)
    // (no cancellation in 1 − cos a).
    double c1 = 0.0, c2 = 0.0;
    if (a < kJacobianSeriesBelow) {
      c1 = 0.5 - a * a / 24.0;
      c2 = 1.0 / 6.0 - a * a / 120.0;
    } else {
      c1 = 2.0 * sh * sh / (a * a);
      c2 = (a - 2.0 * sh * ch) / (a * a * a);
    }
    const Mat3 K = skew(theta_rad);
    *jr = Mat3::Identity() - c1 * K + c2 * (K * K);
  }
  return q;
}

/// Exp by its Taylor series in a² below 0.1 rad (truncation error < 1e−15, no trigonometry, for
/// the per-sample step of an integrator); above, exp(). Agrees with exp() to 1e−15; the result is
/// not renormalised.
[[nodiscard]] inline Quat expSeries(const Vec3& phi_rad) {
  const double a2 = phi_rad.squaredNorm();
  if (a2 < 1e-2) {
    const double a4 = a2 * a2;
    const double c = 1.0 - a2 / 8.0 + a4 / 384.0 - a4 * a2 / 46080.0;
    const double sa = 0.5 - a2 / 48.0 + a4 / 3840.0 - a4 * a2 / 645120.0;  // sin(a/2)/a
    return Quat(c, sa * phi_rad.x(), sa * phi_rad.y(), sa * phi_rad.z());
  }
  const double a = std::sqrt(a2);
  const double sa = std::sin(0.5 * a) / a;
  return Quat(std::cos(0.5 * a), sa * phi_rad.x(), sa * phi_rad.y(), sa * phi_rad.z());
}

/// Log: the inverse of exp() on unit quaternions, the rotation vector of the shorter rotation
/// (q and −q are the same rotation; |Log(q)| ≤ π) [rad]. At exactly a half turn (w = 0) both ±θ
/// are the shorter rotation: the result is π·vec(q), the sign of q as given. Depends only on the
/// direction of q, so a slightly unnormalised q gives the same angle.
[[nodiscard]] inline Vec3 log(const Quat& q_in) {
  Quat q = q_in;
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Vec3 v = q.vec();
  const double n = v.norm();
  if (n < kLogSeriesBelow) return (2.0 / q.w()) * v;
  return (2.0 * std::atan2(n, q.w()) / n) * v;
}

/// The right Jacobian J_r(φ) of the header comment (exp() with its Jacobian, value dropped).
[[nodiscard]] inline Mat3 rightJacobian(const Vec3& phi_rad) {
  Mat3 jr;
  (void)exp(phi_rad, &jr);
  return jr;
}

}  // namespace imucal::so3
