#pragma once
// The calibration service of `imucal run` (docs/service.md): samples of one or many sensors (by
// sensor_id) go through an OnlinePipeline each; the service decides what is accepted, versions
// it, corrects every sample with the accepted calibration and tells a ServiceSink (DDS, a test,
// nothing). No I/O here but the sink; the state file is state_file.hpp, the loops run_loop.hpp.
//
// Accept rule (per sensor and kind):
//   accel, mag: at every new solve of the ellipsoid whose state is `calibrated` (the estimator's
//     gates: bias std < 2 % of the radius, coverage >= 50 %, every parameter determined);
//   gyro: the filter is running (it starts once accel, and mag if present, are calibrated) and
//     every bias std and every scale std within gyro_gate (gyroVerdict, shared with calibrate).
// Version rule: the first accepted estimate is version 1. A later candidate replaces the accepted
//   calibration (version + 1) when one of its parameters moved by more than change_fraction of
//   its own std (accel/mag: b and the 6 entries of T = A/radius; gyro: bias and scale), or when
//   the accepted calibration was not current. When the estimator leaves `calibrated` (e.g. the
//   board was re-magnetised and the estimator restarted), the accepted calibration stays in use
//   and published but is marked not current (version + 1); a new acceptance makes it current
//   again. Versions only move forward, also across services (a hot standby, docs/standby.md):
//   the service is told the versions other services published for a key (seenVersion(), from
//   imucal/params) and a new version of a key is max(its own, the highest seen) + 1, so the
//   standby's first publication after it takes over continues above the primary's last.
// Restarts: every restart of an ellipsoid is told at once (a status report of that sensor, with
//   the restart count and the latest restart's time, cause and reason, and a notice), and counted
//   in the summary.
#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/online_pipeline.hpp>
#include <imucal/estimator/types.hpp>
#include <imucal/service/state_file.hpp>
#include <imucal/service/text.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace imucal::service {

/// The largest magnitude of a sample component the service takes, per kind [g, deg/s, µT]:
/// the full scale of the sensor. The defaults are the widest ranges of real MEMS parts (±16 g,
/// ±2000 deg/s, ±4900 µT); a value beyond is no reading (a corrupt value, a wrong unit) and is
/// left out of the sample before the estimators and the correction see it, and counted (a value
/// of 1e80 would overflow the ellipsoid's moments to infinity and make the saved state
/// unloadable). A source in other units (raw counts, mG) needs a full scale in those units.
struct FullScale {
  double accel_g = 16.0;
  double gyro_dps = 2000.0;
  double mag_uT = 4900.0;
  friend bool operator==(const FullScale&, const FullScale&) = default;
};

/// What the sink is told. The views and pointers are valid during the call only.
struct ParamsUpdate {
  std::string_view sensor_id;
  Sensor kind = Sensor::accel;
  const Accepted* accepted = nullptr;
  /// mag: the corrected field [µT] is A·(m − b)·mag_scale (ServiceOptions::mag_field_uT); 1 otherwise.
  double mag_scale = 1.0;
};

struct StatusUpdate {
  std::string_view sensor_id;
  Sensor kind = Sensor::accel;
  OnlineState state = OnlineState::collecting;
  std::string_view reason;
  const CalibrationEstimate* estimate = nullptr;  ///< the current (unaccepted) estimate
  std::uint64_t version = 0;                      ///< of the accepted calibration (0: none)
  /// Restarts of this kind's estimator so far (accel, mag: OnlineEllipsoid counters().restarts,
  /// kept across a restored state; 0 for gyro), and the latest of them (nullptr: none). Its
  /// t_ns is the source's sample time [ns]. A restart is reported at once, not at the next period.
  std::uint64_t restarts = 0;
  const RestartEvent* last_restart = nullptr;
};

