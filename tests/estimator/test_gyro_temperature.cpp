// The gyro bias over temperature (estimator/include/imucal/estimator/gyro_temperature.hpp): the
// recursive least squares against its batch solution, gating and restore, the decorrelation of
// successive filter estimates, and issue 18's acceptance on a shorter temperature ramp through
// the whole online pipeline.
#include <gtest/gtest.h>

#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/gyro_temperature.hpp>
#include <imucal/estimator/online_pipeline.hpp>
#include <imucal/simulation/scenario.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <random>
#include <vector>

namespace imucal {
namespace {

constexpr std::int64_t kSecond = 1'000'000'000;

GyroTemperature makeModel(GyroTemperatureOptions o = {}) {
  auto m = GyroTemperature::create(o);
  EXPECT_TRUE(m.ok());
  return std::move(m).value();
}

TEST(GyroTemperature, RecursiveFitEqualsTheBatchWeightedLeastSquares) {
  // No walk: the recursion must give the batch solution of the prior plus every measurement.
  GyroTemperatureOptions o;
  o.bias_walk_dps_per_sqrt_s = 0.0;
  GyroTemperature m = makeModel(o);
  std::mt19937_64 rng(18);
  std::normal_distribution<double> n01(0.0, 1.0);
  const Vec3 b0(0.5, -0.3, 1.2), b1(0.02, -0.01, 0.035);
  const double t0 = 21.0;
  Mat6 info = Mat6::Zero();
  info.topLeftCorner<3, 3>().diagonal().setConstant(1.0 / (o.initial_bias_std_dps * o.initial_bias_std_dps));
  info.bottomRightCorner<3, 3>().diagonal().setConstant(
      1.0 / (o.initial_slope_std_dps_per_c * o.initial_slope_std_dps_per_c));
  Vec6 eta = Vec6::Zero();
  for (int k = 0; k < 40; ++k) {
    const double T = k == 0 ? t0 : t0 + 15.0 * n01(rng) / 3.0;
    const double sd = 0.01 * (1 + k % 3);
    Vec3 z;
    for (int i = 0; i < 3; ++i) z(i) = b0(i) + b1(i) * (T - t0) + sd * n01(rng);
    const Mat3 R = Mat3::Identity() * sd * sd;
    ASSERT_EQ(m.update(T, z, R, k * kSecond, T), GyroTemperatureStatus::applied) << k;
    Eigen::Matrix<double, 3, 6> H;
    H << Mat3::Identity(), (T - t0) * Mat3::Identity();
    info += H.transpose() * R.inverse() * H;
    eta += H.transpose() * R.inverse() * z;
  }
  const Vec6 batch = info.ldlt().solve(eta);
  const Mat6 cov = info.inverse();
  const GyroTemperatureEstimate e = m.estimate();
  EXPECT_TRUE(e.referenced);
  EXPECT_DOUBLE_EQ(e.ref_c, t0);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(e.bias_dps(i), batch(i), 1e-10);
    EXPECT_NEAR(e.slope_dps_per_c(i), batch(i + 3), 1e-11);
    EXPECT_NEAR(e.slope_std_dps_per_c(i), std::sqrt(cov(i + 3, i + 3)), 1e-9);
    // And the truth within 4σ.
    EXPECT_NEAR(e.slope_dps_per_c(i), b1(i), 4.0 * e.slope_std_dps_per_c(i));
  }
  EXPECT_LT((m.covariance() - cov).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(m.counters().applied, 40);
}

TEST(GyroTemperature, RejectedMeasurementsAreCountedAndLeaveTheStateUntouched) {
  GyroTemperature m = makeModel();
  const Mat3 R = Mat3::Identity() * 1e-4;
  ASSERT_EQ(m.update(25.0, Vec3(0.1, 0.2, 0.3), R, 0, 25.0), GyroTemperatureStatus::applied);
  ASSERT_EQ(m.update(30.0, Vec3(0.2, 0.3, 0.4), R, kSecond, 30.0), GyroTemperatureStatus::applied);
  const GyroTemperatureState before = m.saveState();
  const double nan = std::nan("");
  EXPECT_EQ(m.update(nan, Vec3::Zero(), R, 2 * kSecond, 30.0), GyroTemperatureStatus::rejected_nonfinite);
  EXPECT_EQ(m.update(30.0, Vec3(nan, 0, 0), R, 2 * kSecond, 30.0), GyroTemperatureStatus::rejected_nonfinite);
  EXPECT_EQ(m.update(30.0, Vec3::Zero(), -R, 2 * kSecond, 30.0), GyroTemperatureStatus::rejected_nonfinite);
  // 10 deg/s off at a covered temperature: far beyond the gate.
  EXPECT_EQ(m.update(30.0, Vec3(10.2, 0.3, 0.4), R, 2 * kSecond, 30.0), GyroTemperatureStatus::rejected_gate);
  const GyroTemperatureState after = m.saveState();
  EXPECT_EQ(after.x, before.x);
  EXPECT_EQ(after.P, before.P);
  EXPECT_EQ(after.offset_dps, before.offset_dps);
  EXPECT_EQ(after.last_t_ns, before.last_t_ns);
  EXPECT_EQ(m.counters().rejected_nonfinite, 3);
  EXPECT_EQ(m.counters().rejected_gate, 1);
  EXPECT_EQ(m.counters().applied, 2);
}

TEST(GyroTemperature, PreCorrectionIsContinuousAtTheCurrentTemperature) {
  GyroTemperature m = makeModel();
  const Mat3 R = Mat3::Identity() * 1e-6;
  ASSERT_EQ(m.update(20.0, Vec3(1, 1, 1), R, 0, 20.0), GyroTemperatureStatus::applied);
  const Vec3 before = m.correction(27.0);
  ASSERT_EQ(m.update(30.0, Vec3(1.2, 0.9, 1.1), R, kSecond, 27.0), GyroTemperatureStatus::applied);
  // The slope moved, but c(27 °C) did not.
  EXPECT_GT(m.estimate().slope_dps_per_c.cwiseAbs().minCoeff(), 0.005);
  EXPECT_LT((m.correction(27.0) - before).cwiseAbs().maxCoeff(), 1e-12);
  // c(T) − c(T') = b1·(T − T').
  EXPECT_LT((m.correction(31.0) - m.correction(27.0) - 4.0 * m.estimate().slope_dps_per_c).norm(), 1e-12);
}

TEST(GyroTemperature, RestoreResumesAndRefusesABrokenState) {
  GyroTemperature m = makeModel();
  ASSERT_EQ(m.update(25.0, Vec3(0.1, 0.2, 0.3), Mat3::Identity() * 1e-4, 0, 25.0), GyroTemperatureStatus::applied);
  GyroTemperatureState s = m.saveState();
  auto r = GyroTemperature::restore(s);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->saveState().x, s.x);
  EXPECT_EQ(r->saveState().P, s.P);
  EXPECT_EQ(r->counters(), s.counters);
  s.P(0, 1) = 1.0;  // not symmetric
  EXPECT_FALSE(GyroTemperature::restore(s).ok());
  s = m.saveState();
  s.P(4, 4) = -1.0;
  EXPECT_FALSE(GyroTemperature::restore(s).ok());
  s = m.saveState();
  s.x(2) = std::nan("");
  EXPECT_FALSE(GyroTemperature::restore(s).ok());
}

TEST(GyroTemperature, NewInformationUndoesTheFiltersMemory) {
  // A static bias, a prior and two batches of direct measurements: the second posterior minus
  // the first must give exactly the second batch's mean and covariance.
  const Vec3 prior_b(0.0, 0.0, 0.0);
  const Mat3 prior_P = Mat3::Identity() * 9.0;
  Mat3 A;
  A << 2e-4, 5e-5, 0, 5e-5, 1e-4, 0, 0, 0, 3e-4;  // covariance of batch 1's mean
  Mat3 B = 0.5 * A;                                  // of batch 2's mean
  const Vec3 z1(0.3, -0.2, 0.1), z2(0.35, -0.18, 0.12);
  const auto fuse = [](const Vec3& b, const Mat3& P, const Vec3& z, const Mat3& R) {
    const Mat3 info = P.inverse() + R.inverse();
    const Mat3 Pn = info.inverse();
    return std::pair<Vec3, Mat3>(Pn * (P.inverse() * b + R.inverse() * z), Pn);
  };
  const auto [b1, P1] = fuse(prior_b, prior_P, z1, A);
  const auto [b2, P2] = fuse(b1, P1, z2, B);
  const auto m = newInformation(b1, P1, b2, P2, 0.0, 0.05);
  ASSERT_TRUE(m.has_value());
  EXPECT_LT((m->z_dps - z2).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((m->R - B).cwiseAbs().maxCoeff(), 1e-12);
  // The same estimate twice holds no new information.
  EXPECT_FALSE(newInformation(b1, P1, b1, P1, 0.0, 0.05).has_value());
  // Nor does a second estimate less certain than the first (a restart of the filter).
  EXPECT_FALSE(newInformation(b1, P1, b2, 4.0 * P1, 0.0, 0.05).has_value());
}

std::string text(const Vec3& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%.4f %.4f %.4f)", v(0), v(1), v(2));
  return buf;
}

struct RampRun {
  Vec3 worst_error_dps = Vec3::Zero();  ///< max over the ramp's temperatures of |b̂(T) − β(T)|
  Calibration cal;
  GyroTemperatureCounters counters;
  GyroTemperatureEstimate model;
  bool gyro = false;
};

/// temperatureRampScenario(ramp_s) through the pipeline; the published gyro calibration at the
/// end against the true bias over 20–40 °C.
RampRun rampRun(double ramp_s, bool model, std::uint64_t seed, bool still = true) {
  sim::ScenarioOptions so = sim::temperatureRampScenario(ramp_s);
  so.base.seed = seed;
  if (!still) so.segments = {sim::Segment::tumble(90.0)};
  auto gen = sim::ScenarioGenerator::create(so);
  EXPECT_TRUE(gen.ok());
  sim::ScenarioGenerator g = std::move(gen).value();
  OnlineSettings settings;
  settings.accel_radius = g.accel().radius();
  settings.mag_radius = g.mag().radius();
  settings.rate_hz = g.rateHz();
  settings.gyro_noise_dps = g.gyro().noise_dps;
  settings.gyro_temperature = model;
  OnlinePipeline pipe(settings, 0);
  while (!g.done()) (void)pipe.update(g.next().sample);
  RampRun r;
  const OnlineRun& run = pipe.run();
  if (!run.gyro) return r;
  r.gyro = true;
  const GyroTemperature* t = run.gyro_temp ? &*run.gyro_temp : nullptr;
  r.cal = calibrationOf(run.gyro->estimate(), t);
  if (t != nullptr) {
    r.counters = t->counters();
    r.model = t->estimate();
  }
  for (double T = 20.0; T <= 40.0 + 1e-9; T += 0.5) {
    const Vec3 truth = g.gyro().bias_dps + so.gyro.bias_tempco_dps_per_c * (T - so.gyro.temp_ref_c);
    r.worst_error_dps = r.worst_error_dps.cwiseMax((gyroBiasAt(r.cal, T) - truth).cwiseAbs());
  }
  return r;
}

// Issue 18, item 5, on a 10-minute ramp of 20 °C (the full 30-minute case: docs/gyro.md): after
// the ramp the bias of the corrected rate is within 0.01 deg/s at every temperature of the ramp;
// without the model (the filter's random-walk bias alone) it is off by at least 0.2 deg/s
// somewhere. Fails without the temperature model (the second half of the test is that run).
TEST(GyroTemperature, RampAcceptanceShort) {
  for (std::uint64_t seed : {3U, 4U}) {
    const RampRun with = rampRun(600.0, true, seed);
    ASSERT_TRUE(with.gyro);
    EXPECT_LE(with.worst_error_dps.maxCoeff(), 0.01)
        << "seed " << seed << ": worst " << with.worst_error_dps.transpose() << " slope "
        << with.model.slope_dps_per_c.transpose() << " ± " << with.model.slope_std_dps_per_c.transpose()
        << "; still pairs " << with.counters.still_pairs << ", filter pairs " << with.counters.filter_pairs
        << ", uninformative " << with.counters.filter_uninformative << ", gated " << with.counters.rejected_gate;
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(with.cal.gyro_temp_slope_dps_per_c(i), 0.02, 4.0 * with.cal.gyro_temp_slope_std_dps_per_c(i));
    }
    EXPECT_GT(with.counters.still_pairs, 10);
    const RampRun without = rampRun(600.0, false, seed);
    ASSERT_TRUE(without.gyro);
    std::printf("seed %llu: worst bias error with the model %s deg/s, without %s deg/s\n",
                static_cast<unsigned long long>(seed), text(with.worst_error_dps).c_str(),
                text(without.worst_error_dps).c_str());
    EXPECT_GE(without.worst_error_dps.maxCoeff(), 0.2) << "seed " << seed;
    EXPECT_EQ(without.cal.gyro_temp_slope_dps_per_c, Vec3::Zero());
  }
}

