// The scenario generator (scenario.hpp): segments, effects and their per-sample truth.
#include <imucal/simulation/scenario.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <numbers>
#include <vector>

#include <imucal/estimator/units.hpp>

#include "eigen_near.hpp"
#include "statistics_helpers.hpp"

#include "allocation_counter.hpp"  // one file of this binary

namespace imucal::sim {
namespace {

constexpr double kZ = 3.29;  // two-sided 99.9 % normal quantile for the chi-square bands

ScenarioGenerator make(const ScenarioOptions& o) {
  auto r = ScenarioGenerator::create(o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
  return std::move(r).value();
}

/// A scenario without noise or quantisation, with a fixed gyro truth, so that the model can be
/// checked to rounding error.
ScenarioOptions noiseFree(std::vector<Segment> segments) {
  ScenarioOptions o;
  o.base.noise_fraction = 0.0;
  o.base.quantise = false;
  GyroTruth g;
  g.bias_dps = Vec3(1.2, -0.7, 0.4);
  g.scale = Vec3(1.02, 0.985, 1.01);
  g.noise_dps = 0.0;
  o.base.gyro_truth = g;
  o.segments = std::move(segments);
  return o;
}

Quat expQ(const Vec3& theta_rad) {
  const double a = theta_rad.norm();
  if (a == 0.0) return Quat::Identity();
  return Quat(Eigen::AngleAxisd(a, theta_rad / a));
}

// --- options ------------------------------------------------------------------------------------

TEST(ScenarioOptions, DefaultServiceScenarioHasTheDocumentedTimeline) {
  const ScenarioOptions o = defaultServiceScenario();
  ASSERT_FALSE(o.validate().has_value()) << *o.validate();
  EXPECT_DOUBLE_EQ(o.base.rate_hz, 50.0);
  EXPECT_TRUE(o.repeat);
  ASSERT_EQ(o.segments.size(), 5U);
  const SegmentKind kinds[] = {SegmentKind::tumble, SegmentKind::still, SegmentKind::tumble,
                               SegmentKind::still, SegmentKind::tumble};
  const double durations[] = {60, 20, 60, 30, 600};
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(o.segments[i].kind, kinds[i]) << "segment " << i;
    EXPECT_DOUBLE_EQ(o.segments[i].duration_s, durations[i]) << "segment " << i;
  }
  const double field = o.base.field_world_uT.norm();
  ASSERT_EQ(o.disturbances.size(), 1U);
  EXPECT_DOUBLE_EQ(o.disturbances[0].t0_s, 107.5);  // the middle of the 80–140 s tumble
  EXPECT_DOUBLE_EQ(o.disturbances[0].duration_s, 5.0);
  EXPECT_DOUBLE_EQ(o.disturbances[0].factor, 2.0);
  ASSERT_TRUE(o.hard_iron_drift.has_value());
  EXPECT_DOUBLE_EQ(o.hard_iron_drift->t0_s, 170.0);
  EXPECT_DOUBLE_EQ(o.hard_iron_drift->duration_s, 600.0);
  EXPECT_NEAR(o.hard_iron_drift->delta_uT.norm(), 0.2 * field, 1e-12 * field);
  EXPECT_GT(o.gyro.bias_rrw_dps_per_sqrt_s, 0.0);
  ASSERT_TRUE(o.temperature.has_value());

  const ScenarioGenerator g = make(o);
  EXPECT_EQ(g.cycleSamples(), 770U * 50U);
  EXPECT_FALSE(g.totalSamples().has_value());  // endless
  EXPECT_FALSE(g.done());
  // The default gyro has bias and scale errors (the drawn truth of TumbleOptions).
  EXPECT_GT(g.gyro().bias_dps.norm(), 0.0);
  EXPECT_GT((g.gyro().scale - Vec3::Ones()).norm(), 0.0);
}

TEST(ScenarioOptions, DefaultServiceScenarioEventsHappenAtTheDocumentedTimesEveryCycle) {
  ScenarioGenerator g = make(defaultServiceScenario());
  const double field = g.mag().v_world.norm();
  const Vec3 b0 = g.mag().b;
  std::size_t disturbed = 0;
  std::size_t still = 0;
  // The drift ends with the cycle (170 + 600 = 770 s): it reaches Δ at the first sample of
  // cycle 1 and is back at b at the first sample of cycle 2.
  for (std::size_t k = 0; k <= 2U * 38500U; ++k) {
    const ScenarioStep st = g.next();
    if (k == 38500U) {
      EXPECT_NEAR((st.mag_bias_uT - b0).norm(), 0.2 * field, 1e-12 * field);
    }
    if (k == 2U * 38500U) {
      EXPECT_MATRIX_NEAR(st.mag_bias_uT, b0, 1e-12 * field);
      break;
    }
    const double tau = static_cast<double>(k % 38500U) / 50.0;  // cycle clock [s]
    const bool in_still = (tau >= 60.0 && tau < 80.0) || (tau >= 140.0 && tau < 170.0);
    ASSERT_EQ(st.still, in_still) << "t = " << tau << " s in cycle " << st.cycle;
    ASSERT_EQ(st.disturbed, tau >= 107.5 && tau < 112.5) << "t = " << tau << " s";
    if (st.disturbed) {
      EXPECT_NEAR(st.mag_disturbance_body_uT.norm(), 2.0 * field, 1e-12 * field);
    }
    ASSERT_TRUE(st.sample.has(Channel::temp));
    disturbed += st.disturbed ? 1U : 0U;
    still += st.still ? 1U : 0U;
  }
  EXPECT_EQ(disturbed, 2U * 250U);
  EXPECT_EQ(still, 2U * 50U * 50U);
}

TEST(ScenarioOptions, InvalidOptionsAreRejectedWithTheReason) {
  ScenarioOptions o;
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("segments"), std::string::npos);

