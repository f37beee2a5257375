#pragma once
/// Recursive ellipsoid calibration of an accelerometer or magnetometer, sample by sample, in
/// constant time and memory. Measurements (speed, efficiency against the Cramér–Rao bound, NEES)
/// and the history of the design: docs/online.md.
///
/// Design: recursive adjusted least squares (ALS) on exact sufficient statistics.
/// -------------------------------------------------------------------------------
/// With x = (m − o)/s (a fixed origin o = 0 and scale s, the median |m| of the start window, for
/// conditioning) the surface is the quadric θᵀφ(x) = 0 with
///     φ(x) = (x², y², z², xy, xz, yz, x, y, z, 1).
/// The plain scatter Σ φφᵀ is biased by the noise: for x = x₀ + n, n ~ N(0, σ²I), E[x²] = x₀² + σ²
/// and so on. ALS (Kukush, Markovsky & Van Huffel 2004) replaces every monomial x^a·y^b·z^c of
/// φφᵀ by the product of Hermite polynomials h_a(x)·h_b(y)·h_c(z), whose expectation is exactly
/// x₀^a·y₀^b·z₀^c:
///     h₀ = 1, h₁ = x, h₂ = x² − σ², h₃ = x³ − 3σ²x, h₄ = x⁴ − 6σ²x² + 3σ⁴.
/// The corrected scatter is then a polynomial in σ²,
///     Ψ(σ²) = Ψ₀ + σ²·Ψ₁ + σ⁴·Ψ₂,
/// whose entries are linear in the 35 power sums M_abc = Σ w_i·x_i^a·y_i^b·z_i^c (a+b+c ≤ 4):
/// these are the only state the estimator accumulates per sample (about 100 flops). The estimate
/// is the null vector of Ψ(σ̂²) at the smallest σ̂² ≥ 0 that makes it singular. Cold start (the
/// first solve, or when the warm start below fails): the generalised eigenproblem
/// −Ψ₁·v = μ·Ψ₀·v (σ̂² = 1/μ_max), then Newton steps on the smallest eigenvalue of the full Ψ(σ²).
/// Warm start (every later solve; no eigendecomposition): from the last (σ̂², v̂), the Rayleigh
/// functional iteration of the quadratic eigenproblem — σ² the smallest positive root of
/// vᵀΨ₀v + σ²·vᵀΨ₁v + σ⁴·vᵀΨ₂v = 0 for the current v, then one inverse-iteration step
/// v ← Ψ(σ²)⁻¹·(Ψ₁ + 2σ²Ψ₂)·v by LDLT — until v and σ² settle (2–3 steps); accepted only if
/// Ψ(σ²·(1 − 10⁻⁶)) is positive definite (Cholesky), i.e. no smaller σ² is a root.
/// The noise level σ̂ comes out of the same solve. A and b
/// follow from the quadric: (x − c)ᵀQ(x − c) = k, T = (Q/k)^½ (symmetric, as the batch mle), so
/// the result is comparable with fitEllipsoid's mle.
///
/// Covariance: the information of the geometric residual r ≈ f/|∇f| comes from the same
/// statistics at every solve, Σ ∂r∂rᵀ ≈ Jᵀ·Ψ(σ̂²)·J / mean|∇f|² with J = ∂θ_alg/∂θ at the current
/// estimate (so it is never linearised at an old one), and Cov = σ̂²·(Σ ∂r∂rᵀ)⁻¹ (solved, not
/// inverted). Weighting every sample by the mean |∇f|² instead of its own is exact for a sphere
/// and off by the relative spread of |∇f|² (a few % for the lab's distortions).
/// That is the first-order term only. The ALS is not the ML estimate, and its estimating function
/// Σ Ψ_i(σ̂²)·a has, per sample, the exact variance Σ_{α≠0} σ^{2|α|}/α!·∂^α(φf)·∂^α(φf)ᵀ at the
/// noise-free point (Hermite expansion of exp(−σ²Δ/2)[φf]); its σ⁴ term
///     G = σ⁴/2·Σ_jk Σ_i ∂_j∂_k(φf)·∂_j∂_k(φf)ᵀ
/// is a polynomial of degree 4 in the points, so it comes from the same corrected moments, and σ̂²
/// is estimated from the same data (the projection P = I − Ψ′a·aᵀ/(aᵀΨ′a), Ψ′ = ∂Ψ/∂σ²). So
///     Cov = σ̂²·info⁻¹ + info⁻¹·Π·JᵀP·G·PᵀJ·Πᵀ·info⁻¹ / mean|∇f|⁴
/// (Π = I, or the projection on the determined directions below). The σ⁴ term grows relative to
/// the first as σ² and matters where the first-order information is small (the bias along the
/// axis of a hemisphere; docs/online.md). The σ⁶, σ⁸ terms are left out (0.3 % of the variance at
/// σ = 5 %).
///
/// Robustness:
///  - Non-finite: a sample with a NaN or Inf, a component beyond 10³⁰⁰, or one whose power sums
///    would leave the double range is rejected (rejected_nonfinite) before anything changes, so
///    the state is bit-identical. The last test is exact and O(1): |x^a·y^b·z^c| ≤ 1 + x⁴ + y⁴ + z⁴
///    for a + b + c ≤ 4, so every power sum is at most W + M₄₀₀ + M₀₄₀ + M₀₀₄; the sample is taken
///    only if that bound stays below 10³⁰⁰ after it (|m| about 10⁷⁵ times the start window's
///    median |m|). A solve whose estimate is not finite or whose covariance is not positive
///    definite (Cholesky) is refused and counted as a failed solve; the last estimate stays.
///  - Robust start. The power sums cannot forget an outlier (a 10¹⁰ sample adds 10⁴⁰ to Σx⁴), so
///    nothing is accumulated before the data say what an outlier is. The first `min_samples`
///    moving samples are held (the start window); then c₀ = their coordinate-wise median,
///    d_i = |m_i − c₀| and every sample with d_i > `start_spread`·median(d) is an outlier
///    (counted in rejected_gate). Both medians have a breakdown point of 50 %, so any minority
///    of outliers, however large, moves neither; a clean window spans an arc of the ellipsoid,
///    whose distances from its median point are within about twice their median. The rest are
///    accumulated at once (origin 0, scale the median |m| of the kept samples) and solved; while
///    that solve finds no ellipsoid the window keeps growing and is solved again every 25
///    samples (at most kMaxStartWindow samples, then the samples are taken as they are).
///    Until the estimate is calibrated (the gate below then takes over) a magnitude gate rejects
///    a sample with |m| > `magnitude_gate`·max(s, RMS|m|) or |m| < 0.01·RMS|m|, s the start
///    window's median |m| and RMS over the accepted samples (from M₂₀₀ + M₀₂₀ + M₀₀₂). A clean
///    sample has |b| − R ≤ |m| ≤ |b| + R, so the ratio to the RMS stays near 1 unless the bias is
///    close to the radius: over the efficiency study's 1600 runs clean samples reached 2.6 and
///    0.034, a sample 10 radii off 4.8 or more. A gate on the early estimate itself would not do:
///    before calibration its fit can be so far off that a point 10 radii away has |T̂(m − b̂)| ≈ 1,
///    and clean samples reached 15 predicted standard deviations. The magnitude gate acts before
///    the stillness test (whose threshold comes from the estimate it distrusts) and counts
///    towards `reset_after_gated`, so a wrong start (e.g. the first seconds scaled ×10⁶) ends in
///    a restart on the clean data instead of lasting. Effect, measured on the 60 s tumble
///    (tests OnlineEllipsoidRobustStart): one 10¹⁰ or 10-radius sample anywhere moves b and T by
///    < 0.06 of their std (before: up to 3·10⁴); 10 % of the samples ×10⁶ by < 0.75 std.
///    docs/online.md, Robust start.
///  - No excitation: a sliding window compares the mean of the last `still_window` samples with
///    the mean of the window before; when they differ by less than `still_sigmas` standard errors
///    (σ̂·√(2/W)) the attitude is not changing and the sample is not accumulated (counted as
///    still). Forgetting (below) advances only with accepted samples, so the statistics neither
///    drift nor fade while the sensor rests.
///  - Outliers (a magnet nearby): once the estimate is calibrated, a sample whose residual r
///    exceeds `gate_sigmas` times its predicted standard deviation √(σ̂² + gᵀ·Cov·g) (or is NaN)
///    is rejected and counted; the statistics are untouched. With z = T·(m − b), r = (|z| − 1)/|T·ẑ| and
///    |T·ẑ| ≥ λ_min(T), so (|z| − 1)² < k²·σ̂²·λ_min(T)² passes the gate for certain: only the
///    other samples (outliers and a few per mille of clean ones) pay for g and gᵀ·Cov·g. The
///    decisions are exactly those of the full gate.
///  - A changed sensor (re-magnetised): `reset_after_gated` gated samples in a row restart the
///    estimator from nothing, with the reason in the estimate. A step of the hard iron that
///    leaves most samples inside the gate is caught by a change detector on the residual level:
///    once calibrated, for every sample that passes the gate, e = r²/σ̂² (E[e] ≈ 1 while the
///    calibration holds, r²/σ̂² ~ χ²(1)) feeds the CUSUM (Page 1954)
///        S ← max(0, S + e − change_level),   S > change_threshold ⇒ restart, with the reason,
///    (defaults 3 and 100: a clean stream needs several consecutive residuals beyond 4–5 σ̂ to
///    reach 100; a bias step of Δ raises E[e] by about |Δ|²/(3σ̂²) and fires within a second for
///    |Δ| = 10·σ̂). Gated samples do not feed it, so a passing disturbance only meets the gate.
///    An alarm is confirmed before the estimator restarts (`change_confirm`, `change_confirm_cells`):
///    on real hand-held data the residuals are correlated (a region of directions where the real
///    sensor is 3–4 σ̂ off the ellipsoid, readings held twice by a slower sensor) and the CUSUM
///    sums 100 from one to five direction cells while the calibration still holds. So the next
///    100 samples that pass the gate, from at least 6 of the 54 direction cells, are collected;
///    the alarm stands when their median r²/σ̂² exceeds change_level (a changed sensor disagrees
///    on most samples: the median is about |Δ|²/(4σ̂²); clean data give 0.45), else it is dismissed
///    and the CUSUM starts again. The median is judged against the larger of σ̂² and the window's
///    own noise level: the window's signed residuals ρ = r/σ̂ are fitted by a bias step δ
///    (ρ ≈ −n̂ᵀ·δ/σ̂, n̂ the ellipsoid's unit normal; least squares from 11 running sums), and what
///    the step leaves unexplained, per degree of freedom, is σ̂_w²/σ̂². A moved bias is explained
///    by the step (σ̂_w ≈ σ̂, the test as before); a stream that only got noisier (a harder-shaking
///    hand: jsantiago's accelerometer at 705 s, σ̂ 0.10 → 0.25 g) is not, and its median over σ̂_w²
///    is the clean 0.45. A change of the radius alone (a field of another strength, same hard
///    iron) is not a step either and is not confirmed: the directions stay right. A window that reaches kMaxChangeConfirm samples in fewer cells
///    is dismissed. Solves go on meanwhile, so a calibration accepted during the window may
///    already hold a few samples of a changed sensor (holding the solves instead was tried: on the
///    whole jsantiago log the magnetometer then restarted 6 times instead of 3, the confirmations
///    judged against a staler σ̂). The confirmation delays a restart by the window (0.86 → 3.7 s
///    for the 0.5·|F| step of the tests). docs/online.md, Restarts on real data.
///  - Drift: exponential forgetting with time constant `forgetting_time_s` of accepted time
///    (infinite by default), so a slowly drifting hard iron is tracked. The reported bias
///    covariance includes the drift since the data that determine the estimate: the bias is
///    modelled per axis as a Gauss–Markov process with Var(b(t) − b(s)) = 2·S²·(1 − e^{−|t−s|/τ_c}),
///    S = `bias_wander`·radius, τ_c = 2·wander²/walk² (a random walk of density `bias_walk` for
///    |t − s| ≪ τ_c, bounded by 2·S²). For the estimate ≈ Σ w_i·b(t_i)/W (weights w_i of the
///    accepted samples at ages a_i, W = Σ w_i) the error against the bias now has the variance
///        S²·G/W²,  G = Σ_ij w_i·w_j·(1 − e^{−a_i/τ_c} − e^{−a_j/τ_c} + e^{−|a_i − a_j|/τ_c}),
///    kept in O(1) per sample with E = Σ w_i·e^{−a_i/τ_c}: every sample (still or gated too, as
///    time passes for the hard iron) ages the data by dt, G += 2·W·E·(1 − e^{−dt/τ_c}) and
///    E ← E·e^{−dt/τ_c}; an accepted one forgets (G ← d²·G, E ← d·E, d the decay) and joins at
///    age 0 (E += 1; G unchanged). The bias block of the covariance gets S²·G/W² on its diagonal
///    at every solve and, while no sample is accepted, whenever it grew by 1 % of the smallest bias
///    variance (then `revision()` changes, so a consumer can take the new covariance). Bounded:
///    G/W² ≤ 2, however long the sensor rests, so the no-excitation covariance stays bounded.
///    With forgetting, σ̂²·info⁻¹ from the decayed moments is already W/Σw² (2 in steady state)
///    times the static covariance of the weighted estimate: that excess equals the lag error of
///    a random walk of density (bias std)/√τ_f, for which exponential forgetting at τ_f is the
///    steady-state Kalman filter; `bias_walk` adds what the forgetting does not account for.
///  - Partial coverage: the prior is 14 pseudo-observations (points on a prior ellipsoid, total
///    weight `prior_weight` samples; by default a sphere about 0 whose radius is the RMS |m| of the
///    data). At every solve a determinacy test compares, at the ALS estimate, the noise-corrected
///    information H_c = Jᵀ·Ψ(σ̂²)·J/mean|∇f|² with the raw one H_raw = Jᵀ·Ψ₀·J/mean|∇f|²: the
///    generalised eigenvalues λ of H_c·u = λ·(H_raw + L_p)·u are the signal fraction of the
///    information along u (≈ 1 where the motion determines the parameters, 0 ± O(√(2/N)) along
///    the axis of a planar rotation). If H_c − κ·(H_raw + L_p) is positive definite (Cholesky),
///    κ = max(0.1, 10·√(2/N)), every direction is determined and the ALS estimate stands.
///    Otherwise Gauss–Newton (at most 10 % of the size per step, T kept positive definite), from
///    the last estimate or the prior, minimises ½Σr² restricted to the determined directions
///    K = {λ ≥ κ} plus ½Σ w·r_p² of the prior points:
///        H̃ = B·V_K·diag(λ_K)·V_Kᵀ·B,  g̃ = B·V_K·V_Kᵀ·∇,  (H̃ + L_p)·δ = −(g̃ + g_p),
///    B = H_raw + L_p, V the B-orthonormal eigenvectors, ∇ = Jᵀ·Ψ(σ̂²)·a(θ)/mean|∇f|², L_p and g_p
///    the prior points' information and gradient. So the parameters the data cannot observe stay
///    at the prior, with the prior's (large) standard deviation, Cov = σ̂²·(H̃ + L_p)⁻¹, and the
///    state stays out of `calibrated`. Coverage is the smaller of the fraction of 54 direction
///    cells (a cube map of the corrected direction T·(m − b)) that hold at least
///    `coverage_min_weight` samples and 3·λ_min of the second moment of the corrected directions
///    (computed from the statistics at each solve: 1 for a sphere or a hemisphere, near 0 for a
///    circle or a thin band).
#include <imucal/estimator/coverage.hpp>
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/ellipsoid_mle.hpp>
#include <imucal/estimator/types.hpp>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace imucal {

