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

void symmetrise(Mat9& P) { P = 0.5 * (P + P.transpose()).eval(); }

bool diagonalPositive(const Mat9& P) {
  for (int i = 0; i < 9; ++i) {
    if (!(std::isfinite(P(i, i)) && P(i, i) > 0.0)) return false;
  }
  return P.allFinite();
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
  const Quat dq = expQuat(step);
  if (phi != nullptr) *phi = dq.toRotationMatrix().transpose();  // Exp(−φ)
  if (want_f) {
    const Mat3 jr_dt = rightJacobian(step) * dt_s;
    if (f_bias != nullptr) *f_bias = jr_dt * d_b;
    if (f_scale != nullptr) *f_scale = jr_dt * d_s;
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
  if (!positive(gate_chi2)) return fmt("gate_chi2 must be > 0, got", gate_chi2);
  if (!positive(max_dt_s)) return fmt("max_dt_s must be > 0 [s], got", max_dt_s);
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

void GyroFilter::initialise(const Vec3& a_dir, const std::optional<Vec3>& m_dir) {
  // TRIAD: the world axes seen in the body are x = horizontal field, y = z × x, z = up.
  Vec3 x_b;
  if (m_dir && (*m_dir - m_dir->dot(a_dir) * a_dir).norm() > 1e-3) {
    x_b = (*m_dir - m_dir->dot(a_dir) * a_dir).normalized();
    dip_sum_ = m_dir->dot(a_dir);
    dip_n_ = 1;
  } else {
    const Vec3 e = std::abs(a_dir.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    x_b = (e - e.dot(a_dir) * a_dir).normalized();
  }
  Mat3 R_bw;  // columns: world axes in the body
  R_bw.col(0) = x_b;
  R_bw.col(1) = a_dir.cross(x_b);
  R_bw.col(2) = a_dir;
  q_wb_ = Quat(Mat3(R_bw.transpose())).normalized();
  P_.setZero();
  P_.topLeftCorner<3, 3>().diagonal().setConstant(
      options_.initial_attitude_std_rad * options_.initial_attitude_std_rad);
  P_.block<3, 3>(3, 3).diagonal().setConstant(options_.initial_bias_std_dps *
                                              options_.initial_bias_std_dps);
  P_.bottomRightCorner<3, 3>().diagonal().setConstant(options_.initial_scale_std *
                                                      options_.initial_scale_std);
  initialised_ = true;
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
    Mat39 T = phi * P_.topRows<3>();
    T.noalias() += f_b * P_.middleRows<3>(3);
    T.noalias() += f_s * P_.bottomRows<3>(3);
    Mat3 ptt = T.leftCols<3>() * phi.transpose();
    ptt.noalias() += T.middleCols<3>(3) * f_b.transpose();
    ptt.noalias() += T.rightCols<3>() * f_s.transpose();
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

GyroUpdateStatus GyroFilter::updateDirection(const Vec3& z, const Vec3& u_w, double sigma) {
  Mat3 Ht;
  const Vec3 h = gyro::bodyDirection(q_wb_, u_w, &Ht);
  const Vec3 y = z - h;
  const Mat39 HP = Ht * P_.topRows<3>();  // H·P with H = [H_θ 0 0]
  Mat3 S = HP.leftCols<3>() * Ht.transpose();
  S.diagonal().array() += sigma * sigma;
  const Eigen::LLT<Mat3> llt(S);
  if (llt.info() != Eigen::Success) {
    ++counters_.rejected_numerical;
    return GyroUpdateStatus::rejected_numerical;
  }
  const double nis = y.dot(llt.solve(y));
  if (!(nis <= options_.gate_chi2)) return GyroUpdateStatus::rejected_gate;
  const Mat93 K = llt.solve(HP).transpose();  // K = P·Hᵀ·S⁻¹
  // Joseph form with A = I − K·H = I − L·[I 0 0], L = K·H_θ:
  //   A·P = P − L·P_θ·,   (A·P)·Aᵀ = A·P − (A·P)_·θ·Lᵀ,   + σ²·K·Kᵀ.
  const Mat93 L = K * Ht;
  Mat9 AP = P_;
  AP.noalias() -= L * P_.topRows<3>();
  Mat9 Pn = AP;
  Pn.noalias() -= AP.leftCols<3>() * L.transpose();
  Pn.noalias() += (sigma * sigma) * K * K.transpose();
  symmetrise(Pn);
  if (!diagonalPositive(Pn)) {
    ++counters_.rejected_numerical;
    return GyroUpdateStatus::rejected_numerical;
  }
  const Vec9 dx = K * y;
  const Vec3 dtheta = dx.head<3>();
  q_wb_ = (q_wb_ * gyro::expQuat(dtheta)).normalized();
  bias_dps_ += dx.segment<3>(3);
  scale_ += dx.tail<3>();
  // Reset of the error to the new nominal: δθ⁺ = G·δθ, G = I − ½[δθ]×.
  const Mat3 G = Mat3::Identity() - 0.5 * gyro::skew(dtheta);
  Pn.topLeftCorner<3, 3>() = (G * Pn.topLeftCorner<3, 3>() * G.transpose()).eval();
  Pn.topRightCorner<3, 6>() = (G * Pn.topRightCorner<3, 6>()).eval();
  Pn.bottomLeftCorner<6, 3>() = Pn.topRightCorner<3, 6>().transpose();
  P_ = Pn;
  return GyroUpdateStatus::applied;
}

GyroUpdateStatus GyroFilter::updateBias(const Vec3& z, const Vec3& r_var, bool dry_run) {
  const Vec3 y = z - bias_dps_;
  const Mat39 HP = P_.middleRows<3>(3);  // H = [0 I 0]
  Mat3 S = HP.middleCols<3>(3);
  S.diagonal() += r_var;
  const Eigen::LLT<Mat3> llt(S);
  if (llt.info() != Eigen::Success) {
    if (!dry_run) ++counters_.rejected_numerical;
    return GyroUpdateStatus::rejected_numerical;
  }
  const double nis = y.dot(llt.solve(y));
  if (!(nis <= options_.gate_chi2)) return GyroUpdateStatus::rejected_gate;
  if (dry_run) return GyroUpdateStatus::applied;
  const Mat93 K = llt.solve(HP).transpose();
  // Joseph form with A = I − K·[0 I 0].
  Mat9 AP = P_;
  AP.noalias() -= K * HP;
  Mat9 Pn = AP;
  Pn.noalias() -= AP.middleCols<3>(3) * K.transpose();
  Pn.noalias() += K * r_var.asDiagonal() * K.transpose();
  symmetrise(Pn);
  if (!diagonalPositive(Pn)) {
    ++counters_.rejected_numerical;
    return GyroUpdateStatus::rejected_numerical;
  }
  const Vec9 dx = K * y;
  const Vec3 dtheta = dx.head<3>();
  q_wb_ = (q_wb_ * gyro::expQuat(dtheta)).normalized();
  bias_dps_ += dx.segment<3>(3);
  scale_ += dx.tail<3>();
  const Mat3 G = Mat3::Identity() - 0.5 * gyro::skew(dtheta);
  Pn.topLeftCorner<3, 3>() = (G * Pn.topLeftCorner<3, 3>() * G.transpose()).eval();
  Pn.topRightCorner<3, 6>() = (G * Pn.topRightCorner<3, 6>()).eval();
  Pn.bottomLeftCorner<6, 3>() = Pn.topRightCorner<3, 6>().transpose();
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
  if (a_corr) {
    r.accel = updateDirection(a_corr->normalized(), Vec3::UnitZ(), options_.accel_direction_std_rad);
    if (r.accel == GyroUpdateStatus::applied) ++counters_.accel_applied;
    if (r.accel == GyroUpdateStatus::rejected_gate) ++counters_.accel_rejected_gate;
  }
  // 4. Magnetometer: field direction; the dip is learnt from pairs that both pass.
  if (m_corr) {
    r.mag = updateDirection(m_corr->normalized(), fieldWorld(), options_.mag_direction_std_rad);
    if (r.mag == GyroUpdateStatus::applied) {
      ++counters_.mag_applied;
      if (a_corr) {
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
