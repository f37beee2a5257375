// Specifications of the naive per-axis calibration (estimator/naive.hpp).
#include <imucal/estimator/naive.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "eigen_near.hpp"

namespace imucal {
namespace {

constexpr double kExact = 1e-12;

TEST(TwoPointFromMeans, RecoversKnownScaleAndOffsetExactlyForAnAccelerometer) {
  // Arrange: up_j = offset_j + scale_j·1 g, down_j = offset_j − scale_j·1 g.
  const Vec3 offset(0.02, -0.03, 0.05);
  const Vec3 scale(1.02, 0.98, 1.01);
  const Vec3 ref = Vec3::Ones();
  const Vec3 up = offset + scale.cwiseProduct(ref);
  const Vec3 down = offset - scale.cwiseProduct(ref);
  // Act
  const auto cal = twoPointFromMeans(up, down, ref);
  // Assert
  ASSERT_TRUE(cal.ok());
  EXPECT_MATRIX_NEAR(cal->offset, offset, kExact);
  EXPECT_MATRIX_NEAR(cal->scale, scale, kExact);
}

TEST(TwoPointFromMeans, RecoversKnownScaleAndOffsetWithPerAxisFieldComponents) {
  // Arrange: a magnetometer against the NED field components [µT], one per axis.
  const Vec3 offset(12.0, -30.5, 4.25);
  const Vec3 scale(0.93, 1.11, 1.04);
  const Vec3 ref(22.770, 5.329, 41.510);
  const Vec3 up = offset + scale.cwiseProduct(ref);
  const Vec3 down = offset - scale.cwiseProduct(ref);
  // Act
  const auto cal = twoPointFromMeans(up, down, ref);
  // Assert
  ASSERT_TRUE(cal.ok());
  EXPECT_MATRIX_NEAR(cal->offset, offset, kExact);
  EXPECT_MATRIX_NEAR(cal->scale, scale, kExact);
  EXPECT_MATRIX_NEAR(cal->correct(up), ref, 1e-12);
  EXPECT_MATRIX_NEAR(cal->correct(down), (-ref).eval(), 1e-12);
}

TEST(TwoPointFromMeans, RejectsZeroReferenceEqualMeansAndNonFinite) {
  EXPECT_EQ(twoPointFromMeans(Vec3::Ones(), -Vec3::Ones(), Vec3(1, 0, 1)).error().code,
            FitError::Code::invalid_options);
  EXPECT_EQ(twoPointFromMeans(Vec3(1, 1, 1), Vec3(-1, 1, -1), Vec3::Ones()).error().code,
            FitError::Code::clustered);
  EXPECT_EQ(twoPointFromMeans(Vec3(1, std::nan(""), 1), -Vec3::Ones(), Vec3::Ones()).error().code,
            FitError::Code::non_finite);
}

TEST(TwoPointAxis, MatchesHandComputedValuesAndStandardErrors) {
  // Arrange: up mean 3, sample std √2, se 1; down mean −2, std 1, se 1/√3; reference 2.
  const std::vector<double> up{2.0, 4.0};
  const std::vector<double> down{-1.0, -3.0, -2.0};
  // Act
  const auto r = twoPointAxis(up, down, 2.0);
  // Assert
  ASSERT_TRUE(r.ok());
  const double se = std::sqrt(1.0 + 1.0 / 3.0);
  EXPECT_NEAR(r->offset, 0.5, kExact);
  EXPECT_NEAR(r->scale, 1.25, kExact);
  EXPECT_NEAR(r->offset_std, se / 2.0, kExact);
  EXPECT_NEAR(r->scale_std, se / 4.0, kExact);
  EXPECT_NEAR(r->up_mean, 3.0, kExact);
  EXPECT_NEAR(r->down_mean, -2.0, kExact);
  EXPECT_EQ(r->n_up, 2U);
  EXPECT_EQ(r->n_down, 3U);
}

TEST(TwoPointAxis, RecoversTruthWithinItsStandardErrorsOnNoisyCaptures) {
  // Arrange: 400 samples each way, σ = 0.01 g; the standard errors should be ≈ σ/(2·√(n/2)).
  std::mt19937_64 rng(20240611);
  const double offset = 0.031;
  const double scale = 0.987;
  const double sigma = 0.01;
  const std::size_t n = 400;
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<double> up(n);
  std::vector<double> down(n);
  for (std::size_t i = 0; i < n; ++i) {
    up[i] = offset + scale + noise(rng);
    down[i] = offset - scale + noise(rng);
  }
  // Act
  const auto r = twoPointAxis(up, down, 1.0);
  // Assert: the predicted se within 15 % (χ² spread of a 400-sample std), truth within 4 se.
  ASSERT_TRUE(r.ok());
  const double se_pred = sigma * std::sqrt(2.0 / static_cast<double>(n)) / 2.0;
  EXPECT_NEAR(r->offset_std, se_pred, 0.15 * se_pred);
  EXPECT_NEAR(r->scale_std, se_pred, 0.15 * se_pred);
  EXPECT_NEAR(r->offset, offset, 4.0 * r->offset_std);
  EXPECT_NEAR(r->scale, scale, 4.0 * r->scale_std);
}

TEST(TwoPointAxis, ReturnsItsErrorCodeForEachDegenerateInput) {
  const std::vector<double> one{1.0};
  const std::vector<double> ups{1.0, 1.1};
  const std::vector<double> downs{-1.0, -1.1};
  const std::vector<double> nan{1.0, std::numeric_limits<double>::infinity()};
  EXPECT_EQ(twoPointAxis(one, downs, 1.0).error().code, FitError::Code::too_few_samples);
  EXPECT_EQ(twoPointAxis(nan, downs, 1.0).error().code, FitError::Code::non_finite);
  EXPECT_EQ(twoPointAxis(ups, downs, 0.0).error().code, FitError::Code::invalid_options);
  EXPECT_EQ(twoPointAxis(ups, ups, 1.0).error().code, FitError::Code::clustered);
}

TEST(Percentile, InterpolatesLinearlyBetweenOrderStatistics) {
  // Sorted 1..5: h = 4·p/100. p = 10 → h = 0.4 → 1.4; p = 25 → 2; p = 0 → min; p = 100 → max.
  const std::vector<double> values{5, 3, 1, 4, 2};
  auto at = [&](double p) {
    std::vector<double> v = values;
    return percentile(v, p);
  };
  EXPECT_NEAR(at(10.0), 1.4, kExact);
  EXPECT_NEAR(at(25.0), 2.0, kExact);
  EXPECT_NEAR(at(62.5), 3.5, kExact);
  EXPECT_NEAR(at(0.0), 1.0, kExact);
  EXPECT_NEAR(at(100.0), 5.0, kExact);
}

/// m = offset + scale ∘ v for directions v uniform on the sphere of the given radius.
std::vector<Vec3> tumble(const Vec3& offset, const Vec3& scale, double radius, std::size_t n,
                         std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Vec3> m(n);
  for (auto& x : m) {
    const Vec3 v = Vec3(g(rng), g(rng), g(rng)).normalized() * radius;
    x = offset + scale.cwiseProduct(v);
  }
  return m;
}

TEST(NaiveFromExtremes, RecoversScaleAndOffsetExactlyFromTheSixAxisPointsWithRawExtremes) {
  // Arrange: the six points ±radius along each axis, plus interior points of the ellipsoid.
  const Vec3 offset(0.1, -0.2, 0.3);
  const Vec3 scale(1.1, 0.9, 1.05);
  const double radius = 1.0;
  std::vector<Vec3> m;
  for (int j = 0; j < 3; ++j) {
    m.push_back(offset + scale.cwiseProduct(Vec3::Unit(j) * radius));
    m.push_back(offset - scale.cwiseProduct(Vec3::Unit(j) * radius));
  }
  m.push_back(offset + scale.cwiseProduct(Vec3(0.5, 0.5, 0.5)));
  // Act
  const auto cal = naiveFromExtremes(m, radius, 0.0);
  // Assert
  ASSERT_TRUE(cal.ok());
  EXPECT_MATRIX_NEAR(cal->offset, offset, kExact);
  EXPECT_MATRIX_NEAR(cal->scale, scale, kExact);
}

TEST(NaiveFromExtremes, PercentileExtremesAreRobustToAFewOutliersWhereRawExtremesAreNot) {
  // Arrange: N = 2000 tumble samples plus 5 spikes at 5× the range on every axis.
  std::mt19937_64 rng(7);
  const Vec3 offset(12.0, -30.0, 5.0);
  const Vec3 scale(1.1, 0.95, 1.02);
  const double radius = 48.0;
  const std::size_t n = 2000;
  std::vector<Vec3> m = tumble(offset, scale, radius, n, rng);
  for (int k = 0; k < 5; ++k) m.push_back(offset + 5.0 * radius * scale);
  const double p = 1.0;
  // For directions uniform on the sphere each coordinate is uniform on [−1, 1] (Archimedes), so
  // the p-th percentiles sit at ±(1 − 2p/100) of the half-range: the expected scale shrinks so.
  const Vec3 expected_scale = scale * (1.0 - 2.0 * p / 100.0);
  // Sampling std of a p-quantile of U(−1, 1): 2·sqrt(p(1−p)/N), in units of the half-range.
  const double q = p / 100.0;
  const double quantile_sd = 2.0 * std::sqrt(q * (1.0 - q) / static_cast<double>(n));
  const double tol_scale = 5.0 * quantile_sd * scale.maxCoeff();
  const double tol_offset = 5.0 * quantile_sd * radius * scale.maxCoeff();
  // Act
  const auto robust = naiveFromExtremes(m, radius, p);
  const auto raw = naiveFromExtremes(m, radius, 0.0);
  // Assert
  ASSERT_TRUE(robust.ok());
  ASSERT_TRUE(raw.ok());
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(robust->scale(j), expected_scale(j), tol_scale) << "axis " << j;
    EXPECT_NEAR(robust->offset(j), offset(j), tol_offset) << "axis " << j;
    EXPECT_GT(std::abs(raw->scale(j) - scale(j)), 10.0 * tol_scale) << "axis " << j;
    EXPECT_GT(std::abs(raw->offset(j) - offset(j)), 10.0 * tol_offset) << "axis " << j;
  }
}

TEST(NaiveFromExtremes, ReturnsItsErrorCodeForEachDegenerateInput) {
  std::mt19937_64 rng(3);
  const std::vector<Vec3> good = tumble(Vec3::Zero(), Vec3::Ones(), 1.0, 50, rng);
  const std::vector<Vec3> few(good.begin(), good.begin() + 5);
  std::vector<Vec3> with_nan = good;
  with_nan[10].y() = std::numeric_limits<double>::quiet_NaN();
  std::vector<Vec3> flat = good;  // no spread along z
  for (auto& v : flat) v.z() = 0.25;
  EXPECT_EQ(naiveFromExtremes(few, 1.0).error().code, FitError::Code::too_few_samples);
  EXPECT_EQ(naiveFromExtremes(with_nan, 1.0).error().code, FitError::Code::non_finite);
  EXPECT_EQ(naiveFromExtremes(flat, 1.0).error().code, FitError::Code::clustered);
  EXPECT_EQ(naiveFromExtremes(good, 0.0).error().code, FitError::Code::invalid_options);
  EXPECT_EQ(naiveFromExtremes(good, 1.0, 50.0).error().code, FitError::Code::invalid_options);
  EXPECT_EQ(naiveFromExtremes(good, 1.0, -1.0).error().code, FitError::Code::invalid_options);
}

TEST(ToEllipsoidCalibration, CorrectsToTheRadiusAndAgreesWithThePerAxisForm) {
  // Arrange: m = offset + scale ∘ v with |v| = radius.
  std::mt19937_64 rng(11);
  const AxisCalibration axis{Vec3(0.4, -0.1, 0.2), Vec3(1.2, 0.8, 1.05)};
  const double radius = 9.81;
  const std::vector<Vec3> m = tumble(axis.offset, axis.scale, radius, 20, rng);
  // Act
  const EllipsoidCalibration cal = toEllipsoidCalibration(axis, radius);
  // Assert
  EXPECT_NEAR(cal.radius, radius, kExact);
  EXPECT_MATRIX_NEAR(cal.b, axis.offset, kExact);
  for (const Vec3& x : m) {
    EXPECT_NEAR(cal.correct(x).norm(), radius, 1e-12);
    EXPECT_MATRIX_NEAR(cal.correct(x), axis.correct(x), 1e-12);
    EXPECT_MATRIX_NEAR((cal.atilde() * x + cal.btilde()).eval(), (cal.correct(x) / radius).eval(),
                       1e-12);
  }
}

}  // namespace
}  // namespace imucal
