// Specifications of the gyroscope characterisation (estimator/gyro_characterisation.hpp; issue 6)
// against the simulated truth of simulation/gyro_cases.hpp. Every tolerance is derived from the
// simulated noise: the white-noise σ = N/√dt per sample, the sample counts, and the equivalent
// degrees of freedom of the Allan deviation.
#include <gtest/gtest.h>

#include <imucal/estimator/gyro_characterisation.hpp>
#include <imucal/simulation/gyro_cases.hpp>

#include <cmath>
#include <limits>
#include <vector>

namespace {

using imucal::Vec3;
namespace sim = imucal::sim;

std::vector<Vec3> rates(const sim::GyroCase& c) {
  std::vector<Vec3> r;
  r.reserve(c.samples.size());
  for (const auto& s : c.samples) r.push_back(s.gyro_dps);
  return r;
}

/// White-noise σ per sample [deg/s] from ARW [deg/√h].
double whiteSigma(double arw_deg_per_sqrt_h, double rate_hz) {
  return arw_deg_per_sqrt_h / 60.0 * std::sqrt(rate_hz);
}

TEST(GyroBias, RecoversTheTrueMeanBiasWithinFourStandardErrors) {
  sim::GyroCaseOptions o;
  o.duration_s = 60.0;
  o.rate_hz = 100.0;
  o.seed = 11;
  const auto c = sim::simulateGyroStationary(o);
  ASSERT_TRUE(c.ok()) << c.error();
  imucal::GyroBiasOptions bo;
  bo.skip_s = 5.0;
  bo.window_s = 10.0;
  const auto b = imucal::estimateGyroBias(rates(c.value()), c.value().dt_s, bo);
  ASSERT_TRUE(b.ok()) << b.error();
  EXPECT_EQ(b.value().first, 500U);
  EXPECT_EQ(b.value().samples, 1000U);
  Vec3 truth = Vec3::Zero();  // the true bias averaged over the same samples
  for (std::size_t k = 500; k < 1500; ++k) truth += c.value().bias_dps[k];
  truth /= 1000.0;
  const double sigma = whiteSigma(0.6, 100.0);
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(b.value().bias_dps(j), truth(j), 4.0 * sigma / std::sqrt(1000.0)) << j;
    // The reported standard error is s/√N with s within 4·σ/√(2N) of σ.
    EXPECT_NEAR(b.value().stderr_dps(j) * std::sqrt(1000.0), sigma,
                4.0 * sigma / std::sqrt(2.0 * 1000.0));
  }
}

TEST(GyroDrift, DriftOverAnHourMatchesTheTrueBiasChange) {
  sim::GyroCaseOptions o;  // default: RRW 40 deg/h/√h, a 1 °C/h ramp at 0.002 deg/s/°C
  o.duration_s = 3600.0;
  o.rate_hz = 50.0;
  o.seed = 12;
  const auto c = sim::simulateGyroStationary(o);
  ASSERT_TRUE(c.ok());
  const auto d = imucal::analyseGyroDrift(rates(c.value()), c.value().dt_s, {});
  ASSERT_TRUE(d.ok()) << d.error();
  const auto& bias = c.value().bias_dps;
  Vec3 ref = Vec3::Zero();
  for (std::size_t k = 0; k < 500; ++k) ref += bias[k];
  ref /= 500.0;
  Vec3 all = Vec3::Zero();
  for (const Vec3& b : bias) all += b;
  all /= static_cast<double>(bias.size());
  const Vec3 expected = (all - ref) * 3600.0;  // deg/h: the mean residual rate
  // Noise of the estimate: the white noise of the 10-s reference mean dominates.
  const double sigma = whiteSigma(0.6, 50.0);
  const double tol = 4.0 * sigma * std::sqrt(1.0 / 500.0 + 1.0 / 180000.0) * 3600.0;
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(d.value().drift_deg_per_h(j), expected(j), tol) << j;
  }
  // The moving mean (60-s windows) follows the true bias within 4 σ/√W.
  ASSERT_EQ(d.value().t_s.size(), 60U);
  for (std::size_t i = 0; i < d.value().t_s.size(); ++i) {
    const std::size_t b0 = i * 3000;
    Vec3 t = Vec3::Zero();
    for (std::size_t k = b0; k < b0 + 3000; ++k) t += bias[k];
    t /= 3000.0;
    EXPECT_NEAR(d.value().bias_dps[0][i], t(0), 4.0 * sigma / std::sqrt(3000.0)) << i;
  }
}

