#include <imucal/estimator/ellipse2d.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

namespace imucal {
namespace {


Unexpected<FitError> fail(FitError::Code code, std::string message) {
  return Unexpected<FitError>{FitError{code, std::move(message)}};
}

/// Points centred on their mean and scaled isotropically to unit RMS per coordinate: q = (p − μ)/s.
/// Isotropic similarity keeps both the axis-aligned and the general conic form, and brings the
/// columns of the design matrices to comparable size.
struct Normalised {
  Vec2 mean = Vec2::Zero();
  double scale = 1.0;
  std::vector<Vec2> q;
};

/// Shared input checks; on success fills `out`.
std::optional<FitError> checkAndNormalise(std::span<const Vec2> p, double radius,
                                          std::size_t min_points, const char* what,
                                          Normalised& out) {
  const std::string w = what;
  if (!std::isfinite(radius) || radius <= 0.0) {
    return FitError{FitError::Code::invalid_options, w + ": the radius must be finite and > 0"};
  }
  if (p.size() < min_points) {
    return FitError{FitError::Code::too_few_samples,
                    w + ": need at least " + std::to_string(min_points) + " points (have " +
                        std::to_string(p.size()) + ")"};
  }
  for (const Vec2& v : p) {
    if (!v.allFinite()) return FitError{FitError::Code::non_finite, w + ": a point is NaN or Inf"};
  }
  Vec2 mean = Vec2::Zero();
  for (const Vec2& v : p) mean += v;
  mean /= static_cast<double>(p.size());
  Mat2 cov = Mat2::Zero();
  for (const Vec2& v : p) cov += (v - mean) * (v - mean).transpose();
  cov /= static_cast<double>(p.size());
  const double spread = cov.trace();  // mean squared distance from the mean
  if (!(spread > 0.0) || spread <= 1e-24 * mean.squaredNorm()) {
    return FitError{FitError::Code::clustered, w + ": all points coincide"};
  }
  const Eigen::SelfAdjointEigenSolver<Mat2> es(cov, Eigen::EigenvaluesOnly);
  if (es.eigenvalues()(0) <= 1e-12 * es.eigenvalues()(1)) {
    return FitError{FitError::Code::planar, w + ": the points are collinear"};
  }
  out.mean = mean;
  out.scale = std::sqrt(spread / 2.0);
  out.q.resize(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) out.q[i] = (p[i] - mean) / out.scale;
  return std::nullopt;
}

double residualRms(std::span<const Vec2> p, const EllipseCalibration2d& cal) {
  double ss = 0.0;
  for (const Vec2& v : p) {
    const double r = cal.correct(v).norm() - cal.radius;
    ss += r * r;
  }
  return std::sqrt(ss / static_cast<double>(p.size()));
}

/// Centre and Q of the conic θ = (a, b, c, d, e, f) written as (q − centre)ᵀ·Q·(q − centre) = 1;
/// fails unless θ is a real, non-degenerate ellipse.
std::optional<FitError> conicToCentred(const Vec6& t, Vec2& centre, Mat2& Q) {
  const double disc = t(1) * t(1) - 4.0 * t(0) * t(2);
  if (!(disc < 0.0)) {
    return FitError{FitError::Code::not_an_ellipsoid,
                    "conic fit: the fitted conic is a hyperbola or parabola (b^2 - 4ac >= 0)"};
  }
  Mat2 Q0;
  Q0 << t(0), 0.5 * t(1), 0.5 * t(1), t(2);
  const Vec2 lin(t(3), t(4));
  centre = -0.5 * Q0.ldlt().solve(lin);  // ∇ = 2·Q0·c + lin = 0
  const double value_at_centre = t(5) + 0.5 * lin.dot(centre);
  if (!(std::abs(value_at_centre) > 0.0)) {
    return FitError{FitError::Code::not_an_ellipsoid, "conic fit: the ellipse degenerates to a point"};
  }
  Q = Q0 / (-value_at_centre);
  const Eigen::SelfAdjointEigenSolver<Mat2> es(Q, Eigen::EigenvaluesOnly);
  if (!(es.eigenvalues()(0) > 0.0) || !std::isfinite(es.eigenvalues()(1))) {
    return FitError{FitError::Code::not_an_ellipsoid, "conic fit: the fitted ellipse is imaginary"};
  }
  return std::nullopt;
}

}  // namespace

EllipseCalibration2d AxisAlignedEllipseFit::calibration() const {
  EllipseCalibration2d c;
  c.A = Vec2(1.0 / a, 1.0 / b).asDiagonal();
  c.centre = centre;
  c.radius = radius;
  return c;
}

Result<AxisAlignedEllipseFit, FitError> fitAxisAlignedEllipse(std::span<const Vec2> p,
                                                              double radius) {
  Normalised n;
  if (auto err = checkAndNormalise(p, radius, 4, "axis-aligned ellipse fit", n)) {
    return Unexpected<FitError>{*err};
  }
  // Step 1: [y², x, y, 1]·(A, B, C, D)ᵀ = −x² in normalised coordinates.
  const auto rows = static_cast<Eigen::Index>(n.q.size());
  Eigen::Matrix<double, Eigen::Dynamic, 4> M(rows, 4);
  Eigen::VectorXd rhs(rows);
  for (Eigen::Index i = 0; i < rows; ++i) {
    const Vec2& q = n.q[static_cast<std::size_t>(i)];
    M.row(i) << q.y() * q.y(), q.x(), q.y(), 1.0;
    rhs(i) = -q.x() * q.x();
  }
  Eigen::ColPivHouseholderQR<Eigen::Matrix<double, Eigen::Dynamic, 4>> qr(M);
  qr.setThreshold(1e-10);
  if (qr.rank() < 4) {
    return fail(FitError::Code::clustered,
                "axis-aligned ellipse fit: the points do not determine the ellipse (rank " +
                    std::to_string(qr.rank()) + " of 4)");
  }
  const Eigen::Vector4d k = qr.solve(rhs);
  // Step 2: recover the centre and the scales (normalised coordinates, radius R/s):
  // (x0, y0, a·R/s, b·R/s) of k, or NaN where k is not an ellipse.
  const auto step2 = [](const Eigen::Vector4d& kk) {
    const double A = kk(0);
    const Vec2 c(-0.5 * kk(1), -0.5 * kk(2) / A);
    const double a2R2 = c.x() * c.x() + A * c.y() * c.y() - kk(3);  // a²·(R/s)²
    const double aR = std::sqrt(a2R2);
    return Eigen::Vector4d(c.x(), c.y(), aR, aR / std::sqrt(A));
  };
  const double A = k(0);
  if (!(A > 0.0)) {
    return fail(FitError::Code::not_an_ellipsoid,
                "axis-aligned ellipse fit: the fitted conic is not an ellipse (y^2 coefficient <= 0)");
  }
  const Eigen::Vector4d g = step2(k);
  if (!std::isfinite(g(2)) || !(g(2) > 0.0)) {
    return fail(FitError::Code::not_an_ellipsoid,
                "axis-aligned ellipse fit: the fitted ellipse is imaginary");
  }
  AxisAlignedEllipseFit f;
  f.radius = radius;
  f.centre = n.mean + n.scale * g.head<2>();
  f.a = g(2) * n.scale / radius;
  f.b = g(3) * n.scale / radius;
  f.samples = p.size();
  const double x0 = f.centre.x();
  const double y0 = f.centre.y();
  f.coefficients << A, -2.0 * x0, -2.0 * A * y0, x0 * x0 + A * y0 * y0 - f.a * f.a * radius * radius;
  // Parameter standard deviations: cov(k) = σ̂²·(MᵀM)⁻¹, then J·cov·Jᵀ with J the Jacobian of
  // step 2 (central differences) and the scaling back to original coordinates.
  if (rows > 4) {
    const double s2 = (M * k - rhs).squaredNorm() / static_cast<double>(rows - 4);
    const Eigen::Matrix4d MtM = M.transpose() * M;
    const Eigen::Matrix4d cov_k = s2 * MtM.ldlt().solve(Eigen::Matrix4d::Identity());
    Eigen::Matrix4d J;
    for (int i = 0; i < 4; ++i) {
      const double h = 1e-6 * std::max(1.0, std::abs(k(i)));
      Eigen::Vector4d kp = k;
      Eigen::Vector4d km = k;
      kp(i) += h;
      km(i) -= h;
      J.col(i) = (step2(kp) - step2(km)) / (2.0 * h);
    }
    const Eigen::Vector4d to_original(n.scale, n.scale, n.scale / radius, n.scale / radius);
    const Eigen::Matrix4d cov = to_original.asDiagonal() * (J * cov_k * J.transpose()) * to_original.asDiagonal();
    f.param_std = cov.diagonal().cwiseMax(0.0).cwiseSqrt();
    if (!f.param_std.allFinite()) f.param_std.setConstant(std::numeric_limits<double>::infinity());
  }
  f.arc_deg = arcCoveredDeg(p, f.calibration());
  f.residual_rms = residualRms(p, f.calibration());
  return f;
}

Result<ConicEllipseFit, FitError> fitConicEllipse(std::span<const Vec2> p, double radius) {
  Normalised n;
  if (auto err = checkAndNormalise(p, radius, 5, "conic ellipse fit", n)) {
    return Unexpected<FitError>{*err};
  }
  // Scatter matrix S = Σ z·zᵀ, z = (x², xy, y², x, y, 1): fixed 6×6, no N×6 design matrix.
  Mat6 S = Mat6::Zero();
  for (const Vec2& q : n.q) {
    Vec6 z;
    z << q.x() * q.x(), q.x() * q.y(), q.y() * q.y(), q.x(), q.y(), 1.0;
    S.selfadjointView<Eigen::Lower>().rankUpdate(z);
  }
  S.triangularView<Eigen::StrictlyUpper>() = S.transpose();

  // Guard: the best unconstrained conic (‖θ‖ = 1) must itself be an ellipse, otherwise the points
  // describe another conic and an ellipse-specific fit would only force one onto them.
  {
    const Eigen::SelfAdjointEigenSolver<Mat6> es(S);
    if (es.info() != Eigen::Success) {
      return fail(FitError::Code::no_convergence, "conic ellipse fit: eigen-decomposition failed");
    }
    Vec2 c;
    Mat2 Q;
    if (auto err = conicToCentred(es.eigenvectors().col(0), c, Q)) {
      return fail(FitError::Code::not_an_ellipsoid,
                  "conic ellipse fit: the points do not lie on an ellipse (" + err->message + ")");
    }
  }

  // Halíř & Flusser (1998): θ = (a1; a2), a1 = (a, b, c), a2 = (d, e, f) = T·a1,
  // T = −S3⁻¹·S2ᵀ, and a1 the eigenvector of C1⁻¹·(S1 + S2·T) with 4ac − b² > 0.
  const Mat3 S1 = S.topLeftCorner<3, 3>();
  const Mat3 S2 = S.topRightCorner<3, 3>();
  const Mat3 S3 = S.bottomRightCorner<3, 3>();
  const Eigen::LLT<Mat3> llt(S3);
  if (llt.info() != Eigen::Success) {
    return fail(FitError::Code::planar, "conic ellipse fit: the points are collinear");
  }
  const Mat3 T = -llt.solve(S2.transpose());
  const Mat3 Mr = S1 + S2 * T;
  Mat3 M;  // C1⁻¹·Mr with C1 = [[0, 0, 2], [0, −1, 0], [2, 0, 0]]
  M.row(0) = 0.5 * Mr.row(2);
  M.row(1) = -Mr.row(1);
  M.row(2) = 0.5 * Mr.row(0);
  const Eigen::EigenSolver<Mat3> es(M);
  if (es.info() != Eigen::Success) {
    return fail(FitError::Code::no_convergence, "conic ellipse fit: eigen-decomposition failed");
  }
  int best = -1;
  double best_lambda = 0.0;
  for (int i = 0; i < 3; ++i) {
    const Vec3 v = es.eigenvectors().col(i).real();
    const double constraint = 4.0 * v(0) * v(2) - v(1) * v(1);
    const double lambda = es.eigenvalues()(i).real();
    if (constraint > 0.0 && (best < 0 || lambda < best_lambda)) {
      best = i;
      best_lambda = lambda;
    }
  }
  if (best < 0) {
    return fail(FitError::Code::not_an_ellipsoid, "conic ellipse fit: no ellipse solution");
  }
  Vec6 theta;
  const Vec3 a1 = es.eigenvectors().col(best).real();
  theta << a1, T * a1;

  Vec2 cq;
  Mat2 Qq;
  if (auto err = conicToCentred(theta, cq, Qq)) return Unexpected<FitError>{*err};

  // Back to original coordinates: p = μ + s·q.
  ConicEllipseFit f;
  f.radius = radius;
  f.samples = p.size();
  f.centre = n.mean + n.scale * cq;
  const Mat2 Q = Qq / (n.scale * n.scale);
  const Eigen::SelfAdjointEigenSolver<Mat2> eq(Q);
  const Vec2 lambda = eq.eigenvalues();  // ascending: the smallest belongs to the major axis
  f.semi_axes << 1.0 / std::sqrt(lambda(0)), 1.0 / std::sqrt(lambda(1));
  const Vec2 major = eq.eigenvectors().col(0);
  double angle = std::atan2(major.y(), major.x());
  if (angle <= -std::numbers::pi / 2) angle += std::numbers::pi;
  if (angle > std::numbers::pi / 2) angle -= std::numbers::pi;
  f.angle = angle;
  f.A2 = radius * eq.eigenvectors() * lambda.cwiseSqrt().asDiagonal() *
         eq.eigenvectors().transpose();
  const Vec2 lin = -2.0 * Q * f.centre;
  f.conic << Q(0, 0), 2.0 * Q(0, 1), Q(1, 1), lin.x(), lin.y(), f.centre.dot(Q * f.centre) - 1.0;
  f.residual_rms = residualRms(p, f.calibration());
  f.arc_deg = arcCoveredDeg(p, f.calibration());
  return f;
}

double arcCoveredDeg(std::span<const Vec2> p, const EllipseCalibration2d& cal) {
  if (p.empty()) return 0.0;
  std::vector<double> angle;
  angle.reserve(p.size());
  for (const Vec2& v : p) {
    const Vec2 c = cal.correct(v);
    angle.push_back(std::atan2(c.y(), c.x()));
  }
  std::sort(angle.begin(), angle.end());
  double gap = 2.0 * std::numbers::pi - (angle.back() - angle.front());  // across ±180°
  for (std::size_t i = 1; i < angle.size(); ++i) gap = std::max(gap, angle[i] - angle[i - 1]);
  return (2.0 * std::numbers::pi - gap) * 180.0 / std::numbers::pi;
}

NormComparison2d compareNorms(std::span<const Vec2> p, const EllipseCalibration2d& cal) {
  std::vector<Vec2> corrected;
  corrected.reserve(p.size());
  for (const Vec2& v : p) corrected.push_back(cal.correct(v));
  return {normStats(p), normStats(std::span<const Vec2>(corrected))};
}

}  // namespace imucal
