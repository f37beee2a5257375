// Uniformly random attitudes: the body-frame image of a fixed direction is uniform on the sphere
// (mean 0, second moment I/3) and the rotation matrix itself has the Haar moments E[R] = 0,
// E[R_ij²] = 1/3. Bounds are 4.5 standard errors of each statistic, derived from the moments of
// the uniform distribution, so a correct sampler fails with probability < 1e-4 per statistic.
#include <imucal/simulation/tumble.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

namespace imucal::sim {
namespace {

constexpr std::size_t kN = 20000;
constexpr double kZ = 4.5;

struct Moments {
  Vec3 mean = Vec3::Zero();
  Mat3 second = Mat3::Zero();
  Mat3 mean_R = Mat3::Zero();
  Mat3 mean_R2 = Mat3::Zero();
};

Moments moments(const std::vector<Quat>& q, const Vec3& up_world) {
  Moments m;
  const double n = static_cast<double>(q.size());
  for (const Quat& q_wb : q) {
    const Mat3 R_bw = q_wb.conjugate().toRotationMatrix();
    const Vec3 u = R_bw * up_world;
    m.mean += u / n;
    m.second += u * u.transpose() / n;
    m.mean_R += R_bw / n;
    m.mean_R2 += R_bw.cwiseAbs2() / n;
  }
  return m;
}

// For u uniform on S²: Var(u_i) = 1/3, Var(u_i²) = 1/5 − 1/9 = 4/45, Var(u_i u_j) = 1/15.
// For R Haar: Var(R_ij) = 1/3, Var(R_ij²) = E[R_ij⁴] − 1/9 = 1/5 − 1/9 = 4/45.
// Returns the largest deviation in units of its standard error.
double worstFullSphereDeviation(const Moments& m, double n) {
  const double se_mean = std::sqrt(1.0 / 3.0 / n);
  const double se_diag = std::sqrt(4.0 / 45.0 / n);
  const double se_off = std::sqrt(1.0 / 15.0 / n);
  double worst = 0;
  for (int i = 0; i < 3; ++i) {
    worst = std::max(worst, std::abs(m.mean(i)) / se_mean);
    for (int j = 0; j < 3; ++j) {
      const double se = i == j ? se_diag : se_off;
      const double expected = i == j ? 1.0 / 3.0 : 0.0;
      worst = std::max(worst, std::abs(m.second(i, j) - expected) / se);
      worst = std::max(worst, std::abs(m.mean_R(i, j)) / se_mean);
      worst = std::max(worst, std::abs(m.mean_R2(i, j) - 1.0 / 3.0) / se_diag);
    }
  }
  return worst;
}

TEST(RandomAttitudes, AreUniformOnTheRotationGroup) {
  for (std::uint64_t seed : {1U, 2U, 3U}) {
    for (const Vec3& up : {Vec3(0, 0, 1), Vec3(22.770, 5.329, 41.510).normalized()}) {
      const auto q = randomAttitudes(kN, seed);
      ASSERT_EQ(q.size(), kN);
      const double worst = worstFullSphereDeviation(moments(q, up), kN);
      std::printf("seed %llu: worst moment deviation %.2f standard errors\n",
                  static_cast<unsigned long long>(seed), worst);
      EXPECT_LT(worst, kZ);
    }
  }
}

// The same statistic rejects a plausible wrong sampler (uniform Euler angles), so it can fail.
TEST(RandomAttitudes, TheUniformityCheckRejectsUniformEulerAngles) {
  std::mt19937_64 gen(7);
  std::uniform_real_distribution<double> u(-std::numbers::pi, std::numbers::pi);
  std::vector<Quat> q;
  for (std::size_t k = 0; k < kN; ++k) {
    q.emplace_back(Eigen::AngleAxisd(u(gen), Vec3::UnitZ()) * Eigen::AngleAxisd(u(gen), Vec3::UnitY()) *
                   Eigen::AngleAxisd(u(gen), Vec3::UnitX()));
  }
  EXPECT_GT(worstFullSphereDeviation(moments(q, Vec3::UnitZ()), kN), 10.0 * kZ);
}

// On the hemisphere u_z is uniform on (0, 1] (Archimedes): mean 1/2, variance 1/12; the
// horizontal components still have mean 0 and the second moment is still I/3.
TEST(RandomAttitudes, HemisphereAttitudesAreUniformOnTheUpperHalf) {
  const Vec3 up = Vec3::UnitZ();
  const auto q = randomAttitudes(kN, 5, Coverage::hemisphere, up);
  const Moments m = moments(q, up);
  const double n = kN;
  for (const Quat& q_wb : q) ASSERT_GT((q_wb.conjugate() * up).z(), 0.0);
  EXPECT_NEAR(m.mean.z(), 0.5, kZ * std::sqrt(1.0 / 12.0 / n));
  EXPECT_NEAR(m.mean.x(), 0.0, kZ * std::sqrt(1.0 / 3.0 / n));
  EXPECT_NEAR(m.mean.y(), 0.0, kZ * std::sqrt(1.0 / 3.0 / n));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(m.second(i, i), 1.0 / 3.0, kZ * std::sqrt(4.0 / 45.0 / n));
  EXPECT_NEAR(m.second(0, 1), 0.0, kZ * std::sqrt(1.0 / 15.0 / n));
}

TEST(RandomAttitudes, AreTheAttitudesOfTheRandomPath) {
  TumbleOptions o;
  o.seed = 9;
  o.samples = 50;
  o.coverage = Coverage::hemisphere;
  const auto d = simulateTumble(o);
  ASSERT_TRUE(d.ok());
  const auto q = randomAttitudes(o.samples, o.seed, Coverage::hemisphere, o.gravity_world_g);
  for (std::size_t k = 0; k < q.size(); ++k) EXPECT_EQ(q[k].coeffs(), d->q_wb[k].coeffs());
}

}  // namespace
}  // namespace imucal::sim
