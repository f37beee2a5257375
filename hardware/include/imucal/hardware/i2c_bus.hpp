#pragma once
/// Register access to I2C devices, behind a small interface so that drivers run against a real
/// Linux bus (/dev/i2c-N) or a simulated register bank in tests.
#include <imucal/estimator/result.hpp>

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <variant>

namespace imucal::hw {

struct BusError {
  enum class Code : std::uint8_t {
    open_failed,  ///< the bus device could not be opened
    no_device,    ///< no acknowledge from the address (ENXIO, EREMOTEIO)
    io,           ///< any other transfer failure
  };
  Code code = Code::io;
  std::string message;
};

using BusStatus = Result<std::monostate, BusError>;

class I2cBus {
 public:
  I2cBus() = default;
  I2cBus(const I2cBus&) = delete;
  I2cBus& operator=(const I2cBus&) = delete;
  virtual ~I2cBus() = default;

  /// START, device+W, reg, value, STOP.
  virtual BusStatus writeRegister(std::uint8_t device, std::uint8_t reg, std::uint8_t value) = 0;
  /// START, device+W, reg, repeated START, device+R, out.size() bytes (the device increments the
  /// register address), STOP. On error the contents of `out` are unspecified.
  virtual BusStatus readRegisters(std::uint8_t device, std::uint8_t reg, std::span<std::uint8_t> out) = 0;
};

/// /dev/i2c-N through the i2c-dev interface: each access is one I2C_RDWR ioctl (a write message
/// and, for reads, a read message joined by a repeated start). RAII over the file: open() hands
/// it out in a unique_ptr, and it can be neither copied nor moved (the file closes with it).
class LinuxI2cBus final : public I2cBus {
 public:
  static Result<std::unique_ptr<LinuxI2cBus>, BusError> open(const std::string& path);
  ~LinuxI2cBus() override;

  BusStatus writeRegister(std::uint8_t device, std::uint8_t reg, std::uint8_t value) override;
  BusStatus readRegisters(std::uint8_t device, std::uint8_t reg, std::span<std::uint8_t> out) override;

  explicit LinuxI2cBus(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}

 private:
  int fd_ = -1;
  std::string path_;
};

}  // namespace imucal::hw
