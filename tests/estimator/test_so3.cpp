// Properties of so3.hpp over the tricky values: the identity, tiny angles, the series thresholds,
// angles near and at a half turn, exp∘log round trips and the right Jacobian against central
// differences.
#include <gtest/gtest.h>

#include <imucal/estimator/so3.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "eigen_near.hpp"

namespace imucal {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kEps = std::numeric_limits<double>::epsilon();

/// The same rotation: q and −q are equal as rotations.
double rotationDistance(const Quat& a, const Quat& b) {
  return std::min((a.coeffs() - b.coeffs()).norm(), (a.coeffs() + b.coeffs()).norm());
}

Vec3 axis() { return Vec3(0.3, -0.5, 0.81).normalized(); }

/// Angles from zero through every series threshold to just below a half turn.
std::vector<double> angles() {
  return {0.0,    1e-15, 1e-12, 1e-10, 0.999e-8, 1e-8, 1.001e-8, 1e-7, 0.999e-5, 1e-5,
          1.001e-5, 1e-3, 0.0999, 0.1, 0.1001, 0.5, 1.0, 2.0, 3.1, kPi - 1e-6, kPi - 1e-12};
}

TEST(So3, ExpOfZeroIsTheIdentityAndLogOfTheIdentityIsZero) {
  Mat3 jr;
  const Quat q = so3::exp(Vec3::Zero(), &jr);
  EXPECT_EQ(q.w(), 1.0);
  EXPECT_EQ(q.vec(), Vec3::Zero());
  EXPECT_EQ(jr, Mat3::Identity());
  EXPECT_EQ(so3::log(Quat::Identity()), Vec3::Zero());
  EXPECT_EQ(so3::log(Quat(-1.0, 0.0, 0.0, 0.0)), Vec3::Zero());  // −1 is the identity too
  EXPECT_EQ(so3::rightJacobian(Vec3::Zero()), Mat3::Identity());
}

TEST(So3, SkewIsTheCrossProduct) {
  const Vec3 v(0.7, -1.3, 2.1), w(-0.4, 0.9, 0.25);
  EXPECT_MATRIX_NEAR(so3::skew(v) * w, v.cross(w), 1e-15);
  EXPECT_MATRIX_NEAR(so3::skew(v).transpose(), -so3::skew(v), 0.0);
}

TEST(So3, TinyAnglesAreExactToRounding) {
  for (double a : {1e-15, 1e-12, 1e-9}) {
    const Vec3 th = a * axis();
    const Quat q = so3::exp(th);
    // cos(a/2) = 1 to rounding, sin(a/2)/a = 1/2 to rounding.
    EXPECT_EQ(q.w(), 1.0) << a;
    EXPECT_MATRIX_NEAR(q.vec(), 0.5 * th, kEps * a);
    EXPECT_MATRIX_NEAR(so3::log(q), th, 2.0 * kEps * a);
    EXPECT_MATRIX_NEAR(so3::rightJacobian(th), Mat3::Identity() - 0.5 * so3::skew(th), kEps);
  }
}

TEST(So3, EachSeriesBranchMeetsTheClosedFormAtItsThreshold) {
  // Just below and just above each threshold the two branches agree to rounding, relative to
  // the size of what they compute.
  const auto closedExp = [](const Vec3& th) {
    const double a = th.norm();
    return Quat(std::cos(0.5 * a), std::sin(0.5 * a) / a * th.x(), std::sin(0.5 * a) / a * th.y(),
                std::sin(0.5 * a) / a * th.z());
  };
  for (double a : {0.5 * so3::kExpSeriesBelow, so3::kExpSeriesBelow, 2.0 * so3::kExpSeriesBelow}) {
    const Quat q = so3::exp(a * axis());
    EXPECT_NEAR(q.w(), closedExp(a * axis()).w(), kEps) << a;
    EXPECT_MATRIX_NEAR(q.vec(), closedExp(a * axis()).vec(), 2.0 * kEps * a);
  }
  for (double n : {0.5 * so3::kLogSeriesBelow, 2.0 * so3::kLogSeriesBelow}) {
    const Quat q(std::sqrt(1.0 - n * n), n * axis().x(), n * axis().y(), n * axis().z());
    const Vec3 closed = 2.0 * std::atan2(n, q.w()) * axis();
    EXPECT_MATRIX_NEAR(so3::log(q), closed, 4.0 * kEps * n) << n;
  }
  // J_r = I − (1 − cos a)/a²·K + (a − sin a)/a³·K², in long double as the reference.
  for (double a : {0.5 * so3::kJacobianSeriesBelow, so3::kJacobianSeriesBelow,
                   2.0 * so3::kJacobianSeriesBelow}) {
    const Vec3 phi = a * axis();
    const long double al = a;
    const long double c1 = 0.5L - al * al / 24.0L + al * al * al * al / 720.0L;
    const long double c2 = 1.0L / 6.0L - al * al / 120.0L;
    const Mat3 K = so3::skew(phi);
    const Mat3 ref = Mat3::Identity() - static_cast<double>(c1) * K + static_cast<double>(c2) * K * K;
    EXPECT_MATRIX_NEAR(so3::rightJacobian(phi), ref, 2.0 * kEps) << a;
  }
}

TEST(So3, ExpAgreesWithAngleAxisAndLogInvertsItUpToAHalfTurn) {
  for (double a : angles()) {
    const Vec3 th = a * axis();
    const Quat q = so3::exp(th);
    EXPECT_NEAR(q.norm(), 1.0, 2.0 * kEps) << a;
    EXPECT_GE(q.w(), 0.0) << a;
    EXPECT_NEAR(rotationDistance(q, Quat(Eigen::AngleAxisd(a, axis()))), 0.0, 4.0 * kEps) << a;
    EXPECT_MATRIX_NEAR(so3::log(q), th, 8.0 * kEps * a);
  }
}

TEST(So3, LogAtExactlyAHalfTurnIsPiTimesTheAxisWithTheSignOfQ) {
  const Vec3 u = axis();
  const Quat q(0.0, u.x(), u.y(), u.z());
  EXPECT_MATRIX_NEAR(so3::log(q), kPi * u, 4.0 * kEps);
  // −q (w = −0) is the same rotation: Log keeps its sign; both are a half turn.
  const Quat minus_q(-0.0, -u.x(), -u.y(), -u.z());
  EXPECT_MATRIX_NEAR(so3::log(minus_q), -kPi * u, 4.0 * kEps);
  EXPECT_MATRIX_NEAR(so3::exp(so3::log(q)).toRotationMatrix(),
                     so3::exp(so3::log(minus_q)).toRotationMatrix(), 8.0 * kEps);
  // Exp(π·u): cos(π/2) is 6e−17 in double, so the result is a half turn to rounding.
  const Quat half = so3::exp(kPi * u);
  EXPECT_NEAR(half.w(), 0.0, kEps);
  EXPECT_NEAR(so3::log(half).norm(), kPi, 4.0 * kEps);
}

TEST(So3, LogGivesTheShorterRotationBeyondAHalfTurn) {
  for (double a : {kPi + 1e-9, kPi + 0.1, 4.0, 2.0 * kPi - 0.2}) {
    const Quat q = so3::exp(a * axis());
    EXPECT_LT(q.w(), 0.0) << a;
    EXPECT_MATRIX_NEAR(so3::log(q), -(2.0 * kPi - a) * axis(), 1e-14);
  }
}

TEST(So3, ExpOfLogReturnsEveryUnitQuaternion) {
  std::mt19937_64 rng(20261221);
  std::normal_distribution<double> n;
  for (int k = 0; k < 2000; ++k) {
    Quat q(n(rng), n(rng), n(rng), n(rng));
    // Every tenth a rotation close to the identity or to a half turn.
    if (k % 10 == 1) q = Quat(1.0, 1e-9 * n(rng), 1e-9 * n(rng), 1e-9 * n(rng));
    if (k % 10 == 2) q = Quat(1e-9 * n(rng), n(rng), n(rng), n(rng));
    q.normalize();
    const Vec3 th = so3::log(q);
    EXPECT_LE(th.norm(), kPi + 4.0 * kEps);
    EXPECT_NEAR(rotationDistance(so3::exp(th), q), 0.0, 8.0 * kEps) << k;
  }
}

TEST(So3, LogIgnoresTheNormOfQ) {
  const Quat q = so3::exp(Vec3(0.4, -1.2, 0.9));
  Quat scaled = q;
  scaled.coeffs() *= 1.0 + 1e-9;
  EXPECT_MATRIX_NEAR(so3::log(scaled), so3::log(q), 4.0 * kEps);
}

TEST(So3, ExpSeriesAgreesWithExpTo1e15) {
  for (double a : {0.0, 1e-12, 1e-6, 1e-3, 0.05, 0.0999, 0.1, 0.1001, 0.3, 1.5}) {
    const Vec3 phi = a * axis();
    const Quat s = so3::expSeries(phi), e = so3::exp(phi);
    EXPECT_LT((s.coeffs() - e.coeffs()).cwiseAbs().maxCoeff(), 1e-15) << a;
  }
}

TEST(So3, RightJacobianMatchesCentralDifferencesOfLog) {
  // J_r(φ)·δ = Log(Exp(φ)⁻¹·Exp(φ + δ)) + O(|δ|²).
  for (double a : {0.0, 1e-12, 1e-7, 1e-5, 0.03, 1.2, 3.0}) {
    const Vec3 phi = a * Vec3(-0.2, 0.9, 0.4).normalized();
    Mat3 J;
    const Quat q0 = so3::exp(phi, &J);
    EXPECT_EQ(q0.coeffs(), so3::exp(phi).coeffs()) << "the value must not depend on the Jacobian";
    EXPECT_EQ(J, so3::rightJacobian(phi));
    Mat3 num;
    const double h = 1e-6;
    for (int i = 0; i < 3; ++i) {
      const Vec3 d = h * Vec3::Unit(i);
      num.col(i) = (so3::log(q0.conjugate() * so3::exp(phi + d)) -
                    so3::log(q0.conjugate() * so3::exp(phi - d))) / (2 * h);
    }
    EXPECT_MATRIX_NEAR(J, num, 1e-8);
    // [φ]×·φ = 0, so J_r(φ)·φ = φ.
    EXPECT_MATRIX_NEAR(J * phi, phi, 4.0 * kEps * std::max(a, 1.0));
  }
}

}  // namespace
}  // namespace imucal