class ServiceSink {
 public:
  ServiceSink() = default;
  ServiceSink(const ServiceSink&) = delete;
  ServiceSink& operator=(const ServiceSink&) = delete;
  virtual ~ServiceSink() = default;
  virtual void onParams(const ParamsUpdate& p) = 0;
  virtual void onStatus(const StatusUpdate& s) = 0;
  virtual void onCorrected(std::string_view sensor_id, const CorrectedSample& c) = 0;
  /// Sends what the sink holds back (DDS write batching); the loops call it after each batch.
  virtual void flush() {}
  /// The service forgot this sensor (idle expiry, expireIdle()): a sink that keeps something per
  /// sensor lets it go, so a peer that cycles sensor ids cannot grow it without bound.
  virtual void onForgotten(std::string_view /*sensor_id*/) {}
};

/// Prints nothing, keeps nothing (tests, a service without transport).
class NullSink final : public ServiceSink {
 public:
  void onParams(const ParamsUpdate&) override {}
  void onStatus(const StatusUpdate&) override {}
  void onCorrected(std::string_view, const CorrectedSample&) override {}
};

struct ServiceOptions {
  OnlineSettings online;
  double change_fraction = 0.5;          ///< version rule: move > this × std [1]
  GyroGate gyro_gate;                    ///< gyro accept gate (online_pipeline.hpp)
  double status_period_s = 1.0;          ///< sample time between status reports per sensor [s]
  double gyro_decide_period_s = 1.0;     ///< sample time between gyro accept decisions [s]
  /// Corrected mag: the accepted A·(m − b) times this / radius [µT]; 0: the ellipsoid's own size
  /// in µT (its sensorRadius()), so the corrected field keeps the sensor's scale.
  double mag_field_uT = 0.0;
  /// Values beyond these are left out of the sample and counted (FullScale) [g, deg/s, µT].
  FullScale full_scale;
  /// At most this many sensor ids at a time; a sample of a new id beyond is refused and counted
  /// (after expiring idle sensors) [sensors].
  std::size_t max_sensors = 1024;
  /// A sensor without an accepted calibration that sent nothing for this long is forgotten (its
  /// estimators and its place in the state file) [s of host time, Service's clock]; 0: never.
  double idle_uncalibrated_s = 300.0;
  /// The same for a sensor with an accepted calibration (a saved one too) [s]; 0: never.
  double idle_calibrated_s = 0.0;
  /// A sensor is saved in the state file once it has an accepted calibration or at least this
  /// many samples [samples] (an id that sent a handful, a probe or a typo, is not kept).
  std::int64_t save_min_samples = 10;
  /// Of the sensors without an accepted calibration, at most this many (those with the most
  /// samples) are saved [sensors]: ~13 KB of JSON each, so the file stays under ~2 MB however
  /// many ids that never calibrate come and go.
  std::size_t save_uncalibrated_max = 128;

  /// Told what the user should know (a refused id, the sensor cap reached, an estimator that
  /// restarted: its sensor id, kind, sample time, cause and reason): at most a few lines per run
  /// (kReportedIds ids, kReportedRestarts restarts), the ids escaped (terminalSafe). Empty:
  /// nothing is told.
  std::function<void(const std::string&)> on_notice;
  /// The ids this service runs (a shard: shard.hpp); empty: every id. A sample of another id is
  /// ignored before any estimator (ServiceDrops::other_shard).
  std::function<bool(std::string_view)> owns;
  /// The service's clock for idle expiry [ns, monotonic]; empty: std::chrono::steady_clock.
  std::function<std::int64_t()> clock_ns;

  /// Why the service cannot run with these options (the pipeline settings', a fraction or period
  /// that is not a finite positive number, a gate that is not positive), or nothing.
  [[nodiscard]] std::optional<std::string> validate() const;
};

/// Per-sensor summary for status lines and the exit summary.
struct SensorSummary {
  std::string id;
  std::int64_t samples = 0;
  std::array<OnlineState, 3> state{};
  std::array<bool, 3> present{};
  std::array<std::uint64_t, 3> version{};
  double accel_coverage = 0, mag_coverage = 0;
  double accel_residual = 0, mag_residual = 0;  ///< σ̂ [g], [µT]
  std::uint64_t nonfinite = 0;  ///< samples with a NaN or infinity, rejected by the estimators
  std::uint64_t out_of_range = 0;  ///< samples with a channel beyond the full scale, left out before them
  /// By Sensor (accel, mag): restarts of the estimator so far and the latest (sample time of the
  /// source [ns], cause, reason).
  std::array<std::uint64_t, 3> restarts{};
  std::array<std::optional<RestartEvent>, 3> last_restart;
};

