// Stillness detector: see stillness.hpp for the model and the numerics.
#include <imucal/estimator/stillness.hpp>

#include <cmath>
#include <sstream>

namespace imucal {

namespace {

bool finite3(const Vec3& v) { return v.allFinite(); }

std::string fmt(const char* what, double v) {
  std::ostringstream os;
  os << what << " = " << v;
  return os.str();
}

}  // namespace

const char* name(StillnessStatus s) {
  switch (s) {
    case StillnessStatus::rejected_nonfinite: return "rejected_nonfinite";
    case StillnessStatus::rejected_missing: return "rejected_missing";
    case StillnessStatus::rejected_time: return "rejected_time";
    case StillnessStatus::filling: return "filling";
    case StillnessStatus::moving: return "moving";
    case StillnessStatus::settling: return "settling";
    case StillnessStatus::committed: return "committed";
  }
  return "?";
}

std::size_t StillnessOptions::windowSamples() const {
  const double w = std::round(window_s * nominal_rate_hz);
  return w > 0 && std::isfinite(w) ? static_cast<std::size_t>(w) : 0;
}

std::optional<std::string> StillnessOptions::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(window_s)) return fmt("window_s must be > 0 [s], got", window_s);
  if (!positive(nominal_rate_hz)) return fmt("nominal_rate_hz must be > 0 [Hz], got", nominal_rate_hz);
  if (windowSamples() < 5) {
    return "window_s * nominal_rate_hz must give at least 5 samples, got " +
           std::to_string(windowSamples());
  }
  if (windowSamples() > 1'000'000) return "window longer than 1e6 samples";
  if (!positive(gyro_std_max_dps)) return fmt("gyro_std_max_dps must be > 0 [deg/s], got", gyro_std_max_dps);
  if (!positive(gyro_mean_max_dps)) return fmt("gyro_mean_max_dps must be > 0 [deg/s], got", gyro_mean_max_dps);
  if (!positive(accel_std_max_g)) return fmt("accel_std_max_g must be > 0 [g], got", accel_std_max_g);
  if (!positive(temp_change_max_c)) return fmt("temp_change_max_c must be > 0 [degC], got", temp_change_max_c);
  if (!(std::isfinite(commit_after_s) && commit_after_s >= window_s)) {
    return fmt("commit_after_s must be >= window_s [s], got", commit_after_s);
  }
  if (!positive(max_gap_s)) return fmt("max_gap_s must be > 0 [s], got", max_gap_s);
  return std::nullopt;
}

Result<StillnessDetector, std::string> StillnessDetector::create(const StillnessOptions& options) {
  if (auto why = options.validate()) return Unexpected{*why};
  return StillnessDetector(options);
}

StillnessDetector::StillnessDetector(const StillnessOptions& options)
    : options_(options), ring_(options.windowSamples()) {}

void StillnessDetector::restart() {
  head_ = 0;
  count_ = 0;
  since_rebuild_ = 0;
  temp_missing_ = 0;
  s1_gyro_.setZero();
  s2_gyro_.setZero();
  s1_accel_.setZero();
  s2_accel_.setZero();
  in_period_ = false;
  period_committed_ = false;
  period_n_ = 0;
}

void StillnessDetector::rebuildSums() {
  // Exact sums relative to the newest sample: no accumulated add/subtract round-off.
  const std::size_t w = ring_.size();
  const Entry& newest = ring_[(head_ + count_ - 1) % w];
  ref_gyro_ = newest.gyro;
  ref_accel_ = newest.accel;
  s1_gyro_.setZero();
  s2_gyro_.setZero();
  s1_accel_.setZero();
  s2_accel_.setZero();
  for (std::size_t i = 0; i < count_; ++i) {
    const Entry& e = ring_[(head_ + i) % w];
    const Vec3 dg = e.gyro - ref_gyro_;
    const Vec3 da = e.accel - ref_accel_;
    s1_gyro_ += dg;
    s2_gyro_ += dg.cwiseAbs2();
    s1_accel_ += da;
    s2_accel_ += da.cwiseAbs2();
  }
  since_rebuild_ = 0;
}

Vec3 StillnessDetector::windowGyroMean() const {
  if (count_ == 0) return Vec3::Zero();
  return ref_gyro_ + s1_gyro_ / static_cast<double>(count_);
}

Vec3 StillnessDetector::windowGyroStd() const {
  if (count_ < 2) return Vec3::Zero();
  const double n = static_cast<double>(count_);
  const Vec3 m = s1_gyro_ / n;
  return ((s2_gyro_ / n - m.cwiseAbs2()).cwiseMax(0.0) * (n / (n - 1))).cwiseSqrt();
}

Vec3 StillnessDetector::windowAccelStd() const {
  if (count_ < 2) return Vec3::Zero();
  const double n = static_cast<double>(count_);
  const Vec3 m = s1_accel_ / n;
  return ((s2_accel_ / n - m.cwiseAbs2()).cwiseMax(0.0) * (n / (n - 1))).cwiseSqrt();
}

