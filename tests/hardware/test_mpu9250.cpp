// Specifications of the MPU-9250 + AK8963 driver (issue 5, items 2 and 3) against a simulated
// register bank: a model of the two chips' registers as the datasheets describe them, with
// faults the test switches on (a wrong WHO_AM_I or WIA, a magnetometer that never becomes ready,
// overflow, a bus error in the middle of a read). Expected values are computed here from the
// datasheet formulas, not taken from the driver.
#include <gtest/gtest.h>

#include <imucal/hardware/mpu9250.hpp>

#include <array>
#include <deque>
#include <map>
#include <thread>

#include "eigen_near.hpp"

namespace {

using namespace std::chrono_literals;
using imucal::Channel;
using imucal::Mat3;
using imucal::Vec3;
using namespace imucal::hw;
namespace reg = imucal::hw::mpu9250;
using imucal::Unexpected;

/// The MPU-9250 at 0x68 and, with the bypass enabled, the AK8963 at 0x0C.
class SimBank final : public I2cBus {
 public:
  struct MagSample {
    std::array<std::int16_t, 3> h{};
    bool hofl = false;
  };
  std::array<std::uint8_t, 128> mpu{};
  std::array<std::uint8_t, 32> ak{};
  std::array<std::uint8_t, 3> asa{128, 128, 128};
  std::deque<MagSample> mag_queue;   ///< measurements waiting (DRDY while non-empty)
  bool mag_never_ready = false;
  std::map<std::pair<int, int>, std::vector<std::uint8_t>> writes;  ///< (device, reg) -> values
  int fail_read_of_reg = -1;         ///< a read starting at this register fails ...
  int fail_count = 0;                ///< ... this many times
  bool fail_everything = false;
  int st1_reads = 0;

