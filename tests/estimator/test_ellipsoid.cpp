// Batch ellipsoid fits: lab (Dorveaux), mle (geometric), naive; checked against simulated truth.
#include <gtest/gtest.h>

#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/ellipsoid_mle.hpp>
#include <imucal/estimator/statistics.hpp>
#include <imucal/simulation/tumble.hpp>

#include <cmath>
#include <limits>
#include <random>

#include "crb_reference.hpp"
#include "eigen_near.hpp"

namespace imucal {
namespace {

struct Case {
  std::vector<Vec3> m;       // accelerometer readings [g]
  sim::SensorTruth truth;
  std::vector<Vec3> v_true;  // noise-free body vectors [g]
};

Case simulateAccel(std::uint64_t seed, std::size_t n, sim::Coverage coverage,
                   double noise_fraction = 0.05, bool quantise = true) {
  sim::TumbleOptions o;
  o.samples = n;
  o.seed = seed;
  o.coverage = coverage;
  o.noise_fraction = noise_fraction;
  o.quantise = quantise;
  auto data = sim::simulateTumble(o);
  EXPECT_TRUE(data.ok());
  Case c;
  for (const Sample& s : data.value().samples) c.m.push_back(s.accel_g);
  c.truth = data.value().accel;
  c.v_true = data.value().accel_body_true;
  return c;
}

double biasCrbRms(const Case& c) {
  return std::sqrt(test::biasCramerRao(c.truth.D, c.v_true, c.truth.noise_sigma).trace());
}

TEST(EllipsoidResidual, GradientMatchesCentralDifferences) {
  Mat3 T;
  T << 1.1, 0.05, -0.02, 0.05, 0.9, 0.03, -0.02, 0.03, 1.05;
  const Vec9 theta = packEllipsoid(T, Vec3(0.2, -0.1, 0.3));
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nd;
  for (int trial = 0; trial < 20; ++trial) {
    const Vec3 m(nd(rng), nd(rng), nd(rng));
    Vec9 analytic;
    (void)ellipsoidResidual(theta, m, &analytic);
    Vec9 numeric;
    for (int i = 0; i < 9; ++i) {
      const double h = 1e-6;
      Vec9 tp = theta;
      Vec9 tm = theta;
      tp(i) += h;
      tm(i) -= h;
      numeric(i) = (ellipsoidResidual(tp, m) - ellipsoidResidual(tm, m)) / (2 * h);
    }
    EXPECT_MATRIX_NEAR(analytic, numeric, 1e-7);
  }
}

TEST(EllipsoidResidual, IsTheSignedDistanceForASphere) {
  const Vec3 c(1.0, 2.0, -0.5);
  const Vec9 theta = packEllipsoid(Mat3::Identity() / 3.0, c);
  EXPECT_NEAR(ellipsoidResidual(theta, c + Vec3(0, 0, 4.0)), 1.0, 1e-12);
  EXPECT_NEAR(ellipsoidResidual(theta, c + Vec3(1.0, 1.0, 1.0)), std::sqrt(3.0) - 3.0, 1e-12);
}

TEST(EllipsoidFit, EveryMethodIsExactOnNoiseFreeSphere) {
  // Noise-free points on a known sphere: lab and mle must reproduce it; naive too (no coupling).
  sim::TumbleOptions o;
  o.samples = 500;
  o.seed = 3;
  o.noise_fraction = 0;
  o.quantise = false;
  sim::SensorTruth t;
  t.D = Vec3(1.1, 0.9, 1.05).asDiagonal();
  t.b = Vec3(0.1, -0.2, 0.05);
  t.v_world = Vec3::UnitZ();
  o.accel_truth = t;
  auto data = sim::simulateTumble(o);
  ASSERT_TRUE(data.ok());
  std::vector<Vec3> m;
  for (const Sample& s : data.value().samples) m.push_back(s.accel_g);
  // The lab iteration converges linearly: give it enough iterations to reach 1e-8.
  for (auto method : {EllipsoidMethod::lab, EllipsoidMethod::mle}) {
    auto fit = fitEllipsoid(m, method, {.lab_iterations = 200});
    ASSERT_TRUE(fit.ok()) << name(method) << ": " << fit.error().message;
    EXPECT_MATRIX_NEAR(fit.value().cal.b, t.b, 1e-8) << name(method);
    EXPECT_LT(rotationFreeMatrixError(fit.value().cal.atilde(), t.D, 1.0), 1e-8) << name(method);
    EXPECT_LT(fit.value().residual_rms, 1e-8) << name(method);
  }
  auto naive = fitEllipsoid(m, EllipsoidMethod::naive, {.naive_percentile = 0.0});
  ASSERT_TRUE(naive.ok());
  // Extremes of 500 random directions approach the axes' ends only to O(1/N): a loose bound.
  EXPECT_MATRIX_NEAR(naive.value().cal.b, t.b, 0.02);
}

TEST(EllipsoidFit, MleBiasErrorNearCramerRaoOnLabCase) {
  // Few-seed version of the efficiency study (bench/study_ellipsoid_efficiency): the RMS bias
  // error over 8 seeds × 3 axes (24 squared errors) of an efficient estimator exceeds 1.46× the
  // bound with probability < 0.1 % (χ²₂₄); lab and naive are not asserted efficient.
  double sum_sq = 0;
  double sum_crb = 0;
  double sum_reported = 0;
  const int seeds = 8;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Case c = simulateAccel(static_cast<std::uint64_t>(seed), 1000, sim::Coverage::full);
    auto fit = fitEllipsoid(c.m, EllipsoidMethod::mle);
    ASSERT_TRUE(fit.ok()) << fit.error().message;
    sum_sq += (fit.value().cal.b - c.truth.b).squaredNorm();
    const double crb = biasCrbRms(c);
    sum_crb += crb * crb;
    sum_reported += fit.value().bias_std.squaredNorm();
  }
  const double ratio = std::sqrt(sum_sq / sum_crb);
  EXPECT_LT(ratio, 1.46);
  EXPECT_GT(ratio, 0.5);
  // Bias floor for a near-sphere with full coverage: 3σ/√N (σ = 0.05 g, N = 1000).
  EXPECT_NEAR(std::sqrt(sum_crb / seeds), 3 * 0.05 / std::sqrt(1000.0), 0.15 * 3 * 0.05 / std::sqrt(1000.0));
  // The reported standard deviations are honest: within 10 % of the bound on average.
  EXPECT_NEAR(std::sqrt(sum_reported / sum_crb), 1.0, 0.1);
}

TEST(EllipsoidFit, MleDoesNotCollapseOnHemisphere) {
  double sum_sq = 0;
  double sum_crb = 0;
  for (int seed = 11; seed <= 16; ++seed) {
    const Case c = simulateAccel(static_cast<std::uint64_t>(seed), 1000, sim::Coverage::hemisphere);
    auto fit = fitEllipsoid(c.m, EllipsoidMethod::mle);
    ASSERT_TRUE(fit.ok()) << fit.error().message;
    // The corrected data keep the true size: the scale of A·D stays near 1.
    const double scale_error = rotationFreeMatrixError(fit.value().cal.atilde(), c.truth.D, 1.0);
    EXPECT_LT(scale_error, 0.05) << "seed " << seed;
    sum_sq += (fit.value().cal.b - c.truth.b).squaredNorm();
    const double crb = biasCrbRms(c);
    sum_crb += crb * crb;
  }
  // 18 squared errors: an efficient estimator exceeds 1.55× with probability < 0.1 % (χ²₁₈).
  EXPECT_LT(std::sqrt(sum_sq / sum_crb), 1.55 * 1.25);
}

TEST(EllipsoidFit, NoiseBiasCorrectionRemovesInflationOfTheSize) {
  // At σ = 10 % the least-squares surface is inflated by σ²/ρ (1 %); the correction removes it.
  // Mean log-size of the corrected data over 10 seeds of N = 3000: its standard error is about
  // 0.1/√(2·3000·10)·√2 ≈ 0.0006, so 0.003 is five of them.
  auto meanLogSize = [](bool correct) {
    double sum = 0;
    for (int seed = 21; seed <= 30; ++seed) {
      const Case c = simulateAccel(static_cast<std::uint64_t>(seed), 3000, sim::Coverage::full, 0.10, false);
      EllipsoidFitOptions o;
      o.correct_noise_bias = correct;
      auto fit = fitEllipsoid(c.m, EllipsoidMethod::mle, o);
      EXPECT_TRUE(fit.ok());
      // Size of the fitted ellipsoid against the truth: log det(A·D)/3 is 0 when exact.
      sum += std::log(std::abs((fit.value().cal.atilde() * c.truth.D).determinant())) / 3.0;
    }
    return sum / 10.0;
  };
  EXPECT_NEAR(meanLogSize(true), 0.0, 0.003);
  EXPECT_NEAR(meanLogSize(false), -0.01, 0.003);  // A too small by σ²/ρ² = 1 %
}

TEST(EllipsoidFit, LabAndMleAgreeOnLabCaseWithinTheNoise) {
  const Case c = simulateAccel(5, 2000, sim::Coverage::full);
  auto lab = fitEllipsoid(c.m, EllipsoidMethod::lab);
  auto mle = fitEllipsoid(c.m, EllipsoidMethod::mle);
  ASSERT_TRUE(lab.ok());
  ASSERT_TRUE(mle.ok());
  const double crb = biasCrbRms(c);
  EXPECT_LT((lab.value().cal.b - c.truth.b).norm(), 5 * crb);
  EXPECT_LT((mle.value().cal.b - c.truth.b).norm(), 5 * crb);
  // Corrected norms: mean 1 g, std about σ = 0.05 g for both.
  for (const auto* fit : {&lab.value(), &mle.value()}) {
    const NormStats st = normStats(c.m, fit->cal);
    EXPECT_NEAR(st.mean, 1.0, 0.01) << name(fit->method);
    EXPECT_NEAR(st.std, 0.05, 0.005) << name(fit->method);
  }
}

TEST(EllipsoidFit, RadiusScalesTheCorrectionAndLabFormIsRadiusFree) {
  const Case c = simulateAccel(6, 500, sim::Coverage::full);
  auto unit = fitEllipsoid(c.m, EllipsoidMethod::mle);
  auto scaled = fitEllipsoid(c.m, EllipsoidMethod::mle, {.radius = 9.81});
  ASSERT_TRUE(unit.ok());
  ASSERT_TRUE(scaled.ok());
  EXPECT_MATRIX_NEAR(scaled.value().cal.A, 9.81 * unit.value().cal.A, 1e-9);
  EXPECT_MATRIX_NEAR(scaled.value().cal.atilde(), unit.value().cal.atilde(), 1e-12);
  EXPECT_MATRIX_NEAR(scaled.value().cal.btilde(), unit.value().cal.btilde(), 1e-12);
  const auto back = EllipsoidCalibration::fromLabForm(unit.value().cal.atilde(),
                                                      unit.value().cal.btilde(), 1.0);
  EXPECT_MATRIX_NEAR(back.b, unit.value().cal.b, 1e-12);
}

TEST(EllipsoidFit, RejectsTooFewSamples) {
  const Case c = simulateAccel(7, 9, sim::Coverage::full);
  for (auto method : {EllipsoidMethod::naive, EllipsoidMethod::lab, EllipsoidMethod::mle}) {
    auto fit = fitEllipsoid(c.m, method);
    ASSERT_FALSE(fit.ok());
    EXPECT_EQ(fit.error().code, FitError::Code::too_few_samples);
  }
  EXPECT_FALSE(fitEllipsoid(std::span<const Vec3>{}, EllipsoidMethod::mle).ok());
}

TEST(EllipsoidFit, RejectsNonFiniteSamples) {
  Case c = simulateAccel(8, 200, sim::Coverage::full);
  c.m[17](1) = std::numeric_limits<double>::quiet_NaN();
  for (auto method : {EllipsoidMethod::naive, EllipsoidMethod::lab, EllipsoidMethod::mle}) {
    auto fit = fitEllipsoid(c.m, method);
    ASSERT_FALSE(fit.ok());
    EXPECT_EQ(fit.error().code, FitError::Code::non_finite);
    EXPECT_NE(fit.error().message.find("17"), std::string::npos) << fit.error().message;
  }
}

TEST(EllipsoidFit, RejectsPlanarSamples) {
  // A rotation about one axis only: gravity sweeps a circle.
  std::vector<Vec3> m;
  for (int i = 0; i < 200; ++i) {
    const double a = 0.1 * i;
    m.emplace_back(std::cos(a), std::sin(a), 0.0);
  }
  for (auto method : {EllipsoidMethod::naive, EllipsoidMethod::lab, EllipsoidMethod::mle}) {
    auto fit = fitEllipsoid(m, method);
    ASSERT_FALSE(fit.ok()) << name(method);
    EXPECT_EQ(fit.error().code, FitError::Code::planar) << name(method);
  }
}

TEST(EllipsoidFit, RejectsASmallClusterRatherThanFittingNoise) {
  // The sensor held still (one orientation, noise only) is not a tumble.
  std::mt19937_64 rng(9);
  std::normal_distribution<double> nd(0.0, 0.01);
  std::vector<Vec3> m;
  for (int i = 0; i < 500; ++i) m.emplace_back(0.02 + nd(rng), -0.01 + nd(rng), 1.0 + nd(rng));
  for (auto method : {EllipsoidMethod::naive, EllipsoidMethod::lab, EllipsoidMethod::mle}) {
    auto fit = fitEllipsoid(m, method);
    ASSERT_FALSE(fit.ok()) << name(method) << " fitted a cluster";
    EXPECT_TRUE(fit.error().code == FitError::Code::clustered ||
                fit.error().code == FitError::Code::not_an_ellipsoid)
        << name(method) << ": " << fit.error().message;
  }
}

TEST(EllipsoidFit, RejectsInvalidOptions) {
  const Case c = simulateAccel(10, 100, sim::Coverage::full);
  EXPECT_EQ(fitEllipsoid(c.m, EllipsoidMethod::mle, {.radius = -1.0}).error().code,
            FitError::Code::invalid_options);
  EXPECT_EQ(fitEllipsoid(c.m, EllipsoidMethod::lab, {.lab_iterations = 0}).error().code,
            FitError::Code::invalid_options);
}

TEST(EllipsoidFit, LabHistoryRecordsEveryIteration) {
  const Case c = simulateAccel(12, 300, sim::Coverage::full);
  auto fit = fitEllipsoid(c.m, EllipsoidMethod::lab, {.lab_iterations = 7, .keep_history = true});
  ASSERT_TRUE(fit.ok());
  ASSERT_EQ(fit.value().history.size(), 7U);
  EXPECT_MATRIX_NEAR(fit.value().history.back().first, fit.value().cal.atilde(), 1e-12);
}

}  // namespace
}  // namespace imucal

