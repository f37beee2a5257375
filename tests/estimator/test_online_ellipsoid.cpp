// The online ellipsoid estimator (online_ellipsoid.hpp, issue 3 requirement 1): accuracy against
// the Cramér–Rao bound and honesty of its covariance on the simulated lab case, and its behaviour
// under no excitation, outliers, drift, partial coverage and bad input.
//
// Statistical tolerances. With K seeds of an estimator whose RMS bias error is ρ times the bound,
// Σ_k |b̂_k − b_k|² / (ρ²·Σ_k tr C_k) is approximately χ²(3K)/(3K) (3 axes per seed, treated as
// independent with their own bound). An estimator exactly at ρ then exceeds
// ρ·sqrt(χ²_{0.999}(3K)/(3K)) with probability 0.1 %: for K = 8, 3K = 24, χ²_{0.999}(24) = 51.18,
// sqrt(51.18/24) = 1.46 (the batch test's factor). So "within 1.2× the CRB" is asserted as
// ratio < 1.2 × 1.46 = 1.75 and "within 1.5×" as ratio < 1.5 × 1.46 = 2.19.
// NEES: with honest covariances P_k and Gaussian errors, Σ_k e_kᵀP_k⁻¹e_k ~ χ²(3K); its mean over
// K seeds lies in [χ²_{0.0005}(3K)/K, χ²_{0.9995}(3K)/K] with probability 99.9 % (Wilson–Hilferty
// quantiles below; for K = 8: [1.04, 6.73]).
#include <imucal/estimator/online_ellipsoid.hpp>

#include <gtest/gtest.h>

#include <imucal/estimator/ellipsoid_mle.hpp>
#include <imucal/simulation/scenario.hpp>
#include <imucal/simulation/tumble.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "crb_reference.hpp"
#include "eigen_near.hpp"