  o.segments = {Segment::tumble(10.0), Segment::still(0.001)};  // < one sample at 50 Hz
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("shorter than one sample"), std::string::npos);

  o.segments = {Segment::rotate(1, 180.0, 30.0, 5.0)};  // needs 6 s
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("exceeds duration_s"), std::string::npos);

  o.segments = {Segment::rotate(3, 90.0, 30.0, 5.0)};
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("axis"), std::string::npos);

  o.segments = {Segment::tumble(10.0)};
  o.repeat = true;
  MagDisturbance d;
  d.t0_s = 8.0;
  d.duration_s = 5.0;
  o.disturbances = {d};
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("within the cycle"), std::string::npos);
  o.repeat = false;  // without repeat the window may outlast the schedule
  EXPECT_FALSE(o.validate().has_value());

  o.gyro.bias_rrw_dps_per_sqrt_s = -1.0;
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("bias_rrw"), std::string::npos);

  o = {};
  o.segments = {Segment::tumble(10.0)};
  o.base.rate_hz = 0.0;
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("base: rate_hz"), std::string::npos);
  EXPECT_FALSE(ScenarioGenerator::create(o).ok());
}

// --- segments -----------------------------------------------------------------------------------

TEST(ScenarioSegments, SegmentsHaveTheirStatedDurationsAndSampleCounts) {
  ScenarioOptions o;
  o.base.rate_hz = 100.0;
  o.segments = {Segment::tumble(1.004), Segment::still(2.5), Segment::rotate(2, 90.0, 45.0, 3.0),
                Segment::tumble(0.333)};
  ScenarioGenerator g = make(o);
  // Boundaries at round(100·cumulative time) = round(0, 100.4, 350.4, 650.4, 683.7).
  const std::size_t first[] = {0, 100, 350, 650};
  const std::size_t count[] = {100, 250, 300, 34};
  ASSERT_EQ(g.spans().size(), 4U);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(g.spans()[i].first, first[i]) << "segment " << i;
    EXPECT_EQ(g.spans()[i].count, count[i]) << "segment " << i;
  }
  EXPECT_EQ(g.cycleSamples(), 684U);
  ASSERT_TRUE(g.totalSamples().has_value());
  EXPECT_EQ(*g.totalSamples(), 684U);

  std::vector<std::size_t> seen(4, 0);
  std::size_t k = 0;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    ASSERT_LT(st.segment, 4U);
    EXPECT_EQ(st.kind, o.segments[st.segment].kind);
    EXPECT_GE(k, first[st.segment]);
    EXPECT_LT(k, first[st.segment] + count[st.segment]);
    EXPECT_EQ(st.sample.t_ns, static_cast<std::int64_t>(k) * 10'000'000);
    ++seen[st.segment];
    ++k;
  }
  EXPECT_EQ(k, 684U);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(seen[i], count[i]) << "segment " << i;
}

TEST(ScenarioSegments, RepeatCyclesThroughTheSegmentsAndDurationBoundsTheStream) {
  ScenarioOptions o;
  o.segments = {Segment::tumble(1.0), Segment::still(0.5)};  // 75 samples at 50 Hz
  o.repeat = true;
  o.duration_s = 4.0;
  ScenarioGenerator g = make(o);
  ASSERT_TRUE(g.totalSamples().has_value());
  EXPECT_EQ(*g.totalSamples(), 200U);
  std::size_t k = 0;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    EXPECT_EQ(st.cycle, k / 75U);
    EXPECT_EQ(st.segment, (k % 75U) < 50U ? 0U : 1U) << "sample " << k;
    EXPECT_EQ(st.still, st.segment == 1U) << "sample " << k;
    ++k;
  }
  EXPECT_EQ(k, 200U);
}

