// The online pipeline as `calibrate --method online` runs it (estimator/src/online_pipeline.cpp): accel and mag
// ellipsoids estimated online from the stream, the gyro filter started once they are calibrated
// and fed with those tumble calibrations (each frame rotated by an unobservable rotation
// relative to the gyro). Issue 3, Acceptance "Gyro".
#include <gtest/gtest.h>

#include <imucal/simulation/scenario.hpp>
#include <imucal/simulation/tumble.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <imucal/estimator/online_pipeline.hpp>

namespace imucal {
namespace {

struct PipelineRun {
  bool gyro_started = false;
  double gyro_start_s = 0.0;
  Vec3 bias_error_dps = Vec3::Zero();
  Vec3 bias_std_dps = Vec3::Zero();
  Mat3 P_bb = Mat3::Identity();
  bool spd = false;
};

/// seconds of the scenario's segments at 50 Hz through the pipeline; the truth of the gyro bias
/// at the last sample.
PipelineRun runPipeline(std::uint64_t seed, const std::vector<sim::Segment>& segments) {
  sim::ScenarioOptions so;
  so.base.seed = seed;
  so.base.rate_hz = 50.0;
  so.segments = segments;
  // Defaults: gyro bias U(±2) deg/s, scale 1 + U(±3 %), white noise 0.1 deg/s per sample,
  // accel and mag with the lab's distortions and 5 % noise.
  auto gen = sim::ScenarioGenerator::create(so);
  EXPECT_TRUE(gen.ok());
  sim::ScenarioGenerator g = std::move(gen).value();
  OnlineSettings settings;
  settings.accel_radius = g.accel().radius();
  settings.mag_radius = g.mag().radius();
  settings.rate_hz = 50.0;
  settings.gyro_noise_dps = g.gyro().noise_dps;
  const std::uint8_t channels = static_cast<std::uint8_t>(Channel::time) |
                                static_cast<std::uint8_t>(Channel::accel) |
                                static_cast<std::uint8_t>(Channel::gyro) |
                                static_cast<std::uint8_t>(Channel::mag);
  OnlinePipeline pipe(settings, channels);
  sim::ScenarioStep last;
  while (!g.done()) {
    last = g.next();
    pipe.update(last.sample);
  }
  PipelineRun r;
  const OnlineRun& run = pipe.run();
  if (!run.gyro) return r;
  r.gyro_started = true;
  r.gyro_start_s = static_cast<double>(run.gyro_start_sample) / 50.0;
  const GyroEstimate e = run.gyro->estimate();
  r.bias_error_dps = e.bias_dps - last.gyro_bias_dps;
  r.bias_std_dps = e.bias_std_dps;
  r.P_bb = run.gyro->covariance().block<3, 3>(3, 3);
  r.spd = run.gyro->covarianceIsPositiveDefinite();
  return r;
}

/// Quantile p of χ²(k), Wilson–Hilferty: k·(1 − 2/(9k) + z_p·√(2/(9k)))³ (within 0.1 of the exact
/// value for k >= 20 at these p). z_p: the standard normal quantile.
double chi2Quantile(double k, double z_p) {
  const double a = 2.0 / (9.0 * k);
  const double c = 1.0 - a + z_p * std::sqrt(a);
  return k * c * c * c;
}
constexpr double kZ975 = 1.959964;  // standard normal quantile at 97.5 %

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

TEST(OnlinePipeline, SixtySecondsOfTumblingGiveTheGyroBiasTo005DegPerSecondMedianOverTwentySeeds) {
  // Bias up to 2 deg/s, scale errors up to ±3 %, 0.1 deg/s noise at 50 Hz, 60 s of continuous
  // tumbling with no still period; accel and mag calibrated online from the same stream.
  constexpr int kSeeds = 20;
  std::vector<double> err[3];
  double nees_sum = 0.0;
  double start_sum = 0.0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const PipelineRun r = runPipeline(static_cast<std::uint64_t>(seed) + 3000,
                                      {sim::Segment::tumble(60.0)});
    ASSERT_TRUE(r.gyro_started) << "seed " << seed;
    EXPECT_TRUE(r.spd) << "seed " << seed;
    for (int i = 0; i < 3; ++i) err[i].push_back(std::abs(r.bias_error_dps[i]));
    nees_sum += r.bias_error_dps.dot(r.P_bb.llt().solve(r.bias_error_dps));
    start_sum += r.gyro_start_s;
  }
  for (int i = 0; i < 3; ++i) {
    const double m = median(err[i]);
    RecordProperty("median_abs_bias_error_dps_axis" + std::to_string(i), std::to_string(m));
    std::printf("[ pipeline ] axis %d: median |bias error| = %.4f deg/s\n", i, m);
    EXPECT_LE(m, 0.05) << "axis " << i;
  }
  std::printf("[ pipeline ] gyro filter started after %.1f s on average; NEES sum = %.1f "
              "(chi2_60 95%%: 40.5..83.3)\n", start_sum / kSeeds, nees_sum);
  RecordProperty("bias_nees_sum_60dof", std::to_string(nees_sum));
}

TEST(OnlinePipeline, GyroBiasStdIsHonestWithOnlineCalibrationsNeesInTheChiSquareBand) {
  // The reported bias covariance is honest when the filter is fed with calibrations estimated
  // online from the same stream: Σ eᵀ·P_bb⁻¹·e over the seeds ~ χ²(3·seeds), two-sided 95 %
  // band. Before the calibration errors were consider parameters and the dip a state, the
  // filter treated the calibrations and the learnt dip as exact: NEES ≈ 180 for 60 dof.
  constexpr int kSeeds = 20;
  double nees = 0.0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const PipelineRun r = runPipeline(static_cast<std::uint64_t>(seed) + 3000,
                                      {sim::Segment::tumble(60.0)});
    ASSERT_TRUE(r.gyro_started) << "seed " << seed;
    nees += r.bias_error_dps.dot(r.P_bb.llt().solve(r.bias_error_dps));
  }
  const double dof = 3.0 * kSeeds;
  const double lo = chi2Quantile(dof, -kZ975), hi = chi2Quantile(dof, kZ975);
  std::printf("[ pipeline ] bias NEES %.1f for %.0f dof, 95 %% band %.1f..%.1f\n", nees, dof, lo, hi);
  EXPECT_GE(nees, lo);
  EXPECT_LE(nees, hi);
}

