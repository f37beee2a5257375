#pragma once
/// Pairs a magnetometer stream with an IMU stream by time (the `ros2:` source: a driver's
/// sensor_msgs/Imu and sensor_msgs/MagneticField, whose rates may differ, e.g. 400 Hz IMU and
/// 100 Hz mag). Pure: no DDS, no clock but the samples' stamps, no allocation after construction.
///
/// The rule (stamps t in ns; each stream in its own arrival order):
/// - Each mag sample goes to the IMU sample nearest to it in time (an exact tie: the earlier IMU
///   sample), and is used at most once. An IMU sample that is nearest to several mag samples
///   (mag faster than IMU) keeps the nearest of them (a tie: the earlier); the others are
///   dropped (`mag_surplus`).
/// - An IMU sample is released (pop()) once it is final: the next IMU sample has arrived and the
///   mag stream has reached the midpoint between the two (no later mag can be nearer to it), or
///   the newest IMU stamp is more than `hold_ns` after it (a stopped or lagging mag stream never
///   stalls the IMU stream: the delay is at most hold_ns of sample time, or one IMU period plus
///   the wait for the next mag sample). Without a mag stream every IMU sample is final at once.
/// - A mag sample whose nearest IMU sample was already released (it came more than hold_ns late)
///   is dropped (`mag_late`); one that waits for an IMU sample after it while more than
///   `mag_capacity` are waiting (the IMU stream stopped) is dropped, the oldest first
///   (`mag_unpaired`).
/// - A sample whose stamp is not after the previous one of its stream (out of order or a
///   duplicate) is dropped (`imu_stale`, `mag_stale`).
/// - At most `imu_capacity` IMU samples wait: pop() after every push (the hold window bounds the
///   queue to hold_ns × the IMU rate); a push into a full queue drops the oldest (`imu_overflow`).
/// Released samples are in imucal's units as given, with Channel::time and the channels the IMU
/// sample had (accel and/or gyro), plus Channel::mag when a mag sample was attached.
#include <imucal/estimator/types.hpp>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace imucal::service {

struct ImuMagPairerOptions {
  bool mag = true;                       ///< a mag stream is paired (false: IMU samples pass at once)
  std::int64_t hold_ns = 100'000'000;    ///< the longest an IMU sample waits [ns of sample time]
  std::size_t imu_capacity = 1024;       ///< IMU samples that may wait
  std::size_t mag_capacity = 256;        ///< mag samples that may wait for a later IMU sample
  /// Why the options are unusable, or nothing.
  [[nodiscard]] std::optional<std::string> validate() const;
};

/// What the pairer dropped, by reason.
struct ImuMagPairerCounts {
  std::size_t imu_stale = 0;      ///< IMU samples whose stamp was not after the previous one
  std::size_t mag_stale = 0;      ///< mag samples whose stamp was not after the previous one
  std::size_t mag_late = 0;       ///< mag samples whose nearest IMU sample was already released
  std::size_t mag_surplus = 0;    ///< mag samples that lost to a nearer one for the same IMU sample
  std::size_t mag_unpaired = 0;   ///< mag samples that waited in vain for a later IMU sample
  std::size_t imu_overflow = 0;   ///< IMU samples dropped because the caller pushed into a full queue
  std::size_t paired = 0;         ///< released IMU samples that carry a mag sample
  [[nodiscard]] std::size_t magDropped() const { return mag_stale + mag_late + mag_surplus + mag_unpaired; }
};

class ImuMagPairer {
 public:
  /// Throws std::invalid_argument when options.validate() says why not.
  explicit ImuMagPairer(const ImuMagPairerOptions& options = {});

  /// One IMU sample: its stamp [ns], the channels it carries (Channel::accel and/or gyro) and
  /// their values [g, deg/s]. False when it was dropped as stale.
  bool pushImu(std::int64_t t_ns, std::uint8_t channels, const Vec3& accel_g, const Vec3& gyro_dps);
  /// One mag sample: its stamp [ns] and field [µT]. False when it was dropped at once (stale or
  /// late); a mag sample accepted now may still lose later (surplus, unpaired).
  bool pushMag(std::int64_t t_ns, const Vec3& mag_uT);
  /// The oldest IMU sample once it is final, with its mag sample if one was attached.
  [[nodiscard]] std::optional<Sample> pop();
  /// The oldest waiting IMU sample whether final or not (the end of a stream); nullopt when none.
  [[nodiscard]] std::optional<Sample> popAny();

  [[nodiscard]] const ImuMagPairerCounts& counts() const { return counts_; }
  [[nodiscard]] std::size_t waitingImu() const { return imu_size_; }
  [[nodiscard]] std::size_t waitingMag() const { return mag_size_; }

 private:
  struct Imu {
    std::int64_t t_ns = 0;
    std::uint8_t channels = 0;
    Vec3 accel_g = Vec3::Zero();
    Vec3 gyro_dps = Vec3::Zero();
    bool has_mag = false;
    std::int64_t mag_dist_ns = 0;  ///< |t_mag − t_ns| of the attached mag sample
    Vec3 mag_uT = Vec3::Zero();
  };
  struct Mag {
    std::int64_t t_ns = 0;
    Vec3 mag_uT = Vec3::Zero();
  };
  Imu& imuAt(std::size_t i) { return imu_[(imu_head_ + i) % imu_.size()]; }
  [[nodiscard]] const Imu& imuAt(std::size_t i) const { return imu_[(imu_head_ + i) % imu_.size()]; }
  Mag& magAt(std::size_t i) { return mag_[(mag_head_ + i) % mag_.size()]; }
  /// Gives the mag sample to its nearest IMU sample; the IMU stream has a sample at or after it.
  void place(const Mag& m);
  void attach(Imu& imu, const Mag& m, std::int64_t dist_ns);
  [[nodiscard]] bool final(std::size_t i) const;
  Sample release();

  ImuMagPairerOptions o_;
  std::vector<Imu> imu_;  ///< ring of waiting IMU samples, oldest at imu_head_
  std::size_t imu_head_ = 0, imu_size_ = 0;
  std::vector<Mag> mag_;  ///< ring of mag samples after the newest IMU sample
  std::size_t mag_head_ = 0, mag_size_ = 0;
  std::optional<std::int64_t> last_imu_t_;       ///< newest IMU stamp accepted [ns]
  std::optional<std::int64_t> last_released_t_;  ///< stamp of the last released IMU sample [ns]
  std::optional<std::int64_t> last_mag_t_;       ///< newest mag stamp accepted [ns]
  ImuMagPairerCounts counts_;
};

}  // namespace imucal::service
