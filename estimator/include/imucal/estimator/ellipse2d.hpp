#pragma once
/// 2D ellipse fits for a sensor rotated in one plane (a magnetometer turned about its z axis).
///
/// Common correction form: corrected = A2·(p − centre), |corrected| ≈ radius, with radius the
/// known magnitude R the caller asks for (the horizontal field in µT, or 1).
///
/// (a) Axis-aligned ellipse, two-step least squares. Model
///         (x − x0)²/a² + (y − y0)²/b² = R²,   R known,
///     so the curve's semi-axes are a·R and b·R and A2 = diag(1/a, 1/b). Multiplying by a² gives
///     the linear form
///         x² + A·y² + B·x + C·y + D = 0,
///         A = a²/b²,  B = −2·x0,  C = −2·A·y0,  D = x0² + A·y0² − a²·R².
///     Step 1 solves the linear least squares  [y², x, y, 1]·[A, B, C, D]ᵀ = −x²  (column-pivoting
///     QR of the N×4 matrix, on points centred and scaled isotropically for conditioning, which
///     keeps the form); step 2 recovers x0 = −B/2, y0 = −C/(2A), a = sqrt(x0² + A·y0² − D)/R,
///     b = a/sqrt(A). Needs A > 0 and x0² + A·y0² − D > 0 (else not_an_ellipsoid).
///
/// (b) General conic with cross-coupling (a rotated ellipse):
///         a·x² + b·xy + c·y² + d·x + e·y + f = 0,
///     fitted by the ellipse-specific direct least squares of Fitzgibbon, Pilu & Fisher (1999),
///     "Direct least square fitting of ellipses", in the numerically stable form of Halíř & Flusser
///     (1998), constraint 4ac − b² = 1, on centred and isotropically scaled points. Because an
///     ellipse-specific fit returns an ellipse even for points on a hyperbola, the unconstrained
///     algebraic fit (‖θ‖ = 1 on the same scaled points) is also computed, and the input is
///     rejected as not_an_ellipsoid when that best conic is not an ellipse (b² − 4ac >= 0 or an
///     empty/imaginary ellipse); in practice this rejects short noisy arcs (a quarter arc with 5 %
///     noise) while a half arc with a few % noise passes. Writing the fitted conic as (p − c)ᵀ·Q·(p − c) = 1, the semi-axes
///     are 1/sqrt(eig(Q)) and A2 = R·Q^(1/2), the symmetric positive-definite square root: the
///     correction that adds no rotation (any rotation on the left is unobservable).
///
/// Errors (FitError::Code): too_few_samples (fewer than 4 points for (a), 5 for (b)), non_finite,
/// invalid_options (radius not finite or <= 0), clustered (all points coincide, or they do not fix
/// the model), planar (the points are collinear), not_an_ellipsoid (the fitted conic is not a real
/// ellipse).
#include <imucal/estimator/fit_error.hpp>
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/statistics.hpp>
#include <imucal/estimator/types.hpp>

#include <cstddef>
#include <span>

namespace imucal {

/// corrected = A·(p − centre); |corrected| ≈ radius.
struct EllipseCalibration2d {
  Mat2 A = Mat2::Identity();      ///< correction [radius unit per sensor unit]
  Vec2 centre = Vec2::Zero();     ///< centre (hard-iron offset) [sensor unit]
  double radius = 1.0;            ///< magnitude of a corrected vector [radius unit]