struct OnlineEllipsoidOptions {
  /// The largest still_window: the stillness ring holds 2·kMaxStillWindow samples.
  static constexpr int kMaxStillWindow = 256;
  /// The largest start window (min_samples) and the most samples held while the first solves fail.
  static constexpr int kMaxStartWindow = 512;

  double radius = 1.0;              ///< radius of the corrected vectors [radius unit]
  double forgetting_time_s = 0.0;   ///< time constant of forgetting [s of accepted data]; 0 = none
  int still_window = 25;            ///< samples per window of the stillness test (2..kMaxStillWindow)
  double still_sigmas = 4.0;        ///< stillness threshold in standard errors of a window mean
  double gate_sigmas = 5.0;         ///< innovation gate [standard deviations]; 0 disables
  int solve_interval = 100;         ///< re-solve after this many accepted samples
  /// Moving samples of the start window (held, then accumulated at once, header comment Robust
  /// start): the first solve is on them (10..kMaxStartWindow) [samples].
  int min_samples = 50;
  /// Start window: a sample farther from the window's coordinate-wise median than this many
  /// times the median of those distances is an outlier (> 1) [1].
  double start_spread = 5.0;
  /// Before the estimate is calibrated: a sample whose magnitude |m| exceeds this many times the
  /// larger of the start window's median |m| and the RMS |m| of the accepted samples is an
  /// outlier (header comment, Robust start; 0 disables) [1].
  double magnitude_gate = 4.0;
  double initial_noise_fraction = 0.05;  ///< σ guess before the first solve, fraction of |m|
  double prior_weight = 0.01;       ///< total weight of the prior, in samples (> 0)
  std::optional<EllipsoidCalibration> prior;  ///< prior ellipsoid; default: a sphere about 0
  double calibrated_bias_std = 0.02;  ///< calibrated when every bias std < this × radius in sensor units
  double calibrated_coverage = 0.5;   ///< ... and coverage at least this
  double coverage_min_weight = 3.0;  ///< a direction cell is seen from this weight on [samples]
  /// This many samples in a row failing the gate mean the sensor changed (re-magnetised): the
  /// estimator starts again [samples].
  int reset_after_gated = 500;
  /// Change detector: once calibrated, the CUSUM S ← max(0, S + r²/σ̂² − change_level) over the
  /// samples that pass the gate; S > change_threshold means the sensor changed and the estimator
  /// starts again. change_level is the mean r²/σ̂² it detects (1 when the calibration holds);
  /// 0 disables the detector.
  double change_level = 3.0;
  double change_threshold = 100.0;
  /// When the CUSUM fires, the change must be confirmed before the estimator restarts: over the
  /// next `change_confirm` samples that pass the gate the median of r²/σ̂² must exceed
  /// change_level (header comment, A changed sensor). Meanwhile the calibration stays as it is.
  /// 0 restarts at once (no confirmation) [samples, at most kMaxChangeConfirm].
  int change_confirm = 100;
  /// ... and they must come from at least this many of the 54 direction cells (a misfit of one
  /// region of directions is not a changed sensor); a window that reaches kMaxChangeConfirm
  /// samples with fewer dismisses the alarm [cells, 1..54].
  int change_confirm_cells = 6;
  static constexpr int kMaxChangeConfirm = 512;
  /// Drift of the bias (hard iron, or an accelerometer's thermal offset) as a Gauss–Markov
  /// process: a random walk of density `bias_walk` per axis at short times, bounded by the
  /// stationary std `bias_wander` (correlation time τ_c = 2·wander²/walk²). Both in units of
  /// the fitted radius (the field for a magnetometer, g for an accelerometer). The reported bias
  /// covariance adds the drift since the data that determine the estimate (header comment,
  /// Drift). 0 = no drift model. Defaults: 2·10⁻⁵/√s and 0.005 (about 1 mg or 0.06 µT per hour
  /// of data age, never more than 0.7 % of the radius; τ_c ≈ 35 h).
  double bias_walk = 2e-5;     ///< [radius/√s]
  double bias_wander = 0.005;  ///< [radius]

