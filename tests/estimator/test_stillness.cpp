// Stillness detector: windowed gyro/accel statistics, commit of the still-period gyro bias.
// Stationary data are made here (constant attitude, gyro = bias + white noise), seeded.
#include <gtest/gtest.h>

#include <imucal/estimator/stillness.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "normal.hpp"

namespace imucal {
namespace {

using test::Normal;

constexpr double kRateHz = 100.0;

Sample stillSample(std::int64_t k, const Vec3& bias_dps, double gyro_sigma, double accel_sigma,
                   Normal& rnd, const Vec3& up_b = Vec3::UnitZ()) {
  Sample s;
  s.t_ns = static_cast<std::int64_t>(std::llround(static_cast<double>(k) * 1e9 / kRateHz));
  s.gyro_dps = bias_dps + rnd.vec(gyro_sigma);
  s.accel_g = up_b + rnd.vec(accel_sigma);
  s.mag_uT = Vec3(20.0, 0.0, 40.0);
  s.set(Channel::time);
  s.set(Channel::gyro);
  s.set(Channel::accel);
  s.set(Channel::mag);
  return s;
}

StillnessDetector makeDetector(const StillnessOptions& o = {}) {
  auto d = StillnessDetector::create(o);
  EXPECT_TRUE(d.ok()) << (d.ok() ? "" : d.error());
  return std::move(d).value();
}

TEST(StillnessOptions, ValidateSaysWhy) {
  StillnessOptions o;
  EXPECT_FALSE(o.validate().has_value());
  o.window_s = -1.0;
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("window_s"), std::string::npos);
  o = {};
  o.commit_after_s = 0.5;  // shorter than the window
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("commit_after_s"), std::string::npos);
  o = {};
  o.gyro_std_max_dps = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(o.validate().has_value());
  EXPECT_FALSE(StillnessDetector::create(o).ok());
}

TEST(StillnessDetector, StationaryDataCommitsTheBiasWithinThreeStandardErrors) {
  const Vec3 bias(1.7, -0.9, 0.4);
  const double sigma = 0.1;
  StillnessDetector d = makeDetector();
  Normal rnd(11);
  const std::int64_t n = 2000;  // 20 s at 100 Hz
  StillnessStatus last = StillnessStatus::filling;
  for (std::int64_t k = 0; k < n; ++k) last = d.update(stillSample(k, bias, sigma, 0.003, rnd));
  ASSERT_EQ(last, StillnessStatus::committed);
  ASSERT_TRUE(d.bias().has_value());
  const StillBias& b = *d.bias();
  EXPECT_EQ(b.samples, n);  // the first still window belongs to the period
  EXPECT_EQ(d.counters().commits, 1);
  for (int i = 0; i < 3; ++i) {
    const double se = sigma / std::sqrt(static_cast<double>(n));
    EXPECT_NEAR(b.bias_dps[i], bias[i], 3.0 * se) << "axis " << i;
    // s of 2000 normal samples: relative standard error 1/√(2(N−1)) ≈ 1.6 %; 5σ = 8 %.
    EXPECT_NEAR(b.std_dps[i], sigma, 0.08 * sigma) << "axis " << i;
    EXPECT_NEAR(b.stderr_dps[i], se, 0.08 * se) << "axis " << i;
  }
}

TEST(StillnessDetector, CommitsOnlyAfterTheCommitTime) {
  StillnessOptions o;
  o.commit_after_s = 3.0;
  StillnessDetector d = makeDetector(o);
  Normal rnd(12);
  const std::int64_t w = static_cast<std::int64_t>(o.windowSamples());
  for (std::int64_t k = 0; k < w - 1; ++k) {
    EXPECT_EQ(d.update(stillSample(k, Vec3::Zero(), 0.1, 0.003, rnd)), StillnessStatus::filling);
  }
  // Samples w−1 .. 299 are still but the period (from t = 0) is shorter than 3 s.
  for (std::int64_t k = w - 1; k < 300; ++k) {
    EXPECT_EQ(d.update(stillSample(k, Vec3::Zero(), 0.1, 0.003, rnd)), StillnessStatus::settling)
        << k;
  }
  EXPECT_FALSE(d.bias().has_value());
  EXPECT_TRUE(d.isStill());
  EXPECT_FALSE(d.isCommitted());
  EXPECT_EQ(d.update(stillSample(300, Vec3::Zero(), 0.1, 0.003, rnd)), StillnessStatus::committed);
  EXPECT_TRUE(d.isCommitted());
}

