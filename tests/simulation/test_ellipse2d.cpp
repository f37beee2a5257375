// The 2D ellipse simulator: p = c + R(θ)·(ρ a cos φ, ρ b sin φ) + n.
#include <imucal/simulation/tumble.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "statistics_helpers.hpp"

namespace imucal::sim {
namespace {

// sqrt((x'/a)² + (y'/b)²) with (x', y') = R(θ)ᵀ(p − c); equals ρ on the ellipse.
double ellipseRadius(const Vec2& p, const Ellipse2dTruth& t) {
  const double c = std::cos(t.rotation_rad);
  const double s = std::sin(t.rotation_rad);
  const Vec2 d = p - t.center;
  const double xl = c * d.x() + s * d.y();
  const double yl = -s * d.x() + c * d.y();
  return std::hypot(xl / t.semi_axes.x(), yl / t.semi_axes.y());
}

Ellipse2dData simulate(const Ellipse2dOptions& o) {
  auto r = simulateEllipse2d(o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
  return std::move(r).value();
}

TEST(SimulateEllipse2d, NoiseFreePointsSatisfyTheEllipseEquation) {
  for (double theta : {0.0, 0.7, -2.0}) {
    Ellipse2dOptions o;
    o.rotation_rad = theta;
    o.radius = 45.0;
    o.noise_sigma = 0.0;
    const Ellipse2dData d = simulate(o);
    ASSERT_EQ(d.points.size(), o.samples);
    for (const Vec2& p : d.points) {
      EXPECT_NEAR(ellipseRadius(p, d.truth), o.radius, 1e-12 * o.radius);
      if (theta == 0.0) {  // the lab's form (x − x0)²/a² + (y − y0)²/b² = R²
        const double lhs = std::pow((p.x() - o.center.x()) / o.semi_axes.x(), 2) +
                           std::pow((p.y() - o.center.y()) / o.semi_axes.y(), 2);
        EXPECT_NEAR(lhs, o.radius * o.radius, 1e-10 * o.radius * o.radius);
      }
    }
  }
}

// The equation residual is the noise seen through the gradient of sqrt(q): |∇| <= 1/min(a, b),
// so |sqrt(q) − ρ| <= |n|/min(a, b) + O(|n|²), and |n| (Rayleigh, σ) exceeds 5σ with
// probability e^(−12.5) ≈ 4e-6 per point.
TEST(SimulateEllipse2d, NoisyPointsSatisfyTheEquationWithinTheNoise) {
  Ellipse2dOptions o;
  o.samples = 2000;
  o.rotation_rad = 0.4;
  o.noise_sigma = 0.02;
  const Ellipse2dData d = simulate(o);
  const double amin = o.semi_axes.minCoeff();
  const auto n = static_cast<double>(o.samples);
  double chi2 = 0;
  double ms = 0;
  for (std::size_t k = 0; k < d.points.size(); ++k) {
    const double r = ellipseRadius(d.points[k], d.truth) - o.radius;
    EXPECT_LT(std::abs(r), 5.0 * o.noise_sigma / amin * 1.01);
    ms += r * r / n;
    chi2 += (d.points[k] - d.points_true[k]).squaredNorm() / (o.noise_sigma * o.noise_sigma);
    EXPECT_NEAR(ellipseRadius(d.points_true[k], d.truth), o.radius, 1e-12);
  }
  // the noise is there, with the nominal σ
  const auto [lo, hi] = test::chiSquareBand(2.0 * n, 3.29);
  EXPECT_GT(chi2, lo);
  EXPECT_LT(chi2, hi);
  EXPECT_GT(std::sqrt(ms), 0.5 * o.noise_sigma / o.semi_axes.maxCoeff());
}

TEST(SimulateEllipse2d, PartialArcStaysOnItsArc) {
  Ellipse2dOptions o;
  o.noise_sigma = 0.0;
  o.arc_start_rad = 0.5;
  o.arc_rad = 1.0;
  const Ellipse2dData d = simulate(o);
  for (const Vec2& p : d.points) {
    const Vec2 l = p - o.center;
    const double phi = std::atan2(l.y() / o.semi_axes.y(), l.x() / o.semi_axes.x());
    EXPECT_GE(phi, 0.5 - 1e-12);
    EXPECT_LE(phi, 1.5 + 1e-12);
  }
}

TEST(SimulateEllipse2d, SameSeedSameDataDifferentSeedDifferentData) {
  Ellipse2dOptions o;
  const Ellipse2dData a = simulate(o);
  const Ellipse2dData b = simulate(o);
  o.seed = 2;
  const Ellipse2dData c = simulate(o);
  for (std::size_t k = 0; k < a.points.size(); ++k) {
    EXPECT_EQ(a.points[k], b.points[k]);
    EXPECT_NE(a.points[k], c.points[k]);
  }
}

TEST(SimulateEllipse2d, InvalidOptionsAreRejected) {
  Ellipse2dOptions o;
  o.semi_axes = Vec2(1.0, 0.0);
  EXPECT_FALSE(simulateEllipse2d(o).ok());
  o = {};
  o.arc_rad = 0.0;
  EXPECT_FALSE(simulateEllipse2d(o).ok());
  o = {};
  o.samples = 0;
  EXPECT_FALSE(simulateEllipse2d(o).ok());
}

}  // namespace
}  // namespace imucal::sim
