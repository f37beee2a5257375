#include <imucal/hardware/mpu9250.hpp>

#include <cmath>
#include <thread>

namespace imucal::hw {

namespace r = mpu9250;

namespace {

std::string hex(unsigned v) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string s = "0x";
  s += kDigits[(v >> 4U) & 0xFU];
  s += kDigits[v & 0xFU];
  return s;
}

Mpu9250Error busError(const BusError& e, const std::string& during) {
  return Mpu9250Error{Mpu9250Error::Code::bus, during + ": " + e.message};
}

std::int16_t bigEndian(const std::uint8_t* p) {
  return static_cast<std::int16_t>(static_cast<std::uint16_t>((p[0] << 8U) | p[1]));
}
std::int16_t littleEndian(const std::uint8_t* p) {
  return static_cast<std::int16_t>(static_cast<std::uint16_t>((p[1] << 8U) | p[0]));
}

bool isSignedPermutation(const Mat3& m) {
  for (int i = 0; i < 3; ++i) {
    int row_nz = 0;
    int col_nz = 0;
    for (int j = 0; j < 3; ++j) {
      for (double v : {m(i, j), m(j, i)}) {
        if (v != 0.0 && std::abs(v) != 1.0) return false;
      }
      row_nz += m(i, j) != 0.0 ? 1 : 0;
      col_nz += m(j, i) != 0.0 ? 1 : 0;
    }
    if (row_nz != 1 || col_nz != 1) return false;
  }
  return true;
}

}  // namespace

Result<Mat3, std::string> parseAxisMap(std::string_view text) {
  Mat3 m = Mat3::Zero();
  int row = 0;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t comma = text.find(',', pos);
    std::string_view item = text.substr(pos, comma == std::string_view::npos ? text.npos : comma - pos);
    while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
    while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
    double sign = 1.0;
    if (!item.empty() && (item.front() == '-' || item.front() == '+')) {
      sign = item.front() == '-' ? -1.0 : 1.0;
      item.remove_prefix(1);
    }
    if (row >= 3 || item.size() != 1 || item[0] < 'x' || item[0] > 'z') {
      return Unexpected{"axis map '" + std::string(text) +
                        "' must list x, y and z once each, with optional signs (e.g. y,x,-z)"};
    }
    m(row++, item[0] - 'x') = sign;
    if (comma == std::string_view::npos) break;
    pos = comma + 1;
  }
  if (row != 3 || !isSignedPermutation(m)) {
    return Unexpected{"axis map '" + std::string(text) +
                      "' must list x, y and z once each, with optional signs (e.g. y,x,-z)"};
  }
  return m;
}

Mat3 defaultMagToChip() {
  Mat3 m;
  m << 0, 1, 0,  //
      1, 0, 0,   //
      0, 0, -1;
  return m;
}

std::optional<std::string> Mpu9250Options::validate() const {
  if (address != 0x68 && address != 0x69) return "address must be 0x68 or 0x69";
  if (!(rate_hz >= 1000.0 / 256.0 && rate_hz <= 1000.0)) return "rate must be in 3.91..1000 Hz";
  if (accel_range_g != 2 && accel_range_g != 4 && accel_range_g != 8 && accel_range_g != 16) {
    return "accel range must be 2, 4, 8 or 16 g";
  }
  if (gyro_range_dps != 250 && gyro_range_dps != 500 && gyro_range_dps != 1000 &&
      gyro_range_dps != 2000) {
    return "gyro range must be 250, 500, 1000 or 2000 deg/s";
  }
  if (dlpf_cfg < 1 || dlpf_cfg > 6) return "dlpf must be 1..6 (the sample-rate divider needs the DLPF)";
  if (!isSignedPermutation(mag_to_chip)) return "mag axis map is not a signed permutation";
  if (!isSignedPermutation(chip_to_body)) return "body axis map is not a signed permutation";
  if (mag_ready_polls < 1) return "mag_ready_polls must be >= 1";
  return std::nullopt;
}

Result<Mpu9250, Mpu9250Error> Mpu9250::create(I2cBus& bus, const Mpu9250Options& options) {
  if (auto why = options.validate()) return Unexpected{Mpu9250Error{Mpu9250Error::Code::bad_options, *why}};
  Mpu9250 dev(bus, options);
  if (!dev.options_.delay) {
    dev.options_.delay = [](std::chrono::microseconds us) { std::this_thread::sleep_for(us); };
  }
  auto ok = dev.init();
  if (!ok) return Unexpected{ok.error()};
  return dev;
}

