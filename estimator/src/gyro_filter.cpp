// Error-state Kalman filter of attitude, gyro bias, gyro scale and the accel/mag frame
// misalignments: see gyro_filter.hpp for the model, the equations and the numerics.
#include <imucal/estimator/gyro_filter.hpp>
#include <imucal/estimator/ellipsoid_mle.hpp>
#include <imucal/estimator/units.hpp>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "matrix_checks.hpp"

namespace imucal {

namespace {

constexpr int N = kGyroStates;
constexpr int kTheta = 0, kBias = 3, kScale = 6, kAlphaA = 9, kAlphaM = 12, kDip = 15;
constexpr int kCalA = 0, kCalM = 9;  // columns of the accel / mag calibration errors in P_xc
using CrossCov = GyroCrossCovariance;

using detail::symmetricPositiveDefinite;  // symmetric to 1e−12 relative, Cholesky succeeds

std::string fmt(const char* what, double v) {
  std::ostringstream os;
  os << what << " = " << v;
  return os.str();
}

/// Correlations that only decay (e.g. attitude–scale during stillness, where the scale is
/// unobservable, shrink by a constant factor per update) would reach subnormal numbers, whose
/// arithmetic is about 100× slower; off-diagonal entries below 1e−200, far below any meaningful
/// covariance in these units, are set to zero (symmetrically). Run every 256 corrections: a
/// correlation needs thousands of updates to decay from 1e−200 to the subnormal range.
void flushTiny(GyroCovariance& P) {
  for (int j = 0; j < N; ++j) {
    for (int i = j + 1; i < N; ++i) {
      if (std::abs(P(i, j)) < 1e-200) {
        P(i, j) = 0.0;
        P(j, i) = 0.0;
      }
    }
  }
}

/// Positive diagonal and every entry finite (a NaN or infinity anywhere makes the sum non-finite).
bool diagonalPositive(const GyroCovariance& P) {
  const double sum = P.sum();
  bool positive = true;
  for (int i = 0; i < N; ++i) positive = positive && P(i, i) > 0.0;
  return positive && std::isfinite(sum);
}

enum class RowsOutcome { applied, gate, numerical };

/// M scalar measurements y_i = h_iᵀ·δx + v_i, v_i ~ N(0, r_i) independent (all rows linearised
/// at the same nominal state). PH = P·Hᵀ is given (N×M). The joint gate yᵀS⁻¹y <= gate with
/// S = H·P·Hᵀ + diag(r) factorised by Cholesky.
template <int M>
RowsOutcome gateRows(const Eigen::Matrix<double, N, M>& PH, const Eigen::Matrix<double, M, N>& H,
                     const Eigen::Matrix<double, M, 1>& y, const Eigen::Matrix<double, M, 1>& r,
                     double gate) {
  using MatM = Eigen::Matrix<double, M, M>;
  MatM S = H * PH;
  S.diagonal() += r;
  const Eigen::LLT<MatM> llt(S);
  if (llt.info() != Eigen::Success || !std::isfinite(S.sum())) return RowsOutcome::numerical;
  const double nis = y.dot(llt.solve(y));
  return nis <= gate ? RowsOutcome::applied : RowsOutcome::gate;
}

/// A measurement row h that is zero except for h1 in columns c1..c1+2, when c2 >= 0 h2 in
/// columns c2..c2+2, hdip in column kDip; and, when cb >= 0, hc on the consider parameters
/// cb..cb+8.
struct SparseRow {
  int c1 = 0;
  Vec3 h1 = Vec3::Zero();
  int c2 = -1;
  Vec3 h2 = Vec3::Zero();
  int cb = -1;
  Row9 hc = Row9::Zero();
  double hdip = 0.0;
};

/// One scalar row applied to (P, P_xc, d), the consider parameters' covariance C (blocks at 0 and
/// 9) fixed: PHx = P·h + P_xc·h_c, PHc = P_xcᵀ·h + C·h_c, σ² = hᵀ·PHx + h_cᵀ·PHc + r,
/// k = PHx/σ², d += k·(y − hᵀd), P ← P − σ²·kkᵀ (the Joseph form with this optimal gain, see the
/// header), P_xc ← P_xc − k·PHcᵀ. Pxc may be null (no consider parameters). Returns false when σ²
/// is not positive (P is then partly updated: callers pass a copy).
bool applyRow(GyroCovariance& P, CrossCov* Pxc, const Mat9* C, GyroStateVec& d,
              const SparseRow& row, double y, double r) {
  GyroStateVec Ph = P.middleCols<3>(row.c1).lazyProduct(row.h1);
  double hd = row.h1.dot(d.segment<3>(row.c1));
  if (row.c2 >= 0) {
    Ph.noalias() += P.middleCols<3>(row.c2).lazyProduct(row.h2);
    hd += row.h2.dot(d.segment<3>(row.c2));
  }
  if (row.hdip != 0.0) {
    Ph += row.hdip * P.col(kDip);
    hd += row.hdip * d(kDip);
  }
  Vec18 PHc;
  if (Pxc != nullptr) {
    PHc.noalias() = Pxc->middleRows<3>(row.c1).transpose() * row.h1;
    if (row.c2 >= 0) PHc.noalias() += Pxc->middleRows<3>(row.c2).transpose() * row.h2;
    if (row.hdip != 0.0) PHc += row.hdip * Pxc->row(kDip).transpose();
    if (row.cb >= 0) {
      Ph.noalias() += Pxc->middleCols<9>(row.cb) * row.hc.transpose();
      PHc.segment<9>(row.cb).noalias() += C[row.cb / 9] * row.hc.transpose();
    }
  }
  // σ² = hᵀ·PHx + h_cᵀ·PHc_cb + r.
  double hph = row.h1.dot(Ph.segment<3>(row.c1));
  if (row.c2 >= 0) hph += row.h2.dot(Ph.segment<3>(row.c2));
  hph += row.hdip * Ph(kDip);
  if (Pxc != nullptr && row.cb >= 0) hph += row.hc.dot(PHc.segment<9>(row.cb));
  const double s2 = hph + r;
  if (!(s2 > 0.0) || !std::isfinite(s2)) return false;
  const GyroStateVec k = Ph / s2;
  d += k * (y - hd);
  P.noalias() -= k.lazyProduct(Ph.transpose());
  if (Pxc != nullptr) Pxc->noalias() -= k.lazyProduct(PHc.transpose());
  return true;
}

/// J(ẑ) of the header comment: ∂ẑ/∂ε for ε the error of θ = (b, T) (packEllipsoid order), ẑ the
/// corrected unit direction.
Eigen::Matrix<double, 3, 9> calibrationJacobian(const Mat3& T, const Mat3& Tinv, const Vec3& z) {
  Eigen::Matrix<double, 3, 9> J;
  J.leftCols<3>() = -T;
  const Vec3 w = Tinv * z;  // m − b (to first order, |T·(m − b)| = 1)
  // δT·w for the symmetric basis (xx, xy, xz, yy, yz, zz).
  J.col(3) = Vec3(w.x(), 0.0, 0.0);
  J.col(4) = Vec3(w.y(), w.x(), 0.0);
  J.col(5) = Vec3(w.z(), 0.0, w.x());
  J.col(6) = Vec3(0.0, w.y(), 0.0);
  J.col(7) = Vec3(0.0, w.z(), w.y());
  J.col(8) = Vec3(0.0, 0.0, w.z());
  // (I − ẑẑᵀ)·J
  const Row9 zj = z.transpose() * J;
  J.noalias() -= z * zj;
  return J;
}

/// Tangent basis (e1, e2) at the unit vector h.
void tangentBasis(const Vec3& h, Vec3& e1, Vec3& e2) {
  const Vec3 a = std::abs(h.x()) < 0.6 ? Vec3::UnitX()
                                       : (std::abs(h.y()) < 0.6 ? Vec3::UnitY() : Vec3::UnitZ());
  e1 = h.cross(a).normalized();
  e2 = h.cross(e1);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
namespace gyro {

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
  if (d_theta != nullptr) *d_theta = so3::skew(h);
  return h;
}

Quat propagate(const Quat& q_wb, const Vec3& gyro_dps, const Vec3& bias_dps, const Vec3& scale,
               double dt_s, Mat3* phi, Mat3* f_bias, Mat3* f_scale) {
  Mat3 d_b, d_s;
  const bool want_f = f_bias != nullptr || f_scale != nullptr;
  const Vec3 w = bodyRate(gyro_dps, bias_dps, scale, want_f ? &d_b : nullptr,
                          want_f ? &d_s : nullptr);
  const Vec3 step = w * dt_s;
  Mat3 jr;
  const Quat dq = so3::exp(step, want_f ? &jr : nullptr);  // one sincos gives Exp and J_r
  if (phi != nullptr) *phi = dq.toRotationMatrix().transpose();  // Exp(−φ)
  if (want_f) {
    const Mat3 jr_dt = jr * dt_s;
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
    case GyroUpdateStatus::rejected_range: return "rejected_range";
    case GyroUpdateStatus::rejected_dt: return "rejected_dt";
    case GyroUpdateStatus::rejected_norm: return "rejected_norm";
    case GyroUpdateStatus::rejected_gate: return "rejected_gate";
    case GyroUpdateStatus::rejected_numerical: return "rejected_numerical";
    case GyroUpdateStatus::accumulated: return "accumulated";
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
  if (!positive(max_rate_dps)) return fmt("max_rate_dps must be > 0 [deg/s], got", max_rate_dps);
  if (!nonneg(accel_direction_floor_rad)) return fmt("accel_direction_floor_rad must be >= 0 [rad], got", accel_direction_floor_rad);
  if (!nonneg(mag_direction_floor_rad)) return fmt("mag_direction_floor_rad must be >= 0 [rad], got", mag_direction_floor_rad);
  if (!positive(initial_misalignment_std_rad)) return fmt("initial_misalignment_std_rad must be > 0 [rad], got", initial_misalignment_std_rad);
  if (!(positive(update_interval_s) && update_interval_s <= 10.0)) return fmt("update_interval_s must be in (0, 10] [s], got", update_interval_s);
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
    : options_(options), detector_(std::move(detector)), accel_cal_(accel_cal), mag_cal_(mag_cal) {
  setTransforms();
}

void GyroFilter::setTransforms() {
  const auto one = [](const EllipsoidCalibration& c, Mat3& T, Mat3& Tinv) {
    const Eigen::FullPivLU<Mat3> lu(c.A);
    if (!lu.isInvertible()) return;
    T = c.A / c.radius;
    Tinv = c.radius * lu.inverse();
  };
  one(accel_cal_, T_a_, Tinv_a_);
  one(mag_cal_, T_m_, Tinv_m_);
}

void GyroFilter::setCalibrationCovariance(int block, const Mat9& C_new, const Vec9& dtheta) {
  Mat9& C = C_[block / 9];
  const Mat9 sym = 0.5 * (C_new + C_new.transpose());
  const Eigen::LLT<Mat9> llt_new(sym);
  if (!sym.allFinite() || llt_new.info() != Eigen::Success) return;
  const Eigen::LLT<Mat9> llt_old(C);
  if (consider_ && C.trace() > 0.0 && llt_old.info() == Eigen::Success) {
    // The old calibration's error is ε_old = ε_new − Δθ̂ with Δθ̂ = θ̂_new − θ̂_old known; for
    // nested data the new (efficient) estimate is uncorrelated with Δθ̂, Cov(Δθ̂) = C_old − C_new.
    // With the regression B = P_xc·C_old⁻¹ of the state's error on ε_old, the known part
    // −B·Δθ̂ is removed: x̂ += B·Δθ̂, P −= B·(C_old − C_new)·Bᵀ, P_xc = B·C_new.
    const Eigen::Matrix<double, N, 9> B =
        llt_old.solve(P_xc_.middleCols<9>(block).transpose()).transpose();
    const Mat9 dC = C - sym;
    bool done = false;
    if (initialised_ && dtheta.allFinite()) {
      const Eigen::LLT<Mat9> llt_dc(dC);
      // Δθ̂ consistent with Cov(Δθ̂) (else a restart or a changed sensor, not refinement).
      const bool consistent =
          llt_dc.info() == Eigen::Success && dtheta.dot(llt_dc.solve(dtheta)) <= 27.88;
      if (consistent) {
        GyroCovariance Pn = P_ - B * dC * B.transpose();
        Pn = 0.5 * (Pn + Pn.transpose()).eval();
        const Eigen::LLT<GyroCovariance> llt_p(Pn);
        if (llt_p.info() == Eigen::Success) {
          CrossCov Pxcn = P_xc_;
          Pxcn.middleCols<9>(block) = B * sym;
          done = commitCorrection(Pn, Pxcn, B * dtheta) == GyroUpdateStatus::applied;
          if (done) startInterval();
        }
      }
    }
    if (!done) {
      // ε_new = M·ε_old, M = L_new·L_old⁻¹ (a congruence): P_xc ← P_xc·Mᵀ.
      const Eigen::Matrix<double, 9, N> Lo_inv_Pcx =
          llt_old.matrixL().solve(P_xc_.middleCols<9>(block).transpose());
      const Mat9 Ln = llt_new.matrixL();
      P_xc_.middleCols<9>(block) = (Ln * Lo_inv_Pcx).transpose();
    }
  } else {
    P_xc_.middleCols<9>(block).setZero();
  }
  C = sym;
  consider_ = true;
}

namespace {
/// The rotation vector of the rotation part of M ≈ I (first order of the polar decomposition).
Vec3 rotationPart(const Mat3& M) {
  return 0.5 * Vec3(M(2, 1) - M(1, 2), M(0, 2) - M(2, 0), M(1, 0) - M(0, 1));
}
bool usable(const EllipsoidCalibration& c) {
  return c.radius > 0 && c.A.allFinite() && c.b.allFinite() && std::isfinite(c.radius);
}
}  // namespace

void GyroFilter::setAccelCalibration(const EllipsoidCalibration& cal,
                                     std::optional<double> floor_rad,
                                     const std::optional<Mat9>& covariance) {
  setCalibration(accel_cal_, R_a_, options_.accel_direction_floor_rad, kCalA, cal, floor_rad, covariance);
}

void GyroFilter::setMagCalibration(const EllipsoidCalibration& cal,
                                   std::optional<double> floor_rad,
                                   const std::optional<Mat9>& covariance) {
  setCalibration(mag_cal_, R_m_, options_.mag_direction_floor_rad, kCalM, cal, floor_rad, covariance);
}

void GyroFilter::setCalibration(EllipsoidCalibration& current, Mat3& R, double& floor_option, int block,
                                const EllipsoidCalibration& cal, std::optional<double> floor_rad,
                                const std::optional<Mat9>& covariance) {
  // The open interval's directions were corrected with the old calibration: apply them first.
  if (covariance && initialised_ && iv_.steps > 0) {
    GyroStepReport unused;
    closeInterval(unused);
  }
  if (floor_rad && std::isfinite(*floor_rad) && *floor_rad >= 0) floor_option = *floor_rad;
  if (initialised_ && usable(cal) && usable(current)) {
    const Eigen::FullPivLU<Mat3> lu(current.A);
    if (lu.isInvertible()) {
      const Vec3 rho = rotationPart(cal.A * lu.inverse());
      if (rho.allFinite()) R = so3::exp(rho).toRotationMatrix() * R;
    }
  }
  if (usable(cal)) {
    const Vec9 dtheta = packEllipsoid(cal.A / cal.radius, cal.b) -
                        packEllipsoid(current.A / current.radius, current.b);
    current = cal;
    setTransforms();
    if (covariance) setCalibrationCovariance(block, *covariance, dtheta);
  }
}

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

void GyroFilter::startInterval() {
  const Mat3 R = q_wb_.toRotationMatrix();
  iv_ = Interval{};
  iv_.R0 = R;
  iv_.Rprev = R;
}

void GyroFilter::initialise(const Vec3& a_dir, const std::optional<Vec3>& m_dir) {
  q_wb_ = triad(a_dir, m_dir);
  if (m_dir) {
    dip_sum_ = m_dir->dot(a_dir);
    dip_n_ = 1;
  }
  P_.setZero();
  P_xc_.setZero();
  const auto setDiag = [this](int c, double sd) {
    P_.block<3, 3>(c, c).diagonal().setConstant(sd * sd);
  };
  setDiag(kTheta, options_.initial_attitude_std_rad);
  setDiag(kBias, options_.initial_bias_std_dps);
  setDiag(kScale, options_.initial_scale_std);
  setDiag(kAlphaA, options_.initial_misalignment_std_rad);
  setDiag(kAlphaM, options_.initial_misalignment_std_rad);
  P_(kDip, kDip) = options_.initial_dip_std * options_.initial_dip_std;
  inv_scale_ = scale_.cwiseInverse();
  initialised_ = true;
  startInterval();
}

void GyroFilter::resetAttitude(const Vec3& a_dir, const std::optional<Vec3>& m_dir) {
  // The attitude is lost (every gravity direction rejected for a while): start it again from the
  // current pair; the other states and their covariance are kept, their correlation with the
  // attitude dropped.
  q_wb_ = triad(a_dir, m_dir);
  P_.topRows<3>().setZero();
  P_.leftCols<3>().setZero();
  P_xc_.topRows<3>().setZero();
  P_.topLeftCorner<3, 3>().diagonal().setConstant(
      options_.initial_attitude_std_rad * options_.initial_attitude_std_rad);
  accel_gated_run_ = 0;
  ++counters_.attitude_resets;
  startInterval();
}

GyroUpdateStatus GyroFilter::predict(const Sample& s, bool zero_rate) {
  if (!have_time_) {
    have_time_ = true;
    last_t_ns_ = s.t_ns;
    return initialised_ ? GyroUpdateStatus::absent : GyroUpdateStatus::not_initialised;
  }
  // t − t_last without int64 overflow (the difference of two int64 fits a uint64 when positive).
  const double dt = s.t_ns > last_t_ns_
                        ? static_cast<double>(static_cast<std::uint64_t>(s.t_ns) -
                                              static_cast<std::uint64_t>(last_t_ns_)) * 1e-9
                        : 0.0;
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

  const double sq = kDegToRad * options_.gyro_noise_dps * dt;
  const double qa = sq * sq;
  if (zero_rate) {
    // ω = 0 is known: the step's transition is I; only a floor of attitude noise is added.
    iv_.Q.diagonal().array() += qa;
  } else {
    const Vec3 u = s.gyro_dps - bias_dps_;
    const Vec3 phi = (kDegToRad * dt) * u.cwiseProduct(inv_scale_);
    q_wb_ = q_wb_ * so3::expSeries(phi);
    q_wb_.coeffs() *= 0.5 * (3.0 - q_wb_.squaredNorm());  // first-order renormalisation
    const Mat3 R = q_wb_.toRotationMatrix();
    const Mat3 Rmid = 0.5 * (iv_.Rprev + R);
    iv_.M1 += dt * Rmid;
    for (int i = 0; i < 3; ++i) iv_.M2.col(i) += (dt * u[i]) * Rmid.col(i);
    iv_.q_moving += qa;
    iv_.Rprev = R;
  }
  iv_.dt_s += dt;
  ++iv_.steps;
  ++counters_.predictions;
  return GyroUpdateStatus::applied;
}

void GyroFilter::propagateCovariance() {
  if (iv_.steps == 0) return;
  // Into copies: a propagation whose result is not finite is refused (counted), P stays.
  GyroCovariance P = P_;
  CrossCov Pxc = P_xc_;
  const Mat3 RKt = iv_.Rprev.transpose();
  const Mat3 phi = RKt * iv_.R0;
  const Mat3 f_b = (RKt * iv_.M1) * (-kDegToRad * inv_scale_).asDiagonal();
  const Mat3 f_s = (RKt * iv_.M2) * (-kDegToRad * inv_scale_.cwiseAbs2()).asDiagonal();
  // Only the attitude rows of F differ from I: T = F_θ·P (3×N), then P_θθ = T·F_θᵀ.
  Eigen::Matrix<double, 3, N> T = phi * P.topRows<3>();
  T.noalias() += f_b * P.middleRows<3>(kBias);
  T.noalias() += f_s * P.middleRows<3>(kScale);
  Mat3 ptt = T.leftCols<3>() * phi.transpose();
  ptt.noalias() += T.middleCols<3>(kBias) * f_b.transpose();
  ptt.noalias() += T.middleCols<3>(kScale) * f_s.transpose();
  // Q_θ: the zero-rate floor (isotropic), and for the moving steps R_Kᵀ·(Σ qa·R_j·diag(1/ŝ²)·R_jᵀ)·R_K
  // bounded by its isotropic majorant qa·max(1/ŝ²)·I (rotation invariant; conservative by at most
  // the scale anisotropy, ~6 % of the variance for ±3 % scale errors).
  ptt.diagonal().array() += iv_.Q.diagonal().array() + iv_.q_moving * inv_scale_.cwiseAbs2().maxCoeff();
  P.topLeftCorner<3, 3>() = 0.5 * (ptt + ptt.transpose());
  P.topRightCorner<3, N - 3>() = T.rightCols<N - 3>();
  P.bottomLeftCorner<N - 3, 3>() = T.rightCols<N - 3>().transpose();
  if (consider_) {
    Eigen::Matrix<double, 3, 18> Tc = phi * Pxc.topRows<3>();
    Tc.noalias() += f_b * Pxc.middleRows<3>(kBias);
    Tc.noalias() += f_s * Pxc.middleRows<3>(kScale);
    Pxc.topRows<3>() = Tc;
  }
  const double wb = options_.bias_walk_dps_per_sqrt_s, ws = options_.scale_walk_per_sqrt_s;
  P.block<3, 3>(kBias, kBias).diagonal().array() += wb * wb * iv_.dt_s;
  P.block<3, 3>(kScale, kScale).diagonal().array() += ws * ws * iv_.dt_s;
  if (!diagonalPositive(P) || (consider_ && !Pxc.allFinite())) {
    ++counters_.rejected_numerical;
    return;
  }
  P_ = P;
  if (consider_) P_xc_ = Pxc;
}

void GyroFilter::closeInterval(GyroStepReport& report) {
  propagateCovariance();
  const Mat3 RKt = iv_.Rprev.transpose();

  // Rows of this interval, each gated as a group against the prior.
  constexpr int kMaxRows = 7;
  SparseRow H[kMaxRows];
  Eigen::Matrix<double, kMaxRows, 1> y, r;
  int n = 0;
  GyroUpdateStatus zero_rate = GyroUpdateStatus::absent;
  GyroUpdateStatus accel = GyroUpdateStatus::absent;
  GyroUpdateStatus mag = GyroUpdateStatus::absent;

  if (iv_.gyro_n > 0) {
    const double m = iv_.gyro_n;
    Eigen::Matrix<double, 3, N> Hb = Eigen::Matrix<double, 3, N>::Zero();
    Hb.middleCols<3>(kBias).setIdentity();
    const Vec3 yb = iv_.gyro_sum / m - bias_dps_;
    const Vec3 rb = iv_.gyro_var_sum / (m * m);
    const Eigen::Matrix<double, N, 3> PH = P_.middleCols<3>(kBias);
    const RowsOutcome g = gateRows<3>(PH, Hb, yb, rb, options_.bias_gate_chi2);
    if (g == RowsOutcome::applied) {
      for (int i = 0; i < 3; ++i) H[n + i] = SparseRow{kBias, Vec3::Unit(i), -1, Vec3::Zero()};
      y.segment<3>(n) = yb;
      r.segment<3>(n) = rb;
      n += 3;
      zero_rate = GyroUpdateStatus::applied;
    } else {
      zero_rate = g == RowsOutcome::gate ? GyroUpdateStatus::rejected_gate
                                         : GyroUpdateStatus::rejected_numerical;
      if (g == RowsOutcome::gate) counters_.zero_rate_rejected_gate += iv_.gyro_n;
      if (g == RowsOutcome::numerical) ++counters_.rejected_numerical;
    }
  }
  auto direction = [&](const Vec3& w_sum, int count, const Vec3& u_w, const Mat3& R_x, int c_alpha,
                       double sigma, double floor, int c_cal, GyroUpdateStatus& status) {
    if (count == 0) return;
    const Vec3 hb = RKt * u_w;                  // R̂_wbᵀ·u_w
    const Vec3 h = R_x * hb;                    // predicted calibrated direction
    const Vec3 z = (R_x * (RKt * w_sum)).normalized();
    Vec3 e1, e2;
    tangentBasis(h, e1, e2);
    const Mat3 Ht = R_x * so3::skew(hb);
    const Mat3 Ha = -so3::skew(h);
    Eigen::Matrix<double, 2, N> Hd = Eigen::Matrix<double, 2, N>::Zero();
    Hd.block<1, 3>(0, kTheta) = e1.transpose() * Ht;
    Hd.block<1, 3>(1, kTheta) = e2.transpose() * Ht;
    if (options_.estimate_misalignment) {
      Hd.block<1, 3>(0, c_alpha) = e1.transpose() * Ha;
      Hd.block<1, 3>(1, c_alpha) = e2.transpose() * Ha;
    }
    const bool is_mag = c_cal == kCalM;
    if (is_mag) {
      // u_m = (√(1 − c²), 0, c): ∂h/∂c = R_m·R̂_wbᵀ·(−c/√(1 − c²), 0, 1).
      const Vec3 dh = R_x * (RKt * Vec3(-u_w.z() / std::max(u_w.x(), 1e-3), 0.0, 1.0));
      Hd(0, kDip) = e1.dot(dh);
      Hd(1, kDip) = e2.dot(dh);
    }
    const Eigen::Vector2d yd(e1.dot(z - h), e2.dot(z - h));
    const Eigen::Vector2d rd = Eigen::Vector2d::Constant(sigma * sigma / count + floor * floor);
    Eigen::Matrix<double, N, 2> PH = P_.leftCols<3>() * Hd.leftCols<3>().transpose();
    if (options_.estimate_misalignment) {
      PH.noalias() += P_.middleCols<3>(c_alpha) * Hd.middleCols<3>(c_alpha).transpose();
    }
    if (is_mag) PH.noalias() += P_.col(kDip) * Hd.col(kDip).transpose();
    RowsOutcome g;
    Eigen::Matrix<double, 2, 9> Hc = Eigen::Matrix<double, 2, 9>::Zero();
    if (consider_) {
      // The calibration's error ε enters as h_c = eᵢᵀ·J(z) (header: "Calibration errors").
      const bool acc = c_cal == kCalA;
      const Eigen::Matrix<double, 3, 9> J =
          calibrationJacobian(acc ? T_a_ : T_m_, acc ? Tinv_a_ : Tinv_m_, z);
      Hc.row(0) = e1.transpose() * J;
      Hc.row(1) = e2.transpose() * J;
      const Mat9& C = C_[acc ? 0 : 1];
      // S = H_x·P·H_xᵀ + H_x·P_xc·H_cᵀ + H_c·P_cx·H_xᵀ + H_c·C·H_cᵀ + R.
      const Eigen::Matrix<double, N, 2> PxcHc = P_xc_.middleCols<9>(c_cal) * Hc.transpose();
      Eigen::Matrix2d S = Hd * PH;
      const Eigen::Matrix2d X = Hd * PxcHc;
      S += X + X.transpose();
      S.noalias() += Hc * C * Hc.transpose();
      S.diagonal() += rd;
      const Eigen::LLT<Eigen::Matrix2d> llt(S);
      if (llt.info() != Eigen::Success || !S.allFinite()) {
        g = RowsOutcome::numerical;
      } else {
        g = yd.dot(llt.solve(yd)) <= options_.direction_gate_chi2 ? RowsOutcome::applied
                                                                   : RowsOutcome::gate;
      }
    } else {
      g = gateRows<2>(PH, Hd, yd, rd, options_.direction_gate_chi2);
    }
    if (g == RowsOutcome::applied) {
      const int c2 = options_.estimate_misalignment ? c_alpha : -1;
      const int cb = consider_ ? c_cal : -1;
      H[n] = SparseRow{kTheta, Hd.block<1, 3>(0, kTheta).transpose(), c2,
                       Hd.block<1, 3>(0, c_alpha).transpose(), cb, Hc.row(0), Hd(0, kDip)};
      H[n + 1] = SparseRow{kTheta, Hd.block<1, 3>(1, kTheta).transpose(), c2,
                           Hd.block<1, 3>(1, c_alpha).transpose(), cb, Hc.row(1), Hd(1, kDip)};
      y.segment<2>(n) = yd;
      r.segment<2>(n) = rd;
      n += 2;
      status = GyroUpdateStatus::applied;
    } else if (g == RowsOutcome::gate) {
      status = GyroUpdateStatus::rejected_gate;
    } else {
      status = GyroUpdateStatus::rejected_numerical;
      ++counters_.rejected_numerical;
    }
  };
  direction(iv_.accel_w, iv_.accel_n, Vec3::UnitZ(), R_a_, kAlphaA,
            options_.accel_direction_std_rad, options_.accel_direction_floor_rad, kCalA, accel);
  direction(iv_.mag_w, iv_.mag_n, fieldWorld(), R_m_, kAlphaM, options_.mag_direction_std_rad,
            options_.mag_direction_floor_rad, kCalM, mag);

  GyroUpdateStatus out = GyroUpdateStatus::applied;
  if (n > 0) {
    GyroCovariance Pn = P_;
    CrossCov Pxcn = P_xc_;
    GyroStateVec dx = GyroStateVec::Zero();
    bool ok = true;
    for (int i = 0; i < n && ok; ++i) {
      ok = applyRow(Pn, consider_ ? &Pxcn : nullptr, C_, dx, H[i], y[i], r[i]);
    }
    if (!ok) {
      ++counters_.rejected_numerical;
      out = GyroUpdateStatus::rejected_numerical;
    } else {
      Pn = 0.5 * (Pn + Pn.transpose()).eval();
      out = commitCorrection(Pn, Pxcn, dx);
    }
  }
  const auto settle = [&](GyroUpdateStatus& st) {
    if (st == GyroUpdateStatus::applied && out != GyroUpdateStatus::applied) st = out;
  };
  settle(zero_rate);
  settle(accel);
  settle(mag);
  if (zero_rate == GyroUpdateStatus::applied) counters_.zero_rate_applied += iv_.gyro_n;
  if (accel == GyroUpdateStatus::applied) {
    counters_.accel_applied += iv_.accel_n;
    accel_gated_run_ = 0;
  } else if (accel == GyroUpdateStatus::rejected_gate) {
    counters_.accel_rejected_gate += iv_.accel_n;
    accel_gated_run_ += iv_.accel_n;
  }
  if (mag == GyroUpdateStatus::applied) counters_.mag_applied += iv_.mag_n;
  if (mag == GyroUpdateStatus::rejected_gate) counters_.mag_rejected_gate += iv_.mag_n;
  if (zero_rate != GyroUpdateStatus::absent) report.stillness = zero_rate;
  if (accel != GyroUpdateStatus::absent) report.accel = accel;
  if (mag != GyroUpdateStatus::absent) report.mag = mag;
  startInterval();
}

GyroUpdateStatus GyroFilter::updateBias(const Vec3& z, const Vec3& r_var) {
  Eigen::Matrix<double, 3, N> Hb = Eigen::Matrix<double, 3, N>::Zero();
  Hb.middleCols<3>(kBias).setIdentity();
  const Vec3 y = z - bias_dps_;
  const Eigen::Matrix<double, N, 3> PH = P_.middleCols<3>(kBias);
  const RowsOutcome g = gateRows<3>(PH, Hb, y, r_var, options_.bias_gate_chi2);
  if (g == RowsOutcome::gate) return GyroUpdateStatus::rejected_gate;
  if (g == RowsOutcome::numerical) {
    ++counters_.rejected_numerical;
    return GyroUpdateStatus::rejected_numerical;
  }
  GyroCovariance Pn = P_;
  CrossCov Pxcn = P_xc_;
  GyroStateVec dx = GyroStateVec::Zero();
  for (int i = 0; i < 3; ++i) {
    if (!applyRow(Pn, consider_ ? &Pxcn : nullptr, nullptr, dx,
                  SparseRow{kBias, Vec3::Unit(i), -1, Vec3::Zero()}, y[i], r_var[i])) {
      ++counters_.rejected_numerical;
      return GyroUpdateStatus::rejected_numerical;
    }
  }
  Pn = 0.5 * (Pn + Pn.transpose()).eval();
  const GyroUpdateStatus st = commitCorrection(Pn, Pxcn, dx);
  startInterval();
  return st;
}

GyroUpdateStatus GyroFilter::commitCorrection(GyroCovariance& Pn, CrossCov& Pxcn,
                                              const GyroStateVec& dx) {
  const Vec3 scale_new = scale_ + dx.segment<3>(kScale);
  if (!diagonalPositive(Pn) || !std::isfinite(dx.sum()) || !std::isfinite(Pxcn.sum()) ||
      !(scale_new.minCoeff() > 0.0)) {
    ++counters_.rejected_numerical;
    return GyroUpdateStatus::rejected_numerical;
  }
  if ((++updates_since_flush_ & 255U) == 0) {
    flushTiny(Pn);
    if (consider_) Pxcn = (Pxcn.array().abs() < 1e-200).select(0.0, Pxcn);
  }
  const Vec3 dtheta = dx.head<3>();
  q_wb_ = (q_wb_ * so3::exp(dtheta)).normalized();
  bias_dps_ += dx.segment<3>(kBias);
  if (dip_n_ > 0) {
    // The dip state c = dip_sum_/dip_n_ (dip_n_ = 1 from the first pair on).
    const double c = std::clamp(dip_sum_ / static_cast<double>(dip_n_) + dx(kDip), -0.999, 0.999);
    dip_sum_ = c * static_cast<double>(dip_n_);
  }
  scale_ += dx.segment<3>(kScale);
  inv_scale_ = scale_.cwiseInverse();
  if (options_.estimate_misalignment) {
    R_a_ = so3::exp(dx.segment<3>(kAlphaA)).toRotationMatrix() * R_a_;
    R_m_ = so3::exp(dx.segment<3>(kAlphaM)).toRotationMatrix() * R_m_;
  }
  // Reset of the error to the new nominal: δθ⁺ = G·δθ, G = I − ½[δθ]×.
  // G·v = v − ½·δθ × v: T = G·P_θ· column by column, then P_θθ = T_θθ·Gᵀ row by row.
  const Vec3 half = 0.5 * dtheta;
  Eigen::Matrix<double, 3, N> T;
  for (int j = 0; j < N; ++j) {
    const Vec3 v = Pn.block<3, 1>(0, j);
    T.col(j) = v - half.cross(v);
  }
  Mat3 ptt;
  for (int i = 0; i < 3; ++i) {
    const Vec3 v = T.block<1, 3>(i, 0).transpose();
    ptt.row(i) = (v - half.cross(v)).transpose();
  }
  Pn.topLeftCorner<3, 3>() = 0.5 * (ptt + ptt.transpose());
  Pn.topRightCorner<3, N - 3>() = T.rightCols<N - 3>();
  Pn.bottomLeftCorner<N - 3, 3>() = T.rightCols<N - 3>().transpose();
  P_ = Pn;
  if (consider_) {
    for (int j = 0; j < 18; ++j) {
      const Vec3 v = Pxcn.block<3, 1>(0, j);
      Pxcn.block<3, 1>(0, j) = v - half.cross(v);
    }
    P_xc_ = Pxcn;
  }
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
  if (has_gyro && !(s.gyro_dps.cwiseAbs().maxCoeff() <= options_.max_rate_dps)) {
    // No gyroscope reads this: rejected whole, before the detector and the clock see it.
    ++counters_.rejected_range;
    r.predict = r.accel = r.mag = r.stillness = GyroUpdateStatus::rejected_range;
    r.detector = StillnessStatus::rejected_nonfinite;  // not shown to the detector
    return r;
  }

  // 1. Stillness: a new commit gives a pseudo-measurement; later still samples are zero-rate.
  bool zero_rate = false;
  bool new_commit = false;
  Vec3 still_var = Vec3::Zero();
  if (options_.use_stillness) {
    r.detector = detector_.update(s);
    if (initialised_ && has_gyro && detector_.isCommitted() && detector_.bias()) {
      const StillBias& sb = *detector_.bias();
      if (detector_.counters().commits != still_period_seen_) {
        new_commit = true;
        zero_rate = true;
      } else {
        const double floor = options_.gyro_noise_dps / 4.0;
        still_var = sb.std_dps.cwiseMax(floor).cwiseAbs2();
        const Vec3 d = s.gyro_dps - bias_dps_;
        const Vec3 v = still_var + P_.block<3, 3>(kBias, kBias).diagonal();
        if (d.cwiseAbs2().cwiseQuotient(v).sum() <= options_.bias_gate_chi2) {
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
  if (zero_rate && r.predict == GyroUpdateStatus::applied && !new_commit) {
    iv_.gyro_sum += s.gyro_dps;
    iv_.gyro_var_sum += still_var;
    ++iv_.gyro_n;
    r.stillness = GyroUpdateStatus::accumulated;
  }

  // 3. Accelerometer (gravity direction when |a| ≈ radius) and magnetometer.
  std::optional<Vec3> a_dir;
  if (has_accel) {
    const Vec3 c = accel_cal_.A * (s.accel_g - accel_cal_.b);
    const double n = c.norm();
    if (!(std::abs(n / accel_cal_.radius - 1.0) <= options_.accel_norm_tolerance)) {  // NaN fails
      r.accel = GyroUpdateStatus::rejected_norm;
      ++counters_.accel_rejected_norm;
    } else {
      a_dir = c / n;
    }
  }
  std::optional<Vec3> m_dir;
  if (has_mag) {
    const Vec3 c = mag_cal_.A * (s.mag_uT - mag_cal_.b);
    const double n = c.norm();
    if (!(std::abs(n / mag_cal_.radius - 1.0) <= options_.mag_norm_tolerance)) {  // NaN fails
      r.mag = GyroUpdateStatus::rejected_norm;
      ++counters_.mag_rejected_norm;
    } else {
      m_dir = c / n;
    }
  }
  if (!initialised_) {
    if (a_dir) {
      initialise(*a_dir, m_dir);
      r.accel = GyroUpdateStatus::applied;
      if (m_dir) r.mag = GyroUpdateStatus::applied;
    } else {
      if (r.accel == GyroUpdateStatus::absent) r.accel = GyroUpdateStatus::not_initialised;
      if (r.mag == GyroUpdateStatus::absent && has_mag) r.mag = GyroUpdateStatus::not_initialised;
    }
    return r;
  }
  // Into the interval's world-frame sums (R_j = the nominal attitude after this sample).
  if (a_dir) {
    iv_.accel_w.noalias() += iv_.Rprev * (R_a_.transpose() * *a_dir);
    ++iv_.accel_n;
    r.accel = GyroUpdateStatus::accumulated;
  }
  if (m_dir) {
    iv_.mag_w.noalias() += iv_.Rprev * (R_m_.transpose() * *m_dir);
    ++iv_.mag_n;
    r.mag = GyroUpdateStatus::accumulated;
  }

  // 4. A new still period: close the interval, then its mean as a pseudo-measurement of b.
  if (new_commit && r.predict == GyroUpdateStatus::applied) {
    closeInterval(r);
    const StillBias& sb = *detector_.bias();
    const double floor =
        options_.gyro_noise_dps / (4.0 * std::sqrt(static_cast<double>(sb.samples)));
    r.stillness = updateBias(sb.bias_dps, sb.stderr_dps.cwiseMax(floor).cwiseAbs2());
    still_period_seen_ = detector_.counters().commits;
    if (r.stillness == GyroUpdateStatus::applied) ++counters_.still_bias_applied;
  } else if (iv_.dt_s >= options_.update_interval_s - 1e-9) {
    closeInterval(r);
  }
  if (a_dir && accel_gated_run_ >= options_.reset_after_rejections) {
    resetAttitude(R_a_.transpose() * *a_dir,
                  m_dir ? std::optional<Vec3>(R_m_.transpose() * *m_dir) : std::nullopt);
  }
  return r;
}

GyroEstimate GyroFilter::estimate() const {
  GyroEstimate e;
  e.initialised = initialised_;
  e.bias_dps = bias_dps_;
  e.scale = scale_;
  e.q_wb = q_wb_;
  const auto sd = [this](int c) -> Vec3 {
    return P_.block<3, 3>(c, c).diagonal().cwiseMax(0.0).cwiseSqrt();
  };
  e.attitude_std_rad = sd(kTheta);
  e.bias_std_dps = sd(kBias);
  e.scale_std = sd(kScale);
  e.accel_misalignment_rad = so3::log(Quat(R_a_));
  e.accel_misalignment_std_rad = sd(kAlphaA);
  e.mag_misalignment_rad = so3::log(Quat(R_m_));
  e.mag_misalignment_std_rad = sd(kAlphaM);
  e.field_cos_dip = fieldWorld().z();
  return e;
}

bool GyroFilter::covarianceIsPositiveDefinite() const { return symmetricPositiveDefinite(P_); }

GyroFilterState GyroFilter::saveState() const {
  GyroFilterState s;
  s.options = options_;
  s.accel_cal = accel_cal_;
  s.mag_cal = mag_cal_;
  s.initialised = initialised_;
  s.have_time = have_time_;
  s.last_t_ns = last_t_ns_;
  s.q_wb = q_wb_;
  s.bias_dps = bias_dps_;
  s.scale = scale_;
  s.R_a = R_a_;
  s.R_m = R_m_;
  s.P = P_;
  s.consider = consider_;
  s.P_xc = P_xc_;
  s.C_accel = C_[0];
  s.C_mag = C_[1];
  s.dip_sum = dip_sum_;
  s.dip_n = dip_n_;
  s.counters = counters_;
  return s;
}

Result<GyroFilter, std::string> GyroFilter::restore(const GyroFilterState& s) {
  auto created = create(s.options, s.accel_cal, s.mag_cal);
  if (!created) return Unexpected{created.error()};
  const auto rotation = [](const Mat3& R) {
    return R.allFinite() && (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-9 &&
           R.determinant() > 0.0;
  };
  if (!s.q_wb.coeffs().allFinite() || std::abs(s.q_wb.norm() - 1.0) > 1e-9) {
    return Unexpected{std::string("attitude is not a unit quaternion")};
  }
  if (!s.bias_dps.allFinite() || !s.scale.allFinite() || !(s.scale.minCoeff() > 0.0)) {
    return Unexpected{std::string("bias or scale not finite (scale must be positive)")};
  }
  if (!rotation(s.R_a) || !rotation(s.R_m)) {
    return Unexpected{std::string("a frame misalignment is not a rotation")};
  }
  if (!std::isfinite(s.dip_sum) || s.dip_n < 0 || std::abs(s.dip_sum) > static_cast<double>(s.dip_n) + 1e-9) {
    return Unexpected{std::string("learnt dip inconsistent")};
  }
  // A calibration's error covariance: none (zero) or symmetric positive definite, as
  // setAccelCalibration / setMagCalibration keep it.
  const auto calCovariance = [](const Mat9& C) { return C.isZero(0.0) || symmetricPositiveDefinite(C); };
  if (!s.P_xc.allFinite() || !calCovariance(s.C_accel) || !calCovariance(s.C_mag) ||
      (!s.consider && !(s.P_xc.isZero(0.0) && s.C_accel.isZero(0.0) && s.C_mag.isZero(0.0)))) {
    return Unexpected{std::string("calibration error covariances inconsistent")};
  }
  GyroFilter f = std::move(created).value();
  f.initialised_ = s.initialised;
  f.have_time_ = s.have_time;
  f.last_t_ns_ = s.last_t_ns;
  f.q_wb_ = s.q_wb;
  f.bias_dps_ = s.bias_dps;
  f.scale_ = s.scale;
  f.inv_scale_ = s.scale.cwiseInverse();
  f.R_a_ = s.R_a;
  f.R_m_ = s.R_m;
  f.P_ = s.P;
  f.consider_ = s.consider;
  f.P_xc_ = s.P_xc;
  f.C_[0] = s.C_accel;
  f.C_[1] = s.C_mag;
  f.dip_sum_ = s.dip_sum;
  f.dip_n_ = s.dip_n;
  f.counters_ = s.counters;
  if (f.initialised_ && !f.covarianceIsPositiveDefinite()) {
    return Unexpected{std::string("covariance is not symmetric positive definite")};
  }
  f.startInterval();
  return f;
}

}  // namespace imucal
