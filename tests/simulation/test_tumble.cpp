// The tumble simulator: m = D·R_bw·v_world + b + n, quantised; smooth path with consistent gyro.
#include <imucal/simulation/tumble.hpp>

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <imucal/estimator/units.hpp>

#include "eigen_near.hpp"
#include "statistics_helpers.hpp"

namespace imucal::sim {
namespace {


TumbleData simulate(const TumbleOptions& o) {
  auto r = simulateTumble(o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
  return std::move(r).value();
}

TumbleOptions noiseFree(Path path) {
  TumbleOptions o;
  o.path = path;
  o.noise_fraction = 0.0;
  o.quantise = false;
  o.gyro_noise_dps = 0.0;
  return o;
}

void expectIdentical(const TumbleData& a, const TumbleData& b) {
  ASSERT_EQ(a.samples.size(), b.samples.size());
  EXPECT_EQ(a.accel.D, b.accel.D);
  EXPECT_EQ(a.accel.b, b.accel.b);
  EXPECT_EQ(a.mag.D, b.mag.D);
  EXPECT_EQ(a.mag.b, b.mag.b);
  for (std::size_t k = 0; k < a.samples.size(); ++k) {
    EXPECT_EQ(a.samples[k].t_ns, b.samples[k].t_ns);
    EXPECT_EQ(a.samples[k].accel_g, b.samples[k].accel_g) << "sample " << k;
    EXPECT_EQ(a.samples[k].mag_uT, b.samples[k].mag_uT) << "sample " << k;
    EXPECT_EQ(a.samples[k].gyro_dps, b.samples[k].gyro_dps) << "sample " << k;
    EXPECT_EQ(a.samples[k].present, b.samples[k].present);
  }
}

// --- options ------------------------------------------------------------------------------------

TEST(TumbleOptions, DefaultsAreTheLabCaseAndValid) {
  const TumbleOptions o;
  EXPECT_FALSE(o.validate().has_value());
  EXPECT_EQ(o.samples, 1000U);
  EXPECT_DOUBLE_EQ(o.noise_fraction, 0.05);
  EXPECT_DOUBLE_EQ(o.accel_lsb_per_g, 16383.5);
  EXPECT_DOUBLE_EQ(o.mag_lsb_per_uT, 1.0 / 0.15);
}

TEST(TumbleOptions, InvalidOptionsAreRejectedWithTheReason) {
  TumbleOptions o;
  o.samples = 0;
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("samples"), std::string::npos);

  o = {};
  o.rate_hz = 0;
  EXPECT_TRUE(o.validate().has_value());

  o = {};
  o.field_world_uT = Vec3::Zero();
  EXPECT_TRUE(o.validate().has_value());

  o = {};
  SensorTruth singular;
  singular.D = Mat3::Zero();
  o.accel_truth = singular;
  ASSERT_TRUE(o.validate().has_value());
  EXPECT_NE(o.validate()->find("singular"), std::string::npos);

  o = {};
  o.path = Path::smooth;
  o.smooth_freq_max_hz = 30.0;  // above Nyquist at 50 Hz
  EXPECT_TRUE(o.validate().has_value());

  o.smooth_freq_max_hz = std::nan("");
  EXPECT_TRUE(o.validate().has_value());

  auto r = simulateTumble(o);
  ASSERT_FALSE(r.ok());
  EXPECT_FALSE(r.error().empty());
}

// --- reproducibility ----------------------------------------------------------------------------

TEST(SimulateTumble, SameSeedGivesIdenticalData) {
  for (Path p : {Path::random, Path::smooth}) {
    TumbleOptions o;
    o.path = p;
    o.seed = 42;
    expectIdentical(simulate(o), simulate(o));
  }
}

TEST(SimulateTumble, DifferentSeedGivesDifferentData) {
  for (Path p : {Path::random, Path::smooth}) {
    TumbleOptions o;
    o.path = p;
    o.seed = 1;
    const TumbleData a = simulate(o);
    o.seed = 2;
    const TumbleData b = simulate(o);
    EXPECT_NE(a.accel.D, b.accel.D);
    EXPECT_NE(a.mag.b, b.mag.b);
    std::size_t same = 0;
    for (std::size_t k = 0; k < a.samples.size(); ++k) {
      same += static_cast<std::size_t>(a.samples[k].mag_uT == b.samples[k].mag_uT);
    }
    EXPECT_EQ(same, 0U);
  }
}

TEST(SimulateTumble, LongerTumbleExtendsTheShorterOneWithTheSameSeed) {
  for (Path p : {Path::random, Path::smooth}) {
    TumbleOptions o;
    o.path = p;
    o.samples = 300;
    const TumbleData shorter = simulate(o);
    o.samples = 900;
    const TumbleData longer = simulate(o);
    EXPECT_EQ(shorter.accel.D, longer.accel.D);
    for (std::size_t k = 0; k < shorter.samples.size(); ++k) {
      ASSERT_EQ(shorter.samples[k].accel_g, longer.samples[k].accel_g) << "sample " << k;
      ASSERT_EQ(shorter.samples[k].gyro_dps, longer.samples[k].gyro_dps) << "sample " << k;
    }
  }
}

TEST(SimulateTumble, FixingTheAccelTruthLeavesTheMagDrawsUnchanged) {
  TumbleOptions o;
  const TumbleData drawn = simulate(o);
  SensorTruth known;
  known.D = Vec3(1.1, 0.9, 1.05).asDiagonal();
  known.b = Vec3(0.1, -0.2, 0.3);
  known.noise_sigma = 0.01;
  known.lsb_per_unit = 16383.5;
  o.accel_truth = known;
  const TumbleData fixed = simulate(o);
  EXPECT_EQ(fixed.accel.D, known.D);
  EXPECT_EQ(fixed.accel.b, known.b);
  EXPECT_EQ(fixed.mag.D, drawn.mag.D);
  EXPECT_EQ(fixed.samples[7].mag_uT, drawn.samples[7].mag_uT);
}

// --- the measurement model ----------------------------------------------------------------------

TEST(SimulateTumble, NoiseFreeUnquantisedSamplesFollowTheModelExactly) {
  for (Path p : {Path::random, Path::smooth}) {
    TumbleOptions o = noiseFree(p);
    o.coverage = Coverage::full;
    const TumbleData d = simulate(o);
    ASSERT_EQ(d.samples.size(), o.samples);
    ASSERT_EQ(d.q_wb.size(), o.samples);
    for (std::size_t k = 0; k < d.samples.size(); ++k) {
      const Mat3 R_bw = d.q_wb[k].conjugate().toRotationMatrix();
      // v_body = R_bw·v_world, and m − b = D·v_body.
      EXPECT_MATRIX_NEAR(d.accel_body_true[k], R_bw * o.gravity_world_g, 1e-14);
      EXPECT_MATRIX_NEAR(d.mag_body_true[k], R_bw * o.field_world_uT, 1e-12);
      EXPECT_MATRIX_NEAR(d.samples[k].accel_g - d.accel.b, d.accel.D * d.accel_body_true[k], 1e-14);
      EXPECT_MATRIX_NEAR(d.samples[k].mag_uT - d.mag.b, d.mag.D * d.mag_body_true[k], 1e-12);
      // and the ideal correction A = D⁻¹ gives a vector of length |v_world|.
      EXPECT_NEAR((d.accel.idealA() * (d.samples[k].accel_g - d.accel.b)).norm(), 1.0, 1e-13);
      EXPECT_NEAR((d.mag.idealA() * (d.samples[k].mag_uT - d.mag.b)).norm(), o.field_world_uT.norm(), 1e-11);
    }
  }
}

TEST(SimulateTumble, SamplesCarryTimeAtTheSampleRateAndTheRightChannels) {
  TumbleOptions o;
  o.path = Path::smooth;
  const TumbleData d = simulate(o);
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    EXPECT_EQ(d.samples[k].t_ns, static_cast<std::int64_t>(k) * 20'000'000) << "sample " << k;
    EXPECT_TRUE(d.samples[k].has(Channel::time) && d.samples[k].has(Channel::accel) &&
                d.samples[k].has(Channel::mag) && d.samples[k].has(Channel::gyro));
  }
  o.path = Path::random;
  const TumbleData r = simulate(o);
  EXPECT_FALSE(r.gyro.has_value());
  EXPECT_FALSE(r.samples[0].has(Channel::gyro));
  EXPECT_TRUE(r.samples[0].has(Channel::accel) && r.samples[0].has(Channel::mag));
}

// Σ eᵢ²/σ² over 3N residual components ~ χ²(3N) when the noise has std σ.
TEST(SimulateTumble, NoiseStdIsTheNominalFivePercentWithinAChiSquareBound) {
  for (Path p : {Path::random, Path::smooth}) {
    for (std::uint64_t seed : {1U, 2U, 3U}) {
      TumbleOptions o;
      o.path = p;
      o.seed = seed;
      o.samples = 4000;
      o.quantise = false;
      const TumbleData d = simulate(o);
      EXPECT_DOUBLE_EQ(d.accel.noise_sigma, 0.05 * 1.0);
      EXPECT_DOUBLE_EQ(d.mag.noise_sigma, 0.05 * o.field_world_uT.norm());
      double ca = 0;
      double cm = 0;
      double cg = 0;
      Vec3 mean_a = Vec3::Zero();
      for (std::size_t k = 0; k < d.samples.size(); ++k) {
        const Vec3 ea = d.samples[k].accel_g - d.accel.D * d.accel_body_true[k] - d.accel.b;
        const Vec3 em = d.samples[k].mag_uT - d.mag.D * d.mag_body_true[k] - d.mag.b;
        ca += ea.squaredNorm() / (d.accel.noise_sigma * d.accel.noise_sigma);
        cm += em.squaredNorm() / (d.mag.noise_sigma * d.mag.noise_sigma);
        mean_a += ea / static_cast<double>(o.samples);
        if (d.gyro) {
          const Vec3 eg = d.samples[k].gyro_dps - d.gyro->scale.cwiseProduct(d.omega_body_true_dps[k]) -
                          d.gyro->bias_dps;
          cg += eg.squaredNorm() / (d.gyro->noise_dps * d.gyro->noise_dps);
        }
      }
      const double dof = 3.0 * static_cast<double>(o.samples);
      const auto [lo, hi] = test::chiSquareBand(dof, 3.29);  // 99.9 %
      EXPECT_GT(ca, lo);
      EXPECT_LT(ca, hi);
      EXPECT_GT(cm, lo);
      EXPECT_LT(cm, hi);
      if (d.gyro) {
        EXPECT_GT(cg, lo);
        EXPECT_LT(cg, hi);
      }
      // zero mean: each component of the mean has std σ/√N.
      EXPECT_LT(mean_a.cwiseAbs().maxCoeff(), 4.5 * d.accel.noise_sigma / std::sqrt(double(o.samples)));
      std::printf("path %d seed %llu: sigma ratio accel %.4f mag %.4f gyro %.4f (band %.4f..%.4f)\n",
                  static_cast<int>(p), static_cast<unsigned long long>(seed), std::sqrt(ca / dof),
                  std::sqrt(cm / dof), d.gyro ? std::sqrt(cg / dof) : 0.0, std::sqrt(lo / dof),
                  std::sqrt(hi / dof));
    }
  }
}

TEST(SimulateTumble, QuantisedSamplesAreWholeCountsWithinHalfACountOfTheAnalogueValue) {
  TumbleOptions o;
  o.path = Path::smooth;
  o.samples = 2000;
  const TumbleData q = simulate(o);
  o.quantise = false;
  const TumbleData a = simulate(o);  // same seed: the same values before rounding
  const auto counts = [](double x, double lsb) { return x * lsb; };
  const double la = q.accel.lsb_per_unit;
  const double lm = q.mag.lsb_per_unit;
  const double lg = q.gyro->lsb_per_unit;
  for (std::size_t k = 0; k < q.samples.size(); ++k) {
    for (int i = 0; i < 3; ++i) {
      const double ca = counts(q.samples[k].accel_g(i), la);
      const double cm = counts(q.samples[k].mag_uT(i), lm);
      const double cg = counts(q.samples[k].gyro_dps(i), lg);
      ASSERT_NEAR(ca, std::round(ca), 1e-7) << "sample " << k;
      ASSERT_NEAR(cm, std::round(cm), 1e-9) << "sample " << k;
      ASSERT_NEAR(cg, std::round(cg), 1e-9) << "sample " << k;
      ASSERT_LE(std::abs(ca - counts(a.samples[k].accel_g(i), la)), 0.5 + 1e-7);
      ASSERT_LE(std::abs(cm - counts(a.samples[k].mag_uT(i), lm)), 0.5 + 1e-9);
      ASSERT_LE(std::abs(cg - counts(a.samples[k].gyro_dps(i), lg)), 0.5 + 1e-9);
    }
  }
  // the quantisation is visible: not every analogue value is already a whole count
  EXPECT_NE(q.samples[0].mag_uT, a.samples[0].mag_uT);
}

// D = I + 0.2·diag(U−0.5) + 0.04·(U−0.5)₃ₓ₃ ⇒ D_ii ∈ [0.88, 1.12), D_ij ∈ [−0.02, 0.02);
// b_i ∈ [−0.5, 0.5]·|v|. Over 300 draws the extremes also come close to those limits, so a
// distortion drawn too small fails as well as one drawn too large.
TEST(SimulateTumble, DrawnDistortionAndBiasStayWithinTheLabFormulaAndFillIt) {
  const TumbleOptions base;
  const double s = base.distortion_scale;
  const double c = base.distortion_cross;
  double diag_min = 10;
  double diag_max = -10;
  double off_max = 0;
  double bias_max = 0;
  for (std::uint64_t seed = 1; seed <= 300; ++seed) {
    TumbleOptions o;
    o.seed = seed;
    o.samples = 1;
    const TumbleData d = simulate(o);
    for (const SensorTruth* t : {&d.accel, &d.mag}) {
      const double r = t->v_world.norm();
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
          if (i == j) {
            EXPECT_GE(t->D(i, i), 1.0 - 0.5 * (s + c));
            EXPECT_LT(t->D(i, i), 1.0 + 0.5 * (s + c));
            diag_min = std::min(diag_min, t->D(i, i));
            diag_max = std::max(diag_max, t->D(i, i));
          } else {
            EXPECT_GE(t->D(i, j), -0.5 * c);
            EXPECT_LT(t->D(i, j), 0.5 * c);
            off_max = std::max(off_max, std::abs(t->D(i, j)));
          }
        }
        EXPECT_LE(std::abs(t->b(i)), 0.5 * r);
        bias_max = std::max(bias_max, std::abs(t->b(i)) / r);
      }
    }
  }
  EXPECT_LT(diag_min, 1.0 - 0.4 * (s + c));
  EXPECT_GT(diag_max, 1.0 + 0.4 * (s + c));
  EXPECT_GT(off_max, 0.45 * c);
  EXPECT_GT(bias_max, 0.45);
}

