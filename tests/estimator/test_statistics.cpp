// Specifications of the calibration statistics (estimator/statistics.hpp).
#include <imucal/estimator/statistics.hpp>

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <vector>

#include "eigen_near.hpp"

namespace imucal {
namespace {

constexpr double kExact = 1e-12;

TEST(ScalarStats, MatchesHandComputedValuesWithSampleStd) {
  // Arrange: mean 5, Σ(x − 5)² = 32, so the N−1 std is sqrt(32/7).
  const std::vector<double> x{2, 4, 4, 4, 5, 5, 7, 9};
  // Act
  const NormStats s = scalarStats(x);
  // Assert
  EXPECT_EQ(s.n, 8U);
  EXPECT_NEAR(s.mean, 5.0, kExact);
  EXPECT_NEAR(s.std, std::sqrt(32.0 / 7.0), kExact);
  EXPECT_NEAR(s.min, 2.0, kExact);
  EXPECT_NEAR(s.max, 9.0, kExact);
}

TEST(ScalarStats, EmptyInputGivesZeroCountAndSingleValueGivesZeroStd) {
  const NormStats empty = scalarStats(std::span<const double>{});
  EXPECT_EQ(empty.n, 0U);
  EXPECT_EQ(empty.mean, 0.0);
  const std::vector<double> one{3.5};
  const NormStats s = scalarStats(one);
  EXPECT_EQ(s.n, 1U);
  EXPECT_NEAR(s.mean, 3.5, kExact);
  EXPECT_EQ(s.std, 0.0);
}

TEST(NormStats, OfVec3MatchesHandComputedNorms) {
  // Arrange: norms 5, 2, 3; mean 10/3; Σ(d²) = 42/9; std = sqrt(21/9).
  const std::vector<Vec3> v{{3, 4, 0}, {0, 0, 2}, {1, 2, 2}};
  // Act
  const NormStats s = normStats(v);
  // Assert
  EXPECT_EQ(s.n, 3U);
  EXPECT_NEAR(s.mean, 10.0 / 3.0, kExact);
  EXPECT_NEAR(s.std, std::sqrt(21.0 / 9.0), kExact);
  EXPECT_NEAR(s.min, 2.0, kExact);
  EXPECT_NEAR(s.max, 5.0, kExact);
}

TEST(NormStats, OfVec2MatchesHandComputedNorms) {
  const std::vector<Vec2> v{{3, 4}, {6, 8}};  // norms 5 and 10
  const NormStats s = normStats(v);
  EXPECT_NEAR(s.mean, 7.5, kExact);
  EXPECT_NEAR(s.std, std::sqrt(2.0 * 2.5 * 2.5), kExact);
  EXPECT_NEAR(s.min, 5.0, kExact);
  EXPECT_NEAR(s.max, 10.0, kExact);
}

TEST(NormStats, ThroughCalibrationUsesCorrectedVectors) {
  // Arrange: A = 2·I, b = (1, 1, 1) maps m = b + v/2 to v, with |v| = 5, 2, 3.
  EllipsoidCalibration cal;
  cal.A = 2.0 * Mat3::Identity();
  cal.b = Vec3::Ones();
  const std::vector<Vec3> m{Vec3::Ones() + Vec3(3, 4, 0) / 2, Vec3::Ones() + Vec3(0, 0, 2) / 2,
                            Vec3::Ones() + Vec3(1, 2, 2) / 2};
  // Act
  const NormStats s = normStats(m, cal);
  // Assert
  EXPECT_NEAR(s.mean, 10.0 / 3.0, kExact);
  EXPECT_NEAR(s.std, std::sqrt(21.0 / 9.0), kExact);
}

TEST(Histogram, AutoRangeSpansMinToMaxAndPutsTheMaximumInTheLastBin) {
  const std::vector<double> x{0.0, 0.5, 1.0, 1.5, 2.0};
  const Histogram h = histogram(x, 4);
  EXPECT_NEAR(h.lo, 0.0, kExact);
  EXPECT_NEAR(h.hi, 2.0, kExact);
  EXPECT_NEAR(h.binWidth(), 0.5, kExact);
  EXPECT_EQ(h.counts, (std::vector<std::size_t>{1, 1, 1, 2}));
  EXPECT_EQ(h.outside, 0U);
}

TEST(Histogram, GivenRangeCountsOutOfRangeAndNonFiniteValuesAsOutside) {
  const std::vector<double> x{-1.0, 0.2, 0.7, 1.0, std::numeric_limits<double>::quiet_NaN(), 3.0};
  const Histogram h = histogram(x, 2, 0.0, 1.0);
  EXPECT_EQ(h.counts, (std::vector<std::size_t>{1, 2}));
  EXPECT_EQ(h.outside, 3U);
}

TEST(Histogram, AllEqualValuesGoIntoTheFirstBin) {
  const std::vector<double> x{4.0, 4.0, 4.0};
  const Histogram h = histogram(x, 3);
  EXPECT_EQ(h.counts, (std::vector<std::size_t>{3, 0, 0}));
}

Mat3 someDistortion() {
  Mat3 D;
  D << 1.08, 0.015, -0.02,  //
      0.01, 0.93, 0.012,    //
      -0.018, 0.005, 1.05;
  return D;
}

TEST(RotationFreeMatrixError, IsZeroForAnyRotationOfThePerfectCalibration) {
  // Arrange: A_unit = R·D⁻¹/magnitude maps m − b = D·v (|v| = magnitude) onto the unit sphere.
  const Mat3 D = someDistortion();
  const double magnitude = 48.0;
  const std::vector<Mat3> rotations{
      Mat3::Identity(),
      Eigen::AngleAxisd(0.7, Vec3(1, -2, 0.5).normalized()).toRotationMatrix(),
      Eigen::AngleAxisd(3.1, Vec3(0, 0, 1)).toRotationMatrix(),
      Vec3(1, 1, -1).asDiagonal() * Mat3::Identity(),  // a reflection is unobservable too
  };
  for (const Mat3& R : rotations) {
    const Mat3 A_unit = R * D.inverse() / magnitude;
    // Act
    const double err = rotationFreeMatrixError(A_unit, D, magnitude);
    // Assert
    EXPECT_NEAR(err, 0.0, 1e-12);
  }
}

TEST(RotationFreeMatrixError, MeasuresTheSymmetricPartOfAPerturbation) {
  // Arrange: A_unit = R·S·D⁻¹/magnitude with S = diag(1.01, 1, 0.98): ‖S − I‖_F = sqrt(0.01² + 0.02²).
  const Mat3 D = someDistortion();
  const double magnitude = 1.0;
  const Mat3 R = Eigen::AngleAxisd(1.2, Vec3(0.3, 0.4, 0.5).normalized()).toRotationMatrix();
  const Mat3 S = Vec3(1.01, 1.0, 0.98).asDiagonal();
  const Mat3 A_unit = R * S * D.inverse() / magnitude;
  // Act
  const double err = rotationFreeMatrixError(A_unit, D, magnitude);
  // Assert
  EXPECT_NEAR(err, std::sqrt(0.01 * 0.01 + 0.02 * 0.02), 1e-12);
  EXPECT_GT(err, 0.0);
}

TEST(BiasError, IsTheEuclideanDistance) {
  EXPECT_NEAR(biasError(Vec3(1, 2, 3), Vec3(4, 6, 3)), 5.0, kExact);
  EXPECT_EQ(biasError(Vec3(1, 2, 3), Vec3(1, 2, 3)), 0.0);
}

}  // namespace
}  // namespace imucal