bool StillnessDetector::windowStill() const {
  if (count_ < ring_.size()) return false;
  // Variances against squared thresholds (no square roots per sample).
  const double n = static_cast<double>(count_);
  const double unbias = n / (n - 1);
  const Vec3 mg = s1_gyro_ / n;
  const Vec3 var_g = (s2_gyro_ / n - mg.cwiseAbs2()) * unbias;
  const double gmax = options_.gyro_std_max_dps;
  if ((var_g.array() > gmax * gmax).any()) return false;
  if (((ref_gyro_ + mg).cwiseAbs().array() > options_.gyro_mean_max_dps).any()) return false;
  const Vec3 ma = s1_accel_ / n;
  const Vec3 var_a = (s2_accel_ / n - ma.cwiseAbs2()) * unbias;
  const double amax = options_.accel_std_max_g;
  if ((var_a.array() > amax * amax).any()) return false;
  if (temp_missing_ == 0) {
    const std::size_t w = ring_.size();
    const double t_old = ring_[head_].temp_c;
    const double t_new = ring_[(head_ + count_ - 1) % w].temp_c;
    if (std::abs(t_new - t_old) > options_.temp_change_max_c) return false;
  }
  return true;
}

void StillnessDetector::publish() {
  const double n = static_cast<double>(period_n_);
  StillBias b;
  b.bias_dps = period_mean_;
  b.std_dps = n > 1 ? Vec3((period_m2_ / (n - 1)).cwiseSqrt()) : Vec3::Zero();
  b.stderr_dps = b.std_dps / std::sqrt(n);
  b.samples = period_n_;
  b.t_begin_ns = period_t0_ns_;
  b.t_end_ns = last_t_ns_;
  bias_ = b;
}

StillnessStatus StillnessDetector::update(const Sample& s) {
  // Validate before touching anything.
  if (!s.has(Channel::gyro) || !s.has(Channel::accel)) {
    ++counters_.rejected_missing;
    return StillnessStatus::rejected_missing;
  }
  const bool has_temp = s.has(Channel::temp);
  if (!finite3(s.gyro_dps) || !finite3(s.accel_g) || (has_temp && !std::isfinite(s.temp_c))) {
    ++counters_.rejected_nonfinite;
    return StillnessStatus::rejected_nonfinite;
  }
  if (have_last_ && s.t_ns <= last_t_ns_) {
    ++counters_.rejected_time;
    return StillnessStatus::rejected_time;
  }
  if (have_last_ &&
      static_cast<double>(s.t_ns - last_t_ns_) * 1e-9 > options_.max_gap_s) {
    ++counters_.gaps;
    restart();
  }
  have_last_ = true;
  last_t_ns_ = s.t_ns;
  ++counters_.samples;

  // Push into the ring (evicting the oldest when full).
  const std::size_t w = ring_.size();
  if (count_ == w) {
    const Entry& old = ring_[head_];
    const Vec3 dg = old.gyro - ref_gyro_;
    const Vec3 da = old.accel - ref_accel_;
    s1_gyro_ -= dg;
    s2_gyro_ -= dg.cwiseAbs2();
    s1_accel_ -= da;
    s2_accel_ -= da.cwiseAbs2();
    if (!old.has_temp) --temp_missing_;
    head_ = (head_ + 1) % w;
    --count_;
  }
  if (count_ == 0) {
    ref_gyro_ = s.gyro_dps;
    ref_accel_ = s.accel_g;
  }
  ring_[(head_ + count_) % w] = Entry{s.gyro_dps, s.accel_g, has_temp ? s.temp_c : 0.0, has_temp, s.t_ns};
  ++count_;
  if (!has_temp) ++temp_missing_;
  const Vec3 dg = s.gyro_dps - ref_gyro_;
  const Vec3 da = s.accel_g - ref_accel_;
  s1_gyro_ += dg;
  s2_gyro_ += dg.cwiseAbs2();
  s1_accel_ += da;
  s2_accel_ += da.cwiseAbs2();
  if (++since_rebuild_ >= w) rebuildSums();

  if (count_ < w) return StillnessStatus::filling;
  if (!windowStill()) {
    in_period_ = false;
    period_committed_ = false;
    return StillnessStatus::moving;
  }
  if (!in_period_) {
    // A new still period: it starts with the W samples of this window.
    in_period_ = true;
    period_committed_ = false;
    period_n_ = static_cast<std::int64_t>(w);
    period_t0_ns_ = ring_[head_].t_ns;
    const double n = static_cast<double>(w);
    const Vec3 m = s1_gyro_ / n;
    period_mean_ = ref_gyro_ + m;
    period_m2_ = (s2_gyro_ - n * m.cwiseAbs2()).cwiseMax(0.0);
  } else {
    // Welford: one more still sample.
    ++period_n_;
    const Vec3 delta = s.gyro_dps - period_mean_;
    period_mean_ += delta / static_cast<double>(period_n_);
    period_m2_ += delta.cwiseProduct(s.gyro_dps - period_mean_);
  }
  const double still_s = static_cast<double>(s.t_ns - period_t0_ns_) * 1e-9;
  if (!period_committed_ && still_s + 1e-9 >= options_.commit_after_s) {
    period_committed_ = true;
    ++counters_.commits;
  }
  if (!period_committed_) return StillnessStatus::settling;
  publish();
  return StillnessStatus::committed;
}

}  // namespace imucal