Result<std::monostate, Mpu9250Error> Mpu9250::init() {
  const std::uint8_t a = options_.address;
  std::uint8_t b = 0;
  const auto write = [this](std::uint8_t dev, std::uint8_t reg, std::uint8_t v) {
    return bus_->writeRegister(dev, reg, v);
  };
  auto rd = bus_->readRegisters(a, r::kWhoAmI, std::span(&b, 1));
  if (!rd) return Unexpected{busError(rd.error(), "reading WHO_AM_I")};
  who_am_i_ = b;
  if (b != r::kWhoAmI9250 && b != r::kWhoAmI9255) {
    return Unexpected{Mpu9250Error{Mpu9250Error::Code::wrong_device,
                                   "WHO_AM_I reads " + hex(b) + ", expected 0x71 (MPU-9250) or 0x73 (MPU-9255)"}};
  }
  smplrt_div_ = static_cast<int>(std::lround(1000.0 / options_.rate_hz)) - 1;
  smplrt_div_ = std::max(0, std::min(255, smplrt_div_));
  const int afs = options_.accel_range_g == 2 ? 0 : options_.accel_range_g == 4 ? 1 : options_.accel_range_g == 8 ? 2 : 3;
  const int gfs = options_.gyro_range_dps == 250 ? 0 : options_.gyro_range_dps == 500 ? 1 : options_.gyro_range_dps == 1000 ? 2 : 3;
  static constexpr double kAccelLsb[] = {16384.0, 8192.0, 4096.0, 2048.0};
  static constexpr double kGyroLsb[] = {131.0, 65.5, 32.8, 16.4};
  accel_lsb_per_g_ = kAccelLsb[afs];
  gyro_lsb_per_dps_ = kGyroLsb[gfs];

  struct Step {
    std::uint8_t dev, reg, value;
    int wait_us;
    const char* what;
  };
  const auto dlpf = static_cast<std::uint8_t>(options_.dlpf_cfg);
  const Step steps[] = {
      {a, r::kPwrMgmt1, 0x80, 100000, "resetting"},
      {a, r::kPwrMgmt1, 0x01, 10000, "waking up"},
      {a, r::kPwrMgmt2, 0x00, 0, "enabling accel and gyro"},
      {a, r::kConfig, dlpf, 0, "setting the DLPF"},
      {a, r::kSmplrtDiv, static_cast<std::uint8_t>(smplrt_div_), 0, "setting the sample-rate divider"},
      {a, r::kGyroConfig, static_cast<std::uint8_t>(gfs << 3), 0, "setting the gyro range"},
      {a, r::kAccelConfig, static_cast<std::uint8_t>(afs << 3), 0, "setting the accel range"},
      {a, r::kAccelConfig2, dlpf, 0, "setting the accel DLPF"},
      {a, r::kUserCtrl, 0x00, 0, "disabling the I2C master"},
      {a, r::kIntPinCfg, 0x02, 10000, "enabling the I2C bypass"},
  };
  for (const Step& s : steps) {
    auto w = write(s.dev, s.reg, s.value);
    if (!w) return Unexpected{busError(w.error(), s.what)};
    if (s.wait_us > 0) options_.delay(std::chrono::microseconds(s.wait_us));
  }
  const std::uint8_t m = r::kAk8963Address;
  rd = bus_->readRegisters(m, r::kAkWia, std::span(&b, 1));
  if (!rd) return Unexpected{busError(rd.error(), "reading the AK8963 WIA (bypass at 0x0c)")};
  if (b != r::kAkWiaValue) {
    return Unexpected{Mpu9250Error{Mpu9250Error::Code::wrong_device,
                                   "AK8963 WIA reads " + hex(b) + ", expected 0x48"}};
  }
  const Step mag_steps[] = {
      {m, r::kAkCntl1, r::kCntl1PowerDown, 1000, "powering the AK8963 down"},
      {m, r::kAkCntl1, r::kCntl1FuseRom, 1000, "entering fuse ROM mode"},
  };
  for (const Step& s : mag_steps) {
    auto w = write(s.dev, s.reg, s.value);
    if (!w) return Unexpected{busError(w.error(), s.what)};
    options_.delay(std::chrono::microseconds(s.wait_us));
  }
  rd = bus_->readRegisters(m, r::kAkAsax, asa_);
  if (!rd) return Unexpected{busError(rd.error(), "reading the AK8963 ASA")};
  for (int i = 0; i < 3; ++i) mag_adj_(i) = (static_cast<double>(asa_[static_cast<std::size_t>(i)]) - 128.0) * 0.5 / 128.0 + 1.0;
  const Step run_steps[] = {
      {m, r::kAkCntl1, r::kCntl1PowerDown, 1000, "leaving fuse ROM mode"},
      {m, r::kAkCntl1, r::kCntl1Continuous2_16bit, 1000, "starting continuous measurement 2"},
  };
  for (const Step& s : run_steps) {
    auto w = write(s.dev, s.reg, s.value);
    if (!w) return Unexpected{busError(w.error(), s.what)};
    options_.delay(std::chrono::microseconds(s.wait_us));
  }
  for (int i = 0; i < options_.mag_ready_polls; ++i) {
    rd = bus_->readRegisters(m, r::kAkSt1, std::span(&b, 1));
    if (!rd) return Unexpected{busError(rd.error(), "reading the AK8963 ST1")};
    if ((b & r::kSt1Drdy) != 0) return std::monostate{};
    options_.delay(options_.mag_poll_interval);
  }
  return Unexpected{Mpu9250Error{Mpu9250Error::Code::mag_not_ready,
                                 "the AK8963 never reported data ready (ST1.DRDY) after " +
                                     std::to_string(options_.mag_ready_polls) + " polls"}};
}

