#include <imucal/estimator/online_ellipsoid.hpp>

#include <imucal/estimator/coverage.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <limits>

namespace imucal {

namespace {

/// Index of the power sum x^a y^b z^c (a + b + c ≤ 4) in the 35 moments.
struct MomentIndex {
  std::array<std::array<std::array<int, 5>, 5>, 5> idx{};
  std::array<std::array<int, 3>, 35> exps{};
  constexpr MomentIndex() {
    int k = 0;
    for (int a = 0; a <= 4; ++a) {
      for (int b = 0; a + b <= 4; ++b) {
        for (int c = 0; a + b + c <= 4; ++c) {
          idx[a][b][c] = k;
          exps[k] = {a, b, c};
          ++k;
        }
      }
    }
  }
};
constexpr MomentIndex kIndex{};

/// Exponents of φ = (x², y², z², xy, xz, yz, x, y, z, 1).
constexpr std::array<std::array<int, 3>, 10> kPhi = {
    {{2, 0, 0}, {0, 2, 0}, {0, 0, 2}, {1, 1, 0}, {1, 0, 1}, {0, 1, 1}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 0, 0}}};

/// h_k(x) = Σ_p kHermite[k][p]·σ^{2p}·x^{k−2p}: E[h_k(x₀ + n)] = x₀^k for n ~ N(0, σ²).
constexpr std::array<std::array<double, 3>, 5> kHermite = {
    {{1, 0, 0}, {1, 0, 0}, {1, -1, 0}, {1, -3, 0}, {1, -6, 3}}};

/// Ψ_p: the coefficient of σ^{2p} in the corrected scatter, from the power sums.
std::array<Mat10, 3> correctedScatter(const std::array<double, 35>& M) {
  std::array<Mat10, 3> psi{Mat10::Zero(), Mat10::Zero(), Mat10::Zero()};
  for (int j = 0; j < 10; ++j) {
    for (int k = j; k < 10; ++k) {
      const int a = kPhi[j][0] + kPhi[k][0];
      const int b = kPhi[j][1] + kPhi[k][1];
      const int c = kPhi[j][2] + kPhi[k][2];
      for (int p = 0; 2 * p <= a; ++p) {
        for (int q = 0; 2 * q <= b; ++q) {
          for (int r = 0; 2 * r <= c; ++r) {
            const double coef = kHermite[a][p] * kHermite[b][q] * kHermite[c][r];
            if (coef == 0.0) continue;
            psi[p + q + r](j, k) += coef * M[kIndex.idx[a - 2 * p][b - 2 * q][c - 2 * r]];
          }
        }
      }
    }
  }
  for (Mat10& m : psi) m = m.selfadjointView<Eigen::Upper>();
  return psi;
}

Vec10 phi(const Vec3& x) {
  Vec10 f;
  f << x(0) * x(0), x(1) * x(1), x(2) * x(2), x(0) * x(1), x(0) * x(2), x(1) * x(2), x(0), x(1),
      x(2), 1.0;
  return f;
}

/// Cell of a direction in a 6-face × 3×3 cube map (coverage.hpp, one definition for every method).
int cellOf(const Vec3& u) { return directionCell(u); }

/// 14 points on the unit sphere: the 6 axes and the 8 cube diagonals.
std::array<Vec3, 14> priorDirections() {
  std::array<Vec3, 14> d;
  int k = 0;
  for (int i = 0; i < 3; ++i) {
    d[k++] = Vec3::Unit(i);
    d[k++] = -Vec3::Unit(i);
  }
  for (int sx = -1; sx <= 1; sx += 2) {
    for (int sy = -1; sy <= 1; sy += 2) {
      for (int sz = -1; sz <= 1; sz += 2) d[k++] = Vec3(sx, sy, sz).normalized();
    }
  }
  return d;
}

/// The largest sample component accepted [sensor unit]: the stillness ring's sums of at most
/// 2·kMaxStillWindow samples then stay far inside the double range.
constexpr double kMaxMagnitude = 1e300;
/// The bound every power sum is kept below (header comment, Non-finite).
constexpr double kMaxPowerSum = 1e300;
/// The magnitude gate's lower end: |m| below this fraction of the RMS |m| of the accepted samples
/// (clean samples reached 0.034 of it in the study, a hard iron close to the field's magnitude).
constexpr double kMagnitudeFloor = 0.01;
/// While the start window's solve fails, it is tried again every this many further samples.
constexpr int kStartRetry = 25;

/// t − t0 [s] for t > t0, without int64 overflow (the difference of two int64 fits a uint64).
double secondsBetween(std::int64_t t0, std::int64_t t) {
  return static_cast<double>(static_cast<std::uint64_t>(t) - static_cast<std::uint64_t>(t0)) * 1e-9;
}

/// The median of v (the upper middle for an even size); reorders v. v must not be empty.
double median(std::vector<double>& v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

/// M^½ of a symmetric positive definite 3×3 matrix, and optionally λ_min(M^½).
Mat3 sqrtSpd(const Mat3& M, double* lambda_min_sqrt = nullptr) {
  Eigen::SelfAdjointEigenSolver<Mat3> es;
  es.computeDirect(M);
  const Vec3 root = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  if (lambda_min_sqrt != nullptr) *lambda_min_sqrt = root.minCoeff();
  return es.eigenvectors() * root.asDiagonal() * es.eigenvectors().transpose();
}

}  // namespace

std::optional<std::string> OnlineEllipsoidOptions::validate() const {
  if (!(radius > 0.0) || !std::isfinite(radius)) return "radius must be positive";
  if (!(forgetting_time_s >= 0.0)) return "forgetting time must be >= 0 s (0 = none)";
  if (still_window < 2 || still_window > kMaxStillWindow) {
    return "still_window must be 2.." + std::to_string(kMaxStillWindow) + " samples, got " +
           std::to_string(still_window);
  }
  if (!(still_sigmas >= 0.0)) return "still threshold must be >= 0";
  if (!(gate_sigmas >= 0.0)) return "gate must be >= 0 (0 disables)";
  if (solve_interval < 1) return "solve interval must be >= 1";
  if (min_samples < 10) return "at least 10 samples are needed before the first solve";
  if (min_samples > kMaxStartWindow) {
    return "min_samples must be at most " + std::to_string(kMaxStartWindow) + " (the start window), got " +
           std::to_string(min_samples);
  }
  if (!(start_spread > 1.0) || !std::isfinite(start_spread)) return "start_spread must be above 1";
  if (!(magnitude_gate == 0.0 || magnitude_gate > 1.0) || !std::isfinite(magnitude_gate)) {
    return "magnitude_gate must be 0 (off) or above 1";
  }
  if (!(initial_noise_fraction > 0.0)) return "initial noise fraction must be positive";
  if (!(prior_weight > 0.0)) return "prior weight must be positive";
  if (!(calibrated_bias_std > 0.0)) return "calibrated bias threshold must be positive";
  if (!(calibrated_coverage >= 0.0 && calibrated_coverage <= 1.0)) {
    return "calibrated coverage must be a fraction in [0, 1]";
  }
  if (!(coverage_min_weight > 0.0)) return "coverage cell weight must be positive";
  if (reset_after_gated < 1) return "reset after gated samples must be at least 1";
  if (!(change_level == 0.0 || change_level > 1.0) || !std::isfinite(change_level)) {
    return "change level must be 0 (off) or a mean r²/σ̂² above 1";
  }
  if (!(change_threshold > 0.0) || !std::isfinite(change_threshold)) return "change threshold must be positive";
  if (change_confirm_cells < 1 || change_confirm_cells > 54) {
    return "change_confirm_cells must be 1..54 direction cells, got " + std::to_string(change_confirm_cells);
  }
  if (change_confirm < 0 || change_confirm > kMaxChangeConfirm) {
    return "change_confirm must be 0..." + std::to_string(kMaxChangeConfirm) + " samples, got " +
           std::to_string(change_confirm);
  }
  if (!(bias_walk >= 0.0) || !std::isfinite(bias_walk)) return "bias walk must be >= 0 (0 = none)";
  if (!(bias_wander > 0.0) || !std::isfinite(bias_wander)) return "bias wander must be positive";
  if (prior) {
    if (!prior->A.allFinite() || !prior->b.allFinite() || !(prior->radius > 0.0) ||
        !(std::abs(prior->A.determinant()) > 0.0)) {
      return "the prior must be a finite calibration with an invertible A and a positive radius";
    }
  }
  return std::nullopt;
}

const char* name(UpdateStatus s) {
  switch (s) {
    case UpdateStatus::applied: return "applied";
    case UpdateStatus::rejected_nonfinite: return "rejected: non-finite, beyond the number range, or bad time";
    case UpdateStatus::rejected_still: return "rejected: no motion";
    case UpdateStatus::rejected_gate: return "rejected: outlier";
    case UpdateStatus::rejected_change: return "rejected: the data no longer fit the calibration (restarted)";
    case UpdateStatus::held: return "held in the start window";
  }
  return "unknown";
}

const char* name(RestartCause c) {
  switch (c) {
    case RestartCause::gate_run: return "gate_run";
    case RestartCause::change: return "change";
    case RestartCause::diverged: return "diverged";
  }
  return "unknown";
}

const char* name(OnlineState s) {
  switch (s) {
    case OnlineState::collecting: return "collecting";
    case OnlineState::converging: return "converging";
    case OnlineState::calibrated: return "calibrated";
  }
  return "unknown";
}

Result<OnlineEllipsoid, std::string> OnlineEllipsoid::create(const OnlineEllipsoidOptions& options) {
  if (auto why = options.validate()) return Unexpected{*why};
  return OnlineEllipsoid(options);
}

OnlineEllipsoid::OnlineEllipsoid(const OnlineEllipsoidOptions& options) : opt_(options) {
  assert(!opt_.validate() && "OnlineEllipsoid: invalid options (use OnlineEllipsoid::create)");
  estimate_.cal.radius = opt_.radius;
  estimate_.reason = "no samples yet";
}

double OnlineEllipsoid::sigmaGuess() const {
  if (have_estimate_) return estimate_.noise_sigma;
  // Before the first solve: a fraction of the median |m| of the stillness window (robust to an
  // outlier among the first samples, which would otherwise make every later sample look still).
  std::vector<double> n;
  n.reserve(static_cast<std::size_t>(ring_count_));
  for (int i = 0; i < ring_count_; ++i) n.push_back(ring_[static_cast<std::size_t>(i)].norm());
  const double med = n.empty() ? 0.0 : median(n);
  return opt_.initial_noise_fraction * (med > 0.0 ? med : 1.0);
}

bool OnlineEllipsoid::stillNow(const Vec3& m) {
  const int W = opt_.still_window;
  const int cap = 2 * W;
  // The sample leaving the recent window moves to the older one; the oldest leaves.
  const int slot = ring_head_;
  if (ring_count_ >= W) {
    const int mid_slot = slot >= W ? slot - W : slot - W + cap;
    const Vec3& mid = ring_[static_cast<std::size_t>(mid_slot)];
    sum_recent_ -= mid;
    sum_older_ += mid;
  }
  if (ring_count_ >= cap) sum_older_ -= ring_[static_cast<std::size_t>(slot)];
  ring_[static_cast<std::size_t>(slot)] = m;
  sum_recent_ += m;
  ring_head_ = slot + 1 == cap ? 0 : slot + 1;
  if (ring_count_ < cap) ++ring_count_;
  if (ring_head_ == 0) {
    // Recompute both sums exactly once per lap, so rounding cannot accumulate over days.
    sum_recent_.setZero();
    sum_older_.setZero();
    for (int i = 0; i < std::min(ring_count_, W); ++i) {
      sum_recent_ += ring_[static_cast<std::size_t>((ring_head_ - 1 - i + cap) % cap)];
    }
    for (int i = W; i < ring_count_; ++i) {
      sum_older_ += ring_[static_cast<std::size_t>((ring_head_ - 1 - i + cap) % cap)];
    }
  }
  if (ring_count_ < cap) return false;  // not enough history: assume motion
  // |mean_recent − mean_older| < still_sigmas·σ̂·√(2/W), squared and times W².
  if (still_threshold_sq_ < 0.0) {
    const double se = sigmaGuess() * std::sqrt(2.0 / W);
    still_threshold_sq_ = opt_.still_sigmas * opt_.still_sigmas * se * se * W * W;
  }
  return (sum_recent_ - sum_older_).squaredNorm() < still_threshold_sq_;
}

void OnlineEllipsoid::accumulate(const Vec3& x, double weight, double decay) {
  const double px[5] = {1.0, x(0), x(0) * x(0), x(0) * x(0) * x(0), x(0) * x(0) * x(0) * x(0)};
  const double py[5] = {1.0, x(1), x(1) * x(1), x(1) * x(1) * x(1), x(1) * x(1) * x(1) * x(1)};
  const double pz[5] = {weight, weight * x(2), weight * x(2) * x(2), weight * x(2) * x(2) * x(2),
                        weight * x(2) * x(2) * x(2) * x(2)};
  if (decay != 1.0) {
    for (double& v : moments_) v *= decay;
  }
  // The order of kIndex: a, then b, then c ascending with a + b + c ≤ 4.
  double* M = moments_.data();
  for (int a = 0; a <= 4; ++a) {
    for (int b = 0; a + b <= 4; ++b) {
      const double pab = px[a] * py[b];
      for (int c = 0; a + b + c <= 4; ++c) *M++ += pab * pz[c];
    }
  }
  weight_sum_ = decay * weight_sum_ + weight;
}

bool OnlineEllipsoid::powerSumsStayFinite(const Vec3& x, double decay) const {
  // |x^a·y^b·z^c| ≤ 1 + x⁴ + y⁴ + z⁴ for a + b + c ≤ 4 (weighted AM–GM), so every power sum is
  // at most W + M₄₀₀ + M₀₄₀ + M₀₀₄ (sums of non-negative terms): below kMaxPowerSum, all are finite.
  const auto mom = [this](int a, int b, int c) { return moments_[static_cast<std::size_t>(kIndex.idx[a][b][c])]; };
  const double bound = decay * (weight_sum_ + mom(4, 0, 0) + mom(0, 4, 0) + mom(0, 0, 4)) + 1.0 +
                       x.cwiseAbs2().squaredNorm();
  return bound <= kMaxPowerSum;  // false for NaN and infinity too
}

void OnlineEllipsoid::updateCoverage(const Vec3& u, double decay) {
  if (decay != 1.0) {
    for (double& c : cells_) c *= decay;
  }
  if (u.squaredNorm() > 0.0) cells_[static_cast<std::size_t>(cellOf(u))] += 1.0;
}

UpdateStatus OnlineEllipsoid::update(const Vec3& m, std::int64_t t_ns) {
  // Everything that could leave the double range is checked before anything changes.
  const bool time_ok = !have_t_ || t_ns > last_t_ns_;
  const double dt_s = have_t_ && time_ok ? secondsBetween(last_t_ns_, t_ns) : 0.0;
  // Forgetting advances with accepted time only (a gap counts as at most one second).
  double decay = 1.0;
  if (opt_.forgetting_time_s > 0.0) decay = std::exp(-std::min(dt_s, 1.0) / opt_.forgetting_time_s);
  if (!m.allFinite() || !time_ok || !(m.cwiseAbs().maxCoeff() <= kMaxMagnitude) ||
      (initialised_ && !powerSumsStayFinite((m - origin_) * inv_scale_, decay))) {
    ++counters_.rejected_nonfinite;
    return UpdateStatus::rejected_nonfinite;
  }
  last_t_ns_ = t_ns;
  have_t_ = true;
  if (opt_.bias_walk > 0.0 && dt_s > 0.0) ageDrift(dt_s);

  const bool calibrated = have_estimate_ && estimate_.state == OnlineState::calibrated;
  bool outlier = false;
  if (initialised_ && !calibrated && opt_.magnitude_gate > 0.0) {
    // Magnitude gate (header comment, Robust start), before the stillness test (whose threshold
    // comes from the estimate the gate distrusts): |x|² against κ²·max(1, mean |x|²) and
    // 10⁻⁴·mean |x|² in the scaled frame (origin 0, unit the start window's median |m|).
    const Vec3 x = (m - origin_) * inv_scale_;
    const double mean_sq = weight_sum_ > 0.0
                               ? (moments_[static_cast<std::size_t>(kIndex.idx[2][0][0])] +
                                  moments_[static_cast<std::size_t>(kIndex.idx[0][2][0])] +
                                  moments_[static_cast<std::size_t>(kIndex.idx[0][0][2])]) / weight_sum_
                               : 1.0;
    const double x2 = x.squaredNorm();
    outlier = !(x2 <= opt_.magnitude_gate * opt_.magnitude_gate * std::max(1.0, mean_sq)) ||
              x2 < kMagnitudeFloor * kMagnitudeFloor * mean_sq;
  }
  if (!outlier && stillNow(m)) {
    ++counters_.rejected_still;
    return UpdateStatus::rejected_still;
  }
  if (!initialised_) return hold(m);

  // z = T·(m − b): the corrected direction (corrected = radius·z), for the gate and the cells.
  Vec3 z;
  double zn = 0.0;  // |z|, once there is an estimate
  if (have_estimate_) {
    z = T_ * (m - estimate_.cal.b);
    zn = z.norm();
  } else {
    z = m - origin_;
  }
  if (calibrated && opt_.gate_sigmas > 0.0) {
    // The residual r = (|z| − 1)/|T·ẑ| and |T·ẑ| ≥ λ_min(T), the predicted variance
    // σ̂² + gᵀ·Cov·g ≥ σ̂²: so (|z| − 1)² < k²·σ̂²·λ_min(T)² passes the full gate for certain,
    // and only the rest (a few per mille of clean samples) needs the gradient and Cov.
    const double d = zn - 1.0;
    if (!(d * d < gate_fast_sq_)) {
      Vec9 g;
      const double r = ellipsoidResidual(theta_, m, &g);
      const double var = estimate_.noise_sigma * estimate_.noise_sigma +
                         g.dot(estimate_.covariance * g);
      outlier = !(r * r <= opt_.gate_sigmas * opt_.gate_sigmas * var);  // NaN fails
    }
  }
  if (outlier) {
    ++counters_.rejected_gate;
    if (++gated_in_a_row_ >= static_cast<std::uint64_t>(opt_.reset_after_gated)) {
      ++counters_.restarts;
      // Not a passing disturbance: the sensor itself changed (re-magnetised, remounted), or the
      // start was wrong. Start again from nothing rather than defend a calibration that no
      // longer holds.
      restart(RestartCause::gate_run, t_ns, "the field changed: " + std::to_string(gated_in_a_row_) +
              " samples in a row failed the gate; calibrating again");
    }
    return UpdateStatus::rejected_gate;
  }
  gated_in_a_row_ = 0;
  if (calibrated && opt_.change_level > 0.0) {
    // Change detector (CUSUM, Page 1954) on e = r²/σ̂², r = (|z| − 1)/|T·ẑ| the residual of a sample
    // that passed the gate: E[e] ≈ 1 while the calibration holds; a re-magnetised board raises it
    // for most directions even where the single samples still pass the gate.
    // r² = (|z| − 1)²·|z|²/|T·z|², without a second square root.
    const double d = zn - 1.0;
    const double e = d * d * zn * zn / ((T_ * z).squaredNorm() * s2_sensor_);
    if (change_suspect_t_ns_) {
      if (confirmChange(e, cellOf(z), t_ns, changeTerms(z, zn))) return UpdateStatus::rejected_change;
    } else {
      change_cusum_ = std::max(0.0, change_cusum_ + e - opt_.change_level);
      if (change_cusum_ > opt_.change_threshold) {
        // The CUSUM fired: a change, or a stretch of correlated residuals (real data). Confirm it
        // on the samples that follow (header comment, A changed sensor).
        change_suspect_t_ns_ = t_ns;
        change_peak_ = change_cusum_;
        change_count_ = 0;
        change_cells_ = 0;
        change_fit_.fill(0.0);
        change_cusum_ = 0.0;
        if (confirmChange(e, cellOf(z), t_ns, changeTerms(z, zn))) return UpdateStatus::rejected_change;
      }
    }
  }

  accumulate((m - origin_) * inv_scale_, 1.0, decay);
  if (opt_.bias_walk > 0.0) {
    // The new sample is at age 0: G unchanged but for the forgetting of the old weights.
    drift_g_ *= decay * decay;
    drift_e_ = decay * drift_e_ + 1.0;
  }
  updateCoverage(z, decay);
  ++counters_.applied;
  ++since_solve_;
  if ((!have_estimate_ && weight_sum_ >= opt_.min_samples && since_solve_ >= 25) ||
      (have_estimate_ && since_solve_ >= static_cast<std::uint64_t>(opt_.solve_interval))) {
    solve();
  }
  return UpdateStatus::applied;
}

UpdateStatus OnlineEllipsoid::hold(const Vec3& m) {
  if (start_.empty()) {
    start_.reserve(static_cast<std::size_t>(opt_.min_samples));
    estimate_.reason = "collecting the start window";
  }
  start_.push_back(m);
  const int n = static_cast<int>(start_.size());
  if (n >= OnlineEllipsoidOptions::kMaxStartWindow ||
      (n >= opt_.min_samples && (n - opt_.min_samples) % kStartRetry == 0)) {
    solveStartWindow();
  }
  return UpdateStatus::held;
}

void OnlineEllipsoid::solveStartWindow() {
  // Robust start (header comment): c₀ the coordinate-wise median of the window, d_i = |m_i − c₀|,
  // the samples with d_i > start_spread·median(d) are outliers; the scale is the median |m| of
  // the rest. Breakdown point 50 %: fewer than half the window can move c₀ and median(d) by no
  // more than the spread of the clean half.
  const std::size_t n = start_.size();
  std::vector<double> v(n);
  Vec3 c0;
  for (int i = 0; i < 3; ++i) {
    for (std::size_t k = 0; k < n; ++k) v[k] = start_[k](i);
    c0(i) = median(v);
  }
  std::vector<double> dist(n);
  for (std::size_t k = 0; k < n; ++k) dist[k] = (start_[k] - c0).norm();
  v = dist;
  const double limit = opt_.start_spread * median(v);
  v.clear();
  for (std::size_t k = 0; k < n; ++k) {
    if (dist[k] <= limit) v.push_back(start_[k].norm());
  }
  const double s = v.empty() ? 0.0 : median(v);
  // Accumulate the kept samples into fresh statistics (a failed attempt leaves none behind).
  origin_.setZero();
  scale_ = s > 0.0 && std::isfinite(s) ? s : 1.0;
  inv_scale_ = 1.0 / scale_;
  moments_.fill(0.0);
  cells_.fill(0.0);
  weight_sum_ = 0.0;
  drift_e_ = 0.0;
  drift_g_ = 0.0;
  std::uint64_t kept = 0;
  std::uint64_t outliers = 0;
  std::uint64_t out_of_range = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (!(dist[k] <= limit)) {
      ++outliers;
      continue;
    }
    const Vec3 x = (start_[k] - origin_) * inv_scale_;
    if (!powerSumsStayFinite(x, 1.0)) {
      ++out_of_range;
      continue;
    }
    accumulate(x, 1.0, 1.0);  // within the window: no forgetting, every sample at age 0
    if (opt_.bias_walk > 0.0) drift_e_ += 1.0;
    updateCoverage(start_[k] - origin_, 1.0);
    ++kept;
  }
  since_solve_ = kept;
  const bool ok = kept >= 10 && solve();
  if (ok || n >= static_cast<std::size_t>(OnlineEllipsoidOptions::kMaxStartWindow)) {
    initialised_ = true;
    std::vector<Vec3>().swap(start_);
    counters_.applied += kept;
    counters_.rejected_gate += outliers;
    counters_.rejected_nonfinite += out_of_range;
    if (!ok) refreshState();
    return;
  }
  // No ellipsoid yet: keep holding; the statistics are rebuilt at the next attempt.
  origin_.setZero();
  scale_ = 1.0;
  inv_scale_ = 1.0;
  moments_.fill(0.0);
  cells_.fill(0.0);
  weight_sum_ = 0.0;
  drift_e_ = 0.0;
  drift_g_ = 0.0;
  since_solve_ = 0;
}

