// ImuMagPairer (service/imu_mag_pairer.hpp): the time pairing of a magnetometer stream with an
// IMU stream of another rate (the ros2: source), with exact expected pairings.
#include <imucal/service/imu_mag_pairer.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <optional>
#include <vector>

namespace imucal::service {
namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kT0 = 1'700'000'000'000'000'000;  // ROS time, ns since the epoch
double code(std::int64_t t) { return static_cast<double>((t - kT0) / 1000); }
std::int64_t decode(double x) { return kT0 + static_cast<std::int64_t>(x) * 1000; }
constexpr std::uint8_t kAccelGyro =
    static_cast<std::uint8_t>(Channel::accel) | static_cast<std::uint8_t>(Channel::gyro);

/// One released sample: its IMU stamp and the stamp of the mag sample it carries (a sample's x
/// value is its stamp in µs after kT0, so the attachment can be read back).
struct Out {
  std::int64_t imu_t = 0;
  std::optional<std::int64_t> mag_t;
  std::int64_t released_at = 0;  ///< the newest IMU stamp pushed when it was released
  friend bool operator==(const Out& a, const Out& b) { return a.imu_t == b.imu_t && a.mag_t == b.mag_t; }
};

struct Played {
  std::vector<Out> out;
  ImuMagPairerCounts counts;
};

/// Feeds both streams in the order they arrive (mag sample j arrives at mag[j] + mag_lag; ties:
/// the IMU sample first), pops after every push, and drains at the end.
Played play(const std::vector<std::int64_t>& imu, const std::vector<std::int64_t>& mag, std::int64_t mag_lag = 0,
         ImuMagPairerOptions o = {}) {
  ImuMagPairer p(o);
  Played r;
  std::size_t i = 0, j = 0;
  std::int64_t newest = 0;
  auto drain = [&] {
    while (auto s = p.pop()) {
      Out x{s->t_ns, std::nullopt, newest};
      if (s->has(Channel::mag)) x.mag_t = decode(s->mag_uT.x());
      EXPECT_TRUE(s->has(Channel::time) && s->has(Channel::accel) && s->has(Channel::gyro));
      EXPECT_EQ(s->accel_g.x(), code(s->t_ns));
      r.out.push_back(x);
    }
  };
  while (i < imu.size() || j < mag.size()) {
    const bool take_imu = j >= mag.size() || (i < imu.size() && imu[i] <= mag[j] + mag_lag);
    if (take_imu) {
      (void)p.pushImu(imu[i], kAccelGyro, Vec3(code(imu[i]), 0, 0), Vec3::Zero());
      newest = std::max(newest, imu[i]);
      ++i;
    } else {
      (void)p.pushMag(mag[j], Vec3(code(mag[j]), 0, 0));
      ++j;
    }
    drain();
  }
  while (auto s = p.popAny()) {
    Out x{s->t_ns, std::nullopt, newest};
    if (s->has(Channel::mag)) x.mag_t = decode(s->mag_uT.x());
    r.out.push_back(x);
  }
  r.counts = p.counts();
  return r;
}

/// n stamps from t0 every period [ns].
std::vector<std::int64_t> stamps(std::int64_t t0, std::int64_t period, std::size_t n) {
  std::vector<std::int64_t> v(n);
  for (std::size_t k = 0; k < n; ++k) v[k] = t0 + static_cast<std::int64_t>(k) * period;
  return v;
}

TEST(ImuMagPairer, At400HzImuAnd100HzMagEveryMagGoesToTheNearestImuSample) {
  // IMU every 2.5 ms, mag every 10 ms at +1 ms: 1 ms to IMU 4j, 1.5 ms to IMU 4j+1.
  const auto imu = stamps(kT0, 2'500'000, 400);
  const auto mag = stamps(kT0 + kMs, 10 * kMs, 100);
  const Played r = play(imu, mag);
  ASSERT_EQ(r.out.size(), imu.size());
  for (std::size_t k = 0; k < imu.size(); ++k) {
    EXPECT_EQ(r.out[k].imu_t, imu[k]);
    if (k % 4 == 0) {
      EXPECT_EQ(r.out[k].mag_t, mag[k / 4]) << "IMU " << k;
    } else {
      EXPECT_FALSE(r.out[k].mag_t) << "IMU " << k;
    }
  }
  EXPECT_EQ(r.counts.paired, mag.size());
  EXPECT_EQ(r.counts.magDropped(), 0U);
}

TEST(ImuMagPairer, At200HzImuAnd50HzMagAMagCloserToTheNextImuSampleGoesThere) {
  // IMU every 5 ms, mag every 20 ms at +3 ms: 2 ms to IMU 4j+1, 3 ms to IMU 4j.
  const auto imu = stamps(kT0, 5 * kMs, 200);
  const auto mag = stamps(kT0 + 3 * kMs, 20 * kMs, 50);
  for (const std::int64_t lag : {std::int64_t{0}, 30 * kMs, -30 * kMs}) {
    // The mag's messages arriving 30 ms after or before the IMU's of the same time: the same pairs.
    const Played r = play(imu, mag, lag);
    ASSERT_EQ(r.out.size(), imu.size()) << "lag " << lag;
    for (std::size_t k = 0; k < imu.size(); ++k) {
      EXPECT_EQ(r.out[k].imu_t, imu[k]);
      if (k % 4 == 1) {
        EXPECT_EQ(r.out[k].mag_t, mag[k / 4]) << "IMU " << k << " lag " << lag;
      } else {
        EXPECT_FALSE(r.out[k].mag_t) << "IMU " << k << " lag " << lag;
      }
    }
    EXPECT_EQ(r.counts.paired, mag.size());
    EXPECT_EQ(r.counts.magDropped(), 0U);
  }
}

TEST(ImuMagPairer, AtEqualRatesEachImuSampleGetsTheMagSampleBesideIt) {
  // 100 Hz both, mag 4 ms after its IMU sample (6 ms before the next); one IMU sample more at
  // the end (a mag sample after the last IMU sample waits for the next one).
  const auto imu = stamps(kT0, 10 * kMs, 101);
  const auto mag = stamps(kT0 + 4 * kMs, 10 * kMs, 100);
  const Played r = play(imu, mag);
  ASSERT_EQ(r.out.size(), imu.size());
  for (std::size_t k = 0; k < mag.size(); ++k) EXPECT_EQ(r.out[k].mag_t, mag[k]) << "IMU " << k;
  EXPECT_FALSE(r.out.back().mag_t);
  EXPECT_EQ(r.counts.magDropped(), 0U);
}

TEST(ImuMagPairer, AMagFasterThanTheImuHasItsSurplusDroppedAndEachImuKeepsTheNearest) {
  // IMU every 20 ms, mag every 10 ms at +2 ms: mag 2j+0 is 2 ms after IMU j; mag 2j+1 is 8 ms
  // before IMU j+1 and loses to mag 2j+2, 2 ms after it. The last mag (99) has no rival.
  const auto imu = stamps(kT0, 20 * kMs, 51);
  const auto mag = stamps(kT0 + 2 * kMs, 10 * kMs, 100);
  const Played r = play(imu, mag);
  ASSERT_EQ(r.out.size(), imu.size());
  for (std::size_t k = 0; k < 50; ++k) EXPECT_EQ(r.out[k].mag_t, mag[2 * k]) << "IMU " << k;
  EXPECT_EQ(r.out[50].mag_t, mag[99]);
  EXPECT_EQ(r.counts.mag_surplus, 49U);
  EXPECT_EQ(r.counts.paired, 51U);
}

TEST(ImuMagPairer, AStoppedMagStreamDelaysTheImuByAtMostTheHoldWindow) {
  // 200 Hz IMU for 1 s, 50 Hz mag for the first 0.5 s only.
  const auto imu = stamps(kT0, 5 * kMs, 200);
  const auto mag = stamps(kT0 + 3 * kMs, 20 * kMs, 25);
  ImuMagPairerOptions o;
  o.hold_ns = 100 * kMs;
  const Played r = play(imu, mag, 0, o);
  ASSERT_EQ(r.out.size(), imu.size());
  std::int64_t worst = 0;
  for (std::size_t k = 0; k < imu.size(); ++k) {
    EXPECT_EQ(r.out[k].imu_t, imu[k]);
    EXPECT_EQ(r.out[k].mag_t.has_value(), k % 4 == 1 && k / 4 < mag.size()) << "IMU " << k;
    if (k + 21 < imu.size()) worst = std::max(worst, r.out[k].released_at - r.out[k].imu_t);
  }
  // Released at the first IMU sample more than the hold after it: hold + one IMU period.
  EXPECT_EQ(worst, 105 * kMs);
  EXPECT_EQ(r.counts.paired, mag.size());
}

TEST(ImuMagPairer, WhileTheMagStreamRunsAnImuSampleWaitsOnlyForTheNextMagSample) {
  const auto imu = stamps(kT0, 5 * kMs, 200);
  const auto mag = stamps(kT0 + 3 * kMs, 20 * kMs, 50);
  const Played r = play(imu, mag);
  std::int64_t worst = 0;
  for (std::size_t k = 0; k + 8 < r.out.size(); ++k) worst = std::max(worst, r.out[k].released_at - r.out[k].imu_t);
  // IMU 4j+2 (t = 20j + 10 ms) waits for the mag at 20j + 23 ms, which arrives after IMU 4j+4.
  EXPECT_LE(worst, 25 * kMs);
}

TEST(ImuMagPairer, OutOfOrderAndDuplicateStampsAreDroppedAndCountedPerStream) {
  const std::vector<std::int64_t> imu = {kT0, kT0 + 10 * kMs, kT0 + 10 * kMs, kT0 + 5 * kMs, kT0 + 20 * kMs,
                                         kT0 + 30 * kMs, kT0 + 40 * kMs};
  const std::vector<std::int64_t> mag = {kT0 + 1 * kMs, kT0 + 1 * kMs, kT0 + 21 * kMs, kT0 + 11 * kMs,
                                         kT0 + 31 * kMs};
  // Arrival order: all IMU first, then the mags (each placed at once).
  ImuMagPairer p;
  for (const auto t : imu) (void)p.pushImu(t, kAccelGyro, Vec3::Zero(), Vec3::Zero());
  EXPECT_TRUE(p.pushMag(mag[0], Vec3(1, 0, 0)));
  EXPECT_FALSE(p.pushMag(mag[1], Vec3(2, 0, 0)));  // duplicate
  EXPECT_TRUE(p.pushMag(mag[2], Vec3(3, 0, 0)));
  EXPECT_FALSE(p.pushMag(mag[3], Vec3(4, 0, 0)));  // back in time
  EXPECT_TRUE(p.pushMag(mag[4], Vec3(5, 0, 0)));
  EXPECT_EQ(p.counts().imu_stale, 2U);
  EXPECT_EQ(p.counts().mag_stale, 2U);
  std::vector<Out> out;
  while (auto s = p.popAny()) {
    out.push_back({s->t_ns, s->has(Channel::mag) ? std::optional<std::int64_t>(static_cast<std::int64_t>(s->mag_uT.x())) : std::nullopt, 0});
  }
  const std::vector<Out> want = {{kT0, 1, 0}, {kT0 + 10 * kMs, std::nullopt, 0}, {kT0 + 20 * kMs, 3, 0}, {kT0 + 30 * kMs, 5, 0},
                               {kT0 + 40 * kMs, std::nullopt, 0}};
  EXPECT_EQ(out, want);
}

TEST(ImuMagPairer, AMagSampleMoreThanTheHoldLateIsDroppedAsLate) {
  ImuMagPairer p;
  for (int k = 0; k <= 30; ++k) {
    (void)p.pushImu(kT0 + k * 5 * kMs, kAccelGyro, Vec3::Zero(), Vec3::Zero());
    while (p.pop()) {
    }
  }
  // IMU 0..9 (0..45 ms) are gone (the newest, 150 ms, is more than 100 ms after them); a mag at
  // 21 ms belongs to IMU 4 (20 ms).
  EXPECT_FALSE(p.pushMag(kT0 + 21 * kMs, Vec3::Zero()));
  EXPECT_EQ(p.counts().mag_late, 1U);
  // One at 101 ms belongs to IMU 20 (100 ms), still waiting.
  EXPECT_TRUE(p.pushMag(kT0 + 101 * kMs, Vec3(7, 0, 0)));
  std::optional<Sample> s;
  while ((s = p.popAny()) && s->t_ns != kT0 + 100 * kMs) {
  }
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->has(Channel::mag));
  EXPECT_EQ(s->mag_uT.x(), 7.0);
}