  [[nodiscard]] Vec2 correct(const Vec2& p) const { return A * (p - centre); }
};

/// Result of the axis-aligned two-step fit (a).
struct AxisAlignedEllipseFit {
  Vec2 centre = Vec2::Zero();  ///< (x0, y0) [sensor unit]
  double a = 1.0;              ///< x scale: semi-axis along x is a·radius [sensor unit per radius unit]
  double b = 1.0;              ///< y scale: semi-axis along y is b·radius
  double radius = 1.0;         ///< R, as given
  Eigen::Vector4d coefficients = Eigen::Vector4d::Zero();  ///< (A, B, C, D) of the linear form, original coordinates
  std::size_t samples = 0;
  double residual_rms = 0.0;   ///< RMS of |corrected| − R over the fit points [radius unit]
  /// Standard deviations of (x0, y0, a, b) [sensor unit, sensor unit, 1, 1]: the covariance
  /// σ̂²·(MᵀM)⁻¹ of step 1 (σ̂² the mean squared residual of the linear form, N − 4 degrees of
  /// freedom) carried through step 2 by its Jacobian. An approximation (the noise enters the
  /// matrix too), but it grows as the points stop determining the ellipse.
  Eigen::Vector4d param_std = Eigen::Vector4d::Zero();
  double arc_deg = 0.0;        ///< arc of the fitted ellipse the points cover (arcCoveredDeg) [deg]

  [[nodiscard]] Vec2 semiAxes() const { return {a * radius, b * radius}; }
  /// A2 = diag(1/a, 1/b).
  [[nodiscard]] EllipseCalibration2d calibration() const;
};

/// Result of the general conic fit (b).
struct ConicEllipseFit {
  Vec2 centre = Vec2::Zero();     ///< [sensor unit]
  Vec2 semi_axes = Vec2::Ones();  ///< (major, minor) semi-axis lengths [sensor unit]
  double angle = 0.0;             ///< angle of the major axis from +x, counter-clockwise, in (−π/2, π/2] [rad]
  Mat2 A2 = Mat2::Identity();     ///< R·Q^(1/2), symmetric positive definite [radius unit per sensor unit]
  double radius = 1.0;            ///< R, as given
  /// (a, b, c, d, e, f) in original coordinates, scaled so that the conic is −1 at the centre
  /// (a·x² + b·xy + c·y² + d·x + e·y + f = (p − centre)ᵀQ(p − centre) − 1).
  Eigen::Matrix<double, 6, 1> conic = Eigen::Matrix<double, 6, 1>::Zero();
  std::size_t samples = 0;
  double residual_rms = 0.0;      ///< RMS of |corrected| − R over the fit points [radius unit]
  double arc_deg = 0.0;           ///< arc of the fitted ellipse the points cover (arcCoveredDeg) [deg]

  [[nodiscard]] EllipseCalibration2d calibration() const { return {A2, centre, radius}; }
};

/// Fit (a). Needs at least 4 points.
[[nodiscard]] Result<AxisAlignedEllipseFit, FitError> fitAxisAlignedEllipse(
    std::span<const Vec2> p, double radius);

/// Fit (b). Needs at least 5 points.
[[nodiscard]] Result<ConicEllipseFit, FitError> fitConicEllipse(std::span<const Vec2> p,
                                                                double radius);

/// The arc of the fitted ellipse that the points cover [deg], in (0, 360]: the angles of the
/// corrected points A·(p − centre) about the origin (on the circle, where an angle is the
/// ellipse's parameter), 360° minus the largest gap between neighbouring angles. A full turn
/// gives nearly 360; a quarter arc about 90 when the fit is right, and less when a short arc has
/// pulled the fit onto a larger ellipse (the usual failure).
[[nodiscard]] double arcCoveredDeg(std::span<const Vec2> p, const EllipseCalibration2d& cal);

/// Below this covered arc [deg] neither fit is determined by the points (a centre and two or
/// three scales from less than half an ellipse: on a quarter arc with 5 % noise the two-step fit
/// returned b = 4.8 for a true 0.8, with a smaller residual than the truth). The check a caller
/// should print as a warning.
inline constexpr double kMinDeterminingArcDeg = 180.0;

/// Norm statistics of the raw points (|p|) and of the corrected points (|A·(p − centre)|).
struct NormComparison2d {
  NormStats before;
  NormStats after;
};
[[nodiscard]] NormComparison2d compareNorms(std::span<const Vec2> p,
                                            const EllipseCalibration2d& cal);

}  // namespace imucal