// --- coverage (coverage.hpp) and weak fits (issue 20) --------------------------------------------

namespace imucal {
namespace {

std::vector<Vec3> correctedBy(const Case& c) {
  std::vector<Vec3> u;
  for (const Vec3& m : c.m) u.push_back(c.truth.idealA() * (m - c.truth.b));
  return u;
}

TEST(DirectionCoverage, FullTumbleSeesEveryCellAndHemisphereNeverReachesMinusZ) {
  const Case full = simulateAccel(31, 2000, sim::Coverage::full);
  const DirectionCoverage f = directionCoverage(full.m, full.truth.idealA(), full.truth.b);
  EXPECT_EQ(f.cells_seen, kDirectionCells);  // 37 samples a cell on average: every one holds 3
  EXPECT_GT(f.fraction, 0.9);
  EXPECT_TRUE(f.missing.empty()) << f.missing;
  EXPECT_FALSE(f.never_reached);
  // Never upside down: the +z face and the upper halves of the four side faces, 27 of 54 cells
  // (the middle row of each side face straddles the equator); the second moment of a hemisphere
  // is isotropic, so the cells decide.
  const Case half = simulateAccel(32, 2000, sim::Coverage::hemisphere);
  const DirectionCoverage h = directionCoverage(half.m, half.truth.idealA(), half.truth.b);
  EXPECT_GT(h.fraction, 0.4);
  EXPECT_LT(h.fraction, 0.7);
  EXPECT_TRUE(h.never_reached);
  EXPECT_NE(h.missing.find("−z never reached"), std::string::npos) << h.missing;
  // The same cells as the identity correction of the corrected vectors (one definition).
  const std::vector<Vec3> u = correctedBy(half);
  EXPECT_EQ(directionCoverage(u, Mat3::Identity(), Vec3::Zero()).cells_seen, h.cells_seen);
}

TEST(DirectionCoverage, AShortFullTumbleIsNotTakenForAPartialOne) {
  // 100 samples over 54 cells: 1.9 a cell on average, so a threshold of 3 would see 30 %.
  const Case c = simulateAccel(36, 100, sim::Coverage::full);
  const DirectionCoverage d = directionCoverage(c.m, c.truth.idealA(), c.truth.b);
  EXPECT_GT(d.fraction, 0.7);
  EXPECT_FALSE(d.never_reached) << d.missing;
  EXPECT_LT(directionCoverage(c.m, c.truth.idealA(), c.truth.b, kCoverageMinWeight).fraction, 0.5);
}

TEST(DirectionCoverage, ACircleHasNoSpread) {
  std::vector<Vec3> m;
  for (int i = 0; i < 1000; ++i) {
    const double a = 2.0 * M_PI * i / 1000.0;
    m.emplace_back(std::cos(a), std::sin(a), 0.0);
  }
  const DirectionCoverage c = directionCoverage(m, Mat3::Identity(), Vec3::Zero());
  EXPECT_LT(c.fraction, 0.01);
  EXPECT_NE(c.missing.find("+z never reached"), std::string::npos) << c.missing;
}

TEST(EllipsoidFit, EveryBatchMethodReportsTheCoverageAndNaiveAndLabWarnOnAHemisphere) {
  const Case c = simulateAccel(33, 1000, sim::Coverage::hemisphere);
  for (auto method : {EllipsoidMethod::naive, EllipsoidMethod::lab, EllipsoidMethod::mle}) {
    auto fit = fitEllipsoid(c.m, method);
    ASSERT_TRUE(fit.ok()) << name(method) << ": " << fit.error().message;
    EXPECT_GT(fit.value().coverage.fraction, 0.4) << name(method);
    EXPECT_LT(fit.value().coverage.fraction, 0.7) << name(method);
    EXPECT_NE(fit.value().coverage.missing.find("−z never reached"), std::string::npos) << name(method);
    if (method == EllipsoidMethod::mle) {
      EXPECT_TRUE(fit.value().warning.empty()) << fit.value().warning;  // determined: its bias std says so
      // ... but the missing directions are said, as a note that does not make the fit weak.
      EXPECT_NE(fit.value().note.find("−z never reached"), std::string::npos) << fit.value().note;
    } else {
      EXPECT_NE(fit.value().warning.find("−z never reached"), std::string::npos) << name(method) << ": " << fit.value().warning;
    }
  }
  const Case f = simulateAccel(34, 1000, sim::Coverage::full);
  for (auto method : {EllipsoidMethod::naive, EllipsoidMethod::lab, EllipsoidMethod::mle}) {
    auto fit = fitEllipsoid(f.m, method);
    ASSERT_TRUE(fit.ok()) << name(method);
    EXPECT_TRUE(fit.value().warning.empty()) << name(method) << ": " << fit.value().warning;
    EXPECT_TRUE(fit.value().note.empty()) << name(method) << ": " << fit.value().note;
    EXPECT_GT(fit.value().coverage.fraction, 0.9) << name(method);
  }
}

TEST(EllipsoidFit, KeepWeakGivesTheLabsResultOnACapWithTheReason) {
  // A cap within 35° of +z: the data do not determine the ellipsoid (the geometric fit does not
  // converge). By default naive and lab
  // refuse; with keep_weak they return their result and say why it is weak. mle still refuses.
  std::mt19937_64 rng(35);
  std::normal_distribution<double> nd(0.0, 0.01);
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  std::vector<Vec3> m;
  const double cmin = std::cos(35.0 * M_PI / 180.0);
  while (m.size() < 1000) {
    const double z = cmin + (1.0 - cmin) * ud(rng);
    const double a = 2.0 * M_PI * ud(rng);
    const double r = std::sqrt(1.0 - z * z);
    m.emplace_back(0.1 + r * std::cos(a) + nd(rng), -0.05 + r * std::sin(a) + nd(rng), 0.02 + z + nd(rng));
  }
  EllipsoidFitOptions keep;
  keep.keep_weak = true;
  for (auto method : {EllipsoidMethod::naive, EllipsoidMethod::lab}) {
    auto refused = fitEllipsoid(m, method);
    ASSERT_FALSE(refused.ok()) << name(method);
    EXPECT_EQ(refused.error().code, FitError::Code::clustered) << name(method);
    auto weak = fitEllipsoid(m, method, keep);
    ASSERT_TRUE(weak.ok()) << name(method) << ": " << weak.error().message;
    // The refusal's reason leads the warning (its advice said once, at the end).
    const std::string reason = refused.error().message.substr(0, refused.error().message.find(": tumble"));
    EXPECT_EQ(weak.value().warning.rfind(reason, 0), 0U) << weak.value().warning;
    EXPECT_NE(weak.value().warning.find("tumble the sensor through more orientations"), std::string::npos);
    // The geometric fit fails here, so the coverage is by the method's own calibration (naive
    // stretches the cap over the sphere): reported, but the warning does not rest on it.
    EXPECT_GE(weak.value().coverage.fraction, 0.0);
    EXPECT_LE(weak.value().coverage.fraction, 1.0);
  }
  EXPECT_FALSE(fitEllipsoid(m, EllipsoidMethod::mle, keep).ok());
}

}  // namespace
}  // namespace imucal