TEST(ScenarioSegments, OneTumbleSegmentReproducesTheTumbleGeneratorExactly) {
  ScenarioOptions o;
  o.base.seed = 11;
  o.segments = {Segment::tumble(40.0)};
  TumbleOptions t = o.base;
  t.path = Path::smooth;
  ScenarioGenerator g = make(o);
  auto tg = TumbleGenerator::create(t);
  ASSERT_TRUE(tg.ok());
  TumbleGenerator ref = std::move(tg).value();
  EXPECT_EQ(g.accel().D, ref.accel().D);
  EXPECT_EQ(g.mag().b, ref.mag().b);
  EXPECT_EQ(g.gyro().bias_dps, ref.gyro()->bias_dps);
  for (std::size_t k = 0; k < 2000; ++k) {
    const ScenarioStep a = g.next();
    const TumbleStep b = ref.next();
    ASSERT_EQ(a.sample.accel_g, b.sample.accel_g) << "sample " << k;
    ASSERT_EQ(a.sample.mag_uT, b.sample.mag_uT) << "sample " << k;
    ASSERT_EQ(a.sample.gyro_dps, b.sample.gyro_dps) << "sample " << k;
    ASSERT_EQ(a.q_wb.coeffs(), b.q_wb.coeffs()) << "sample " << k;
    ASSERT_EQ(a.sample.t_ns, b.sample.t_ns);
    ASSERT_EQ(a.sample.present, b.sample.present);
  }
}

TEST(ScenarioSegments, StillSegmentHoldsTheAttitudeAndTheGyroMeanIsTheBiasWithin4SigmaOverRootN) {
  ScenarioOptions o;
  o.base.quantise = false;
  o.segments = {Segment::tumble(5.0), Segment::still(20.0)};
  ScenarioGenerator g = make(o);
  const std::size_t n_tumble = g.spans()[0].count;
  for (std::size_t k = 0; k < n_tumble; ++k) (void)g.next();

  const ScenarioStep first = g.next();
  ASSERT_EQ(first.kind, SegmentKind::still);
  Vec3 sum_gyro = first.sample.gyro_dps;
  Vec3 sum_accel = first.sample.accel_g;
  std::size_t n = 1;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    EXPECT_TRUE(st.still);
    EXPECT_EQ(st.q_wb.coeffs(), first.q_wb.coeffs());
    EXPECT_EQ(st.accel_body_true, first.accel_body_true);
    EXPECT_EQ(st.omega_body_true_dps, Vec3::Zero());
    sum_gyro += st.sample.gyro_dps;
    sum_accel += st.sample.accel_g;
    ++n;
  }
  ASSERT_EQ(n, 1000U);
  const double N = static_cast<double>(n);
  const double gyro_tol = 4.0 * g.gyro().noise_dps / std::sqrt(N);
  EXPECT_MATRIX_NEAR(sum_gyro / N, g.gyro().bias_dps, gyro_tol);
  const Vec3 accel_mean_true = g.accel().D * first.accel_body_true + g.accel().b;
  EXPECT_MATRIX_NEAR(sum_accel / N, accel_mean_true, 4.0 * g.accel().noise_sigma / std::sqrt(N));
}

TEST(ScenarioSegments, AttitudeIsContinuousAndTheGyroIntegratesThroughEveryBoundary) {
  ScenarioOptions o = noiseFree({Segment::tumble(10.0), Segment::still(3.0),
                                 Segment::rotate(0, 180.0, 90.0, 4.0), Segment::tumble(10.0),
                                 Segment::rotate(1, -90.0, 45.0, 2.0), Segment::still(2.0),
                                 Segment::tumble(5.0)});
  o.gyro.bias_rrw_dps_per_sqrt_s = 0.01;  // the corrected gyro uses the current bias truth
  ScenarioGenerator g = make(o);
  const double dt = 1.0 / g.rateHz();
  const ScenarioStep s0 = g.next();
  Quat q = s0.q_wb;
  Quat q_prev_true = s0.q_wb;
  double max_err = 0;
  double max_step = 0;
  double max_rate = 0;
  std::size_t k = 1;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    const Vec3 omega_dps = (st.sample.gyro_dps - st.gyro_bias_dps).cwiseQuotient(g.gyro().scale);
    q = q * expQ(omega_dps * kDegToRad * dt);
    q.normalize();
    max_err = std::max(max_err, test::angleBetween(q, st.q_wb));
    max_step = std::max(max_step, test::angleBetween(q_prev_true, st.q_wb));
    max_rate = std::max(max_rate, st.omega_body_true_dps.norm());
    q_prev_true = st.q_wb;
    ++k;
  }
  EXPECT_EQ(k, 1800U);
  EXPECT_LT(max_err, 1e-9) << "integrated gyro vs true attitude [rad]";
  // No jump anywhere: every step is bounded by the largest true rate times Δt.
  EXPECT_LE(max_step, max_rate * kDegToRad * dt * (1.0 + 1e-9));
}

