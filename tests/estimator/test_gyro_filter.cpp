// Gyro bias/scale error-state Kalman filter: Jacobians against central differences, the issue-3
// gyro acceptance on the simulated tumble, stillness convergence, gating, rejection, long-run SPD.
#include <gtest/gtest.h>

#include <imucal/estimator/gyro_filter.hpp>
#include <imucal/simulation/tumble.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "eigen_near.hpp"

#include "normal.hpp"

namespace imucal {
namespace {

using test::Normal;

// --- Jacobians ---------------------------------------------------------------------------------

// Exp, Log and the right Jacobian are tested in test_so3.cpp.

TEST(GyroMath, BodyRateJacobiansMatchCentralDifferences) {
  const Vec3 g(40.0, -75.0, 12.0), b(1.5, -0.7, 2.0), s(1.02, 0.97, 1.01);
  Mat3 Jb, Js;
  (void)gyro::bodyRate(g, b, s, &Jb, &Js);
  Mat3 nb, ns;
  const double h = 1e-5;
  for (int i = 0; i < 3; ++i) {
    const Vec3 d = h * Vec3::Unit(i);
    nb.col(i) = (gyro::bodyRate(g, b + d, s) - gyro::bodyRate(g, b - d, s)) / (2 * h);
    ns.col(i) = (gyro::bodyRate(g, b, s + d) - gyro::bodyRate(g, b, s - d)) / (2 * h);
  }
  EXPECT_MATRIX_NEAR(Jb, nb, 1e-9);
  EXPECT_MATRIX_NEAR(Js, ns, 1e-8);
}

TEST(GyroMath, DirectionJacobianMatchesCentralDifferences) {
  const Quat q = so3::exp(Vec3(0.7, -1.1, 2.3));
  const Vec3 u = Vec3(0.45, 0.0, 0.89).normalized();
  Mat3 H;
  (void)gyro::bodyDirection(q, u, &H);
  Mat3 num;
  const double h = 1e-6;
  for (int i = 0; i < 3; ++i) {
    const Vec3 d = h * Vec3::Unit(i);
    num.col(i) = (gyro::bodyDirection(q * so3::exp(d), u) -
                  gyro::bodyDirection(q * so3::exp(-d), u)) / (2 * h);
  }
  EXPECT_MATRIX_NEAR(H, num, 1e-9);
}

TEST(GyroMath, PropagationJacobiansMatchCentralDifferencesOfTheErrorState) {
  // δθ' = Log(q̂'⁻¹ ⊗ q'(δx)) with q' = (q̂ ⊗ Exp(δθ)) ⊗ Exp(ω(b̂ + δb, ŝ + δs)·Δt).
  const Quat q = so3::exp(Vec3(-0.4, 0.2, 1.4));
  const Vec3 g(150.0, -80.0, 60.0), b(1.2, -1.9, 0.3), s(0.975, 1.03, 1.01);
  const double dt = 0.02;
  Mat3 phi, fb, fs;
  const Quat q1 = gyro::propagate(q, g, b, s, dt, &phi, &fb, &fs);
  auto err = [&](const Vec3& dth, const Vec3& db, const Vec3& ds) {
    const Quat qp = gyro::propagate(q * so3::exp(dth), g, b + db, s + ds, dt);
    return so3::log(q1.conjugate() * qp);
  };
  Mat3 nphi, nfb, nfs;
  const double h = 1e-6;
  for (int i = 0; i < 3; ++i) {
    const Vec3 d = h * Vec3::Unit(i);
    const Vec3 z = Vec3::Zero();
    nphi.col(i) = (err(d, z, z) - err(-d, z, z)) / (2 * h);
    nfb.col(i) = (err(z, d, z) - err(z, -d, z)) / (2 * h);
    nfs.col(i) = (err(z, z, d) - err(z, z, -d)) / (2 * h);
  }
  EXPECT_MATRIX_NEAR(phi, nphi, 1e-8);
  EXPECT_MATRIX_NEAR(fb, nfb, 1e-9);
  EXPECT_MATRIX_NEAR(fs, nfs, 1e-8);
}

// --- Options -----------------------------------------------------------------------------------

TEST(GyroFilterOptions, ValidateSaysWhy) {
  GyroFilterOptions o;
  EXPECT_FALSE(o.validate().has_value());
  o.gyro_noise_dps = 0.0;
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("gyro_noise_dps"), std::string::npos);
  o = {};
  o.stillness.window_s = 0.0;
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("stillness"), std::string::npos);
  EXPECT_FALSE(GyroFilter::create(o).ok());
}

