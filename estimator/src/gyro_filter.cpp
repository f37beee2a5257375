// Error-state Kalman filter of attitude, gyro bias and gyro scale: see gyro_filter.hpp for the
// model, the equations and the numerics.
#include <imucal/estimator/gyro_filter.hpp>

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace imucal {

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

using Mat39 = Eigen::Matrix<double, 3, 9>;
using Mat93 = Eigen::Matrix<double, 9, 3>;

std::string fmt(const char* what, double v) {
  std::ostringstream os;
  os << what << " = " << v;
  return os.str();
}

/// Correlations that only decay (e.g. attitude–scale during stillness, where the scale is
/// unobservable, shrink by a constant factor per update) would reach subnormal numbers, whose
/// arithmetic is about 100× slower; off-diagonal entries below 1e−200, far below any meaningful
/// covariance in these units, are set to zero (symmetrically). Run every 256 updates: a
/// correlation needs thousands of updates to decay from 1e−200 to the subnormal range.
void flushTiny(Mat9& P) {
  for (int j = 0; j < 9; ++j) {
    for (int i = j + 1; i < 9; ++i) {
      if (std::abs(P(i, j)) < 1e-200) {
        P(i, j) = 0.0;
        P(j, i) = 0.0;
      }
    }
  }
}

/// Positive diagonal and every entry finite (a NaN or infinity anywhere makes the sum non-finite).
bool diagonalPositive(const Mat9& P) {
  double sum = 0.0;
  bool positive = true;
  for (int i = 0; i < 81; ++i) sum += P.data()[i];
  for (int i = 0; i < 9; ++i) positive = positive && P(i, i) > 0.0;
  return positive && std::isfinite(sum);
}

enum class RowsOutcome { applied, gate, numerical };


/// M scalar measurements y_i = H_i·δx + v_i, v_i ~ N(0, r_i) independent, where each row H_i is
/// zero except for the three entries H_c(i, ·) in columns c..c+2 (all rows linearised at the same
/// nominal state). First the joint gate yᵀS⁻¹y <= gate with S = H·P·Hᵀ + diag(r) factorised by
/// Cholesky; then the rows are applied one after the other (exact for a diagonal R), each with the
/// Joseph form
///     P ← (I − k·hᵀ)·P·(I − k·hᵀ)ᵀ + r·k·kᵀ,   k = P·h / (hᵀ·P·h + r),
/// written out as two rank-one corrections per column:
///     P_ij ← P_ij − k_i·(Ph)_j − (APh)_i·k_j + r·k_i·k_j,   APh = (I − k·hᵀ)·P·h,
/// about 250 flops per row instead of two dense 9×9 products; P is re-symmetrised at the end.
template <int M>
RowsOutcome gateRows(const Mat9& P, int c, const Eigen::Matrix<double, M, 3>& Hc,
                     const Eigen::Matrix<double, M, 1>& y, const Eigen::Matrix<double, M, 1>& r,
                     double gate) {
  using MatM = Eigen::Matrix<double, M, M>;
  const Mat3 Pcc = P.block<3, 3>(c, c);
  MatM S = Hc.lazyProduct(Pcc).eval().lazyProduct(Hc.transpose());
  S.diagonal() += r;
  const Eigen::LLT<MatM> llt(S);
  if (llt.info() != Eigen::Success || !std::isfinite(S.sum())) return RowsOutcome::numerical;
  const double nis = y.dot(llt.solve(y));
  return nis <= gate ? RowsOutcome::applied : RowsOutcome::gate;
}

/// Applies the first n (<= M) rows; see above. Returns numerical when a scalar innovation
/// variance is not positive (P is then partly updated: callers pass a copy).
template <int M>
RowsOutcome applyRows(Mat9& P, Vec9& dx, int c, const Eigen::Matrix<double, M, 3>& Hc,
                      const Eigen::Matrix<double, M, 1>& y, const Eigen::Matrix<double, M, 1>& r,
                      int n) {
  Vec9 d = dx;
  for (int m = 0; m < n; ++m) {
    const Vec3 h = Hc.row(m).transpose();
    const Vec9 Ph = P.middleCols<3>(c).lazyProduct(h);
    const double hph = h.dot(Ph.segment<3>(c));
    const double sm = hph + r[m];
    if (!(sm > 0.0) || !std::isfinite(sm)) return RowsOutcome::numerical;
    const Vec9 k = Ph / sm;
    const double innov = y[m] - h.dot(d.segment<3>(c));
    d += k * innov;
    const Vec9 APh = Ph - k * hph;
    // Column by column (vectorised): P_·j ← P_·j − k·((Ph)_j − r·k_j) − APh·k_j.
    for (int j = 0; j < 9; ++j) {
      P.col(j) -= k * (Ph[j] - r[m] * k[j]) + APh * k[j];
    }
  }
  P = 0.5 * (P + P.transpose()).eval();
  dx = d;
  return RowsOutcome::applied;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
namespace gyro {

Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

Quat expQuat(const Vec3& theta_rad) {
  const double a = theta_rad.norm();
  if (a < 1e-8) {
    // Series: cos(a/2) ≈ 1 − a²/8, sin(a/2)/a ≈ 1/2 − a²/48.
    Quat q(1.0 - a * a / 8.0, 0.5 * theta_rad.x(), 0.5 * theta_rad.y(), 0.5 * theta_rad.z());
    q.normalize();
    return q;
  }
  const double s = std::sin(0.5 * a) / a;
  return Quat(std::cos(0.5 * a), s * theta_rad.x(), s * theta_rad.y(), s * theta_rad.z());
}

Vec3 logQuat(const Quat& q_in) {
  Quat q = q_in;
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Vec3 v = q.vec();
  const double n = v.norm();
  if (n < 1e-12) return 2.0 * v / q.w();
  return (2.0 * std::atan2(n, q.w()) / n) * v;
}

Mat3 rightJacobian(const Vec3& phi) {
  const double a = phi.norm();
  const Mat3 K = skew(phi);
  if (a < 1e-5) return Mat3::Identity() - 0.5 * K + (1.0 / 6.0) * K * K;
  const double a2 = a * a;
  return Mat3::Identity() - ((1.0 - std::cos(a)) / a2) * K + ((a - std::sin(a)) / (a2 * a)) * K * K;
}

Vec3 bodyRate(const Vec3& gyro_dps, const Vec3& bias_dps, const Vec3& scale, Mat3* d_bias,
              Mat3* d_scale) {
  const Vec3 inv_s = scale.cwiseInverse();
  const Vec3 u = gyro_dps - bias_dps;
  if (d_bias != nullptr) *d_bias = (-kDegToRad * inv_s).asDiagonal();
  if (d_scale != nullptr) *d_scale = (-kDegToRad * u.cwiseProduct(inv_s.cwiseAbs2())).asDiagonal();
  return kDegToRad * u.cwiseProduct(inv_s);
}

Vec3 bodyDirection(const Quat& q_wb, const Vec3& u_w, Mat3* d_theta) {
  // h = R_wbᵀ·u_w; with R_wb = R̂·Exp(δθ): h(δθ) ≈ (I − [δθ]×)·ĥ = ĥ + [ĥ]×·δθ.
  const Vec3 h = q_wb.conjugate() * u_w;
  if (d_theta != nullptr) *d_theta = skew(h);
  return h;
}

Quat propagate(const Quat& q_wb, const Vec3& gyro_dps, const Vec3& bias_dps, const Vec3& scale,
               double dt_s, Mat3* phi, Mat3* f_bias, Mat3* f_scale) {
  Mat3 d_b, d_s;
  const bool want_f = f_bias != nullptr || f_scale != nullptr;
  const Vec3 w = bodyRate(gyro_dps, bias_dps, scale, want_f ? &d_b : nullptr,
                          want_f ? &d_s : nullptr);
  const Vec3 step = w * dt_s;
  const double a = step.norm();
  Quat dq;
  double c1 = 0.5, c2 = 1.0 / 6.0;  // J_r = I − c1·[φ]× + c2·[φ]×²
  if (a < 1e-5) {
    dq = expQuat(step);
    c1 = 0.5 - a * a / 24.0;
    c2 = 1.0 / 6.0 - a * a / 120.0;
  } else {
    // One sincos of a/2 gives Exp and J_r: sin a = 2·s·c, 1 − cos a = 2·s².
    const double sh = std::sin(0.5 * a), ch = std::cos(0.5 * a);
    const Vec3 v = (sh / a) * step;
    dq = Quat(ch, v.x(), v.y(), v.z());
    c1 = 2.0 * sh * sh / (a * a);
    c2 = (a - 2.0 * sh * ch) / (a * a * a);
  }
  if (phi != nullptr) *phi = dq.toRotationMatrix().transpose();  // Exp(−φ)
  if (want_f) {
    const Mat3 K = skew(step);
    const Mat3 jr_dt = (Mat3::Identity() - c1 * K + c2 * (K * K)) * dt_s;
    // d_b and d_s are diagonal: scale the columns.
    if (f_bias != nullptr) *f_bias = jr_dt * d_b.diagonal().asDiagonal();
    if (f_scale != nullptr) *f_scale = jr_dt * d_s.diagonal().asDiagonal();
  }
  return (q_wb * dq).normalized();
}

}  // namespace gyro

// ---------------------------------------------------------------------------------------------

const char* name(GyroUpdateStatus s) {
  switch (s) {
    case GyroUpdateStatus::applied: return "applied";
    case GyroUpdateStatus::absent: return "absent";
    case GyroUpdateStatus::not_initialised: return "not_initialised";
    case GyroUpdateStatus::rejected_nonfinite: return "rejected_nonfinite";
    case GyroUpdateStatus::rejected_dt: return "rejected_dt";
    case GyroUpdateStatus::rejected_norm: return "rejected_norm";
    case GyroUpdateStatus::rejected_gate: return "rejected_gate";
    case GyroUpdateStatus::rejected_numerical: return "rejected_numerical";
  }
  return "?";
}

std::optional<std::string> GyroFilterOptions::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!positive(gyro_noise_dps)) return fmt("gyro_noise_dps must be > 0 [deg/s], got", gyro_noise_dps);
  if (!nonneg(bias_walk_dps_per_sqrt_s)) return fmt("bias_walk_dps_per_sqrt_s must be >= 0, got", bias_walk_dps_per_sqrt_s);
  if (!nonneg(scale_walk_per_sqrt_s)) return fmt("scale_walk_per_sqrt_s must be >= 0, got", scale_walk_per_sqrt_s);
  if (!positive(initial_bias_std_dps)) return fmt("initial_bias_std_dps must be > 0 [deg/s], got", initial_bias_std_dps);
  if (!positive(initial_scale_std)) return fmt("initial_scale_std must be > 0, got", initial_scale_std);
  if (!positive(initial_attitude_std_rad)) return fmt("initial_attitude_std_rad must be > 0 [rad], got", initial_attitude_std_rad);
  if (!positive(accel_direction_std_rad)) return fmt("accel_direction_std_rad must be > 0 [rad], got", accel_direction_std_rad);
  if (!positive(mag_direction_std_rad)) return fmt("mag_direction_std_rad must be > 0 [rad], got", mag_direction_std_rad);
  if (!(positive(accel_norm_tolerance) && accel_norm_tolerance < 1)) return fmt("accel_norm_tolerance must be in (0, 1), got", accel_norm_tolerance);
  if (!(positive(mag_norm_tolerance) && mag_norm_tolerance < 1)) return fmt("mag_norm_tolerance must be in (0, 1), got", mag_norm_tolerance);
  if (!positive(direction_gate_chi2)) return fmt("direction_gate_chi2 must be > 0, got", direction_gate_chi2);
  if (!positive(bias_gate_chi2)) return fmt("bias_gate_chi2 must be > 0, got", bias_gate_chi2);
  if (!positive(max_dt_s)) return fmt("max_dt_s must be > 0 [s], got", max_dt_s);
  if (reset_after_rejections < 1) return fmt("reset_after_rejections must be >= 1, got", reset_after_rejections);
  if (auto why = stillness.validate()) return "stillness: " + *why;
  return std::nullopt;
}