TEST(StillnessDetector, RotationAwayFromVerticalIsMoving) {
  // 20 deg/s about x: gravity in the body turns, the accelerometer's window std is large.
  StillnessDetector d = makeDetector();
  Normal rnd(13);
  int moving = 0;
  for (std::int64_t k = 0; k < 600; ++k) {
    const double a = 20.0 * std::numbers::pi / 180.0 * static_cast<double>(k) / kRateHz;
    Sample s = stillSample(k, Vec3(20.0, 0.0, 0.0), 0.1, 0.003, rnd,
                           Vec3(0.0, std::sin(a), std::cos(a)));
    if (d.update(s) == StillnessStatus::moving) ++moving;
  }
  EXPECT_EQ(moving, 600 - static_cast<int>(d.options().windowSamples()) + 1);
  EXPECT_FALSE(d.bias().has_value());
}

TEST(StillnessDetector, ConstantRotationAboutVerticalIsMovingByTheGyroMean) {
  // Gravity does not move in the body, the gyro variance is noise only: only the mean shows it.
  StillnessOptions o;
  o.gyro_mean_max_dps = 5.0;
  StillnessDetector d = makeDetector(o);
  Normal rnd(14);
  StillnessStatus last{};
  for (std::int64_t k = 0; k < 600; ++k) {
    last = d.update(stillSample(k, Vec3(0.0, 0.0, 30.0), 0.1, 0.003, rnd));
  }
  EXPECT_EQ(last, StillnessStatus::moving);
}

TEST(StillnessDetector, TemperatureChangeIsNotStill) {
  StillnessOptions o;
  o.temp_change_max_c = 0.5;
  StillnessDetector d = makeDetector(o);
  Normal rnd(15);
  StillnessStatus last{};
  for (std::int64_t k = 0; k < 600; ++k) {
    Sample s = stillSample(k, Vec3::Zero(), 0.1, 0.003, rnd);
    s.temp_c = 25.0 + 1.0 * static_cast<double>(k) / kRateHz;  // 1 °C/s: 1 °C per window
    s.set(Channel::temp);
    last = d.update(s);
  }
  EXPECT_EQ(last, StillnessStatus::moving);
}

TEST(StillnessDetector, NonFiniteAndOutOfOrderSamplesAreRejectedAndCountedWithStateUntouched) {
  StillnessDetector d = makeDetector();
  Normal rnd(16);
  std::int64_t k = 0;
  for (; k < 500; ++k) (void)d.update(stillSample(k, Vec3(0.5, 0.5, 0.5), 0.1, 0.003, rnd));
  ASSERT_TRUE(d.bias().has_value());
  const StillBias before = *d.bias();
  const Vec3 mean_before = d.windowGyroMean();

  Sample bad = stillSample(k, Vec3::Zero(), 0.1, 0.003, rnd);
  bad.gyro_dps.y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(d.update(bad), StillnessStatus::rejected_nonfinite);
  Sample inf = stillSample(k, Vec3::Zero(), 0.1, 0.003, rnd);
  inf.accel_g.x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(d.update(inf), StillnessStatus::rejected_nonfinite);
  Sample old = stillSample(k - 1, Vec3::Zero(), 0.1, 0.003, rnd);  // same time as the last one
  EXPECT_EQ(d.update(old), StillnessStatus::rejected_time);
  Sample no_gyro = stillSample(k, Vec3::Zero(), 0.1, 0.003, rnd);
  no_gyro.present = static_cast<std::uint8_t>(Channel::accel);
  EXPECT_EQ(d.update(no_gyro), StillnessStatus::rejected_missing);

  EXPECT_EQ(d.counters().rejected_nonfinite, 2);
  EXPECT_EQ(d.counters().rejected_time, 1);
  EXPECT_EQ(d.counters().rejected_missing, 1);
  EXPECT_EQ(d.counters().samples, 500);
  EXPECT_EQ(d.bias()->samples, before.samples);
  EXPECT_EQ(d.bias()->bias_dps, before.bias_dps);
  EXPECT_EQ(d.windowGyroMean(), mean_before);
}