namespace imucal {
namespace {

/// A smooth full-sphere tumble of the simulator at its defaults (50 Hz), seeded.
sim::TumbleData smoothTumble(std::size_t samples, std::uint64_t seed) {
  sim::TumbleOptions o;
  o.samples = samples;
  o.seed = seed;
  o.path = sim::Path::smooth;
  auto data = sim::simulateTumble(o);
  EXPECT_TRUE(data.ok()) << data.error();
  return std::move(data).value();
}

constexpr double kZ999 = 3.2905;  // two-sided 99.9 % normal quantile
constexpr double kRatioChi2Factor = 1.46;  // sqrt(χ²_{0.999}(24)/24), 8 seeds × 3 axes

/// Quantile of χ²(k) at the normal quantile z (Wilson–Hilferty; 0.1 % accurate for k ≥ 20).
double chi2Quantile(double k, double z) {
  const double h = 2.0 / (9.0 * k);
  const double c = 1.0 - h + z * std::sqrt(h);
  return k * c * c * c;
}

bool allFinite(const OnlineEstimate& e) {
  return e.cal.A.allFinite() && e.cal.b.allFinite() && e.covariance.allFinite() &&
         e.bias_std.allFinite() && std::isfinite(e.noise_sigma) && std::isfinite(e.coverage);
}

Mat3 biasCov(const OnlineEstimate& e) { return e.covariance.topLeftCorner<3, 3>(); }

// --- accuracy ---------------------------------------------------------------------------------

struct MonteCarlo {
  double ratio = 0;      ///< RMS bias error / CRB RMS over the seeds
  double nees_mean = 0;  ///< mean over the seeds of eᵀ·P_b⁻¹·e
  int seeds = 0;
};

/// Runs the accelerometer of the lab case (σ = 5 %, N samples at 50 Hz, in time order) through a
/// fresh OnlineEllipsoid per seed and compares with the truth and the independent bound.
MonteCarlo runAccel(sim::Coverage coverage, sim::Path path, std::uint64_t first_seed, int seeds,
                    std::size_t n = 3000, double noise_fraction = 0.05) {
  MonteCarlo mc;
  double sum_sq = 0;
  double sum_crb = 0;
  double sum_nees = 0;
  for (int k = 0; k < seeds; ++k) {
    sim::TumbleOptions o;
    o.samples = n;
    o.seed = first_seed + static_cast<std::uint64_t>(k);
    o.coverage = coverage;
    o.path = path;
    o.rate_hz = 50.0;
    o.noise_fraction = noise_fraction;
    auto data = sim::simulateTumble(o);
    EXPECT_TRUE(data.ok());
    if (!data.ok()) return mc;
    const sim::TumbleData& d = data.value();
    OnlineEllipsoid est;
    for (const Sample& s : d.samples) (void)est.update(s.accel_g, s.t_ns);
    EXPECT_TRUE(est.solve()) << "seed " << o.seed << ": " << est.estimate().reason;
    const OnlineEstimate& e = est.estimate();
    EXPECT_TRUE(allFinite(e)) << "seed " << o.seed;
    const Vec3 err = e.cal.b - d.accel.b;
    sum_sq += err.squaredNorm();
    sum_crb += test::biasCramerRao(d.accel.D, d.accel_body_true, d.accel.noise_sigma).trace();
    sum_nees += err.dot(Eigen::LDLT<Mat3>(biasCov(e)).solve(err));  // solve, don't invert
  }
  mc.seeds = seeds;
  mc.ratio = std::sqrt(sum_sq / sum_crb);
  mc.nees_mean = sum_nees / seeds;
  ::testing::Test::RecordProperty("ratio_to_crb", std::to_string(mc.ratio));
  ::testing::Test::RecordProperty("nees_mean", std::to_string(mc.nees_mean));
  return mc;
}

void expectNeesConsistent(const MonteCarlo& mc, const char* what) {
  const double k = 3.0 * mc.seeds;
  const double lo = chi2Quantile(k, -kZ999) / mc.seeds;
  const double hi = chi2Quantile(k, kZ999) / mc.seeds;
  EXPECT_GT(mc.nees_mean, lo) << what << ": NEES mean " << mc.nees_mean
                              << " below its 99.9 % band: the reported bias covariance is too large";
  EXPECT_LT(mc.nees_mean, hi) << what << ": NEES mean " << mc.nees_mean << " above its 99.9 % band ["
                              << lo << ", " << hi << "]: the reported bias covariance is over-confident";
}

TEST(OnlineEllipsoidAccuracy, SmoothTumbleFullCoverageWithin1p2CramerRao) {
  const MonteCarlo mc = runAccel(sim::Coverage::full, sim::Path::smooth, 1, 8);
  EXPECT_LT(mc.ratio, 1.2 * kRatioChi2Factor) << "RMS bias error / CRB = " << mc.ratio;
  EXPECT_GT(mc.ratio, 0.5) << "suspiciously below the bound: " << mc.ratio;
  expectNeesConsistent(mc, "full coverage, smooth path");
}

TEST(OnlineEllipsoidAccuracy, RandomAttitudesFullCoverageWithin1p2CramerRao) {
  const MonteCarlo mc = runAccel(sim::Coverage::full, sim::Path::random, 101, 8);
  EXPECT_LT(mc.ratio, 1.2 * kRatioChi2Factor) << "RMS bias error / CRB = " << mc.ratio;
  EXPECT_GT(mc.ratio, 0.5) << "suspiciously below the bound: " << mc.ratio;
  expectNeesConsistent(mc, "full coverage, random attitudes");
}

TEST(OnlineEllipsoidAccuracy, SmoothTumbleHemisphereWithin1p5CramerRao) {
  const MonteCarlo mc = runAccel(sim::Coverage::hemisphere, sim::Path::smooth, 201, 8);
  EXPECT_LT(mc.ratio, 1.5 * kRatioChi2Factor) << "RMS bias error / CRB = " << mc.ratio;
}

TEST(OnlineEllipsoidAccuracy, SmoothTumbleHemisphereCovarianceIsHonest) {
  // Issue 3 Acceptance: the NEES lies in its χ² band on the hemisphere as well.
  const MonteCarlo mc = runAccel(sim::Coverage::hemisphere, sim::Path::smooth, 201, 8);
  expectNeesConsistent(mc, "hemisphere, smooth path");
}

TEST(OnlineEllipsoidAccuracy, RandomAttitudesHemisphereWithin1p5CramerRao) {
  const MonteCarlo mc = runAccel(sim::Coverage::hemisphere, sim::Path::random, 301, 8);
  EXPECT_LT(mc.ratio, 1.5 * kRatioChi2Factor) << "RMS bias error / CRB = " << mc.ratio;
  expectNeesConsistent(mc, "hemisphere, random attitudes");
}

TEST(OnlineEllipsoidAccuracy, HemisphereCovarianceHoldsAtTwiceTheNoise) {
  // The σ⁴ term of the ALS covariance (secondOrderNoise) grows relative to the first-order term
  // as σ²: at σ = 10 % on the hemisphere the first-order covariance σ̂²·info⁻¹ alone gave a NEES
  // mean of 4.13 over 300 seeds (+38 %), with the term 2.98. Over 100 seeds the 99.9 % band of
  // the mean is 3 ± 0.81, so the first-order covariance fails it and the honest one passes.
  const MonteCarlo mc = runAccel(sim::Coverage::hemisphere, sim::Path::random, 401, 100, 3000, 0.10);
  expectNeesConsistent(mc, "hemisphere, random attitudes, σ = 10 %");
}

// --- no excitation ------------------------------------------------------------------------------

sim::ScenarioGenerator makeScenario(const sim::ScenarioOptions& o) {
  auto r = sim::ScenarioGenerator::create(o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
  return std::move(r).value();
}

/// A full tumble of 60 s (3000 samples at 50 Hz) followed by one hour stationary (180 000
/// samples of one attitude plus noise), the accelerometer only.
void tumbleThenHourStill(const OnlineEllipsoidOptions& opt) {
  sim::ScenarioOptions so;
  so.base.seed = 17;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(60.0), sim::Segment::still(3600.0)};
  sim::ScenarioGenerator gen = makeScenario(so);
  ASSERT_EQ(gen.totalSamples(), std::optional<std::size_t>(183'000));
  const std::size_t tumble_samples = gen.spans()[0].count;

  OnlineEllipsoid est(opt);
  std::uint64_t still_samples = 0;
  std::uint64_t still_rejected = 0;
  OnlineEstimate after_tumble;
  double max_bias_std_during_still = 0;
  while (!gen.done()) {
    const sim::ScenarioStep step = gen.next();
    const UpdateStatus st = est.update(step.sample.accel_g, step.sample.t_ns);
    if (gen.index() == tumble_samples) {
      ASSERT_TRUE(est.solve()) << est.estimate().reason;
      after_tumble = est.estimate();
    }
    if (step.kind == sim::SegmentKind::still) {
      ++still_samples;
      still_rejected += st == UpdateStatus::rejected_still ? 1 : 0;
      if (still_samples % 10'000 == 0) {
        ASSERT_TRUE(est.solve());
        max_bias_std_during_still = std::max(max_bias_std_during_still, est.estimate().bias_std.maxCoeff());
        ASSERT_TRUE(allFinite(est.estimate()));
      }
    }
  }
  ASSERT_TRUE(est.solve());
  const OnlineEstimate& end = est.estimate();
  ASSERT_TRUE(allFinite(end));
  ASSERT_EQ(after_tumble.state, OnlineState::calibrated) << after_tumble.reason;
  const auto sq = [](double v) { return v * v; };
  const double radius = end.cal.sensorRadius();
  const double drift_growth = sq(opt.bias_walk * radius) * 3600.0;
  const double drift_bound = 2.0 * sq(opt.bias_wander * radius);
  ::testing::Test::RecordProperty(
      "max_bias_move_in_std",
      std::to_string((end.cal.b - after_tumble.cal.b).cwiseQuotient(after_tumble.bias_std).cwiseAbs().maxCoeff()));
  ::testing::Test::RecordProperty("bias_std_end_over_start",
                                  std::to_string(end.bias_std.maxCoeff() / after_tumble.bias_std.maxCoeff()));
  ::testing::Test::RecordProperty("still_rejected_fraction",
                                  std::to_string(static_cast<double>(still_rejected) / static_cast<double>(still_samples)));
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(end.cal.b(i) - after_tumble.cal.b(i)), after_tumble.bias_std(i))
        << "bias axis " << i << " walked during one hour of stillness: from " << after_tumble.cal.b(i)
        << " to " << end.cal.b(i) << " g (std " << after_tumble.bias_std(i) << " g)";
    // Bounded covariance: nothing is learned while still, so the bias variance grows only by the
    // drift model's, q²·T (q = bias_walk·radius, T = 1 h) and never beyond 2·wander² (10 % slack
    // on the std for the relinearisation of the information at each solve).
    EXPECT_LT(end.bias_std(i), std::sqrt(sq(1.1 * after_tumble.bias_std(i)) + drift_growth)) << "axis " << i;
    EXPECT_LT(end.bias_std(i), std::sqrt(sq(1.1 * after_tumble.bias_std(i)) + drift_bound)) << "axis " << i;
  }
  EXPECT_LT(max_bias_std_during_still, std::sqrt(sq(1.1 * after_tumble.bias_std.maxCoeff()) + drift_growth));
  EXPECT_EQ(end.state, OnlineState::calibrated) << end.reason;
  EXPECT_EQ(est.counters().restarts, 0U) << "the change detector or the gate run fired: " << end.reason;
  // Most stationary samples carry no information and are reported so; the first 2·W samples of
  // the still segment cannot yet be told apart from motion.
  EXPECT_GT(static_cast<double>(still_rejected), 0.99 * static_cast<double>(still_samples))
      << still_rejected << " of " << still_samples << " stationary samples rejected_still";
}

TEST(OnlineEllipsoidNoExcitation, AnHourStillAfterATumbleMovesTheBiasLessThanItsStd) {
  tumbleThenHourStill({});
}

TEST(OnlineEllipsoidNoExcitation, WithForgettingTheCovarianceDoesNotBlowUpWhileStill) {
  OnlineEllipsoidOptions opt;
  opt.forgetting_time_s = 60.0;
  tumbleThenHourStill(opt);
}

TEST(OnlineEllipsoidNoExcitation, TheDriftModelGrowsTheBiasStdWhileStillAndStaysBounded) {
  // The same tumble and hour still with drift densities 0, 1e-4 and 1e-3 per √s (wander 0.005):
  // after the tumble the bias std rises with the density; during the hour it grows by about
  // q²·T while q²·T ≪ wander², and saturates between wander² and 2·wander² beyond (τ_c = 50 s
  // for 1e-3): bounded however long the device rests.
  sim::ScenarioOptions so;
  so.base.seed = 17;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(60.0), sim::Segment::still(3600.0)};
  std::array<Vec3, 3> std_tumble;
  std::array<Vec3, 3> std_end;
  std::array<double, 3> radius{};
  const std::array<double, 3> walks = {0.0, 1e-4, 1e-3};
  for (std::size_t k = 0; k < walks.size(); ++k) {
    sim::ScenarioGenerator gen = makeScenario(so);
    const std::size_t tumble_samples = gen.spans()[0].count;
    OnlineEllipsoidOptions opt;
    opt.bias_walk = walks[k];
    opt.bias_wander = 0.005;
    OnlineEllipsoid est(opt);
    while (!gen.done()) {
      const sim::ScenarioStep step = gen.next();
      (void)est.update(step.sample.accel_g, step.sample.t_ns);
      if (gen.index() == tumble_samples) {
        ASSERT_TRUE(est.solve());
        std_tumble[k] = est.estimate().bias_std;
      }
    }
    // Without a solve: the covariance grew between solves (drift_refreshes).
    std_end[k] = est.estimate().bias_std;
    radius[k] = est.estimate().cal.sensorRadius();
    if (walks[k] > 0.0) {
      EXPECT_GT(est.counters().drift_refreshes, 0U);
    }
    ASSERT_TRUE(allFinite(est.estimate()));
    EXPECT_EQ(Eigen::LLT<Mat9>(est.estimate().covariance).info(), Eigen::Success);
  }
  const auto sq = [](double v) { return v * v; };
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std_tumble[0](i), std_tumble[1](i));
    EXPECT_LT(std_tumble[1](i), std_tumble[2](i));
    // No drift model: only the relinearisation at the solves of the first still samples.
    EXPECT_NEAR(std_end[0](i), std_tumble[0](i), 0.1 * std_tumble[0](i));
    // 1e-4: q²·T = 3.6e-5·R², below 2·wander² = 5e-5·R²: the growth is a little under q²·T
    // (E/W drops as the data age; the base variance moves by the relinearisation).
    const double grown1 = sq(std_end[1](i)) - sq(std_tumble[1](i));
    EXPECT_GT(grown1, 0.5 * sq(1e-4 * radius[1]) * 3600.0) << "axis " << i;
    EXPECT_LT(grown1, 1.05 * sq(1e-4 * radius[1]) * 3600.0) << "axis " << i;
    // 1e-3: saturated at the bound.
    const double grown2 = sq(std_end[2](i)) - sq(std_tumble[2](i));
    EXPECT_GT(grown2, 0.9 * sq(0.005 * radius[2]) - sq(std_tumble[2](i))) << "axis " << i;
    EXPECT_LT(sq(std_end[2](i)), sq(std_tumble[0](i)) + 2.0 * sq(0.005 * radius[2])) << "axis " << i;
  }
}

