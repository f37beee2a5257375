#pragma once
/// The service's results as ROS 2 topics (issue 19, docs/ros2.md): RosSink forwards every call to
/// an inner sink (the DdsSink of imucal/*) and publishes, per sensor S, in the namespace
/// NS = expandRosNamespace(pattern, S):
///
///   rt/NS/imu/data_raw                  sensor_msgs/Imu            corrected accel and gyro, SI
///   rt/NS/imu/mag                       sensor_msgs/MagneticField  corrected mag [T]
///   rt/NS/calibration/{accel,gyro,mag}  imucal_msgs/Calibration    latched, at every ParamsUpdate
///
/// What is published when: the Imu when every one of accel and gyro that the sample carries is
/// corrected with an accepted calibration (CorrectedSample::accepted); a channel the sample does
/// not carry at all (a sensor without gyro) is sent as a zero vector with covariance[0] = −1 ("not
/// provided"). Before that nothing: imu_filter_madgwick and imu_complementary_filter read both
/// vectors and ignore the covariance flags, so an uncorrected rate would be integrated. The
/// MagneticField when mag is accepted. orientation_covariance[0] = −1 always (no orientation).
///
/// Values: linear_acceleration = 9.80665 · corrected accel [g] (imucal passes the sensor's sign
/// through: MEMS accelerometers read specific force, +1 g on the axis pointing up, REP 103);
/// angular_velocity = CorrectedSample::gyro_rad_s; magnetic_field = 1e-6 · mag_uT [T].
///
/// Covariances (row-major, SI), with d = m − b = A⁻¹·c (c the corrected vector before mag_scale):
///   accel, mag: k²·(σ̂²·A·Aᵀ + A·diag(b_std²)·Aᵀ + Σ_{i≤j} A_std(i,j)²·g_ij·g_ijᵀ), g_ij = ∂c/∂A_ij
///               (e_i·d_j + e_j·d_i for i < j, e_i·d_i on the diagonal: A is symmetric), σ̂ =
///               Quality::residual (the noise per axis), k = unit·mag_scale; the parameters are
///               taken as independent (their correlations are not published).
///   gyro (diagonal): ((σ_b² + σ_n²) + ω_i²·σ_s²)/s_i², ω in deg/s of the corrected rate, σ_b
///               the bias std, σ_s the scale std, s the scale, σ_n the white noise: the per-axis
///               sample std of the latest still period of the gyro filter's stillness detector
///               (attach()), else ServiceOptions::online.gyro_noise_dps; then × (π/180)².
/// Every covariance is symmetric positive semi-definite (a sum of terms B·Bᵀ).
///
/// Stamps (header.stamp): a sample stamp t_ns ≥ kAbsoluteStampNs (2000-01-01 in Unix ns) is used as
/// it is; otherwise, per sensor, the system clock at that sensor's first sample + (t_ns − its
/// first t_ns). So live sources and the simulator (relative stamps) get the system clock at the
/// sample, a replay its recorded time when absolute, else its own clock started at the system
/// time of its first sample. A calibration announced before the sensor's first sample (after a
/// resume) with a relative stamp is stamped with the system clock at the announcement.
///
/// Bounded: per sensor one entry (writers made lazily at its first message), dropped when the
/// service forgets the sensor (onForgotten), so there are at most ServiceOptions::max_sensors.
/// No allocation per sample once a sensor's writers exist (messages reused). A sensor-data sample
/// is made and written only while its writer has a subscriber (looked up every 100 ms): no cost
/// for the topics nobody reads. A DDS write error
/// is counted and the first kept in words; the service goes on (like DdsSink).
#include <imucal/transport/error.hpp>
#include <imucal/transport/ros.hpp>

#include <imucal/service/service.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace imucal::transport {

/// 2000-01-01T00:00:00Z in Unix ns: a stamp at or after it is absolute (the source's clock is
/// the system's, e.g. a replay of a recording made with Unix stamps).
inline constexpr std::int64_t kAbsoluteStampNs = 946'684'800'000'000'000;