  /// Empty when valid, else why not (naming the option).
  [[nodiscard]] std::optional<std::string> validate() const;
};

enum class UpdateStatus : std::uint8_t {
  applied,             ///< accumulated into the statistics
  /// A NaN or Inf component, a value whose power sums would leave the double range (header
  /// comment, Non-finite), or a non-increasing time stamp.
  rejected_nonfinite,
  rejected_still,      ///< the attitude is not changing: no new information
  rejected_gate,       ///< the residual failed the innovation gate (an outlier)
  rejected_change,     ///< the change detector fired on this sample: the estimator restarted
  /// Held in the start window: accumulated, or rejected as an outlier (counted in rejected_gate),
  /// when the window is solved.
  held,
};
[[nodiscard]] const char* name(UpdateStatus s);

enum class OnlineState : std::uint8_t {
  collecting,  ///< no estimate yet
  converging,  ///< an estimate, not yet good enough to publish
  calibrated,  ///< bias std and coverage meet the thresholds
};
[[nodiscard]] const char* name(OnlineState s);

/// Why an OnlineEllipsoid started again from nothing.
enum class RestartCause : std::uint8_t {
  gate_run,  ///< reset_after_gated samples in a row failed the gate (re-magnetised, remounted)
  change,    ///< the change detector (CUSUM of r²/σ̂²) fired: new data disagree with the calibration
  diverged,  ///< the estimate could not be kept (a solve that stays non-finite or indefinite)
};
/// A short stable name ("gate_run", "change", "diverged") for status, traces and JSON.
[[nodiscard]] const char* name(RestartCause c);