Result<GyroFilter, std::string> GyroFilter::create(const GyroFilterOptions& options,
                                                   const EllipsoidCalibration& accel_cal,
                                                   const EllipsoidCalibration& mag_cal) {
  if (auto why = options.validate()) return Unexpected{*why};
  if (!(accel_cal.radius > 0) || !(mag_cal.radius > 0) || !accel_cal.A.allFinite() ||
      !mag_cal.A.allFinite() || !accel_cal.b.allFinite() || !mag_cal.b.allFinite()) {
    return Unexpected{std::string("calibrations must be finite with radius > 0")};
  }
  auto det = StillnessDetector::create(options.stillness);
  if (!det) return Unexpected{det.error()};
  return GyroFilter(options, std::move(det).value(), accel_cal, mag_cal);
}

GyroFilter::GyroFilter(const GyroFilterOptions& options, StillnessDetector detector,
                       const EllipsoidCalibration& accel_cal, const EllipsoidCalibration& mag_cal)
    : options_(options), detector_(std::move(detector)), accel_cal_(accel_cal), mag_cal_(mag_cal) {}

Vec3 GyroFilter::fieldWorld() const {
  const double c = dip_n_ > 0 ? std::clamp(dip_sum_ / static_cast<double>(dip_n_), -1.0, 1.0) : 0.0;
  return {std::sqrt(std::max(0.0, 1.0 - c * c)), 0.0, c};
}