// --- outliers -----------------------------------------------------------------------------------

/// Magnetometer through a 120 s tumble with a world-fixed disturbance of factor·|F| over
/// [90 s, 95 s). Reports the estimate just before and just after the disturbance.
void disturbanceLeavesEstimate(double factor) {
  sim::ScenarioOptions so;
  so.base.seed = 23;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(120.0)};
  sim::MagDisturbance dist;
  dist.t0_s = 90.0;
  dist.duration_s = 5.0;
  dist.factor = factor;
  dist.direction = Vec3(1.0, -0.5, 0.3);
  so.disturbances = {dist};
  sim::ScenarioGenerator gen = makeScenario(so);
  OnlineEllipsoidOptions opt;
  opt.radius = gen.mag().radius();
  OnlineEllipsoid est(opt);

  OnlineEstimate before;
  bool have_before = false;
  std::uint64_t disturbed = 0;
  std::uint64_t disturbed_gated = 0;
  std::uint64_t clean_gated = 0;
  OnlineEstimate after;
  bool have_after = false;
  while (!gen.done()) {
    const sim::ScenarioStep step = gen.next();
    if (step.disturbed && !have_before) {
      ASSERT_TRUE(est.solve());
      before = est.estimate();
      have_before = true;
      ASSERT_EQ(before.state, OnlineState::calibrated) << before.reason;
    }
    const UpdateStatus st = est.update(step.sample.mag_uT, step.sample.t_ns);
    if (step.disturbed) {
      ++disturbed;
      disturbed_gated += st == UpdateStatus::rejected_gate ? 1 : 0;
    } else {
      clean_gated += st == UpdateStatus::rejected_gate ? 1 : 0;
    }
    if (!step.disturbed && disturbed > 0 && !have_after) {
      ASSERT_TRUE(est.solve());
      after = est.estimate();  // at the first sample after the disturbance
      have_after = true;
    }
  }
  ASSERT_TRUE(have_before);
  ASSERT_TRUE(have_after);
  ASSERT_EQ(disturbed, 250U);  // 5 s at 50 Hz
  ::testing::Test::RecordProperty("disturbed_gated", static_cast<int>(disturbed_gated));
  ::testing::Test::RecordProperty("clean_gated", static_cast<int>(clean_gated));
  ::testing::Test::RecordProperty(
      "max_bias_move_in_std",
      std::to_string((after.cal.b - before.cal.b).cwiseQuotient(before.bias_std).cwiseAbs().maxCoeff()));
  EXPECT_EQ(est.counters().rejected_gate, disturbed_gated + clean_gated);
  // With the extra field the measured vector is off the calibrated sphere by a large fraction of
  // |F| (≥ 0.3·|F| for these factors and directions, ≫ the 5σ = 0.25·|F| gate) for most attitudes,
  // so nearly every disturbed sample is gated; a clean sample fails a 5σ gate with probability
  // 6·10⁻⁷, so of the ~5750 clean ones essentially none should.
  EXPECT_GT(static_cast<double>(disturbed_gated), 0.95 * static_cast<double>(disturbed))
      << "factor " << factor << ": only " << disturbed_gated << " of " << disturbed << " gated";
  EXPECT_LT(clean_gated, 20U) << "factor " << factor;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(after.cal.b(i) - before.cal.b(i)), 3.0 * before.bias_std(i))
        << "factor " << factor << ", axis " << i << ": " << before.cal.b(i) << " → " << after.cal.b(i)
        << " µT (std " << before.bias_std(i) << ")";
  }
  const OnlineEstimate& end = est.estimate();
  EXPECT_EQ(end.state, OnlineState::calibrated) << end.reason;
  EXPECT_EQ(est.counters().restarts, 0U) << "a passing disturbance restarted the estimator: " << end.reason;
}

TEST(OnlineEllipsoidOutliers, DisturbanceOfOnceTheFieldIsGatedAndLeavesTheBias) {
  disturbanceLeavesEstimate(1.0);
}
TEST(OnlineEllipsoidOutliers, DisturbanceOfTwiceTheFieldIsGatedAndLeavesTheBias) {
  disturbanceLeavesEstimate(2.0);
}
TEST(OnlineEllipsoidOutliers, DisturbanceOfThreeTimesTheFieldIsGatedAndLeavesTheBias) {
  disturbanceLeavesEstimate(3.0);
}

// --- drift --------------------------------------------------------------------------------------

/// Final |b̂ − b(t)| [µT] after 60 s of tumbling at the initial hard iron and 600 s during which
/// it drifts linearly by 0.2·|F| (continuous tumbling throughout).
double driftError(double forgetting_time_s, double* field_uT) {
  sim::ScenarioOptions so;
  so.base.seed = 29;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(660.0)};
  sim::ScenarioGenerator gen0 = makeScenario(so);
  const double field = gen0.mag().radius();
  *field_uT = field;
  sim::HardIronDrift drift;
  drift.t0_s = 60.0;
  drift.duration_s = 600.0;
  drift.delta_uT = 0.2 * field * Vec3(0.6, -0.48, 0.64);  // unit direction
  so.hard_iron_drift = drift;
  sim::ScenarioGenerator gen = makeScenario(so);
  OnlineEllipsoidOptions opt;
  opt.radius = field;
  opt.forgetting_time_s = forgetting_time_s;
  OnlineEllipsoid est(opt);
  Vec3 bias_now = Vec3::Zero();
  while (!gen.done()) {
    const sim::ScenarioStep step = gen.next();
    (void)est.update(step.sample.mag_uT, step.sample.t_ns);
    bias_now = step.mag_bias_uT;
  }
  EXPECT_TRUE(est.solve());
  EXPECT_TRUE(allFinite(est.estimate()));
  const double err = (est.estimate().cal.b - bias_now).norm();
  ::testing::Test::RecordProperty("bias_error_percent_of_field", std::to_string(100 * err / field));
  ::testing::Test::RecordProperty("rejected_gate", static_cast<int>(est.counters().rejected_gate));
  return err;
}

TEST(OnlineEllipsoidDrift, ForgettingTracksADriftingHardIron) {
  // Exponential forgetting with time constant τ is a weighted fit whose centre follows the
  // weighted mean of the drifting centre: a ramp of rate r is tracked with a lag τ·r. Here
  // r = 0.2·|F|/600 s and τ = 60 s, so the lag is 0.02·|F| (≈ 0.95 µT). The noise of the fit with
  // an effective window of 2τ·50 Hz = 6000 samples is ≈ 3σ/√6000 ≈ 0.04·σ per axis (σ = 5 % of |F|),
  // i.e. 0.2 % of |F|: so |error| < 0.03·|F| leaves a 50 % margin on the lag and > 5 noise σ.
  double field = 0;
  const double err = driftError(60.0, &field);
  EXPECT_LT(err, 0.03 * field) << "with τ = 60 s the bias error is " << err << " µT = "
                               << 100 * err / field << " % of |F|";
}

