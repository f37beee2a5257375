#include <imucal/estimator/statistics.hpp>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace imucal {

NormStats scalarStats(std::span<const double> x) {
  NormStats s;
  s.n = x.size();
  if (x.empty()) return s;
  // Two passes: the mean first, then the centred sum of squares (no cancellation).
  double sum = 0.0;
  s.min = x.front();
  s.max = x.front();
  for (double v : x) {
    sum += v;
    s.min = std::min(s.min, v);
    s.max = std::max(s.max, v);
  }
  s.mean = sum / static_cast<double>(s.n);
  if (s.n > 1) {
    double ss = 0.0;
    for (double v : x) ss += (v - s.mean) * (v - s.mean);
    s.std = std::sqrt(ss / static_cast<double>(s.n - 1));
  }
  return s;
}

std::vector<double> norms(std::span<const Vec3> v) {
  std::vector<double> out;
  out.reserve(v.size());
  for (const Vec3& x : v) out.push_back(x.norm());
  return out;
}

std::vector<double> norms(std::span<const Vec2> v) {
  std::vector<double> out;
  out.reserve(v.size());
  for (const Vec2& x : v) out.push_back(x.norm());
  return out;
}

NormStats normStats(std::span<const Vec3> v) { return scalarStats(norms(v)); }

NormStats normStats(std::span<const Vec2> v) { return scalarStats(norms(v)); }

NormStats normStats(std::span<const Vec3> m, const EllipsoidCalibration& cal) {
  std::vector<double> n;
  n.reserve(m.size());
  for (const Vec3& x : m) n.push_back(cal.correct(x).norm());
  return scalarStats(n);
}

Histogram histogram(std::span<const double> x, std::size_t bins, double lo, double hi) {
  assert(bins >= 1);
  assert(std::isfinite(lo) && std::isfinite(hi) && lo <= hi);
  Histogram h;
  h.lo = lo;
  h.hi = hi;
  h.counts.assign(bins, 0);
  const double width = h.binWidth();
  for (double v : x) {
    if (!std::isfinite(v) || v < lo || v > hi) {
      ++h.outside;
      continue;
    }
    std::size_t k = 0;
    if (width > 0.0) {
      k = static_cast<std::size_t>(std::floor((v - lo) / width));
      k = std::min(k, bins - 1);  // v == hi, and rounding just below hi
    }
    ++h.counts[k];
  }
  return h;
}

Histogram histogram(std::span<const double> x, std::size_t bins) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  for (double v : x) {
    if (!std::isfinite(v)) continue;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  if (lo > hi) lo = hi = 0.0;  // no finite values
  return histogram(x, bins, lo, hi);
}

double rotationFreeMatrixError(const Mat3& A_unit, const Mat3& D_true, double magnitude) {
  // M = R·S with S = (MᵀM)^(1/2): the eigenvalues of S are the singular values σ_i of M, and
  // S − I has the same eigenvectors, so ‖S − I‖_F = sqrt(Σ (σ_i − 1)²). The symmetric
  // eigen-solver of MᵀM is accurate here because a calibration error keeps σ_i near 1.
  const Mat3 M = A_unit * D_true * magnitude;
  const Eigen::SelfAdjointEigenSolver<Mat3> es(M.transpose() * M, Eigen::EigenvaluesOnly);
  const Vec3 sigma = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return (sigma - Vec3::Ones()).norm();
}

double biasError(const Vec3& b_est, const Vec3& b_true) { return (b_est - b_true).norm(); }

}  // namespace imucal