TEST(ScenarioSegments, RotateTurnsThroughTheStatedAngleAboutTheBodyAxisThenStops) {
  // 120° at 50 deg/s at 50 Hz: 2.4 s = 120 moving samples (the last one a full step), then still.
  ScenarioOptions o = noiseFree({Segment::still(1.0), Segment::rotate(2, 120.0, 50.0, 4.0)});
  ScenarioGenerator g = make(o);
  Quat q_before;
  for (std::size_t k = 0; k < 50; ++k) q_before = g.next().q_wb;
  double integrated_deg = 0;
  std::size_t moving = 0;
  ScenarioStep st;
  for (std::size_t j = 0; j < 200; ++j) {
    st = g.next();
    EXPECT_EQ(st.kind, SegmentKind::rotate);
    const Vec3 w = st.omega_body_true_dps;
    EXPECT_EQ(w.x(), 0.0);
    EXPECT_EQ(w.y(), 0.0);
    if (!st.still) {
      ++moving;
      EXPECT_NEAR(w.z(), 50.0, 1e-9) << "sample " << j;
    }
    integrated_deg += w.z() / g.rateHz();
  }
  EXPECT_EQ(moving, 120U);
  EXPECT_NEAR(integrated_deg, 120.0, 1e-9);
  const Quat expected = q_before * expQ(Vec3(0, 0, 120.0 * kDegToRad));
  EXPECT_LT(test::angleBetween(st.q_wb, expected), 1e-12);
  EXPECT_TRUE(st.still);
}

TEST(ScenarioSegments, RotatePartialLastStepEndsExactlyAtTheAngle) {
  // −100° at 30 deg/s at 50 Hz: 166 full steps of 0.6° and a last step of 0.4°.
  ScenarioOptions o = noiseFree({Segment::rotate(1, -100.0, 30.0, 4.0)});
  ScenarioGenerator g = make(o);
  double integrated_deg = 0;
  std::size_t moving = 0;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    moving += st.still ? 0U : 1U;
    integrated_deg += st.omega_body_true_dps.y() / g.rateHz();
  }
  EXPECT_EQ(moving, 167U);
  EXPECT_NEAR(integrated_deg, -100.0, 1e-9);
}

// --- magnetic disturbance -----------------------------------------------------------------------

TEST(ScenarioDisturbance, AppearsExactlyInItsWindowWithTheStatedMagnitudeInTheWorldFrame) {
  ScenarioOptions o = noiseFree({Segment::tumble(10.0)});
  MagDisturbance d;
  d.t0_s = 3.0;
  d.duration_s = 2.0;
  d.factor = 2.5;
  d.direction = Vec3(1.0, 2.0, 2.0);
  d.frame = Frame::world;
  o.disturbances = {d};
  ScenarioGenerator g = make(o);
  const double field = g.mag().v_world.norm();
  const Vec3 extra_w = 2.5 * field * Vec3(1.0, 2.0, 2.0) / 3.0;
  std::size_t k = 0;
  std::size_t disturbed = 0;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    const bool inside = k >= 150 && k < 250;
    ASSERT_EQ(st.disturbed, inside) << "sample " << k;
    if (inside) {
      ++disturbed;
      EXPECT_NEAR(st.mag_disturbance_body_uT.norm(), 2.5 * field, 1e-12 * field);
      EXPECT_MATRIX_NEAR(st.q_wb * st.mag_disturbance_body_uT, extra_w, 1e-12 * field);
    } else {
      EXPECT_EQ(st.mag_disturbance_body_uT, Vec3::Zero());
    }
    // An external field, distorted by the soft iron like the Earth's: m = D·(v_b + d_b) + b.
    const Vec3 model = g.mag().D * (st.mag_body_true + st.mag_disturbance_body_uT) + st.mag_bias_uT;
    EXPECT_MATRIX_NEAR(st.sample.mag_uT, model, 1e-12 * field);
    ++k;
  }
  EXPECT_EQ(disturbed, 100U);
}