void OnlineEllipsoid::ageDrift(double dt_s) {
  // Every accepted weight ages by dt (in real time: the hard iron drifts while the device rests).
  // With τ_c = 2·wander²/walk², G gains 2·W·E·(1 − e^{−dt/τ_c}) and E decays by e^{−dt/τ_c}.
  if (dt_s != drift_dt_) {
    const double tau_c = 2.0 * opt_.bias_wander * opt_.bias_wander / (opt_.bias_walk * opt_.bias_walk);
    drift_dt_ = dt_s;
    drift_one_minus_g_ = -std::expm1(-dt_s / tau_c);
  }
  drift_g_ += 2.0 * weight_sum_ * drift_e_ * drift_one_minus_g_;
  drift_e_ -= drift_e_ * drift_one_minus_g_;
  if (have_estimate_) {
    // Between solves the drift variance only grows while no sample is accepted: refresh the
    // reported covariance when it grew by 1 % of the bias variance (rarely; no division here).
    const double w2 = weight_sum_ * weight_sum_;
    if (drift_scale_sq_ * drift_g_ > (drift_var_ + 0.01 * bias_var_base_.minCoeff()) * w2) {
      applyDrift(driftVariance());
      ++counters_.drift_refreshes;
      refreshState();
    }
  }
}

