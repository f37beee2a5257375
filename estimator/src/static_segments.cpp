#include <imucal/estimator/static_segments.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace imucal {

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h), v.end());
  const double hi = v[h];
  if (v.size() % 2 == 1) return hi;
  const double lo = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h));
  return 0.5 * (lo + hi);
}

SignalSegment summarise(std::span<const Vec3> x, std::size_t b, std::size_t e, bool st) {
  SignalSegment s;
  s.begin = b;
  s.end = e;
  s.is_static = st;
  Vec3 mean = Vec3::Zero();
  Vec3 m2 = Vec3::Zero();
  double n = 0.0;
  for (std::size_t k = b; k < e; ++k) {  // Welford
    n += 1.0;
    const Vec3 d = x[k] - mean;
    mean += d / n;
    m2 += d.cwiseProduct(x[k] - mean);
  }
  s.mean = mean;
  s.std = n > 1.0 ? Vec3((m2 / (n - 1.0)).cwiseSqrt()) : Vec3(Vec3::Zero());
  return s;
}

}  // namespace

std::optional<std::string> StaticSegmentOptions::validate() const {
  if (!(window_s > 0.0) || !std::isfinite(window_s)) return "window_s must be positive";
  if (!(min_static_s >= 0.0) || !std::isfinite(min_static_s)) return "min_static_s must be >= 0";
  if (!(std_factor > 0.0) || !std::isfinite(std_factor)) return "std_factor must be positive";
  if (!(mean_factor > 0.0) || !std::isfinite(mean_factor)) return "mean_factor must be positive";
  if (reference && !reference->allFinite()) return "reference must be finite";
  if (noise_sigma && (!noise_sigma->allFinite() || (noise_sigma->array() <= 0.0).any())) {
    return "noise_sigma must be positive and finite";
  }
  return std::nullopt;
}

std::size_t StaticSegmentation::staticCount() const {
  return static_cast<std::size_t>(std::count(is_static.begin(), is_static.end(), true));
}
std::size_t StaticSegmentation::movingCount() const { return is_static.size() - staticCount(); }

Result<StaticSegmentation, std::string> detectStaticSegments(std::span<const Vec3> x,
                                                             double rate_hz,
                                                             const StaticSegmentOptions& o) {
  if (auto why = o.validate()) return Unexpected{"static segments: " + *why};
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) {
    return Unexpected{std::string("static segments: the sample rate must be positive")};
  }
  const std::size_t n = x.size();
  if (n < 3) return Unexpected{std::string("static segments: fewer than 3 samples")};
  for (std::size_t k = 0; k < n; ++k) {
    if (!x[k].allFinite()) {
      return Unexpected{"static segments: sample " + std::to_string(k) + " is not finite"};
    }
  }
  StaticSegmentation out;

  // σ̂ per axis from the first differences (robust), floored at the quantum.
  Vec3 sigma = Vec3::Zero();
  for (int j = 0; j < 3; ++j) {
    std::vector<double> d(n - 1);
    double quantum = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k + 1 < n; ++k) {
      d[k] = x[k + 1](j) - x[k](j);
      if (d[k] != 0.0) quantum = std::min(quantum, std::abs(d[k]));
    }
    const double md = median(d);
    for (double& v : d) v = std::abs(v - md);
    const double s = 1.4826 * median(d) / std::sqrt(2.0);
    sigma(j) = std::max(s, std::isfinite(quantum) ? quantum : 0.0);
  }
  if (o.noise_sigma) sigma = *o.noise_sigma;
  // A constant axis (σ̂ = 0, no quantum) is static on that axis: any change would be motion,
  // so give it the smallest positive σ of the other axes, or 1e-12.
  const double floor_sigma = (sigma.array() > 0.0).any()
                                 ? (sigma.array() > 0.0).select(sigma.array(), 1e300).minCoeff()
                                 : 1e-12;
  for (int j = 0; j < 3; ++j) {
    if (sigma(j) <= 0.0) sigma(j) = floor_sigma;
  }
  out.noise_sigma = sigma;

  Vec3 ref = Vec3::Zero();
  if (o.rate_mode) {
    if (o.reference) {
      ref = *o.reference;
    } else {
      for (int j = 0; j < 3; ++j) {
        std::vector<double> v(n);
        for (std::size_t k = 0; k < n; ++k) v[k] = x[k](j);
        ref(j) = median(std::move(v));
      }
    }
  }
  out.reference = ref;

  // Centred window statistics from prefix sums of (x − ref0): ref0 = the first sample keeps the
  // sums small, so var = S2/W − (S1/W)² does not cancel badly for a signal far from zero.
  const std::size_t w = std::min<std::size_t>(
      n, std::max<std::size_t>(3, static_cast<std::size_t>(std::lround(o.window_s * rate_hz))));
  out.window = w;
  const Vec3 ref0 = x[0];
  std::vector<Vec3> s1(n + 1, Vec3::Zero()), s2(n + 1, Vec3::Zero());
  for (std::size_t k = 0; k < n; ++k) {
    const Vec3 d = x[k] - ref0;
    s1[k + 1] = s1[k] + d;
    s2[k + 1] = s2[k] + d.cwiseProduct(d);
  }
  std::vector<bool> st(n, false);
  const std::size_t half = w / 2;
  for (std::size_t k = 0; k < n; ++k) {
    std::size_t b = k >= half ? k - half : 0;
    std::size_t e = b + w;
    if (e > n) {
      e = n;
      b = n - w;
    }
    const double cnt = static_cast<double>(e - b);
    const Vec3 m = (s1[e] - s1[b]) / cnt;
    const Vec3 var = ((s2[e] - s2[b]) / cnt - m.cwiseProduct(m)) * (cnt / (cnt - 1.0));
    const Vec3 sd = var.cwiseMax(0.0).cwiseSqrt();
    bool ok = (sd.array() <= o.std_factor * sigma.array()).all();
    if (ok && o.rate_mode) {
      ok = ((m + ref0 - ref).cwiseAbs().array() <= o.mean_factor * sigma.array()).all();
    }
    st[k] = ok;
  }

  // Static runs shorter than min_static_s become moving.
  const auto min_static =
      static_cast<std::size_t>(std::ceil(o.min_static_s * rate_hz - 1e-9));
  for (std::size_t b = 0; b < n;) {
    std::size_t e = b;
    while (e < n && st[e] == st[b]) ++e;
    if (st[b] && e - b < min_static) std::fill(st.begin() + static_cast<std::ptrdiff_t>(b),
                                               st.begin() + static_cast<std::ptrdiff_t>(e), false);
    b = e;
  }
  for (std::size_t b = 0; b < n;) {
    std::size_t e = b;
    while (e < n && st[e] == st[b]) ++e;
    out.segments.push_back(summarise(x, b, e, st[b]));
    b = e;
  }
  out.is_static = std::move(st);
  return out;
}

std::vector<std::size_t> staticIndices(const StaticSegmentation& s) {
  std::vector<std::size_t> idx;
  for (std::size_t k = 0; k < s.is_static.size(); ++k) {
    if (s.is_static[k]) idx.push_back(k);
  }
  return idx;
}

}  // namespace imucal