TEST(OnlineEllipsoidDrift, WithoutForgettingTheEstimateLagsFarBehind) {
  // Without forgetting the fit averages the whole history (60 s at b₀, 600 s of ramp): its centre
  // is near b₀ + 0.45·Δ, 0.55·Δ = 11 % of |F| behind — or further when the gate freezes it.
  double field = 0;
  const double err = driftError(0.0, &field);
  EXPECT_GT(err, 0.05 * field) << "without forgetting the bias error is only " << err << " µT";
}

TEST(OnlineEllipsoidDrift, AStepInTheHardIronBringsTheStateBackToConvergingAndIsReEstimated) {
  // Issue 3 requirement 2: "back to converging when new data disagree with the accepted
  // calibration, e.g. after the board was re-magnetised". A step of 0.5·|F| after 90 s of a
  // 150 s tumble. Only a minority of the samples after it fail the 5σ gate, so the gate run
  // cannot notice; the change detector (CUSUM of r²/σ̂² − 3 > 100) must, within a few seconds:
  // after the step E[r²/σ̂²] is of order (0.5·|F|/σ)²/3 ≈ 30 for σ = 5 % of |F|, so the CUSUM
  // gains tens per accepted sample and fires within a few dozen samples; without a change, r²/σ̂² ~ χ²(1)
  // gains only when r > √3·σ̂ and the 100 needs several consecutive > 5σ residuals (probability
  // far below 10⁻¹⁰ per sample). Then the estimator starts again and, with the 59 s of tumble
  // left, re-estimates the new hard iron.
  sim::ScenarioOptions so;
  so.base.seed = 31;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(150.0)};
  sim::ScenarioGenerator gen0 = makeScenario(so);
  const double field = gen0.mag().radius();
  sim::HardIronDrift step_change;
  step_change.t0_s = 90.0;
  step_change.duration_s = 0.02;  // one sample
  step_change.delta_uT = 0.5 * field * Vec3(0.0, 0.6, 0.8);
  so.hard_iron_drift = step_change;
  sim::ScenarioGenerator gen = makeScenario(so);
  OnlineEllipsoidOptions opt;
  opt.radius = field;
  OnlineEllipsoid est(opt);
  bool calibrated_before = false;
  std::int64_t left_calibrated_ns = -1;
  std::string reason_on_leaving;
  std::int64_t step_ns = -1;
  Vec3 bias_now = Vec3::Zero();
  while (!gen.done()) {
    const sim::ScenarioStep s = gen.next();
    bias_now = s.mag_bias_uT;
    if (gen.index() == 4500) {
      ASSERT_TRUE(est.solve());
      calibrated_before = est.estimate().state == OnlineState::calibrated;
      step_ns = s.sample.t_ns;
    }
    (void)est.update(s.sample.mag_uT, s.sample.t_ns);
    if (step_ns >= 0 && left_calibrated_ns < 0 && est.estimate().state != OnlineState::calibrated) {
      left_calibrated_ns = s.sample.t_ns;
      reason_on_leaving = est.estimate().reason;
    }
  }
  ASSERT_TRUE(est.solve()) << est.estimate().reason;
  ASSERT_TRUE(calibrated_before);
  const OnlineEstimate& e = est.estimate();
  const double delay_s = left_calibrated_ns < 0 ? -1.0 : 1e-9 * static_cast<double>(left_calibrated_ns - step_ns);
  ::testing::Test::RecordProperty("detection_delay_s", std::to_string(delay_s));
  ::testing::Test::RecordProperty("bias_error_after_uT", std::to_string((e.cal.b - bias_now).norm()));
  ASSERT_GE(left_calibrated_ns, 0) << "the re-magnetised board (|Δb| = " << 0.5 * field
                                   << " µT) never left 'calibrated'; " << est.counters().rejected_gate
                                   << " samples gated";
  EXPECT_LT(delay_s, 5.0) << "the change was noticed only " << delay_s << " s after the step";
  EXPECT_NE(reason_on_leaving.find("disagree"), std::string::npos) << reason_on_leaving;
  EXPECT_GE(est.counters().restarts, 1U);
  // Re-estimated: after ~59 s of tumble on the new hard iron the estimate is as good as a fresh
  // one: within 4 of its own standard deviations on every axis (a 4σ miss has probability 6·10⁻⁵).
  ASSERT_NE(e.state, OnlineState::collecting) << e.reason;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(e.cal.b(i) - bias_now(i)), 4.0 * e.bias_std(i))
        << "axis " << i << ": " << e.cal.b(i) << " µT against the new hard iron " << bias_now(i)
        << " µT (std " << e.bias_std(i) << ")";
  }
}

/// Restarts over `seeds` 150 s magnetometer tumbles whose white noise grows `factor` times at
/// 90 s while the hard iron stays; also checks that the final estimate is calibrated and near the bias.
std::uint64_t restartsWhenTheNoiseGrows(double factor, int seeds) {
  std::uint64_t restarts = 0;
  for (int k = 0; k < seeds; ++k) {
    sim::ScenarioOptions so;
    so.base.seed = 31 + static_cast<std::uint64_t>(k);
    so.base.rate_hz = 50.0;
    so.segments = {sim::Segment::tumble(150.0)};
    sim::ScenarioGenerator gen = makeScenario(so);
    const double sigma = gen.mag().noise_sigma;
    std::mt19937_64 rng(900 + static_cast<std::uint64_t>(k));
    std::normal_distribution<double> extra(0.0, sigma * std::sqrt(factor * factor - 1.0));
    OnlineEllipsoidOptions opt;
    opt.radius = gen.mag().radius();
    OnlineEllipsoid est(opt);
    Vec3 bias = Vec3::Zero();
    bool calibrated_before = false;
    while (!gen.done()) {
      const sim::ScenarioStep s = gen.next();
      bias = s.mag_bias_uT;
      Vec3 m = s.sample.mag_uT;
      if (gen.index() == 4500) calibrated_before = est.estimate().state == OnlineState::calibrated;
      if (gen.index() > 4500) m += Vec3(extra(rng), extra(rng), extra(rng));
      (void)est.update(m, s.sample.t_ns);
    }
    EXPECT_TRUE(calibrated_before) << "seed " << so.base.seed << ": not calibrated before the noise grew";
    restarts += est.counters().restarts;
    if (est.lastRestart()) ADD_FAILURE() << "seed " << so.base.seed << ": " << est.lastRestart()->reason;
    // The calibration kept still holds the bias. Not within its std: with two noise levels in one
    // window the ALS (one σ for all samples) is off by up to 2.3 % of the field here (seeds 31–33,
    // factors 2.5 and 4), where a restart on the noisy data alone would be no better.
    EXPECT_TRUE(est.solve()) << est.estimate().reason;
    const OnlineEstimate& e = est.estimate();
    EXPECT_EQ(e.state, OnlineState::calibrated) << e.reason;
    EXPECT_LT((e.cal.b - bias).norm(), 0.03 * opt.radius)
        << "seed " << so.base.seed << ": b " << e.cal.b.transpose() << " µT against " << bias.transpose() << " µT";
  }
  return restarts;
}

TEST(OnlineEllipsoidDrift, NoiseThatGrowsTwoAndAHalfTimesWithTheSameBiasIsNotAChange) {
  // Issue 18 (the jsantiago accel false alarm at 707.6 s: the hand shook harder, σ̂ 0.10 → 0.25 g,
  // the bias hardly moved). Every residual grows by the factor, so r²/σ̂² against the calmer σ̂
  // averages 6.25 and the CUSUM fires; the confirmation must judge the window against its own
  // noise level (after fitting it a bias step, which explains nothing here) and dismiss it. A
  // moved bias is what the step explains (the hard-iron step test above still restarts).
  EXPECT_EQ(restartsWhenTheNoiseGrows(2.5, 3), 0U);
}

TEST(OnlineEllipsoidDrift, NoiseThatGrowsFourTimesWithTheSameBiasIsNotAChange) {
  // As above, further from the calibration's σ̂ (r²/σ̂² averages 16).
  EXPECT_EQ(restartsWhenTheNoiseGrows(4.0, 3), 0U);
}