TEST(ScenarioDisturbance, BodyFrameDisturbanceIsFixedInTheBodyAndRecursEveryCycle) {
  ScenarioOptions o = noiseFree({Segment::tumble(4.0)});
  o.repeat = true;
  o.duration_s = 12.0;
  MagDisturbance d;
  d.t0_s = 1.0;
  d.duration_s = 0.5;
  d.factor = 1.0;
  d.direction = Vec3(0.0, 0.0, -3.0);
  d.frame = Frame::body;
  o.disturbances = {d};
  ScenarioGenerator g = make(o);
  const double field = g.mag().v_world.norm();
  std::size_t k = 0;
  std::size_t disturbed = 0;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    const std::size_t kc = k % 200U;
    ASSERT_EQ(st.disturbed, kc >= 50 && kc < 75) << "sample " << k;
    if (st.disturbed) {
      ++disturbed;
      EXPECT_MATRIX_NEAR(st.mag_disturbance_body_uT, Vec3(0.0, 0.0, -field), 1e-12 * field);
    }
    ++k;
  }
  EXPECT_EQ(disturbed, 75U);  // 25 samples in each of 3 cycles
}

// --- hard iron ----------------------------------------------------------------------------------

TEST(ScenarioHardIron, LinearDriftMovesTheBiasByExactlyTheStatedAmountThenHolds) {
  ScenarioOptions o = noiseFree({Segment::tumble(20.0)});
  HardIronDrift h;
  h.t0_s = 2.0;
  h.duration_s = 10.0;
  h.delta_uT = Vec3(4.0, -6.0, 2.5);
  o.hard_iron_drift = h;
  ScenarioGenerator g = make(o);
  const Vec3 b0 = g.mag().b;
  std::vector<Vec3> bias;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    bias.push_back(st.mag_bias_uT);
    EXPECT_MATRIX_NEAR(st.sample.mag_uT, g.mag().D * st.mag_body_true + st.mag_bias_uT, 1e-12);
  }
  ASSERT_EQ(bias.size(), 1000U);
  EXPECT_MATRIX_NEAR(bias[0], b0, 1e-12);
  EXPECT_MATRIX_NEAR(bias[100], b0, 1e-12);                       // t = 2 s: the start
  EXPECT_MATRIX_NEAR(bias[350], b0 + 0.5 * h.delta_uT, 1e-12);    // t = 7 s: half way
  EXPECT_MATRIX_NEAR(bias[600], b0 + h.delta_uT, 1e-12);          // t = 12 s: the full amount
  EXPECT_MATRIX_NEAR(bias[999], b0 + h.delta_uT, 1e-12);          // holds
  // Linear in between: equal steps of Δ/500 per sample.
  for (std::size_t k = 101; k <= 600; ++k) {
    EXPECT_MATRIX_NEAR(bias[k] - bias[k - 1], h.delta_uT / 500.0, 1e-12) << "sample " << k;
  }
}

TEST(ScenarioHardIron, WithRepeatTheDriftReturnsInOddCycles) {
  ScenarioOptions o = noiseFree({Segment::tumble(4.0)});
  o.repeat = true;
  HardIronDrift h;
  h.t0_s = 1.0;
  h.duration_s = 2.0;
  h.delta_uT = Vec3(0.0, 5.0, 0.0);
  o.hard_iron_drift = h;
  ScenarioGenerator g = make(o);
  const Vec3 b0 = g.mag().b;
  Vec3 prev = b0;
  for (std::size_t k = 0; k < 800; ++k) {
    const ScenarioStep st = g.next();
    const std::size_t kc = k % 200U;
    const Vec3 expected = (st.cycle % 2 == 0) == (kc >= 150U) ? b0 + h.delta_uT : b0;
    if (kc < 50U || kc >= 150U) {
      EXPECT_MATRIX_NEAR(st.mag_bias_uT, expected, 1e-12) << "sample " << k;
    }
    EXPECT_LE((st.mag_bias_uT - prev).norm(), 5.0 / 100.0 + 1e-12) << "continuous, sample " << k;
    prev = st.mag_bias_uT;
  }
}

