// The streaming scenario generator; the model equations are in the public header scenario.hpp.
#include <imucal/simulation/scenario.hpp>

#include <algorithm>
#include <cmath>

#include "detail.hpp"

namespace imucal::sim {
using namespace detail;  // NOLINT: the shared internals of this folder

namespace {

std::size_t samplesAt(double t_s, double rate_hz) {
  return static_cast<std::size_t>(std::llround(t_s * rate_hz));
}

/// s_i = round(rate·Σ_{j<i} duration_j), i = 0..n: the first sample of each segment, and the end.
std::vector<std::size_t> boundaries(const std::vector<Segment>& segments, double rate_hz) {
  std::vector<std::size_t> s;
  s.reserve(segments.size() + 1);
  double t = 0;
  s.push_back(0);
  for (const Segment& seg : segments) {
    t += seg.duration_s;
    s.push_back(samplesAt(t, rate_hz));
  }
  return s;
}

/// Samples of a rotate segment that move: ⌈|θ|·rate/ρ⌉, where a fraction within 1e-9 of a whole
/// step counts as whole (so 120° at 50 deg/s at 50 Hz is 120 steps, not 121).
std::size_t movingSteps(const Segment& seg, double rate_hz) {
  const double steps = std::abs(seg.angle_deg) * rate_hz / seg.rate_dps;
  return static_cast<std::size_t>(std::ceil(steps - 1e-9));
}

}  // namespace

Segment Segment::tumble(double duration_s) {
  Segment s;
  s.kind = SegmentKind::tumble;
  s.duration_s = duration_s;
  return s;
}

Segment Segment::still(double duration_s) {
  Segment s;
  s.kind = SegmentKind::still;
  s.duration_s = duration_s;
  return s;
}

Segment Segment::rotate(int axis, double angle_deg, double rate_dps, double duration_s) {
  Segment s;
  s.kind = SegmentKind::rotate;
  s.axis = axis;
  s.angle_deg = angle_deg;
  s.rate_dps = rate_dps;
  s.duration_s = duration_s;
  return s;
}

double arwToSampleSigmaDps(double arw_deg_per_sqrt_h, double rate_hz) {
  // N [deg/√s] = ARW [deg/√h] / √(3600 s/h); σ per sample = N/√Δt = N·√rate.
  return arw_deg_per_sqrt_h / 60.0 * std::sqrt(rate_hz);
}

std::optional<std::string> ScenarioOptions::validate() const {
  TumbleOptions b = base;
  b.samples = 1;
  b.path = Path::smooth;
  if (auto e = b.validate()) return "base: " + *e;
  if (segments.empty()) return "segments must not be empty";
  const double rate = base.rate_hz;
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const Segment& s = segments[i];
    const std::string which = "segment " + std::to_string(i) + " (" + name(s.kind) + ")";
    if (!finite(s.duration_s) || s.duration_s <= 0) return which + ": duration_s must be > 0";
    if (s.kind == SegmentKind::rotate) {
      if (s.axis < 0 || s.axis > 2) return which + ": axis must be 0, 1 or 2";
      if (!finite(s.angle_deg)) return which + ": angle_deg must be finite";
      if (!finite(s.rate_dps) || s.rate_dps <= 0) return which + ": rate_dps must be > 0";
    }
  }
  const std::vector<std::size_t> bd = boundaries(segments, rate);
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const std::string which = "segment " + std::to_string(i) + " (" + name(segments[i].kind) + ")";
    if (bd[i + 1] <= bd[i]) return which + " is shorter than one sample at " + std::to_string(rate) + " Hz";
    if (segments[i].kind == SegmentKind::rotate &&
        movingSteps(segments[i], rate) > bd[i + 1] - bd[i]) {
      return which + ": |angle_deg| / rate_dps exceeds duration_s";
    }
  }
  const std::size_t cycle = bd.back();
  if (duration_s && (!finite(*duration_s) || *duration_s <= 0)) return "duration_s must be > 0";
  for (std::size_t i = 0; i < disturbances.size(); ++i) {
    const MagDisturbance& d = disturbances[i];
    const std::string which = "disturbance " + std::to_string(i);
    if (!finite(d.t0_s) || d.t0_s < 0) return which + ": t0_s must be >= 0";
    if (!finite(d.duration_s) || d.duration_s <= 0) return which + ": duration_s must be > 0";
    if (!finite(d.factor) || d.factor < 0) return which + ": factor must be >= 0";
    if (!finite(d.direction) || d.direction.norm() <= 0) return which + ": direction must be non-zero";
    if (repeat && samplesAt(d.t0_s + d.duration_s, rate) > cycle) {
      return which + ": with repeat the window must end within the cycle";
    }
  }
  if (hard_iron_drift) {
    const HardIronDrift& d = *hard_iron_drift;
    if (!finite(d.t0_s) || d.t0_s < 0) return "hard_iron_drift: t0_s must be >= 0";
    if (!finite(d.duration_s) || d.duration_s <= 0) return "hard_iron_drift: duration_s must be > 0";
    if (!finite(d.delta_uT)) return "hard_iron_drift: delta_uT must be finite";
    if (repeat && samplesAt(d.t0_s + d.duration_s, rate) > cycle) {
      return "hard_iron_drift: with repeat the drift must end within the cycle";
    }
  }
  if (hard_iron_walk) {
    const HardIronWalk& w = *hard_iron_walk;
    if (!finite(w.sigma_uT) || w.sigma_uT < 0) return "hard_iron_walk: sigma_uT must be >= 0";
    if (!finite(w.tau_s) || w.tau_s <= 0) return "hard_iron_walk: tau_s must be > 0";
  }
  if (!finite(gyro.bias_rrw_dps_per_sqrt_s) || gyro.bias_rrw_dps_per_sqrt_s < 0) {
    return "gyro: bias_rrw_dps_per_sqrt_s must be >= 0";
  }
  if (gyro.arw_deg_per_sqrt_h && (!finite(*gyro.arw_deg_per_sqrt_h) || *gyro.arw_deg_per_sqrt_h < 0)) {
    return "gyro: arw_deg_per_sqrt_h must be >= 0";
  }
  if (!finite(gyro.bias_tempco_dps_per_c) || !finite(gyro.temp_ref_c)) {
    return "gyro: bias_tempco_dps_per_c and temp_ref_c must be finite";
  }
  if (temperature) {
    const Temperature& t = *temperature;
    if (!finite(t.start_c) || !finite(t.end_c) || !finite(t.ramp_start_s)) {
      return "temperature: start_c, end_c and ramp_start_s must be finite";
    }
    if (!finite(t.ramp_duration_s) || t.ramp_duration_s < 0) return "temperature: ramp_duration_s must be >= 0";
    if (!finite(t.noise_c) || t.noise_c < 0) return "temperature: noise_c must be >= 0";
  }
  return std::nullopt;
}