/// What the service dropped before any sensor's estimators (counts of samples).
struct ServiceDrops {
  std::uint64_t no_stamp = 0;       ///< without a time stamp
  std::uint64_t bad_stamp = 0;      ///< a stamp the service cannot handle (int64 overflow)
  std::uint64_t bad_id = 0;         ///< a sensor id that checkSensorId() refuses
  std::uint64_t over_cap = 0;       ///< of a new id while max_sensors sensors were live
  std::uint64_t expired = 0;        ///< sensors forgotten as idle (not samples)
  /// Samples of ids another shard runs (ServiceOptions::owns): ignored, not rejected, and not in
  /// samples(); they create no sensor and count nothing towards max_sensors.
  std::uint64_t other_shard = 0;
  [[nodiscard]] std::uint64_t samples() const { return no_stamp + bad_stamp + bad_id + over_cap; }
};

class Service {
 public:
  /// options must be valid (ServiceOptions::validate(); asserted in Debug builds).
  Service(const ServiceOptions& options, ServiceSink& sink);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  /// One raw sample of a sensor (it must carry a time stamp; samples without one are dropped
  /// and counted). A sensor_id seen for the first time gets its own pipeline, with the
  /// channels of `channels` (0: those of this first sample); a channel that appears later (a
  /// magnetometer not ready at boot) gets its estimator with its first finite value, and the
  /// state file records the channels seen (SensorState::channels). The sample is corrected with the
  /// calibration accepted before it, then the estimators take it; flush_corrected: the sink is
  /// flushed in between, so that a lone sample's corrected vector leaves before the estimators
  /// run (runDdsLoop's low-latency path).
  void update(std::string_view sensor_id, const Sample& s, std::uint8_t channels = 0,
              bool flush_corrected = false);
  /// Final solves and a last status report of every sensor (at the end of a finite source).
  void finish();
  /// The sink's flush(): sends what it holds back.
  void flush() { sink_.flush(); }

  /// The state to save (accepted calibrations and estimators of every sensor).
  [[nodiscard]] ServiceState saveState() const;
  /// An incremental snapshot: the ids saveState() would hold and the states of those among them
  /// that changed (a sample, an accepted change) or were not in the last saveChanged(); all:
  /// every one of them. Copies only those (the run loop's saves to a compact state file).
  [[nodiscard]] StateDelta saveChanged(bool all);
  /// Resumes from a loaded state; the error says what does not fit (settings that differ, an
  /// estimator state that does not hold). Call before the first update().
  [[nodiscard]] std::optional<std::string> restore(const ServiceState& state);
  /// Re-announces the accepted calibration of every sensor (after a restore), each at a version
  /// above the highest seen for its key (seenVersion()).
  void publishAccepted();

  /// Another service (or this one) published version `version` of (sensor_id, k) on imucal/params
  /// (the hot standby, docs/standby.md): this service's next version of that key will be above
  /// it. Ids this service does not run (owns) are not kept, nor versions of kMaxSeenVersion or
  /// more (they would overflow the IDL's uint32); at most 4 × max_sensors ids are kept.
  void seenVersion(std::string_view sensor_id, Sensor k, std::uint64_t version);
  /// A standby (a stronger service owns the topics): the owner published this accepted
  /// calibration of (sensor_id, k) at `version`; it becomes this service's accepted calibration
  /// (used to correct, the base of its version rule) and its version is seen (seenVersion).
  /// For a sensor without samples here yet, it is kept (at most 4 × max_sensors ids) until the
  /// first one. So at a switch the standby goes on with the owner's very calibration.
  void adopt(std::string_view sensor_id, Sensor k, const CalibrationEstimate& est, std::uint64_t version);
  /// Following (a standby while a stronger service lives): the accepted calibrations are only
  /// the owner's (adopt()); this service's own accept decisions wait (its estimators run on).
  /// takeOver() ends it.
  void setFollowing(bool following) { following_ = following; }
  [[nodiscard]] bool following() const { return following_; }
  /// The highest version seen for the key (0: none).
  [[nodiscard]] std::uint64_t seenVersion(std::string_view sensor_id, Sensor k) const;
  /// This service has become the owner of imucal/params (the stronger one died or left): every
  /// accepted calibration (the old owner's last, adopted) is published again at max(its version,
  /// the highest seen) + 1; a status report follows with the next sample of each sensor. Returns
  /// how many were published.
  std::size_t takeOver();
  static constexpr std::uint64_t kMaxSeenVersion = 0xFFFF'0000u;