TEST(OnlinePipeline, StillnessAfterTheTumbleConvergesToWithinThreeSigmaOverRootN) {
  // 60 s tumble, then 60 s still: the bias converges to the still mean within 3σ/√N.
  for (std::uint64_t seed : {11U, 12U, 13U}) {
    const PipelineRun r = runPipeline(seed, {sim::Segment::tumble(60.0), sim::Segment::still(60.0)});
    ASSERT_TRUE(r.gyro_started);
    EXPECT_TRUE(r.spd);
    // N: the still samples after the detector's window; σ = 0.1 deg/s.
    const double n_still = 0.95 * 60.0 * 50.0;
    for (int i = 0; i < 3; ++i) {
      EXPECT_LE(std::abs(r.bias_error_dps[i]), 3.0 * 0.1 / std::sqrt(n_still))
          << "seed " << seed << " axis " << i;
    }
  }
}

TEST(OnlinePipeline, UpdateReportsEachSolveAndRestartAndTheGyroStartOnce) {
  sim::ScenarioOptions so;
  so.base.seed = 21;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(60.0), sim::Segment::still(20.0), sim::Segment::tumble(30.0)};
  auto gen = sim::ScenarioGenerator::create(so);
  ASSERT_TRUE(gen.ok()) << gen.error();
  sim::ScenarioGenerator g = std::move(gen).value();
  OnlineSettings settings;
  settings.accel_radius = g.accel().radius();
  settings.mag_radius = g.mag().radius();
  ASSERT_FALSE(settings.validate().has_value());
  OnlinePipeline pipe(settings, 1 | 2 | 4 | 8);
  // What the estimators' own counters say changed, read before and after each update.
  const auto mark = [](const std::optional<OnlineEllipsoid>& e) {
    return std::pair{e->revision(), e->counters().restarts};
  };
  std::size_t accel_changes = 0, mag_changes = 0, starts = 0, handovers = 0, n = 0;
  std::int64_t start_index = -1;
  while (!g.done()) {
    const auto accel_before = mark(pipe.run().accel);
    const auto mag_before = mark(pipe.run().mag);
    const bool had_gyro = pipe.run().gyro.has_value();
    const PipelineChanges ch = pipe.update(g.next().sample);
    EXPECT_EQ(ch.changed(Sensor::accel), mark(pipe.run().accel) != accel_before) << "sample " << n;
    EXPECT_EQ(ch.changed(Sensor::mag), mark(pipe.run().mag) != mag_before) << "sample " << n;
    EXPECT_FALSE(ch.changed(Sensor::gyro));
    EXPECT_EQ(ch.gyro_started, !had_gyro && pipe.run().gyro.has_value()) << "sample " << n;
    if (ch.gyro_handover) {
      EXPECT_TRUE(pipe.run().gyro.has_value()) << "sample " << n;
    }
    accel_changes += ch.changed(Sensor::accel) ? 1 : 0;
    mag_changes += ch.changed(Sensor::mag) ? 1 : 0;
    handovers += ch.gyro_handover ? 1 : 0;
    if (ch.gyro_started) {
      ++starts;
      start_index = static_cast<std::int64_t>(n);
    }
    ++n;
  }
  EXPECT_EQ(starts, 1U);
  EXPECT_EQ(start_index, pipe.run().gyro_start_sample);
  // Each reported change is at least one of the counters behind revision() and restarts moving,
  // and one update moves at most those three: a solve, a drift refresh, a restart.
  for (const auto& [changes, e] : {std::pair{accel_changes, &*pipe.run().accel}, std::pair{mag_changes, &*pipe.run().mag}}) {
    const std::uint64_t moved = e->counters().solves + e->counters().drift_refreshes + e->counters().restarts;
    EXPECT_GT(changes, 0U);
    EXPECT_LE(changes, moved);
    EXPECT_GE(3 * changes, moved);
    EXPECT_LT(changes, n / 10);  // never on every sample
  }
  EXPECT_GT(handovers, 0U);
}

