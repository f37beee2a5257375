#pragma once
/// The InvenSense MPU-9250 (or MPU-9255) with its AK8963 magnetometer over I2C.
///
/// References: MPU-9250 Product Specification rev 1.1 (PS) and Register Map rev 1.6 (RM);
/// AKM AK8963 datasheet (AK).
///
/// Initialisation (create()):
///  1. WHO_AM_I (0x75) must read 0x71 (MPU-9250) or 0x73 (MPU-9255), else wrong_device.
///  2. PWR_MGMT_1 (0x6B) = 0x80 (reset), wait 100 ms; = 0x01 (wake, PLL clock); PWR_MGMT_2 = 0.
///  3. CONFIG (0x1A) = DLPF_CFG; SMPLRT_DIV (0x19) = round(1000/rate) − 1, so the output rate is
///     1 kHz/(1 + div) (RM 4.4, valid with the DLPF on: DLPF_CFG 1..6); GYRO_CONFIG (0x1B) =
///     FS_SEL << 3 (FCHOICE_B = 0); ACCEL_CONFIG (0x1C) = AFS_SEL << 3; ACCEL_CONFIG2 (0x1D) =
///     A_DLPFCFG (same value as DLPF_CFG).
///  4. USER_CTRL (0x6A) = 0 (I2C master off) and INT_PIN_CFG (0x37) = 0x02 (BYPASS_EN): the
///     AK8963 appears on the same bus at 0x0C.
///  5. AK8963: WIA (0x00) must read 0x48. CNTL1 (0x0A) = 0x00 (power down), = 0x0F (fuse ROM),
///     read ASAX..ASAZ (0x10..0x12), = 0x00, then = 0x16 (BIT = 1: 16-bit, MODE = 0110:
///     continuous measurement 2, 100 Hz) (AK 8.3.6). Wait for the first ST1.DRDY, polling up to
///     mag_ready_polls times: a magnetometer that never becomes ready is mag_not_ready.
///
/// Reading (read()): ACCEL_XOUT_H..GYRO_ZOUT_L (0x3B..0x48, 14 bytes, big-endian int16:
/// ax ay az temp gx gy gz); then ST1 (0x02): if DRDY, HXL..ST2 (0x03..0x09: little-endian int16
/// hx hy hz, then ST2, whose read releases the data registers, AK 6.4.3).
///
/// Units: accel [g] = count / (16384, 8192, 4096, 2048 LSB/g for ±2, 4, 8, 16 g); gyro [deg/s]
/// = count / (131, 65.5, 32.8, 16.4); temp [°C] = TEMP_OUT / 333.87 + 21 (PS 3.4.2); mag [µT] =
/// count · H_adj · 0.15 with the factory sensitivity adjustment (AK 8.3.11)
///     H_adj = (ASA − 128)·0.5/128 + 1.
///
/// Axes: the AK8963's axes are not the accel/gyro axes (PS 9.1: x and y swapped, z inverted).
/// The magnetometer is rotated into the chip (accel/gyro) frame by mag_to_chip (default
/// [[0,1,0],[1,0,0],[0,0,−1]]: x_chip = y_ak, y_chip = x_ak, z_chip = −z_ak), then all three
/// sensors into the body frame by chip_to_body (default identity): v_b = chip_to_body·v_chip.
///
/// Rejections, each counted by the caller from the Reading's flags, none repaired:
///  - a magnetometer reading that is not ready (no DRDY) or overflowed (ST2.HOFL, or |count| >
///    32760, the AK8963's 16-bit measurement range): the sample has no mag channel;
///  - an accel or gyro count on the int16 rails (−32768 or 32767): that channel is absent.
#include <imucal/hardware/i2c_bus.hpp>
#include <imucal/hardware/source.hpp>
#include <imucal/hardware/waker.hpp>

#include <array>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <string_view>

namespace imucal::hw {

namespace mpu9250 {
inline constexpr std::uint8_t kSmplrtDiv = 0x19, kConfig = 0x1A, kGyroConfig = 0x1B,
                              kAccelConfig = 0x1C, kAccelConfig2 = 0x1D, kIntPinCfg = 0x37,
                              kAccelXoutH = 0x3B, kUserCtrl = 0x6A, kPwrMgmt1 = 0x6B,
                              kPwrMgmt2 = 0x6C, kWhoAmI = 0x75;
inline constexpr std::uint8_t kWhoAmI9250 = 0x71, kWhoAmI9255 = 0x73;
inline constexpr std::uint8_t kAk8963Address = 0x0C;
inline constexpr std::uint8_t kAkWia = 0x00, kAkSt1 = 0x02, kAkHxl = 0x03, kAkSt2 = 0x09,
                              kAkCntl1 = 0x0A, kAkAsax = 0x10;
inline constexpr std::uint8_t kAkWiaValue = 0x48;
inline constexpr std::uint8_t kSt1Drdy = 0x01, kSt1Dor = 0x02, kSt2Hofl = 0x08;
inline constexpr std::uint8_t kCntl1PowerDown = 0x00, kCntl1FuseRom = 0x0F,
                              kCntl1Continuous2_16bit = 0x16;
}  // namespace mpu9250

/// A signed permutation from an axis list: "y,x,-z" means target x = source y, target y =
/// source x, target z = −source z. Each of x, y, z once, each with an optional sign.
[[nodiscard]] Result<Mat3, std::string> parseAxisMap(std::string_view text);

/// The AK8963 → MPU-9250 chip frame map (PS 9.1).
[[nodiscard]] Mat3 defaultMagToChip();

struct Mpu9250Options {
  std::uint8_t address = 0x68;   ///< 0x68 (AD0 low) or 0x69
  double rate_hz = 100.0;        ///< output data rate, 1000/(1+div) for div 0..255 [Hz]
  int accel_range_g = 2;         ///< 2, 4, 8, 16 [g]
  int gyro_range_dps = 250;      ///< 250, 500, 1000, 2000 [deg/s]
  int dlpf_cfg = 3;              ///< DLPF_CFG and A_DLPFCFG, 1..6 (3: 41 Hz gyro, 44.8 Hz accel)
  Mat3 mag_to_chip = defaultMagToChip();  ///< AK8963 axes → chip axes (a signed permutation)
  Mat3 chip_to_body = Mat3::Identity();   ///< chip axes → body axes
  int mag_ready_polls = 50;      ///< polls of ST1 for the first DRDY at start-up
  std::chrono::microseconds mag_poll_interval{2000};
  /// Sleeps (reset, mode changes, polls); tests pass a no-op.
  std::function<void(std::chrono::microseconds)> delay;