// The full case of issue 18 (a 30-minute ramp of 20 °C, 10 seeds): the measurement in
// docs/gyro.md. About 10 s; run with --gtest_also_run_disabled_tests.
TEST(GyroTemperature, DISABLED_RampAcceptanceFull) {
  double worst_with = 0.0, best_without = 1e9;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const RampRun with = rampRun(1800.0, true, seed);
    const RampRun without = rampRun(1800.0, false, seed);
    ASSERT_TRUE(with.gyro && without.gyro);
    std::printf("seed %2llu: with %s, without %s deg/s; slope %s ± %s deg/s/°C; pairs still %lld filter %lld "
                "(uninformative %lld) gated %lld\n",
                static_cast<unsigned long long>(seed), text(with.worst_error_dps).c_str(),
                text(without.worst_error_dps).c_str(), text(with.model.slope_dps_per_c).c_str(),
                text(with.model.slope_std_dps_per_c).c_str(), static_cast<long long>(with.counters.still_pairs),
                static_cast<long long>(with.counters.filter_pairs),
                static_cast<long long>(with.counters.filter_uninformative),
                static_cast<long long>(with.counters.rejected_gate));
    worst_with = std::max(worst_with, with.worst_error_dps.maxCoeff());
    best_without = std::min(best_without, without.worst_error_dps.maxCoeff());
  }
  std::printf("worst with the model %.4f deg/s; smallest worst without %.4f deg/s\n", worst_with, best_without);
  EXPECT_LE(worst_with, 0.01);
  EXPECT_GE(best_without, 0.2);
}

// The moving filter's pairs alone: the ramp case tumbling all the time (no still period). A
// measurement for docs/gyro.md; run with --gtest_also_run_disabled_tests.
TEST(GyroTemperature, DISABLED_RampMovingOnly) {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const RampRun with = rampRun(1800.0, true, seed, false);
    const RampRun without = rampRun(1800.0, false, seed, false);
    ASSERT_TRUE(with.gyro && without.gyro);
    std::printf("seed %llu: with %s, without %s deg/s; slope %s ± %s; pairs filter %lld (uninformative %lld) "
                "gated %lld\n",
                static_cast<unsigned long long>(seed), text(with.worst_error_dps).c_str(),
                text(without.worst_error_dps).c_str(), text(with.model.slope_dps_per_c).c_str(),
                text(with.model.slope_std_dps_per_c).c_str(), static_cast<long long>(with.counters.filter_pairs),
                static_cast<long long>(with.counters.filter_uninformative),
                static_cast<long long>(with.counters.rejected_gate));
  }
}

}  // namespace
}  // namespace imucal