TEST(AllanDeviation, LinearRampGivesRateTimesTauOverRootTwoExactly) {
  // ω_k = R·t_k: every second difference of the angle is R·τ², so σ(τ) = R·τ/√2 at every τ.
  const double dt = 0.01;
  const double slope = 0.003;  // deg/s²
  std::vector<Vec3> r;
  for (int k = 0; k < 2000; ++k) r.push_back(Vec3::Constant(slope * k * dt));
  const auto a = imucal::allanDeviation(r, dt, {});
  ASSERT_TRUE(a.ok());
  for (std::size_t i = 0; i < a.value().tau_s.size(); ++i) {
    const double tau = a.value().tau_s[i];
    EXPECT_NEAR(a.value().adev_dps[0][i], slope * tau / std::sqrt(2.0), 1e-9 * slope * tau) << tau;
  }
}

TEST(AllanDeviation, OneHourAt100HzRecoversArwRrwAndTheMinimum) {
  sim::GyroCaseOptions o;
  o.duration_s = 3600.0;
  o.rate_hz = 100.0;
  o.seed = 13;
  o.temp_coeff_dps_per_c = Vec3::Zero();  // ARW and RRW only: σ² = N²/τ + K²τ/3
  const auto c = sim::simulateGyroStationary(o);
  ASSERT_TRUE(c.ok());
  const imucal::AllanOptions ao;
  const auto a = imucal::allanDeviation(rates(c.value()), c.value().dt_s, ao);
  ASSERT_TRUE(a.ok()) << a.error();
  const auto& ad = a.value();
  const auto coeff = imucal::fitNoiseCoefficients(ad, ao);
  const double n_si = 0.6 / 60.0;        // deg/√s
  const double k_si = 40.0 / 216000.0;   // deg/s/√s
  // Near τ = 1 s the white-FM edf is about 3N/(2m) = 5400: a relative spread of 1/√(2·edf)
  // ≈ 1 % per point; the issue asks for 10 %.
  for (int j = 0; j < 3; ++j) {
    ASSERT_TRUE(coeff.arw_deg_per_sqrt_h[j].has_value()) << j;
    EXPECT_NEAR(*coeff.arw_deg_per_sqrt_h[j], 0.6, 0.1 * 0.6) << j;
    // Where the angle random walk dominates (τ ≤ 3 s), the theory lies inside the 99.7 %
    // interval built from the same edf.
    for (std::size_t i = 0; i < ad.tau_s.size() && ad.tau_s[i] <= 3.0; ++i) {
      const double tau = ad.tau_s[i];
      const double theory = std::sqrt(n_si * n_si / tau + k_si * k_si * tau / 3.0);
      const double rel = 3.0 / std::sqrt(2.0 * ad.edf[i]);
      EXPECT_NEAR(ad.adev_dps[j][i] / theory, 1.0, rel) << "axis " << j << " tau " << tau;
    }
    // The minimum of σ² = N²/τ + K²τ/3 is 2NK/√3 at τ* = √3·N/K (94 s); B = σ_min/0.664.
    // There the rate random walk contributes half of σ², and its estimate has the edf of random
    // walk FM (Riley, NIST SP 1065, table 5): ((N−2)/m)·((N−1)² − 3m(N−1) + 4m²)/(N−3)² ≈ 33 at
    // m = 9400, so one point scatters by 1/√(2·33) = 12 % (3σ: 37 %), and the minimum over
    // neighbouring points is biased low by about one more σ: ±0.45.
    ASSERT_TRUE(coeff.bias_instability_deg_per_h[j].has_value()) << j;
    const double b_true = std::sqrt(2.0 * n_si * k_si / std::sqrt(3.0)) / 0.664 * 3600.0;
    EXPECT_NEAR(*coeff.bias_instability_deg_per_h[j] / b_true, 1.0, 0.45) << j;
    // The +1/2 region lies at τ of several hundred seconds, where only a few dozen clusters
    // fit in an hour (edf 5..20): ±50 % (the issue: "where the data show it").
    if (coeff.rrw_deg_per_h_per_sqrt_h[j]) {
      EXPECT_NEAR(*coeff.rrw_deg_per_h_per_sqrt_h[j] / 40.0, 1.0, 0.5) << j;
    }
  }
  int rrw_found = 0;
  for (int j = 0; j < 3; ++j) rrw_found += coeff.rrw_deg_per_h_per_sqrt_h[j] ? 1 : 0;
  EXPECT_GE(rrw_found, 2);
}