  /// One magnetometer measurement waits, so that initialisation sees DRDY.
  SimBank() {
    mpu[reg::kWhoAmI] = reg::kWhoAmI9250;
    ak[reg::kAkWia] = reg::kAkWiaValue;
    mag_queue.push_back({});
  }
  void setMpuCounts(std::array<std::int16_t, 3> a, std::int16_t t, std::array<std::int16_t, 3> g) {
    const auto put = [this](int r, std::int16_t v) {  // big-endian (RM: _H at the lower address)
      mpu[static_cast<std::size_t>(r)] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(v) >> 8U);
      mpu[static_cast<std::size_t>(r + 1)] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(v) & 0xFFU);
    };
    for (int i = 0; i < 3; ++i) put(0x3B + 2 * i, a[static_cast<std::size_t>(i)]);
    put(0x41, t);
    for (int i = 0; i < 3; ++i) put(0x43 + 2 * i, g[static_cast<std::size_t>(i)]);
  }
  /// The measurement the next read finds (replacing the one left from initialisation).
  void setMag(MagSample m) {
    mag_queue.clear();
    mag_queue.push_back(m);
  }
  [[nodiscard]] std::uint8_t lastWrite(int dev, int r) const {
    auto it = writes.find({dev, r});
    return it == writes.end() || it->second.empty() ? 0xEE : it->second.back();
  }

  BusStatus writeRegister(std::uint8_t device, std::uint8_t r, std::uint8_t value) override {
    if (fail_everything) return Unexpected{BusError{BusError::Code::io, "simulated bus failure"}};
    writes[{device, r}].push_back(value);
    if (device == 0x68) {
      mpu[r & 0x7FU] = value;
      if (r == reg::kPwrMgmt1 && value == 0x80) mpu[r] = 0x01;  // reset self-clears
      mpu[reg::kWhoAmI] = who_am_i;
      return std::monostate{};
    }
    if (device == reg::kAk8963Address && bypass()) {
      ak[r & 0x1FU] = value;
      return std::monostate{};
    }
    return Unexpected{BusError{BusError::Code::no_device, "no acknowledge"}};
  }

  BusStatus readRegisters(std::uint8_t device, std::uint8_t r, std::span<std::uint8_t> out) override {
    if (fail_everything || (r == fail_read_of_reg && fail_count > 0)) {
      if (!fail_everything) --fail_count;
      // A transfer that breaks after the first byte: the rest of `out` is garbage.
      if (!out.empty()) out[0] = 0x5A;
      return Unexpected{BusError{BusError::Code::io, "simulated bus error mid-read"}};
    }
    if (device == 0x68) {
      for (std::size_t i = 0; i < out.size(); ++i) out[i] = mpu[(r + i) & 0x7FU];
      return std::monostate{};
    }
    if (device != reg::kAk8963Address || !bypass()) {
      return Unexpected{BusError{BusError::Code::no_device, "no acknowledge"}};
    }
    const bool continuous2 = ak[reg::kAkCntl1] == reg::kCntl1Continuous2_16bit;
    for (std::size_t i = 0; i < out.size(); ++i) {
      const std::size_t a = (r + i) & 0x1FU;
      if (a == reg::kAkSt1) {
        ++st1_reads;
        out[i] = (continuous2 && !mag_never_ready && !mag_queue.empty()) ? reg::kSt1Drdy : 0;
      } else if (a >= reg::kAkHxl && a < reg::kAkSt2) {
        const MagSample m = mag_queue.empty() ? MagSample{} : mag_queue.front();
        const auto v = static_cast<std::uint16_t>(m.h[(a - reg::kAkHxl) / 2]);
        out[i] = ((a - reg::kAkHxl) % 2 == 0) ? static_cast<std::uint8_t>(v & 0xFFU)  // little-endian
                                               : static_cast<std::uint8_t>(v >> 8U);
      } else if (a == reg::kAkSt2) {
        out[i] = (!mag_queue.empty() && mag_queue.front().hofl) ? reg::kSt2Hofl : 0;
        if (!mag_queue.empty()) mag_queue.pop_front();  // reading ST2 releases the data
      } else if (a >= reg::kAkAsax && a < reg::kAkAsax + 3) {
        out[i] = ak[reg::kAkCntl1] == reg::kCntl1FuseRom ? asa[a - reg::kAkAsax] : 0;
      } else {
        out[i] = ak[a];
      }
    }
    return std::monostate{};
  }

  std::uint8_t who_am_i = reg::kWhoAmI9250;

 private:
  [[nodiscard]] bool bypass() const { return (mpu[reg::kIntPinCfg] & 0x02U) != 0; }
};

Mpu9250Options testOptions() {
  Mpu9250Options o;
  o.delay = [](std::chrono::microseconds) {};
  return o;
}

TEST(Mpu9250, InitialisationWritesTheDatasheetConfiguration) {
  SimBank bank;
  Mpu9250Options o = testOptions();
  o.rate_hz = 100.0;
  o.accel_range_g = 4;
  o.gyro_range_dps = 500;
  o.dlpf_cfg = 3;
  auto dev = Mpu9250::create(bank, o);
  ASSERT_TRUE(dev.ok()) << dev.error().message;
  EXPECT_EQ((bank.writes[{0x68, reg::kPwrMgmt1}]), (std::vector<std::uint8_t>{0x80, 0x01}));
  EXPECT_EQ(bank.lastWrite(0x68, reg::kSmplrtDiv), 9);  // 1 kHz / (1 + 9) = 100 Hz
  EXPECT_EQ(bank.lastWrite(0x68, reg::kConfig), 3);
  EXPECT_EQ(bank.lastWrite(0x68, reg::kGyroConfig), 1 << 3);   // FS_SEL = 1: ±500 deg/s
  EXPECT_EQ(bank.lastWrite(0x68, reg::kAccelConfig), 1 << 3);  // AFS_SEL = 1: ±4 g
  EXPECT_EQ(bank.lastWrite(0x68, reg::kAccelConfig2), 3);
  EXPECT_EQ(bank.lastWrite(0x68, reg::kIntPinCfg), 0x02);      // BYPASS_EN
  EXPECT_EQ((bank.writes[{0x0C, reg::kAkCntl1}]), (std::vector<std::uint8_t>{0x00, 0x0F, 0x00, 0x16}));
  EXPECT_DOUBLE_EQ(dev.value().sampleRateHz(), 100.0);
}

