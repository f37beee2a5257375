#pragma once
/// A ROS 2 IMU driver as a sample source (`--source ros2:IMU_TOPIC[,MAG_TOPIC]`, issue 19): its
/// sensor_msgs/Imu and sensor_msgs/MagneticField topics (ros.hpp) read over plain DDS, converted
/// to imucal's units and paired by time (service/imu_mag_pairer.hpp).
///
///   spec     ros2:IMU_TOPIC[,MAG_TOPIC][?window=0.1&depth=256]
///            ROS names, absolute or relative to the root namespace ("imu/data_raw" is
///            "/imu/data_raw", the DDS topic "rt/imu/data_raw"); window: the pairer's hold [s of
///            sample time], depth: the readers' KEEP_LAST depth (a 400 Hz driver fills 256 in
///            0.64 s).
///   QoS      BEST_EFFORT, VOLATILE, XCDR1 (matches a SensorDataQoS or a RELIABLE publisher).
///   units    linear_acceleration m/s² / 9.80665 → g, angular_velocity rad/s → deg/s,
///            magnetic_field T × 1e6 → µT; a channel whose covariance[0] is −1 ("not
///            provided", sensor_msgs/Imu) is absent from the sample.
///   stamps   header.stamp, ns since the Unix epoch (ROS time): the samples' Channel::time.
///   pairing  ImuMagPairer with hold = window; after 0.5 s of host time without a message the
///            IMU samples still waiting are released as they are.
///   id       RosSourceOptions::sensor_id (--sensor-id) if given, else the frame_id of the first
///            usable Imu message (sensorId()). Every stream keeps the frame_id of its first
///            accepted message: later messages with another frame_id (a second sensor on the
///            same topic) are dropped (bad_frame).
///
/// Bad input is dropped where it enters, counted in status() (SourceStatus) and reported once
/// per cause through on_notice, naming the likely cause:
///   stamp 0 (no_stamp: the driver does not fill the header), NaN/inf (nonfinite),
///   |gyro| component > 35 rad/s (implausible: deg/s, not rad/s?), |accel| component > 16 g in
///   m/s² (implausible), a mean |accel| over the last 32 messages within 0.5..2.5 m/s²
///   (implausible: g, not m/s²), |mag| component > 0.01 T (implausible: µT or gauss, not
///   tesla), a frame_id that is no sensor id (1..63 bytes of UTF-8 without control characters)
///   when the id comes from it (bad_frame), stamps not after the stream's previous one
///   (out_of_order), mag samples the pairer could not use (unpaired).
#include <imucal/estimator/result.hpp>
#include <imucal/hardware/source.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

namespace imucal::transport {

struct RosSourceOptions {
  std::uint32_t domain = 0;
  std::string imu_topic;        ///< absolute ROS name, e.g. "/imu/data_raw"
  std::string mag_topic;        ///< absolute ROS name, or "" for none
  std::string sensor_id;        ///< "" = the frame_id of the Imu messages
  double window_s = 0.1;        ///< the pairer's hold [s of sample time]
  int depth = 256;              ///< KEEP_LAST depth of each reader
  double stall_s = 1.0;         ///< nothing for this long [s of host time]: state stalled
  /// Told once per cause of dropped input (from the thread that calls next()).
  std::function<void(const std::string&)> on_notice;
};

/// Parses the text after "ros2:" into o (topics made absolute and checked, window, depth);
/// why not, naming the key or the name.
[[nodiscard]] std::optional<std::string> parseRosSourceSpec(std::string_view text, RosSourceOptions& o);

/// The help paragraph of the ros2: source.
[[nodiscard]] std::string rosSourceHelp();

class RosSource final : public hw::SampleSource {
 public:
  /// Joins the domain (a participant of its own; the project's loopback configuration unless
  /// CYCLONEDDS_URI says otherwise) and creates the readers.
  [[nodiscard]] static Result<std::unique_ptr<RosSource>, hw::SourceError> open(RosSourceOptions options);
  ~RosSource() override;

  Result<std::optional<Sample>, hw::SourceError> next(std::chrono::milliseconds timeout) override;
  void stop() noexcept override;
  [[nodiscard]] hw::SourceStatus status() const override;
  [[nodiscard]] std::uint8_t channels() const override;
  [[nodiscard]] std::string describe() const override;
  [[nodiscard]] std::string_view sensorId() const override;

  struct Impl;
  explicit RosSource(std::unique_ptr<Impl> impl);

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace imucal::transport