double OnlineEllipsoid::driftVariance() const {
  if (opt_.bias_walk <= 0.0 || !(weight_sum_ > 0.0)) return 0.0;
  return drift_scale_sq_ * std::max(0.0, drift_g_) / (weight_sum_ * weight_sum_);
}

void OnlineEllipsoid::applyDrift(double v) {
  drift_var_ = v;
  for (int i = 0; i < 3; ++i) {
    estimate_.covariance(i, i) = bias_var_base_(i) + v;
    estimate_.bias_std(i) = std::sqrt(estimate_.covariance(i, i));
  }
}

bool OnlineEllipsoid::solve() {
  since_solve_ = 0;
  const bool ok = solveOnce();
  if (!ok && have_estimate_ && estimate_.state == OnlineState::calibrated) {
    estimate_.state = OnlineState::converging;  // the reason says why the solve failed
  }
  return ok;
}

Vec4 OnlineEllipsoid::changeTerms(const Vec3& z, double zn) const {
  // r = (|z| − 1)/|T·ẑ| [sensor unit] and ∂r/∂b = −T·ẑ/|T·ẑ| (T symmetric): the unit normal of
  // the ellipsoid at the sample, in sensor space. Returned as (ρ, n̂) with ρ = r/σ̂.
  const Vec3 tz = T_ * z;
  const double tzn = tz.norm();
  Vec4 out;
  out(0) = (zn - 1.0) * zn / (tzn * std::sqrt(s2_sensor_));
  out.tail<3>() = tz / tzn;
  return out;
}