TEST(OnlinePipeline, SaysWhichEllipsoidRestartedOnTheSampleItRestartedOn) {
  // Issue 18: a hard-iron step (0.41 of the field, in one sample) after 120 s of tumbling restarts
  // the mag estimator; update() says so on that sample and only then, and never for the accel.
  sim::ScenarioOptions so;
  so.base.seed = 43;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(120.0), sim::Segment::tumble(30.0)};
  so.hard_iron_drift = sim::HardIronDrift{120.0, 0.02, Vec3(15.0, -10.0, 8.0)};
  auto gen = sim::ScenarioGenerator::create(so);
  ASSERT_TRUE(gen.ok()) << gen.error();
  sim::ScenarioGenerator g = std::move(gen).value();
  OnlineSettings settings;
  settings.accel_radius = g.accel().radius();
  settings.mag_radius = g.mag().radius();
  OnlinePipeline pipe(settings, 1 | 2 | 4 | 8);
  std::size_t restarts_seen = 0;
  std::int64_t first_t = -1;
  while (!g.done()) {
    const Sample s = g.next().sample;
    const std::uint64_t before = pipe.run().mag ? pipe.run().mag->counters().restarts : 0;
    const PipelineChanges ch = pipe.update(s);
    const bool moved = pipe.run().mag->counters().restarts != before;
    ASSERT_EQ(ch.restarted(Sensor::mag), moved) << "t = " << s.t_ns;
    EXPECT_FALSE(ch.restarted(Sensor::accel));
    EXPECT_FALSE(ch.restarted(Sensor::gyro));
    if (moved) {
      EXPECT_TRUE(ch.changed(Sensor::mag));
      ASSERT_TRUE(pipe.run().mag->lastRestart().has_value());
      EXPECT_EQ(pipe.run().mag->lastRestart()->t_ns, s.t_ns);
      if (first_t < 0) first_t = s.t_ns;
      ++restarts_seen;
    }
  }
  EXPECT_GE(restarts_seen, 1U);
  EXPECT_EQ(restarts_seen, pipe.run().mag->counters().restarts);
  EXPECT_GE(first_t, 120'000'000'000);
  EXPECT_EQ(pipe.run().accel->counters().restarts, 0U);
}