ScenarioOptions defaultServiceScenario() {
  ScenarioOptions o;
  o.base.rate_hz = 50.0;
  o.base.path = Path::smooth;
  o.segments = {Segment::tumble(60.0), Segment::still(20.0), Segment::tumble(60.0),
                Segment::still(30.0), Segment::tumble(600.0)};
  o.repeat = true;
  const double field = o.base.field_world_uT.norm();
  MagDisturbance d;
  d.t0_s = 107.5;  // the middle 5 s of the second tumble (80–140 s)
  d.duration_s = 5.0;
  d.factor = 2.0;
  d.direction = Vec3(0.6, -0.8, 0.0);
  d.frame = Frame::world;
  o.disturbances = {d};
  HardIronDrift h;
  h.t0_s = 170.0;
  h.duration_s = 600.0;
  h.delta_uT = 0.2 * field * Vec3(1.0, 2.0, -2.0) / 3.0;
  o.hard_iron_drift = h;
  o.gyro.bias_rrw_dps_per_sqrt_s = 2e-4;
  Temperature t;
  t.start_c = 25.0;
  t.end_c = 35.0;
  t.ramp_start_s = 0.0;
  t.ramp_duration_s = 3600.0;
  t.noise_c = 0.02;
  o.temperature = t;
  return o;
}