TEST(SimulateTumble, AccelAndMagDistortionsAreDrawnIndependently) {
  const TumbleData d = simulate(TumbleOptions{});
  EXPECT_GT((d.accel.D - d.mag.D).cwiseAbs().maxCoeff(), 1e-3);
}

// --- coverage -----------------------------------------------------------------------------------

TEST(SimulateTumble, HemisphereCoverageNeverTurnsTheDeviceUpsideDown) {
  for (Path p : {Path::random, Path::smooth}) {
    for (std::uint64_t seed : {1U, 2U, 3U, 4U, 5U}) {
      TumbleOptions o;
      o.path = p;
      o.seed = seed;
      o.coverage = Coverage::hemisphere;
      o.samples = 6000;  // two minutes at 50 Hz
      const TumbleData d = simulate(o);
      double zmin = 1;
      double zmax = -1;
      for (const Vec3& g_b : d.accel_body_true) {
        ASSERT_GT(g_b.z(), 0.0);
        zmin = std::min(zmin, g_b.z());
        zmax = std::max(zmax, g_b.z());
      }
      // ... and it does cover that half: close to the rim and close to the top.
      EXPECT_LT(zmin, 0.1);
      EXPECT_GT(zmax, 0.95);
      const double cov = test::cellCoverage(d.accel_body_true, 20, 10, true);
      EXPECT_GT(cov, 0.9) << "path " << static_cast<int>(p) << " seed " << seed;
      std::printf("hemisphere path %d seed %llu: body-gravity z in [%.4f, %.4f], %.0f %% of 100 cells\n",
                  static_cast<int>(p), static_cast<unsigned long long>(seed), zmin, zmax, 100 * cov);
    }
  }
}

