#pragma once
/// The online estimators of one IMU, run sample by sample: the accelerometer and magnetometer
/// ellipsoids (recursive ALS, online_ellipsoid.hpp) and the gyro filter (attitude, bias, scale,
/// frame misalignments, gyro_filter.hpp). The gyro filter starts once the accelerometer (and the
/// magnetometer, when there is one) is calibrated, and is first given the samples held since the
/// start (a bounded buffer, OnlineSettings::gyro_replay_s: the ~20 s before the calibrations
/// arrive hold a third of a minute's information on the bias, docs/online_gyro.md); every new
/// ellipsoid solve is handed over to it. update() says what changed, so that a caller (the
/// service, a trace) never re-derives it from the estimators' counters.
#include <imucal/estimator/gyro_filter.hpp>
#include <imucal/estimator/gyro_temperature.hpp>
#include <imucal/estimator/online_ellipsoid.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace imucal {

struct OnlineSettings {
  double accel_radius = 1.0;  ///< |corrected accel| [g]
  double mag_radius = 1.0;    ///< |corrected mag| [µT], or 1 (field units)
  double rate_hz = 50.0;      ///< for logs without a time column; sizes the stillness window [Hz]
  double forgetting_time_s = 0.0;  ///< OnlineEllipsoidOptions::forgetting_time_s [s] (0: none)
  double gyro_noise_dps = 0.1;     ///< white gyro noise σ per sample given to the gyro filter [deg/s]
  /// The samples of the last this many seconds (at rate_hz, at most kMaxHeldSamples) are held
  /// until the gyro filter starts, which then runs over them first (0: none) [s]. The buffer
  /// grows with the samples up to that size (56 bytes a sample: 168 kB at 50 Hz) and is freed when
  /// the filter starts.
  double gyro_replay_s = 60.0;
  static constexpr std::size_t kMaxHeldSamples = 8192;
  /// The magnetometer's hard-iron drift model (OnlineEllipsoidOptions::bias_walk, bias_wander);
  /// the accelerometer keeps the estimator's defaults.
  double mag_bias_walk = OnlineEllipsoidOptions{}.bias_walk;      ///< [field/√s]
  double mag_bias_wander = OnlineEllipsoidOptions{}.bias_wander;  ///< [field]
  /// The gyro bias over temperature (gyro_temperature.hpp): learnt once the gyro filter runs and
  /// the samples carry a temperature; off, the filter's random-walk bias alone follows it.
  bool gyro_temperature = true;
  GyroTemperatureOptions gyro_temperature_options;

  /// Why these settings cannot run (a radius, rate or noise that is not a finite positive
  /// number, a negative forgetting time or drift, or ellipsoid options they make invalid), or
  /// nothing when they can.
  [[nodiscard]] std::optional<std::string> validate() const;
  /// The options of the accelerometer's and the magnetometer's ellipsoid.
  [[nodiscard]] OnlineEllipsoidOptions accelOptions() const;
  [[nodiscard]] OnlineEllipsoidOptions magOptions() const;
};

struct OnlineRun {
  std::optional<OnlineEllipsoid> accel;
  std::optional<OnlineEllipsoid> mag;
  std::optional<GyroFilter> gyro;
  /// The gyro bias over temperature; the gyro filter's input is pre-corrected by it.
  std::optional<GyroTemperature> gyro_temp;
  /// Index of the sample with which the gyro filter was created (it was first given the samples
  /// held before it, OnlineSettings::gyro_replay_s).
  std::int64_t gyro_start_sample = -1;
};

/// What one OnlinePipeline::update() changed.
struct PipelineChanges {
  /// By Sensor (accel, mag; gyro unused): the ellipsoid solved anew, restarted, or its drift
  /// model grew the covariance at rest (OnlineEllipsoid::revision() or counters().restarts moved).
  std::array<bool, 3> ellipsoid{};
  /// By Sensor (accel, mag): the ellipsoid restarted on this sample (counters().restarts moved;
  /// its lastRestart() says when and why). A restart also sets `ellipsoid`.
  std::array<bool, 3> restart{};
  bool gyro_started = false;   ///< the gyro filter was created by this sample
  bool gyro_handover = false;  ///< a new accel or mag calibration was handed to the gyro filter
  [[nodiscard]] bool changed(Sensor s) const { return ellipsoid[static_cast<std::size_t>(s)]; }
  [[nodiscard]] bool restarted(Sensor s) const { return restart[static_cast<std::size_t>(s)]; }
};