/// One restart: when (the stamp of the sample that caused it), why, and in words.
struct RestartEvent {
  std::int64_t t_ns = 0;                      ///< stamp of the sample that caused it [ns]
  RestartCause cause = RestartCause::gate_run;
  std::string reason;                         ///< in words, with the figures that decided it
};

struct OnlineCounters {
  std::uint64_t applied = 0;
  std::uint64_t rejected_nonfinite = 0;
  std::uint64_t rejected_still = 0;
  std::uint64_t rejected_gate = 0;  ///< by the gate, the magnitude gate or the start window
  std::uint64_t solves = 0;
  std::uint64_t failed_solves = 0;
  std::uint64_t restarts = 0;  ///< by the gate run or the change detector
  /// Between solves: the drift variance grew (no accepted samples) and the covariance with it.
  std::uint64_t drift_refreshes = 0;
};

struct OnlineEstimate {
  OnlineState state = OnlineState::collecting;
  EllipsoidCalibration cal;         ///< corrected = A·(m − b)
  Mat9 covariance = Mat9::Zero();   ///< of θ = (b, T) as in packEllipsoid [sensor units]
  Vec3 bias_std = Vec3::Zero();     ///< [sensor unit]
  double noise_sigma = 0.0;         ///< σ̂ [sensor unit]
  /// min(fraction of the 54 direction cells seen, 3·λ_min of the corrected directions' second
  /// moment) [0, 1] (header comment, Partial coverage).
  double coverage = 0.0;
  double samples = 0.0;             ///< effective number of accepted samples (after forgetting)
  std::string reason;               ///< why the state is what it is, in words
};