TEST(SimulateTumble, OneMinuteSmoothTumbleCoversTheSphere) {
  double mean_cov = 0;
  constexpr int kSeeds = 20;
  for (std::uint64_t seed = 1; seed <= kSeeds; ++seed) {
    TumbleOptions o;
    o.path = Path::smooth;
    o.seed = seed;
    o.samples = 3000;  // 60 s at 50 Hz
    const TumbleData d = simulate(o);
    const double cov = test::cellCoverage(d.accel_body_true, 10, 10, false);
    mean_cov += cov / kSeeds;
    EXPECT_GE(cov, 0.7) << "seed " << seed;
    std::array<int, 8> octant{};
    for (const Vec3& g : d.accel_body_true) {
      ++octant[static_cast<std::size_t>((g.x() > 0) + 2 * (g.y() > 0) + 4 * (g.z() > 0))];
    }
    for (int n : octant) EXPECT_GT(n, 0) << "seed " << seed;
  }
  std::printf("smooth full, 60 s: mean %.0f %% of 100 equal-area cells over %d seeds\n", 100 * mean_cov,
              kSeeds);
  EXPECT_GE(mean_cov, 0.85);
}

// --- the smooth path and its gyro -------------------------------------------------------------

// q_k = q_{k−1} ⊗ Exp(ω̄_k·Δt) with ω̄_k = ((gyro_k − bias) ⊘ scale) reproduces the attitude.
TEST(SmoothPath, NoiseFreeGyroIntegratesBackToTheAttitude) {
  for (Coverage cov : {Coverage::full, Coverage::hemisphere}) {
    TumbleOptions o = noiseFree(Path::smooth);
    o.coverage = cov;
    o.samples = 3000;
    const TumbleData d = simulate(o);
    ASSERT_TRUE(d.gyro.has_value());
    const double dt = 1.0 / d.rate_hz;
    Eigen::Quaterniond q = d.q_wb[0];
    double worst = 0;
    for (std::size_t k = 1; k < d.samples.size(); ++k) {
      const Vec3 w_rad = (d.samples[k].gyro_dps - d.gyro->bias_dps).cwiseQuotient(d.gyro->scale) / kRadToDeg;
      const Vec3 theta = w_rad * dt;
      const double a = theta.norm();
      const Eigen::Quaterniond dq(Eigen::AngleAxisd(a, a > 0 ? Vec3(theta / a) : Vec3::UnitX()));
      q = q * dq;
      q.normalize();
      worst = std::max(worst, test::angleBetween(q, d.q_wb[k]));
      // the body vectors obey the same recursion: v_b,k = Exp(−ω̄_k Δt)·v_b,k−1
      const Vec3 g_pred = dq.conjugate() * d.accel_body_true[k - 1];
      ASSERT_NEAR((g_pred - d.accel_body_true[k]).norm(), 0.0, 1e-12) << "sample " << k;
    }
    std::printf("coverage %d: worst attitude error after integrating 3000 gyro samples %.3g rad\n",
                static_cast<int>(cov), worst);
    EXPECT_LT(worst, 1e-9);
  }
}