  /// Accepted changes since the last clearChanged() (the state file is due).
  [[nodiscard]] std::uint64_t changes() const { return changes_; }
  void clearChanged() { changes_ = 0; }

  [[nodiscard]] std::vector<SensorSummary> summary() const;
  [[nodiscard]] const Accepted* accepted(std::string_view sensor_id, Sensor k) const;
  [[nodiscard]] const OnlinePipeline* pipeline(std::string_view sensor_id) const;
  [[nodiscard]] std::size_t sensors() const { return order_.size(); }
  /// Samples dropped before any sensor (ServiceDrops::samples()).
  [[nodiscard]] std::uint64_t dropped() const { return drops_.samples(); }
  [[nodiscard]] const ServiceDrops& drops() const { return drops_; }
  /// Forgets the sensors idle beyond idle_uncalibrated_s / idle_calibrated_s now (update() does
  /// it about once a second and before refusing a new id at the cap); returns how many.
  std::size_t expireIdle();
  /// How many bad ids and refused ids are told through on_notice at most.
  static constexpr std::size_t kReportedIds = 8;
  /// How many estimator restarts are told through on_notice at most (all are counted in status
  /// and the summary).
  static constexpr std::size_t kReportedRestarts = 16;
  [[nodiscard]] const ServiceOptions& options() const { return options_; }

 private:
  struct Imu;
  /// The sensor of id, made if new; nullptr (counted) for an id refused (bad, or beyond the cap).
  Imu* sensorFor(std::string_view id, std::uint8_t channels);
  [[nodiscard]] std::vector<Imu*> savedSensors() const;  ///< the sensors a snapshot holds, in order
  [[nodiscard]] static SensorState snapshotOf(const Imu& s);
  [[nodiscard]] std::int64_t now() const;
  void notice(const std::string& what) const;
  void decideEllipsoid(Imu& s, Sensor k, std::int64_t t_ns);
  void decideGyro(Imu& s, std::int64_t t_ns);
  void emitStatus(Imu& s, std::int64_t t_ns);
  /// Tells (on_notice) that the estimator of kind k restarted on this sample.
  void noticeRestart(const Imu& s, Sensor k);
  /// Publishes raw corrected with the accepted calibrations (imucal::correct); returns the
  /// Channel bits it left out (non-finite).
  std::uint8_t correct(const Imu& s, const Sample& raw);

  ServiceOptions options_;
  ServiceSink& sink_;
  std::unordered_map<std::string, std::unique_ptr<Imu>> sensors_;
  std::vector<Imu*> order_;  ///< in order of first sight
  Imu* last_ = nullptr;      ///< cache of the last sensor looked up
  std::uint64_t changes_ = 0;
  ServiceDrops drops_;
  std::vector<std::string> reported_bad_;  ///< bad ids told (at most kReportedIds)
  std::size_t reported_over_cap_ = 0;      ///< refused ids told
  std::size_t reported_restarts_ = 0;      ///< restarts told
  std::int64_t last_sweep_ns_ = 0;         ///< last expireIdle() from update()
  /// The highest version seen per id and kind (seenVersion()).
  std::unordered_map<std::string, std::array<std::uint64_t, 3>> seen_;
  bool following_ = false;
  /// Calibrations adopted (adopt()) for sensors without samples yet.
  std::unordered_map<std::string, std::array<Accepted, 3>> adopted_;
  /// The next version of a (a new accepted change): max(a.version, seen) + 1.
  void nextVersion(const Imu& s, Sensor k, Accepted& a) const;
};

}  // namespace imucal::service