/// Everything an OnlineEllipsoid has accumulated, as plain values, so that a caller can persist a
/// running estimator (OnlineEllipsoid::saveState / restoreState). Restored into an estimator built
/// with the same options, the estimator continues exactly as the saved one would have.
struct OnlineEllipsoidState {
  bool initialised = false;            ///< the start window is solved (origin and scale chosen)
  std::vector<Vec3> start;             ///< the start window's samples held so far [sensor unit]
  Vec3 origin = Vec3::Zero();          ///< o of x = (m − o)/s [sensor unit]
  double scale = 1.0;                  ///< s [sensor unit]
  std::array<double, 35> moments{};    ///< power sums, scaled frame
  std::uint64_t gated_in_a_row = 0;
  bool undetermined = false;
  double direction_spread = 0.0;
  double weight_sum = 0.0;
  std::int64_t last_t_ns = 0;
  bool have_t = false;
  std::uint64_t since_solve = 0;
  /// Stillness ring: its first ring_count slots as stored (at most 2·still_window), the next
  /// slot and the running sums of both windows.
  std::vector<Vec3> ring;
  int ring_head = 0;
  Vec3 sum_recent = Vec3::Zero();
  Vec3 sum_older = Vec3::Zero();
  std::array<double, 54> cells{};      ///< direction cells' weights
  bool have_estimate = false;
  Vec9 theta = Vec9::Zero();           ///< (b, T) of the latest estimate
  double s2_last = 0.0;
  Vec10 v_last = Vec10::Zero();
  double gate_fast_sq = 0.0;
  double s2_sensor = 1.0;
  double change_cusum = 0.0;
  double drift_e = 0.0;    ///< Σ w·e^{−age/τ_c} of the bias drift model
  double drift_g = 0.0;    ///< Σ_ij w_i·w_j·(1 − e^{−a_i/τ_c} − e^{−a_j/τ_c} + e^{−|a_i − a_j|/τ_c})
  double drift_var = 0.0;  ///< drift variance in the reported covariance [sensor unit²]
  OnlineEstimate estimate;
  OnlineCounters counters;
  std::optional<RestartEvent> last_restart;  ///< the latest restart, if any
  /// A change being confirmed: the stamp of the sample the CUSUM fired on (none: no check
  /// running), the CUSUM it reached, r²/σ̂² of the samples since and their direction cells (bits).
  std::optional<std::int64_t> change_suspect_t_ns;
  double change_peak = 0.0;
  std::vector<double> change_window;
  std::uint64_t change_cells = 0;
  /// The window's sums for its own noise level (OnlineEllipsoid::changeNoiseRatio): count,
  /// Σ n̂n̂ᵀ (xx, xy, xz, yy, yz, zz), Σ n̂·ρ, Σ ρ² (ρ = r/σ̂, n̂ the ellipsoid's normal). A state
  /// without them (zeros) while a check is pending judges that window against σ̂ alone.
  std::array<double, 11> change_fit{};
};

