#pragma once
/// Where samples come from while a program runs: a serial line, an I2C device, a recorded file or
/// the simulator. The service and `imucal record` consume every one of them through SampleSource
/// and never see the device behind it.
///
/// Contract of every source
/// ------------------------
/// - next(timeout) returns the next sample, or nullopt when none arrived within `timeout`
///   (then status() says why: a stall, the device gone, the end of a replay, stopped). It returns
///   an error only when the source cannot go on (a file that cannot be opened, a malformed line
///   in a replay without skip_bad, a device that answers with the wrong identity).
/// - Samples are in engineering units (g, deg/s, µT, °C), finite, and carry only channels that
///   are valid for that sample (a magnetometer reading that was not ready or overflowed is absent
///   from that sample, never repeated or zeroed).
/// - Time stamps (Channel::time, int64 ns) are the device's own when it sends them (a `t` column),
///   else the host's monotonic clock (std::chrono::steady_clock, CLOCK_MONOTONIC on Linux) at the
///   moment the sample was received.
/// - stop() may be called from any thread or from a signal handler: it only sets a flag and writes
///   to an eventfd, never blocks, and makes a next() that is waiting return nullopt promptly
///   (status().state == stopped). Every later next() returns nullopt at once.
/// - status() may be called from any thread at any time.
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace imucal::hw {

/// Why a source cannot go on.
struct SourceError {
  enum class Code : std::uint8_t {
    bad_spec,       ///< the source description or its options are unusable
    open_failed,    ///< the file or device could not be opened
    config_failed,  ///< the device could not be configured (termios, sensor registers)
    wrong_device,   ///< the device answered with an unexpected identity (WHO_AM_I, WIA)
    read_failed,    ///< an I/O error the source cannot recover from
    malformed,      ///< a malformed record (replay without skip_bad)
  };
  Code code = Code::read_failed;
  std::string where;    ///< the file or device, with ":LINE" where known
  std::string message;  ///< what is wrong

  /// "WHERE: message".
  [[nodiscard]] std::string describe() const {
    return where.empty() ? message : where + ": " + message;
  }
};

/// What a source is doing.
enum class SourceState : std::uint8_t {
  connecting,    ///< not yet opened, or opening
  streaming,     ///< delivering samples
  stalled,       ///< connected, but nothing received for longer than the source's stall time
  disconnected,  ///< the device is gone; reconnecting with backoff (status().detail says when)
  ended,         ///< a finite source (replay, bounded simulation) has delivered everything
  stopped,       ///< stop() was called
};

[[nodiscard]] constexpr const char* name(SourceState s) {
  switch (s) {
    case SourceState::connecting: return "connecting";
    case SourceState::streaming: return "streaming";
    case SourceState::stalled: return "stalled";
    case SourceState::disconnected: return "disconnected";
    case SourceState::ended: return "ended";
    case SourceState::stopped: return "stopped";
  }
  return "?";
}

/// Counters and state of a source. Every rejected record is counted under one reason.
struct SourceStatus {
  SourceState state = SourceState::connecting;
  std::string detail;            ///< human-readable, e.g. "/dev/ttyUSB0 gone (EIO); retry in 0.4 s"
  std::size_t samples = 0;       ///< samples delivered by next()
  std::size_t lines = 0;         ///< complete lines received (line sources)
  std::size_t malformed = 0;     ///< malformed records (lines, garbled bytes, overlong lines)
  std::size_t garbled = 0;       ///<   of them: lines holding bytes that are not text
  std::size_t overlong = 0;      ///<   of them: lines longer than the source's limit
  std::size_t preamble = 0;      ///< text lines before the first sample of a connection
  std::size_t empty = 0;         ///< blank lines and comments
  std::size_t saturated = 0;     ///< samples (or channels) dropped at full scale / overflow
  std::size_t zero = 0;          ///< all-zero rows dropped (logger artefact)
  std::size_t incomplete = 0;    ///< samples delivered without one of the source's channels
  std::size_t fragments = 0;     ///< partial lines discarded at a (re)connect or disconnect
  std::size_t bytes = 0;         ///< bytes received (line sources)
  std::size_t connects = 0;      ///< successful opens (1 + reconnections)
  std::size_t disconnects = 0;   ///< times the device vanished
  std::size_t errors = 0;        ///< transient I/O or bus errors survived
  std::size_t nonfinite = 0;     ///< records with NaN or inf (ros2: source)
  std::size_t no_stamp = 0;      ///< records stamped 0 (ros2: a driver that does not fill the header)
  std::size_t implausible = 0;   ///< records beyond any sensor's range: wrong units (ros2: source)
  std::size_t bad_frame = 0;     ///< records whose frame_id is no sensor id, or not the stream's first
  std::size_t out_of_order = 0;  ///< records stamped no later than the one before them in their stream
  std::size_t unpaired = 0;      ///< magnetometer records paired with no IMU sample (ros2: late, surplus)
  std::string last_malformed;    ///< why the most recent malformed record was rejected
};

/// The interface every source implements. Not copyable; next() from one thread at a time.
class SampleSource {
 public:
  SampleSource() = default;
  SampleSource(const SampleSource&) = delete;
  SampleSource& operator=(const SampleSource&) = delete;
  SampleSource(SampleSource&&) = delete;
  SampleSource& operator=(SampleSource&&) = delete;
  virtual ~SampleSource() = default;

  /// The next sample within `timeout`; nullopt if none (see status()); an error if the source
  /// cannot go on.
  virtual Result<std::optional<Sample>, SourceError> next(std::chrono::milliseconds timeout) = 0;

  /// Never blocks; safe from any thread and from a signal handler.
  virtual void stop() noexcept = 0;

  /// A snapshot of the state and the counters; safe from any thread.
  [[nodiscard]] virtual SourceStatus status() const = 0;

  /// The Channel bit set the source's samples carry when complete.
  [[nodiscard]] virtual std::uint8_t channels() const = 0;

  /// What the source reads, e.g. "serial:/dev/ttyUSB0" or "replay:log.csv".
  [[nodiscard]] virtual std::string describe() const = 0;

  /// The sensor id the source's samples belong to when the source knows it (a ROS message's
  /// frame_id), else "" (the caller's --sensor-id). Valid until the next call of next(); from the
  /// thread that calls next().
  [[nodiscard]] virtual std::string_view sensorId() const { return {}; }
};

/// The host's monotonic clock [ns] (the time base of samples without a device time).
[[nodiscard]] inline std::int64_t monotonicNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace imucal::hw