// --- Simulated tumble ----------------------------------------------------------------------------

/// The filter tuned to the simulated lab case: σ = 5 % accel/mag noise (after the ideal
/// correction that is ≈ 0.05 rad of direction noise), gyro noise 0.1 deg/s per sample.
GyroFilterOptions labOptions(double rate_hz) {
  GyroFilterOptions o;
  o.gyro_noise_dps = 0.1;
  o.accel_direction_std_rad = 0.05;
  o.mag_direction_std_rad = 0.05;
  o.accel_norm_tolerance = 0.2;   // 4σ of the 5 % noise
  o.mag_norm_tolerance = 0.2;
  o.stillness.nominal_rate_hz = rate_hz;
  o.stillness.accel_std_max_g = 0.08;  // the 5 % noise is 0.05 g
  return o;
}

sim::TumbleOptions tumbleOptions(std::uint64_t seed, std::size_t samples, double rate_hz = 50.0) {
  sim::TumbleOptions o;
  o.path = sim::Path::smooth;
  o.samples = samples;
  o.seed = seed;
  o.rate_hz = rate_hz;
  // Defaults: bias ~ U(−2, 2) deg/s, scale 1 + U(−0.03, 0.03), noise 0.1 deg/s, σ = 5 %.
  return o;
}

EllipsoidCalibration idealCal(const sim::SensorTruth& t) {
  return EllipsoidCalibration{t.idealA(), t.b, t.radius()};
}

GyroFilter makeFilter(const GyroFilterOptions& o, const sim::TumbleData& d) {
  auto f = GyroFilter::create(o, idealCal(d.accel), idealCal(d.mag));
  EXPECT_TRUE(f.ok());
  return std::move(f).value();
}

struct TumbleRun {
  GyroEstimate est;
  Mat3 P_bb;
  Vec3 truth_bias;
  Vec3 truth_scale;
  GyroFilterCounters counters;
};

/// Runs the filter over a 60 s tumble; `disturb(k, sample, data)` may modify each sample.
template <class Disturb>
TumbleRun runTumble(std::uint64_t seed, std::size_t samples, Disturb disturb) {
  auto data = sim::simulateTumble(tumbleOptions(seed, samples));
  EXPECT_TRUE(data.ok());
  const sim::TumbleData& d = data.value();
  GyroFilter f = makeFilter(labOptions(d.rate_hz), d);
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    Sample s = d.samples[k];
    disturb(k, s, d);
    (void)f.update(s);
  }
  TumbleRun r;
  r.est = f.estimate();
  r.P_bb = f.covariance().block<3, 3>(3, 3);
  r.truth_bias = d.gyro->bias_dps;
  r.truth_scale = d.gyro->scale;
  r.counters = f.counters();
  EXPECT_TRUE(f.covarianceIsPositiveDefinite());
  return r;
}