TEST(SmoothPath, GyroTruthIsDrawnWithinItsOptionsAndCanBeFixed) {
  TumbleOptions o;
  o.path = Path::smooth;
  o.samples = 10;
  const TumbleData d = simulate(o);
  ASSERT_TRUE(d.gyro.has_value());
  EXPECT_LE(d.gyro->bias_dps.cwiseAbs().maxCoeff(), o.gyro_bias_max_dps);
  EXPECT_LE((d.gyro->scale.array() - 1.0).abs().maxCoeff(), o.gyro_scale_error_max);
  EXPECT_DOUBLE_EQ(d.gyro->noise_dps, o.gyro_noise_dps);

  GyroTruth g;
  g.bias_dps = Vec3(1.0, -2.0, 0.5);
  g.scale = Vec3(1.01, 0.98, 1.0);
  g.noise_dps = 0.0;
  o.gyro_truth = g;
  o.quantise = false;
  const TumbleData f = simulate(o);
  EXPECT_EQ(f.gyro->bias_dps, g.bias_dps);
  EXPECT_MATRIX_NEAR(f.samples[3].gyro_dps, g.scale.cwiseProduct(f.omega_body_true_dps[3]) + g.bias_dps, 1e-12);
  // the motion itself does not depend on the gyro truth
  EXPECT_EQ(f.q_wb[5].coeffs(), d.q_wb[5].coeffs());
}

