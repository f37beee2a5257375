#pragma once
/// Streaming scenarios for the online estimators: a timeline of motion segments (tumble, still,
/// rotate) with optional effects (magnetic disturbance, drifting hard iron, gyro bias random walk,
/// angle random walk, temperature), every one of them with its truth available per sample.
///
/// The model is the tumble simulator's (tumble.hpp: frames, the lab's accel and mag model, the
/// gyro as the mean body rate over each sample interval, the seeding scheme), extended by time-
/// varying terms. At sample k (t_k = k·Δt, Δt = 1/rate_hz):
///
///     accel_k = D_a·R_bw,k·g_w + b_a + n_a                                             [g]
///     mag_k   = D_m·(R_bw,k·F_w + d_b,k) + b_m + h_k + n_m                             [µT]
///     gyro_k  = diag(scale)·ω̄_k + β_k + n_g                                            [deg/s]
///     temp_k  = T(t_k) + n_T                                                           [°C]
///
///  - d_b,k: the magnetic disturbance in the body frame (an external field, so it is distorted by
///    D_m like the Earth's field); |d_b,k| = k_d·|F_w| inside its window, 0 outside.
///  - h_k: the hard-iron offset (added to the drawn bias b_m): a linear drift and/or a first-order
///    Gauss–Markov walk. The current mag bias is b_m + h_k (ScenarioStep::mag_bias_uT).
///  - β_k = β_0 + w_k + c_T·(T(t_k) − T_ref): the gyro bias. β_0 is GyroTruth::bias_dps; the rate
///    random walk w_k = w_{k−1} + σ_rrw·√Δt·ν_k (ν_k ~ N(0, I₃), w_0 = 0), so that
///    Var(w(t + T) − w(t)) = σ_rrw²·T per axis, σ_rrw in deg/s/√s; c_T a temperature coefficient.
///  - n_g ~ N(0, σ_g² I₃) white rate noise per sample. Given as an angle random walk ARW
///    [deg/√h] it is converted as N = ARW/60 [deg/√s] (√h = 60·√s) and σ_g = N/√Δt =
///    ARW/60·√rate_hz [deg/s]: the integrated angle of the noise then has the standard deviation
///    ARW·√(t/1 h) [deg], which is what an ARW means. E.g. 0.5 deg/√h at 100 Hz → 0.0833 deg/s.
///  - ω̄_k: the constant body rate that carries q_wb,k−1 into q_wb,k in Δt (tumble.hpp), so that
///    integrating the corrected noise-free gyro reproduces the attitude through every segment.
///
/// Segments
/// --------
/// A scenario is a list of segments; segment i covers the samples [s_i, s_i+1) with
/// s_i = round(rate_hz·Σ_{j<i} duration_j) (cumulative rounding: a segment has round(duration·
/// rate) samples ±1 and the boundaries never accumulate error). The attitude is continuous:
///  - tumble: the smooth random rotation of TumbleOptions (Path::smooth): ω(t) = Σ A·sin(2πft+φ)
///    evaluated at the global time t, integrated with smooth_substeps midpoint steps, starting
///    from the attitude the previous segment ended in (the random initial attitude at t = −Δt for
///    the first). A scenario that is one tumble segment reproduces TumbleGenerator sample for
///    sample (same seed, same options, no effects).
///  - still: q_wb,k = q_wb,k−1, ω̄_k = 0: the gyro reads bias + noise, accel and mag are constant
///    plus noise (and plus any time-varying effect).
///  - rotate: about one body axis e at a constant rate ρ through the angle θ, then still for the
///    rest of the segment: q_wb,k = q_wb,s ⊗ Exp(e·φ_k), φ_k = sign(θ)·min(ρ·(k − s + 1)·Δt, |θ|)
///    with q_wb,s the attitude before the segment, so the last of the n = ⌈|θ|·rate/ρ⌉ moving
///    intervals may be partial (a fraction within 1e-9 of a whole step counts as whole), and the
///    gyro of sample k is e·(φ_k − φ_k−1)/Δt. Needs n ≤ the segment's sample count.
/// With `repeat` the list repeats cyclically (the tumble keeps evolving on the global clock, it
/// does not replay); without it the last segment extends beyond the schedule.
///
/// Clocks of the effects
/// ---------------------
/// Magnetic disturbances and the linear hard-iron drift are part of the schedule: their times
/// are on the cycle clock τ = t − cycle·T_cycle (= t without repeat), rounded to whole samples
/// (sample k is inside the window [t0, t0 + d) iff round(t0·rate) ≤ k_cycle < round((t0+d)·rate)),
/// so with `repeat` a disturbance recurs every cycle, and the linear drift alternates direction
/// from cycle to cycle (0 → Δ in even cycles, Δ → 0 in odd ones: continuous and bounded).
/// The random walks and the temperature ramp run on the global clock t.
///
/// Randomness
/// ----------
/// The truth draws (D, b, gyro bias and scale), the path and the accel/mag/gyro white noise use
/// exactly the streams of the tumble simulator (TumbleOptions::seed); each new effect has its own
/// stream, so switching an effect on or off leaves every other draw unchanged.
///
/// Default service scenario (defaultServiceScenario()), at 50 Hz, one cycle of 770 s:
///
///     t [s]     0 ──── 60 ─── 80 ──────────── 140 ─── 170 ─────────────────── 770
///     segment   tumble  still   tumble           still   tumble
///     effects                    ↑ 107.5–112.5 s:         hard iron drifts by 0.2·|F_w|
///                                 disturbance 2·|F_w|     (9.53 µT) linearly over 600 s
///                                 (world-fixed direction)
///
///  - gyro: bias drawn U(±2 deg/s), scale 1 + U(±3 %), white noise 0.1 deg/s per sample
///    (ARW ≈ 0.85 deg/√h at 50 Hz), bias random walk 2·10⁻⁴ deg/s/√s;
///  - temperature: 25 °C ramping to 35 °C over the first hour, then constant, noise 0.02 °C;
///  - accel and mag: the lab's draws (D, b, σ = 5 %), quantised;
///  - repeat = true, duration_s unset: an endless stream; set duration_s to bound it. The drift
///    reaches b + Δ at 770 s (the first sample of the next cycle) and, as every linear drift with
///    repeat, goes back to b over 170–770 s of the next cycle, and so on (bounded over 24 h).
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>
#include <imucal/simulation/tumble.hpp>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace imucal::sim {