struct RosSinkOptions {
  /// The namespace of sensor S's topics: "{sensor_id}" replaced by S (expandRosNamespace).
  std::string ros_namespace = "/imucal/{sensor_id}";
  /// header.frame_id: "{sensor_id}" replaced by S (as it is, not altered).
  std::string frame_id = "{sensor_id}";
  /// Told once per sensor id that had to be altered for a ROS name (at most kReportedIds).
  std::function<void(const std::string&)> on_notice;
  /// The system clock [ns since the Unix epoch]; empty: std::chrono::system_clock.
  std::function<std::int64_t()> system_clock_ns;
  /// Why a sink cannot run with these options (the namespace pattern is not a ROS name for a
  /// sensor id, an empty frame id), or nothing.
  [[nodiscard]] std::optional<std::string> validate() const;
};

/// Counters of what the sink did not publish or could not write.
struct RosSinkCounters {
  std::uint64_t imu = 0, mag = 0, calibrations = 0;  ///< messages written
  std::uint64_t bad_stamp = 0;  ///< samples whose ROS time is beyond int32 seconds (not published)
  /// Imu and MagneticField messages not made for want of a subscriber (their writer had no
  /// matched reader at its last look-up, at most 100 ms before).
  std::uint64_t unread = 0;
  std::uint64_t errors = 0;     ///< DDS write errors survived
};

class RosSink final : public service::ServiceSink {
 public:
  /// options must be valid (validate(); throws Error with its reason otherwise).
  RosSink(Participant& participant, service::ServiceSink& inner, RosSinkOptions options);
  ~RosSink() override;
  /// The service whose gyro noise estimate is used (its stillness detector's); without it, the
  /// gyro noise is 0 [deg/s]. Call before the first sample.
  void attach(const service::Service& svc) { svc_ = &svc; }

  void onParams(const service::ParamsUpdate& p) override;
  void onStatus(const service::StatusUpdate& s) override;
  void onCorrected(std::string_view sensor_id, const CorrectedSample& c) override;
  void flush() override;
  void onForgotten(std::string_view sensor_id) override;

  [[nodiscard]] const RosSinkCounters& counters() const { return counters_; }
  [[nodiscard]] const std::string& firstError() const { return first_error_; }
  /// Sensors kept (at most the service's live sensors).
  [[nodiscard]] std::size_t streams() const { return streams_.size(); }
  /// The namespace of a sensor seen (nullptr if none).
  [[nodiscard]] const std::string* rosNamespace(std::string_view sensor_id) const;
  static constexpr std::size_t kReportedIds = 8;

 private:
  struct Stream;
  struct Matched;
  struct Hash {
    using is_transparent = void;
    std::size_t operator()(std::string_view s) const noexcept { return std::hash<std::string_view>{}(s); }
  };
  struct Eq {
    using is_transparent = void;
    bool operator()(std::string_view a, std::string_view b) const noexcept { return a == b; }
  };
  Stream& streamFor(std::string_view sensor_id);
  /// t_ns in ROS time (the stamp rule above); nullopt beyond int32 seconds.
  [[nodiscard]] std::optional<RosTime> rosStamp(const Stream& s, std::int64_t t_ns) const;
  [[nodiscard]] std::int64_t systemNow() const;
  void refreshGyroNoise(Stream& s, std::string_view sensor_id);
  /// Makes the writer w of NS/leaf if it is not there; whether it has readers (looked up at most
  /// every 100 ms; counts `unread` when not).
  template <class W>
  bool hasReaders(std::optional<W>& w, Stream& s, std::string_view leaf, Matched& m);
  void markDirty(Stream& s);
  void flushStream(Stream& s);
  template <class F>
  void survive(F&& write);

  Participant& participant_;
  service::ServiceSink& inner_;
  RosSinkOptions options_;
  const service::Service* svc_ = nullptr;
  std::unordered_map<std::string, std::unique_ptr<Stream>, Hash, Eq> streams_;
  Stream* last_ = nullptr;  ///< cache of the last sensor looked up
  std::vector<Stream*> dirty_;  ///< written since the last flush
  std::size_t reported_ids_ = 0;
  RosSinkCounters counters_;
  std::string first_error_;
};

}  // namespace imucal::transport
