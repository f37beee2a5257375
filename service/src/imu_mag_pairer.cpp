#include <imucal/service/imu_mag_pairer.hpp>

#include <imucal/service/span_clock.hpp>

#include <limits>
#include <stdexcept>

namespace imucal::service {

std::optional<std::string> ImuMagPairerOptions::validate() const {
  if (hold_ns <= 0) return "the hold window must be positive (got " + std::to_string(hold_ns) + " ns)";
  if (imu_capacity < 2) return "imu_capacity must be at least 2";
  if (mag_capacity < 1) return "mag_capacity must be at least 1";
  return std::nullopt;
}

ImuMagPairer::ImuMagPairer(const ImuMagPairerOptions& options) : o_(options) {
  if (auto why = o_.validate()) throw std::invalid_argument("ImuMagPairer: " + *why);
  imu_.resize(o_.imu_capacity);
  mag_.resize(o_.mag_capacity);
}

bool ImuMagPairer::pushImu(std::int64_t t_ns, std::uint8_t channels, const Vec3& accel_g,
                           const Vec3& gyro_dps) {
  if (last_imu_t_ && t_ns <= *last_imu_t_) {
    ++counts_.imu_stale;
    return false;
  }
  if (imu_size_ == imu_.size()) {  // the caller did not pop: the oldest is lost
    imu_head_ = (imu_head_ + 1) % imu_.size();
    --imu_size_;
    ++counts_.imu_overflow;
  }
  Imu& slot = imu_[(imu_head_ + imu_size_) % imu_.size()];
  slot = Imu{t_ns, channels, accel_g, gyro_dps, false, 0, Vec3::Zero()};
  ++imu_size_;
  last_imu_t_ = t_ns;
  // The mag samples that waited for an IMU sample at or after them.
  while (mag_size_ > 0 && magAt(0).t_ns <= t_ns) {
    const Mag m = magAt(0);
    mag_head_ = (mag_head_ + 1) % mag_.size();
    --mag_size_;
    place(m);
  }
  return true;
}

bool ImuMagPairer::pushMag(std::int64_t t_ns, const Vec3& mag_uT) {
  if (last_mag_t_ && t_ns <= *last_mag_t_) {
    ++counts_.mag_stale;
    return false;
  }
  last_mag_t_ = t_ns;
  if (!o_.mag) {
    ++counts_.mag_unpaired;
    return false;
  }
  const Mag m{t_ns, mag_uT};
  if (last_imu_t_ && t_ns <= *last_imu_t_) {
    const std::size_t before = counts_.mag_late + counts_.mag_unpaired;
    place(m);
    return counts_.mag_late + counts_.mag_unpaired == before;
  }
  if (mag_size_ == mag_.size()) {  // the IMU stream stopped: the oldest waiting one gives up
    mag_head_ = (mag_head_ + 1) % mag_.size();
    --mag_size_;
    ++counts_.mag_unpaired;
  }
  mag_[(mag_head_ + mag_size_) % mag_.size()] = m;
  ++mag_size_;
  return true;
}

void ImuMagPairer::place(const Mag& m) {
  if (last_released_t_ && m.t_ns <= *last_released_t_) {  // the IMU samples around it are gone
    ++counts_.mag_late;
    return;
  }
  // succ: the first IMU sample at or after m (searched from the newest: m is usually recent).
  std::size_t succ = imu_size_;
  for (std::size_t j = imu_size_; j > 0; --j) {
    if (imuAt(j - 1).t_ns < m.t_ns) break;
    succ = j - 1;
  }
  if (succ == imu_size_) {  // every IMU sample at or after m was released already
    ++counts_.mag_late;
    return;
  }
  const std::int64_t d_succ = saturatingSub(imuAt(succ).t_ns, m.t_ns);
  std::optional<std::int64_t> pred_t;
  if (succ > 0) {
    pred_t = imuAt(succ - 1).t_ns;
  } else if (last_released_t_ && *last_released_t_ < m.t_ns) {
    pred_t = last_released_t_;
  }
  const std::int64_t d_pred = pred_t ? saturatingSub(m.t_ns, *pred_t) : std::numeric_limits<std::int64_t>::max();
  const bool to_pred = pred_t && d_pred <= d_succ;  // a tie goes to the earlier IMU sample
  const std::int64_t d = to_pred ? d_pred : d_succ;
  if (d > o_.hold_ns) {  // no IMU sample near it
    ++counts_.mag_unpaired;
    return;
  }
  if (to_pred && succ == 0) {  // the nearest IMU sample is gone
    ++counts_.mag_late;
    return;
  }
  attach(imuAt(to_pred ? succ - 1 : succ), m, d);
}

void ImuMagPairer::attach(Imu& imu, const Mag& m, std::int64_t dist_ns) {
  if (imu.has_mag) {
    ++counts_.mag_surplus;                   // one of the two loses
    if (imu.mag_dist_ns <= dist_ns) return;  // a tie keeps the earlier
  }
  imu.has_mag = true;
  imu.mag_dist_ns = dist_ns;
  imu.mag_uT = m.mag_uT;
}

bool ImuMagPairer::final(std::size_t i) const {
  if (!o_.mag) return true;
  const Imu& a = imuAt(i);
  if (saturatingSub(*last_imu_t_, a.t_ns) > o_.hold_ns) return true;
  if (i + 1 >= imu_size_ || !last_mag_t_) return false;
  const std::int64_t mid = a.t_ns + saturatingSub(imuAt(i + 1).t_ns, a.t_ns) / 2;
  return *last_mag_t_ >= mid;
}

Sample ImuMagPairer::release() {
  const Imu& a = imu_[imu_head_];
  Sample s;
  s.t_ns = a.t_ns;
  s.present = static_cast<std::uint8_t>(a.channels | static_cast<std::uint8_t>(Channel::time));
  s.accel_g = a.accel_g;
  s.gyro_dps = a.gyro_dps;
  if (a.has_mag) {
    s.mag_uT = a.mag_uT;
    s.set(Channel::mag);
    ++counts_.paired;
  }
  last_released_t_ = a.t_ns;
  imu_head_ = (imu_head_ + 1) % imu_.size();
  --imu_size_;
  return s;
}

std::optional<Sample> ImuMagPairer::pop() {
  if (imu_size_ == 0 || !final(0)) return std::nullopt;
  return release();
}

std::optional<Sample> ImuMagPairer::popAny() {
  if (imu_size_ == 0) return std::nullopt;
  return release();
}

}  // namespace imucal::service