class OnlineEllipsoid {
 public:
  /// The way to make one: fails with the reason (naming the option) when the options are invalid.
  [[nodiscard]] static Result<OnlineEllipsoid, std::string> create(
      const OnlineEllipsoidOptions& options = {});
  /// Precondition: options.validate() is empty (asserted in Debug builds; an invalid
  /// still_window would index past the stillness ring). Prefer create(), which checks.
  explicit OnlineEllipsoid(const OnlineEllipsoidOptions& options = {});

  /// One measurement m [sensor unit] at time t_ns [ns]. O(1); re-solves every solve_interval
  /// accepted samples (a 10×10 eigenproblem).
  UpdateStatus update(const Vec3& m, std::int64_t t_ns);

  /// The latest estimate (solved at the last interval). Call solve() first for a fresh one.
  [[nodiscard]] const OnlineEstimate& estimate() const { return estimate_; }
  /// Solves now from the statistics so far; false when there is not yet an ellipsoid.
  bool solve();

  [[nodiscard]] const OnlineCounters& counters() const { return counters_; }
  /// The latest restart, if there was one (counters().restarts counts them all). A caller that
  /// reports events compares counters().restarts with the count it saw last.
  [[nodiscard]] const std::optional<RestartEvent>& lastRestart() const { return last_restart_; }
  /// Changes whenever the estimate or its covariance changed (a solve, or the drift variance
  /// growing while no sample is accepted): hand the calibration on when it differs.
  [[nodiscard]] std::uint64_t revision() const { return counters_.solves + counters_.drift_refreshes; }
  /// The latest estimate as a fit result (residual_rms left 0: it needs the data); fails with the
  /// estimate's reason while there is none.
  [[nodiscard]] Result<EllipsoidFit, FitError> fit() const;
  [[nodiscard]] const OnlineEllipsoidOptions& options() const { return opt_; }