/// The magnetometer through `seconds` of tumbling while its hard iron walks as a Gauss–Markov
/// process of stationary σ = 3 % of |F| and τ = 300 s (the simulator's HardIronWalk); returns
/// the NEES mean over the seeds of the final estimate against the hard iron at the end.
double hardIronWalkNees(double bias_walk, int seeds) {
  double sum = 0.0;
  for (int k = 0; k < seeds; ++k) {
    sim::ScenarioOptions so;
    so.base.seed = 500 + static_cast<std::uint64_t>(k);
    so.base.rate_hz = 50.0;
    so.segments = {sim::Segment::tumble(600.0)};
    const double field = so.base.field_world_uT.norm();
    so.hard_iron_walk = sim::HardIronWalk{0.03 * field, 300.0};
    sim::ScenarioGenerator gen = makeScenario(so);
    OnlineEllipsoidOptions opt;
    opt.radius = gen.mag().radius();
    opt.bias_walk = bias_walk;
    opt.bias_wander = 0.03;
    OnlineEllipsoid est(opt);
    sim::ScenarioStep step;
    while (!gen.done()) {
      step = gen.next();
      (void)est.update(step.sample.mag_uT, step.sample.t_ns);
    }
    EXPECT_TRUE(est.solve());
    const Vec3 err = est.estimate().cal.b - step.mag_bias_uT;
    sum += err.dot(Eigen::LDLT<Mat3>(biasCov(est.estimate())).solve(err));
  }
  return sum / seeds;
}

TEST(OnlineEllipsoidDrift, TheDriftModelMakesTheBiasCovarianceHonestUnderAWalkingHardIron) {
  // Matched model: walk = σ·√(2/τ)/|F| = 0.03·√(2/300), wander = 0.03. The walk starts at 0
  // (not stationary), so the model is somewhat conservative. 10 seeds: 99.9 % band of the NEES
  // mean [1.2, 5.9]; without the model the errors are many reported stds.
  constexpr int kSeeds = 10;
  const double lo = chi2Quantile(3.0 * kSeeds, -kZ999) / kSeeds;
  const double hi = chi2Quantile(3.0 * kSeeds, kZ999) / kSeeds;
  const double matched = hardIronWalkNees(0.03 * std::sqrt(2.0 / 300.0), kSeeds);
  const double none = hardIronWalkNees(0.0, kSeeds);
  ::testing::Test::RecordProperty("nees_matched", std::to_string(matched));
  ::testing::Test::RecordProperty("nees_without_model", std::to_string(none));
  EXPECT_GT(matched, lo) << "band [" << lo << ", " << hi << "]";
  EXPECT_LT(matched, hi) << "band [" << lo << ", " << hi << "]";
  EXPECT_GT(none, hi) << "without the drift model the covariance should be over-confident";
}

// --- partial coverage ---------------------------------------------------------------------------

/// Rotation about the body x axis only, gravity perpendicular to it plus a wobble of ±wobble_deg:
/// the directions sweep a thin band around a great circle (noise σ = 5 %). Checks after every
/// 100 samples for 2 minutes at 50 Hz.
void thinBand(double wobble_deg) {
  sim::SensorTruth t;
  t.D << 1.05, 0.01, -0.02, 0.01, 0.95, 0.015, -0.02, 0.015, 1.02;
  t.b = Vec3(0.1, -0.15, 0.2);
  const double sigma = 0.05;
  const double pi = 3.14159265358979323846;
  std::mt19937_64 rng(41);
  std::normal_distribution<double> noise(0.0, sigma);
  const OnlineEllipsoidOptions opt;
  OnlineEllipsoid est(opt);
  int first_calibrated = -1;
  double max_coverage = 0;
  const int n = 6000;
  for (int k = 0; k < n; ++k) {
    const double t_s = k / 50.0;
    const double phi = 0.4 * pi * t_s;  // 0.2 rev/s about x
    const double wobble = wobble_deg * pi / 180.0 * std::sin(0.7 * t_s);
    const Vec3 v(std::sin(wobble), std::cos(wobble) * std::cos(phi), std::cos(wobble) * std::sin(phi));
    const Vec3 m = t.D * v + t.b + Vec3(noise(rng), noise(rng), noise(rng));
    (void)est.update(m, static_cast<std::int64_t>(k) * 20'000'000);
    if (k % 100 == 99) {
      (void)est.solve();
      ASSERT_TRUE(allFinite(est.estimate())) << "non-finite estimate after " << k + 1 << " samples";
      max_coverage = std::max(max_coverage, est.estimate().coverage);
      if (first_calibrated < 0 && est.estimate().state == OnlineState::calibrated) first_calibrated = k + 1;
    }
  }
  const OnlineEstimate& e = est.estimate();
  // A band around a great circle lies in 12 of the 54 cube-map cells (4 faces × 3): ≈ 22 %.
  EXPECT_LT(max_coverage, opt.calibrated_coverage)
      << "wobble " << wobble_deg << "°: a thin band reported as " << 100 * max_coverage
      << " % coverage (corrected with the estimate's own A, A(0,0) = " << e.cal.A(0, 0) << ")";
  EXPECT_EQ(first_calibrated, -1) << "wobble " << wobble_deg << "°: a thin band reported calibrated after "
                                  << first_calibrated << " samples";
  EXPECT_FALSE(e.reason.empty());
  // Never collapse: an observed direction keeps its size ...
  const Vec3 c_obs = e.cal.correct(t.D * Vec3(0, 1, 0) + t.b);
  EXPECT_NEAR(c_obs.norm(), 1.0, 0.1) << "wobble " << wobble_deg << "°: corrected norm of an observed direction";
  // ... and the unobserved axis is held near the prior (by default a sphere about 0 with the RMS
  // |m| of the data as radius: 1.04 g here, the truth is within 5 % of 1), not stretched or
  // squashed by the noise.
  const double unobserved_scale = (e.cal.A * t.D * Vec3::UnitX()).norm();
  EXPECT_NEAR(unobserved_scale, 1.0, 0.3)
      << "wobble " << wobble_deg << "°: |A·D·e_x| along the unobserved axis (prior: about 1)";
  // The bias along the axis of rotation is not determined by the data: its reported std must say
  // so (at least the 'calibrated' threshold 0.02 g), not claim a precision the data cannot give.
  EXPECT_GT(e.bias_std(0), opt.calibrated_bias_std)
      << "wobble " << wobble_deg << "°: bias std along the unobserved axis " << e.bias_std(0)
      << " g, bias estimate " << e.cal.b(0) << " g (truth " << t.b(0) << ")";
}

TEST(OnlineEllipsoidPartialCoverage, APlanarCircleNeverCollapsesAndIsNotCalibrated) {
  thinBand(0.0);
}

TEST(OnlineEllipsoidPartialCoverage, AThinBandNeverCollapsesAndIsNotCalibrated) {
  thinBand(3.0);
}

// --- bad input ----------------------------------------------------------------------------------

TEST(OnlineEllipsoidInput, NonFiniteSamplesAndNonIncreasingTimesAreRejectedAndLeaveTheState) {
  const sim::TumbleData tumble = smoothTumble(1200, 43);
  const auto& s = tumble.samples;
  OnlineEllipsoid clean;
  OnlineEllipsoid dirty;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  std::uint64_t bad = 0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    EXPECT_EQ(clean.update(s[k].accel_g, s[k].t_ns), dirty.update(s[k].accel_g, s[k].t_ns));
    if (k % 97 == 5) {
      const OnlineEstimate before = dirty.estimate();
      const std::int64_t t_next = s[k].t_ns + 1;  // a valid time: only the value is bad
      EXPECT_EQ(dirty.update(Vec3(nan, 0, 1), t_next), UpdateStatus::rejected_nonfinite);
      EXPECT_EQ(dirty.update(Vec3(0, inf, 1), t_next), UpdateStatus::rejected_nonfinite);
      EXPECT_EQ(dirty.update(Vec3(0, 0, -inf), t_next), UpdateStatus::rejected_nonfinite);
      EXPECT_EQ(dirty.update(s[k].accel_g, s[k].t_ns), UpdateStatus::rejected_nonfinite)
          << "a repeated time stamp";
      EXPECT_EQ(dirty.update(s[k].accel_g, s[k].t_ns - 1'000'000), UpdateStatus::rejected_nonfinite)
          << "a time stamp going back";
      bad += 5;
      EXPECT_EQ(dirty.estimate().cal.b, before.cal.b);
      EXPECT_EQ(dirty.estimate().covariance, before.covariance);
      EXPECT_EQ(dirty.estimate().state, before.state);
    }
  }
  EXPECT_EQ(dirty.counters().rejected_nonfinite, bad);
  EXPECT_EQ(clean.counters().rejected_nonfinite, 0U);
  EXPECT_EQ(dirty.counters().applied, clean.counters().applied);
  EXPECT_EQ(dirty.counters().rejected_still, clean.counters().rejected_still);
  ASSERT_TRUE(clean.solve());
  ASSERT_TRUE(dirty.solve());
  // The rejected samples left no trace at all: the two estimators agree bit for bit.
  EXPECT_EQ(dirty.estimate().cal.A, clean.estimate().cal.A);
  EXPECT_EQ(dirty.estimate().cal.b, clean.estimate().cal.b);
  EXPECT_EQ(dirty.estimate().covariance, clean.estimate().covariance);
  EXPECT_EQ(dirty.estimate().coverage, clean.estimate().coverage);
}

