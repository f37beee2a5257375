#include <imucal/estimator/gyro_characterisation.hpp>
#include <imucal/estimator/units.hpp>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>

namespace imucal {

namespace {

constexpr double kBiasInstabilityFactor = 0.664;    // √(2 ln 2 / π), IEEE 952 C.2

std::optional<std::string> checkRates(std::span<const Vec3> r, double dt_s) {
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) return "the sample interval must be positive";
  for (std::size_t k = 0; k < r.size(); ++k) {
    if (!r[k].allFinite()) return "rate sample " + std::to_string(k) + " is not finite";
  }
  return std::nullopt;
}

std::size_t samplesIn(double seconds, double dt_s) {
  return static_cast<std::size_t>(std::llround(std::max(0.0, seconds) / dt_s));
}

/// Φ⁻¹(p) by bisection on the normal CDF (erfc); 80 halvings reach double precision.
double normalQuantile(double p) {
  double lo = -40.0;
  double hi = 40.0;
  for (int i = 0; i < 80; ++i) {
    const double mid = 0.5 * (lo + hi);
    const double cdf = 0.5 * std::erfc(-mid / std::sqrt(2.0));
    (cdf < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

// --- bias -------------------------------------------------------------------------------------

std::optional<std::string> GyroBiasOptions::validate() const {
  if (!(skip_s >= 0.0) || !std::isfinite(skip_s)) return "skip must be >= 0 s";
  if (!(window_s >= 0.0) || !std::isfinite(window_s)) return "window must be >= 0 s";
  return std::nullopt;
}

Result<GyroBias, std::string> estimateGyroBias(std::span<const Vec3> r, double dt_s,
                                               const GyroBiasOptions& o) {
  if (auto why = o.validate()) return Unexpected{*why};
  if (auto why = checkRates(r, dt_s)) return Unexpected{*why};
  const std::size_t first = samplesIn(o.skip_s, dt_s);
  if (first + 2 > r.size()) {
    return Unexpected{"fewer than 2 samples after the skip of " + std::to_string(o.skip_s) +
                      " s (" + std::to_string(r.size()) + " samples in all)"};
  }
  std::size_t n = r.size() - first;
  if (o.window_s > 0.0) n = std::min(n, std::max<std::size_t>(2, samplesIn(o.window_s, dt_s)));
  Vec3 mean = Vec3::Zero();
  Vec3 m2 = Vec3::Zero();
  for (std::size_t k = 0; k < n; ++k) {  // Welford
    const Vec3 d = r[first + k] - mean;
    mean += d / static_cast<double>(k + 1);
    m2 += d.cwiseProduct(r[first + k] - mean);
  }
  GyroBias b;
  b.bias_dps = mean;
  b.std_dps = (m2 / static_cast<double>(n - 1)).cwiseSqrt();
  b.stderr_dps = b.std_dps / std::sqrt(static_cast<double>(n));
  b.first = first;
  b.samples = n;
  b.duration_s = static_cast<double>(n) * dt_s;
  return b;
}

// --- drift ------------------------------------------------------------------------------------

std::optional<std::string> GyroDriftOptions::validate() const {
  if (!(skip_s >= 0.0) || !std::isfinite(skip_s)) return "skip must be >= 0 s";
  if (!(window_s > 0.0) || !std::isfinite(window_s)) return "window must be > 0 s";
  if (!(step_s >= 0.0) || !std::isfinite(step_s)) return "step must be >= 0 s";
  if (!(reference_s > 0.0) || !std::isfinite(reference_s)) return "reference must be > 0 s";
  if (bias_dps && !bias_dps->allFinite()) return "the given bias must be finite";
  return std::nullopt;
}

Result<GyroDrift, std::string> analyseGyroDrift(std::span<const Vec3> r, double dt_s,
                                                const GyroDriftOptions& o) {
  if (auto why = o.validate()) return Unexpected{*why};
  if (auto why = checkRates(r, dt_s)) return Unexpected{*why};
  const std::size_t first = samplesIn(o.skip_s, dt_s);
  const std::size_t n = r.size() > first ? r.size() - first : 0;
  const std::size_t n_ref = o.bias_dps ? 0 : std::max<std::size_t>(2, samplesIn(o.reference_s, dt_s));
  const std::size_t w = std::max<std::size_t>(1, samplesIn(o.window_s, dt_s));
  if (n < n_ref || n < w) {
    return Unexpected{"the log (" + std::to_string(static_cast<double>(n) * dt_s) +
                      " s after the skip) is shorter than the reference time (" +
                      std::to_string(o.reference_s) + " s) or the window (" +
                      std::to_string(o.window_s) + " s)"};
  }
  const std::span<const Vec3> x = r.subspan(first, n);
  GyroDrift d;
  Vec3 ref = Vec3::Zero();
  if (o.bias_dps) {
    ref = *o.bias_dps;
  } else {
    for (std::size_t k = 0; k < n_ref; ++k) ref += x[k];
    ref /= static_cast<double>(n_ref);
  }
  d.reference_bias_dps = ref;
  // Prefix sums of (x − ref): the moving mean and the angle from the same sums.
  std::vector<Vec3> s(n + 1, Vec3::Zero());
  for (std::size_t k = 0; k < n; ++k) s[k + 1] = s[k] + (x[k] - ref);
  const std::size_t step = o.step_s > 0.0 ? std::max<std::size_t>(1, samplesIn(o.step_s, dt_s)) : w;
  Vec3 lo = Vec3::Constant(1e300);
  Vec3 hi = Vec3::Constant(-1e300);
  for (std::size_t b = 0; b + w <= n; b += step) {
    const Vec3 mean = (s[b + w] - s[b]) / static_cast<double>(w) + ref;
    const std::size_t c = b + w / 2;
    d.t_s.push_back((static_cast<double>(b) + 0.5 * static_cast<double>(w)) * dt_s);
    for (int j = 0; j < 3; ++j) {
      d.bias_dps[j].push_back(mean(j));
      d.angle_deg[j].push_back(s[c](j) * dt_s);
    }
    lo = lo.cwiseMin(mean);
    hi = hi.cwiseMax(mean);
  }
  d.bias_range_dps = hi - lo;
  d.final_angle_deg = s[n] * dt_s;
  d.duration_s = static_cast<double>(n) * dt_s;
  d.drift_deg_per_h = d.final_angle_deg / d.duration_s * kSecondsPerHour;
  d.samples = n;
  return d;
}

// --- Allan deviation ------------------------------------------------------------------------------

std::optional<std::string> AllanOptions::validate() const {
  if (points_per_decade < 1 || points_per_decade > 1000) return "points per decade: 1..1000";
  if (!(confidence > 0.0 && confidence < 1.0)) return "confidence must be in (0, 1)";
  if (!(slope_tolerance > 0.0 && slope_tolerance < 0.5)) return "slope tolerance in (0, 0.5)";
  return std::nullopt;
}

double chiSquareQuantile(double p, double dof) {
  const double z = normalQuantile(p);
  const double a = 2.0 / (9.0 * dof);
  const double c = 1.0 - a + z * std::sqrt(a);
  return dof * std::max(c, 1e-6) * std::max(c, 1e-6) * std::max(c, 1e-6);
}

Result<AllanDeviation, std::string> allanDeviation(std::span<const Vec3> r, double dt_s,
                                                   const AllanOptions& o) {
  if (auto why = o.validate()) return Unexpected{*why};
  if (auto why = checkRates(r, dt_s)) return Unexpected{*why};
  const std::size_t n = r.size();
  if (n < 8) return Unexpected{std::string("fewer than 8 samples: no Allan deviation")};
  AllanDeviation a;
  a.dt_s = dt_s;
  a.samples = n;
  // Repeats and distinct values per axis (exact comparisons: a reading repeats bit for bit).
  for (int j = 0; j < 3; ++j) {
    std::size_t repeats = 0;
    std::vector<double> distinct;
    for (std::size_t k = 0; k < n; ++k) {
      if (k > 0 && r[k](j) == r[k - 1](j)) ++repeats;
      if (distinct.size() < 16 && std::find(distinct.begin(), distinct.end(), r[k](j)) == distinct.end()) {
        distinct.push_back(r[k](j));
      }
    }
    const auto ju = static_cast<std::size_t>(j);
    a.repeat_fraction[ju] = static_cast<double>(repeats) / static_cast<double>(n - 1);
    a.flat[ju] = a.repeat_fraction[ju] > kAllanMaxRepeatFraction;
    a.distinct_values[ju] = distinct.size();
  }
  // Cluster sizes, log-spaced and distinct, up to ⌊(N−1)/2⌋.
  const std::size_t m_max = (n - 1) / 2;
  for (int i = 0;; ++i) {
    const auto m = static_cast<std::size_t>(
        std::llround(std::pow(10.0, static_cast<double>(i) / o.points_per_decade)));
    if (m > m_max) break;
    if (a.cluster.empty() || m > a.cluster.back()) a.cluster.push_back(m);
  }
  // Angles per axis with the mean rate removed (θ stays small: no cancellation).
  Vec3 mean = Vec3::Zero();
  for (const Vec3& v : r) mean += v;
  mean /= static_cast<double>(n);
  std::array<std::vector<double>, 3> theta;
  for (int j = 0; j < 3; ++j) {
    theta[j].resize(n + 1);
    theta[j][0] = 0.0;
    double acc = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      acc += (r[k](j) - mean(j)) * dt_s;
      theta[j][k + 1] = acc;
    }
  }
  const double p_lo = 0.5 * (1.0 - o.confidence);
  const double nd = static_cast<double>(n);
  for (std::size_t m : a.cluster) {
    const double tau = static_cast<double>(m) * dt_s;
    const double md = static_cast<double>(m);
    const double edf = std::max(
        1.0, (3.0 * (nd - 1.0) / (2.0 * md) - 2.0 * (nd - 2.0) / nd) * 4.0 * md * md /
                 (4.0 * md * md + 5.0));
    const double q_hi = chiSquareQuantile(1.0 - p_lo, edf);
    const double q_lo = chiSquareQuantile(p_lo, edf);
    a.tau_s.push_back(tau);
    a.edf.push_back(edf);
    const std::size_t terms = n + 1 - 2 * m;  // k = 0 .. N − 2m with N + 1 angle points
    for (int j = 0; j < 3; ++j) {
      const double* th = theta[j].data();
      double sum = 0.0;
      for (std::size_t k = 0; k < terms; ++k) {
        const double dd = th[k + 2 * m] - 2.0 * th[k + m] + th[k];
        sum += dd * dd;
      }
      const double var = sum / (2.0 * tau * tau * static_cast<double>(terms));
      a.adev_dps[j].push_back(std::sqrt(var));
      a.lo_dps[j].push_back(std::sqrt(var * edf / q_hi));
      a.hi_dps[j].push_back(std::sqrt(var * edf / q_lo));
    }
  }
  return a;
}

NoiseCoefficients fitNoiseCoefficients(const AllanDeviation& a, const AllanOptions& o) {
  NoiseCoefficients c;
  assert(!o.validate() && "fitNoiseCoefficients: invalid AllanOptions");
  if (o.validate()) return c;
  const std::size_t p = a.tau_s.size();
  if (p < 3) return c;
  for (int j = 0; j < 3; ++j) {
    const std::vector<double>& s = a.adev_dps[j];
    if (a.flat[static_cast<std::size_t>(j)]) continue;  // its resolution, not its noise
    if (std::any_of(s.begin(), s.end(), [](double v) { return !(v > 0.0); })) continue;
    const auto imin = static_cast<std::size_t>(std::min_element(s.begin(), s.end()) - s.begin());
    auto slope = [&](std::size_t i) {
      const std::size_t l = i > 0 ? i - 1 : 0;
      const std::size_t h = std::min(p - 1, i + 1);
      return std::log(s[h] / s[l]) / std::log(a.tau_s[h] / a.tau_s[l]);
    };
    // ARW: −1/2 region before the minimum (or the whole curve when it never turns up).
    double wsum = 0.0;
    double lsum = 0.0;
    for (std::size_t i = 0; i <= imin; ++i) {
      if (std::abs(slope(i) + 0.5) <= o.slope_tolerance) {
        wsum += a.edf[i];
        lsum += a.edf[i] * std::log(s[i] * std::sqrt(a.tau_s[i]));
      }
    }
    if (wsum > 0.0) c.arw_deg_per_sqrt_h[j] = std::exp(lsum / wsum) * kSqrtSecondsPerHour;
    // Bias instability: an interior minimum.
    if (imin > 0 && imin + 1 < p) {
      c.bias_instability_deg_per_h[j] = s[imin] / kBiasInstabilityFactor * kSecondsPerHour;
      c.bias_instability_tau_s[j] = a.tau_s[imin];
      // RRW: +1/2 region after the minimum.
      wsum = 0.0;
      lsum = 0.0;
      for (std::size_t i = imin + 1; i < p; ++i) {
        if (std::abs(slope(i) - 0.5) <= o.slope_tolerance) {
          wsum += a.edf[i];
          lsum += a.edf[i] * std::log(s[i] * std::sqrt(3.0 / a.tau_s[i]));
        }
      }
      if (wsum > 0.0) {
        c.rrw_deg_per_h_per_sqrt_h[j] =
            std::exp(lsum / wsum) * kSecondsPerHour * kSqrtSecondsPerHour;
      }
    }
  }
  return c;
}

// --- scale factor ---------------------------------------------------------------------------------

std::optional<std::string> GyroScaleOptions::validate() const {
  if (!(angle_deg > 0.0) || !std::isfinite(angle_deg)) return "the angle must be positive [deg]";
  if (!(min_fraction > 0.0 && min_fraction <= 1.0)) return "min_fraction in (0, 1]";
  if (!(merge_fraction >= 0.0 && merge_fraction < min_fraction)) {
    return "merge_fraction in [0, min_fraction)";
  }
  if (!(smooth_s >= 0.0) || !std::isfinite(smooth_s)) return "smooth must be >= 0 s";
  for (double a : angle_sequence_deg) {
    if (!(a > 0.0) || !std::isfinite(a)) return "every angle of the sequence must be positive";
  }
  if (fallback_bias_dps && !fallback_bias_dps->allFinite()) return "fallback bias not finite";
  if (!segments.rate_mode) return "the segment detector must be in rate mode";
  return segments.validate();
}

namespace {

struct Piece {
  std::size_t lo = 0;  // first interval (between samples lo and lo + 1)
  std::size_t hi = 0;  // one past the last interval
  Vec3 angle = Vec3::Zero();
};

}  // namespace

Result<GyroScale, std::string> gyroScaleFromRotations(std::span<const Vec3> r,
                                                      std::span<const double> t,
                                                      const GyroScaleOptions& o) {
  if (auto why = o.validate()) return Unexpected{*why};
  const std::size_t n = r.size();
  if (t.size() != n) return Unexpected{std::string("rates and times differ in size")};
  if (n < 3) return Unexpected{std::string("fewer than 3 samples")};
  std::vector<double> dts(n - 1);
  for (std::size_t k = 0; k + 1 < n; ++k) {
    if (!std::isfinite(t[k]) || !std::isfinite(t[k + 1]) || !(t[k + 1] > t[k])) {
      return Unexpected{"time stamps not increasing at sample " + std::to_string(k + 1)};
    }
    dts[k] = t[k + 1] - t[k];
  }
  if (auto why = checkRates(r, 1.0)) return Unexpected{*why};
  std::vector<double> sorted = dts;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                   sorted.end());
  const double dt_med = sorted[sorted.size() / 2];
  auto seg = detectStaticSegments(r, 1.0 / dt_med, o.segments);
  if (!seg) return Unexpected{seg.error()};
  GyroScale out;
  out.segmentation = std::move(seg).value();
  const StaticSegmentation& sg = out.segmentation;
  const Vec3 sigma = sg.noise_sigma;

  Vec3 all = Vec3::Zero();
  std::size_t n_static = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (sg.is_static[k]) {
      all += r[k];
      ++n_static;
    }
  }
  if (n_static > 0) out.bias_dps = all / static_cast<double>(n_static);
  else if (o.fallback_bias_dps) out.bias_dps = *o.fallback_bias_dps;

  const double a_known =
      o.angle_sequence_deg.empty()
          ? o.angle_deg
          : *std::min_element(o.angle_sequence_deg.begin(), o.angle_sequence_deg.end());
  const std::size_t w_smooth = std::max<std::size_t>(
      1, static_cast<std::size_t>(std::llround(o.smooth_s / dt_med)));
  std::array<double, 3> sum_k{0.0, 0.0, 0.0};
  std::array<int, 3> cnt_k{0, 0, 0};

  const std::vector<SignalSegment>& segs = sg.segments;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    if (segs[i].is_static) continue;
    const SignalSegment* before = i > 0 ? &segs[i - 1] : nullptr;
    const SignalSegment* after = i + 1 < segs.size() ? &segs[i + 1] : nullptr;
    Vec3 bias;
    double bias_var_factor = 0.0;  // σ_b² / σ²
    if (before != nullptr && after != nullptr) {
      bias = 0.5 * (before->mean + after->mean);
      bias_var_factor = 0.25 * (1.0 / static_cast<double>(before->size()) +
                                1.0 / static_cast<double>(after->size()));
    } else if (before != nullptr || after != nullptr) {
      const SignalSegment* s = before != nullptr ? before : after;
      bias = s->mean;
      bias_var_factor = 1.0 / static_cast<double>(s->size());
    } else if (o.fallback_bias_dps) {
      bias = *o.fallback_bias_dps;
    } else {
      return Unexpected{std::string(
          "the log has no static period: give the bias of a stationary log (fallback bias)")};
    }
    // Intervals [lo, hi): from the last static sample before to the first one after.
    const std::size_t lo = segs[i].begin > 0 ? segs[i].begin - 1 : 0;
    const std::size_t hi = std::min(segs[i].end, n - 1);
    if (hi <= lo) continue;
    std::vector<Vec3> da(hi - lo);
    Vec3 abs_sum = Vec3::Zero();
    for (std::size_t k = lo; k < hi; ++k) {
      da[k - lo] = 0.5 * (r[k] + r[k + 1] - 2.0 * bias) * dts[k];
      abs_sum += da[k - lo].cwiseAbs();
    }
    Eigen::Index axis_index = 0;
    abs_sum.maxCoeff(&axis_index);
    const int axis = static_cast<int>(axis_index);
    // Sign of the smoothed rate about the axis per interval.
    std::vector<double> prefix(hi - lo + 1, 0.0);
    for (std::size_t k = lo; k < hi; ++k) {
      prefix[k - lo + 1] = prefix[k - lo] + (0.5 * (r[k](axis) + r[k + 1](axis)) - bias(axis));
    }
    auto smoothSign = [&](std::size_t q) {  // q: interval index relative to lo
      const std::size_t b = q >= w_smooth / 2 ? q - w_smooth / 2 : 0;
      const std::size_t e = std::min(hi - lo, b + w_smooth);
      return prefix[e] - prefix[b] >= 0.0 ? 1 : -1;
    };
    std::vector<Piece> pieces;
    for (std::size_t q = 0; q < hi - lo;) {
      const int sgn = smoothSign(q);
      Piece p;
      p.lo = lo + q;
      while (q < hi - lo && smoothSign(q) == sgn) p.angle += da[q++];
      p.hi = lo + q;
      pieces.push_back(p);
    }
    // Merge small pieces into a neighbour, then neighbours of the same sign.
    for (bool changed = true; changed && pieces.size() > 1;) {
      changed = false;
      std::size_t smallest = pieces.size();
      for (std::size_t q = 0; q < pieces.size(); ++q) {
        if (std::abs(pieces[q].angle(axis)) < o.merge_fraction * a_known &&
            (smallest == pieces.size() ||
             std::abs(pieces[q].angle(axis)) < std::abs(pieces[smallest].angle(axis)))) {
          smallest = q;
        }
      }
      if (smallest < pieces.size()) {
        std::size_t into = smallest > 0 ? smallest - 1 : 1;
        if (smallest > 0 && smallest + 1 < pieces.size() &&
            std::abs(pieces[smallest + 1].angle(axis)) < std::abs(pieces[smallest - 1].angle(axis))) {
          into = smallest + 1;
        }
        Piece& dst = pieces[into];
        dst.lo = std::min(dst.lo, pieces[smallest].lo);
        dst.hi = std::max(dst.hi, pieces[smallest].hi);
        dst.angle += pieces[smallest].angle;
        pieces.erase(pieces.begin() + static_cast<std::ptrdiff_t>(smallest));
        changed = true;
      }
      for (std::size_t q = 0; q + 1 < pieces.size();) {
        if ((pieces[q].angle(axis) >= 0.0) == (pieces[q + 1].angle(axis) >= 0.0)) {
          pieces[q].hi = pieces[q + 1].hi;
          pieces[q].angle += pieces[q + 1].angle;
          pieces.erase(pieces.begin() + static_cast<std::ptrdiff_t>(q + 1));
          changed = true;
        } else {
          ++q;
        }
      }
    }
    for (const Piece& p : pieces) {
      GyroRotation rot;
      rot.axis = axis;
      rot.integrated_deg = p.angle(axis);
      rot.other_axes_deg = p.angle;
      rot.angle_deg = rot.integrated_deg >= 0.0 ? a_known : -a_known;
      rot.bias_dps = bias;
      rot.begin = p.lo;
      rot.end = p.hi + 1;
      rot.t_begin_s = t[p.lo] - t[0];
      rot.t_end_s = t[p.hi] - t[0];
      for (std::size_t k = p.lo; k <= p.hi; ++k) {
        rot.peak_rate_dps = std::max(rot.peak_rate_dps, std::abs(r[k](axis) - bias(axis)));
      }
      const double n_int = static_cast<double>(p.hi - p.lo);
      const double dur = t[p.hi] - t[p.lo];
      const double mean_dt = dur / std::max(1.0, n_int);
      const double s2 = sigma(axis) * sigma(axis);
      rot.integrated_std_deg =
          std::sqrt(n_int * s2 * mean_dt * mean_dt + bias_var_factor * s2 * dur * dur);
      const double mag = std::abs(rot.integrated_deg);
      rot.scale = mag > 0.0 ? a_known / mag : 0.0;
      rot.scale_std = mag > 0.0 ? rot.scale * rot.integrated_std_deg / mag : 0.0;
      if (mag >= o.min_fraction * a_known) {
        out.rotations.push_back(rot);
        sum_k[static_cast<std::size_t>(axis)] += rot.scale;
        ++cnt_k[static_cast<std::size_t>(axis)];
      } else {
        out.ignored.push_back(rot);
      }
    }
  }
  if (!o.angle_sequence_deg.empty()) {
    if (out.rotations.size() != o.angle_sequence_deg.size()) {
      std::string found;
      for (const GyroRotation& q : out.rotations) found += " " + std::to_string(q.integrated_deg);
      return Unexpected{"found " + std::to_string(out.rotations.size()) +
                        " rotations (integrated [deg]:" + found + ") but " +
                        std::to_string(o.angle_sequence_deg.size()) + " angles were given"};
    }
    sum_k = {0.0, 0.0, 0.0};
    for (std::size_t i = 0; i < out.rotations.size(); ++i) {
      GyroRotation& q = out.rotations[i];
      const double a = o.angle_sequence_deg[i];
      const double mag = std::abs(q.integrated_deg);
      q.angle_deg = q.integrated_deg >= 0.0 ? a : -a;
      q.scale = a / mag;
      q.scale_std = q.scale * q.integrated_std_deg / mag;
      sum_k[static_cast<std::size_t>(q.axis)] += q.scale;
    }
  }
  for (std::size_t j = 0; j < 3; ++j) {
    if (cnt_k[j] > 0) out.scale[j] = sum_k[j] / cnt_k[j];
  }
  return out;
}

}  // namespace imucal