ScenarioOptions temperatureRampScenario(double ramp_s) {
  ScenarioOptions o;
  o.base.rate_hz = 50.0;
  o.base.path = Path::smooth;
  o.segments = {Segment::tumble(60.0), Segment::still(30.0)};
  o.repeat = true;
  o.duration_s = 120.0 + ramp_s + 120.0;
  o.gyro.bias_tempco_dps_per_c = Vec3::Constant(0.02);
  o.gyro.temp_ref_c = 20.0;
  Temperature t;
  t.start_c = 20.0;
  t.end_c = 40.0;
  t.ramp_start_s = 120.0;
  t.ramp_duration_s = ramp_s;
  t.noise_c = 0.02;
  o.temperature = t;
  return o;
}

struct ScenarioGenerator::Impl {
  explicit Impl(const ScenarioOptions& o)
      : opt(o),
        path_rng(o.base.seed, Stream::path),
        noise_a(o.base.seed, Stream::accel_noise),
        noise_m(o.base.seed, Stream::mag_noise),
        noise_g(o.base.seed, Stream::gyro_noise),
        walk_g(o.base.seed, Stream::gyro_bias_walk),
        walk_h(o.base.seed, Stream::hard_iron_walk),
        noise_t(o.base.seed, Stream::temp_noise),
        rate(path_rng, o.base) {
    const TumbleOptions& b = o.base;
    // The same draws, in the same order, as TumbleGenerator on the smooth path.
    Rng ra(b.seed, Stream::accel_truth);
    Rng rm(b.seed, Stream::mag_truth);
    Rng rg(b.seed, Stream::gyro_truth);
    accel = b.accel_truth ? *b.accel_truth : drawTruth(ra, b.gravity_world_g, b, b.accel_lsb_per_g);
    mag = b.mag_truth ? *b.mag_truth : drawTruth(rm, b.field_world_uT, b, b.mag_lsb_per_uT);
    gyro = b.gyro_truth ? *b.gyro_truth : drawGyroTruth(rg, b);
    if (o.gyro.arw_deg_per_sqrt_h) gyro.noise_dps = arwToSampleSigmaDps(*o.gyro.arw_deg_per_sqrt_h, b.rate_hz);
    up_w = accel.v_world.normalized();
    hemisphere = b.coverage == Coverage::hemisphere;
    dt = 1.0 / b.rate_hz;
    q = path_rng.uniformRotation();  // the attitude at t = −Δt
    if (hemisphere && (q.conjugate() * up_w).z() <= 0.0) q = q * flipX();
    q_seg_start = q;

    const std::vector<std::size_t> bd = boundaries(o.segments, b.rate_hz);
    spans.reserve(o.segments.size());
    for (std::size_t i = 0; i < o.segments.size(); ++i) spans.push_back({bd[i], bd[i + 1] - bd[i]});
    cycle_samples = bd.back();
    if (o.duration_s) {
      total = samplesAt(*o.duration_s, b.rate_hz);
    } else if (!o.repeat) {
      total = cycle_samples;
    }

    const double field = mag.v_world.norm();
    windows.reserve(o.disturbances.size());
    for (const MagDisturbance& d : o.disturbances) {
      windows.push_back({samplesAt(d.t0_s, b.rate_hz), samplesAt(d.t0_s + d.duration_s, b.rate_hz),
                         d.factor * field * d.direction.normalized(), d.frame});
    }
    if (o.gyro.bias_rrw_dps_per_sqrt_s > 0) rrw_step = o.gyro.bias_rrw_dps_per_sqrt_s * std::sqrt(dt);
    if (o.hard_iron_walk && o.hard_iron_walk->sigma_uT > 0) {
      gm_phi = std::exp(-dt / o.hard_iron_walk->tau_s);
      gm_step = o.hard_iron_walk->sigma_uT * std::sqrt(1.0 - gm_phi * gm_phi);
    }
    w_mid.reserve(static_cast<std::size_t>(b.smooth_substeps));
  }