/// Every field of two saved states, exactly; the counters but rejected_nonfinite, which the
/// caller checks.
void expectSameState(const OnlineEllipsoidState& a, const OnlineEllipsoidState& b) {
  EXPECT_EQ(a.initialised, b.initialised);
  ASSERT_EQ(a.start.size(), b.start.size());
  for (std::size_t i = 0; i < a.start.size(); ++i) EXPECT_EQ(a.start[i], b.start[i]);
  EXPECT_EQ(a.origin, b.origin);
  EXPECT_EQ(a.scale, b.scale);
  EXPECT_EQ(a.moments, b.moments);
  EXPECT_EQ(a.gated_in_a_row, b.gated_in_a_row);
  EXPECT_EQ(a.undetermined, b.undetermined);
  EXPECT_EQ(a.direction_spread, b.direction_spread);
  EXPECT_EQ(a.weight_sum, b.weight_sum);
  EXPECT_EQ(a.last_t_ns, b.last_t_ns);
  EXPECT_EQ(a.have_t, b.have_t);
  EXPECT_EQ(a.since_solve, b.since_solve);
  ASSERT_EQ(a.ring.size(), b.ring.size());
  for (std::size_t i = 0; i < a.ring.size(); ++i) EXPECT_EQ(a.ring[i], b.ring[i]);
  EXPECT_EQ(a.ring_head, b.ring_head);
  EXPECT_EQ(a.sum_recent, b.sum_recent);
  EXPECT_EQ(a.sum_older, b.sum_older);
  EXPECT_EQ(a.cells, b.cells);
  EXPECT_EQ(a.have_estimate, b.have_estimate);
  EXPECT_EQ(a.theta, b.theta);
  EXPECT_EQ(a.s2_last, b.s2_last);
  EXPECT_EQ(a.v_last, b.v_last);
  EXPECT_EQ(a.gate_fast_sq, b.gate_fast_sq);
  EXPECT_EQ(a.s2_sensor, b.s2_sensor);
  EXPECT_EQ(a.change_cusum, b.change_cusum);
  EXPECT_EQ(a.drift_e, b.drift_e);
  EXPECT_EQ(a.drift_g, b.drift_g);
  EXPECT_EQ(a.drift_var, b.drift_var);
  EXPECT_EQ(a.estimate.state, b.estimate.state);
  EXPECT_EQ(a.estimate.cal.A, b.estimate.cal.A);
  EXPECT_EQ(a.estimate.cal.b, b.estimate.cal.b);
  EXPECT_EQ(a.estimate.covariance, b.estimate.covariance);
  EXPECT_EQ(a.estimate.bias_std, b.estimate.bias_std);
  EXPECT_EQ(a.estimate.noise_sigma, b.estimate.noise_sigma);
  EXPECT_EQ(a.estimate.coverage, b.estimate.coverage);
  EXPECT_EQ(a.estimate.samples, b.estimate.samples);
  EXPECT_EQ(a.estimate.reason, b.estimate.reason);
  EXPECT_EQ(a.counters.applied, b.counters.applied);
  EXPECT_EQ(a.counters.rejected_still, b.counters.rejected_still);
  EXPECT_EQ(a.counters.rejected_gate, b.counters.rejected_gate);
  EXPECT_EQ(a.counters.solves, b.counters.solves);
  EXPECT_EQ(a.counters.failed_solves, b.counters.failed_solves);
  EXPECT_EQ(a.counters.restarts, b.counters.restarts);
  EXPECT_EQ(a.counters.drift_refreshes, b.counters.drift_refreshes);
  EXPECT_EQ(a.change_suspect_t_ns, b.change_suspect_t_ns);
  EXPECT_EQ(a.change_peak, b.change_peak);
  EXPECT_EQ(a.change_window, b.change_window);
  EXPECT_EQ(a.change_cells, b.change_cells);
  EXPECT_EQ(a.change_fit, b.change_fit);
}

bool stateFinite(const OnlineEllipsoidState& s) {
  bool ok = s.origin.allFinite() && std::isfinite(s.scale) && s.theta.allFinite() && s.v_last.allFinite() &&
            s.sum_recent.allFinite() && s.sum_older.allFinite() && allFinite(s.estimate);
  for (double m : s.moments) ok = ok && std::isfinite(m);
  for (const Vec3& v : s.ring) ok = ok && v.allFinite();
  return ok;
}

TEST(OnlineEllipsoidDrift, AStateSavedWhileAChangeIsBeingConfirmedContinuesExactly) {
  // Issue 18: a CUSUM alarm is confirmed on the next change_confirm samples before the estimator
  // restarts; that pending check is part of the saved state. The hard-iron step of the test
  // above: saved on the first sample of the check and restored into a fresh estimator, the copy
  // must confirm the change on the same sample and end bit-identical to the original.
  sim::ScenarioOptions so;
  so.base.seed = 31;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(120.0)};
  const double field = makeScenario(so).mag().radius();
  sim::HardIronDrift step_change;
  step_change.t0_s = 90.0;
  step_change.duration_s = 0.02;
  step_change.delta_uT = 0.5 * field * Vec3(0.0, 0.6, 0.8);
  so.hard_iron_drift = step_change;
  sim::ScenarioGenerator gen = makeScenario(so);
  OnlineEllipsoidOptions opt;
  opt.radius = field;
  OnlineEllipsoid est(opt);
  std::optional<OnlineEllipsoid> copy;
  while (!gen.done()) {
    const sim::ScenarioStep s = gen.next();
    (void)est.update(s.sample.mag_uT, s.sample.t_ns);
    if (copy) {
      (void)copy->update(s.sample.mag_uT, s.sample.t_ns);
    } else if (est.saveState().change_suspect_t_ns) {
      const OnlineEllipsoidState saved = est.saveState();
      EXPECT_EQ(est.counters().restarts, 0U) << "restarted before the check";
      EXPECT_FALSE(saved.change_window.empty());
      copy.emplace(opt);
      ASSERT_EQ(copy->restoreState(saved), std::nullopt);
    }
  }
  ASSERT_TRUE(copy.has_value()) << "the change detector never fired";
  EXPECT_EQ(est.counters().restarts, 1U);
  expectSameState(est.saveState(), copy->saveState());
  ASSERT_TRUE(est.lastRestart().has_value());
  EXPECT_EQ(est.lastRestart()->cause, RestartCause::change);
  EXPECT_NE(est.lastRestart()->reason.find("median"), std::string::npos) << est.lastRestart()->reason;
}

