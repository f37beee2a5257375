#include <imucal/simulation/gyro_cases.hpp>

#include <imucal/estimator/units.hpp>

#include <cmath>
#include <numbers>
#include <random>

namespace imucal::sim {

namespace {

constexpr double kRrwPerSi = kSecondsPerHour * kSqrtSecondsPerHour;  // deg/h/√h per deg/s/√s

class Normal {
 public:
  explicit Normal(std::uint64_t seed) : rng_(seed) {}
  double operator()() {
    const double u1 = (static_cast<double>(rng_() >> 11U) + 0.5) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng_() >> 11U) * 0x1.0p-53;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  Vec3 vec() { return {(*this)(), (*this)(), (*this)()}; }

 private:
  std::mt19937_64 rng_;
};

/// Generates the log for a true rate profile omega(k) over n samples.
template <class Omega>
GyroCase generate(const GyroCaseOptions& o, std::size_t n, Omega omega) {
  GyroCase c;
  c.dt_s = 1.0 / o.rate_hz;
  Normal white(o.seed * 0x9E3779B97F4A7C15ULL + 1);
  Normal walk(o.seed * 0x9E3779B97F4A7C15ULL + 2);
  const Vec3 sigma = o.arw_deg_per_sqrt_h / kSqrtSecondsPerHour / std::sqrt(c.dt_s);
  const Vec3 step = o.rrw_deg_per_h_per_sqrt_h / kRrwPerSi * std::sqrt(c.dt_s);
  Vec3 b = o.bias0_dps;
  c.samples.reserve(n);
  c.bias_dps.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * c.dt_s;
    const double temp = o.temp0_c + o.temp_ramp_c_per_h * t / 3600.0;
    const Vec3 bias = b + o.temp_coeff_dps_per_c * (temp - o.temp0_c);
    Sample s;
    s.t_ns = static_cast<std::int64_t>(std::llround(t * 1e9));
    s.gyro_dps = omega(k).cwiseQuotient(o.scale) + bias + sigma.cwiseProduct(white.vec());
    s.temp_c = temp;
    s.set(Channel::time);
    s.set(Channel::gyro);
    s.set(Channel::temp);
    c.samples.push_back(s);
    c.bias_dps.push_back(bias);
    b += step.cwiseProduct(walk.vec());
  }
  return c;
}

}  // namespace

std::optional<std::string> GyroCaseOptions::validate() const {
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) return "rate must be positive [Hz]";
  if (!(duration_s > 0.0) || !std::isfinite(duration_s)) return "duration must be positive [s]";
  if (!bias0_dps.allFinite() || !temp_coeff_dps_per_c.allFinite()) return "bias not finite";
  if (!(arw_deg_per_sqrt_h.array() >= 0.0).all() || !arw_deg_per_sqrt_h.allFinite()) {
    return "ARW must be >= 0";
  }
  if (!(rrw_deg_per_h_per_sqrt_h.array() >= 0.0).all() || !rrw_deg_per_h_per_sqrt_h.allFinite()) {
    return "RRW must be >= 0";
  }
  if (!(scale.array() > 0.0).all() || !scale.allFinite()) return "scale factors must be positive";
  if (!std::isfinite(temp0_c) || !std::isfinite(temp_ramp_c_per_h)) return "temperature not finite";
  if (!(angle_deg > 0.0) || !std::isfinite(angle_deg)) return "angle must be positive [deg]";
  for (int a : axes) {
    if (a < 0 || a > 2) return "rotation axes are 0, 1, 2";
  }
  if (peak_rates_dps.size() != 2 || !(peak_rates_dps[0] > 0.0) || !(peak_rates_dps[1] > 0.0)) {
    return "two positive peak rates [deg/s]";
  }
  if (!(lead_s >= 0.0) || !(pause_s >= 0.0)) return "lead and pause must be >= 0 [s]";
  return std::nullopt;
}

Result<GyroCase, std::string> simulateGyroStationary(const GyroCaseOptions& o) {
  if (auto why = o.validate()) return Unexpected{*why};
  const auto n = static_cast<std::size_t>(std::llround(o.duration_s * o.rate_hz));
  if (n < 2) return Unexpected{std::string("fewer than 2 samples")};
  return generate(o, n, [](std::size_t) { return Vec3(Vec3::Zero()); });
}

Result<GyroCase, std::string> simulateGyroRotation(const GyroCaseOptions& o) {
  if (auto why = o.validate()) return Unexpected{*why};
  const double dt = 1.0 / o.rate_hz;
  // The schedule: (start sample, samples, axis, signed angle, duration).
  struct Turn {
    std::size_t k0, len;
    int axis;
    double angle, dur;
  };
  std::vector<Turn> turns;
  std::vector<SimulatedRotation> rots;
  auto k = static_cast<std::size_t>(std::llround(o.lead_s * o.rate_hz));
  for (int axis : o.axes) {
    for (int i = 0; i < 2; ++i) {
      const double peak = o.peak_rates_dps[static_cast<std::size_t>(i)];
      const double sign = i == 0 ? 1.0 : -1.0;
      // D = 2·angle/peak, rounded to whole samples (the peak moves by < 1 sample's worth).
      const auto len = static_cast<std::size_t>(std::llround(2.0 * o.angle_deg / peak * o.rate_hz));
      if (len < 4) return Unexpected{std::string("a rotation shorter than 4 samples")};
      const double dur = static_cast<double>(len) * dt;
      turns.push_back({k, len, axis, sign * o.angle_deg, dur});
      rots.push_back({axis, sign * o.angle_deg, 2.0 * o.angle_deg / dur,
                      static_cast<double>(k) * dt, static_cast<double>(k + len) * dt});
      k += len + static_cast<std::size_t>(std::llround(o.pause_s * o.rate_hz));
    }
  }
  const std::size_t n = k + 1;
  GyroCase c = generate(o, n, [&](std::size_t s) {
    Vec3 w = Vec3::Zero();
    for (const Turn& t : turns) {
      if (s >= t.k0 && s <= t.k0 + t.len) {
        const double tt = static_cast<double>(s - t.k0) * dt;
        w(t.axis) = t.angle * (1.0 - std::cos(2.0 * std::numbers::pi * tt / t.dur)) / t.dur;
      }
    }
    return w;
  });
  c.rotations = std::move(rots);
  return c;
}

}  // namespace imucal::sim
