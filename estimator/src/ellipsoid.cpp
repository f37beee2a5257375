#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/ellipsoid_mle.hpp>
#include <imucal/estimator/naive.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <sstream>

namespace imucal {

EllipsoidCalibration EllipsoidCalibration::fromLabForm(const Mat3& Atilde, const Vec3& Btilde,
                                                       double radius) {
  EllipsoidCalibration cal;
  cal.A = radius * Atilde;
  cal.b = -Atilde.partialPivLu().solve(Btilde);
  cal.radius = radius;
  return cal;
}

const char* name(EllipsoidMethod m) {
  switch (m) {
    case EllipsoidMethod::naive: return "naive";
    case EllipsoidMethod::lab: return "lab";
    case EllipsoidMethod::mle: return "mle";
  }
  return "unknown";
}

std::optional<EllipsoidMethod> parseEllipsoidMethod(const std::string& s) {
  if (s == "naive") return EllipsoidMethod::naive;
  if (s == "lab") return EllipsoidMethod::lab;
  if (s == "mle") return EllipsoidMethod::mle;
  return std::nullopt;
}

std::optional<std::string> EllipsoidFitOptions::validate() const {
  if (!(radius > 0.0) || !std::isfinite(radius)) return "radius must be a positive finite number";
  if (lab_iterations < 1) return "lab iterations must be at least 1";
  if (max_iterations < 1) return "mle iteration limit must be at least 1";
  if (!(naive_percentile >= 0.0 && naive_percentile < 50.0)) {
    return "naive percentile must be in [0, 50)";
  }
  return std::nullopt;
}

namespace {

constexpr std::size_t kMinSamples = 10;  // 9 ellipsoid parameters, plus one to see a residual

Unexpected<FitError> fail(FitError::Code code, std::string message) {
  return Unexpected{FitError{code, std::move(message)}};
}

/// Checks that hold for every method before fitting: enough samples, all finite, not planar.
std::optional<FitError> checkInput(std::span<const Vec3> m) {
  if (m.size() < kMinSamples) {
    std::ostringstream os;
    os << "need at least " << kMinSamples << " samples for a 3D ellipsoid, got " << m.size();
    return FitError{FitError::Code::too_few_samples, os.str()};
  }
  Vec3 mean = Vec3::Zero();
  for (std::size_t i = 0; i < m.size(); ++i) {
    if (!m[i].allFinite()) {
      std::ostringstream os;
      os << "sample " << i << " is not finite";
      return FitError{FitError::Code::non_finite, os.str()};
    }
    mean += m[i];
  }
  mean /= static_cast<double>(m.size());
  Mat3 cov = Mat3::Zero();
  for (const Vec3& x : m) cov += (x - mean) * (x - mean).transpose();
  const Vec3 ev = Eigen::SelfAdjointEigenSolver<Mat3>(cov, Eigen::EigenvaluesOnly).eigenvalues();
  if (!(ev(2) > 0.0) || ev(0) < 1e-8 * ev(2)) {
    return FitError{FitError::Code::planar,
                    "the samples lie in a plane or on a line: rotate the sensor about more than "
                    "one axis"};
  }
  return std::nullopt;
}

/// Checks that a fitted calibration describes the data rather than noise: the data cover enough
/// of the surface, the surface is not vastly larger than the cloud, and the residual is small.
std::optional<FitError> checkCoverage(std::span<const Vec3> m, const EllipsoidCalibration& cal,
                                      double residual_rms) {
  Vec3 mean = Vec3::Zero();
  for (const Vec3& x : m) mean += x;
  mean /= static_cast<double>(m.size());
  Mat3 cov = Mat3::Zero();
  Mat3 dirs = Mat3::Zero();
  for (const Vec3& x : m) {
    cov += (x - mean) * (x - mean).transpose();
    const Vec3 u = cal.correct(x).normalized();
    dirs += u * u.transpose();
  }
  const auto n = static_cast<double>(m.size());
  const double cloud_extent =
      std::sqrt(Eigen::SelfAdjointEigenSolver<Mat3>(cov / n, Eigen::EigenvaluesOnly).eigenvalues()(2));
  // Semi-axes of the fitted ellipsoid are the inverse singular values of Atilde.
  const Mat3 AtA = cal.atilde().transpose() * cal.atilde();
  const double smallest_sv = std::sqrt(std::max(
      Eigen::SelfAdjointEigenSolver<Mat3>(AtA, Eigen::EigenvaluesOnly).eigenvalues()(0), 0.0));
  const double largest_semi_axis = 1.0 / smallest_sv;
  const double thinnest_direction =
      Eigen::SelfAdjointEigenSolver<Mat3>(dirs / n, Eigen::EigenvaluesOnly).eigenvalues()(0);
  if (!std::isfinite(largest_semi_axis) || largest_semi_axis > 10.0 * cloud_extent ||
      thinnest_direction < 0.005) {
    return FitError{FitError::Code::clustered,
                    "the samples cover too small a part of the ellipsoid to determine it: tumble "
                    "the sensor through more orientations"};
  }
  if (!(residual_rms < 0.25 * cal.radius)) {
    std::ostringstream os;
    os << "the fitted ellipsoid does not describe the data (residual " << residual_rms / cal.radius
       << " of the radius)";
    return FitError{FitError::Code::not_an_ellipsoid, os.str()};
  }
  return std::nullopt;
}

double residualRms(std::span<const Vec3> m, const EllipsoidCalibration& cal) {
  double sum = 0.0;
  for (const Vec3& x : m) {
    const double r = cal.correct(x).norm() - cal.radius;
    sum += r * r;
  }
  return std::sqrt(sum / static_cast<double>(m.size()));
}

/// Dorveaux et al. (2009): with the current correction y = A·m + B, solve the linear least
/// squares min Σ |A_k·y + B_k − y/|y||² for A_k (3×3) and B_k (3), then A ← A_k·A,
/// B ← A_k·B + B_k. The 12 unknowns split by output row into three problems that share the
/// 4×4 normal matrix Σ [y;1][y;1]ᵀ, so one factorisation serves all three.
Result<EllipsoidFit, FitError> fitLab(std::span<const Vec3> m, const EllipsoidFitOptions& opt) {
  Vec3 mean = Vec3::Zero();
  for (const Vec3& x : m) mean += x;
  mean /= static_cast<double>(m.size());

  Mat3 A = Mat3::Identity();
  Vec3 B = -mean;
  EllipsoidFit fit;
  using Mat4 = Eigen::Matrix4d;
  using Mat43 = Eigen::Matrix<double, 4, 3>;
  using Vec4 = Eigen::Vector4d;
  for (int k = 0; k < opt.lab_iterations; ++k) {
    Mat4 H = Mat4::Zero();
    Mat43 G = Mat43::Zero();
    for (const Vec3& x : m) {
      const Vec3 y = A * x + B;
      const double ny = y.norm();
      if (!(ny > 0.0)) continue;  // a sample exactly at the centre has no projection
      Vec4 h;
      h << y, 1.0;
      H.selfadjointView<Eigen::Lower>().rankUpdate(h);
      G.noalias() += h * (y / ny).transpose();
    }
    H = H.selfadjointView<Eigen::Lower>();
    const Eigen::LDLT<Mat4> ldlt(H);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0)) {
      return fail(FitError::Code::planar, "lab: the normal equations are singular");
    }
    const Mat43 X = ldlt.solve(G);
    const Mat3 Ak = X.topRows<3>().transpose();
    const Vec3 Bk = X.row(3).transpose();
    A = (Ak * A).eval();
    B = (Ak * B + Bk).eval();
    if (!A.allFinite() || !B.allFinite()) {
      return fail(FitError::Code::no_convergence, "lab: the iteration diverged");
    }
    if (opt.keep_history) fit.history.emplace_back(A, B);
  }
  if (std::abs(A.determinant()) < 1e-300) {
    return fail(FitError::Code::not_an_ellipsoid, "lab: the correction matrix is singular");
  }
  fit.cal = EllipsoidCalibration::fromLabForm(A, B, opt.radius);
  fit.method = EllipsoidMethod::lab;
  fit.samples = m.size();
  fit.iterations = opt.lab_iterations;
  fit.residual_rms = residualRms(m, fit.cal);
  return fit;
}