enum class SegmentKind : std::uint8_t {
  tumble,  ///< smooth random rotation (TumbleOptions smooth path)
  still,   ///< constant attitude
  rotate,  ///< rotation about one body axis through an angle at a rate, then still
};

[[nodiscard]] constexpr const char* name(SegmentKind k) {
  return k == SegmentKind::tumble ? "tumble" : (k == SegmentKind::still ? "still" : "rotate");
}

struct Segment {
  SegmentKind kind = SegmentKind::tumble;
  double duration_s = 0.0;   ///< length of the segment [s] (>= one sample)
  // --- rotate only ---
  int axis = 0;              ///< body axis of the rotation: 0 = x, 1 = y, 2 = z
  double angle_deg = 0.0;    ///< signed angle θ (right-handed about +axis) [deg]
  double rate_dps = 0.0;     ///< rate ρ while turning (> 0) [deg/s]

  [[nodiscard]] static Segment tumble(double duration_s);
  [[nodiscard]] static Segment still(double duration_s);
  [[nodiscard]] static Segment rotate(int axis, double angle_deg, double rate_dps,
                                      double duration_s);
};

enum class Frame : std::uint8_t { body, world };

/// An extra magnetic field of factor·|F_w| along a fixed direction (a magnet nearby: fixed in the
/// world, or carried along with the device: fixed in the body), in the window [t0, t0 + d).
struct MagDisturbance {
  double t0_s = 0.0;          ///< start on the cycle clock [s]
  double duration_s = 5.0;    ///< d [s]
  double factor = 2.0;        ///< k: |extra field| = k·|F_w| [1]
  Vec3 direction = Vec3::UnitX();  ///< direction (normalised internally; non-zero)
  Frame frame = Frame::world;
};