TEST(StillnessDetector, CommittedBiasSurvivesMotionAndANewPeriodReplacesIt) {
  StillnessDetector d = makeDetector();
  Normal rnd(17);
  std::int64_t k = 0;
  for (; k < 500; ++k) (void)d.update(stillSample(k, Vec3(1.0, 0.0, 0.0), 0.1, 0.003, rnd));
  ASSERT_TRUE(d.bias().has_value());
  for (; k < 700; ++k) {  // shaking: large gyro noise
    EXPECT_NE(d.update(stillSample(k, Vec3(1.0, 0.0, 0.0), 20.0, 0.05, rnd)),
              StillnessStatus::committed);
  }
  ASSERT_TRUE(d.bias().has_value());
  EXPECT_NEAR(d.bias()->bias_dps.x(), 1.0, 0.05);
  for (; k < 1500; ++k) (void)d.update(stillSample(k, Vec3(-1.0, 0.0, 0.0), 0.1, 0.003, rnd));
  EXPECT_EQ(d.counters().commits, 2);
  EXPECT_NEAR(d.bias()->bias_dps.x(), -1.0, 3.0 * 0.1 / std::sqrt(static_cast<double>(d.bias()->samples)));
}

TEST(StillnessDetector, GapRestartsTheWindow) {
  StillnessDetector d = makeDetector();
  Normal rnd(18);
  for (std::int64_t k = 0; k < 400; ++k) (void)d.update(stillSample(k, Vec3::Zero(), 0.1, 0.003, rnd));
  EXPECT_TRUE(d.isCommitted());
  EXPECT_EQ(d.update(stillSample(1000, Vec3::Zero(), 0.1, 0.003, rnd)), StillnessStatus::filling);
  EXPECT_EQ(d.counters().gaps, 1);
}

TEST(StillnessDetector, WindowStatisticsStayExactOverADayOfSamplesWithALargeOffset) {
  // 24 h at 100 Hz with a 500 deg/s offset (above the bias bound, so never still): the running
  // window std must equal a two-pass std of the last W samples, i.e. no accumulated cancellation.
  StillnessOptions o;
  StillnessDetector d = makeDetector(o);
  Normal rnd(19);
  const std::size_t w = o.windowSamples();
  std::vector<Vec3> last(w);
  const std::int64_t n = 24LL * 3600LL * 100LL;
  for (std::int64_t k = 0; k < n; ++k) {
    Sample s = stillSample(k, Vec3(500.0, -300.0, 1e3), 0.1, 0.003, rnd);
    last[static_cast<std::size_t>(k) % w] = s.gyro_dps;
    (void)d.update(s);
  }
  Vec3 mean = Vec3::Zero();
  for (const Vec3& v : last) mean += v;
  mean /= static_cast<double>(w);
  Vec3 var = Vec3::Zero();
  for (const Vec3& v : last) var += (v - mean).cwiseAbs2();
  const Vec3 sd = (var / static_cast<double>(w - 1)).cwiseSqrt();
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(d.windowGyroMean()[i], mean[i], 1e-9 * std::abs(mean[i]));
    EXPECT_NEAR(d.windowGyroStd()[i], sd[i], 1e-8 * sd[i]);
  }
}

}  // namespace
}  // namespace imucal