TEST(Mpu9250, AWrongWhoAmIIsRefusedWithTheValueItRead) {
  SimBank bank;
  bank.who_am_i = 0x70;
  bank.mpu[reg::kWhoAmI] = 0x70;
  auto dev = Mpu9250::create(bank, testOptions());
  ASSERT_FALSE(dev.ok());
  EXPECT_EQ(dev.error().code, Mpu9250Error::Code::wrong_device);
  EXPECT_NE(dev.error().message.find("0x70"), std::string::npos) << dev.error().message;
  EXPECT_TRUE(bank.writes.empty()) << "nothing is written to an unknown chip";
}

TEST(Mpu9250, TheMpu9255IsAccepted) {
  SimBank bank;
  bank.who_am_i = reg::kWhoAmI9255;
  bank.mpu[reg::kWhoAmI] = reg::kWhoAmI9255;
  auto dev = Mpu9250::create(bank, testOptions());
  ASSERT_TRUE(dev.ok()) << dev.error().message;
  EXPECT_EQ(dev.value().whoAmI(), 0x73);
}

TEST(Mpu9250, AWrongMagnetometerIdIsRefused) {
  SimBank bank;
  bank.ak[reg::kAkWia] = 0x00;
  auto dev = Mpu9250::create(bank, testOptions());
  ASSERT_FALSE(dev.ok());
  EXPECT_EQ(dev.error().code, Mpu9250Error::Code::wrong_device);
  EXPECT_NE(dev.error().message.find("WIA"), std::string::npos);
}

TEST(Mpu9250, AMagnetometerThatNeverBecomesReadyFailsAfterTheConfiguredPolls) {
  SimBank bank;
  bank.mag_never_ready = true;
  Mpu9250Options o = testOptions();
  o.mag_ready_polls = 7;
  auto dev = Mpu9250::create(bank, o);
  ASSERT_FALSE(dev.ok());
  EXPECT_EQ(dev.error().code, Mpu9250Error::Code::mag_not_ready);
  EXPECT_EQ(bank.st1_reads, 7);
}

TEST(Mpu9250, CountsConvertByFullScaleWithBigEndianMpuAndLittleEndianAk8963) {
  SimBank bank;
  Mpu9250Options o = testOptions();
  o.accel_range_g = 4;      // 8192 LSB/g
  o.gyro_range_dps = 2000;  // 16.4 LSB/(deg/s)
  o.mag_to_chip = Mat3::Identity();
  auto dev = Mpu9250::create(bank, o);
  ASSERT_TRUE(dev.ok());
  // 0x1234 = 4660 and 0xFF38 = -200: a byte-swapped read would give 0x3412 and 0x38FF.
  bank.setMpuCounts({0x1234, -200, 8192}, 3339, {0x0102, -164, 0});
  bank.setMag({{0x1234, -200, 1000}, false});
  auto r = dev.value().read();
  ASSERT_TRUE(r.ok()) << r.error().message;
  const auto& s = r.value().sample;
  EXPECT_EQ(r.value().accel_counts[0], 4660);
  EXPECT_EQ(r.value().mag_counts[0], 4660);
  EXPECT_NEAR(s.accel_g.x(), 4660.0 / 8192.0, 1e-12);
  EXPECT_NEAR(s.accel_g.y(), -200.0 / 8192.0, 1e-12);
  EXPECT_NEAR(s.accel_g.z(), 1.0, 1e-12);
  EXPECT_NEAR(s.gyro_dps.x(), 258.0 / 16.4, 1e-12);
  EXPECT_NEAR(s.gyro_dps.y(), -10.0, 1e-12);
  EXPECT_NEAR(s.temp_c, 3339.0 / 333.87 + 21.0, 1e-12);  // PS 3.4.2
  EXPECT_NEAR(s.mag_uT.x(), 4660 * 0.15, 1e-9);           // ASA = 128: H_adj = 1
  EXPECT_NEAR(s.mag_uT.y(), -200 * 0.15, 1e-9);
  EXPECT_NEAR(s.mag_uT.z(), 1000 * 0.15, 1e-9);
  EXPECT_TRUE(s.has(Channel::accel) && s.has(Channel::gyro) && s.has(Channel::mag) && s.has(Channel::temp));
}

