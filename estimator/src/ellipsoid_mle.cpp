#include <imucal/estimator/ellipsoid_mle.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <array>
#include <cmath>
#include <string>

namespace imucal {

namespace {

// Index pairs of the symmetric T in θ(3..8): xx, xy, xz, yy, yz, zz.
constexpr std::array<std::array<int, 2>, 6> kSym = {{{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}}};

Unexpected<FitError> fail(FitError::Code code, std::string message) {
  return Unexpected{FitError{code, std::move(message)}};
}

bool positiveDefinite(const Mat3& T) {
  const Eigen::LLT<Mat3> llt(T);
  return llt.info() == Eigen::Success;
}

/// Symmetric square root of a symmetric positive-definite matrix.
Mat3 sqrtSpd(const Mat3& M) {
  const Eigen::SelfAdjointEigenSolver<Mat3> es(M);
  return es.eigenvectors() * es.eigenvalues().cwiseSqrt().asDiagonal() *
         es.eigenvectors().transpose();
}

/// Mean and RMS distance from it: the frame in which the fits are well conditioned.
struct Normalisation {
  Vec3 mean;
  double scale;
};
Normalisation normalisation(std::span<const Vec3> m) {
  Vec3 mean = Vec3::Zero();
  for (const Vec3& x : m) mean += x;
  mean /= static_cast<double>(m.size());
  double ss = 0.0;
  for (const Vec3& x : m) ss += (x - mean).squaredNorm();
  const double scale = std::sqrt(ss / static_cast<double>(m.size()));
  return {mean, scale > 0.0 ? scale : 1.0};
}

/// Sum of squared residuals, or +inf when θ is not an ellipsoid.
double cost(const Vec9& theta, std::span<const Vec3> x) {
  Mat3 T;
  Vec3 b;
  unpackEllipsoid(theta, T, b);
  if (!positiveDefinite(T)) return std::numeric_limits<double>::infinity();
  double c = 0.0;
  for (const Vec3& xi : x) {
    const double r = ellipsoidResidual(theta, xi);
    c += r * r;
  }
  return std::isfinite(c) ? c : std::numeric_limits<double>::infinity();
}

/// Linear sphere fit |x|² = 2·cᵀx + k, the fallback start.
AlgebraicEllipsoid fitSphere(std::span<const Vec3> x) {
  Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
  Eigen::Vector4d g = Eigen::Vector4d::Zero();
  for (const Vec3& xi : x) {
    Eigen::Vector4d h;
    h << 2.0 * xi, 1.0;
    H += h * h.transpose();
    g += h * xi.squaredNorm();
  }
  const Eigen::Vector4d s = H.ldlt().solve(g);
  const Vec3 c = s.head<3>();
  const double rho2 = s(3) + c.squaredNorm();
  const double rho = rho2 > 0.0 ? std::sqrt(rho2) : 1.0;
  return {Mat3::Identity() / rho, c};
}

}  // namespace

Vec9 packEllipsoid(const Mat3& T, const Vec3& b) {
  Vec9 theta;
  theta.head<3>() = b;
  for (std::size_t k = 0; k < kSym.size(); ++k) {
    theta(3 + static_cast<int>(k)) = T(kSym[k][0], kSym[k][1]);
  }
  return theta;
}

void unpackEllipsoid(const Vec9& theta, Mat3& T, Vec3& b) {
  b = theta.head<3>();
  for (std::size_t k = 0; k < kSym.size(); ++k) {
    const double v = theta(3 + static_cast<int>(k));
    T(kSym[k][0], kSym[k][1]) = v;
    T(kSym[k][1], kSym[k][0]) = v;
  }
}

double ellipsoidResidual(const Vec9& theta, const Vec3& m, Vec9* d_theta) {
  Mat3 T;
  Vec3 b;
  unpackEllipsoid(theta, T, b);
  // r = (n − 1)/q with s = m − b, z = T·s, n = |z|, ẑ = z/n, w = T·ẑ, q = |w|.
  const Vec3 s = m - b;
  const Vec3 z = T * s;
  const double n = z.norm();
  const Vec3 zh = z / n;
  const Vec3 w = T * zh;
  const double q = w.norm();
  const double r = (n - 1.0) / q;
  if (d_theta != nullptr) {
    // dr = dn/q − (n − 1)·dq/q²; dn = ẑᵀdz; dq = ŵᵀ(dT·ẑ + T·(I − ẑẑᵀ)·dz/n); dz = dT·s − T·db.
    const Vec3 wh = w / q;
    const double c = (n - 1.0) / (q * q);
    const Vec3 Twh = T * wh;
    const Vec3 g = zh / q - (c / n) * (Twh - zh * zh.dot(Twh));  // ∂r/∂z
    d_theta->head<3>() = -(T * g);
    for (std::size_t k = 0; k < kSym.size(); ++k) {
      const int i = kSym[k][0];
      const int j = kSym[k][1];
      double d = g(i) * s(j) - c * wh(i) * zh(j);
      if (i != j) d += g(j) * s(i) - c * wh(j) * zh(i);
      (*d_theta)(3 + static_cast<int>(k)) = d;
    }
  }
  return r;
}

Mat9 ellipsoidFisherInformation(const Vec9& theta, std::span<const Vec3> points, double sigma) {
  Mat9 F = Mat9::Zero();
  Vec9 g;
  for (const Vec3& p : points) {
    (void)ellipsoidResidual(theta, p, &g);
    F.selfadjointView<Eigen::Lower>().rankUpdate(g);
  }
  F = F.selfadjointView<Eigen::Lower>();
  return F / (sigma * sigma);
}

Result<AlgebraicEllipsoid, FitError> fitEllipsoidAlgebraic(std::span<const Vec3> m) {
  if (m.size() < 9) return fail(FitError::Code::too_few_samples, "algebraic fit needs 9 samples");
  const Normalisation nz = normalisation(m);
  // φ = (x², y², z², 2yz, 2xz, 2xy, 2x, 2y, 2z, 1) for the quadric
  // a x² + b y² + c z² + 2f yz + 2g xz + 2h xy + 2p x + 2q y + 2r z + d = 0.
  Mat10 S = Mat10::Zero();
  for (const Vec3& mi : m) {
    const Vec3 x = (mi - nz.mean) / nz.scale;
    Vec10 phi;
    phi << x(0) * x(0), x(1) * x(1), x(2) * x(2), 2 * x(1) * x(2), 2 * x(0) * x(2),
        2 * x(0) * x(1), 2 * x(0), 2 * x(1), 2 * x(2), 1.0;
    S.selfadjointView<Eigen::Lower>().rankUpdate(phi);
  }
  S = S.selfadjointView<Eigen::Lower>();
  const Mat6 S11 = S.topLeftCorner<6, 6>();
  const Eigen::Matrix<double, 6, 4> S12 = S.topRightCorner<6, 4>();
  const Eigen::Matrix4d S22 = S.bottomRightCorner<4, 4>();
  const Eigen::LDLT<Eigen::Matrix4d> s22(S22);
  if (s22.info() != Eigen::Success) {
    return fail(FitError::Code::planar, "algebraic fit: singular scatter matrix");
  }
  const Mat6 Mred = S11 - S12 * s22.solve(S12.transpose());
  // Constraint vᵀ·C1·v = kJ − I² with k = 4 (Li & Griffiths 2004, eq. 11).
  Mat6 C1 = Mat6::Zero();
  C1.topLeftCorner<3, 3>() << -1, 1, 1, 1, -1, 1, 1, 1, -1;
  C1.bottomRightCorner<3, 3>() = -4.0 * Mat3::Identity();
  const Mat6 C1inv = C1.inverse();  // constant, exactly invertible (det = -256)
  const Eigen::EigenSolver<Mat6> es(C1inv * Mred);
  int best = -1;
  for (int i = 0; i < 6; ++i) {
    const auto ev = es.eigenvalues()(i);
    if (std::abs(ev.imag()) < 1e-12 * (1.0 + std::abs(ev.real())) && ev.real() > 0.0) {
      if (best < 0 || ev.real() < es.eigenvalues()(best).real()) best = i;
    }
  }
  if (best < 0) return fail(FitError::Code::not_an_ellipsoid, "algebraic fit: no ellipsoid");
  const Eigen::Matrix<double, 6, 1> v1 = es.eigenvectors().col(best).real();
  const Eigen::Vector4d v2 = -s22.solve(S12.transpose() * v1);
  Mat3 Q;
  Q << v1(0), v1(5), v1(4), v1(5), v1(1), v1(3), v1(4), v1(3), v1(2);
  const Vec3 lin = v2.head<3>();
  const double d = v2(3);
  const Eigen::FullPivLU<Mat3> lu(Q);
  if (!lu.isInvertible()) return fail(FitError::Code::not_an_ellipsoid, "algebraic fit: degenerate");
  const Vec3 c0 = -lu.solve(lin);
  const double k = c0.dot(Q * c0) - d;
  const Mat3 Mn = Q / k;
  if (!std::isfinite(k) || k == 0.0 || !positiveDefinite(Mn)) {
    return fail(FitError::Code::not_an_ellipsoid, "algebraic fit: the quadric is not an ellipsoid");
  }
  // Back from the normalised frame x = (m − μ)/s: T = T_n/s, b = μ + s·c0.
  return AlgebraicEllipsoid{sqrtSpd(Mn) / nz.scale, nz.mean + nz.scale * c0};
}

std::optional<std::string> MleOptions::validate() const {
  if (max_iterations < 1) return "max_iterations must be at least 1, got " + std::to_string(max_iterations);
  return std::nullopt;
}

Result<MleSolution, FitError> fitEllipsoidMle(std::span<const Vec3> m, const MleOptions& options) {
  if (auto why = options.validate()) return fail(FitError::Code::invalid_options, "mle: " + *why);
  if (m.size() < 10) return fail(FitError::Code::too_few_samples, "mle needs at least 10 samples");
  const Normalisation nz = normalisation(m);
  std::vector<Vec3> x(m.size());
  for (std::size_t i = 0; i < m.size(); ++i) x[i] = (m[i] - nz.mean) / nz.scale;

  AlgebraicEllipsoid start = fitSphere(x);
  if (auto alg = fitEllipsoidAlgebraic(x)) start = alg.value();
  Vec9 theta = packEllipsoid(start.T, start.b);
  double c = cost(theta, x);
  if (!std::isfinite(c)) return fail(FitError::Code::not_an_ellipsoid, "mle: no valid start");

  // Levenberg–Marquardt with Marquardt's diagonal scaling.
  double lambda = 1e-3;
  int it = 0;
  bool converged = false;
  Mat9 H;
  Vec9 g;
  Vec9 J;
  for (; it < options.max_iterations && !converged; ++it) {
    H.setZero();
    g.setZero();
    for (const Vec3& xi : x) {
      const double r = ellipsoidResidual(theta, xi, &J);
      H.selfadjointView<Eigen::Lower>().rankUpdate(J);
      g += J * r;
    }
    H = H.selfadjointView<Eigen::Lower>();
    bool stepped = false;
    while (lambda < 1e12) {
      Mat9 Hd = H;
      Hd.diagonal() += lambda * H.diagonal();
      const Eigen::LDLT<Mat9> ldlt(Hd);
      const Vec9 delta = -ldlt.solve(g);
      if (ldlt.info() != Eigen::Success || !delta.allFinite()) {
        lambda *= 10.0;
        continue;
      }
      const Vec9 trial = theta + delta;
      const double ct = cost(trial, x);
      if (ct <= c) {
        const bool small_step = delta.norm() < 1e-12 * (1.0 + theta.norm());
        const bool small_gain = (c - ct) <= 1e-15 * c;
        theta = trial;
        c = ct;
        lambda = std::max(lambda / 10.0, 1e-12);
        stepped = true;
        converged = small_step || small_gain;
        break;
      }
      lambda *= 10.0;
    }
    if (!stepped) converged = true;  // no descent direction left: at the minimum to precision
  }

  const double dof = static_cast<double>(x.size()) - 9.0;
  const double sigma2_n = c / dof;
  // Covariance from the Gauss–Newton information at the solution.
  H.setZero();
  for (const Vec3& xi : x) {
    (void)ellipsoidResidual(theta, xi, &J);
    H.selfadjointView<Eigen::Lower>().rankUpdate(J);
  }
  H = H.selfadjointView<Eigen::Lower>();
  const Eigen::LDLT<Mat9> info(H);
  if (info.info() != Eigen::Success || !(info.vectorD().minCoeff() > 0.0)) {
    return fail(FitError::Code::clustered, "mle: the data do not determine all 9 parameters");
  }
  Mat9 cov_n = sigma2_n * info.solve(Mat9::Identity());
  cov_n = 0.5 * (cov_n + cov_n.transpose()).eval();

  Mat3 Tn;
  Vec3 bn;
  unpackEllipsoid(theta, Tn, bn);
  if (options.correct_noise_bias) {
    // Semi-axis s_j → s_j − σ²/s_j, i.e. t_j → t_j / (1 − σ²·t_j²) for t_j = 1/s_j.
    const Eigen::SelfAdjointEigenSolver<Mat3> es(Tn);
    Vec3 t = es.eigenvalues();
    for (int j = 0; j < 3; ++j) {
      const double f = 1.0 - sigma2_n * t(j) * t(j);
      t(j) /= std::max(f, 0.5);
    }
    Tn = es.eigenvectors() * t.asDiagonal() * es.eigenvectors().transpose();
  }

  MleSolution sol;
  sol.T = Tn / nz.scale;
  sol.b = nz.mean + nz.scale * bn;
  sol.noise_sigma = nz.scale * std::sqrt(sigma2_n);
  // θ = (μ + s·b_n, T_n/s): scale the covariance blocks accordingly.
  Vec9 jac;
  jac << Vec3::Constant(nz.scale), Eigen::Matrix<double, 6, 1>::Constant(1.0 / nz.scale);
  sol.covariance = jac.asDiagonal() * cov_n * jac.asDiagonal();
  sol.iterations = it;
  if (!converged) {
    return fail(FitError::Code::no_convergence, "mle: Levenberg-Marquardt did not converge");
  }
  return sol;
}

}  // namespace imucal