  [[nodiscard]] std::optional<std::string> validate() const;
};

struct Mpu9250Error {
  enum class Code : std::uint8_t { bad_options, bus, wrong_device, mag_not_ready };
  Code code = Code::bus;
  std::string message;
};

/// One reading and why parts of it are missing.
struct Mpu9250Reading {
  Sample sample;                       ///< accel, gyro, temp (+ mag when fresh); no time stamp
  std::array<std::int16_t, 3> accel_counts{};
  std::array<std::int16_t, 3> gyro_counts{};
  std::array<std::int16_t, 3> mag_counts{};  ///< AK8963 axes, before ASA and rotation
  std::int16_t temp_counts = 0;
  bool mag_ready = false;      ///< ST1.DRDY was set
  bool mag_overflow = false;   ///< ST2.HOFL or a count beyond ±32760
  bool mag_overrun = false;    ///< ST1.DOR: a magnetometer sample was skipped
  bool accel_saturated = false;
  bool gyro_saturated = false;
};

class Mpu9250 {
 public:
  /// Initialises the chip (see above). The bus must outlive the driver.
  static Result<Mpu9250, Mpu9250Error> create(I2cBus& bus, const Mpu9250Options& options);

  Result<Mpu9250Reading, Mpu9250Error> read();

  [[nodiscard]] std::uint8_t whoAmI() const { return who_am_i_; }
  [[nodiscard]] const std::array<std::uint8_t, 3>& asa() const { return asa_; }
  /// H_adj per AK8963 axis.
  [[nodiscard]] Vec3 magAdjustment() const { return mag_adj_; }
  /// 1 kHz / (1 + SMPLRT_DIV) [Hz].
  [[nodiscard]] double sampleRateHz() const { return 1000.0 / (1.0 + smplrt_div_); }

 private:
  Mpu9250(I2cBus& bus, Mpu9250Options options) : bus_(&bus), options_(std::move(options)) {}
  Result<std::monostate, Mpu9250Error> init();

  I2cBus* bus_;
  Mpu9250Options options_;
  std::uint8_t who_am_i_ = 0;
  std::array<std::uint8_t, 3> asa_{};
  Vec3 mag_adj_ = Vec3::Ones();
  int smplrt_div_ = 0;
  double accel_lsb_per_g_ = 16384.0;
  double gyro_lsb_per_dps_ = 131.0;
};

/// An MPU-9250 as a SampleSource: reads at the chip's output rate, paced by the host's monotonic
/// clock (which also stamps the samples). A bus error drops that sample and is counted; after 5
/// in a row the state is disconnected and the chip is initialised again with backoff (100 ms
/// doubling to 2 s).
class Mpu9250Source final : public SampleSource {
 public:
  /// Opens /dev/i2c-N and initialises the chip; errors say which step failed.
  static Result<std::unique_ptr<Mpu9250Source>, SourceError> open(const std::string& path,
                                                                  const Mpu9250Options& options);
  /// The same over a given bus (tests).
  static Result<std::unique_ptr<Mpu9250Source>, SourceError> open(std::unique_ptr<I2cBus> bus,
                                                                  std::string name,
                                                                  const Mpu9250Options& options);

  Result<std::optional<Sample>, SourceError> next(std::chrono::milliseconds timeout) override;
  void stop() noexcept override { waker_.stop(); }
  [[nodiscard]] SourceStatus status() const override;
  [[nodiscard]] std::uint8_t channels() const override;
  [[nodiscard]] std::string describe() const override { return "mpu9250:" + name_; }

  Mpu9250Source(std::unique_ptr<I2cBus> bus, std::string name, Mpu9250Options options, Waker waker,
                Mpu9250 driver);

 private:
  std::unique_ptr<I2cBus> bus_;
  std::string name_;
  Mpu9250Options options_;
  Waker waker_;
  std::optional<Mpu9250> driver_;
  std::chrono::steady_clock::time_point next_due_;
  std::chrono::steady_clock::time_point next_init_;
  std::chrono::milliseconds backoff_{100};
  int consecutive_errors_ = 0;
  mutable std::mutex mutex_;
  SourceStatus status_;
};

}  // namespace imucal::hw