TEST(OnlineEllipsoidInput, HugeFiniteSamplesIntoACalibratedSensorAreRejectedAndLeaveTheStateBitIdentical) {
  // Issue 17: one raw value of 1e80 (1e160 into a long-calibrated sensor) overflowed the power
  // sums to infinity, and the saved state could not be loaded again. Such a sample is now
  // rejected as non-finite before anything changes.
  const sim::TumbleData tumble = smoothTumble(3000, 5);
  const auto& s = tumble.samples;
  OnlineEllipsoid est;
  for (const Sample& x : s) (void)est.update(x.accel_g, x.t_ns);
  ASSERT_EQ(est.estimate().state, OnlineState::calibrated) << est.estimate().reason;
  std::int64_t t = s.back().t_ns;
  for (const double v : {1e80, -1e160, 1e200, 1e300, 1e306, std::numeric_limits<double>::max()}) {
    const OnlineEllipsoidState before = est.saveState();
    t += 20'000'000;
    EXPECT_EQ(est.update(Vec3(0.1, v, 0.3), t), UpdateStatus::rejected_nonfinite) << v;
    const OnlineEllipsoidState after = est.saveState();
    expectSameState(after, before);
    EXPECT_EQ(after.counters.rejected_nonfinite, before.counters.rejected_nonfinite + 1) << v;
    EXPECT_TRUE(stateFinite(after)) << v;
    ASSERT_TRUE(est.solve());
    EXPECT_TRUE(allFinite(est.estimate()));
  }
}

TEST(OnlineEllipsoidInput, HugeFiniteSamplesAtTheStartLeaveEveryStatisticFinite) {
  // Into the start window (held, then rejected there) and into a converging estimator.
  const sim::TumbleData tumble = smoothTumble(3000, 6);
  const auto& s = tumble.samples;
  for (const std::size_t at : {std::size_t{0}, std::size_t{4}, std::size_t{60}, std::size_t{200}}) {
    OnlineEllipsoid est;
    for (std::size_t k = 0; k < s.size(); ++k) {
      (void)est.update(k == at ? Vec3(1e80, -1e160, 3.0) : s[k].accel_g, s[k].t_ns);
      if (k == at) {
        EXPECT_TRUE(stateFinite(est.saveState())) << "after the huge sample at " << at;
      }
    }
    ASSERT_TRUE(est.solve());
    EXPECT_TRUE(stateFinite(est.saveState())) << at;
    EXPECT_EQ(est.counters().rejected_nonfinite + est.counters().rejected_gate, 1U) << at;
    EXPECT_EQ(est.estimate().state, OnlineState::calibrated) << at << ": " << est.estimate().reason;
  }
}

// --- robust start -------------------------------------------------------------------------------

struct FinalFit {
  Vec9 theta = Vec9::Zero();  ///< (b, T) as packEllipsoid
  Vec9 sd = Vec9::Zero();     ///< √diag of the reported covariance of θ
  OnlineState state = OnlineState::collecting;
  OnlineCounters counters;
};

FinalFit fitStream(const std::vector<Vec3>& m, const std::vector<std::int64_t>& t, double radius) {
  OnlineEllipsoidOptions opt;
  opt.radius = radius;
  OnlineEllipsoid est(opt);
  for (std::size_t k = 0; k < m.size(); ++k) (void)est.update(m[k], t[k]);
  EXPECT_TRUE(est.solve()) << est.estimate().reason;
  const OnlineEstimate& e = est.estimate();
  EXPECT_TRUE(allFinite(e));
  FinalFit f;
  f.theta = packEllipsoid(e.cal.A / e.cal.radius, e.cal.b);
  f.sd = e.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
  f.state = e.state;
  f.counters = est.counters();
  return f;
}

/// max_i |θ_i − θ_clean,i| / sd_clean,i over b and T.
double moveInStd(const FinalFit& f, const FinalFit& clean) {
  return (f.theta - clean.theta).cwiseQuotient(clean.sd).cwiseAbs().maxCoeff();
}

/// The 60 s smooth tumble of the accelerometer (sensor 0) or the magnetometer (1), clean and
/// with `spoil` applied; the final calibration's move in units of the clean run's std.
template <class Spoil>
double outlierMove(std::uint64_t seed, int sensor, Spoil spoil, FinalFit* out = nullptr) {
  const sim::TumbleData d = smoothTumble(3000, seed);
  const double radius = sensor == 0 ? d.accel.v_world.norm() : d.mag.v_world.norm();
  std::vector<Vec3> m;
  std::vector<std::int64_t> t;
  for (const Sample& x : d.samples) {
    m.push_back(sensor == 0 ? x.accel_g : x.mag_uT);
    t.push_back(x.t_ns);
  }
  const FinalFit clean = fitStream(m, t, radius);
  EXPECT_EQ(clean.state, OnlineState::calibrated);
  spoil(m, radius);
  const FinalFit f = fitStream(m, t, radius);
  if (out != nullptr) *out = f;
  return moveInStd(f, clean);
}

TEST(OnlineEllipsoidRobustStart, OneHugeOrModerateOutlierAnywhereMovesTheCalibrationLessThanItsStd) {
  // Issue 17: one 1e10 sample as the 5th left the accelerometer uncalibrated for good (b off by
  // 270 std, T by 500); a 10×-radius one by up to 3·10⁴ std. Positions: the first sample, the
  // 5th, the last of the start window (the first solve), just after it, mid-run, the last
  // second. Measured after the fix: at most 0.06 std over these seeds.
  for (const std::uint64_t seed : {1U, 2U, 3U}) {
    for (const int sensor : {0, 1}) {
      for (const std::size_t at : {std::size_t{0}, std::size_t{4}, std::size_t{49}, std::size_t{60},
                                   std::size_t{1500}, std::size_t{2970}}) {
        const double huge = outlierMove(seed, sensor, [at](std::vector<Vec3>& m, double) {
          m[at] = Vec3(1e10, -3e9, 2e9);
        });
        EXPECT_LT(huge, 1.0) << "1e10 at sample " << at << ", seed " << seed << ", sensor " << sensor;
        const double moderate = outlierMove(seed, sensor, [at](std::vector<Vec3>& m, double r) {
          m[at] += 10.0 * r * Vec3(0.6, -0.48, 0.64);
        });
        EXPECT_LT(moderate, 1.0) << "10 radii at sample " << at << ", seed " << seed << ", sensor " << sensor;
      }
    }
  }
}

TEST(OnlineEllipsoidRobustStart, TenPercentOfSamplesScaledByAMillionLeaveTheCalibrationWithinTwoStd) {
  // 10 % of the samples, at random, scaled ×10⁶ (before: b off by 3·10⁸ std). The start window's
  // median rule and the magnitude gate reject them; what is left is a clean run with 90 % of
  // the samples (measured: at most 0.75 std from the clean run's calibration).
  for (const std::uint64_t seed : {1U, 2U, 3U}) {
    for (const int sensor : {0, 1}) {
      FinalFit f;
      const double move = outlierMove(
          seed, sensor,
          [seed](std::vector<Vec3>& m, double) {
            std::mt19937_64 rng(seed);
            std::uniform_real_distribution<double> u(0.0, 1.0);
            for (Vec3& v : m) {
              if (u(rng) < 0.1) v *= 1e6;
            }
          },
          &f);
      EXPECT_LT(move, 2.0) << "seed " << seed << ", sensor " << sensor;
      EXPECT_EQ(f.state, OnlineState::calibrated);
      EXPECT_GT(f.counters.rejected_gate, 250U);
      EXPECT_EQ(f.counters.restarts, 0U);
    }
  }
}

TEST(OnlineEllipsoidRobustStart, AScaledBurstAtTheStartIsLeftByARestartAndNotKeptForGood) {
  // The first 300 samples (6 s) ×10⁶: indistinguishable from the sensor at the start, so the
  // estimator starts on them; the clean samples after fail the magnitude gate (far below the
  // RMS |m| of the accepted ones), and reset_after_gated of them in a row restart it on clean
  // data (before: calibrated never, b off by 10⁸ std). Measured: 0.4–2.2 std from the clean run.
  for (const std::uint64_t seed : {1U, 2U, 3U}) {
    for (const int sensor : {0, 1}) {
      FinalFit f;
      const double move = outlierMove(
          seed, sensor,
          [](std::vector<Vec3>& m, double) {
            for (std::size_t k = 0; k < 300; ++k) m[k] *= 1e6;
          },
          &f);
      EXPECT_EQ(f.counters.restarts, 1U) << "seed " << seed << ", sensor " << sensor;
      EXPECT_EQ(f.state, OnlineState::calibrated) << "seed " << seed << ", sensor " << sensor;
      EXPECT_LT(move, 4.0) << "seed " << seed << ", sensor " << sensor;
    }
  }
}