double OnlineEllipsoid::changeNoiseRatio() const {
  // The window's own noise level against σ̂: the residuals ρ = r/σ̂ fitted by a bias step δ
  // (ρ ≈ −n̂ᵀ·δ/σ̂, least squares over the window's samples), σ̂_w²/σ̂² = what the step leaves
  // unexplained per degree of freedom. A moved bias is explained by δ (ratio ≈ 1); a noisier
  // stream is not (ratio ≈ the variance ratio). Too few samples in the sums (a check restored
  // from a state that did not carry them): 1, the test against σ̂ alone.
  const double n = change_fit_[0];
  if (!(n >= kMinChangeFit)) return 1.0;
  Mat3 H;
  H << change_fit_[1], change_fit_[2], change_fit_[3], change_fit_[2], change_fit_[4], change_fit_[5],
      change_fit_[3], change_fit_[5], change_fit_[6];
  const Vec3 g(change_fit_[7], change_fit_[8], change_fit_[9]);
  // A small ridge: the window's normals may span a narrow cone (6 of 54 cells).
  H.diagonal().array() += 1e-9 * H.trace() + 1e-300;
  const Vec3 delta = H.ldlt().solve(g);
  const double unexplained = std::max(0.0, change_fit_[10] - delta.dot(g));
  return std::max(1.0, unexplained / (n - 3.0));
}

bool OnlineEllipsoid::confirmChange(double e, int cell, std::int64_t t_ns, const Vec4& terms) {
  // The window starts with the sample the CUSUM fired on; it is judged when full (at once
  // without confirmation): a changed sensor disagrees with the calibration on most samples, so
  // the median r²/σ̂² is far above change_level (≈ |Δ|²/(4σ̂²) for a bias step Δ); a stretch of
  // residuals that only the CUSUM summed (the misfit of one region of directions on a real
  // sensor, a burst of hand motion) leaves the median near the noise's 0.45.
  change_window_[static_cast<std::size_t>(change_count_++)] = e;
  change_cells_ |= std::uint64_t{1} << cell;
  if (terms.allFinite()) {
    const double rho = terms(0);
    const Vec3 nn = terms.tail<3>();
    change_fit_[0] += 1.0;
    change_fit_[1] += nn(0) * nn(0);
    change_fit_[2] += nn(0) * nn(1);
    change_fit_[3] += nn(0) * nn(2);
    change_fit_[4] += nn(1) * nn(1);
    change_fit_[5] += nn(1) * nn(2);
    change_fit_[6] += nn(2) * nn(2);
    change_fit_[7] += nn(0) * rho;
    change_fit_[8] += nn(1) * rho;
    change_fit_[9] += nn(2) * rho;
    change_fit_[10] += rho * rho;
  }
  const int cells = std::popcount(change_cells_);
  const bool full = change_count_ >= OnlineEllipsoidOptions::kMaxChangeConfirm;
  if (opt_.change_confirm > 0 && !full &&
      (change_count_ < opt_.change_confirm || cells < opt_.change_confirm_cells)) {
    return false;
  }
  const auto first = change_window_.begin();
  const auto mid = first + change_count_ / 2;
  std::nth_element(first, mid, first + change_count_);
  // Judged against the larger of σ̂ and the window's own noise level (changeNoiseRatio): a
  // stream that only got noisier (a harder-shaking hand) is not a changed sensor.
  const double noise_ratio = changeNoiseRatio();
  const double med = *mid / noise_ratio;
  const std::int64_t fired_ns = *change_suspect_t_ns_;
  const int count = change_count_;
  change_suspect_t_ns_.reset();
  change_count_ = 0;
  change_cells_ = 0;
  change_fit_.fill(0.0);
  // Dismissed: the calibration holds, or the data stayed in too few directions to tell.
  if (!(med > opt_.change_level) || (opt_.change_confirm > 0 && cells < opt_.change_confirm_cells)) return false;
  char why[400];
  std::snprintf(why, sizeof why,
                "new data disagree with the calibration: the CUSUM of r²/σ̂² − %.3g reached %.3g at "
                "%.3f s and the median r²/σ̂² of the %d samples from there was %.3g > %.3g (σ̂ of the "
                "window, after fitting a bias step, %.3g × the calibration's), over %d direction cells "
                "(the sensor changed?); calibrating again",
                opt_.change_level, change_peak_, static_cast<double>(fired_ns) * 1e-9, count, med,
                opt_.change_level, std::sqrt(noise_ratio), cells);
  ++counters_.restarts;
  restart(RestartCause::change, t_ns, why);
  return true;
}

void OnlineEllipsoid::restart(RestartCause cause, std::int64_t t_ns, const std::string& why) {
  const OnlineCounters counters = counters_;
  *this = OnlineEllipsoid(opt_);
  counters_ = counters;
  estimate_.reason = why;
  last_restart_ = RestartEvent{t_ns, cause, why};
}

Vec10 OnlineEllipsoid::algebraicOf(const Vec9& th) const {
  // θ (sensor units) → the algebraic coefficients of f(x) = |T·(s·x + o − b)|² − 1 in the scaled
  // frame x = (m − o)/s, ordered as φ.
  Mat3 T;
  Vec3 b;
  unpackEllipsoid(th, T, b);
  const Mat3 M = T * T;
  const Vec3 c = origin_ - b;
  const double s = scale_;
  const Vec3 lin = 2.0 * s * (M * c);
  Vec10 a;
  a << s * s * M(0, 0), s * s * M(1, 1), s * s * M(2, 2), 2 * s * s * M(0, 1), 2 * s * s * M(0, 2),
      2 * s * s * M(1, 2), lin(0), lin(1), lin(2), c.dot(M * c) - 1.0;
  return a;
}

Vec9 OnlineEllipsoid::priorTheta(const EllipsoidCalibration& prior) {
  // The rotation-free part of the prior's Atilde: T = (ÃᵀÃ)^½.
  const Mat3 At = prior.atilde();
  return packEllipsoid(sqrtSpd(At.transpose() * At), prior.b);
}

void OnlineEllipsoid::dataTerms(const Vec9& theta, const Mat10& psi, const Mat10& psi_raw, double s2,
                                Mat9& H, Mat9& H_raw, Vec9& grad, Jacobian* J_out, double* grad2_out) const {
  Jacobian J;
  for (int i = 0; i < 9; ++i) {
    const double h = 1e-6 * std::max(1.0, std::abs(theta(i)));
    Vec9 tp = theta;
    Vec9 tm = theta;
    tp(i) += h;
    tm(i) -= h;
    J.col(i) = (algebraicOf(tp) - algebraicOf(tm)) / (2.0 * h);
  }
  // mean |∇_m f|² = 4·mean |M·(s·x + c)|² from the moments of degree ≤ 2 (noise-corrected).
  Mat3 T;
  Vec3 b;
  unpackEllipsoid(theta, T, b);
  const Mat3 M2 = (T * T) * (T * T);
  const Vec3 c = origin_ - b;
  const double w = weight_sum_;
  const auto mom = [this](int a, int bb, int cc) { return moments_[static_cast<std::size_t>(kIndex.idx[a][bb][cc])]; };
  Mat3 Sxx;
  Sxx << mom(2, 0, 0), mom(1, 1, 0), mom(1, 0, 1), mom(1, 1, 0), mom(0, 2, 0), mom(0, 1, 1),
      mom(1, 0, 1), mom(0, 1, 1), mom(0, 0, 2);
  Sxx -= s2 * w * Mat3::Identity();
  const Vec3 Sx(mom(1, 0, 0), mom(0, 1, 0), mom(0, 0, 1));
  const double s = scale_;
  const double grad2 = 4.0 * (s * s * (M2.cwiseProduct(Sxx)).sum() + 2.0 * s * Sx.dot(M2 * c) +
                              w * c.dot(M2 * c)) / w;
  const Eigen::Matrix<double, 10, 9> PJ = psi * J;
  H = J.transpose() * PJ / grad2;
  H = 0.5 * (H + H.transpose()).eval();
  H_raw = J.transpose() * psi_raw * J / grad2;
  H_raw = 0.5 * (H_raw + H_raw.transpose()).eval();
  grad = PJ.transpose() * algebraicOf(theta) / grad2;
  if (J_out != nullptr) *J_out = J;
  if (grad2_out != nullptr) *grad2_out = grad2;
}

