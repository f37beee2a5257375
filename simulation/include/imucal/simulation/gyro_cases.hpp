#pragma once
/// Simulated gyroscope logs with known truth for the characterisation commands (docs/gyro.md):
/// `imucal simulate --case stationary|rotation`.
///
/// Model, per axis j, sample k at t_k = k·dt (rates in deg/s):
///     reading_j,k = ω_j(t_k)/K_j + b_j,k + c_j·(T_k − T_0) + n_j,k,     true rate = K·(reading − b)
///     n_j,k ~ N(0, N_j²/dt)                         angle random walk N [deg/√s] (white rate)
///     b_j,k+1 = b_j,k + K_rrw,j·√dt·w_j,k, w ~ N(0,1)   rate random walk K_rrw [deg/s/√s]
///     T_k = T_0 + ramp·t_k                          temperature [°C], logged in the temp column
/// so that the Allan deviation is σ²(τ) = N²/τ + K_rrw²·τ/3 (+ (c·ramp)²τ²/2 from the ramp).
/// Units of the options as the lab quotes them: ARW in deg/√h (N [deg/√s] = ARW/60), RRW in
/// deg/h/√h (K_rrw [deg/s/√s] = RRW/216000); units.hpp.
///
/// stationary: ω = 0 for duration_s.
/// rotation: static lead_s; then for each axis in `axes` two rotations, +angle and −angle, each
/// with a raised-cosine rate profile ω(t) = angle·(1 − cos(2πt/D))/D over D (peak 2·angle/D),
/// the first at peak_rates_dps[0], the second at peak_rates_dps[1], each followed by pause_s
/// still. The sampled profile integrates to the angle to better than 1e-9 relative.
/// Randomness: std::mt19937_64 seeded from `seed` (one stream for the white noise, one for the
/// walk), Box–Muller by hand: the same seed gives the same log with every standard library.
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace imucal::sim {

struct GyroCaseOptions {
  double rate_hz = 100.0;                       ///< sample rate [Hz]
  double duration_s = 3600.0;                   ///< stationary: log length [s]
  std::uint64_t seed = 1;
  Vec3 bias0_dps = Vec3(0.8, -0.45, 0.3);       ///< initial bias [deg/s]
  Vec3 arw_deg_per_sqrt_h = Vec3::Constant(0.6);  ///< N [deg/√h] (MPU-9250: 0.01 deg/s/√Hz)
  Vec3 rrw_deg_per_h_per_sqrt_h = Vec3::Constant(40.0);  ///< K_rrw [deg/h/√h]
  Vec3 scale = Vec3(1.02, 0.985, 1.01);         ///< K: true rate = K·(reading − bias)
  double temp0_c = 25.0;                        ///< T_0 [°C]
  double temp_ramp_c_per_h = 1.0;               ///< dT/dt [°C/h]
  Vec3 temp_coeff_dps_per_c = Vec3::Constant(0.002);  ///< c [deg/s per °C]
  // rotation case
  double angle_deg = 180.0;                     ///< each rotation [deg]
  std::vector<int> axes{0, 1, 2};               ///< rotation axes in order (0 = x)
  std::vector<double> peak_rates_dps{90.0, 180.0};  ///< peak rates of the +angle and −angle turns
  double lead_s = 5.0;                          ///< still before the first rotation [s]
  double pause_s = 4.0;                         ///< still after each rotation [s]

  /// Empty when valid, else why not (as every options struct of imucal).
  [[nodiscard]] std::optional<std::string> validate() const;
};

struct SimulatedRotation {
  int axis = 0;
  double angle_deg = 0.0;      ///< signed true angle [deg]
  double peak_rate_dps = 0.0;  ///< true peak rate [deg/s]
  double t_begin_s = 0.0;
  double t_end_s = 0.0;
};

struct GyroCase {
  std::vector<Sample> samples;       ///< time, gyro [deg/s], temp [°C]
  std::vector<Vec3> bias_dps;        ///< total true bias per sample b + c·(T − T_0) [deg/s]
  std::vector<SimulatedRotation> rotations;
  double dt_s = 0.0;
};

[[nodiscard]] Result<GyroCase, std::string> simulateGyroStationary(const GyroCaseOptions& o);
[[nodiscard]] Result<GyroCase, std::string> simulateGyroRotation(const GyroCaseOptions& o);

}  // namespace imucal::sim