  /// Everything accumulated so far, as plain values (to persist a running estimator).
  [[nodiscard]] OnlineEllipsoidState saveState() const;
  /// Continues from a saved state. The estimator must have been built with the options the
  /// state was saved under. The state is checked first (sizes, finite values, ranges, a positive
  /// definite T); when it does not hold, *this is left untouched and the reason returned.
  [[nodiscard]] std::optional<std::string> restoreState(const OnlineEllipsoidState& s);

 private:
  static constexpr int kMoments = 35;
  static constexpr int kWindow = OnlineEllipsoidOptions::kMaxStillWindow;
  static constexpr int kCells = kDirectionCells;

  void accumulate(const Vec3& x_scaled, double weight, double decay);
  /// Accumulating x (scaled frame) after forgetting by decay keeps every power sum finite.
  [[nodiscard]] bool powerSumsStayFinite(const Vec3& x_scaled, double decay) const;
  /// Holds a moving sample of the start window; solves the window when it is complete.
  UpdateStatus hold(const Vec3& m);
  /// The robust start (header comment): outliers of the window out, the rest accumulated, solved.
  void solveStartWindow();
  bool stillNow(const Vec3& m);
  double sigmaGuess() const;
  void updateCoverage(const Vec3& m, double decay);
  void refreshState();
  bool solveOnce();
  static bool coldNullVector(const std::array<Mat10, 3>& psi, double& s2, Vec10& v);
  bool refineNullVector(const std::array<Mat10, 3>& psi, double& s2, Vec10& v) const;
  void restart(RestartCause cause, std::int64_t t_ns, const std::string& why);
  void ageDrift(double dt_s);
  [[nodiscard]] double driftVariance() const;
  void applyDrift(double v);
  [[nodiscard]] Vec10 algebraicOf(const Vec9& theta) const;
  [[nodiscard]] static Vec9 priorTheta(const EllipsoidCalibration& prior);
  /// At θ: H = Σ∂r∂rᵀ from the corrected scatter Ψ(σ̂²), H_raw the same from the raw scatter, and
  /// the gradient ∇ = Σ r·∂r/∂θ of the corrected data term.
  using Jacobian = Eigen::Matrix<double, 10, 9>;
  void dataTerms(const Vec9& theta, const Mat10& psi, const Mat10& psi_raw, double s2, Mat9& H,
                 Mat9& H_raw, Vec9& grad, Jacobian* J = nullptr, double* grad2 = nullptr) const;
  /// The σ⁴ term of the covariance of the estimating function Σ Ψ_i(σ̂²)·a(θ), projected by Jᵀ
  /// (see the header comment, Covariance).
  [[nodiscard]] Mat9 secondOrderNoise(const Vec9& theta, const Jacobian& J, const Mat10& psi_data,
                                      const std::array<Mat10, 3>& psi_parts, double s2, double grad2) const;