namespace {

Mat10 pencil(const std::array<Mat10, 3>& psi, double s2) { return psi[0] + s2 * psi[1] + (s2 * s2) * psi[2]; }

/// The quadric p(x) = xᵀQx + lᵀx + c with coefficients u in the order of φ.
Mat3 quadricMatrix(const Vec10& u) {
  Mat3 Q;
  Q << u(0), 0.5 * u(3), 0.5 * u(4), 0.5 * u(3), u(1), 0.5 * u(5), 0.5 * u(4), 0.5 * u(5), u(2);
  return Q;
}

}  // namespace

/// Cold start: σ² = 1/μ_max of the generalised eigenproblem (−Ψ₁)·v = μ·Ψ₀·v, then Newton on
/// λ_min(Ψ(σ²)) with full eigendecompositions.
bool OnlineEllipsoid::coldNullVector(const std::array<Mat10, 3>& psi, double& s2, Vec10& v) {
  Eigen::GeneralizedSelfAdjointEigenSolver<Mat10> ges(-psi[1], psi[0]);
  if (ges.info() != Eigen::Success || !(ges.eigenvalues()(9) > 0.0)) return false;
  s2 = 1.0 / ges.eigenvalues()(9);
  v = ges.eigenvectors().col(9);
  for (int it = 0; it < 3; ++it) {
    const Eigen::SelfAdjointEigenSolver<Mat10> es(pencil(psi, s2));
    v = es.eigenvectors().col(0);
    const double lam = es.eigenvalues()(0);
    const double dlam = v.dot((psi[1] + 2.0 * s2 * psi[2]) * v);
    if (!(dlam < 0.0)) break;
    const double step = -lam / dlam;
    s2 += step;
    if (std::abs(step) < 1e-12 * s2) break;
  }
  v.normalize();
  return true;
}

/// Warm start: the Rayleigh functional iteration of the quadratic eigenproblem Ψ(σ²)·v = 0. For
/// the current v, σ² is the smallest positive root of vᵀΨ₀v + σ²·vᵀΨ₁v + σ⁴·vᵀΨ₂v = 0; then v
/// takes one inverse-iteration step v ← Ψ(σ²)⁻¹·Ψ′(σ²)·v (LDLT, no eigendecomposition).
/// Converges in 2–3 steps from the last solve's (σ², v). Accepted only if Ψ(σ²·(1 − 10⁻⁶)) is
/// positive definite, i.e. no smaller σ² makes Ψ singular; otherwise the caller starts cold.
bool OnlineEllipsoid::refineNullVector(const std::array<Mat10, 3>& psi, double& s2, Vec10& v) const {
  Vec10 u = v.normalized();
  double s = s2;
  bool converged = false;
  for (int it = 0; it < 6; ++it) {
    const double a = u.dot(psi[0] * u);
    const double bq = u.dot(psi[1] * u);
    const double c = u.dot(psi[2] * u);
    const double disc = bq * bq - 4.0 * a * c;
    if (!(a > 0.0) || !(bq < 0.0) || !(disc >= 0.0)) return false;
    const double s_new = 2.0 * a / (-bq + std::sqrt(disc));  // the root nearest −a/b, stably
    const Mat10 P = pencil(psi, s_new);
    const Eigen::LDLT<Mat10> ldlt(P);
    Vec10 w = ldlt.solve((psi[1] + 2.0 * s_new * psi[2]) * u);
    const double wn = w.norm();
    if (!(wn > 0.0) || !std::isfinite(wn)) return false;
    w /= wn;
    if (w.dot(u) < 0.0) w = -w;
    const double du = (w - u).norm();
    const double ds = std::abs(s_new - s);
    u = w;
    s = s_new;
    if (du < 1e-10 && ds < 1e-12 * s) {
      converged = true;
      break;
    }
  }
  if (!converged) return false;
  // The root must be the smallest: just below it Ψ is still positive definite.
  if (Eigen::LLT<Mat10>(pencil(psi, s * (1.0 - 1e-6))).info() != Eigen::Success) return false;
  s2 = s;
  v = u;
  return true;
}

Mat9 OnlineEllipsoid::secondOrderNoise(const Vec9& theta, const Jacobian& J, const Mat10& psi_data,
                                       const std::array<Mat10, 3>& psi_parts, double s2, double grad2) const {
  // The estimating function of a sample is g(x) = exp(−σ²Δ/2)[φ·f](x), f = aᵀφ (the Hermite
  // correction is the inverse heat operator). For x = x₀ + n, n ~ N(0, σ²I), its expansion in
  // the Hermite polynomials of n gives exactly
  //     Var g = Σ_{α≠0} σ^{2|α|}/α! · ∂^α(φf)·∂^α(φf)ᵀ   at x₀.
  // |α| = 1 is σ²·|∇f|²·φφᵀ (f(x₀) = 0): the first-order information, in Cov = σ̂²·info⁻¹.
  // |α| = 2 is σ⁴/2·Σ_jk ∂_j∂_k(φf)·∂_j∂_k(φf)ᵀ, whose entries are polynomials of degree 4 in
  // x₀: their sum over the samples comes from the noise-corrected moments, Σ h·hᵀ = C·Ψ(σ̂²)·Cᵀ.
  // (|α| = 3, 4 add σ⁶, σ⁸ terms, 0.3 % of the covariance at σ = 5 %: left out.)
  // σ̂² is estimated from the same data: the null-vector condition Ψ(σ²)·a = 0 at the solution
  // gives δσ² = −aᵀe/(aᵀΨ′a) for a perturbation e of Σg, so e enters as P·e with
  // P = I − Ψ′a·aᵀ/(aᵀΨ′a), Ψ′ = Ψ₁ + 2σ̂²Ψ₂ (P leaves the first-order term unchanged: aᵀΨ = 0).
  // Contracted with the columns u_l of Pᵀ·J: u_lᵀ·∂_j∂_k(φf) = ∂_j∂_k(p_l·f), p_l = u_lᵀφ.
  const Vec10 a = algebraicOf(theta);
  const Vec10 dpsi_a = (psi_parts[1] + 2.0 * s2 * psi_parts[2]) * a;
  const double denom = a.dot(dpsi_a);
  Jacobian U = J;
  if (denom != 0.0 && std::isfinite(denom)) U.noalias() -= a * (dpsi_a.transpose() * J) / denom;
  // On the surface (f(x₀) = 0) the Hessian of p·f is H_l = p·F + ∇p∇fᵀ + ∇f∇pᵀ, F = ∇²f, and
  //     Σ_jk ∂_j∂_k(p_l f)·∂_j∂_k(p_m f) = ⟨H_l, H_m⟩ = ‖F‖²·p_l p_m + 2·p_l·c_m + 2·p_m·c_l
  //                                         + 2·(∇p_l·∇p_m)·|∇f|² + 2·d_l·d_m,
  // c = ∇fᵀF∇p and d = ∇p·∇f quadratics (coefficients C, D), so the sums over the samples are
  // UᵀΨU, UᵀΨC, DᵀΨD and, with ∇p = B·x̃ (x̃ = (x, 1)), tr(B_l·𝓜·B_mᵀ), 𝓜 = Σ|∇f|²·x̃x̃ᵀ.
  const auto gradient = [](const Vec10& u) {  // ∇p = B·x̃
    Mat34 B;
    B.leftCols<3>() = 2.0 * quadricMatrix(u);
    B.col(3) = u.segment<3>(6);
    return B;
  };
  const auto coefficients = [](const Mat4& S) {  // x̃ᵀ·S·x̃ in the order of φ
    Vec10 r;
    r << S(0, 0), S(1, 1), S(2, 2), S(0, 1) + S(1, 0), S(0, 2) + S(2, 0), S(1, 2) + S(2, 1), S(0, 3) + S(3, 0),
        S(1, 3) + S(3, 1), S(2, 3) + S(3, 2), S(3, 3);
    return r;
  };
  const Mat34 Bf = gradient(a);
  const Mat3 F = Bf.leftCols<3>();
  const Mat34 FBf = F * Bf;
  Jacobian C;
  Jacobian D;
  std::array<Mat34, 9> B;
  for (int l = 0; l < 9; ++l) {
    B[static_cast<std::size_t>(l)] = gradient(U.col(l));
    const Mat34& Bl = B[static_cast<std::size_t>(l)];
    C.col(l) = coefficients(FBf.transpose() * Bl);
    D.col(l) = coefficients(Bl.transpose() * Bf);
  }
  const Vec10 grad_sq = coefficients(Bf.transpose() * Bf);  // |∇f|²
  const Vec10 Mg = psi_data * grad_sq;                       // Σ|∇f|²·φ
  Mat4 Mw;  // 𝓜 = Σ|∇f|²·x̃x̃ᵀ: the entries of Σ|∇f|²·φ at the monomials x̃_a·x̃_b
  Mw << Mg(0), Mg(3), Mg(4), Mg(6), Mg(3), Mg(1), Mg(5), Mg(7), Mg(4), Mg(5), Mg(2), Mg(8), Mg(6), Mg(7), Mg(8), Mg(9);
  const Jacobian PU = psi_data.lazyProduct(U);
  const Jacobian PC = psi_data.lazyProduct(C);
  const Jacobian PD = psi_data.lazyProduct(D);
  const double F2 = F.squaredNorm();
  const Mat9 UPC = U.transpose().lazyProduct(PC);
  Mat9 G = F2 * U.transpose().lazyProduct(PU) + 2.0 * (UPC + UPC.transpose()) +
           2.0 * D.transpose().lazyProduct(PD);
  for (int l = 0; l < 9; ++l) {
    const Mat34 BM = B[static_cast<std::size_t>(l)] * Mw;
    for (int m = l; m < 9; ++m) {
      const double t = 2.0 * BM.cwiseProduct(B[static_cast<std::size_t>(m)]).sum();
      G(l, m) += t;
      if (m != l) G(m, l) += t;
    }
  }
  G *= 0.5 * s2 * s2 / (grad2 * grad2);
  return G;
}