TEST(Mpu9250, AsaAdjustmentAndTheDefaultAxisMapIntoTheBodyFrame) {
  SimBank bank;
  bank.asa = {176, 128, 64};  // H_adj = (ASA − 128)·0.5/128 + 1 = 1.1875, 1, 0.75
  auto dev = Mpu9250::create(bank, testOptions());
  ASSERT_TRUE(dev.ok());
  EXPECT_MATRIX_NEAR(dev.value().magAdjustment(), Vec3(1.1875, 1.0, 0.75), 1e-15);
  bank.setMag({{100, 200, 300}, false});
  auto r = dev.value().read();
  ASSERT_TRUE(r.ok());
  // AK8963 frame: (100·1.1875, 200·1, 300·0.75)·0.15 = (17.8125, 30, 33.75) µT. The body frame
  // (PS 9.1): x_b = y_ak, y_b = x_ak, z_b = −z_ak.
  EXPECT_MATRIX_NEAR(r.value().sample.mag_uT, Vec3(30.0, 17.8125, -33.75), 1e-12);
}

TEST(Mpu9250, TheUserAxisMapsOverrideTheDefault) {
  SimBank bank;
  Mpu9250Options o = testOptions();
  o.mag_to_chip = parseAxisMap("x,y,z").value();
  o.chip_to_body = parseAxisMap("-y,x,z").value();  // the board mounted turned 90° about z
  auto dev = Mpu9250::create(bank, o);
  ASSERT_TRUE(dev.ok());
  bank.setMpuCounts({16384, 0, 0}, 0, {0, 131, 0});
  bank.setMag({{0, 0, 100}, false});
  auto r = dev.value().read();
  ASSERT_TRUE(r.ok());
  EXPECT_MATRIX_NEAR(r.value().sample.accel_g, Vec3(0.0, 1.0, 0.0), 1e-12);
  EXPECT_MATRIX_NEAR(r.value().sample.gyro_dps, Vec3(-1.0, 0.0, 0.0), 1e-12);
  EXPECT_MATRIX_NEAR(r.value().sample.mag_uT, Vec3(0.0, 0.0, 15.0), 1e-12);
}

TEST(Mpu9250, AxisMapsMustBeSignedPermutations) {
  EXPECT_TRUE(parseAxisMap("y,x,-z").ok());
  EXPECT_MATRIX_NEAR(parseAxisMap("y,x,-z").value(), defaultMagToChip(), 0.0);
  EXPECT_FALSE(parseAxisMap("x,x,z").ok());
  EXPECT_FALSE(parseAxisMap("x,y").ok());
  EXPECT_FALSE(parseAxisMap("x,y,z,x").ok());
  EXPECT_FALSE(parseAxisMap("x,y,w").ok());
}

TEST(Mpu9250, AnOverflowDropsOnlyTheMagnetometer) {
  SimBank bank;
  auto dev = Mpu9250::create(bank, testOptions());
  ASSERT_TRUE(dev.ok());
  bank.setMpuCounts({0, 0, 16384}, 0, {0, 0, 0});
  bank.setMag({{4000, 4000, 4000}, true});  // ST2.HOFL
  auto r = dev.value().read();
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r.value().mag_overflow);
  EXPECT_FALSE(r.value().sample.has(Channel::mag));
  EXPECT_TRUE(r.value().sample.has(Channel::accel));
  EXPECT_TRUE(bank.mag_queue.empty()) << "ST2 was read, releasing the data registers";
}