TEST(ScenarioHardIron, GaussMarkovWalkHasItsPredictedVarianceOverManySeeds) {
  // h(0) = 0, so Var h(t) = σ²·(1 − exp(−2t/τ)) per axis; at t = τ: σ²·(1 − e⁻²). Over m samples
  // the innovation h_k − φ^m·h_{k−m} is N(0, σ²(1 − φ^{2m})) and independent of the past, so the
  // windows of one stream are independent draws: 30 seeds × 100 windows × 3 axes = 9000 degrees of
  // freedom, a ±5 % band at 99.9 % (a 10 % error in the variance fails).
  const double sigma = 2.0;
  const double tau = 5.0;
  const double rate = 10.0;
  const int m = 50;  // τ·rate: windows of τ
  const int windows = 100;
  const int seeds = 30;
  const double phi_m = std::exp(-m / rate / tau);
  const double var = sigma * sigma * (1.0 - phi_m * phi_m);
  double sum_first = 0;  // the first window, from h(0) = 0
  double sum_sq = 0;
  for (int s = 0; s < seeds; ++s) {
    ScenarioOptions o = noiseFree({Segment::still(m * windows / rate + 1.0)});
    o.base.seed = 1000 + static_cast<std::uint64_t>(s);
    o.base.rate_hz = rate;
    o.hard_iron_walk = HardIronWalk{sigma, tau};
    ScenarioGenerator g = make(o);
    Vec3 h_prev = g.next().mag_bias_uT - g.mag().b;
    EXPECT_EQ(h_prev, Vec3::Zero());
    for (int w = 0; w < windows; ++w) {
      ScenarioStep st;
      for (int k = 0; k < m; ++k) st = g.next();
      const Vec3 h = st.mag_bias_uT - g.mag().b;
      sum_sq += (h - phi_m * h_prev).squaredNorm();
      if (w == 0) sum_first += h.squaredNorm();
      h_prev = h;
    }
  }
  const auto [lo, hi] = test::chiSquareBand(3.0 * seeds * windows, kZ);
  EXPECT_GT(sum_sq / var, lo);
  EXPECT_LT(sum_sq / var, hi);
  const auto [lo1, hi1] = test::chiSquareBand(3.0 * seeds, kZ);
  EXPECT_GT(sum_first / var, lo1);
  EXPECT_LT(sum_first / var, hi1);
}

// --- gyro ---------------------------------------------------------------------------------------

TEST(ScenarioGyro, BiasRandomWalkIncrementOverTHasVarianceSigmaSquaredTOverManySeeds) {
  // Increments over disjoint intervals of T are independent N(0, σ²T) per axis (whatever the
  // rate): 30 seeds × 100 intervals × 3 axes = 9000 degrees of freedom, a ±5 % band at 99.9 %.
  const double sigma = 0.003;  // deg/s/√s
  const double rate = 10.0;
  const int m = 100;           // T = 10 s
  const double T = m / rate;
  const int intervals = 100;
  const int seeds = 30;
  double sum_sq = 0;
  for (int s = 0; s < seeds; ++s) {
    ScenarioOptions o = noiseFree({Segment::still(T * intervals + 1.0)});
    o.base.seed = 5000 + static_cast<std::uint64_t>(s);
    o.base.rate_hz = rate;
    o.gyro.bias_rrw_dps_per_sqrt_s = sigma;
    ScenarioGenerator g = make(o);
    const ScenarioStep first = g.next();
    EXPECT_EQ(first.gyro_bias_dps, g.gyro().bias_dps);  // the walk starts at the initial bias
    Vec3 prev = first.gyro_bias_dps;
    for (int i = 0; i < intervals; ++i) {
      ScenarioStep st;
      for (int k = 0; k < m; ++k) {
        st = g.next();
        // Noise-free and still: the gyro reads exactly the current bias.
        ASSERT_EQ(st.sample.gyro_dps, st.gyro_bias_dps);
      }
      sum_sq += (st.gyro_bias_dps - prev).squaredNorm();
      prev = st.gyro_bias_dps;
    }
  }
  const auto [lo, hi] = test::chiSquareBand(3.0 * seeds * intervals, kZ);
  const double ratio = sum_sq / (sigma * sigma * T);
  EXPECT_GT(ratio, lo);
  EXPECT_LT(ratio, hi);
}