TEST(AllanDeviation, WhiteNoiseOnlyHasNoRateRandomWalk) {
  sim::GyroCaseOptions o;
  o.duration_s = 600.0;
  o.rate_hz = 100.0;
  o.seed = 14;
  o.rrw_deg_per_h_per_sqrt_h = Vec3::Zero();
  o.temp_coeff_dps_per_c = Vec3::Zero();
  const auto c = sim::simulateGyroStationary(o);
  ASSERT_TRUE(c.ok());
  const auto a = imucal::allanDeviation(rates(c.value()), c.value().dt_s, {});
  ASSERT_TRUE(a.ok());
  const auto coeff = imucal::fitNoiseCoefficients(a.value(), {});
  for (int j = 0; j < 3; ++j) {
    ASSERT_TRUE(coeff.arw_deg_per_sqrt_h[j].has_value());
    EXPECT_NEAR(*coeff.arw_deg_per_sqrt_h[j], 0.6, 0.1 * 0.6);
  }
}

TEST(ChiSquare, WilsonHilfertyQuantilesAreWithinOnePercent) {
  // Tabulated: χ²_{0.025}(10) = 3.247, χ²_{0.975}(10) = 20.483, χ²_{0.5}(100) = 99.334.
  EXPECT_NEAR(imucal::chiSquareQuantile(0.025, 10.0), 3.247, 0.01 * 3.247);
  EXPECT_NEAR(imucal::chiSquareQuantile(0.975, 10.0), 20.483, 0.01 * 20.483);
  EXPECT_NEAR(imucal::chiSquareQuantile(0.5, 100.0), 99.334, 0.01 * 99.334);
}

/// The predicted 1-σ error of an integrated angle (header): white noise over the n intervals and
/// the error of a bias averaged over the static samples on either side.
double angleStd(double sigma, double dt, double duration, double static_samples) {
  const double n = duration / dt;
  return std::sqrt(n * sigma * sigma * dt * dt +
                   sigma * sigma / static_samples * duration * duration);
}

TEST(GyroScale, RecoversTheTrueScalePerAxisAndRotation) {
  sim::GyroCaseOptions o;  // ±180° about x, y, z at 90 and 180 deg/s, K = (1.02, 0.985, 1.01)
  o.rate_hz = 100.0;
  o.seed = 15;
  const auto c = sim::simulateGyroRotation(o);
  ASSERT_TRUE(c.ok()) << c.error();
  std::vector<double> t;
  for (const auto& s : c.value().samples) t.push_back(static_cast<double>(s.t_ns) * 1e-9);
  imucal::GyroScaleOptions so;
  so.angle_deg = 180.0;
  const auto r = imucal::gyroScaleFromRotations(rates(c.value()), t, so);
  ASSERT_TRUE(r.ok()) << r.error();
  const auto& truth = c.value().rotations;
  ASSERT_EQ(r.value().rotations.size(), truth.size());
  EXPECT_TRUE(r.value().ignored.empty());
  const double sigma = whiteSigma(0.6, 100.0);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const auto& q = r.value().rotations[i];
    EXPECT_EQ(q.axis, truth[i].axis) << i;
    EXPECT_DOUBLE_EQ(q.angle_deg, truth[i].angle_deg) << i;
    const double k_true = o.scale(truth[i].axis);
    // Static periods of at least 4 s minus a window on each side: ≥ 2 × 350 samples. The window
    // widens the integration by W = 0.5 s; the bias error acts over that too.
    const double dur = truth[i].t_end_s - truth[i].t_begin_s + 1.0;
    const double d_theta = angleStd(sigma, 0.01, dur, 700.0);
    const double tol_k = 4.0 * k_true * d_theta / 180.0;
    EXPECT_NEAR(q.scale, k_true, tol_k) << i;
    // The peak reading, bias removed, is the true peak / K plus at most a few σ of noise.
    EXPECT_NEAR(q.peak_rate_dps, truth[i].peak_rate_dps / k_true, 5.0 * sigma) << i;
    // The predicted error the function reports agrees with the one derived here within 50 %.
    EXPECT_NEAR(q.integrated_std_deg / d_theta, 1.0, 0.5) << i;
  }
  for (int j = 0; j < 3; ++j) {
    ASSERT_TRUE(r.value().scale[j].has_value());
    EXPECT_NEAR(*r.value().scale[j], o.scale(j), 4.0 * o.scale(j) * angleStd(sigma, 0.01, 5.0, 700.0) / 180.0 / std::sqrt(2.0));
  }
}

