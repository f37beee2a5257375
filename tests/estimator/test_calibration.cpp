// The calibration vocabulary (estimator/calibration.hpp): the conversions from the estimators and
// the one correct() that the service runs, transport publishes and the benchmarks time.
#include <imucal/estimator/calibration.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "eigen_near.hpp"

namespace imucal {
namespace {

constexpr std::uint8_t kTimeAccelGyroMag = 1 | 2 | 4 | 8;

TEST(CalibrationOf, OnlineEstimateMapsTheCovarianceOfTToTheStdOfA) {
  OnlineEstimate e;
  e.cal.radius = 2.0;
  e.cal.A = Mat3::Identity() * 2.0;
  e.cal.b = Vec3(1, 2, 3);
  Vec9 var;
  var << 1, 4, 9, 16, 25, 36, 49, 64, 81;  // b_x, b_y, b_z, T_xx, T_xy, T_xz, T_yy, T_yz, T_zz
  e.covariance = var.asDiagonal();
  e.coverage = 0.5;
  e.noise_sigma = 0.01;
  e.samples = 100;
  const Calibration c = calibrationOf(e);
  EXPECT_EQ(c.A, e.cal.A);
  EXPECT_EQ(c.b, e.cal.b);
  EXPECT_EQ(c.radius, 2.0);
  EXPECT_EQ(c.b_std, Vec3(1, 2, 3));
  Mat3 a_std;
  a_std << 8, 10, 12, 10, 14, 16, 12, 16, 18;  // radius · √var(T_ij), symmetric
  EXPECT_EQ(c.A_std, a_std);
  EXPECT_EQ(c.gyro_scale, Vec3::Ones());  // the gyro fields stay at the identity
  EXPECT_EQ(qualityOf(e), (Quality{0.5, 0.01, 100}));
}

TEST(CalibrationOf, ANonFiniteOrNegativeVarianceGivesStdZeroNeverNaN) {
  OnlineEstimate e;
  e.cal.radius = 1.0;
  e.covariance = Mat9::Identity();
  e.covariance(4, 4) = std::nan("");
  e.covariance(0, 0) = -1e-18;  // round-off below zero
  const Calibration c = calibrationOf(e);
  EXPECT_EQ(c.A_std(0, 1), 0.0);
  EXPECT_EQ(c.A_std(1, 0), 0.0);
  EXPECT_EQ(c.b_std(0), 0.0);
  EXPECT_TRUE(c.A_std.allFinite() && c.b_std.allFinite());
}

TEST(CalibrationOf, GyroEstimateFillsOnlyTheGyroFields) {
  GyroEstimate g;
  g.initialised = true;
  g.bias_dps = Vec3(0.1, -0.2, 0.3);
  g.bias_std_dps = Vec3(0.01, 0.02, 0.03);
  g.scale = Vec3(1.01, 0.99, 1.0);
  g.scale_std = Vec3(0.001, 0.002, 0.003);
  const Calibration c = calibrationOf(g);
  EXPECT_EQ(c.gyro_bias_dps, g.bias_dps);
  EXPECT_EQ(c.gyro_bias_std_dps, g.bias_std_dps);
  EXPECT_EQ(c.gyro_scale, g.scale);
  EXPECT_EQ(c.gyro_scale_std, g.scale_std);
  EXPECT_EQ(c.A, Mat3::Identity());
  EXPECT_EQ(c.b, Vec3::Zero());
  EXPECT_EQ(c.radius, 0.0);
}

TEST(Correct, AppliesEachCalibrationGivenAndPassesTheOthersThrough) {
  Sample raw;
  raw.t_ns = 77;
  raw.accel_g = Vec3(1.1, 0.1, 0.1);
  raw.gyro_dps = Vec3(181.0, 1.0, -89.0);
  raw.mag_uT = Vec3(0.0, 0.0, 0.0);
  raw.present = kTimeAccelGyroMag;
  const Calibration accel = calibrationOf(EllipsoidCalibration{Mat3::Identity() * 2.0, Vec3(0.1, 0.1, 0.1), 2.0});
  Calibration gyro;
  gyro.gyro_bias_dps = Vec3(1.0, 1.0, 1.0);
  gyro.gyro_scale = Vec3(2.0, 1.0, 0.5);
  Correction k;
  k.cal[index(Sensor::accel)] = &accel;
  k.cal[index(Sensor::gyro)] = &gyro;
  CorrectedSample c = correct(raw, k);
  EXPECT_EQ(c.t_ns, 77);
  EXPECT_EQ(c.present, kTimeAccelGyroMag);
  EXPECT_MATRIX_NEAR(c.accel_g, Vec3(2.0, 0.0, 0.0), 1e-12);
  EXPECT_MATRIX_NEAR(c.accel_unit, Vec3(1.0, 0.0, 0.0), 1e-12);
  // (181 − 1)/2 = 90, (1 − 1)/1 = 0, (−89 − 1)/0.5 = −180 deg/s
  EXPECT_MATRIX_NEAR(c.gyro_rad_s, Vec3(std::numbers::pi / 2, 0.0, -std::numbers::pi), 1e-12);
  EXPECT_EQ(c.mag_unit, Vec3::Zero());  // zero vector: no direction, no NaN
  EXPECT_EQ(c.accepted, (std::array<bool, 3>{true, true, false}));
  EXPECT_FALSE(c.allAccepted());

  raw.present = 1 | 8;
  raw.mag_uT = Vec3(0.0, 30.0, 40.0);
  c = correct(raw, {});
  EXPECT_EQ(c.accel_g, Vec3::Zero());  // absent channels are zero
  EXPECT_EQ(c.mag_uT, raw.mag_uT);     // uncorrected pass-through
  EXPECT_MATRIX_NEAR(c.mag_unit, Vec3(0.0, 0.6, 0.8), 1e-15);
  EXPECT_FALSE(c.allAccepted());
}

TEST(Correct, MagScaleMultipliesTheCorrectedField) {
  Sample raw;
  raw.mag_uT = Vec3(13.0, 0.0, 0.0);
  raw.present = 1 | 8;
  const Calibration mag = calibrationOf(EllipsoidCalibration{Mat3::Identity() * 0.1, Vec3(3.0, 0.0, 0.0), 1.0});
  Correction k;
  k.cal[index(Sensor::mag)] = &mag;
  k.mag_scale = 48.0;
  const CorrectedSample c = correct(raw, k);
  EXPECT_MATRIX_NEAR(c.mag_uT, Vec3(48.0, 0.0, 0.0), 1e-12);  // 0.1·(13 − 3)·48
  EXPECT_MATRIX_NEAR(c.mag_unit, Vec3(1.0, 0.0, 0.0), 1e-15);
  EXPECT_TRUE(c.allAccepted());
}

TEST(Correct, LeavesOutEveryChannelWithANaNOrInfinity) {
  Sample raw;
  raw.accel_g = Vec3(0.0, 0.0, std::nan(""));
  raw.gyro_dps = Vec3(std::numeric_limits<double>::infinity(), 0.0, 0.0);
  raw.mag_uT = Vec3(20.0, 0.0, 40.0);
  raw.temp_c = std::nan("");
  raw.present = kTimeAccelGyroMag | 16;
  EXPECT_EQ(nonFiniteChannels(raw), 2 | 4 | 16);
  const CorrectedSample c = correct(raw, {});
  EXPECT_EQ(c.present, 1 | 8);
  EXPECT_EQ(c.accel_g, Vec3::Zero());
  EXPECT_EQ(c.gyro_rad_s, Vec3::Zero());
  EXPECT_EQ(c.mag_uT, raw.mag_uT);
}

TEST(Correct, AFiniteVectorWhoseNormOverflowsHasNoUnitVector) {
  Sample raw;
  raw.accel_g = Vec3(1e308, 1e308, 0.0);  // finite, |a| = inf
  raw.present = 1 | 2;
  const CorrectedSample c = correct(raw, {});
  EXPECT_TRUE(c.has(Channel::accel));
  EXPECT_EQ(c.accel_unit, Vec3::Zero());
}

}  // namespace
}  // namespace imucal
