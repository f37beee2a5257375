#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/ellipsoid_mle.hpp>
#include <imucal/estimator/naive.hpp>
#include <imucal/estimator/online_ellipsoid.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <array>
#include <cmath>
#include <sstream>

#include "lab_pass.hpp"

namespace imucal {

EllipsoidCalibration EllipsoidCalibration::fromLabForm(const Mat3& Atilde, const Vec3& Btilde,
                                                       double radius) {
  EllipsoidCalibration cal;
  cal.A = radius * Atilde;
  cal.b = -Atilde.partialPivLu().solve(Btilde);
  cal.radius = radius;
  return cal;
}

double EllipsoidCalibration::sensorRadius() const {
  return 1.0 / std::cbrt(std::abs(atilde().determinant()));
}

const char* name(EllipsoidMethod m) {
  for (const EllipsoidMethodInfo& info : kEllipsoidMethods) {
    if (info.method == m) return info.name;
  }
  return "unknown";
}

std::optional<EllipsoidMethod> parseEllipsoidMethod(const std::string& s) {
  for (const EllipsoidMethodInfo& info : kEllipsoidMethods) {
    if (s == info.name) return info.method;
  }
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

double residualRms(std::span<const Vec3> m, const EllipsoidCalibration& cal) {
  double sum = 0.0;
  for (const Vec3& x : m) {
    const double r = cal.correct(x).norm() - cal.radius;
    sum += r * r;
  }
  return std::sqrt(sum / static_cast<double>(m.size()));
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


/// Dorveaux et al. (2009): with the current correction y = A·m + B, solve the linear least
/// squares min Σ |A_k·y + B_k − y/|y||² for A_k (3×3) and B_k (3), then A ← A_k·A,
/// B ← A_k·B + B_k. The 12 unknowns split by output row into three problems that share the
/// 4×4 normal matrix H = Σ [y;1][y;1]ᵀ, so one factorisation serves all three. Since
/// [y;1] = P·[m;1] with P = [A B; 0 1], H = P·(Σ [m;1][m;1]ᵀ)·Pᵀ comes from moments of the raw
/// data computed once; only the projections y/|y| need a pass over the samples per iteration.
Result<EllipsoidFit, FitError> fitLab(std::span<const Vec3> m, const EllipsoidFitOptions& opt) {
  Vec3 mean = Vec3::Zero();
  for (const Vec3& x : m) mean += x;
  mean /= static_cast<double>(m.size());
  // Centred samples d = m − mean, stored by coordinate so the per-iteration pass vectorises.
  const std::size_t n = m.size();
  std::vector<double> dx(n), dy(n), dz(n);
  for (std::size_t i = 0; i < n; ++i) {
    dx[i] = m[i](0) - mean(0);
    dy[i] = m[i](1) - mean(1);
    dz[i] = m[i](2) - mean(2);
  }
  // Moments of [d; 1]: Hc = Σ [d;1][d;1]ᵀ (Σd = 0 up to rounding, kept for exactness).
  Mat4 Hc = Mat4::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector4d h(dx[i], dy[i], dz[i], 1.0);
    Hc.noalias() += h * h.transpose();
  }

  Mat3 A = Mat3::Identity();
  Vec3 B = -mean;
  EllipsoidFit fit;
  for (int k = 0; k < opt.lab_iterations; ++k) {
    // In terms of d: y = A·d + (A·mean + B) =: A·d + c.
    const Vec3 c = A * mean + B;
    Mat4 P = Mat4::Identity();
    P.topLeftCorner<3, 3>() = A;
    P.topRightCorner<3, 1>() = c;
    const Mat4 H = P * Hc * P.transpose();
    // G = Σ [y;1]·(y/|y|)ᵀ = P·Σ [d;1]·(y/|y|)ᵀ: twelve sums over the samples.
    const std::array<double, 9> a{A(0, 0), A(0, 1), A(0, 2), A(1, 0), A(1, 1),
                                  A(1, 2), A(2, 0), A(2, 1), A(2, 2)};
    const std::array<double, 12> g =
        detail::labProjectionSums(dx.data(), dy.data(), dz.data(), n, a, {c(0), c(1), c(2)});
    Mat3 Gd;
    Gd << g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8];
    const Vec3 Gs(g[9], g[10], g[11]);
    Mat43 Gm;
    Gm.topRows<3>() = Gd;
    Gm.row(3) = Gs.transpose();
    const Mat43 G = P * Gm;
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

/// Samples of the geometric fit that checks a non-mle method's data: enough to judge a bias std of
/// a tenth of the radius many times over, few enough to cost about 1.4 ms.
constexpr std::size_t kDeterminacySamples = 1000;

/// Whether the data determine an ellipsoid at all, judged by the geometric fit (on at most
/// kDeterminacySamples evenly spaced samples when another method was asked for): it must converge, and its bias must
/// be known to better than a tenth of the radius. Methods that cannot tell by themselves (the
/// lab iteration shrinks towards a small sphere on a cap and reports a plausible fit) are held to
/// the same standard.
std::optional<FitError> checkDetermined(std::span<const Vec3> m, const MleSolution* own,
                                        std::optional<MleSolution>* reference = nullptr) {
  std::optional<MleSolution> sub_fit;
  double std_scale = 1.0;
  if (own == nullptr) {
    const std::size_t stride = (m.size() + kDeterminacySamples - 1) / kDeterminacySamples;
    std::vector<Vec3> sub;
    sub.reserve(m.size() / stride + 1);
    for (std::size_t i = 0; i < m.size(); i += stride) sub.push_back(m[i]);
    auto r = fitEllipsoidMle(sub);
    if (!r) {
      return FitError{FitError::Code::clustered,
                      "the data do not determine an ellipsoid (the geometric fit fails: " +
                          r.error().message + "): tumble the sensor through more orientations"};
    }
    sub_fit = r.value();
    own = &*sub_fit;
    if (reference != nullptr) *reference = sub_fit;
    std_scale = std::sqrt(static_cast<double>(sub.size()) / static_cast<double>(m.size()));
  }
  const double radius_sensor = EllipsoidCalibration{own->T, own->b, 1.0}.sensorRadius();
  const double bias_std =
      std_scale * own->covariance.topLeftCorner<3, 3>().diagonal().cwiseSqrt().maxCoeff();
  if (!(bias_std < 0.1 * radius_sensor)) {
    std::ostringstream os;
    os << "the samples cover too small a part of the ellipsoid to determine it (bias std "
       << bias_std / radius_sensor << " of the radius): tumble the sensor through more orientations";
    return FitError{FitError::Code::clustered, os.str()};
  }
  return std::nullopt;
}

Result<EllipsoidFit, FitError> fitMleMethod(std::span<const Vec3> m,
                                            const EllipsoidFitOptions& opt) {
  MleOptions mo;
  mo.max_iterations = opt.max_iterations;
  mo.correct_noise_bias = opt.correct_noise_bias;
  auto r = fitEllipsoidMle(m, mo);
  if (!r) {
    FitError e = r.error();
    if (e.code == FitError::Code::no_convergence) {
      e.message += ": the samples may cover too small a part of the ellipsoid";
    }
    return Unexpected{e};
  }
  const MleSolution& s = r.value();
  if (auto err = checkDetermined(m, &s)) return Unexpected{*err};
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

Result<EllipsoidFit, FitError> fitOnlineMethod(std::span<const Vec3> m,
                                               const EllipsoidFitOptions& opt) {
  OnlineEllipsoidOptions oo;
  oo.radius = opt.radius;
  auto created = OnlineEllipsoid::create(oo);
  if (!created) return Unexpected{FitError{FitError::Code::invalid_options, created.error()}};
  OnlineEllipsoid est = std::move(created).value();
  constexpr std::int64_t kStepNs = 20'000'000;  // a nominal 50 Hz
  for (std::size_t i = 0; i < m.size(); ++i) (void)est.update(m[i], static_cast<std::int64_t>(i) * kStepNs);
  (void)est.solve();
  auto fit = est.fit();
  if (fit) fit.value().residual_rms = residualRms(m, fit.value().cal);
  return fit;
}

/// The warning of a naive or lab fit (EllipsoidFit::warning): why the data do not determine it.
std::string weakWarning(const std::optional<FitError>& undetermined, const DirectionCoverage& c) {
  const bool low = c.fraction < kSufficientCoverage || c.never_reached;
  if (!undetermined && !low) return {};
  std::string w = undetermined ? undetermined->message : std::string();
  const std::string advice = ": tumble the sensor through more orientations";
  if (low && w.size() >= advice.size() && w.compare(w.size() - advice.size(), advice.size(), advice) == 0) {
    w.resize(w.size() - advice.size());  // said once, at the end
  }
  if (low) {
    if (!w.empty()) w += "; ";
    w += "coverage " + std::to_string(std::lround(100 * c.fraction)) + " % of directions (" +
         std::to_string(static_cast<int>(100 * kSufficientCoverage)) + " % and every face needed to determine the fit" +
         (c.missing.empty() ? std::string() : "; " + c.missing) +
         "): the fit extrapolates the missing directions; tumble the sensor through more orientations";
  }
  return w;
}

}  // namespace

Result<EllipsoidFit, FitError> fitEllipsoid(std::span<const Vec3> m, EllipsoidMethod method,
                                            const EllipsoidFitOptions& options) {
  if (auto why = options.validate()) return fail(FitError::Code::invalid_options, *why);
  if (auto err = checkInput(m)) return Unexpected{*err};
  const bool weak_ok = options.keep_weak && (method == EllipsoidMethod::naive || method == EllipsoidMethod::lab);
  std::optional<MleSolution> reference;
  std::optional<FitError> undetermined;
  if (method != EllipsoidMethod::mle) {
    if (auto err = checkDetermined(m, nullptr, &reference)) {
      if (!weak_ok) return Unexpected{*err};
      undetermined = *err;
    }
  }
  Result<EllipsoidFit, FitError> fit = fail(FitError::Code::invalid_options, "unknown method");
  switch (method) {
    case EllipsoidMethod::lab: fit = fitLab(m, options); break;
    case EllipsoidMethod::mle: fit = fitMleMethod(m, options); break;
    case EllipsoidMethod::naive: fit = fitNaiveMethod(m, options); break;
    case EllipsoidMethod::online: fit = fitOnlineMethod(m, options); break;
  }
  if (!fit) return fit;
  if (auto err = checkCoverage(m, fit.value().cal, fit.value().residual_rms)) {
    if (!weak_ok) return Unexpected{*err};
    if (!undetermined) undetermined = *err;
  }
  EllipsoidFit& f = fit.value();
  f.coverage = reference ? directionCoverage(m, reference->T, reference->b) : directionCoverage(m, f.cal.A, f.cal.b);
  if (method == EllipsoidMethod::naive || method == EllipsoidMethod::lab) f.warning = weakWarning(undetermined, f.coverage);
  if (method == EllipsoidMethod::mle && (f.coverage.fraction < kSufficientCoverage || f.coverage.never_reached)) {
    f.note = "coverage " + std::to_string(std::lround(100 * f.coverage.fraction)) + " % of directions" +
             (f.coverage.missing.empty() ? std::string() : " (" + f.coverage.missing + ")") +
             ": determined by its bias std, but the directions not seen rest on the ellipsoid model; check it on "
             "validation data";
  }
  return fit;
}

}  // namespace imucal