TumbleRun runTumble(std::uint64_t seed, std::size_t samples) {
  return runTumble(seed, samples, [](std::size_t, Sample&, const sim::TumbleData&) {});
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

TEST(GyroFilter, SixtySecondsOfTumblingEstimateTheBiasTo005DegPerSecondMedianOverTwentySeeds) {
  // Issue 3, Acceptance (Gyro): bias up to 2 deg/s, scale errors up to ±3 %, 0.1 deg/s noise at
  // 50 Hz, 60 s of continuous tumbling with no still period.
  constexpr int kSeeds = 20;
  std::vector<double> err[3];
  double nees_sum = 0.0;
  double max_err = 0.0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const TumbleRun r = runTumble(static_cast<std::uint64_t>(seed) + 1000, 3000);
    ASSERT_TRUE(r.est.initialised);
    const Vec3 e = r.est.bias_dps - r.truth_bias;
    for (int i = 0; i < 3; ++i) err[i].push_back(std::abs(e[i]));
    max_err = std::max(max_err, e.cwiseAbs().maxCoeff());
    nees_sum += e.dot(r.P_bb.llt().solve(e));
    // The scale is estimated too (what makes the bias right while the device turns).
    EXPECT_LT((r.est.scale - r.truth_scale).cwiseAbs().maxCoeff(), 5e-3) << "seed " << seed;
    EXPECT_EQ(r.counters.still_bias_applied, 0) << "no still period in this test";
  }
  for (int i = 0; i < 3; ++i) {
    const double m = median(err[i]);
    EXPECT_LE(m, 0.05) << "axis " << i;
    std::printf("[ gyro     ] axis %d: median |bias error| = %.4f deg/s\n", i, m);
  }
  std::printf("[ gyro     ] max |bias error| = %.4f deg/s, NEES sum = %.1f (chi2_60 95%%: 40.5..83.3)\n",
              max_err, nees_sum);
  // NEES of the bias over the seeds: Σ eᵀ P_bb⁻¹ e ~ χ²(3·20); two-sided 95 % band.
  EXPECT_GE(nees_sum, 40.48);
  EXPECT_LE(nees_sum, 83.30);
}

TEST(GyroFilter, MagneticDisturbanceIsRejectedAndLeavesTheBiasUnharmed) {
  // A magnet doubles the field seen by the magnetometer for 5 s (t = 20 .. 25 s).
  const std::uint64_t seed = 4242;
  const TumbleRun clean = runTumble(seed, 3000);
  const TumbleRun dist = runTumble(seed, 3000, [](std::size_t k, Sample& s, const sim::TumbleData& d) {
    if (k >= 1000 && k < 1250) s.mag_uT += d.mag.D * d.mag_body_true[k];
  });
  EXPECT_GE(dist.counters.mag_rejected_norm + dist.counters.mag_rejected_gate, 245);
  EXPECT_LE(dist.counters.mag_applied, clean.counters.mag_applied - 245 + 5);
  const Vec3 e = dist.est.bias_dps - dist.truth_bias;
  EXPECT_LE(e.cwiseAbs().maxCoeff(), 0.05);
  // Losing 5 s of magnetometer moves the bias by much less than its standard deviation.
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(dist.est.bias_dps[i], clean.est.bias_dps[i], clean.est.bias_std_dps[i]) << i;
  }
}

TEST(GyroFilter, FieldRotatedWithoutChangingItsMagnitudeIsCaughtByTheInnovationGate) {
  // A disturbance the magnitude check cannot see: the field turned by 60° about the body x axis.
  const std::uint64_t seed = 4343;
  const TumbleRun clean = runTumble(seed, 3000);
  const TumbleRun dist = runTumble(seed, 3000, [](std::size_t k, Sample& s, const sim::TumbleData& d) {
    if (k >= 1000 && k < 1250) {
      const Vec3 v = Eigen::AngleAxisd(std::numbers::pi / 3, Vec3::UnitX()) * d.mag_body_true[k];
      s.mag_uT += d.mag.D * (v - d.mag_body_true[k]);
    }
  });
  EXPECT_GE(dist.counters.mag_rejected_gate, 200);
  const Vec3 e = dist.est.bias_dps - dist.truth_bias;
  EXPECT_LE(e.cwiseAbs().maxCoeff(), 0.05);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(dist.est.bias_dps[i], clean.est.bias_dps[i], clean.est.bias_std_dps[i]) << i;
  }
}