Result<Mpu9250Reading, Mpu9250Error> Mpu9250::read() {
  Mpu9250Reading out;
  std::array<std::uint8_t, 14> raw{};
  auto rd = bus_->readRegisters(options_.address, r::kAccelXoutH, raw);
  if (!rd) return Unexpected{busError(rd.error(), "reading ACCEL_XOUT_H..GYRO_ZOUT_L")};
  for (std::size_t i = 0; i < 3; ++i) {
    out.accel_counts[i] = bigEndian(&raw[2 * i]);
    out.gyro_counts[i] = bigEndian(&raw[8 + 2 * i]);
  }
  out.temp_counts = bigEndian(&raw[6]);
  const auto rail = [](const std::array<std::int16_t, 3>& c) {
    for (std::int16_t v : c) {
      if (v == 32767 || v == -32768) return true;
    }
    return false;
  };
  Sample& s = out.sample;
  Vec3 accel_chip, gyro_chip;
  for (int i = 0; i < 3; ++i) {
    accel_chip(i) = out.accel_counts[static_cast<std::size_t>(i)] / accel_lsb_per_g_;
    gyro_chip(i) = out.gyro_counts[static_cast<std::size_t>(i)] / gyro_lsb_per_dps_;
  }
  out.accel_saturated = rail(out.accel_counts);
  out.gyro_saturated = rail(out.gyro_counts);
  if (!out.accel_saturated) {
    s.accel_g = options_.chip_to_body * accel_chip;
    s.set(Channel::accel);
  }
  if (!out.gyro_saturated) {
    s.gyro_dps = options_.chip_to_body * gyro_chip;
    s.set(Channel::gyro);
  }
  s.temp_c = out.temp_counts / 333.87 + 21.0;
  s.set(Channel::temp);

  std::uint8_t st1 = 0;
  rd = bus_->readRegisters(r::kAk8963Address, r::kAkSt1, std::span(&st1, 1));
  if (!rd) return Unexpected{busError(rd.error(), "reading the AK8963 ST1")};
  out.mag_ready = (st1 & r::kSt1Drdy) != 0;
  out.mag_overrun = (st1 & r::kSt1Dor) != 0;
  if (!out.mag_ready) return out;
  std::array<std::uint8_t, 7> m{};
  rd = bus_->readRegisters(r::kAk8963Address, r::kAkHxl, m);
  if (!rd) return Unexpected{busError(rd.error(), "reading the AK8963 HXL..ST2")};
  Vec3 mag_ak;
  bool beyond = false;
  for (std::size_t i = 0; i < 3; ++i) {
    out.mag_counts[i] = littleEndian(&m[2 * i]);
    beyond = beyond || std::abs(static_cast<int>(out.mag_counts[i])) > 32760;
    mag_ak(static_cast<int>(i)) = out.mag_counts[i] * mag_adj_(static_cast<int>(i)) * 0.15;
  }
  out.mag_overflow = (m[6] & r::kSt2Hofl) != 0 || beyond;
  if (!out.mag_overflow) {
    s.mag_uT = options_.chip_to_body * (options_.mag_to_chip * mag_ak);
    s.set(Channel::mag);
  }
  return out;
}

// --- Mpu9250Source -------------------------------------------------------------------------

Mpu9250Source::Mpu9250Source(std::unique_ptr<I2cBus> bus, std::string name, Mpu9250Options options,
                             Waker waker, Mpu9250 driver)
    : bus_(std::move(bus)), name_(std::move(name)), options_(std::move(options)),
      waker_(std::move(waker)), driver_(std::move(driver)) {
  status_.state = SourceState::streaming;
  status_.connects = 1;
  status_.detail = name_ + ": " + (driver_->whoAmI() == r::kWhoAmI9255 ? "MPU-9255" : "MPU-9250") +
                   " at " + std::to_string(driver_->sampleRateHz()).substr(0, 6) + " Hz";
  next_due_ = std::chrono::steady_clock::now();
}

