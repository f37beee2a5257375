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
//   board was re-magnetised), the accepted calibration stays in use but is marked not current
//   (version + 1); a new acceptance makes it current again.
#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/online_pipeline.hpp>
#include <imucal/estimator/types.hpp>
#include <imucal/service/state_file.hpp>

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace imucal::service {

/// The largest magnitude of a sample component the service takes [g, deg/s, µT]: 60 times and
/// more the full scale of any MEMS part (16 g, 2000 deg/s, 4900 µT), so only a corrupt value or a
/// wrong unit goes beyond. Such a channel is left out of the sample before the estimators and the
/// correction see it, and counted (a value of 1e80 would overflow the ellipsoid's moments to
/// infinity and make the saved state unloadable).
inline constexpr double kMaxAccel_g = 1e3;
inline constexpr double kMaxGyro_dps = 1e5;
inline constexpr double kMaxMag_uT = 1e5;

/// What the sink is told. The views and pointers are valid during the call only.
struct ParamsUpdate {
  std::string_view sensor_id;
  Sensor kind = Sensor::accel;
  const Accepted* accepted = nullptr;
};

struct StatusUpdate {
  std::string_view sensor_id;
  Sensor kind = Sensor::accel;
  OnlineState state = OnlineState::collecting;
  std::string_view reason;
  const CalibrationEstimate* estimate = nullptr;  ///< the current (unaccepted) estimate
  std::uint64_t version = 0;                      ///< of the accepted calibration (0: none)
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
  std::uint64_t out_of_range = 0;  ///< samples with a channel beyond kMax*, left out before them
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
  /// Resumes from a loaded state; the error says what does not fit (settings that differ, an
  /// estimator state that does not hold). Call before the first update().
  [[nodiscard]] std::optional<std::string> restore(const ServiceState& state);
  /// Re-announces the accepted calibration of every sensor (after a restore).
  void publishAccepted();

  /// Accepted changes since the last clearChanged() (the state file is due).
  [[nodiscard]] std::uint64_t changes() const { return changes_; }
  void clearChanged() { changes_ = 0; }

  [[nodiscard]] std::vector<SensorSummary> summary() const;
  [[nodiscard]] const Accepted* accepted(std::string_view sensor_id, Sensor k) const;
  [[nodiscard]] const OnlinePipeline* pipeline(std::string_view sensor_id) const;
  [[nodiscard]] std::size_t sensors() const { return order_.size(); }
  [[nodiscard]] std::uint64_t dropped() const { return dropped_; }
  [[nodiscard]] const ServiceOptions& options() const { return options_; }

 private:
  struct Imu;
  Imu& sensorFor(std::string_view id, std::uint8_t channels);
  void decideEllipsoid(Imu& s, Sensor k, std::int64_t t_ns);
  void decideGyro(Imu& s, std::int64_t t_ns);
  void emitStatus(Imu& s, std::int64_t t_ns);
  /// Publishes raw corrected with the accepted calibrations (imucal::correct); returns the
  /// Channel bits it left out (non-finite).
  std::uint8_t correct(const Imu& s, const Sample& raw);

  ServiceOptions options_;
  ServiceSink& sink_;
  std::unordered_map<std::string, std::unique_ptr<Imu>> sensors_;
  std::vector<Imu*> order_;  ///< in order of first sight
  Imu* last_ = nullptr;      ///< cache of the last sensor looked up
  std::uint64_t changes_ = 0;
  std::uint64_t dropped_ = 0;
};

}  // namespace imucal::service
