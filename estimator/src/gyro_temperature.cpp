#include <imucal/estimator/gyro_temperature.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "matrix_checks.hpp"

namespace imucal {

const char* name(GyroTemperatureStatus s) {
  switch (s) {
    case GyroTemperatureStatus::applied: return "applied";
    case GyroTemperatureStatus::rejected_nonfinite: return "rejected_nonfinite";
    case GyroTemperatureStatus::rejected_gate: return "rejected_gate";
    case GyroTemperatureStatus::rejected_numerical: return "rejected_numerical";
  }
  return "?";
}

std::optional<std::string> GyroTemperatureOptions::validate() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(initial_bias_std_dps) || !positive(initial_slope_std_dps_per_c)) {
    return "initial_bias_std_dps and initial_slope_std_dps_per_c must be finite and > 0";
  }
  if (!std::isfinite(bias_walk_dps_per_sqrt_s) || bias_walk_dps_per_sqrt_s < 0.0) {
    return "bias_walk_dps_per_sqrt_s must be finite and >= 0";
  }
  if (!positive(gate_chi2)) return "gate_chi2 must be finite and > 0";
  if (!positive(still_chunk_s) || !positive(still_floor_dps) || !positive(filter_pair_max_std_dps)) {
    return "still_chunk_s, still_floor_dps and filter_pair_max_std_dps must be finite and > 0";
  }
  if (!positive(moving_interval_s) || !std::isfinite(moving_min_s) || moving_min_s < 0.0 ||
      moving_min_s > moving_interval_s) {
    return "moving_interval_s must be > 0 and moving_min_s within [0, moving_interval_s]";
  }
  return std::nullopt;
}

std::optional<BiasMeasurement> newInformation(const Vec3& b1, const Mat3& P1, const Vec3& b2, const Mat3& P2,
                                              double walk_var, double max_std_dps) {
  if (!b1.allFinite() || !b2.allFinite() || !P1.allFinite() || !P2.allFinite() || !(walk_var >= 0.0)) {
    return std::nullopt;
  }
  const Mat3 P1p = P1 + walk_var * Mat3::Identity();
  const Eigen::LLT<Mat3> l1(P1p), l2(P2);
  if (l1.info() != Eigen::Success || l2.info() != Eigen::Success) return std::nullopt;
  const Mat3 I1 = l1.solve(Mat3::Identity());
  const Mat3 I2 = l2.solve(Mat3::Identity());
  Mat3 lambda = I2 - I1;
  lambda = 0.5 * (lambda + lambda.transpose());
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(lambda);
  if (eig.info() != Eigen::Success) return std::nullopt;
  // Every direction must have gained information worth a std of at most max_std_dps.
  if (!(eig.eigenvalues().minCoeff() >= 1.0 / (max_std_dps * max_std_dps))) return std::nullopt;
  BiasMeasurement m;
  m.R = eig.eigenvectors() * eig.eigenvalues().cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  m.R = 0.5 * (m.R + m.R.transpose());
  m.z_dps = m.R * (I2 * b2 - I1 * b1);
  if (!m.z_dps.allFinite() || !m.R.allFinite()) return std::nullopt;
  return m;
}

GyroTemperature::GyroTemperature(const GyroTemperatureOptions& options) : options_(options) {
  P_.setZero();
  P_.topLeftCorner<3, 3>() = Mat3::Identity() * (options.initial_bias_std_dps * options.initial_bias_std_dps);
  P_.bottomRightCorner<3, 3>() =
      Mat3::Identity() * (options.initial_slope_std_dps_per_c * options.initial_slope_std_dps_per_c);
}

Result<GyroTemperature, std::string> GyroTemperature::create(const GyroTemperatureOptions& options) {
  if (auto why = options.validate()) return Unexpected{*why};
  return GyroTemperature(options);
}