  OnlineEllipsoidOptions opt_;
  bool initialised_ = false;       ///< the start window is solved
  std::vector<Vec3> start_;        ///< the start window held so far (emptied once solved)
  Vec3 origin_ = Vec3::Zero();  ///< o of x = (m − o)/s
  double scale_ = 1.0;          ///< s
  double inv_scale_ = 1.0;      ///< 1/s
  std::array<double, kMoments> moments_{};  ///< Σ w·x^a y^b z^c, scaled frame
  std::uint64_t gated_in_a_row_ = 0;
  bool undetermined_ = false;      ///< the information was singular at the last solve
  double direction_spread_ = 0.0;  ///< 3·λ_min of the corrected directions' second moment
  double weight_sum_ = 0.0;     ///< Σ w (effective samples)
  std::int64_t last_t_ns_ = 0;
  bool have_t_ = false;
  std::uint64_t since_solve_ = 0;

  // Stillness: ring of the last 2W samples with running sums of both windows.
  std::array<Vec3, 2 * kWindow> ring_{};
  int ring_count_ = 0;
  int ring_head_ = 0;
  Vec3 sum_recent_ = Vec3::Zero();
  Vec3 sum_older_ = Vec3::Zero();

  std::array<double, kCells> cells_{};

  bool have_estimate_ = false;
  Vec9 theta_ = Vec9::Zero();   ///< (b, T) of the latest estimate, sensor units
  Mat3 T_ = Mat3::Identity();   ///< T of theta_ (corrected = radius·T·(m − b))
  double s2_last_ = 0.0;        ///< σ̂² of the last solve, scaled frame (warm start)
  Vec10 v_last_ = Vec10::Zero();  ///< null vector of the last solve (warm start)
  /// k²·σ̂²·λ_min(T)²: below it a squared |z| − 1 passes the gate for certain.
  double gate_fast_sq_ = 0.0;
  double still_threshold_sq_ = -1.0;  ///< cached stillness threshold (< 0: recompute)
  double s2_sensor_ = 1.0;      ///< σ̂² of the last solve [sensor unit²]
  double change_cusum_ = 0.0;   ///< CUSUM of r²/σ̂² − change_level
  // Bias drift (Gauss–Markov): E = Σ w·e^{−age/τ_c}, G as in OnlineEllipsoidState; the drift
  // variance is wander²·G/W². drift_var_ is the part in the reported covariance.
  double drift_e_ = 0.0;
  double drift_g_ = 0.0;
  double drift_var_ = 0.0;
  double drift_dt_ = -1.0;           ///< dt of the cached 1 − e^{−dt/τ_c}
  double drift_one_minus_g_ = 0.0;
  Vec3 bias_var_base_ = Vec3::Zero();  ///< bias variances of the last solve, without the drift
  double drift_scale_sq_ = 0.0;      ///< (wander·sensor radius)² of the last solve [sensor unit²]
  OnlineEstimate estimate_;
  OnlineCounters counters_;
  std::optional<RestartEvent> last_restart_;
  // Change confirmation (OnlineEllipsoidOptions::change_confirm): as in OnlineEllipsoidState.
  std::optional<std::int64_t> change_suspect_t_ns_;
  double change_peak_ = 0.0;
  std::array<double, OnlineEllipsoidOptions::kMaxChangeConfirm> change_window_{};
  int change_count_ = 0;
  std::uint64_t change_cells_ = 0;
  std::array<double, 11> change_fit_{};  ///< as OnlineEllipsoidState::change_fit
  /// Fewer samples in change_fit_ than this: the window is judged against σ̂ alone.
  static constexpr double kMinChangeFit = 20.0;
  /// (ρ, n̂) of a calibrated sample z = T·(m − b), |z| = zn: ρ = r/σ̂ its signed residual, n̂ the
  /// unit normal of the ellipsoid there (−∂r/∂b).
  [[nodiscard]] Vec4 changeTerms(const Vec3& z, double zn) const;
  /// σ̂_w²/σ̂² of the confirmation window after fitting it a bias step, at least 1 (header
  /// comment, A changed sensor).
  [[nodiscard]] double changeNoiseRatio() const;
  /// Feeds r²/σ̂² of a sample that passed the gate (and its (ρ, n̂), changeTerms) to the change
  /// confirmation; true when it confirmed the change and the estimator restarted.
  bool confirmChange(double e, int cell, std::int64_t t_ns, const Vec4& terms);
};

}  // namespace imucal
