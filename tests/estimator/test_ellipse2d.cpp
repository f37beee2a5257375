// Specifications of the 2D ellipse fits (estimator/ellipse2d.hpp).
#include <imucal/estimator/ellipse2d.hpp>

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "eigen_near.hpp"

namespace imucal {
namespace {

constexpr double kNoiseFree = 1e-9;

Mat2 rot(double angle) { return Eigen::Rotation2Dd(angle).toRotationMatrix(); }

/// Truth: p = centre + Rot(angle)·(s1·cos t, s2·sin t) + n, t uniform, n ~ N(0, σ²·I).
struct EllipseTruth {
  Vec2 centre;
  double s1;     ///< semi-axis along the rotated x axis [sensor unit]
  double s2;     ///< semi-axis along the rotated y axis [sensor unit]
  double angle;  ///< [rad]
};

std::vector<Vec2> sample(const EllipseTruth& e, std::size_t n, double sigma, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> t(0.0, 2.0 * std::numbers::pi);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Vec2> p(n);
  for (auto& x : p) {
    const double u = t(rng);
    x = e.centre + rot(e.angle) * Vec2(e.s1 * std::cos(u), e.s2 * std::sin(u));
    if (sigma > 0.0) x += sigma * Vec2(g(rng), g(rng));
  }
  return p;
}

std::vector<Vec2> evenlySpaced(const EllipseTruth& e, std::size_t n, double phase = 0.3) {
  std::vector<Vec2> p(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double u = phase + 2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(n);
    p[i] = e.centre + rot(e.angle) * Vec2(e.s1 * std::cos(u), e.s2 * std::sin(u));
  }
  return p;
}

// --- (a) axis-aligned two-step least squares -------------------------------------------------

TEST(AxisAlignedEllipseFit, RecoversCentreAndScalesExactlyFromNoiseFreePoints) {
  // Arrange: (x − 12.5)²/1.3² + (y + 7.25)²/0.8² = 30², i.e. semi-axes 39 and 24.
  const double R = 30.0;
  const EllipseTruth e{{12.5, -7.25}, 1.3 * R, 0.8 * R, 0.0};
  std::mt19937_64 rng(1);
  const auto p = sample(e, 50, 0.0, rng);
  // Act
  const auto fit = fitAxisAlignedEllipse(p, R);
  // Assert
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_MATRIX_NEAR(fit->centre, e.centre, kNoiseFree);
  EXPECT_NEAR(fit->a, 1.3, kNoiseFree);
  EXPECT_NEAR(fit->b, 0.8, kNoiseFree);
  EXPECT_MATRIX_NEAR(fit->semiAxes(), Vec2(39.0, 24.0), kNoiseFree);
  EXPECT_NEAR(fit->residual_rms, 0.0, kNoiseFree);
  EXPECT_EQ(fit->samples, 50U);
}

TEST(AxisAlignedEllipseFit, CoefficientsOfTheLinearFormVanishOnThePoints) {
  const double R = 2.0;
  const EllipseTruth e{{-3.0, 4.0}, 1.5 * R, 0.5 * R, 0.0};
  const auto p = evenlySpaced(e, 12);
  const auto fit = fitAxisAlignedEllipse(p, R);
  ASSERT_TRUE(fit.ok());
  const Eigen::Vector4d k = fit->coefficients;
  EXPECT_NEAR(k(0), (1.5 * 1.5) / (0.5 * 0.5), kNoiseFree);  // A = a²/b²
  for (const Vec2& x : p) {
    EXPECT_NEAR(x.x() * x.x() + k(0) * x.y() * x.y() + k(1) * x.x() + k(2) * x.y() + k(3), 0.0,
                kNoiseFree);
  }
}

TEST(AxisAlignedEllipseFit, RecoversExactlyFromTheMinimalFourPoints) {
  const double R = 1.0;
  const EllipseTruth e{{0.5, 0.25}, 2.0, 1.0, 0.0};
  const auto p = evenlySpaced(e, 4, 0.4);
  const auto fit = fitAxisAlignedEllipse(p, R);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_MATRIX_NEAR(fit->centre, e.centre, kNoiseFree);
  EXPECT_NEAR(fit->a, 2.0, kNoiseFree);
  EXPECT_NEAR(fit->b, 1.0, kNoiseFree);
}

TEST(AxisAlignedEllipseFit, RecoversWithinFewSigmaOverRootNOnNoisyPoints) {
  // Arrange: σ = 0.3 µT on semi-axes 36 and 27 µT, N = 2000.
  const double R = 30.0;
  const EllipseTruth e{{15.0, -22.0}, 1.2 * R, 0.9 * R, 0.0};
  const double sigma = 0.3;
  const std::size_t n = 2000;
  std::mt19937_64 rng(42);
  const auto p = sample(e, n, sigma, rng);
  // Tolerances: a centre coordinate or a semi-axis is informed by about half of the points, so its
  // standard deviation is about sd = σ·sqrt(2/N). A Monte-Carlo run of this configuration
  // (300 seeds) measured std 1.1·sd for the centre and 1.25·sd for the semi-axes, plus the O(σ²)
  // bias of an algebraic fit on the semi-axes, |mean| <= 5·σ²/s2 (the major axis shrinks, the
  // minor grows). Allow 5 standard deviations plus 6·σ²/s2.
  const double sd = sigma * std::sqrt(2.0 / static_cast<double>(n));
  const double tol_centre = 5.0 * 1.2 * sd;
  const double tol_axis = 5.0 * 1.3 * sd + 6.0 * sigma * sigma / e.s2;
  // Act
  const auto fit = fitAxisAlignedEllipse(p, R);
  // Assert
  ASSERT_TRUE(fit.ok());
  EXPECT_NEAR(fit->centre.x(), e.centre.x(), tol_centre);
  EXPECT_NEAR(fit->centre.y(), e.centre.y(), tol_centre);
  EXPECT_NEAR(fit->semiAxes().x(), e.s1, tol_axis);
  EXPECT_NEAR(fit->semiAxes().y(), e.s2, tol_axis);
  // The corrected norms scatter by about σ·R/s around R.
  EXPECT_NEAR(fit->residual_rms, sigma * R / std::sqrt(e.s1 * e.s2), 0.2 * sigma * R / e.s2);
}

// --- (b) general conic ----------------------------------------------------------------------

TEST(ConicEllipseFit, RecoversARotatedEllipseExactlyFromNoiseFreePoints) {
  // Arrange: semi-axes 40 and 25 µT, major axis at 0.5 rad, centre (−8, 17).
  const double R = 45.0;
  const EllipseTruth e{{-8.0, 17.0}, 40.0, 25.0, 0.5};
  std::mt19937_64 rng(2);
  const auto p = sample(e, 60, 0.0, rng);
  const Mat2 expected_A2 =
      R * rot(e.angle) * Vec2(1.0 / e.s1, 1.0 / e.s2).asDiagonal() * rot(e.angle).transpose();
  // Act
  const auto fit = fitConicEllipse(p, R);
  // Assert
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_MATRIX_NEAR(fit->centre, e.centre, kNoiseFree);
  EXPECT_NEAR(fit->semi_axes(0), e.s1, kNoiseFree);
  EXPECT_NEAR(fit->semi_axes(1), e.s2, kNoiseFree);
  EXPECT_NEAR(fit->angle, e.angle, kNoiseFree);
  EXPECT_MATRIX_NEAR(fit->A2, expected_A2, kNoiseFree);
  EXPECT_NEAR(fit->residual_rms, 0.0, kNoiseFree);
  for (const Vec2& x : p) {
    EXPECT_NEAR(fit->calibration().correct(x).norm(), R, kNoiseFree);
    const auto& c = fit->conic;
    EXPECT_NEAR(c(0) * x.x() * x.x() + c(1) * x.x() * x.y() + c(2) * x.y() * x.y() +
                    c(3) * x.x() + c(4) * x.y() + c(5),
                0.0, kNoiseFree);
  }
}

TEST(ConicEllipseFit, RecoversExactlyFromTheMinimalFivePoints) {
  const EllipseTruth e{{1.0, -2.0}, 3.0, 1.5, -0.9};
  const auto p = evenlySpaced(e, 5);
  const auto fit = fitConicEllipse(p, 1.0);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_MATRIX_NEAR(fit->centre, e.centre, kNoiseFree);
  EXPECT_NEAR(fit->semi_axes(0), e.s1, kNoiseFree);
  EXPECT_NEAR(fit->semi_axes(1), e.s2, kNoiseFree);
  EXPECT_NEAR(fit->angle, e.angle, kNoiseFree);
}

TEST(ConicEllipseFit, ReportsTheMajorAxisAngleInTheHalfOpenRangeAroundZero) {
  // A major axis at 2.0 rad is the same line as at 2.0 − π.
  const EllipseTruth e{{0.0, 0.0}, 5.0, 2.0, 2.0};
  const auto fit = fitConicEllipse(evenlySpaced(e, 30), 1.0);
  ASSERT_TRUE(fit.ok());
  EXPECT_NEAR(fit->angle, 2.0 - std::numbers::pi, kNoiseFree);
}

TEST(ConicEllipseFit, AgreesWithTheAxisAlignedFitOnAnAxisAlignedEllipse) {
  const double R = 10.0;
  const EllipseTruth e{{3.0, 4.0}, 12.0, 8.0, 0.0};
  const auto p = evenlySpaced(e, 40);
  const auto conic = fitConicEllipse(p, R);
  const auto aligned = fitAxisAlignedEllipse(p, R);
  ASSERT_TRUE(conic.ok());
  ASSERT_TRUE(aligned.ok());
  EXPECT_MATRIX_NEAR(conic->A2, aligned->calibration().A, kNoiseFree);
  EXPECT_MATRIX_NEAR(conic->centre, aligned->centre, kNoiseFree);
}

TEST(ConicEllipseFit, RecoversWithinFewSigmaOverRootNOnNoisyPoints) {
  // Arrange: σ = 0.4 µT on semi-axes 40 and 25 µT, N = 2000.
  const double R = 45.0;
  const EllipseTruth e{{-8.0, 17.0}, 40.0, 25.0, 0.5};
  const double sigma = 0.4;
  const std::size_t n = 2000;
  std::mt19937_64 rng(4242);
  const auto p = sample(e, n, sigma, rng);
  // Tolerances with sd = σ·sqrt(2/N) as for the axis-aligned fit; a rotation δθ moves the
  // boundary by up to (s1 − s2)·δθ, so the angle's scale is sd/(s1 − s2). A Monte-Carlo run of
  // this configuration (300 seeds) measured std 1.05·sd (centre), 1.5·sd (semi-axes),
  // 1.05·sd/(s1 − s2) (angle), and a semi-axis bias |mean| <= 2.1·σ²/s2. Allow 5 standard
  // deviations plus 3·σ²/s2.
  const double sd = sigma * std::sqrt(2.0 / static_cast<double>(n));
  const double tol_centre = 5.0 * 1.1 * sd;
  const double tol_axis = 5.0 * 1.5 * sd + 3.0 * sigma * sigma / e.s2;
  const double tol_angle = 5.0 * 1.1 * sd / (e.s1 - e.s2);
  // Act
  const auto fit = fitConicEllipse(p, R);
  // Assert
  ASSERT_TRUE(fit.ok());
  EXPECT_NEAR(fit->centre.x(), e.centre.x(), tol_centre);
  EXPECT_NEAR(fit->centre.y(), e.centre.y(), tol_centre);
  EXPECT_NEAR(fit->semi_axes(0), e.s1, tol_axis);
  EXPECT_NEAR(fit->semi_axes(1), e.s2, tol_axis);
  EXPECT_NEAR(fit->angle, e.angle, tol_angle);
}

/// Points on the arc t in [0, arc) of an axis-aligned ellipse centred at the origin.
std::vector<Vec2> arc(double s1, double s2, double arc_rad, std::size_t n, double sigma,
                      std::mt19937_64& rng) {
  std::uniform_real_distribution<double> t(0.0, arc_rad);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Vec2> p(n);
  for (auto& x : p) {
    const double u = t(rng);
    x = Vec2(s1 * std::cos(u), s2 * std::sin(u)) + sigma * Vec2(g(rng), g(rng));
  }
  return p;
}

TEST(ConicEllipseFit, FitsAHalfArcWithOnePercentNoise) {
  std::mt19937_64 rng(5);
  const double sigma = 0.4;  // 1 % of the major semi-axis
  const auto p = arc(40.0, 30.0, std::numbers::pi, 500, sigma, rng);
  const auto fit = fitConicEllipse(p, 1.0);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  // |corrected| − 1 scatters by about σ/s (between σ/40 and σ/30).
  EXPECT_LT(fit->residual_rms, 1.5 * sigma / 30.0);
}

TEST(ConicEllipseFit, RejectsANoisyQuarterArcWhoseBestConicIsAHyperbola) {
  // 5 % noise on a quarter arc: the unconstrained least-squares conic is not an ellipse, and an
  // ellipse forced through the points would be a garbage fit.
  std::mt19937_64 rng(1);
  const auto p = arc(40.0, 30.0, std::numbers::pi / 2, 500, 2.0, rng);
  const auto fit = fitConicEllipse(p, 1.0);
  ASSERT_FALSE(fit.ok());
  EXPECT_EQ(fit.error().code, FitError::Code::not_an_ellipsoid);
}

// --- how much of the ellipse the points cover (issue 20, item 4) -----------------------------

TEST(ArcCovered, IsTheArcOfTheParameterAngleOnTheTrueCalibration) {
  // corrected = A·(p − c) puts a point of parameter φ at angle φ on the circle.
  const EllipseTruth e{{3.0, -2.0}, 12.0, 8.0, 0.0};
  EllipseCalibration2d cal;
  cal.A = Vec2(1.0 / 12.0, 1.0 / 8.0).asDiagonal();
  cal.centre = e.centre;
  for (const double arc_deg : {30.0, 90.0, 200.0}) {
    std::vector<Vec2> p;
    for (int i = 0; i <= 100; ++i) {  // φ from −20° over arc_deg, across ±180° for 200°
      const double u = (-20.0 + arc_deg * i / 100.0) * std::numbers::pi / 180.0;
      p.push_back(e.centre + Vec2(e.s1 * std::cos(u), e.s2 * std::sin(u)));
    }
    EXPECT_NEAR(arcCoveredDeg(p, cal), arc_deg, 1e-9) << arc_deg;
  }
  // A full turn of 360 evenly spaced points: 360° less one step.
  std::vector<Vec2> full = evenlySpaced(e, 360);
  EXPECT_NEAR(arcCoveredDeg(full, cal), 359.0, 1e-9);
}

TEST(ArcCovered, AFullNoisyCircleIsDeterminedAndAQuarterArcIsNot) {
  std::mt19937_64 rng(3);
  const auto full = arc(40.0, 30.0, 2.0 * std::numbers::pi, 500, 0.4, rng);
  const auto quarter = arc(40.0, 30.0, std::numbers::pi / 2, 500, 0.4, rng);
  const auto f = fitAxisAlignedEllipse(full, 1.0);
  const auto q = fitAxisAlignedEllipse(quarter, 1.0);
  ASSERT_TRUE(f.ok() && q.ok());
  EXPECT_GE(f->arc_deg, kMinDeterminingArcDeg);
  EXPECT_GT(f->arc_deg, 350.0);
  EXPECT_LT(q->arc_deg, kMinDeterminingArcDeg);
  EXPECT_NEAR(q->arc_deg, 90.0, 15.0);
  const auto fc = fitConicEllipse(full, 1.0);
  ASSERT_TRUE(fc.ok());
  EXPECT_GT(fc->arc_deg, 350.0);
}

TEST(AxisAlignedEllipseFit, ParameterStdFollowsTheNoiseAndGrowsOnAShortArc) {
  // A full turn: a centre coordinate is informed by about half of the N points, sd ≈ σ·√(2/N).
  std::mt19937_64 rng(8);
  const double sigma = 0.4;
  const std::size_t n = 2000;
  const auto full = arc(40.0, 30.0, 2.0 * std::numbers::pi, n, sigma, rng);
  const auto f = fitAxisAlignedEllipse(full, 1.0);
  ASSERT_TRUE(f.ok());
  const double sd = sigma * std::sqrt(2.0 / static_cast<double>(n));
  EXPECT_GT(f->param_std(0), 0.5 * sd);
  EXPECT_LT(f->param_std(0), 2.0 * sd);
  EXPECT_GT(f->param_std(1), 0.5 * sd);
  EXPECT_LT(f->param_std(1), 2.0 * sd);
  // Noise-free points: no residual, no std.
  const auto exact = fitAxisAlignedEllipse(evenlySpaced({{1.0, 2.0}, 40.0, 30.0, 0.0}, 50), 1.0);
  ASSERT_TRUE(exact.ok());
  EXPECT_LT(exact->param_std.maxCoeff(), 1e-9);
  // A third of the turn with the same noise and points: the std of the y scale grows tenfold.
  const auto third = arc(40.0, 30.0, 2.0 * std::numbers::pi / 3.0, n, sigma, rng);
  const auto t = fitAxisAlignedEllipse(third, 1.0);
  ASSERT_TRUE(t.ok());
  EXPECT_GT(t->param_std(3), 10.0 * f->param_std(3));
}

TEST(CompareNorms, ReportsRawAndCorrectedNormStatistics) {
  // Arrange: raw norms 5 and 10; A = I/5 about the origin gives 1 and 2.
  const std::vector<Vec2> p{{3, 4}, {6, 8}};
  const EllipseCalibration2d cal{Mat2::Identity() / 5.0, Vec2::Zero(), 1.0};
  // Act
  const NormComparison2d c = compareNorms(p, cal);
  // Assert
  EXPECT_NEAR(c.before.mean, 7.5, 1e-12);
  EXPECT_NEAR(c.before.std, 2.5 * std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(c.after.mean, 1.5, 1e-12);
  EXPECT_NEAR(c.after.std, 0.5 * std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(c.after.min, 1.0, 1e-12);
  EXPECT_NEAR(c.after.max, 2.0, 1e-12);
}

TEST(CompareNorms, AfterAConicFitTheNormsAreTheRadius) {
  const double R = 22.0;
  const EllipseTruth e{{30.0, -10.0}, 35.0, 20.0, 1.1};
  const auto p = evenlySpaced(e, 25);
  const auto fit = fitConicEllipse(p, R);
  ASSERT_TRUE(fit.ok());
  const NormComparison2d c = compareNorms(p, fit->calibration());
  EXPECT_GT(c.before.std, 1.0);
  EXPECT_NEAR(c.after.mean, R, kNoiseFree);
  EXPECT_NEAR(c.after.std, 0.0, kNoiseFree);
}

// --- degenerate input ------------------------------------------------------------------------

TEST(EllipseFits, ReturnTooFewSamplesBelowTheirMinimum) {
  const auto p = evenlySpaced({{0, 0}, 2.0, 1.0, 0.3}, 5);
  const std::span<const Vec2> all(p);
  EXPECT_EQ(fitAxisAlignedEllipse(all.first(3), 1.0).error().code, FitError::Code::too_few_samples);
  EXPECT_EQ(fitConicEllipse(all.first(4), 1.0).error().code, FitError::Code::too_few_samples);
  EXPECT_TRUE(fitAxisAlignedEllipse(all.first(4), 1.0).ok());
}

TEST(EllipseFits, ReturnNonFiniteForNaNOrInf) {
  auto p = evenlySpaced({{0, 0}, 2.0, 1.0, 0.0}, 10);
  p[3].x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(fitAxisAlignedEllipse(p, 1.0).error().code, FitError::Code::non_finite);
  p[3].x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(fitConicEllipse(p, 1.0).error().code, FitError::Code::non_finite);
}

TEST(EllipseFits, ReturnPlanarForCollinearPoints) {
  std::vector<Vec2> p;
  for (int i = 0; i < 10; ++i) p.emplace_back(1.0 + 0.5 * i, -2.0 + 1.5 * i);
  EXPECT_EQ(fitAxisAlignedEllipse(p, 1.0).error().code, FitError::Code::planar);
  EXPECT_EQ(fitConicEllipse(p, 1.0).error().code, FitError::Code::planar);
}

TEST(EllipseFits, ReturnClusteredWhenAllPointsCoincide) {
  const std::vector<Vec2> p(8, Vec2(3.0, 4.0));
  EXPECT_EQ(fitAxisAlignedEllipse(p, 1.0).error().code, FitError::Code::clustered);
  EXPECT_EQ(fitConicEllipse(p, 1.0).error().code, FitError::Code::clustered);
}

TEST(AxisAlignedEllipseFit, ReturnsClusteredWhenThePointsDoNotFixTheEllipse) {
  // Only two distinct y values: y², y and 1 are linearly dependent.
  const std::vector<Vec2> p{{0, 1}, {1, 1}, {2, 1}, {0, -1}, {1, -1}, {3, -1}};
  EXPECT_EQ(fitAxisAlignedEllipse(p, 1.0).error().code, FitError::Code::clustered);
}

TEST(EllipseFits, ReturnNotAnEllipseForPointsOnAHyperbola) {
  // x² − y² = 1 (both branches): the axis-aligned form has A = −1 < 0.
  std::vector<Vec2> p;
  for (int i = -4; i <= 4; ++i) {
    const double t = 0.3 * i;
    p.emplace_back(std::cosh(t), std::sinh(t));
    p.emplace_back(-std::cosh(t), std::sinh(t));
  }
  EXPECT_EQ(fitAxisAlignedEllipse(p, 1.0).error().code, FitError::Code::not_an_ellipsoid);
  EXPECT_EQ(fitConicEllipse(p, 1.0).error().code, FitError::Code::not_an_ellipsoid);
}

TEST(EllipseFits, ReturnInvalidOptionsForANonPositiveRadius) {
  const auto p = evenlySpaced({{0, 0}, 2.0, 1.0, 0.0}, 10);
  EXPECT_EQ(fitAxisAlignedEllipse(p, 0.0).error().code, FitError::Code::invalid_options);
  EXPECT_EQ(fitConicEllipse(p, -1.0).error().code, FitError::Code::invalid_options);
}

}  // namespace
}  // namespace imucal