TEST(GyroScale, ForthAndBackWithoutAPauseIsSplitIntoTwoRotations) {
  sim::GyroCaseOptions o;
  o.rate_hz = 100.0;
  o.seed = 16;
  o.axes = {1};
  o.pause_s = 0.0;  // +180° then −180° at once, the log ends with the turn
  o.lead_s = 5.0;
  const auto c = sim::simulateGyroRotation(o);
  ASSERT_TRUE(c.ok());
  std::vector<double> t;
  for (const auto& s : c.value().samples) t.push_back(static_cast<double>(s.t_ns) * 1e-9);
  const auto r = imucal::gyroScaleFromRotations(rates(c.value()), t, {});
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_EQ(r.value().rotations.size(), 2U);
  EXPECT_GT(r.value().rotations[0].integrated_deg, 0.0);
  EXPECT_LT(r.value().rotations[1].integrated_deg, 0.0);
  const double sigma = whiteSigma(0.6, 100.0);
  for (const auto& q : r.value().rotations) {
    EXPECT_EQ(q.axis, 1);
    // One static side of ≥ 450 samples; the bias error acts over the whole 6 s.
    EXPECT_NEAR(q.scale, 0.985, 4.0 * 0.985 * angleStd(sigma, 0.01, 6.0, 450.0 / 4.0) / 180.0);
  }
}

TEST(GyroScale, ALogWithoutAStaticPeriodNeedsAFallbackBias) {
  std::vector<Vec3> r;
  std::vector<double> t;
  for (int k = 0; k < 300; ++k) {
    t.push_back(k * 0.01);
    r.push_back(Vec3(60.0 * (1.0 - std::cos(2.0 * 3.14159265358979 * k / 300.0)) + 0.5, 0.2, 0.1));
  }
  auto no = imucal::gyroScaleFromRotations(r, t, {});
  ASSERT_FALSE(no.ok());
  EXPECT_NE(no.error().find("no static period"), std::string::npos) << no.error();
  imucal::GyroScaleOptions o;
  o.fallback_bias_dps = Vec3(0.5, 0.2, 0.1);
  auto yes = imucal::gyroScaleFromRotations(r, t, o);
  ASSERT_TRUE(yes.ok()) << yes.error();
  ASSERT_EQ(yes.value().rotations.size(), 1U);
  // ∫60(1 − cos)dt over 3 s = 180°, trapezoid on a periodic profile: exact to rounding.
  EXPECT_NEAR(yes.value().rotations[0].integrated_deg, 180.0, 0.2);
}

TEST(GyroCharacterisation, BadInputIsRefusedWithAReason) {
  std::vector<Vec3> r(100, Vec3::Zero());
  r[7](2) = std::numeric_limits<double>::infinity();
  auto b = imucal::estimateGyroBias(r, 0.01, {});
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().find("sample 7"), std::string::npos) << b.error();
  EXPECT_FALSE(imucal::allanDeviation(r, 0.01, {}).ok());
  EXPECT_FALSE(imucal::estimateGyroBias(std::vector<Vec3>(100, Vec3::Zero()), 0.0, {}).ok());
  imucal::GyroBiasOptions skip_all;
  skip_all.skip_s = 10.0;
  EXPECT_FALSE(imucal::estimateGyroBias(std::vector<Vec3>(100, Vec3::Zero()), 0.01, skip_all).ok());
}

TEST(GyroScale, AnAngleSequenceAssignsOneAngleToEachRotationAndMustMatchTheirNumber) {
  sim::GyroCaseOptions o;
  o.rate_hz = 100.0;
  o.seed = 17;
  o.axes = {2};
  o.angle_deg = 90.0;
  const auto c = sim::simulateGyroRotation(o);
  ASSERT_TRUE(c.ok());
  std::vector<double> t;
  for (const auto& s : c.value().samples) t.push_back(static_cast<double>(s.t_ns) * 1e-9);
  imucal::GyroScaleOptions so;
  so.angle_sequence_deg = {90.0, 90.0};
  const auto r = imucal::gyroScaleFromRotations(rates(c.value()), t, so);
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_EQ(r.value().rotations.size(), 2U);
  EXPECT_DOUBLE_EQ(r.value().rotations[1].angle_deg, -90.0);
  ASSERT_TRUE(r.value().scale[2].has_value());
  EXPECT_NEAR(*r.value().scale[2], 1.01, 0.003);  // 4σ: ≈ 4·1.01·0.04°/90° ≈ 0.002
  so.angle_sequence_deg = {90.0, 90.0, 90.0};
  const auto bad = imucal::gyroScaleFromRotations(rates(c.value()), t, so);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("found 2 rotations"), std::string::npos) << bad.error();
}

}  // namespace