TEST(GyroFilter, NonFiniteSamplesAreRejectedCountedAndLeaveTheStateUntouched) {
  auto data = sim::simulateTumble(tumbleOptions(77, 600));
  ASSERT_TRUE(data.ok());
  const sim::TumbleData& d = data.value();
  GyroFilter f = makeFilter(labOptions(d.rate_hz), d);
  for (std::size_t k = 0; k < 500; ++k) (void)f.update(d.samples[k]);
  const GyroEstimate before = f.estimate();
  const GyroCovariance P_before = f.covariance();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int channel = 0; channel < 3; ++channel) {
    Sample s = d.samples[500];
    (channel == 0 ? s.gyro_dps : channel == 1 ? s.accel_g : s.mag_uT).y() = nan;
    const GyroStepReport r = f.update(s);
    EXPECT_EQ(r.predict, GyroUpdateStatus::rejected_nonfinite);
  }
  Sample inf = d.samples[500];
  inf.gyro_dps.x() = std::numeric_limits<double>::infinity();
  (void)f.update(inf);
  EXPECT_EQ(f.counters().rejected_nonfinite, 4);
  EXPECT_EQ(f.estimate().bias_dps, before.bias_dps);
  EXPECT_EQ(f.estimate().scale, before.scale);
  EXPECT_EQ(f.estimate().q_wb.coeffs(), before.q_wb.coeffs());
  EXPECT_EQ(f.covariance(), P_before);
  // The next good sample is processed normally.
  const GyroStepReport r = f.update(d.samples[500]);
  EXPECT_EQ(r.predict, GyroUpdateStatus::applied);
}

TEST(GyroFilter, RatesBeyondTheRangeAreRejectedWholeCountedAndLeaveTheStateBitIdentical) {
  // Issue 17: a rate of 1e160 deg/s made the attitude NaN (a state that cannot be saved); 1e10
  // turned it by a random angle. Such a sample is rejected before anything changes.
  auto data = sim::simulateTumble(tumbleOptions(79, 600));
  ASSERT_TRUE(data.ok());
  const sim::TumbleData& d = data.value();
  GyroFilter f = makeFilter(labOptions(d.rate_hz), d);
  for (std::size_t k = 0; k < 500; ++k) (void)f.update(d.samples[k]);
  ASSERT_TRUE(f.estimate().initialised);
  std::int64_t rejected = 0;
  for (const double v : {4000.5, 1e10, -1e80, 1e160, std::numeric_limits<double>::max()}) {
    const GyroFilterState a = f.saveState();
    Sample s = d.samples[500];
    s.gyro_dps = Vec3(0.5, v, -1.0);
    const GyroStepReport r = f.update(s);
    EXPECT_EQ(r.predict, GyroUpdateStatus::rejected_range) << v;
    EXPECT_EQ(r.accel, GyroUpdateStatus::rejected_range) << v;
    const GyroFilterState b = f.saveState();
    EXPECT_EQ(b.counters.rejected_range, a.counters.rejected_range + 1) << v;
    EXPECT_EQ(b.counters.samples, a.counters.samples + 1) << v;
    EXPECT_EQ(b.counters.predictions, a.counters.predictions);
    EXPECT_EQ(b.counters.accel_applied, a.counters.accel_applied);
    EXPECT_EQ(b.counters.rejected_numerical, a.counters.rejected_numerical);
    EXPECT_EQ(b.have_time, a.have_time);
    EXPECT_EQ(b.last_t_ns, a.last_t_ns);
    EXPECT_EQ(b.q_wb.coeffs(), a.q_wb.coeffs());
    EXPECT_EQ(b.bias_dps, a.bias_dps);
    EXPECT_EQ(b.scale, a.scale);
    EXPECT_EQ(b.R_a, a.R_a);
    EXPECT_EQ(b.R_m, a.R_m);
    EXPECT_EQ(b.P, a.P);
    EXPECT_EQ(b.P_xc, a.P_xc);
    EXPECT_EQ(b.dip_sum, a.dip_sum);
    EXPECT_EQ(b.dip_n, a.dip_n);
    ++rejected;
  }
  EXPECT_EQ(f.counters().rejected_range, rejected);
  EXPECT_EQ(f.counters().rejected_nonfinite, 0);
  // The next good sample is processed normally (over both intervals), and everything is finite.
  EXPECT_EQ(f.update(d.samples[500]).predict, GyroUpdateStatus::applied);
  for (std::size_t k = 501; k < d.samples.size(); ++k) (void)f.update(d.samples[k]);
  EXPECT_TRUE(f.covarianceIsPositiveDefinite());
  EXPECT_TRUE(f.estimate().bias_dps.allFinite());
  EXPECT_TRUE(f.estimate().q_wb.coeffs().allFinite());
}