Result<std::unique_ptr<Mpu9250Source>, SourceError> Mpu9250Source::open(const std::string& path,
                                                                        const Mpu9250Options& options) {
  auto bus = LinuxI2cBus::open(path);
  if (!bus) return Unexpected{SourceError{SourceError::Code::open_failed, path, bus.error().message}};
  return open(std::unique_ptr<I2cBus>(std::move(bus).value()), path, options);
}

Result<std::unique_ptr<Mpu9250Source>, SourceError> Mpu9250Source::open(std::unique_ptr<I2cBus> bus,
                                                                        std::string name,
                                                                        const Mpu9250Options& options) {
  auto dev = Mpu9250::create(*bus, options);
  if (!dev) {
    const auto& e = dev.error();
    const auto code = e.code == Mpu9250Error::Code::bad_options    ? SourceError::Code::bad_spec
                      : e.code == Mpu9250Error::Code::wrong_device ? SourceError::Code::wrong_device
                                                                    : SourceError::Code::config_failed;
    return Unexpected{SourceError{code, name, e.message}};
  }
  Waker w;
  if (auto why = Waker::create(w)) return Unexpected{SourceError{SourceError::Code::open_failed, name, *why}};
  Mpu9250 d = std::move(dev).value();
  return std::make_unique<Mpu9250Source>(std::move(bus), std::move(name), options, std::move(w), std::move(d));
}

std::uint8_t Mpu9250Source::channels() const {
  return static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel) |
         static_cast<std::uint8_t>(Channel::gyro) | static_cast<std::uint8_t>(Channel::mag) |
         static_cast<std::uint8_t>(Channel::temp);
}

Result<std::optional<Sample>, SourceError> Mpu9250Source::next(std::chrono::milliseconds timeout) {
  using Clock = std::chrono::steady_clock;
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    if (waker_.stopped()) {
      std::lock_guard lock(mutex_);
      status_.state = SourceState::stopped;
      return std::optional<Sample>{};
    }
    const auto now = Clock::now();
    if (!driver_) {
      if (now >= next_init_) {
        auto dev = Mpu9250::create(*bus_, options_);
        std::lock_guard lock(mutex_);
        if (dev) {
          driver_.emplace(std::move(dev).value());
          consecutive_errors_ = 0;
          backoff_ = std::chrono::milliseconds(100);
          ++status_.connects;
          status_.state = SourceState::streaming;
          status_.detail = name_ + ": initialised again";
          next_due_ = now;
        } else {
          backoff_ = std::min(backoff_ * 2, std::chrono::milliseconds(2000));
          next_init_ = now + backoff_;
          status_.detail = name_ + ": " + dev.error().message + "; retrying";
        }
        continue;
      }
      if (now >= deadline) return std::optional<Sample>{};
      if (waker_.wait(-1, std::min(deadline, next_init_) - now) == Waker::Wake::stopped) continue;
      continue;
    }
    if (now < next_due_) {
      if (next_due_ > deadline) {
        waker_.wait(-1, deadline - now);
        return std::optional<Sample>{};
      }
      waker_.wait(-1, next_due_ - now);
      continue;
    }
    const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / driver_->sampleRateHz()));
    next_due_ += period;
    if (next_due_ < now) next_due_ = now + period;  // fell behind: do not burst
    auto reading = driver_->read();
    const std::int64_t t = monotonicNowNs();
    std::lock_guard lock(mutex_);
    if (!reading) {
      ++status_.errors;
      status_.detail = name_ + ": " + reading.error().message;
      if (++consecutive_errors_ >= 5) {
        driver_.reset();
        ++status_.disconnects;
        status_.state = SourceState::disconnected;
        next_init_ = now + backoff_;
      }
      if (Clock::now() >= deadline) return std::optional<Sample>{};
      continue;
    }
    consecutive_errors_ = 0;
    Mpu9250Reading& rd = reading.value();
    if (rd.accel_saturated || rd.gyro_saturated || rd.mag_overflow) ++status_.saturated;
    if ((rd.sample.present | static_cast<std::uint8_t>(Channel::time)) != channels()) ++status_.incomplete;
    rd.sample.t_ns = t;
    rd.sample.set(Channel::time);
    ++status_.samples;
    status_.state = SourceState::streaming;
    return std::optional<Sample>{rd.sample};
  }
}

SourceStatus Mpu9250Source::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

}  // namespace imucal::hw