bool OnlineEllipsoid::solveOnce() {
  if (weight_sum_ < 10.0) return false;
  ++counters_.solves;
  auto psi = correctedScatter(moments_);
  const std::array<Mat10, 3> psi_parts = psi;  // the data alone, without the prior
  // Prior: pseudo-observations of the prior ellipsoid, noise-free (no σ² correction).
  EllipsoidCalibration prior;
  if (opt_.prior) {
    prior = *opt_.prior;
  } else {
    // A sphere about 0 whose radius is the RMS |m| of the data (from the power sums of degree 2).
    const double mean_sq = (moments_[static_cast<std::size_t>(kIndex.idx[2][0][0])] +
                            moments_[static_cast<std::size_t>(kIndex.idx[0][2][0])] +
                            moments_[static_cast<std::size_t>(kIndex.idx[0][0][2])]) / weight_sum_;
    const double rms = mean_sq > 0.0 ? std::sqrt(mean_sq) * scale_ : scale_;
    prior.A = Mat3::Identity() / rms;
    prior.b = Vec3::Zero();
    prior.radius = 1.0;
  }
  const Mat3 Ainv = prior.atilde().inverse();
  const auto dirs = priorDirections();
  const double w_prior = opt_.prior_weight / static_cast<double>(dirs.size());
  std::array<Vec3, 14> prior_points;
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    prior_points[i] = prior.b + Ainv * dirs[i];
    const Vec10 f = phi((prior_points[i] - origin_) / scale_);
    psi[0].noalias() += w_prior * f * f.transpose();
  }

  // σ² and the null vector: warm-started from the last solve when there is one (the statistics
  // change little between solves), else from the generalised eigenproblem.
  double s2 = s2_last_;
  Vec10 v = v_last_;
  if (!(have_estimate_ && s2 > 0.0 && refineNullVector(psi, s2, v))) {
    if (!coldNullVector(psi, s2, v)) {
      ++counters_.failed_solves;
      estimate_.reason = "the statistics do not yet determine an ellipsoid";
      return false;
    }
  }
  if (!(s2 > 0.0) || !v.allFinite()) {
    ++counters_.failed_solves;
    estimate_.reason = "no positive noise level fits the statistics";
    return false;
  }
  // Quadric xᵀQx + lᵀx + j = 0 in the scaled frame → (T, b), when it is an ellipsoid.
  bool als_ok = false;
  Vec9 theta_als = Vec9::Zero();
  const char* als_failure = nullptr;
  {
    Mat3 Q;
    Q << v(0), v(3) / 2, v(4) / 2, v(3) / 2, v(1), v(5) / 2, v(4) / 2, v(5) / 2, v(2);
    const Vec3 l(v(6), v(7), v(8));
    const Eigen::FullPivLU<Mat3> lu(Q);
    if (!lu.isInvertible()) {
      als_failure = "the fitted quadric is degenerate";
    } else {
      const Vec3 c = -0.5 * lu.solve(l);
      const double k = c.dot(Q * c) - v(9);
      const Mat3 Mn = Q / k;
      if (!std::isfinite(k) || Eigen::LLT<Mat3>(Mn).info() != Eigen::Success) {
        als_failure = "the fitted quadric is not an ellipsoid yet";
      } else {
        theta_als = packEllipsoid(sqrtSpd(Mn) / scale_, origin_ + scale_ * c);
        als_ok = true;
      }
    }
  }
  const Mat10 psi_data = psi_parts[0] + s2 * psi_parts[1] + s2 * s2 * psi_parts[2];
  const Mat10& psi_raw = psi_parts[0];
  // The prior as residuals of its 14 points: information Σ w·g·gᵀ and gradient Σ w·r·g.
  const auto priorTerms = [&](const Vec9& th, Mat9& L, Vec9& grad) {
    L.setZero();
    grad.setZero();
    Vec9 g;
    for (const Vec3& p : prior_points) {
      const double r = ellipsoidResidual(th, p, &g);
      L.noalias() += w_prior * g * g.transpose();
      grad.noalias() += w_prior * r * g;
    }
  };
  // Determinacy: the generalised eigenvalues λ of H_c·u = λ·(H_raw + L_p)·u (noise-corrected
  // against raw information of the samples and the prior) are the signal fraction of the
  // information along u: ≈ 1 where
  // the motion determines the parameters, 0 ± √(2/N) where the data are noise only (the axis of
  // a planar rotation). Directions with λ < κ = max(0.1, 10·√(2/N)) are not determined by the data.
  const double kappa = std::max(0.1, 10.0 * std::sqrt(2.0 / weight_sum_));
  Mat9 Lp;
  Vec9 gp;
  Mat9 Hc;
  Mat9 Hr;
  Vec9 grad;
  Vec9 theta = als_ok ? theta_als : theta_;
  Jacobian J;
  double grad2 = 0.0;
  dataTerms(theta, psi_data, psi_raw, s2, Hc, Hr, grad, &J, &grad2);
  priorTerms(theta, Lp, gp);
  bool determined = als_ok && Eigen::LLT<Mat9>(Hc - kappa * (Hr + Lp)).info() == Eigen::Success;
  Mat9 info;
  // The data's noise enters the solution through the gradient of the data term projected by Π
  // (I on full coverage; B·V_K·V_Kᵀ when only the directions K are determined).
  Mat9 Pi = Mat9::Identity();
  if (determined) {
    info = Hc + Lp;
  } else {
    // Partial coverage: minimise ½Σr² (the noise-corrected data term, restricted to the determined
    // directions) + ½Σ w·r_p² (the prior) by Gauss–Newton from the last estimate (or the prior),
    // so the undetermined directions stay at the prior instead of following the noise:
    //   H̃ = B·V_K·diag(λ_K)·V_Kᵀ·B,   g̃ = B·V_K·V_Kᵀ·∇,   (H̃ + L_p)·δ = −(g̃ + g_p),
    // with B = H_raw + L_p, V the B-orthonormal generalised eigenvectors and K = {λ ≥ κ}.
    theta = have_estimate_ ? theta_ : priorTheta(prior);
    Mat9 Ht = Mat9::Zero();
    bool ok = false;
    for (int it = 0; it < 6; ++it) {
      dataTerms(theta, psi_data, psi_raw, s2, Hc, Hr, grad, &J, &grad2);
      priorTerms(theta, Lp, gp);
      const Mat9 B = Hr + Lp;
      const Eigen::GeneralizedSelfAdjointEigenSolver<Mat9> ges(Hc, B);
      if (ges.info() != Eigen::Success) break;
      const Mat9 BV = B * ges.eigenvectors();
      Ht.setZero();
      Pi.setZero();
      Vec9 gt = Vec9::Zero();
      for (int j = 0; j < 9; ++j) {
        if (ges.eigenvalues()(j) < kappa) continue;
        Ht.noalias() += ges.eigenvalues()(j) * BV.col(j) * BV.col(j).transpose();
        Pi.noalias() += BV.col(j) * ges.eigenvectors().col(j).transpose();
        gt.noalias() += BV.col(j) * ges.eigenvectors().col(j).dot(grad);
      }
      const Eigen::LDLT<Mat9> step_ldlt(Ht + Lp);
      if (step_ldlt.info() != Eigen::Success) break;
      Vec9 delta = -step_ldlt.solve(gt + gp);
      if (!delta.allFinite()) break;
      // Trust region: at most 10 % of the size per step in b and in T.
      {
        Mat3 Tc;
        Vec3 bc;
        unpackEllipsoid(theta, Tc, bc);
        const double rs = 1.0 / std::cbrt(std::abs(Tc.determinant()));
        const double fb = delta.head<3>().norm() / (0.1 * rs);
        const double ft = delta.tail<6>().norm() / (0.1 * Tc.norm());
        const double f = std::max(fb, ft);
        if (f > 1.0) delta /= f;
      }
      // Keep T positive definite: halve the step until it is.
      for (int h = 0; h < 20; ++h) {
        Mat3 Tt;
        Vec3 bt;
        unpackEllipsoid(theta + delta, Tt, bt);
        if (Eigen::LLT<Mat3>(Tt).info() == Eigen::Success) break;
        delta *= 0.5;
      }
      theta += delta;
      ok = true;
      if (delta.norm() < 1e-10 * std::max(1.0, theta.norm())) break;
    }
    if (!ok) {
      ++counters_.failed_solves;
      estimate_.reason = als_failure != nullptr ? als_failure : "the statistics do not yet determine an ellipsoid";
      return false;
    }
    info = Ht + Lp;
  }
  Mat3 T;
  Vec3 b;
  unpackEllipsoid(theta, T, b);
  double lam_min_t = 0.0;
  (void)sqrtSpd(T * T, &lam_min_t);
  const double sigma_sensor = std::sqrt(s2) * scale_;
  const double s2_sensor = sigma_sensor * sigma_sensor;
  const double sensor_radius = 1.0 / std::cbrt(std::abs(T.determinant()));  // as sensorRadius()

  // Information of the geometric residual r ≈ f/|∇f| of the samples, from the same statistics:
  // Σ ∂r∂rᵀ = Jᵀ·(Σ φφᵀ/|∇f|²)·J ≈ Jᵀ·Ψ(σ̂²)·J / mean|∇f|², with J = ∂θ_alg/∂θ, plus the prior's.
  // Computed afresh at every solve, so it is always linearised at the current estimate.
  const Eigen::LDLT<Mat9> ldlt(info);
  const bool info_ok = ldlt.info() == Eigen::Success && ldlt.vectorD().minCoeff() > 0.0;
  Mat9 covariance;
  if (info_ok) {
    // Cov = σ̂²·info⁻¹ (first order) + info⁻¹·Π·G·Πᵀ·info⁻¹, G the σ⁴ term of the estimating
    // function's covariance (secondOrderNoise): a sandwich, since the ALS is not the ML estimate.
    const Mat9 info_inv = ldlt.solve(Mat9::Identity());
    // Ψ(σ̂²) with the prior's points: positive semidefinite at the smallest root σ̂² (the data's
    // alone need not be where the motion leaves directions of noise only), so G is too. The term
    // is added as the Gram matrix Z·Zᵀ, Z = info⁻¹·Π·R with G = R·Rᵀ (pivoted LDLT, D ≥ 0), so
    // the sum stays positive definite in floating point also when info⁻¹ spans many decades
    // (the prior's directions on partial coverage).
    const Mat9 G = secondOrderNoise(theta, J, pencil(psi, s2), psi_parts, s2, grad2);
    const Eigen::LDLT<Mat9> g_ldlt(G);
    Mat9 R = Mat9::Zero();
    if (g_ldlt.info() == Eigen::Success) {
      const Mat9 L = g_ldlt.matrixL();
      R = g_ldlt.transpositionsP().transpose() * (L * g_ldlt.vectorD().cwiseMax(0.0).cwiseSqrt().asDiagonal());
    }
    const Mat9 Z = determined ? (info_inv * R).eval() : (info_inv * Pi * R).eval();
    const Mat9 cov = s2_sensor * info_inv + Z * Z.transpose();
    covariance = 0.5 * (cov + cov.transpose());
  } else {
    // Never the zero of a failed factorisation: an uncertainty of ten radii.
    const double big = 10.0 * sensor_radius;
    covariance = Mat9::Identity() * big * big;
  }
  // How the corrected directions spread: 3·λ_min of their (noise-corrected) second moment,
  // from the moments of degree ≤ 2. 1 for a sphere or a hemisphere, near 0 for a circle or a
  // thin band, whatever the cells say (they are filled through the estimate of the moment).
  double lmin = 0.0;
  {
    const auto mom = [this](int a, int bb, int cc) {
      return moments_[static_cast<std::size_t>(kIndex.idx[a][bb][cc])];
    };
    Mat3 Sxx;
    Sxx << mom(2, 0, 0), mom(1, 1, 0), mom(1, 0, 1), mom(1, 1, 0), mom(0, 2, 0), mom(0, 1, 1),
        mom(1, 0, 1), mom(0, 1, 1), mom(0, 0, 2);
    const Vec3 Sx(mom(1, 0, 0), mom(0, 1, 0), mom(0, 0, 1));
    const double w = weight_sum_;
    const Vec3 c = (b - origin_) / scale_;  // centre in the scaled frame
    const Mat3 Tn = T * scale_;
    const Mat3 Sc = Sxx - c * Sx.transpose() - Sx * c.transpose() + w * c * c.transpose() -
                    s2 * w * Mat3::Identity();
    const Mat3 U = Tn * Sc * Tn / w;
    lmin = Eigen::SelfAdjointEigenSolver<Mat3>(0.5 * (U + U.transpose()), Eigen::EigenvaluesOnly)
               .eigenvalues()(0);
  }
  // Nothing non-finite and no covariance that is not positive definite reaches the estimate:
  // such a solve is refused and counted, the last estimate stays (header comment, Non-finite).
  if (!theta.allFinite() || !v.allFinite() || !std::isfinite(s2) || !std::isfinite(sigma_sensor) ||
      !std::isfinite(lam_min_t) || !std::isfinite(sensor_radius) || !std::isfinite(lmin) ||
      !covariance.allFinite() || Eigen::LLT<Mat9>(covariance).info() != Eigen::Success) {
    ++counters_.failed_solves;
    estimate_.reason = "the solve gave a non-finite estimate or a covariance that is not positive definite";
    return false;
  }
  theta_ = theta;
  have_estimate_ = true;
  s2_last_ = s2;
  v_last_ = v;
  T_ = T;
  gate_fast_sq_ = opt_.gate_sigmas * opt_.gate_sigmas * s2_sensor * lam_min_t * lam_min_t;
  still_threshold_sq_ = -1.0;  // σ̂ changed: recompute the stillness threshold
  s2_sensor_ = s2_sensor;
  estimate_.cal.A = opt_.radius * T;
  estimate_.cal.b = b;
  estimate_.cal.radius = opt_.radius;
  estimate_.noise_sigma = sigma_sensor;
  estimate_.covariance = covariance;
  estimate_.bias_std = covariance.topLeftCorner<3, 3>().diagonal().cwiseSqrt();
  bias_var_base_ = estimate_.covariance.topLeftCorner<3, 3>().diagonal();
  drift_scale_sq_ = opt_.bias_wander * opt_.bias_wander * estimate_.cal.sensorRadius() * estimate_.cal.sensorRadius();
  applyDrift(driftVariance());
  undetermined_ = !determined || !info_ok;
  direction_spread_ = std::clamp(3.0 * lmin, 0.0, 1.0);
  refreshState();
  return true;
}

