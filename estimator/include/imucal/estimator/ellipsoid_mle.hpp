#pragma once
/// Geometric maximum-likelihood ellipsoid fit, and the pieces it is built from.
///
/// Surface: { m : |T·(m − b)| = 1 } with T symmetric positive definite (6 parameters) and the
/// centre b (3): the 9 identifiable parameters of a tumble calibration. Choosing T symmetric
/// fixes the rotation that tumble data cannot see (any R·T maps the ellipsoid to the sphere too).
///
/// Noise model: m = p + n, p on the surface, n ~ N(0, σ²·I). The maximum-likelihood estimate
/// minimises the sum of squared orthogonal distances; we use their first-order (Sampson) form
///
///     r(m; θ) = (|z| − 1) / |T·ẑ|,   z = T·(m − b),   ẑ = z/|z|,
///
/// which is exact for a sphere and differs from the orthogonal distance by O(r²·curvature)
/// otherwise. Because r is a distance in measurement units, shrinking T does not reduce it, so
/// the fit cannot collapse on partial coverage (unlike the residual |A·m + B| − 1).
///
/// The least-squares surface of noisy points is inflated: a point at distance n from a sphere of
/// radius ρ lies on average σ²/ρ outside it (E|p + n| ≈ ρ + σ²/ρ in 3D). With correct_noise_bias
/// each semi-axis s of the fit is shrunk to s − σ̂²/s, with σ̂² from the residuals.
#include <imucal/estimator/fit_error.hpp>
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <optional>
#include <span>
#include <string>

namespace imucal {

/// Parameter vector θ = (b_x, b_y, b_z, T_xx, T_xy, T_xz, T_yy, T_yz, T_zz).
[[nodiscard]] Vec9 packEllipsoid(const Mat3& T, const Vec3& b);
void unpackEllipsoid(const Vec9& theta, Mat3& T, Vec3& b);

/// The first-order orthogonal distance of m to the ellipsoid θ [sensor unit], and optionally its
/// gradient with respect to θ.
[[nodiscard]] double ellipsoidResidual(const Vec9& theta, const Vec3& m, Vec9* d_theta = nullptr);

/// Fisher information of θ for samples whose noise-free points lie on the ellipsoid θ, each
/// measured with isotropic noise of standard deviation sigma: Σ g·gᵀ / σ², g = ∂r/∂θ at the
/// point. Only the normal component of the noise informs θ; the tangent components are absorbed
/// by the unknown directions. Its inverse is the Cramér–Rao bound of any unbiased estimator.
[[nodiscard]] Mat9 ellipsoidFisherInformation(const Vec9& theta, std::span<const Vec3> points,
                                              double sigma);

/// Ellipsoid-specific algebraic fit (Li & Griffiths 2004, constraint 4J − I² = 1): the quadric
/// minimising the algebraic distance among ellipsoids. Returns T (symmetric, positive definite)
/// and b. Used as the start of the geometric fit.
struct AlgebraicEllipsoid {
  Mat3 T;
  Vec3 b;
};
[[nodiscard]] Result<AlgebraicEllipsoid, FitError> fitEllipsoidAlgebraic(std::span<const Vec3> m);

struct MleOptions {
  int max_iterations = 100;        ///< Levenberg–Marquardt iteration limit (>= 1)
  bool correct_noise_bias = true;  ///< shrink the semi-axes by σ̂²/s (see above)

  /// Empty when valid, else why not (naming the option).
  [[nodiscard]] std::optional<std::string> validate() const;
};

struct MleSolution {
  Mat3 T;               ///< symmetric positive definite, |T·(m − b)| ≈ 1 on the data
  Vec3 b;               ///< centre [sensor unit]
  double noise_sigma;   ///< σ̂ from the residuals, Σr²/(N − 9) [sensor unit]
  Mat9 covariance;      ///< σ̂²·(JᵀJ)⁻¹ of θ at the solution, in the order of packEllipsoid
  int iterations;
};

/// The geometric fit from the algebraic start (a sphere fit when that is not an ellipsoid).
/// Expects finite, non-planar input (fitEllipsoid checks it); invalid options are
/// FitError::Code::invalid_options.
[[nodiscard]] Result<MleSolution, FitError> fitEllipsoidMle(std::span<const Vec3> m,
                                                            const MleOptions& options = {});

}  // namespace imucal