Result<EllipsoidFit, FitError> fitMleMethod(std::span<const Vec3> m,
                                            const EllipsoidFitOptions& opt) {
  MleOptions mo;
  mo.max_iterations = opt.max_iterations;
  mo.correct_noise_bias = opt.correct_noise_bias;
  auto r = fitEllipsoidMle(m, mo);
  if (!r) return Unexpected{r.error()};
  const MleSolution& s = r.value();
  EllipsoidFit fit;
  fit.cal.A = opt.radius * s.T;
  fit.cal.b = s.b;
  fit.cal.radius = opt.radius;
  fit.method = EllipsoidMethod::mle;
  fit.samples = m.size();
  fit.iterations = s.iterations;
  fit.noise_sigma = s.noise_sigma;
  fit.bias_std = s.covariance.topLeftCorner<3, 3>().diagonal().cwiseSqrt();
  fit.residual_rms = residualRms(m, fit.cal);
  return fit;
}

Result<EllipsoidFit, FitError> fitNaiveMethod(std::span<const Vec3> m,
                                              const EllipsoidFitOptions& opt) {
  auto axes = naiveFromExtremes(m, opt.radius, opt.naive_percentile);
  if (!axes) return Unexpected{axes.error()};
  EllipsoidFit fit;
  fit.cal = toEllipsoidCalibration(axes.value(), opt.radius);
  fit.method = EllipsoidMethod::naive;
  fit.samples = m.size();
  fit.residual_rms = residualRms(m, fit.cal);
  return fit;
}

}  // namespace

Result<EllipsoidFit, FitError> fitEllipsoid(std::span<const Vec3> m, EllipsoidMethod method,
                                            const EllipsoidFitOptions& options) {
  if (auto why = options.validate()) return fail(FitError::Code::invalid_options, *why);
  if (auto err = checkInput(m)) return Unexpected{*err};
  Result<EllipsoidFit, FitError> fit = fail(FitError::Code::invalid_options, "unknown method");
  switch (method) {
    case EllipsoidMethod::lab: fit = fitLab(m, options); break;
    case EllipsoidMethod::mle: fit = fitMleMethod(m, options); break;
    case EllipsoidMethod::naive: fit = fitNaiveMethod(m, options); break;
  }
  if (!fit) return fit;
  if (auto err = checkCoverage(m, fit.value().cal, fit.value().residual_rms)) return Unexpected{*err};
  return fit;
}

}  // namespace imucal