Result<EllipsoidFit, FitError> OnlineEllipsoid::fit() const {
  if (!have_estimate_) {
    return Unexpected{FitError{FitError::Code::no_convergence, "online: " + estimate_.reason}};
  }
  EllipsoidFit f;
  f.cal = estimate_.cal;
  f.method = EllipsoidMethod::online;
  f.samples = counters_.applied;
  f.iterations = static_cast<int>(counters_.solves);
  f.noise_sigma = estimate_.noise_sigma;
  f.bias_std = estimate_.bias_std;
  return f;
}

void OnlineEllipsoid::refreshState() {
  estimate_.coverage = coverageFraction(cells_, opt_.coverage_min_weight, direction_spread_);
  estimate_.samples = weight_sum_;
  if (!have_estimate_) {
    estimate_.state = OnlineState::collecting;
    return;
  }
  // Bias threshold in sensor units: a fraction of the fitted radius in sensor units.
  const double radius_sensor = estimate_.cal.sensorRadius();
  const double limit = opt_.calibrated_bias_std * radius_sensor;
  // What the data lack, in the words of the reason: the faces of the direction cube not reached.
  const auto missing = [this] {
    const std::string m = missingDirections(cells_, opt_.coverage_min_weight);
    return m.empty() ? std::string() : "; " + m;
  };
  char buf[160];
  if (undetermined_) {
    estimate_.state = OnlineState::converging;
    estimate_.reason = "the motion does not determine every parameter (coverage " +
                       std::to_string(static_cast<int>(100 * estimate_.coverage)) + " %" + missing() +
                       "): rotate about more axes";
  } else if (estimate_.bias_std.maxCoeff() > limit) {
    estimate_.state = OnlineState::converging;
    // The std falls as 1/√N at the information per sample so far: the samples that would reach it.
    const double ratio = estimate_.bias_std.maxCoeff() / limit;
    std::snprintf(buf, sizeof buf, " after %.0f samples; about %.0f needed at this motion", weight_sum_,
                  weight_sum_ * ratio * ratio);
    estimate_.reason = "bias not yet determined (std " + std::to_string(estimate_.bias_std.maxCoeff()) +
                       " > " + std::to_string(limit) + buf + ")";
  } else if (estimate_.coverage < opt_.calibrated_coverage) {
    estimate_.state = OnlineState::converging;
    estimate_.reason = "low coverage (" + std::to_string(static_cast<int>(100 * estimate_.coverage)) +
                       " % of directions, " + std::to_string(static_cast<int>(100 * opt_.calibrated_coverage)) +
                       " % needed" + missing() + "): keep rotating";
  } else {
    estimate_.state = OnlineState::calibrated;
    estimate_.reason = "bias and coverage meet the thresholds";
  }
}

