#include <imucal/estimator/naive.hpp>

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <string>
#include <vector>

namespace imucal {
namespace {

Unexpected<FitError> fail(FitError::Code code, std::string message) {
  return Unexpected<FitError>{FitError{code, std::move(message)}};
}

bool allFinite(std::span<const double> x) {
  return std::all_of(x.begin(), x.end(), [](double v) { return std::isfinite(v); });
}

struct MeanSe {
  double mean = 0.0;
  double se = 0.0;  ///< sample std (N−1) / √n
};

MeanSe meanAndStandardError(std::span<const double> x) {
  assert(x.size() >= 2);
  double sum = 0.0;
  for (double v : x) sum += v;
  const double n = static_cast<double>(x.size());
  const double mean = sum / n;
  double ss = 0.0;
  for (double v : x) ss += (v - mean) * (v - mean);
  return {mean, std::sqrt(ss / (n - 1.0)) / std::sqrt(n)};
}

}  // namespace

EllipsoidCalibration toEllipsoidCalibration(const AxisCalibration& cal, double radius) {
  EllipsoidCalibration e;
  e.A = cal.scale.cwiseInverse().asDiagonal();
  e.b = cal.offset;
  e.radius = radius;
  return e;
}

Result<TwoPointAxis, FitError> twoPointAxis(std::span<const double> up,
                                            std::span<const double> down, double reference) {
  if (!std::isfinite(reference) || reference == 0.0) {
    return fail(FitError::Code::invalid_options, "two-point: the reference component must be finite and non-zero");
  }
  if (up.size() < 2 || down.size() < 2) {
    return fail(FitError::Code::too_few_samples,
                "two-point: need at least 2 samples pointing up and 2 pointing down (have " +
                    std::to_string(up.size()) + " and " + std::to_string(down.size()) + ")");
  }
  if (!allFinite(up) || !allFinite(down)) {
    return fail(FitError::Code::non_finite, "two-point: a sample is NaN or Inf");
  }
  const MeanSe u = meanAndStandardError(up);
  const MeanSe d = meanAndStandardError(down);
  if (u.mean == d.mean) {
    return fail(FitError::Code::clustered, "two-point: the up and down means are equal (scale 0)");
  }
  const double se_sum = std::hypot(u.se, d.se);
  TwoPointAxis r;
  r.offset = 0.5 * (u.mean + d.mean);
  r.scale = (u.mean - d.mean) / (2.0 * reference);
  r.offset_std = 0.5 * se_sum;
  r.scale_std = se_sum / (2.0 * std::abs(reference));
  r.up_mean = u.mean;
  r.down_mean = d.mean;
  r.n_up = up.size();
  r.n_down = down.size();
  return r;
}

Result<AxisCalibration, FitError> twoPointFromMeans(const Vec3& up, const Vec3& down,
                                                    const Vec3& reference) {
  if (!up.allFinite() || !down.allFinite()) {
    return fail(FitError::Code::non_finite, "two-point: a mean is NaN or Inf");
  }
  if (!reference.allFinite() || (reference.array() == 0.0).any()) {
    return fail(FitError::Code::invalid_options, "two-point: every reference component must be finite and non-zero");
  }
  if ((up.array() == down.array()).any()) {
    return fail(FitError::Code::clustered, "two-point: an axis has equal up and down means (scale 0)");
  }
  AxisCalibration c;
  c.offset = 0.5 * (up + down);
  c.scale = (up - down).cwiseQuotient(2.0 * reference);
  return c;
}

double percentile(std::span<double> values, double p) {
  assert(!values.empty());
  assert(p >= 0.0 && p <= 100.0);
  const std::size_t n = values.size();
  const double h = static_cast<double>(n - 1) * p / 100.0;
  const auto k = std::min(static_cast<std::size_t>(std::floor(h)), n - 1);
  const double frac = h - static_cast<double>(k);
  auto kth = values.begin() + static_cast<std::ptrdiff_t>(k);
  std::nth_element(values.begin(), kth, values.end());
  const double lo = *kth;
  if (frac == 0.0 || k + 1 >= n) return lo;
  // The (k+1)-th order statistic is the smallest value of the upper partition.
  const double hi = *std::min_element(kth + 1, values.end());
  return lo + frac * (hi - lo);
}

Result<AxisExtremes, FitError> axisExtremes(std::span<const Vec3> m, double percentile_pct) {
  if (!std::isfinite(percentile_pct) || percentile_pct < 0.0 || percentile_pct >= 50.0) {
    return fail(FitError::Code::invalid_options, "naive: the percentile must be in [0, 50) %");
  }
  if (m.size() < kNaiveMinSamples) {
    return fail(FitError::Code::too_few_samples,
                "naive: need at least " + std::to_string(kNaiveMinSamples) + " samples (have " +
                    std::to_string(m.size()) + ")");
  }
  for (const Vec3& v : m) {
    if (!v.allFinite()) return fail(FitError::Code::non_finite, "naive: a sample is NaN or Inf");
  }
  AxisExtremes e;
  std::vector<double> axis(m.size());
  for (int j = 0; j < 3; ++j) {
    for (std::size_t i = 0; i < m.size(); ++i) axis[i] = m[i](j);
    e.lo(j) = percentile(axis, percentile_pct);
    e.hi(j) = percentile(axis, 100.0 - percentile_pct);
  }
  return e;
}

Result<AxisCalibration, FitError> naiveFromExtremes(std::span<const Vec3> m, double radius,
                                                    double percentile_pct) {
  if (!std::isfinite(radius) || radius <= 0.0) {
    return fail(FitError::Code::invalid_options, "naive: the radius must be finite and > 0");
  }
  auto ext = axisExtremes(m, percentile_pct);
  if (!ext) return Unexpected<FitError>{ext.error()};
  const AxisExtremes& e = ext.value();
  if ((e.hi.array() <= e.lo.array()).any()) {
    return fail(FitError::Code::clustered, "naive: an axis has no spread between its extremes");
  }
  AxisCalibration c;
  c.offset = 0.5 * (e.hi + e.lo);
  c.scale = 0.5 * (e.hi - e.lo) / radius;
  return c;
}

}  // namespace imucal