TEST(ScenarioGyro, AngleRandomWalkIsConvertedToThePerSampleNoiseAndIntegratesToArwRootT) {
  const double arw = 0.5;  // deg/√h
  const double rate = 100.0;
  EXPECT_NEAR(arwToSampleSigmaDps(arw, rate), 0.5 / 60.0 * 10.0, 1e-15);  // 0.0833 deg/s
  const double sigma = arwToSampleSigmaDps(arw, rate);

  // (a) per-sample variance, one long still stream with a known zero bias.
  {
    ScenarioOptions o = noiseFree({Segment::still(1000.0)});
    o.base.rate_hz = rate;
    o.base.gyro_truth->bias_dps = Vec3::Zero();
    o.gyro.arw_deg_per_sqrt_h = arw;
    ScenarioGenerator g = make(o);
    EXPECT_DOUBLE_EQ(g.gyro().noise_dps, sigma);
    double sum_sq = 0;
    std::size_t n = 0;
    while (!g.done()) {
      sum_sq += g.next().sample.gyro_dps.squaredNorm();
      n += 3;
    }
    const auto [lo, hi] = test::chiSquareBand(static_cast<double>(n), kZ);
    EXPECT_GT(sum_sq / (sigma * sigma), lo);
    EXPECT_LT(sum_sq / (sigma * sigma), hi);
  }
  // (b) the meaning of ARW: the integrated angle over t has std ARW·√(t / 1 h), whatever the rate;
  // t = 36 s → 0.1·ARW. Disjoint windows are independent: 10 seeds × 100 windows × 3 axes at
  // 10 Hz = 3000 degrees of freedom, a ±9 % band at 99.9 %.
  {
    const double rate_b = 10.0;
    const int m = 360;  // 36 s
    const int windows = 100;
    const int seeds = 10;
    double sum_sq = 0;
    for (int s = 0; s < seeds; ++s) {
      ScenarioOptions o = noiseFree({Segment::still(36.0 * windows)});
      o.base.seed = 9000 + static_cast<std::uint64_t>(s);
      o.base.rate_hz = rate_b;
      o.base.gyro_truth->bias_dps = Vec3::Zero();
      o.gyro.arw_deg_per_sqrt_h = arw;
      ScenarioGenerator g = make(o);
      for (int w = 0; w < windows; ++w) {
        Vec3 angle = Vec3::Zero();
        for (int k = 0; k < m; ++k) angle += g.next().sample.gyro_dps / rate_b;
        sum_sq += angle.squaredNorm();
      }
    }
    const double var = arw * arw * 36.0 / 3600.0;
    const auto [lo, hi] = test::chiSquareBand(3.0 * seeds * windows, kZ);
    EXPECT_GT(sum_sq / var, lo);
    EXPECT_LT(sum_sq / var, hi);
  }
}

// --- temperature --------------------------------------------------------------------------------

TEST(ScenarioTemperature, RampIsWrittenToTheSampleAndDrivesTheBiasTemperatureCoefficient) {
  ScenarioOptions o = noiseFree({Segment::still(200.0)});
  o.base.rate_hz = 10.0;
  o.temperature = Temperature{20.0, 30.0, 10.0, 100.0, 0.0};
  o.gyro.bias_tempco_dps_per_c = Vec3(0.01, -0.02, 0.03);
  o.gyro.temp_ref_c = 25.0;
  ScenarioGenerator g = make(o);
  std::vector<ScenarioStep> steps;
  while (!g.done()) steps.push_back(g.next());
  ASSERT_EQ(steps.size(), 2000U);
  for (const ScenarioStep& st : steps) {
    ASSERT_TRUE(st.sample.has(Channel::temp));
    EXPECT_EQ(st.sample.temp_c, st.temp_true_c);  // noise_c = 0
    EXPECT_MATRIX_NEAR(st.gyro_bias_dps,
                       g.gyro().bias_dps + o.gyro.bias_tempco_dps_per_c * (st.temp_true_c - 25.0), 1e-12);
  }
  EXPECT_DOUBLE_EQ(steps[0].temp_true_c, 20.0);
  EXPECT_DOUBLE_EQ(steps[100].temp_true_c, 20.0);   // t = 10 s: the ramp starts
  EXPECT_NEAR(steps[600].temp_true_c, 25.0, 1e-12);  // t = 60 s: half way
  EXPECT_DOUBLE_EQ(steps[1100].temp_true_c, 30.0);  // t = 110 s: the end
  EXPECT_DOUBLE_EQ(steps[1999].temp_true_c, 30.0);
}

TEST(ScenarioTemperature, WithoutTemperatureTheChannelIsAbsent) {
  ScenarioOptions o;
  o.segments = {Segment::still(1.0)};
  ScenarioGenerator g = make(o);
  const ScenarioStep st = g.next();
  EXPECT_FALSE(st.sample.has(Channel::temp));
  EXPECT_TRUE(st.sample.has(Channel::accel));
  EXPECT_TRUE(st.sample.has(Channel::gyro));
  EXPECT_TRUE(st.sample.has(Channel::mag));
  EXPECT_TRUE(st.sample.has(Channel::time));
}

// --- reproducibility ----------------------------------------------------------------------------