  /// The attitude of the current sample and its mean body rate over the interval [rad/s].
  Vec3 advance(const Segment& seg) {
    switch (seg.kind) {
      case SegmentKind::tumble: {
        const double t0 = (static_cast<double>(k) - 1.0) * dt;
        return smoothInterval(rate, q, t0, dt, opt.base.smooth_substeps, hemisphere, up_w, w_mid);
      }
      case SegmentKind::still:
        return Vec3::Zero();
      case SegmentKind::rotate: {
        // φ after n steps: ρ·n/rate while turning, exactly |θ| from the last moving step on.
        const std::size_t j = kc - spans[seg_i].first;
        const std::size_t n_move = movingSteps(seg, opt.base.rate_hz);
        if (j >= n_move) return Vec3::Zero();
        const double sign = seg.angle_deg < 0 ? -1.0 : 1.0;
        const auto phi = [&](std::size_t n) {
          const double deg = n >= n_move ? std::abs(seg.angle_deg)
                                         : seg.rate_dps * static_cast<double>(n) / opt.base.rate_hz;
          return sign * deg * kDegToRad;
        };
        const double phi0 = phi(j);
        const double phi1 = phi(j + 1);
        const Vec3 e = Vec3::Unit(seg.axis);
        q = q_seg_start * so3::exp(e * phi1);
        q.normalize();
        if (q.w() < 0) q.coeffs() = -q.coeffs();
        return e * ((phi1 - phi0) / dt);
      }
    }
    return Vec3::Zero();
  }

  double temperatureAt(double t) const {
    const Temperature& T = *opt.temperature;
    if (T.ramp_duration_s <= 0) return T.start_c;
    const double f = std::clamp((t - T.ramp_start_s) / T.ramp_duration_s, 0.0, 1.0);
    return T.start_c + (T.end_c - T.start_c) * f;
  }

  ScenarioStep next() {
    const Segment& seg = opt.segments[seg_i];
    if (kc == spans[seg_i].first) q_seg_start = q;  // entering the segment
    ScenarioStep st;
    st.segment = seg_i;
    st.cycle = cycle;
    st.kind = seg.kind;
    const double t = static_cast<double>(k) * dt;

    const Vec3 omega_rad = advance(seg);
    st.q_wb = q;
    st.still = (omega_rad.array() == 0.0).all();
    const Mat3 R_bw = st.q_wb.conjugate().toRotationMatrix();
    st.accel_body_true = R_bw * accel.v_world;
    st.mag_body_true = R_bw * mag.v_world;

    // Time-varying truth: random walks advance from sample 1 on (their value at sample 0 is 0).
    if (k > 0 && rrw_step > 0) rrw += rrw_step * walk_g.normal3();
    if (k > 0 && gm_step > 0) gm = gm_phi * gm + gm_step * walk_h.normal3();
    Vec3 h = gm;
    if (opt.hard_iron_drift) {
      const HardIronDrift& d = *opt.hard_iron_drift;
      const double tau = static_cast<double>(kc) * dt;
      double f = std::clamp((tau - d.t0_s) / d.duration_s, 0.0, 1.0);
      if (cycle % 2 == 1) f = 1.0 - f;  // with repeat: back again in odd cycles
      h += f * d.delta_uT;
    }
    st.mag_bias_uT = mag.b + h;
    Vec3 dist = Vec3::Zero();
    for (const Window& w : windows) {
      if (kc >= w.first && kc < w.end) {
        dist += w.frame == Frame::world ? Vec3(R_bw * w.field) : w.field;
        st.disturbed = true;
      }
    }
    st.mag_disturbance_body_uT = dist;

    Sample& s = st.sample;
    s.t_ns = std::llround(static_cast<double>(k) * 1e9 / opt.base.rate_hz);
    s.set(Channel::time);
    double temp_dev = 0;
    if (opt.temperature) {
      st.temp_true_c = temperatureAt(t);
      s.temp_c = st.temp_true_c;
      if (opt.temperature->noise_c > 0) s.temp_c += opt.temperature->noise_c * noise_t.normal();
      s.set(Channel::temp);
      temp_dev = st.temp_true_c - opt.gyro.temp_ref_c;
    }
    st.gyro_bias_dps = gyro.bias_dps + rrw + opt.gyro.bias_tempco_dps_per_c * temp_dev;

    // The same expression order as TumbleGenerator, so that zero effects give identical samples.
    s.accel_g = accel.D * st.accel_body_true + accel.b + accel.noise_sigma * noise_a.normal3();
    s.mag_uT = mag.D * (st.mag_body_true + dist) + mag.b + h + mag.noise_sigma * noise_m.normal3();
    st.omega_body_true_dps = omega_rad * kRadToDeg;
    s.gyro_dps = gyro.scale.cwiseProduct(st.omega_body_true_dps) + st.gyro_bias_dps +
                 gyro.noise_dps * noise_g.normal3();
    if (opt.base.quantise) {
      s.accel_g = quantise(s.accel_g, accel.lsb_per_unit);
      s.mag_uT = quantise(s.mag_uT, mag.lsb_per_unit);
      s.gyro_dps = quantise(s.gyro_dps, gyro.lsb_per_unit);
    }
    s.set(Channel::accel);
    s.set(Channel::mag);
    s.set(Channel::gyro);

    // Step the schedule.
    ++k;
    ++kc;
    if (opt.repeat && kc == cycle_samples) {
      kc = 0;
      ++cycle;
      seg_i = 0;
    } else if (seg_i + 1 < spans.size() && kc == spans[seg_i + 1].first) {
      ++seg_i;
    }
    return st;
  }