TEST(OnlinePipeline, HugeValuesInEveryChannelLeaveEveryEstimatorAsItWasAndAreCounted) {
  // Issue 17: 1e160 in a raw sample (1e80 before calibration) overflowed the ellipsoids' power
  // sums and made the state unloadable. Fed to the pipeline directly (no range check before it),
  // such a sample is rejected by each estimator and leaves it as it was, counted.
  sim::ScenarioOptions so;
  so.base.seed = 3001;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(60.0)};
  auto gen = sim::ScenarioGenerator::create(so);
  ASSERT_TRUE(gen.ok());
  sim::ScenarioGenerator g = std::move(gen).value();
  OnlineSettings settings;
  settings.accel_radius = g.accel().radius();
  settings.mag_radius = g.mag().radius();
  settings.gyro_noise_dps = g.gyro().noise_dps;
  const std::uint8_t channels = static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel) |
                                static_cast<std::uint8_t>(Channel::gyro) | static_cast<std::uint8_t>(Channel::mag);
  OnlinePipeline pipe(settings, channels);
  sim::ScenarioStep last;
  while (!g.done()) {
    last = g.next();
    (void)pipe.update(last.sample);
  }
  ASSERT_TRUE(pipe.run().gyro.has_value());
  Sample huge = last.sample;
  for (const double v : {1e80, 1e160}) {
    const OnlineEllipsoidState a0 = pipe.run().accel->saveState();
    const OnlineEllipsoidState m0 = pipe.run().mag->saveState();
    const GyroFilterState g0 = pipe.run().gyro->saveState();
    huge.t_ns += 20'000'000;
    huge.accel_g = Vec3(v, 0.0, -v);
    huge.mag_uT = Vec3(0.0, v, 1.0);
    huge.gyro_dps = Vec3(-v, 1.0, 0.0);
    const PipelineChanges ch = pipe.update(huge);
    EXPECT_FALSE(ch.changed(Sensor::accel) || ch.changed(Sensor::mag) || ch.gyro_handover);
    const OnlineEllipsoidState a1 = pipe.run().accel->saveState();
    const OnlineEllipsoidState m1 = pipe.run().mag->saveState();
    const GyroFilterState g1 = pipe.run().gyro->saveState();
    for (const auto* p : {&a0, &m0}) {
      const OnlineEllipsoidState& before = *p;
      const OnlineEllipsoidState& after = p == &a0 ? a1 : m1;
      EXPECT_EQ(after.moments, before.moments) << v;
      EXPECT_EQ(after.theta, before.theta) << v;
      EXPECT_EQ(after.estimate.covariance, before.estimate.covariance) << v;
      EXPECT_EQ(after.ring.size(), before.ring.size()) << v;
      EXPECT_EQ(after.ring_head, before.ring_head) << v;
      EXPECT_EQ(after.sum_recent, before.sum_recent) << v;
      EXPECT_EQ(after.last_t_ns, before.last_t_ns) << v;
      EXPECT_EQ(after.drift_g, before.drift_g) << v;
      EXPECT_EQ(after.counters.rejected_nonfinite, before.counters.rejected_nonfinite + 1) << v;
      EXPECT_EQ(after.counters.applied, before.counters.applied) << v;
    }
    EXPECT_EQ(g1.q_wb.coeffs(), g0.q_wb.coeffs());
    EXPECT_EQ(g1.bias_dps, g0.bias_dps);
    EXPECT_EQ(g1.P, g0.P);
    EXPECT_EQ(g1.last_t_ns, g0.last_t_ns);
    EXPECT_EQ(g1.counters.rejected_range, g0.counters.rejected_range + 1);
  }
  pipe.finish();
  EXPECT_TRUE(pipe.run().accel->estimate().cal.A.allFinite());
  EXPECT_TRUE(pipe.run().mag->estimate().covariance.allFinite());
  EXPECT_TRUE(pipe.run().gyro->covarianceIsPositiveDefinite());
}

/// Issue 18 item 4's tumble (bench/study_online_gyro.cpp): 60 s smooth at 50 Hz, accel and mag
/// noise 5 %, gyro bias U(±1) deg/s, scale 1 ± 3 %, white noise 0.01 deg/s/√Hz.
sim::TumbleData issue18Tumble(std::uint64_t seed) {
  sim::TumbleOptions o;
  o.samples = 3000;
  o.seed = seed;
  o.path = sim::Path::smooth;
  o.rate_hz = 50.0;
  o.noise_fraction = 0.05;
  o.gyro_bias_max_dps = 1.0;
  o.gyro_scale_error_max = 0.03;
  o.gyro_noise_dps = 0.01 * std::sqrt(50.0);
  auto d = sim::simulateTumble(o);
  EXPECT_TRUE(d.ok()) << d.error();
  return std::move(d).value();
}

