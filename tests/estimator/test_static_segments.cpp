// Specifications of the static/moving segment detector (estimator/static_segments.hpp; issue 6,
// items 4 and 6). Signals are synthesised with a seeded normal generator; tolerances follow from
// the noise σ and the sample counts.
#include <gtest/gtest.h>

#include <imucal/estimator/static_segments.hpp>

#include <cmath>
#include <numbers>
#include <vector>

#include "normal.hpp"

namespace {

using imucal::detectStaticSegments;
using imucal::StaticSegmentOptions;
using imucal::Vec3;

constexpr double kRateHz = 100.0;
constexpr double kSigma = 0.1;  // deg/s per sample, the MPU-9250's 0.01 deg/s/√Hz at 100 Hz

/// Still for 6 s, a raised-cosine rotation of 180 deg about x over 2 s (peak 180 deg/s), still 6 s.
struct Synth {
  std::vector<Vec3> x;
  std::vector<double> true_rate;
};
Synth gyroLog(std::uint64_t seed, const Vec3& bias) {
  imucal::test::Normal normal(seed);
  Synth s;
  const int n_still = 600;
  const int n_turn = 200;
  for (int k = 0; k < 2 * n_still + n_turn; ++k) {
    double w = 0.0;
    if (k >= n_still && k < n_still + n_turn) {
      const double t = (k - n_still) / kRateHz;
      w = 180.0 * (1.0 - std::cos(2.0 * std::numbers::pi * t / 2.0)) / 2.0;
    }
    s.true_rate.push_back(w);
    s.x.push_back(bias + Vec3(w, 0.0, 0.0) + normal.vec(kSigma));
  }
  return s;
}

TEST(StaticSegments, GyroRotationBetweenStillPeriodsGivesStaticMovingStatic) {
  const Synth s = gyroLog(1, Vec3(0.8, -0.4, 0.3));
  StaticSegmentOptions o;
  o.rate_mode = true;
  auto r = detectStaticSegments(s.x, kRateHz, o);
  ASSERT_TRUE(r.ok()) << r.error();
  const auto& segs = r.value().segments;
  ASSERT_EQ(segs.size(), 3U);
  EXPECT_TRUE(segs[0].is_static);
  EXPECT_FALSE(segs[1].is_static);
  EXPECT_TRUE(segs[2].is_static);
  // Every sample whose true rate exceeds 4σ·... is in the moving segment: the static periods hold
  // no rotation that would bias the bias (threshold mean_factor·σ = 0.4 deg/s).
  for (std::size_t k = 0; k < s.x.size(); ++k) {
    if (s.true_rate[k] > o.mean_factor * kSigma) {
      EXPECT_FALSE(r.value().is_static[k]) << k;
    }
  }
  // ... and the static periods are not much shorter than the truth: the motion's edges take at
  // most one window (W = 50 samples) plus the raised cosine's slow start (rate below 0.4 deg/s
  // for t < 0.047 s: 5 samples) on each side.
  EXPECT_GE(segs[0].size(), 600U - 50U - 5U);
  EXPECT_GE(segs[2].size(), 600U - 50U - 5U);
  // σ̂ from the differences; 1.4826·MAD has a relative standard error of about 1.17/√n.
  const double tol = 4.0 * 1.17 / std::sqrt(1400.0);
  EXPECT_NEAR(r.value().noise_sigma(1) / kSigma, 1.0, tol);
  EXPECT_NEAR(r.value().noise_sigma(2) / kSigma, 1.0, tol);
  // The static means estimate the bias within 4 standard errors.
  EXPECT_NEAR(segs[0].mean(0), 0.8, 4.0 * kSigma / std::sqrt(double(segs[0].size())));
  EXPECT_NEAR(segs[2].mean(1), -0.4, 4.0 * kSigma / std::sqrt(double(segs[2].size())));
}

TEST(StaticSegments, ConstantRateRotationIsMovingOnlyInRateMode) {
  imucal::test::Normal normal(2);
  std::vector<Vec3> x;
  for (int k = 0; k < 1000; ++k) {
    const double w = (k >= 300 && k < 700) ? 20.0 : 0.0;  // a turntable at 20 deg/s
    x.push_back(Vec3(0.0, 0.0, w) + normal.vec(kSigma));
  }
  StaticSegmentOptions level;
  auto lv = detectStaticSegments(x, kRateHz, level);
  ASSERT_TRUE(lv.ok());
  // Level mode sees only the two steps of the rate (each moving for about a window).
  EXPECT_GT(lv.value().staticCount(), 800U);
  StaticSegmentOptions rate;
  rate.rate_mode = true;
  auto rv = detectStaticSegments(x, kRateHz, rate);
  ASSERT_TRUE(rv.ok());
  for (int k = 300; k < 700; ++k) EXPECT_FALSE(rv.value().is_static[k]) << k;
  ASSERT_EQ(rv.value().segments.size(), 3U);
}

TEST(StaticSegments, TwoPointCaptureDropsThePlacementMotion) {
  // An accelerometer axis: 1.5 s of handling (±0.3 g swings), then 8 s still at 0.98 g.
  imucal::test::Normal normal(3);
  const double sigma_g = 0.004;
  std::vector<Vec3> x;
  for (int k = 0; k < 950; ++k) {
    Vec3 v(0.98, 0.05, 0.01);
    if (k < 150) v += Vec3(0.3 * std::sin(k * 0.2), 0.2 * std::cos(k * 0.13), 0.1 * std::sin(k * 0.3));
    x.push_back(v + normal.vec(sigma_g));
  }
  auto r = detectStaticSegments(x, kRateHz, StaticSegmentOptions{});
  ASSERT_TRUE(r.ok()) << r.error();
  const auto idx = imucal::staticIndices(r.value());
  ASSERT_GT(idx.size(), 700U);
  for (std::size_t k : idx) EXPECT_GE(k, 150U);
  double mean = 0.0;
  for (std::size_t k : idx) mean += x[k](0);
  mean /= static_cast<double>(idx.size());
  EXPECT_NEAR(mean, 0.98, 4.0 * sigma_g / std::sqrt(static_cast<double>(idx.size())));
}

TEST(StaticSegments, QuantisedStillSignalIsStatic) {
  // A raw log that reads mostly one count value: the MAD of the differences is 0, so σ̂ is the
  // quantum (one count) and the still log is not cut into pieces.
  std::vector<Vec3> x;
  for (int k = 0; k < 500; ++k) x.push_back(Vec3(k % 7 == 0 ? 1.0 : 0.0, 0.0, -3.0));
  auto r = detectStaticSegments(x, 50.0, StaticSegmentOptions{});
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r.value().segments.size(), 1U);
  EXPECT_TRUE(r.value().segments[0].is_static);
  EXPECT_DOUBLE_EQ(r.value().noise_sigma(0), 1.0);
}

TEST(StaticSegments, BadInputIsRefusedWithAReason) {
  std::vector<Vec3> x(10, Vec3::Zero());
  x[4](1) = std::nan("");
  auto r = detectStaticSegments(x, 50.0, StaticSegmentOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("sample 4"), std::string::npos) << r.error();
  EXPECT_FALSE(detectStaticSegments(std::vector<Vec3>(2, Vec3::Zero()), 50.0, {}).ok());
  EXPECT_FALSE(detectStaticSegments(std::vector<Vec3>(20, Vec3::Zero()), 0.0, {}).ok());
  StaticSegmentOptions bad;
  bad.window_s = -1.0;
  EXPECT_TRUE(bad.validate().has_value());
}

}  // namespace