/// The hard iron moves linearly by delta_uT over [t0, t0 + duration] (cycle clock), then holds.
struct HardIronDrift {
  double t0_s = 0.0;          ///< [s]
  double duration_s = 600.0;  ///< [s]
  Vec3 delta_uT = Vec3::Zero();  ///< total displacement of the bias [µT]
};

/// The hard iron as a first-order Gauss–Markov process per axis (exact discretisation):
///     h_k = φ·h_{k−1} + σ·√(1 − φ²)·ν_k,   φ = exp(−Δt/τ),   h_0 = 0,
/// stationary standard deviation σ, correlation time τ.
struct HardIronWalk {
  double sigma_uT = 0.0;      ///< stationary σ per axis [µT]
  double tau_s = 600.0;       ///< correlation time [s]
};

struct GyroEffects {
  double bias_rrw_dps_per_sqrt_s = 0.0;     ///< σ_rrw of the bias random walk [deg/s/√s]
  /// White rate noise as angle random walk [deg/√h]; when set it replaces the white noise σ of
  /// the gyro truth by ARW/60·√rate_hz [deg/s].
  std::optional<double> arw_deg_per_sqrt_h;
  Vec3 bias_tempco_dps_per_c = Vec3::Zero();  ///< c_T [deg/s/°C]
  double temp_ref_c = 25.0;                   ///< T_ref of c_T [°C]
};

/// T(t) = start + (end − start)·clamp((t − ramp_start)/ramp_duration, 0, 1) (ramp_duration 0:
/// constant start_c), plus white noise; written to Sample::temp_c with Channel::temp.
struct Temperature {
  double start_c = 25.0;
  double end_c = 25.0;
  double ramp_start_s = 0.0;
  double ramp_duration_s = 0.0;
  double noise_c = 0.0;        ///< white noise σ per sample [°C]
};

struct ScenarioOptions {
  /// The sensor model, truth draws, seed, sample rate, quantisation, coverage and smooth-path
  /// parameters. `samples` and `path` are ignored (the tumble segments are the smooth path).
  TumbleOptions base;
  std::vector<Segment> segments;     ///< the timeline (non-empty)
  bool repeat = false;               ///< repeat the segment list cyclically
  /// Length of the stream [s]: totalSamples() = round(duration_s·rate_hz). Unset: one pass of the
  /// segment list, or endless with repeat.
  std::optional<double> duration_s;

  std::vector<MagDisturbance> disturbances;
  std::optional<HardIronDrift> hard_iron_drift;
  std::optional<HardIronWalk> hard_iron_walk;
  GyroEffects gyro;
  std::optional<Temperature> temperature;

  /// Empty when valid, else why not.
  [[nodiscard]] std::optional<std::string> validate() const;
};

/// The default service scenario (timeline in the header comment): tumble, stillness, a
/// disturbance, a drifting hard iron, gyro bias, scale and bias random walk, at 50 Hz, repeating.
[[nodiscard]] ScenarioOptions defaultServiceScenario();

/// The gyro-temperature case (docs/gyro.md, "Gyro bias over temperature"), at 50 Hz: a 60 s
/// tumble then still 30 s, repeating; the temperature ramps from 20 °C to 40 °C over ramp_s
/// starting at 120 s (after the first two tumbles calibrate accel and mag) and then holds, noise
/// 0.02 °C; the gyro bias has the slope c_T = 0.02 deg/s per °C on every axis (T_ref = 20 °C) and
/// no random walk, so that the true bias is β_0 + c_T·(T − 20 °C) exactly; the stream ends 120 s
/// after the ramp. Otherwise the default service scenario's sensors (no disturbance, no drift).
[[nodiscard]] ScenarioOptions temperatureRampScenario(double ramp_s = 1800.0);