TEST(ImuMagPairer, WithoutAMagStreamImuSamplesPassAtOnceWithTheirOwnChannels) {
  ImuMagPairerOptions o;
  o.mag = false;
  ImuMagPairer p(o);
  EXPECT_TRUE(p.pushImu(kT0, static_cast<std::uint8_t>(Channel::gyro), Vec3::Zero(), Vec3(1, 2, 3)));
  const auto s = p.pop();
  ASSERT_TRUE(s);
  EXPECT_EQ(s->present, static_cast<std::uint8_t>(static_cast<std::uint8_t>(Channel::gyro) |
                                                  static_cast<std::uint8_t>(Channel::time)));
  EXPECT_EQ(s->gyro_dps, Vec3(1, 2, 3));
  EXPECT_FALSE(p.pop());
}

TEST(ImuMagPairer, MagSamplesWaitingForAStoppedImuStreamAreBoundedAndCounted) {
  ImuMagPairerOptions o;
  o.mag_capacity = 4;
  ImuMagPairer p(o);
  (void)p.pushImu(kT0, kAccelGyro, Vec3::Zero(), Vec3::Zero());
  for (int k = 1; k <= 10; ++k) EXPECT_TRUE(p.pushMag(kT0 + k * kMs, Vec3::Zero()));
  EXPECT_EQ(p.waitingMag(), 4U);
  EXPECT_EQ(p.counts().mag_unpaired, 6U);
}

TEST(ImuMagPairer, OptionsThatCannotWorkAreRefused) {
  ImuMagPairerOptions o;
  o.hold_ns = 0;
  EXPECT_TRUE(o.validate());
  EXPECT_THROW(ImuMagPairer{o}, std::invalid_argument);
}

}  // namespace
}  // namespace imucal::service