TEST(Mpu9250, AMagnetometerNotReadyThisSampleLeavesItsDataUnread) {
  SimBank bank;
  auto dev = Mpu9250::create(bank, testOptions());
  ASSERT_TRUE(dev.ok());
  bank.mag_queue.clear();
  auto r = dev.value().read();
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r.value().mag_ready);
  EXPECT_FALSE(r.value().sample.has(Channel::mag));
  EXPECT_TRUE(r.value().sample.has(Channel::gyro));
}

TEST(Mpu9250, SaturatedAccelCountsDropTheAccelChannel) {
  SimBank bank;
  auto dev = Mpu9250::create(bank, testOptions());
  ASSERT_TRUE(dev.ok());
  bank.setMpuCounts({32767, 0, 0}, 0, {0, 0, -32768});
  auto r = dev.value().read();
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r.value().accel_saturated);
  EXPECT_TRUE(r.value().gyro_saturated);
  EXPECT_FALSE(r.value().sample.has(Channel::accel));
  EXPECT_FALSE(r.value().sample.has(Channel::gyro));
}

TEST(Mpu9250, ABusErrorInTheMiddleOfAReadIsReportedAndTheNextReadRecovers) {
  SimBank bank;
  auto dev = Mpu9250::create(bank, testOptions());
  ASSERT_TRUE(dev.ok());
  bank.setMag({{10, 20, 30}, false});
  bank.fail_read_of_reg = reg::kAkHxl;
  bank.fail_count = 1;
  auto r = dev.value().read();
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Mpu9250Error::Code::bus);
  EXPECT_NE(r.error().message.find("HXL"), std::string::npos) << r.error().message;
  auto again = dev.value().read();
  ASSERT_TRUE(again.ok());
  ASSERT_TRUE(again.value().sample.has(Channel::mag));
  EXPECT_EQ(again.value().mag_counts[0], 10);
  // And during initialisation: the step is named.
  SimBank b2;
  b2.fail_read_of_reg = reg::kAkAsax;
  b2.fail_count = 1;
  auto d2 = Mpu9250::create(b2, testOptions());
  ASSERT_FALSE(d2.ok());
  EXPECT_NE(d2.error().message.find("ASA"), std::string::npos) << d2.error().message;
}

TEST(Mpu9250Source, StreamsTimeStampedSamplesAndReinitialisesAfterABusOutage) {
  auto bank_owned = std::make_unique<SimBank>();
  SimBank* bank = bank_owned.get();
  for (int i = 0; i < 1000; ++i) bank->mag_queue.push_back({{1, 2, 3}, false});
  Mpu9250Options o = testOptions();
  o.rate_hz = 1000.0;
  auto src = Mpu9250Source::open(std::move(bank_owned), "sim-bank", o);
  ASSERT_TRUE(src.ok()) << src.error().describe();
  std::vector<imucal::Sample> got;
  for (int i = 0; i < 200 && got.size() < 20; ++i) {
    auto r = src.value()->next(20ms);
    ASSERT_TRUE(r.ok());
    if (r.value()) got.push_back(*r.value());
  }
  ASSERT_EQ(got.size(), 20U);
  for (std::size_t i = 1; i < got.size(); ++i) EXPECT_GT(got[i].t_ns, got[i - 1].t_ns);
  // 19 intervals at 1 kHz are at least ~19 ms (pacing never bursts ahead of the rate).
  EXPECT_GE(got.back().t_ns - got.front().t_ns, 18'000'000);

  bank->fail_everything = true;
  for (int i = 0; i < 50 && src.value()->status().state != SourceState::disconnected; ++i) {
    (void)src.value()->next(5ms);
  }
  EXPECT_EQ(src.value()->status().state, SourceState::disconnected);
  EXPECT_GE(src.value()->status().errors, 5U);
  bank->fail_everything = false;
  bool back = false;
  for (int i = 0; i < 200 && !back; ++i) {
    auto r = src.value()->next(10ms);
    back = r.ok() && r.value().has_value();
  }
  EXPECT_TRUE(back);
  EXPECT_EQ(src.value()->status().connects, 2U);
}

}  // namespace