/// One sample of a scenario and its truth.
struct ScenarioStep {
  Sample sample;
  Quat q_wb = Quat::Identity();              ///< attitude (body → world)
  Vec3 accel_body_true = Vec3::Zero();       ///< R_bw·g_w [g]
  Vec3 mag_body_true = Vec3::Zero();         ///< R_bw·F_w, the undisturbed field [µT]
  Vec3 omega_body_true_dps = Vec3::Zero();   ///< ω̄_b of this sample [deg/s]
  Vec3 mag_bias_uT = Vec3::Zero();           ///< current hard iron b_m + h_k [µT]
  Vec3 mag_disturbance_body_uT = Vec3::Zero();  ///< d_b,k (0 outside a disturbance) [µT]
  Vec3 gyro_bias_dps = Vec3::Zero();         ///< current gyro bias β_k [deg/s]
  double temp_true_c = 0.0;                  ///< T(t_k) without noise (0 without temperature)
  std::size_t segment = 0;                   ///< index into ScenarioOptions::segments
  std::size_t cycle = 0;                     ///< pass through the segment list (0 without repeat)
  SegmentKind kind = SegmentKind::tumble;
  bool still = false;      ///< the true body rate is exactly zero over this sample's interval
  bool disturbed = false;  ///< a magnetic disturbance is active
};

/// Samples [first, first + count) of one segment within a cycle.
struct SegmentSpan {
  std::size_t first = 0;
  std::size_t count = 0;
};

/// The scenario, one sample at a time in constant memory (no allocation after create()), for
/// streams of any length (24 h at 100 Hz is 8.64 million samples). Move-only.
class ScenarioGenerator {
 public:
  [[nodiscard]] static Result<ScenarioGenerator, std::string> create(const ScenarioOptions& options);

  ScenarioGenerator(ScenarioGenerator&&) noexcept;
  ScenarioGenerator& operator=(ScenarioGenerator&&) noexcept;
  ScenarioGenerator(const ScenarioGenerator&) = delete;
  ScenarioGenerator& operator=(const ScenarioGenerator&) = delete;
  ~ScenarioGenerator();

  /// The next sample (index index() before the call) and its truth. Callable without limit;
  /// done() says when the stated length has been reached.
  [[nodiscard]] ScenarioStep next();
  [[nodiscard]] std::size_t index() const;  ///< number of samples generated so far
  /// round(duration_s·rate) if set; else the samples of one pass, or nullopt with repeat.
  [[nodiscard]] std::optional<std::size_t> totalSamples() const;
  [[nodiscard]] bool done() const;          ///< index() >= totalSamples()
  [[nodiscard]] std::size_t cycleSamples() const;  ///< samples of one pass of the segment list
  [[nodiscard]] const std::vector<SegmentSpan>& spans() const;  ///< per segment, within a cycle

  [[nodiscard]] const SensorTruth& accel() const;
  [[nodiscard]] const SensorTruth& mag() const;    ///< b is the initial hard iron b_m
  /// Initial bias β_0, scale, and the effective white noise σ_g (after any ARW conversion).
  [[nodiscard]] const GyroTruth& gyro() const;
  [[nodiscard]] double rateHz() const;
  /// Bytes held by the generator (its state and every buffer's capacity); constant over a run.
  [[nodiscard]] std::size_t memoryBytes() const;

 private:
  struct Impl;
  explicit ScenarioGenerator(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// White rate noise σ per sample [deg/s] of an angle random walk [deg/√h] at rate_hz:
/// ARW/60·√rate_hz (see the header comment).
[[nodiscard]] double arwToSampleSigmaDps(double arw_deg_per_sqrt_h, double rate_hz);

}  // namespace imucal::sim