OnlinePipeline pipelineFor(const sim::TumbleData& d, double replay_s) {
  OnlineSettings settings;  // gyro_noise_dps left at its default, as calibrate runs it
  settings.accel_radius = d.accel.radius();
  settings.mag_radius = d.mag.radius();
  settings.rate_hz = 50.0;
  settings.gyro_replay_s = replay_s;
  return OnlinePipeline(settings, 1 | 2 | 4 | 8);
}

TEST(OnlinePipeline, GyroBiasWhileMovingHasAnAcceptedEstimateOnEveryHeldOutSeedWithinTheIssue18Bounds) {
  // Issue 18 item 4 on 24 seeds not used to develop the change. The study
  // (bench/study_online_gyro.cpp, five blocks of 60 seeds) reports a bias std of 0.020–0.022
  // deg/s RMS per axis (at most 0.037 on any seed), errors of the same RMS, NEES in band.
  // Asserted: on every seed the estimate passes the GyroGate (bias std <= 0.05 deg/s) and each
  // |error| <= min(0.1 deg/s, 4·its reported std); per axis over the seeds the median |error|
  // <= 0.03 deg/s (the issue's figures) and the RMS reported std <= 0.025 deg/s (the studies' 0.021
  // plus ~2.5 standard errors of a 24-seed RMS; an honest std this size keeps the issue's worst
  // of 0.1 deg/s beyond 4σ); Σ eᵀP_bb⁻¹e over the seeds in its two-sided 99 % χ² band. Before
  // the pipeline replayed the samples held since the start (the filter began when accel and mag
  // were calibrated, 19.4 s in on average here), seed 7019 missed the gate (std 0.053) and the
  // RMS std was 0.030–0.032 deg/s.
  constexpr int kSeeds = 24;
  std::vector<double> err[3];
  Vec3 var_sum = Vec3::Zero();
  double nees = 0.0;
  for (int k = 0; k < kSeeds; ++k) {
    const std::uint64_t seed = 7001 + static_cast<std::uint64_t>(k);
    const sim::TumbleData d = issue18Tumble(seed);
    OnlinePipeline pipe = pipelineFor(d, OnlineSettings{}.gyro_replay_s);
    for (const Sample& s : d.samples) (void)pipe.update(s);
    ASSERT_TRUE(pipe.run().gyro.has_value()) << "seed " << seed;
    const GyroEstimate e = pipe.run().gyro->estimate();
    const GyroVerdict v = gyroVerdict(e, GyroGate{});
    EXPECT_EQ(v.state, OnlineState::calibrated) << "seed " << seed << ": " << v.reason;
    const Vec3 error = e.bias_dps - d.gyro->bias_dps;
    const Mat3 P = pipe.run().gyro->covariance().block<3, 3>(3, 3);
    for (int i = 0; i < 3; ++i) {
      err[i].push_back(std::abs(error[i]));
      EXPECT_LE(std::abs(error[i]), std::min(0.1, 4.0 * e.bias_std_dps[i]))
          << "seed " << seed << " axis " << i << " std " << e.bias_std_dps[i];
    }
    var_sum += P.diagonal();
    nees += error.dot(P.llt().solve(error));
  }
  for (int i = 0; i < 3; ++i) {
    const double m = median(err[i]);
    const double rms_std = std::sqrt(var_sum[i] / kSeeds);
    std::printf("[ pipeline ] issue 18 tumbles, axis %d: median |bias error| %.4f deg/s, worst %.4f, "
                "RMS std %.4f\n", i, m, *std::max_element(err[i].begin(), err[i].end()), rms_std);
    EXPECT_LE(m, 0.03) << "axis " << i;
    EXPECT_LE(rms_std, 0.025) << "axis " << i;
  }
  constexpr double kZ995 = 2.575829;
  const double dof = 3.0 * kSeeds;
  const double lo = chi2Quantile(dof, -kZ995), hi = chi2Quantile(dof, kZ995);
  std::printf("[ pipeline ] issue 18 tumbles: bias NEES %.1f for %.0f dof, 99 %% band %.1f..%.1f\n", nees, dof, lo, hi);
  EXPECT_GE(nees, lo);
  EXPECT_LE(nees, hi);
}