void expectSameSteps(ScenarioGenerator& a, ScenarioGenerator& b, std::size_t n) {
  for (std::size_t k = 0; k < n; ++k) {
    const ScenarioStep x = a.next();
    const ScenarioStep y = b.next();
    ASSERT_EQ(x.sample.accel_g, y.sample.accel_g) << "sample " << k;
    ASSERT_EQ(x.sample.mag_uT, y.sample.mag_uT) << "sample " << k;
    ASSERT_EQ(x.sample.gyro_dps, y.sample.gyro_dps) << "sample " << k;
    ASSERT_EQ(x.sample.temp_c, y.sample.temp_c) << "sample " << k;
    ASSERT_EQ(x.q_wb.coeffs(), y.q_wb.coeffs()) << "sample " << k;
    ASSERT_EQ(x.mag_bias_uT, y.mag_bias_uT) << "sample " << k;
    ASSERT_EQ(x.gyro_bias_dps, y.gyro_bias_dps) << "sample " << k;
  }
}

TEST(ScenarioReproducibility, SameSeedGivesIdenticalStreams) {
  ScenarioOptions o = defaultServiceScenario();
  o.hard_iron_walk = HardIronWalk{1.0, 60.0};
  ScenarioGenerator a = make(o);
  ScenarioGenerator b = make(o);
  expectSameSteps(a, b, 10000);
}

TEST(ScenarioReproducibility, DifferentSeedGivesDifferentStreams) {
  ScenarioOptions o = defaultServiceScenario();
  ScenarioGenerator a = make(o);
  o.base.seed = 2;
  ScenarioGenerator b = make(o);
  EXPECT_NE(a.mag().b, b.mag().b);
  EXPECT_NE(a.gyro().bias_dps, b.gyro().bias_dps);
  const ScenarioStep x = a.next();
  const ScenarioStep y = b.next();
  EXPECT_NE(x.sample.accel_g, y.sample.accel_g);
  EXPECT_NE(x.q_wb.coeffs(), y.q_wb.coeffs());
}

TEST(ScenarioReproducibility, SwitchingAnEffectLeavesEveryOtherDrawUnchanged) {
  ScenarioOptions o = defaultServiceScenario();
  o.hard_iron_drift.reset();
  o.disturbances.clear();
  o.gyro.bias_rrw_dps_per_sqrt_s = 0.0;
  ScenarioGenerator plain = make(o);
  o.hard_iron_walk = HardIronWalk{2.0, 30.0};
  o.gyro.bias_rrw_dps_per_sqrt_s = 0.01;
  ScenarioGenerator walked = make(o);
  for (std::size_t k = 0; k < 5000; ++k) {
    const ScenarioStep x = plain.next();
    const ScenarioStep y = walked.next();
    ASSERT_EQ(x.sample.accel_g, y.sample.accel_g) << "sample " << k;
    ASSERT_EQ(x.q_wb.coeffs(), y.q_wb.coeffs()) << "sample " << k;
    ASSERT_EQ(x.sample.temp_c, y.sample.temp_c) << "sample " << k;
  }
}

// --- long streams -------------------------------------------------------------------------------

TEST(ScenarioStream, OneHourAt100HzRunsInConstantMemoryWithoutAllocating) {
  // The 24-hour run (8.64 million samples) is a manual program (scenario_stream_24h); this is its
  // one-hour share: nothing may grow, so 24 h differs only in time.
  ScenarioOptions o = defaultServiceScenario();
  o.base.rate_hz = 100.0;
  o.hard_iron_walk = HardIronWalk{1.0, 600.0};
  o.duration_s = 3600.0;
  ScenarioGenerator g = make(o);
  const std::size_t bytes_before = g.memoryBytes();
  const std::size_t allocations_before = imucal::test::allocations();
  std::size_t n = 0;
  std::size_t not_finite = 0;
  double max_norm_err = 0;
  std::int64_t last_t = -1;
  bool monotonic = true;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    const Sample& s = st.sample;
    if (!s.accel_g.allFinite() || !s.gyro_dps.allFinite() || !s.mag_uT.allFinite() ||
        !std::isfinite(s.temp_c) || !st.q_wb.coeffs().allFinite()) {
      ++not_finite;
    }
    max_norm_err = std::max(max_norm_err, std::abs(st.q_wb.norm() - 1.0));
    monotonic = monotonic && s.t_ns > last_t;
    last_t = s.t_ns;
    ++n;
  }
  const std::size_t allocations = imucal::test::allocations() - allocations_before;
  EXPECT_EQ(n, 360000U);
  EXPECT_EQ(allocations, 0U) << "next() must not allocate";
  EXPECT_EQ(g.memoryBytes(), bytes_before);
  EXPECT_LT(bytes_before, 65536U) << "the generator's whole state (mostly 7 Mersenne Twisters)";
  EXPECT_EQ(not_finite, 0U);
  EXPECT_LT(max_norm_err, 1e-12);
  EXPECT_TRUE(monotonic);
  EXPECT_EQ(last_t, 359999LL * 10'000'000LL);
}

}  // namespace
}  // namespace imucal::sim