GyroTemperatureStatus GyroTemperature::update(double temp_c, const Vec3& z, const Mat3& R, std::int64_t t_ns,
                                              double now_temp_c) {
  const auto reject = [this](GyroTemperatureStatus st) {
    if (st == GyroTemperatureStatus::rejected_nonfinite) ++counters_.rejected_nonfinite;
    if (st == GyroTemperatureStatus::rejected_gate) ++counters_.rejected_gate;
    if (st == GyroTemperatureStatus::rejected_numerical) ++counters_.rejected_numerical;
    return st;
  };
  if (!std::isfinite(temp_c) || !std::isfinite(now_temp_c) || !z.allFinite() || !R.allFinite() ||
      (R - R.transpose()).cwiseAbs().maxCoeff() > 1e-12 * std::max(1.0, R.cwiseAbs().maxCoeff()) ||
      Eigen::LLT<Mat3>(R).info() != Eigen::Success) {
    return reject(GyroTemperatureStatus::rejected_nonfinite);
  }
  const double ref = referenced_ ? ref_c_ : temp_c;
  Mat6 P = P_;
  if (have_time_ && t_ns > last_t_ns_) {
    const double dt_s = static_cast<double>(t_ns - last_t_ns_) * 1e-9;
    P.topLeftCorner<3, 3>().diagonal().array() += options_.bias_walk_dps_per_sqrt_s * options_.bias_walk_dps_per_sqrt_s * dt_s;
  }
  const double d = temp_c - ref;
  // H = [I, d·I]: P·Hᵀ = P.leftCols(3) + d·P.rightCols(3).
  const Eigen::Matrix<double, 6, 3> PHt = P.leftCols<3>() + d * P.rightCols<3>();
  Mat3 S = PHt.topRows<3>() + d * PHt.bottomRows<3>() + R;
  S = 0.5 * (S + S.transpose());
  const Eigen::LLT<Mat3> llt(S);
  if (llt.info() != Eigen::Success) return reject(GyroTemperatureStatus::rejected_numerical);
  const Vec3 y = z - (x_.head<3>() + d * x_.tail<3>());
  const double nis = y.dot(llt.solve(y));
  if (!std::isfinite(nis)) return reject(GyroTemperatureStatus::rejected_numerical);
  if (nis > options_.gate_chi2) return reject(GyroTemperatureStatus::rejected_gate);
  const Eigen::Matrix<double, 6, 3> K = llt.solve(PHt.transpose()).transpose();  // P·Hᵀ·S⁻¹ (S symmetric)
  // Joseph form: (I − K·H)·P·(I − K·H)ᵀ + K·R·Kᵀ stays symmetric positive semi-definite whatever
  // the rounding in K (P − K·S·Kᵀ can lose definiteness when a chunk is far more precise than P).
  Eigen::Matrix<double, 3, 6> H;
  H << Mat3::Identity(), d * Mat3::Identity();
  const Mat6 IKH = Mat6::Identity() - K * H;
  Mat6 Pn = IKH * P * IKH.transpose() + K * R * K.transpose();
  Pn = 0.5 * (Pn + Pn.transpose());
  const Vec6 xn = x_ + K * y;
  if (!Pn.allFinite() || !xn.allFinite() || !(Pn.diagonal().minCoeff() > 0.0)) {
    return reject(GyroTemperatureStatus::rejected_numerical);
  }
  // The pre-correction stays continuous at the current temperature (header comment).
  offset_ += (x_.tail<3>() - xn.tail<3>()) * (now_temp_c - ref);
  x_ = xn;
  P_ = Pn;
  if (!referenced_) {
    referenced_ = true;
    ref_c_ = ref;
    temp_min_c_ = temp_max_c_ = temp_c;
  }
  temp_min_c_ = std::min(temp_min_c_, temp_c);
  temp_max_c_ = std::max(temp_max_c_, temp_c);
  have_time_ = true;
  last_t_ns_ = std::max(last_t_ns_, t_ns);
  ++counters_.applied;
  return GyroTemperatureStatus::applied;
}

GyroTemperatureEstimate GyroTemperature::estimate() const {
  GyroTemperatureEstimate e;
  e.referenced = referenced_;
  e.ref_c = ref_c_;
  e.bias_dps = x_.head<3>();
  e.slope_dps_per_c = x_.tail<3>();
  for (int i = 0; i < 3; ++i) {
    e.bias_std_dps(i) = std::sqrt(std::max(0.0, P_(i, i)));
    e.slope_std_dps_per_c(i) = std::sqrt(std::max(0.0, P_(i + 3, i + 3)));
  }
  e.temp_min_c = temp_min_c_;
  e.temp_max_c = temp_max_c_;
  return e;
}

GyroTemperatureState GyroTemperature::saveState() const {
  GyroTemperatureState s;
  s.options = options_;
  s.referenced = referenced_;
  s.ref_c = ref_c_;
  s.x = x_;
  s.P = P_;
  s.offset_dps = offset_;
  s.have_time = have_time_;
  s.last_t_ns = last_t_ns_;
  s.temp_min_c = temp_min_c_;
  s.temp_max_c = temp_max_c_;
  s.counters = counters_;
  return s;
}

Result<GyroTemperature, std::string> GyroTemperature::restore(const GyroTemperatureState& s) {
  auto g = create(s.options);
  if (!g) return Unexpected{g.error()};
  if (!std::isfinite(s.ref_c) || !s.x.allFinite() || !s.offset_dps.allFinite() || !std::isfinite(s.temp_min_c) ||
      !std::isfinite(s.temp_max_c)) {
    return Unexpected{std::string("gyro temperature model: a value is not finite")};
  }
  if (!detail::symmetricPositiveDefinite(s.P, 1.0)) return Unexpected{std::string("gyro temperature model: P is not symmetric positive definite")};
  if (s.temp_min_c > s.temp_max_c) return Unexpected{std::string("gyro temperature model: temp_min_c > temp_max_c")};
  GyroTemperature t = std::move(g).value();
  t.referenced_ = s.referenced;
  t.ref_c_ = s.ref_c;
  t.x_ = s.x;
  t.P_ = s.P;
  t.offset_ = s.offset_dps;
  t.have_time_ = s.have_time;
  t.last_t_ns_ = s.last_t_ns;
  t.temp_min_c_ = s.temp_min_c;
  t.temp_max_c_ = s.temp_max_c;
  t.counters_ = s.counters;
  return t;
}

}  // namespace imucal