  [[nodiscard]] std::size_t bytes() const {
    return sizeof(Impl) + opt.segments.capacity() * sizeof(Segment) +
           opt.disturbances.capacity() * sizeof(MagDisturbance) + spans.capacity() * sizeof(SegmentSpan) +
           windows.capacity() * sizeof(Window) + w_mid.capacity() * sizeof(Vec3) + rate.heapBytes();
  }

  struct Window {
    std::size_t first = 0;  // cycle samples [first, end)
    std::size_t end = 0;
    Vec3 field = Vec3::Zero();  // k·|F_w|·direction, in `frame` [µT]
    Frame frame = Frame::world;
  };

  ScenarioOptions opt;
  SensorTruth accel;
  SensorTruth mag;
  GyroTruth gyro;
  Vec3 up_w = Vec3::UnitZ();
  bool hemisphere = false;
  double dt = 0;
  Rng path_rng;
  Rng noise_a;
  Rng noise_m;
  Rng noise_g;
  Rng walk_g;
  Rng walk_h;
  Rng noise_t;
  SmoothRate rate;
  std::vector<SegmentSpan> spans;
  std::vector<Window> windows;
  std::vector<Vec3> w_mid;
  std::size_t cycle_samples = 0;
  std::optional<std::size_t> total;
  double rrw_step = 0;       // σ_rrw·√Δt [deg/s]
  double gm_phi = 1.0;       // exp(−Δt/τ)
  double gm_step = 0;        // σ·√(1 − φ²) [µT]
  // state
  Quat q = Quat::Identity();
  Quat q_seg_start = Quat::Identity();
  Vec3 rrw = Vec3::Zero();   // w_k [deg/s]
  Vec3 gm = Vec3::Zero();    // Gauss–Markov hard iron [µT]
  std::size_t k = 0;         // global sample index
  std::size_t kc = 0;        // sample index within the cycle
  std::size_t cycle = 0;
  std::size_t seg_i = 0;
};

Result<ScenarioGenerator, std::string> ScenarioGenerator::create(const ScenarioOptions& options) {
  if (auto e = options.validate()) return Unexpected(*e);
  return ScenarioGenerator(std::make_unique<Impl>(options));
}

ScenarioGenerator::ScenarioGenerator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ScenarioGenerator::ScenarioGenerator(ScenarioGenerator&&) noexcept = default;
ScenarioGenerator& ScenarioGenerator::operator=(ScenarioGenerator&&) noexcept = default;
ScenarioGenerator::~ScenarioGenerator() = default;

ScenarioStep ScenarioGenerator::next() { return impl_->next(); }
std::size_t ScenarioGenerator::index() const { return impl_->k; }
std::optional<std::size_t> ScenarioGenerator::totalSamples() const { return impl_->total; }
bool ScenarioGenerator::done() const { return impl_->total && impl_->k >= *impl_->total; }
std::size_t ScenarioGenerator::cycleSamples() const { return impl_->cycle_samples; }
const std::vector<SegmentSpan>& ScenarioGenerator::spans() const { return impl_->spans; }
const SensorTruth& ScenarioGenerator::accel() const { return impl_->accel; }
const SensorTruth& ScenarioGenerator::mag() const { return impl_->mag; }
const GyroTruth& ScenarioGenerator::gyro() const { return impl_->gyro; }
double ScenarioGenerator::rateHz() const { return impl_->opt.base.rate_hz; }
std::size_t ScenarioGenerator::memoryBytes() const { return impl_->bytes(); }

}  // namespace imucal::sim