TEST(GyroFilter, OneHugeRateAmongTheFirstSamplesLeavesTheBiasWithinItsStd) {
  // Issue 17 item 3: one 1e10 deg/s sample at samples 1..100 of the 60 s tumble moved the final
  // bias by 10–160 of its std (attitude resets and all); rejected, it moves it < 0.2 std.
  for (const std::uint64_t seed : {1001U, 1002U}) {
    const TumbleRun clean = runTumble(seed, 3000);
    for (const std::size_t at : {std::size_t{1}, std::size_t{4}, std::size_t{30}, std::size_t{100},
                                 std::size_t{1500}}) {
      const TumbleRun r = runTumble(seed, 3000, [at](std::size_t k, Sample& s, const sim::TumbleData&) {
        if (k == at) s.gyro_dps = Vec3(1e10, -3e9, 2e9);
      });
      EXPECT_EQ(r.counters.rejected_range, 1);
      for (int i = 0; i < 3; ++i) {
        EXPECT_NEAR(r.est.bias_dps[i], clean.est.bias_dps[i], clean.est.bias_std_dps[i])
            << "seed " << seed << ", 1e10 deg/s at sample " << at << ", axis " << i;
      }
    }
  }
}

TEST(GyroFilter, NonPositiveTimeStepIsRejectedAndCounted) {
  auto data = sim::simulateTumble(tumbleOptions(78, 200));
  ASSERT_TRUE(data.ok());
  const sim::TumbleData& d = data.value();
  GyroFilter f = makeFilter(labOptions(d.rate_hz), d);
  for (std::size_t k = 0; k < 100; ++k) (void)f.update(d.samples[k]);
  const Quat q_before = f.estimate().q_wb;
  Sample dup = d.samples[99];
  dup.present = static_cast<std::uint8_t>(static_cast<unsigned>(Channel::time) |
                                          static_cast<unsigned>(Channel::gyro));
  const GyroStepReport r = f.update(dup);
  EXPECT_EQ(r.predict, GyroUpdateStatus::rejected_dt);
  EXPECT_EQ(f.counters().rejected_dt, 1);
  EXPECT_EQ(f.estimate().q_wb.coeffs(), q_before.coeffs());
}

// --- Stillness -----------------------------------------------------------------------------------

TEST(GyroFilter, DuringStillnessTheBiasConvergesToWithinThreeSigmaOverRootN) {
  // Constant attitude, gyro = bias + white noise at 50 Hz for 60 s; calibrated accel and mag
  // with 1 % noise. The filter's bias must match the truth within 3σ/√N, N = still samples used.
  constexpr double kRate = 50.0;
  const double sigma = 0.1;
  const Vec3 up_b = Vec3(0.2, -0.3, 0.93).normalized();
  const Vec3 field_b = Vec3(0.7, 0.4, -0.2).normalized() * 48.0;
  GyroFilterOptions o = labOptions(kRate);
  o.accel_direction_std_rad = 0.01;
  o.mag_direction_std_rad = 0.01;
  o.stillness.accel_std_max_g = 0.02;
  EllipsoidCalibration mag_cal;
  mag_cal.radius = 48.0;
  for (std::uint64_t seed : {1U, 2U, 3U, 4U, 5U}) {
    auto made = GyroFilter::create(o, EllipsoidCalibration{}, mag_cal);
    ASSERT_TRUE(made.ok());
    GyroFilter f = std::move(made).value();
    Normal rnd(seed);
    const Vec3 bias = 2.0 * Vec3(rnd(), rnd(), rnd()).cwiseMin(1.0).cwiseMax(-1.0);
    const std::int64_t n = 3000;
    for (std::int64_t k = 0; k < n; ++k) {
      Sample s;
      s.t_ns = static_cast<std::int64_t>(std::llround(static_cast<double>(k) * 1e9 / kRate));
      s.gyro_dps = bias + rnd.vec(sigma);
      s.accel_g = up_b + rnd.vec(0.01);
      s.mag_uT = field_b + rnd.vec(0.48);
      s.present = static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::gyro) |
                  static_cast<std::uint8_t>(Channel::accel) | static_cast<std::uint8_t>(Channel::mag);
      (void)f.update(s);
    }
    ASSERT_TRUE(f.stillness().bias().has_value());
    const double used = static_cast<double>(f.stillness().bias()->samples);
    EXPECT_GE(used, 0.95 * static_cast<double>(n));
    EXPECT_EQ(f.counters().still_bias_applied, 1);
    EXPECT_GE(f.counters().zero_rate_applied, 2800);
    const GyroEstimate e = f.estimate();
    for (int i = 0; i < 3; ++i) {
      const double bound = 3.0 * sigma / std::sqrt(used);
      EXPECT_NEAR(e.bias_dps[i], bias[i], bound) << "seed " << seed << " axis " << i;
      // The reported σ is that of the mean of the N samples for a bias that random-walks with
      // the filter's w over the T seconds they span: √(σ²/N + w²·T/3) (within 10 %).
      const double w = o.bias_walk_dps_per_sqrt_s, t_s = used / kRate;
      const double expected = std::sqrt(sigma * sigma / used + w * w * t_s / 3.0);
      EXPECT_NEAR(e.bias_std_dps[i], expected, 0.1 * expected);
    }
    EXPECT_TRUE(f.covarianceIsPositiveDefinite());
  }
}

