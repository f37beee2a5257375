#pragma once
/// Samples from a microcontroller that prints one reading a line over a serial port
/// (`--source serial:/dev/ttyUSB0?baud=115200&columns=ax,ay,az,gx,gy,gz,mx,my,mz&units=raw`).
///
/// - The port: termios raw mode (cfmakeraw), 8N1, no flow control, CLOCAL|CREAD, the configured
///   baud rate, non-blocking reads woken by poll(2). Opened O_NOCTTY.
/// - Lines: LineFramer (partial reads, LF/CR/CRLF, garbage, overlong lines); every line is parsed
///   by the SampleLineParser of line_parser.hpp with the given columns and units, so a serial line
///   and a logged file follow the same rules (and the same counters in SourceStatus).
/// - Text lines (a terminal program's header, a firmware's boot banner) before the first sample of
///   a connection count as preamble; after it, as malformed.
/// - Batching (`batch`, default 10 ms): after poll(2) reports the first bytes, the source waits
///   `batch` (woken early only by stop()) and reads everything that arrived; while reads keep
///   returning bytes it sleeps one batch and reads again without polling, so one wake-up serves
///   several lines (a read that fills the buffer is followed by another at once): a wake-up costs
///   far more CPU than framing and parsing a line (docs/hardware.md has the measurements). The
///   price is up to `batch` of extra latency; 0 turns it off.
/// - Time stamps: the device's when the columns include `t` or `t_ms`; else the host's monotonic
///   clock: the k lines completed by one read are stamped evenly over the interval from the
///   wake-up (when their first bytes arrived) to the end of the read, line i of k at
///   wake + (read − wake)·(i+1)/k, so a batch does not give k samples one time stamp. Host stamps
///   are arrival times (a USB adapter's own latency timer batches too): use a `t` column where
///   the time of measurement matters.
/// - The device vanishing (read error, EOF or POLLHUP, as when a USB adapter is unplugged): the
///   port is closed, any partial line is discarded (counted as a fragment), the state becomes
///   disconnected with the reason and the time of the next attempt in status().detail, and the
///   path is reopened with exponential backoff from reconnect_min to reconnect_max. After every
///   (re)connect with sync_on_connect, bytes up to the first line end are discarded as a fragment
///   (they may be the tail of a line cut in the middle, which would parse as a wrong value).
/// - No bytes for stall_after while connected: state stalled (the port stays open).
/// - No thread of its own: all work happens inside next(), and stop() only signals (see source.hpp).
#include <imucal/hardware/line_framer.hpp>
#include <imucal/hardware/line_parser.hpp>
#include <imucal/hardware/source.hpp>
#include <imucal/hardware/waker.hpp>

#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace imucal::hw {

struct SerialOptions {
  std::string path;                 ///< e.g. /dev/ttyUSB0 (a symlink such as /dev/serial/by-id/...)
  int baud = 115200;                ///< [bit/s]; one of the termios rates 1200..4000000
  std::vector<std::string> columns{"ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz"};
  ScaleOptions scale = rawCounts();  ///< raw MPU-9250 counts by default
  bool partial_axes = false;        ///< accept a sensor with only some axes (SampleLineParser)
  bool sync_on_connect = true;      ///< discard bytes up to the first line end after a connect
  bool wait_for_device = false;     ///< open() succeeds while the device is absent (then retries)
  std::size_t max_line_bytes = 1024;  ///< longer lines are malformed (overlong)
  std::chrono::milliseconds reconnect_min{100};   ///< first retry after a disconnect
  std::chrono::milliseconds reconnect_max{2000};  ///< backoff doubles up to this
  std::chrono::milliseconds stall_after{1000};    ///< no bytes this long: state stalled
  std::chrono::microseconds batch{10000};  ///< wait this long after the first bytes, then read

  /// Why these options are unusable, or nullopt.
  [[nodiscard]] std::optional<std::string> validate() const;
};

class SerialSource final : public SampleSource {
 public:
  /// Validates the options and opens the port (unless wait_for_device, an open failure is an
  /// error: a wrong path gets a clear message rather than silent retries).
  static Result<std::unique_ptr<SerialSource>, SourceError> open(const SerialOptions& options);

  Result<std::optional<Sample>, SourceError> next(std::chrono::milliseconds timeout) override;
  void stop() noexcept override { waker_.stop(); }
  [[nodiscard]] SourceStatus status() const override;
  [[nodiscard]] std::uint8_t channels() const override;
  [[nodiscard]] std::string describe() const override { return "serial:" + options_.path; }

  SerialSource(SerialOptions options, SampleLineParser parser, Waker waker);
  ~SerialSource() override;

 private:
  /// Opens and configures the port; the error text otherwise.
  std::optional<std::string> tryOpen();
  void closePort();
  void lost(const std::string& why);
  /// Frames and parses n bytes; samples completed by them are stamped over [t_wake_ns, t_read_ns].
  void consume(const char* data, std::size_t n, std::int64_t t_wake_ns, std::int64_t t_read_ns);
  void handleLine(const FramedLine& line, std::int64_t t_host_ns);
  void setState(SourceState s, std::string detail);

  SerialOptions options_;
  SampleLineParser parser_;
  Waker waker_;
  LineFramer framer_;
  bool device_time_ = false;       ///< the columns include t or t_ms
  int fd_ = -1;
  bool seen_sample_ = false;       ///< a sample arrived on this connection
  bool streaming_batches_ = false;  ///< the last read returned bytes: sleep a batch, then read
  bool read_again_ = false;         ///< the last read filled the buffer: read again at once
  std::chrono::steady_clock::time_point next_attempt_;
  std::chrono::milliseconds backoff_{0};
  std::chrono::steady_clock::time_point last_bytes_;
  std::vector<Sample> queue_;      ///< samples of the last read, delivered in order
  std::size_t head_ = 0;
  std::vector<char> read_buf_;
  mutable std::mutex mutex_;
  SourceStatus status_;
};

/// The termios speed constant of a baud rate, or nullopt when there is none.
[[nodiscard]] std::optional<unsigned> baudConstant(int baud);

}  // namespace imucal::hw