/// The gyro temperature model (OnlineSettings::gyro_temperature) gets its pairs (T, bias, R):
///  - still: every still_chunk_s of a still period (the gyro filter's stillness detector) the
///    chunk's mean raw rate at its mean temperature, R = diag(max(s²/n, floor²)) (s the chunk's
///    sample std); a chunk cut short by motion gives nothing;
///  - moving: over a stretch without stillness (from its first moving sample, at most
///    moving_interval_s, at least moving_min_s) what the filter's bias estimate learnt, made
///    independent of its estimate at the stretch's start by newInformation() (the filter remembers
///    its bias for thousands of seconds, so successive estimates are not independent pairs; a
///    stretch starts after the still data, so the still chunks are not counted twice), in raw
///    terms at the stretch's mean temperature.
/// The gyro samples reach the filter minus the model's pre-correction c(T) (the last temperature
/// seen for a sample without one). Per sample: a copy of the sample, c(T) and a few sums; the
/// model's update only per chunk or stretch.
///
/// The estimators of the channels given at construction (a bit mask of Channel values) and of
/// every channel that appears later: a magnetometer that is not ready at boot gets its ellipsoid
/// with its first sample (and the gyro filter then waits for it too, if it has not started yet;
/// a filter already running goes on without the magnetometer).
class OnlinePipeline {
 public:
  /// settings must be valid (OnlineSettings::validate(); asserted in Debug builds).
  OnlinePipeline(const OnlineSettings& settings, std::uint8_t channels);
  /// One sample; it must carry a time stamp (Channel::time), increasing from sample to sample.
  PipelineChanges update(const Sample& s);
  /// The Channel bits seen so far (those of the construction and every channel that has had a
  /// finite value since).
  [[nodiscard]] std::uint8_t channels() const { return channels_; }
  /// Final solves of the ellipsoids (at the end of a log).
  void finish();
  [[nodiscard]] const OnlineRun& run() const { return run_; }
  [[nodiscard]] OnlineRun&& release() { return std::move(run_); }
  /// Continues from saved estimators (a restarted service): the run as saved and the number of
  /// samples seen so far. The estimators must match the channels given at construction.
  void restore(OnlineRun run, std::int64_t samples);
  [[nodiscard]] std::int64_t samples() const { return samples_; }

 private:
  void startGyro();
  /// The temperature model's pairs after the gyro filter took sample s (raw).
  void temperaturePairs(const Sample& s);
  void filterPair(const Sample& s);
  void baseline(const Sample& s);
  /// Keeps s for the gyro filter's start (a ring of gyro_replay_s seconds, grown to that size).
  void hold(const Sample& s);
  /// Runs the gyro filter over the held samples, oldest first, and frees the buffer.
  void replayHeld();
  /// Creates the estimators of the channels in `channels` that have none yet.
  void addChannels(std::uint8_t channels);
  /// Marks the ellipsoid's revision and restarts as seen; true when they moved (in ch, when given:
  /// which of them).
  bool moved(Sensor k, PipelineChanges* ch = nullptr);
  OnlineSettings settings_;
  std::uint8_t channels_ = 0;
  bool want_gyro_ = false;
  std::int64_t samples_ = 0;
  std::uint64_t accel_handed_ = 0;  ///< OnlineEllipsoid::revision() last handed to the gyro filter
  std::uint64_t mag_handed_ = 0;
  std::array<std::uint64_t, 3> seen_revision_{};  ///< by Sensor: revision() at the last update
  std::array<std::uint64_t, 3> seen_restarts_{};
  double last_temp_c_ = 0.0;  ///< of the last sample with a finite temperature [°C]
  bool have_temp_ = false;
  struct TemperaturePairs {
    std::int64_t n = 0;         // still chunk: samples, first stamp, sums of (g − ref)
    std::int64_t t_first = 0;
    Vec3 ref = Vec3::Zero(), s1 = Vec3::Zero(), s2 = Vec3::Zero();
    double temp_sum = 0.0;
    bool moving = false;        // moving stretch: the filter's bias and P_bb at its start
    std::int64_t t_base = 0;
    Vec3 b_base = Vec3::Zero();
    Mat3 P_base = Mat3::Zero();
    double moving_temp_sum = 0.0;
    std::int64_t moving_n = 0;
  } pairs_;
  /// A sample held for the gyro filter's start, in single precision (rounding 6e−8 relative,
  /// far below any sensor's noise). Not held: what the filter would reject whole (non-finite,
  /// a rate beyond its range); an accel or mag vector beyond the float range is held as absent
  /// (the filter's norm check would reject it).
  struct HeldSample {
    std::int64_t t_ns = 0;
    std::array<float, 3> accel{}, gyro{}, mag{};
    float temp_c = 0.0F;
    std::uint8_t present = 0;
  };
  std::vector<HeldSample> held_;  ///< ring buffer, oldest at held_head_ once full
  std::size_t held_head_ = 0;
  std::size_t held_cap_ = 0;      ///< the ring's size once full (0: not sized yet)
  OnlineRun run_;
};

/// Called after each sample of runOnline(): its index, the sample (with its time stamp) and the
/// estimators after it.
using OnlineObserver = std::function<void(std::size_t index, const Sample& s, const OnlineRun& run)>;

/// Runs every estimator the samples have data for over a log (samples without a time stamp are
/// stamped at settings.rate_hz), then the final solves.
[[nodiscard]] OnlineRun runOnline(std::span<const Sample> samples, const OnlineSettings& settings,
                                  const OnlineObserver& observer = {});

/// The gyro filter's accept gate, shared by `calibrate --method online` and the service: an
/// estimate is accepted (state calibrated) once every bias std and every scale std is at most
/// these, its values finite and its scales positive.
struct GyroGate {
  double bias_std_max_dps = 0.05;  ///< [deg/s]
  double scale_std_max = 0.01;     ///< [1]
};
struct GyroVerdict {
  OnlineState state = OnlineState::collecting;
  std::string reason;  ///< in words, with what the user can do
};
[[nodiscard]] GyroVerdict gyroVerdict(const GyroEstimate& g, const GyroGate& gate);

}  // namespace imucal