TEST(OnlinePipeline, GyroFilterRunsOverTheHeldSamplesOldestFirstAndTheBufferIsBounded) {
  // The filter is given the last min(start, gyro_replay_s·rate) samples before its start, in
  // time order (a sample out of order would be rejected_dt), then every later one.
  const sim::TumbleData d = issue18Tumble(7101);
  for (const double replay_s : {0.0, 3.0, 60.0}) {
    OnlinePipeline pipe = pipelineFor(d, replay_s);
    for (const Sample& s : d.samples) (void)pipe.update(s);
    ASSERT_TRUE(pipe.run().gyro.has_value());
    const std::int64_t start = pipe.run().gyro_start_sample;
    const auto n = static_cast<std::int64_t>(d.samples.size());
    ASSERT_GT(start, 150);  // the ellipsoids take longer than 3 s
    const std::int64_t held = std::min<std::int64_t>(start, std::llround(replay_s * 50.0));
    const GyroFilterCounters& c = pipe.run().gyro->counters();
    EXPECT_EQ(c.samples, held + (n - start)) << "replay " << replay_s;
    EXPECT_EQ(c.rejected_dt, 0) << "replay " << replay_s;
    EXPECT_EQ(c.predictions, held + (n - start) - 1) << "replay " << replay_s;  // the first sets the clock
  }
}

TEST(OnlinePipeline, NonFiniteSamplesBeforeTheGyroStartAreNotHeldAndChangeNothing) {
  // Every estimator rejects a sample with a NaN whole or by channel and stays as it was; the held
  // buffer leaves such samples out, so the filter counts only those it saw live, and its estimate
  // is the clean run's exactly.
  const sim::TumbleData d = issue18Tumble(7102);
  OnlinePipeline clean = pipelineFor(d, 60.0);
  OnlinePipeline dirty = pipelineFor(d, 60.0);
  std::int64_t spoilt_live = 0;
  for (std::size_t i = 0; i < d.samples.size(); ++i) {
    (void)clean.update(d.samples[i]);
    if (i % 53 == 7) {
      Sample x = d.samples[i];
      x.t_ns += 1;  // between two good samples
      x.accel_g(2) = std::nan("");
      x.gyro_dps(1) = std::nan("");
      x.mag_uT(0) = std::numeric_limits<double>::infinity();
      if (dirty.run().gyro) ++spoilt_live;
      (void)dirty.update(x);
    }
    (void)dirty.update(d.samples[i]);
  }
  ASSERT_TRUE(clean.run().gyro && dirty.run().gyro);
  EXPECT_GT(dirty.run().gyro_start_sample, 0);
  EXPECT_EQ(dirty.run().gyro->counters().rejected_nonfinite, spoilt_live);
  EXPECT_EQ(dirty.run().gyro->estimate().bias_dps, clean.run().gyro->estimate().bias_dps);
  EXPECT_EQ(dirty.run().gyro->covariance(), clean.run().gyro->covariance());
}

TEST(OnlineSettings, ValidateNamesTheSettingThatCannotRun) {
  EXPECT_FALSE(OnlineSettings{}.validate().has_value());
  const auto why = [](void (*change)(OnlineSettings&)) {
    OnlineSettings s;
    change(s);
    return s.validate().value_or("");
  };
  EXPECT_NE(why([](OnlineSettings& s) { s.accel_radius = 0.0; }).find("accel_radius"), std::string::npos);
  EXPECT_NE(why([](OnlineSettings& s) { s.mag_radius = std::nan(""); }).find("mag_radius"), std::string::npos);
  EXPECT_NE(why([](OnlineSettings& s) { s.rate_hz = -50.0; }).find("rate_hz"), std::string::npos);
  EXPECT_NE(why([](OnlineSettings& s) { s.gyro_noise_dps = 0.0; }).find("gyro_noise_dps"), std::string::npos);
  EXPECT_NE(why([](OnlineSettings& s) { s.forgetting_time_s = -1.0; }).find("forgetting_time_s"), std::string::npos);
  EXPECT_NE(why([](OnlineSettings& s) { s.mag_bias_walk = -1e-3; }).find("mag_bias_walk"), std::string::npos);
  EXPECT_NE(why([](OnlineSettings& s) { s.gyro_replay_s = -1.0; }).find("gyro_replay_s"), std::string::npos);
}

}  // namespace
}  // namespace imucal
