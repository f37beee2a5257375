#pragma once
/// Batch 3D ellipsoid calibration of an accelerometer or magnetometer from tumble data.
///
/// Model: a sensor measures m = D·v + b + n, where v is the true vector (gravity or the local
/// field, |v| constant), D the distortion (scale factors, cross-coupling, soft iron), b the bias
/// (hard iron) and n white noise. Calibration finds A and b such that
///
///     corrected = A·(m − b),   |corrected| ≈ radius,
///
/// where radius is the reference magnitude the caller asks for (1 g for an accelerometer, the
/// field magnitude in µT for a magnetometer, or 1). A is determined up to a rotation on the left
/// (tumble data cannot see it); the methods below fix it as they say. The lab's form
/// corrected / radius = Atilde·m + Btilde is available from every result.
///
/// Methods:
///  - naive: per-axis scale and offset from robust extremes (percentiles) of each axis.
///  - lab:   the iterative least squares of Dorveaux et al. (2009), "Iterative calibration method
///           for inertial and magnetic sensors", as the lab uses it (A general 3×3).
///  - online: the recursive adjusted least squares of online_ellipsoid.hpp, sample by sample.
///  - mle:   geometric maximum likelihood: an ellipsoid-specific algebraic start (Li & Griffiths
///           2004), then Levenberg–Marquardt on the first-order orthogonal distance over b (3) and
///           a symmetric positive-definite A (6), with the O(σ²) bias of the fitted size removed.
#include <imucal/estimator/coverage.hpp>
#include <imucal/estimator/fit_error.hpp>
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace imucal {

/// corrected = A·(m − b); |corrected| ≈ radius.
struct EllipsoidCalibration {
  Mat3 A = Mat3::Identity();  ///< correction matrix [radius unit per sensor unit]
  Vec3 b = Vec3::Zero();      ///< bias [sensor unit]
  double radius = 1.0;        ///< magnitude of a corrected vector [radius unit]

  [[nodiscard]] Vec3 correct(const Vec3& m) const { return A * (m - b); }
  /// The lab's form: corrected / radius = Atilde·m + Btilde.
  [[nodiscard]] Mat3 atilde() const { return A / radius; }
  [[nodiscard]] Vec3 btilde() const { return -(A * b) / radius; }
  /// Size of the fitted ellipsoid in sensor units: the geometric mean of its semi-axes,
  /// 1/∛|det Atilde|.
  [[nodiscard]] double sensorRadius() const;
  /// From the lab's form; Atilde must be invertible.
  [[nodiscard]] static EllipsoidCalibration fromLabForm(const Mat3& Atilde, const Vec3& Btilde,
                                                        double radius);
};

/// online: the recursive estimator of online_ellipsoid.hpp run over the samples in order (at a
/// nominal 50 Hz when fitted here; the app feeds it the log's own time stamps).
enum class EllipsoidMethod { naive, lab, mle, online };

/// The table of methods: a new method is an enum value, a row here and a case in fitEllipsoid().
/// The command line takes its names and help from it, and `--method all` runs every row.
struct EllipsoidMethodInfo {
  EllipsoidMethod method;
  const char* name;     ///< as on the command line and in the params file
  const char* summary;  ///< one line for --help
};
inline constexpr std::array<EllipsoidMethodInfo, 4> kEllipsoidMethods{{
    {EllipsoidMethod::naive, "naive", "per-axis percentile extremes"},
    {EllipsoidMethod::lab, "lab", "iterative least squares of Dorveaux et al. 2009, as in the lab"},
    {EllipsoidMethod::mle, "mle", "geometric maximum likelihood"},
    {EllipsoidMethod::online, "online",
     "the recursive estimators sample by sample, with the gyro filter when the file has gyro columns"},
}};
[[nodiscard]] const char* name(EllipsoidMethod m);
[[nodiscard]] std::optional<EllipsoidMethod> parseEllipsoidMethod(const std::string& s);

struct EllipsoidFitOptions {
  double radius = 1.0;         ///< reference magnitude of the corrected vectors (> 0)
  int lab_iterations = 20;     ///< lab: number of iterations (>= 1)
  int max_iterations = 100;    ///< mle: Levenberg–Marquardt iteration limit (>= 1)
  bool correct_noise_bias = true;  ///< mle: remove the O(σ²) inflation of the fitted size
  double naive_percentile = 1.0;   ///< naive: robust extremes are the p-th and (100−p)-th percentiles [%]
  bool keep_history = false;   ///< lab: record Atilde, Btilde after every iteration
  /// naive and lab: on data that do not determine the ellipsoid (the geometric fit's bias std
  /// above a tenth of the radius, too small a part of the surface, or a residual above a quarter
  /// of the radius) return the fit anyway, with EllipsoidFit::warning saying why, instead of
  /// refusing (FitError clustered or not_an_ellipsoid): the lab's own function always returns one.
  bool keep_weak = false;

  /// Empty when valid, else why not.
  [[nodiscard]] std::optional<std::string> validate() const;
};

struct EllipsoidFit {
  EllipsoidCalibration cal;
  EllipsoidMethod method = EllipsoidMethod::mle;
  std::size_t samples = 0;  ///< samples used
  int iterations = 0;       ///< iterations run
  double residual_rms = 0;  ///< RMS of |corrected| − radius over the fit data [radius unit]
  /// mle and online: estimated standard deviation of the measurement noise [sensor unit].
  double noise_sigma = 0;
  /// mle and online: 1-σ standard deviation of each bias component [sensor unit].
  Vec3 bias_std = Vec3::Zero();
  /// Coverage of the fit data (coverage.hpp): their directions corrected by the geometric fit
  /// (the best-determined ellipsoid: the same for every method on the same data), by the
  /// method's own calibration when the geometric fit fails.
  DirectionCoverage coverage;
  /// Empty, or why the data do not determine this fit (EllipsoidFitOptions::keep_weak; naive and
  /// lab also when the coverage is below kSufficientCoverage or a face of directions is never
  /// reached: their extremes and their least squares are biased by the missing directions; mle
  /// judges by its own bias std and refuses instead).
  std::string warning;
  /// Empty, or a remark that does not make the fit weak: mle on a coverage below
  /// kSufficientCoverage or with a face never reached (its bias std says the data determine it,
  /// but the directions not seen rest on its model: worth a validation set).
  std::string note;
  /// lab with keep_history: (Atilde, Btilde) after each iteration.
  std::vector<std::pair<Mat3, Vec3>> history;
};

/// RMS of |corrected| − radius over the samples [radius unit].
[[nodiscard]] double residualRms(std::span<const Vec3> m, const EllipsoidCalibration& cal);

/// Fits an ellipsoid to the samples with the given method. Fails with a FitError on fewer
/// samples than needed, non-finite values, planar or clustered data, or a non-ellipsoid.
[[nodiscard]] Result<EllipsoidFit, FitError> fitEllipsoid(std::span<const Vec3> m,
                                                          EllipsoidMethod method,
                                                          const EllipsoidFitOptions& options = {});

}  // namespace imucal