Quat GyroFilter::triad(const Vec3& a_dir, const std::optional<Vec3>& m_dir) {
  // TRIAD: the world axes seen in the body are x = horizontal field, y = z × x, z = up.
  Vec3 x_b;
  if (m_dir && (*m_dir - m_dir->dot(a_dir) * a_dir).norm() > 1e-3) {
    x_b = (*m_dir - m_dir->dot(a_dir) * a_dir).normalized();
  } else {
    const Vec3 e = std::abs(a_dir.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    x_b = (e - e.dot(a_dir) * a_dir).normalized();
  }
  Mat3 R_bw;  // columns: world axes in the body
  R_bw.col(0) = x_b;
  R_bw.col(1) = a_dir.cross(x_b);
  R_bw.col(2) = a_dir;
  return Quat(Mat3(R_bw.transpose())).normalized();
}

void GyroFilter::initialise(const Vec3& a_dir, const std::optional<Vec3>& m_dir) {
  q_wb_ = triad(a_dir, m_dir);
  if (m_dir) {
    dip_sum_ = m_dir->dot(a_dir);
    dip_n_ = 1;
  }
  P_.setZero();
  P_.topLeftCorner<3, 3>().diagonal().setConstant(
      options_.initial_attitude_std_rad * options_.initial_attitude_std_rad);
  P_.block<3, 3>(3, 3).diagonal().setConstant(options_.initial_bias_std_dps *
                                              options_.initial_bias_std_dps);
  P_.bottomRightCorner<3, 3>().diagonal().setConstant(options_.initial_scale_std *
                                                      options_.initial_scale_std);
  initialised_ = true;
}

void GyroFilter::resetAttitude(const Vec3& a_dir, const std::optional<Vec3>& m_dir) {
  // The attitude is lost (every gravity direction rejected for a while): start it again from the
  // current pair; bias and scale and their covariance are kept, their correlation with the
  // attitude dropped.
  q_wb_ = triad(a_dir, m_dir);
  P_.topRows<3>().setZero();
  P_.leftCols<3>().setZero();
  P_.topLeftCorner<3, 3>().diagonal().setConstant(
      options_.initial_attitude_std_rad * options_.initial_attitude_std_rad);
  accel_gated_run_ = 0;
  ++counters_.attitude_resets;
}

GyroUpdateStatus GyroFilter::predict(const Sample& s, bool zero_rate) {
  if (!have_time_) {
    have_time_ = true;
    last_t_ns_ = s.t_ns;
    return initialised_ ? GyroUpdateStatus::absent : GyroUpdateStatus::not_initialised;
  }
  const double dt = static_cast<double>(s.t_ns - last_t_ns_) * 1e-9;
  if (!(dt > 0.0)) {
    ++counters_.rejected_dt;
    return GyroUpdateStatus::rejected_dt;
  }
  last_t_ns_ = s.t_ns;
  if (dt > options_.max_dt_s) {
    // A gap: re-anchor the clock only (the attitude stays; accel/mag updates pull it back).
    ++counters_.rejected_dt;
    return GyroUpdateStatus::rejected_dt;
  }
  if (!initialised_) return GyroUpdateStatus::not_initialised;

  const double qa = std::pow(kDegToRad * options_.gyro_noise_dps * dt, 2);
  if (zero_rate) {
    // ω = 0 is known: F = I; only the random walks (and a floor on the attitude) grow.
    P_.topLeftCorner<3, 3>().diagonal().array() += qa;
  } else {
    Mat3 phi, f_b, f_s;
    q_wb_ = gyro::propagate(q_wb_, s.gyro_dps, bias_dps_, scale_, dt, &phi, &f_b, &f_s);
    // Only the attitude rows of F differ from I: T = F_θ·P (3×9), then P_θθ = T·F_θᵀ.
    Mat39 T = phi.lazyProduct(P_.topRows<3>());
    T.noalias() += f_b.lazyProduct(P_.middleRows<3>(3));
    T.noalias() += f_s.lazyProduct(P_.bottomRows<3>(3));
    Mat3 ptt = T.leftCols<3>().lazyProduct(phi.transpose());
    ptt.noalias() += T.middleCols<3>(3).lazyProduct(f_b.transpose());
    ptt.noalias() += T.rightCols<3>().lazyProduct(f_s.transpose());
    P_.topLeftCorner<3, 3>() = 0.5 * (ptt + ptt.transpose());
    P_.topRightCorner<3, 6>() = T.rightCols<6>();
    P_.bottomLeftCorner<6, 3>() = T.rightCols<6>().transpose();
    // Q_θ = (k·σ_g·Δt)²·diag(1/ŝ²) (J_r ≈ I in the noise term).
    P_.topLeftCorner<3, 3>().diagonal() += qa * scale_.cwiseInverse().cwiseAbs2();
  }
  P_.block<3, 3>(3, 3).diagonal().array() += std::pow(options_.bias_walk_dps_per_sqrt_s, 2) * dt;
  P_.bottomRightCorner<3, 3>().diagonal().array() += std::pow(options_.scale_walk_per_sqrt_s, 2) * dt;
  ++counters_.predictions;
  return GyroUpdateStatus::applied;
}

GyroFilter::DirectionRows GyroFilter::directionRows(const Vec3& z, const Vec3& u_w,
                                                    double sigma) const {
  Mat3 Ht;
  const Vec3 h = gyro::bodyDirection(q_wb_, u_w, &Ht);
  // Only the two components of z − h in the tangent plane of h carry information (both are unit
  // vectors); project value and Jacobian on an orthonormal tangent basis (e1, e2).
  const Vec3 a = std::abs(h.x()) < 0.6 ? Vec3::UnitX()
                                       : (std::abs(h.y()) < 0.6 ? Vec3::UnitY() : Vec3::UnitZ());
  const Vec3 e1 = h.cross(a).normalized();
  const Vec3 e2 = h.cross(e1);
  DirectionRows d;
  d.H.row(0) = e1.transpose() * Ht;
  d.H.row(1) = e2.transpose() * Ht;
  d.y = Eigen::Vector2d(e1.dot(z - h), e2.dot(z - h));
  d.r = Eigen::Vector2d::Constant(sigma * sigma);
  return d;
}

void GyroFilter::updateDirections(const std::optional<Vec3>& z_a, const std::optional<Vec3>& z_m,
                                  GyroStepReport& report) {
  // Each direction is gated on its own against the prior; the accepted rows (2 or 4) are then
  // applied in one sequence and one correction.
  Eigen::Matrix<double, 4, 3> H;
  Eigen::Vector4d y, r;
  int n = 0;
  auto add = [&](const DirectionRows& d, GyroUpdateStatus& status) {
    const RowsOutcome g = gateRows<2>(P_, 0, d.H, d.y, d.r, options_.direction_gate_chi2);
    if (g == RowsOutcome::gate) {
      status = GyroUpdateStatus::rejected_gate;
    } else if (g == RowsOutcome::numerical) {
      status = GyroUpdateStatus::rejected_numerical;
      ++counters_.rejected_numerical;
    } else {
      H.middleRows<2>(n) = d.H;
      y.segment<2>(n) = d.y;
      r.segment<2>(n) = d.r;
      n += 2;
      status = GyroUpdateStatus::applied;
    }
  };
  if (z_a) add(directionRows(*z_a, Vec3::UnitZ(), options_.accel_direction_std_rad), report.accel);
  if (z_m) add(directionRows(*z_m, fieldWorld(), options_.mag_direction_std_rad), report.mag);
  if (n == 0) return;
  Mat9 Pn = P_;
  Vec9 dx = Vec9::Zero();
  GyroUpdateStatus out = GyroUpdateStatus::applied;
  if (applyRows<4>(Pn, dx, 0, H, y, r, n) != RowsOutcome::applied) {
    ++counters_.rejected_numerical;
    out = GyroUpdateStatus::rejected_numerical;
  } else {
    out = commitCorrection(Pn, dx);
  }
  if (out != GyroUpdateStatus::applied) {
    if (report.accel == GyroUpdateStatus::applied) report.accel = out;
    if (report.mag == GyroUpdateStatus::applied) report.mag = out;
  }
}

GyroUpdateStatus GyroFilter::updateBias(const Vec3& z, const Vec3& r_var, bool dry_run) {
  const Vec3 y = z - bias_dps_;
  const Mat3 H = Mat3::Identity();
  const RowsOutcome g = gateRows<3>(P_, 3, H, y, r_var, options_.bias_gate_chi2);
  if (g == RowsOutcome::gate) return GyroUpdateStatus::rejected_gate;
  if (g == RowsOutcome::numerical) {
    if (!dry_run) ++counters_.rejected_numerical;
    return GyroUpdateStatus::rejected_numerical;
  }
  if (dry_run) return GyroUpdateStatus::applied;
  Mat9 Pn = P_;
  Vec9 dx = Vec9::Zero();
  if (applyRows<3>(Pn, dx, 3, H, y, r_var, 3) != RowsOutcome::applied) {
    ++counters_.rejected_numerical;
    return GyroUpdateStatus::rejected_numerical;
  }
  return commitCorrection(Pn, dx);
}

GyroUpdateStatus GyroFilter::commitCorrection(Mat9& Pn, const Vec9& dx) {
  if (!diagonalPositive(Pn) || !std::isfinite(dx.sum())) {
    ++counters_.rejected_numerical;
    return GyroUpdateStatus::rejected_numerical;
  }
  if ((++updates_since_flush_ & 255U) == 0) flushTiny(Pn);
  const Vec3 dtheta = dx.head<3>();
  q_wb_ = (q_wb_ * gyro::expQuat(dtheta)).normalized();
  bias_dps_ += dx.segment<3>(3);
  scale_ += dx.tail<3>();
  // Reset of the error to the new nominal: δθ⁺ = G·δθ, G = I − ½[δθ]×.
  // G·v = v − ½·δθ × v: T = G·P_θ· column by column, then P_θθ = T_θθ·Gᵀ row by row.
  const Vec3 half = 0.5 * dtheta;
  Eigen::Matrix<double, 3, 9> T;
  for (int j = 0; j < 9; ++j) {
    const Vec3 v = Pn.block<3, 1>(0, j);
    T.col(j) = v - half.cross(v);
  }
  Mat3 ptt;
  for (int i = 0; i < 3; ++i) {
    const Vec3 v = T.block<1, 3>(i, 0).transpose();
    ptt.row(i) = (v - half.cross(v)).transpose();
  }
  Pn.topLeftCorner<3, 3>() = 0.5 * (ptt + ptt.transpose());
  Pn.topRightCorner<3, 6>() = T.rightCols<6>();
  Pn.bottomLeftCorner<6, 3>() = T.rightCols<6>().transpose();
  P_ = Pn;
  return GyroUpdateStatus::applied;
}

GyroStepReport GyroFilter::update(const Sample& s) {
  GyroStepReport r;
  ++counters_.samples;
  const bool has_gyro = s.has(Channel::gyro);
  const bool has_accel = s.has(Channel::accel);
  const bool has_mag = s.has(Channel::mag) && options_.use_mag;
  if ((has_gyro && !s.gyro_dps.allFinite()) || (s.has(Channel::accel) && !s.accel_g.allFinite()) ||
      (s.has(Channel::mag) && !s.mag_uT.allFinite()) ||
      (s.has(Channel::temp) && !std::isfinite(s.temp_c))) {
    ++counters_.rejected_nonfinite;
    r.predict = r.accel = r.mag = r.stillness = GyroUpdateStatus::rejected_nonfinite;
    r.detector = StillnessStatus::rejected_nonfinite;
    return r;
  }

  // 1. Stillness: a new commit gives a pseudo-measurement; later still samples a zero-rate update.
  bool zero_rate = false;
  bool new_commit = false;
  if (options_.use_stillness) {
    r.detector = detector_.update(s);
    if (initialised_ && has_gyro && detector_.isCommitted() && detector_.bias()) {
      const StillBias& sb = *detector_.bias();
      if (detector_.counters().commits != still_period_seen_) {
        new_commit = true;
        zero_rate = true;
      } else {
        const double floor = options_.gyro_noise_dps / 4.0;
        const Vec3 var = sb.std_dps.cwiseMax(floor).cwiseAbs2();
        if (updateBias(s.gyro_dps, var, /*dry_run=*/true) == GyroUpdateStatus::applied) {
          zero_rate = true;
        } else {
          ++counters_.zero_rate_rejected_gate;
          r.stillness = GyroUpdateStatus::rejected_gate;
        }
      }
    }
  }

  // 2. Prediction.
  if (has_gyro) r.predict = predict(s, zero_rate);

  if (zero_rate && r.predict == GyroUpdateStatus::applied) {
    const StillBias& sb = *detector_.bias();
    if (new_commit) {
      const double floor = options_.gyro_noise_dps / (4.0 * std::sqrt(static_cast<double>(sb.samples)));
      r.stillness = updateBias(sb.bias_dps, sb.stderr_dps.cwiseMax(floor).cwiseAbs2());
      still_period_seen_ = detector_.counters().commits;
      if (r.stillness == GyroUpdateStatus::applied) ++counters_.still_bias_applied;
    } else {
      const double floor = options_.gyro_noise_dps / 4.0;
      r.stillness = updateBias(s.gyro_dps, sb.std_dps.cwiseMax(floor).cwiseAbs2());
      if (r.stillness == GyroUpdateStatus::applied) ++counters_.zero_rate_applied;
      if (r.stillness == GyroUpdateStatus::rejected_gate) ++counters_.zero_rate_rejected_gate;
    }
  }

  // 3. Accelerometer: gravity direction when |a| ≈ radius.
  std::optional<Vec3> a_corr;
  if (has_accel) {
    const Vec3 c = accel_cal_.correct(s.accel_g);
    const double n = c.norm();
    if (std::abs(n / accel_cal_.radius - 1.0) > options_.accel_norm_tolerance) {
      r.accel = GyroUpdateStatus::rejected_norm;
      ++counters_.accel_rejected_norm;
    } else {
      a_corr = c;
    }
  }
  std::optional<Vec3> m_corr;
  if (has_mag) {
    const Vec3 c = mag_cal_.correct(s.mag_uT);
    if (std::abs(c.norm() / mag_cal_.radius - 1.0) > options_.mag_norm_tolerance) {
      r.mag = GyroUpdateStatus::rejected_norm;
      ++counters_.mag_rejected_norm;
    } else {
      m_corr = c;
    }
  }
  if (!initialised_) {
    if (a_corr) {
      initialise(a_corr->normalized(),
                 m_corr ? std::optional<Vec3>(m_corr->normalized()) : std::nullopt);
      r.accel = GyroUpdateStatus::applied;
      if (m_corr) r.mag = GyroUpdateStatus::applied;
    } else {
      if (r.accel == GyroUpdateStatus::absent) r.accel = GyroUpdateStatus::not_initialised;
      if (r.mag == GyroUpdateStatus::absent && has_mag) r.mag = GyroUpdateStatus::not_initialised;
    }
    return r;
  }
  updateDirections(a_corr ? std::optional<Vec3>(a_corr->normalized()) : std::nullopt,
                   m_corr ? std::optional<Vec3>(m_corr->normalized()) : std::nullopt, r);
  if (a_corr) {
    if (r.accel == GyroUpdateStatus::applied) {
      ++counters_.accel_applied;
      accel_gated_run_ = 0;
    }
    if (r.accel == GyroUpdateStatus::rejected_gate) {
      ++counters_.accel_rejected_gate;
      if (++accel_gated_run_ >= options_.reset_after_rejections) {
        resetAttitude(a_corr->normalized(),
                      m_corr ? std::optional<Vec3>(m_corr->normalized()) : std::nullopt);
      }
    }
  }
  // The dip is learnt from pairs that both pass every check.
  if (m_corr) {
    if (r.mag == GyroUpdateStatus::applied) {
      ++counters_.mag_applied;
      if (r.accel == GyroUpdateStatus::applied) {
        dip_sum_ += a_corr->dot(*m_corr) / (accel_cal_.radius * mag_cal_.radius);
        ++dip_n_;
      }
    }
    if (r.mag == GyroUpdateStatus::rejected_gate) ++counters_.mag_rejected_gate;
  }
  return r;
}

GyroEstimate GyroFilter::estimate() const {
  GyroEstimate e;
  e.initialised = initialised_;
  e.bias_dps = bias_dps_;
  e.scale = scale_;
  e.q_wb = q_wb_;
  e.attitude_std_rad = P_.topLeftCorner<3, 3>().diagonal().cwiseMax(0.0).cwiseSqrt();
  e.bias_std_dps = P_.block<3, 3>(3, 3).diagonal().cwiseMax(0.0).cwiseSqrt();
  e.scale_std = P_.bottomRightCorner<3, 3>().diagonal().cwiseMax(0.0).cwiseSqrt();
  e.field_cos_dip = fieldWorld().z();
  return e;
}

bool GyroFilter::covarianceIsPositiveDefinite() const {
  if (!P_.allFinite()) return false;
  const double scale = P_.cwiseAbs().maxCoeff();
  if ((P_ - P_.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale) return false;
  const Eigen::LLT<Mat9> llt(P_);
  return llt.info() == Eigen::Success;
}

}  // namespace imucal