// The rate is smooth and of the requested size: over one minute the RMS of |ω| is within 40 % of
// smooth_rate_rms_dps (a minute holds only a few periods of the slowest components) and within
// 10 % on average over seeds; the angular acceleration is bounded (no jumps between samples).
TEST(SmoothPath, AngularRateIsSmoothAndOfTheRequestedSize) {
  double mean_rms = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    TumbleOptions o;
    o.path = Path::smooth;
    o.seed = seed;
    o.samples = 3000;
    const TumbleData d = simulate(o);
    double ms = 0;
    double max_rate = 0;
    double max_accel = 0;
    const double dt = 1.0 / d.rate_hz;
    for (std::size_t k = 0; k < d.omega_body_true_dps.size(); ++k) {
      ms += d.omega_body_true_dps[k].squaredNorm() / static_cast<double>(o.samples);
      max_rate = std::max(max_rate, d.omega_body_true_dps[k].norm());
      if (k > 0) {
        max_accel = std::max(max_accel, (d.omega_body_true_dps[k] - d.omega_body_true_dps[k - 1]).norm() / dt);
      }
    }
    const double rms = std::sqrt(ms);
    std::printf("seed %llu: rate RMS %.1f deg/s, max %.1f deg/s, max angular acceleration %.1f deg/s^2\n",
                static_cast<unsigned long long>(seed), rms, max_rate, max_accel);
    EXPECT_GT(rms, 0.6 * o.smooth_rate_rms_dps);
    EXPECT_LT(rms, 1.4 * o.smooth_rate_rms_dps);
    EXPECT_LT(max_accel, 400.0);
    mean_rms += rms / 10.0;
  }
  EXPECT_NEAR(mean_rms, TumbleOptions{}.smooth_rate_rms_dps, 0.1 * TumbleOptions{}.smooth_rate_rms_dps);
}

}  // namespace
}  // namespace imucal::sim