TEST(OnlineEllipsoidRobustStart, AStateSavedInTheStartWindowContinuesExactly) {
  const sim::TumbleData tumble = smoothTumble(600, 8);
  const auto& s = tumble.samples;
  OnlineEllipsoid whole;
  OnlineEllipsoid first;
  for (std::size_t k = 0; k < 30; ++k) {
    (void)whole.update(s[k].accel_g, s[k].t_ns);
    EXPECT_EQ(first.update(s[k].accel_g, s[k].t_ns), UpdateStatus::held);
  }
  const OnlineEllipsoidState mid = first.saveState();
  EXPECT_FALSE(mid.initialised);
  EXPECT_EQ(mid.start.size(), 30U);
  OnlineEllipsoid second;
  ASSERT_FALSE(second.restoreState(mid).has_value());
  for (std::size_t k = 30; k < s.size(); ++k) {
    (void)whole.update(s[k].accel_g, s[k].t_ns);
    (void)second.update(s[k].accel_g, s[k].t_ns);
  }
  expectSameState(second.saveState(), whole.saveState());
  // A start window after the start, or a non-finite sample in it, is refused.
  OnlineEllipsoidState bad = whole.saveState();
  bad.start.push_back(Vec3::Ones());
  EXPECT_TRUE(OnlineEllipsoid().restoreState(bad).has_value());
  bad = mid;
  bad.start[3].x() = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(OnlineEllipsoid().restoreState(bad).has_value());
}

TEST(OnlineEllipsoidInput, BeforeAnySampleThereIsNoEstimateAndTheReasonSaysSo) {
  OnlineEllipsoid est;
  EXPECT_EQ(est.estimate().state, OnlineState::collecting);
  EXPECT_FALSE(est.estimate().reason.empty());
  EXPECT_FALSE(est.solve());
  EXPECT_EQ(est.estimate().state, OnlineState::collecting);
}

// --- options ------------------------------------------------------------------------------------

TEST(OnlineEllipsoidOptions, DefaultsAreValid) {
  const auto why = OnlineEllipsoidOptions{}.validate();
  EXPECT_FALSE(why.has_value()) << *why;
}

TEST(OnlineEllipsoidOptions, ValidateSaysWhichOptionIsWrong) {
  struct Bad {
    void (*set)(OnlineEllipsoidOptions&);
    const char* word;  ///< expected in the message
  };
  const Bad cases[] = {
      {[](OnlineEllipsoidOptions& o) { o.radius = 0.0; }, "radius"},
      {[](OnlineEllipsoidOptions& o) { o.radius = std::numeric_limits<double>::infinity(); }, "radius"},
      {[](OnlineEllipsoidOptions& o) { o.forgetting_time_s = -1.0; }, "forgetting"},
      {[](OnlineEllipsoidOptions& o) { o.still_window = 1; }, "window"},
      {[](OnlineEllipsoidOptions& o) { o.still_window = 257; }, "window"},
      {[](OnlineEllipsoidOptions& o) { o.still_sigmas = -1.0; }, "still"},
      {[](OnlineEllipsoidOptions& o) { o.gate_sigmas = -1.0; }, "gate"},
      {[](OnlineEllipsoidOptions& o) { o.solve_interval = 0; }, "interval"},
      {[](OnlineEllipsoidOptions& o) { o.min_samples = 5; }, "samples"},
      {[](OnlineEllipsoidOptions& o) { o.initial_noise_fraction = 0.0; }, "noise"},
      {[](OnlineEllipsoidOptions& o) { o.prior_weight = 0.0; }, "prior"},
      {[](OnlineEllipsoidOptions& o) { o.calibrated_bias_std = 0.0; }, "bias"},
      {[](OnlineEllipsoidOptions& o) { o.change_level = 0.5; }, "change level"},
      {[](OnlineEllipsoidOptions& o) { o.change_threshold = 0.0; }, "change threshold"},
      {[](OnlineEllipsoidOptions& o) { o.forgetting_time_s = std::numeric_limits<double>::quiet_NaN(); },
       "forgetting"},
  };
  for (const Bad& c : cases) {
    OnlineEllipsoidOptions o;
    c.set(o);
    const auto why = o.validate();
    ASSERT_TRUE(why.has_value()) << "accepted an invalid option (expected a message about '" << c.word << "')";
    EXPECT_NE(why->find(c.word), std::string::npos) << "message '" << *why << "' does not name " << c.word;
  }
}

TEST(OnlineEllipsoidOptions, CreateRefusesAStillWindowOutsideTheRingNamingIt) {
  for (int w : {0, 1, OnlineEllipsoidOptions::kMaxStillWindow + 1}) {
    OnlineEllipsoidOptions o;
    o.still_window = w;
    const auto r = OnlineEllipsoid::create(o);
    ASSERT_FALSE(r.ok()) << "still_window = " << w << " accepted";
    EXPECT_NE(r.error().find("still_window"), std::string::npos) << r.error();
    EXPECT_NE(r.error().find(std::to_string(w)), std::string::npos) << r.error();
  }
}

TEST(OnlineEllipsoidOptions, CreateRefusesWhatValidateRefuses) {
  OnlineEllipsoidOptions o;
  o.prior_weight = 0.0;
  const auto r = OnlineEllipsoid::create(o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), *o.validate());
  EXPECT_TRUE(OnlineEllipsoid::create().ok());
}

TEST(OnlineEllipsoidOptions, TheLargestStillWindowWorksOnASimulatedStream) {
  // still_window = 256 fills the whole stillness ring (2 × 256 samples): a tumble calibrates,
  // and the still minute after it is recognised as still.
  sim::ScenarioOptions so;
  so.base.seed = 23;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(120.0), sim::Segment::still(60.0)};
  sim::ScenarioGenerator gen = makeScenario(so);
  const std::size_t tumble_samples = gen.spans()[0].count;
  OnlineEllipsoidOptions o;
  o.still_window = OnlineEllipsoidOptions::kMaxStillWindow;
  auto created = OnlineEllipsoid::create(o);
  ASSERT_TRUE(created.ok()) << created.error();
  OnlineEllipsoid est = std::move(created).value();
  std::uint64_t still_samples = 0, still_rejected = 0;
  while (!gen.done()) {
    const sim::ScenarioStep step = gen.next();
    const UpdateStatus st = est.update(step.sample.accel_g, step.sample.t_ns);
    if (gen.index() == tumble_samples) {
      ASSERT_TRUE(est.solve()) << est.estimate().reason;
      EXPECT_EQ(est.estimate().state, OnlineState::calibrated) << est.estimate().reason;
    }
    if (step.kind == sim::SegmentKind::still) {
      ++still_samples;
      still_rejected += st == UpdateStatus::rejected_still ? 1 : 0;
    }
  }
  ASSERT_TRUE(est.solve());
  EXPECT_TRUE(allFinite(est.estimate()));
  EXPECT_EQ(est.estimate().state, OnlineState::calibrated) << est.estimate().reason;
  // After two windows (512 samples, 10 s) of rest the samples are recognised as still.
  EXPECT_GT(still_rejected, still_samples / 2) << still_rejected << " of " << still_samples;
}

TEST(OnlineEllipsoidOptions, ValidateRejectsCoverageThresholdsOutsideTheirRange) {
  // A coverage threshold above 1 can never be met, and a cell weight of 0 counts every cell as
  // seen (coverage 100 % from the first sample): both are wrong options validate() should name.
  OnlineEllipsoidOptions o;
  o.calibrated_coverage = 1.5;
  EXPECT_TRUE(o.validate().has_value()) << "calibrated_coverage = 1.5 (a fraction) accepted";
  o = {};
  o.calibrated_coverage = -0.1;
  EXPECT_TRUE(o.validate().has_value()) << "calibrated_coverage = -0.1 accepted";
  o = {};
  o.coverage_min_weight = 0.0;
  EXPECT_TRUE(o.validate().has_value()) << "coverage_min_weight = 0 accepted";
  o = {};
  o.prior = EllipsoidCalibration{Mat3::Zero(), Vec3::Zero(), 1.0};
  EXPECT_TRUE(o.validate().has_value()) << "a singular prior ellipsoid (A = 0) accepted";
}

}  // namespace
}  // namespace imucal