TEST(GyroFilter, TumbleThenStillnessConvergesToTheStillMean) {
  // 30 s of tumbling, then 60 s at the last attitude (raw accel/mag through the sensor truth).
  auto data = sim::simulateTumble(tumbleOptions(99, 1500));
  ASSERT_TRUE(data.ok());
  const sim::TumbleData& d = data.value();
  GyroFilterOptions o = labOptions(d.rate_hz);
  GyroFilter f = makeFilter(o, d);
  for (const Sample& s : d.samples) (void)f.update(s);
  const double sigma = d.gyro->noise_dps;
  Normal rnd(99);
  const Vec3 a_b = d.accel_body_true.back(), m_b = d.mag_body_true.back();
  const std::int64_t t0 = d.samples.back().t_ns;
  const std::int64_t n = 3000;
  for (std::int64_t k = 1; k <= n; ++k) {
    Sample s = d.samples.back();
    s.t_ns = t0 + static_cast<std::int64_t>(std::llround(static_cast<double>(k) * 1e9 / d.rate_hz));
    s.gyro_dps = d.gyro->bias_dps + rnd.vec(sigma);
    s.accel_g = d.accel.D * a_b + d.accel.b + rnd.vec(0.01);
    s.mag_uT = d.mag.D * m_b + d.mag.b + rnd.vec(0.4);
    (void)f.update(s);
  }
  ASSERT_TRUE(f.stillness().bias().has_value());
  const double used = static_cast<double>(f.stillness().bias()->samples);
  const GyroEstimate e = f.estimate();
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(e.bias_dps[i], d.gyro->bias_dps[i], 3.0 * sigma / std::sqrt(used)) << i;
  }
}

// --- Stability -----------------------------------------------------------------------------------

TEST(GyroFilter, CovarianceStaysSymmetricPositiveDefiniteOverOneHourAt100Hz) {
  // 360 000 samples of a continuous tumble (the 24-hour run is bench/study_stability.cpp).
  sim::TumbleOptions to = tumbleOptions(5150, 1, 100.0);
  auto gen = sim::TumbleGenerator::create(to);
  ASSERT_TRUE(gen.ok());
  sim::TumbleGenerator g = std::move(gen).value();
  auto made = GyroFilter::create(labOptions(100.0), idealCal(g.accel()), idealCal(g.mag()));
  ASSERT_TRUE(made.ok());
  GyroFilter f = std::move(made).value();
  const Vec3 truth = g.gyro()->bias_dps;
  int not_spd = 0;
  for (int k = 0; k < 360000; ++k) {
    (void)f.update(g.next().sample);
    if (k % 1000 == 999 && !f.covarianceIsPositiveDefinite()) ++not_spd;
  }
  EXPECT_EQ(not_spd, 0);
  EXPECT_TRUE(f.covariance().allFinite());
  EXPECT_EQ(f.counters().rejected_numerical, 0);
  const GyroEstimate e = f.estimate();
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(e.bias_dps[i], truth[i], std::max(4.0 * e.bias_std_dps[i], 0.01)) << i;
  }
}

}  // namespace
}  // namespace imucal