namespace imucal::sim {
namespace {

// --- the streaming generator ------------------------------------------------------------------

TEST(TumbleGenerator, ProducesExactlyTheBatchTumble) {
  for (Path p : {Path::random, Path::smooth}) {
    for (Coverage c : {Coverage::full, Coverage::hemisphere}) {
      TumbleOptions o;
      o.path = p;
      o.coverage = c;
      o.samples = 500;
      const TumbleData d = simulate(o);
      auto g = TumbleGenerator::create(o);
      ASSERT_TRUE(g.ok());
      TumbleGenerator gen = std::move(g).value();
      EXPECT_EQ(gen.accel().D, d.accel.D);
      EXPECT_EQ(gen.mag().b, d.mag.b);
      EXPECT_EQ(gen.gyro().has_value(), d.gyro.has_value());
      for (std::size_t k = 0; k < o.samples; ++k) {
        ASSERT_EQ(gen.index(), k);
        const TumbleStep st = gen.next();
        ASSERT_EQ(st.sample.accel_g, d.samples[k].accel_g) << "sample " << k;
        ASSERT_EQ(st.sample.mag_uT, d.samples[k].mag_uT) << "sample " << k;
        ASSERT_EQ(st.sample.gyro_dps, d.samples[k].gyro_dps) << "sample " << k;
        ASSERT_EQ(st.sample.t_ns, d.samples[k].t_ns);
        ASSERT_EQ(st.q_wb.coeffs(), d.q_wb[k].coeffs());
      }
    }
  }
}

// One hour at 50 Hz in constant memory: time stays exact, values finite, the path stays unit,
// the hemisphere holds, and the gyro still integrates back to the attitude over the last minute.
TEST(TumbleGenerator, OneHourSmoothHemisphereStreamStaysValid) {
  TumbleOptions o;
  o.path = Path::smooth;
  o.coverage = Coverage::hemisphere;
  o.quantise = false;
  GyroTruth g;
  g.noise_dps = 0.0;
  o.gyro_truth = g;
  auto made = TumbleGenerator::create(o);
  ASSERT_TRUE(made.ok());
  TumbleGenerator gen = std::move(made).value();
  constexpr std::size_t kSamples = 180'000;
  const double dt = 1.0 / gen.rateHz();
  Quat q = Quat::Identity();
  double worst = 0;
  double zmin = 1;
  for (std::size_t k = 0; k < kSamples; ++k) {
    const TumbleStep st = gen.next();
    ASSERT_TRUE(st.sample.accel_g.allFinite() && st.sample.mag_uT.allFinite() && st.sample.gyro_dps.allFinite());
    ASSERT_GT(st.accel_body_true.z(), 0.0) << "sample " << k;
    zmin = std::min(zmin, st.accel_body_true.z());
    ASSERT_EQ(st.sample.t_ns, static_cast<std::int64_t>(k) * 20'000'000);
    if (k == kSamples - 3000) q = st.q_wb;
    if (k > kSamples - 3000) {
      const Vec3 theta = st.sample.gyro_dps * (dt / kRadToDeg);
      const double a = theta.norm();
      q = q * Quat(Eigen::AngleAxisd(a, a > 0 ? Vec3(theta / a) : Vec3::UnitX()));
      q.normalize();
      worst = std::max(worst, test::angleBetween(q, st.q_wb));
    }
  }
  std::printf("one hour: min body-gravity z %.4f, attitude error over the last minute %.3g rad\n", zmin,
              worst);
  EXPECT_LT(worst, 1e-9);
}

}  // namespace
}  // namespace imucal::sim