OnlineEllipsoidState OnlineEllipsoid::saveState() const {
  OnlineEllipsoidState s;
  s.initialised = initialised_;
  s.start = start_;
  s.origin = origin_;
  s.scale = scale_;
  s.moments = moments_;
  s.gated_in_a_row = gated_in_a_row_;
  s.undetermined = undetermined_;
  s.direction_spread = direction_spread_;
  s.weight_sum = weight_sum_;
  s.last_t_ns = last_t_ns_;
  s.have_t = have_t_;
  s.since_solve = since_solve_;
  s.ring.assign(ring_.begin(), ring_.begin() + ring_count_);
  s.ring_head = ring_head_;
  s.sum_recent = sum_recent_;
  s.sum_older = sum_older_;
  s.cells = cells_;
  s.have_estimate = have_estimate_;
  s.theta = theta_;
  s.s2_last = s2_last_;
  s.v_last = v_last_;
  s.gate_fast_sq = gate_fast_sq_;
  s.s2_sensor = s2_sensor_;
  s.change_cusum = change_cusum_;
  s.drift_e = drift_e_;
  s.drift_g = drift_g_;
  s.drift_var = drift_var_;
  s.estimate = estimate_;
  s.counters = counters_;
  s.last_restart = last_restart_;
  s.change_suspect_t_ns = change_suspect_t_ns_;
  s.change_peak = change_peak_;
  s.change_window.assign(change_window_.begin(), change_window_.begin() + change_count_);
  s.change_cells = change_cells_;
  s.change_fit = change_fit_;
  return s;
}

std::optional<std::string> OnlineEllipsoid::restoreState(const OnlineEllipsoidState& s) {
  const int cap = 2 * opt_.still_window;
  const auto finite = [](double v) { return std::isfinite(v); };
  if (!s.origin.allFinite() || !finite(s.scale) || !(s.scale > 0.0)) return "origin or scale not finite and positive";
  for (double m : s.moments) {
    if (!finite(m)) return "a power sum is not finite";
  }
  for (double c : s.cells) {
    if (!finite(c) || c < 0.0) return "a coverage cell weight is not finite and >= 0";
  }
  if (!finite(s.direction_spread) || !finite(s.weight_sum) || s.weight_sum < 0.0 || !finite(s.s2_last) ||
      s.s2_last < 0.0 || !finite(s.gate_fast_sq) || s.gate_fast_sq < 0.0 || !finite(s.s2_sensor) ||
      s.s2_sensor < 0.0 || !finite(s.change_cusum) || s.change_cusum < 0.0 || !finite(s.drift_e) ||
      s.drift_e < 0.0 || !finite(s.drift_g) || s.drift_g < 0.0 || !finite(s.drift_var) || s.drift_var < 0.0) {
    return "a statistic is not finite or is negative";
  }
  if (s.start.size() > static_cast<std::size_t>(OnlineEllipsoidOptions::kMaxStartWindow)) {
    return "start window of " + std::to_string(s.start.size()) + " samples, more than " +
           std::to_string(OnlineEllipsoidOptions::kMaxStartWindow);
  }
  if (s.initialised && !s.start.empty()) return "a start window held after the start";
  for (const Vec3& v : s.start) {
    if (!v.allFinite() || !(v.cwiseAbs().maxCoeff() <= kMaxMagnitude)) return "a start window sample is not finite";
  }
  if (s.ring.size() > static_cast<std::size_t>(cap)) {
    return "stillness window of " + std::to_string(s.ring.size()) + " samples, more than 2 x still_window = " +
           std::to_string(cap) + " (saved under other options?)";
  }
  const int count = static_cast<int>(s.ring.size());
  if (s.ring_head < 0 || s.ring_head >= cap || (count < cap && s.ring_head != count)) {
    return "stillness window position inconsistent with its size";
  }
  for (const Vec3& v : s.ring) {
    if (!v.allFinite()) return "a stillness window sample is not finite";
  }
  if (!s.sum_recent.allFinite() || !s.sum_older.allFinite()) return "stillness window sums not finite";
  if (!s.theta.allFinite() || !s.v_last.allFinite()) return "estimate parameters not finite";
  const OnlineEstimate& e = s.estimate;
  if (!e.cal.A.allFinite() || !e.cal.b.allFinite() || !finite(e.cal.radius) || !(e.cal.radius > 0.0) ||
      !e.covariance.allFinite() || !e.bias_std.allFinite() || !finite(e.noise_sigma) || !finite(e.coverage) ||
      !finite(e.samples)) {
    return "the estimate is not finite";
  }
  if (e.state != OnlineState::collecting && e.state != OnlineState::converging &&
      e.state != OnlineState::calibrated) {
    return "unknown estimator state";
  }
  if (std::abs(e.cal.radius - opt_.radius) > 1e-12 * std::max(1.0, opt_.radius)) {
    return "radius " + std::to_string(e.cal.radius) + " differs from the options' " + std::to_string(opt_.radius);
  }
  Mat3 T;
  Vec3 b;
  unpackEllipsoid(s.theta, T, b);
  if (s.have_estimate && Eigen::LLT<Mat3>(T).info() != Eigen::Success) return "T is not positive definite";
  if (s.have_estimate && !(s.initialised)) return "an estimate without data";
  if (s.change_window.size() >= static_cast<std::size_t>(OnlineEllipsoidOptions::kMaxChangeConfirm) ||
      (!s.change_suspect_t_ns && !s.change_window.empty())) {
    return "change confirmation window of " + std::to_string(s.change_window.size()) +
           " samples, more than change_confirm or without a change being confirmed";
  }
  for (double r2 : s.change_window) {
    if (!finite(r2) || r2 < 0.0) return "a change confirmation value is not finite and >= 0";
  }
  if (!finite(s.change_peak) || s.change_peak < 0.0) return "change peak not finite and >= 0";
  if ((s.change_cells >> kCells) != 0) return "change confirmation cells beyond the 54 direction cells";
  for (double v : s.change_fit) {
    if (!finite(v)) return "a change confirmation sum is not finite";
  }
  if (s.change_fit[0] < 0.0 || s.change_fit[0] > static_cast<double>(s.change_window.size()) ||
      s.change_fit[10] < 0.0) {
    return "change confirmation sums: count not in 0..window size, or a negative sum of squares";
  }

  initialised_ = s.initialised;
  start_ = s.start;
  origin_ = s.origin;
  scale_ = s.scale;
  inv_scale_ = 1.0 / s.scale;
  moments_ = s.moments;
  gated_in_a_row_ = s.gated_in_a_row;
  undetermined_ = s.undetermined;
  direction_spread_ = s.direction_spread;
  weight_sum_ = s.weight_sum;
  last_t_ns_ = s.last_t_ns;
  have_t_ = s.have_t;
  since_solve_ = s.since_solve;
  ring_.fill(Vec3::Zero());
  std::copy(s.ring.begin(), s.ring.end(), ring_.begin());
  ring_count_ = count;
  ring_head_ = s.ring_head;
  sum_recent_ = s.sum_recent;
  sum_older_ = s.sum_older;
  cells_ = s.cells;
  have_estimate_ = s.have_estimate;
  theta_ = s.theta;
  T_ = s.have_estimate ? T : Mat3::Identity();
  s2_last_ = s.s2_last;
  v_last_ = s.v_last;
  gate_fast_sq_ = s.gate_fast_sq;
  still_threshold_sq_ = -1.0;  // recomputed from the restored noise level
  s2_sensor_ = s.s2_sensor;
  change_cusum_ = s.change_cusum;
  drift_e_ = s.drift_e;
  drift_g_ = s.drift_g;
  drift_var_ = std::min(s.drift_var, s.estimate.covariance.topLeftCorner<3, 3>().diagonal().minCoeff());
  drift_dt_ = -1.0;
  estimate_ = s.estimate;
  bias_var_base_ = estimate_.covariance.topLeftCorner<3, 3>().diagonal().array() - drift_var_;
  drift_scale_sq_ = s.have_estimate ? opt_.bias_wander * opt_.bias_wander * estimate_.cal.sensorRadius() *
                                          estimate_.cal.sensorRadius()
                                    : 0.0;
  counters_ = s.counters;
  last_restart_ = s.last_restart;
  change_suspect_t_ns_ = s.change_suspect_t_ns;
  change_peak_ = s.change_peak;
  change_window_.fill(0.0);
  std::copy(s.change_window.begin(), s.change_window.end(), change_window_.begin());
  change_count_ = static_cast<int>(s.change_window.size());
  change_cells_ = s.change_cells;
  change_fit_ = s.change_fit;
  return std::nullopt;
}

}  // namespace imucal
