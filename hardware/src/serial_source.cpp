#include <imucal/hardware/serial_source.hpp>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

namespace imucal::hw {

namespace {
using Clock = std::chrono::steady_clock;

std::string errnoText(const char* what) { return std::string(what) + ": " + std::strerror(errno); }

std::string msText(std::chrono::milliseconds ms) {
  return std::to_string(static_cast<double>(ms.count()) / 1000.0).substr(0, 5) + " s";
}
}  // namespace

std::optional<unsigned> baudConstant(int baud) {
  struct Entry {
    int baud;
    speed_t constant;
  };
  static constexpr Entry kTable[] = {
      {1200, B1200},       {2400, B2400},       {4800, B4800},       {9600, B9600},
      {19200, B19200},     {38400, B38400},     {57600, B57600},     {115200, B115200},
      {230400, B230400},   {460800, B460800},   {500000, B500000},   {576000, B576000},
      {921600, B921600},   {1000000, B1000000}, {1152000, B1152000}, {1500000, B1500000},
      {2000000, B2000000}, {2500000, B2500000}, {3000000, B3000000}, {3500000, B3500000},
      {4000000, B4000000}};
  for (const Entry& e : kTable) {
    if (e.baud == baud) return static_cast<unsigned>(e.constant);
  }
  return std::nullopt;
}

std::optional<std::string> SerialOptions::validate() const {
  if (path.empty()) return "no serial device path";
  if (!baudConstant(baud)) return "unsupported baud rate " + std::to_string(baud) + " bit/s";
  if (max_line_bytes < 16) return "max_line_bytes must be at least 16";
  if (reconnect_min.count() <= 0 || reconnect_max < reconnect_min) {
    return "reconnect backoff needs 0 < reconnect_min <= reconnect_max";
  }
  if (stall_after.count() <= 0) return "stall_after must be positive";
  if (batch.count() < 0 || batch >= stall_after) return "batch must be in 0 <= batch < stall_after";
  return scale.validate();
}

SerialSource::SerialSource(SerialOptions options, SampleLineParser parser, Waker waker)
    : options_(std::move(options)),
      parser_(std::move(parser)),
      waker_(std::move(waker)),
      framer_(options_.max_line_bytes, options_.sync_on_connect),
      read_buf_(4096) {
  for (Column c : parser_.columns()) device_time_ = device_time_ || c == Column::t || c == Column::t_ms;
  queue_.reserve(read_buf_.size() / 2 + 1);  // a read of n bytes completes at most n/2 lines
  backoff_ = options_.reconnect_min;
}

SerialSource::~SerialSource() { closePort(); }

Result<std::unique_ptr<SerialSource>, SourceError> SerialSource::open(const SerialOptions& options) {
  if (auto why = options.validate()) {
    return Unexpected{SourceError{SourceError::Code::bad_spec, "serial:" + options.path, *why}};
  }
  auto parser = SampleLineParser::fromColumns(options.columns, options.scale, options.partial_axes);
  if (!parser) {
    return Unexpected{SourceError{SourceError::Code::bad_spec, "serial:" + options.path,
                                  parser.error().message}};
  }
  Waker w;
  if (auto why = Waker::create(w)) {
    return Unexpected{SourceError{SourceError::Code::open_failed, options.path, *why}};
  }
  auto src = std::make_unique<SerialSource>(options, std::move(parser).value(), std::move(w));
  if (auto why = src->tryOpen()) {
    if (!options.wait_for_device) {
      return Unexpected{SourceError{SourceError::Code::open_failed, options.path, *why}};
    }
    src->next_attempt_ = Clock::now() + src->backoff_;
    src->setState(SourceState::connecting, options.path + ": " + *why + "; retrying");
  }
  return src;
}

std::uint8_t SerialSource::channels() const {
  return static_cast<std::uint8_t>(parser_.channels() | static_cast<std::uint8_t>(Channel::time));
}

std::optional<std::string> SerialSource::tryOpen() {
  const int fd = ::open(options_.path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return errnoText("open");
  if (::isatty(fd) == 0) {
    ::close(fd);
    return std::string("not a terminal device");
  }
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) {
    const std::string why = errnoText("tcgetattr");
    ::close(fd);
    return why;
  }
  ::cfmakeraw(&tio);                        // no echo, no line editing, no CR/NL translation
  tio.c_cflag |= static_cast<tcflag_t>(CLOCAL | CREAD);
  tio.c_cflag &= static_cast<tcflag_t>(~(CSTOPB | PARENB | CRTSCTS));  // 8N1 (CS8 from cfmakeraw)
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  const auto speed = static_cast<speed_t>(*baudConstant(options_.baud));
  if (::cfsetispeed(&tio, speed) != 0 || ::cfsetospeed(&tio, speed) != 0 ||
      ::tcsetattr(fd, TCSANOW, &tio) != 0) {
    const std::string why = errnoText("termios");
    ::close(fd);
    return why;
  }
  fd_ = fd;
  seen_sample_ = false;
  last_bytes_ = Clock::now();
  backoff_ = options_.reconnect_min;
  framer_.reset(options_.sync_on_connect);
  {
    std::lock_guard lock(mutex_);
    ++status_.connects;
    status_.state = SourceState::streaming;
    status_.detail = options_.path + ": connected at " + std::to_string(options_.baud) + " baud";
  }
  return std::nullopt;
}

void SerialSource::closePort() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  streaming_batches_ = false;
  read_again_ = false;
}

void SerialSource::setState(SourceState s, std::string detail) {
  std::lock_guard lock(mutex_);
  status_.state = s;
  status_.detail = std::move(detail);
}

void SerialSource::lost(const std::string& why) {
  closePort();
  const bool partial = framer_.reset(options_.sync_on_connect);
  backoff_ = options_.reconnect_min;
  next_attempt_ = Clock::now() + backoff_;
  std::lock_guard lock(mutex_);
  if (partial) ++status_.fragments;
  ++status_.disconnects;
  status_.state = SourceState::disconnected;
  status_.detail = options_.path + " gone (" + why + "); reconnecting, next try in " + msText(backoff_);
}

void SerialSource::handleLine(const FramedLine& line, std::int64_t t_host_ns) {
  // Called with mutex_ held (from consume()).
  switch (line.kind) {
    case FramedKind::fragment: ++status_.fragments; return;
    case FramedKind::garbled:
      ++status_.lines;
      ++status_.malformed;
      ++status_.garbled;
      status_.last_malformed = "bytes that are not text";
      return;
    case FramedKind::overlong:
      ++status_.lines;
      ++status_.malformed;
      ++status_.overlong;
      status_.last_malformed = "line longer than " + std::to_string(options_.max_line_bytes) + " bytes";
      return;
    case FramedKind::line: break;
  }
  ++status_.lines;
  ParsedLine p = parser_.parse(line.text);
  switch (p.kind) {
    case LineKind::sample:
      seen_sample_ = true;
      if (!device_time_) p.sample.t_ns = t_host_ns;
      p.sample.set(Channel::time);
      queue_.push_back(p.sample);
      return;
    case LineKind::comment:
    case LineKind::empty: ++status_.empty; return;
    case LineKind::text:
      if (!seen_sample_) {
        ++status_.preamble;
      } else {
        ++status_.malformed;
        status_.last_malformed = p.reason;
      }
      return;
    case LineKind::malformed:
      ++status_.malformed;
      status_.last_malformed = p.reason;
      return;
    case LineKind::saturated: seen_sample_ = true; ++status_.saturated; return;
    case LineKind::zero: seen_sample_ = true; ++status_.zero; return;
  }
}

void SerialSource::consume(const char* data, std::size_t n, std::int64_t t_wake_ns,
                           std::int64_t t_read_ns) {
  std::lock_guard lock(mutex_);
  const std::size_t first = queue_.size();
  status_.bytes += n;
  if (status_.state == SourceState::stalled) {
    status_.state = SourceState::streaming;
    status_.detail = options_.path + ": receiving again";
  }
  framer_.push(std::span<const char>(data, n),
               [this, t_read_ns](const FramedLine& l) { handleLine(l, t_read_ns); });
  if (device_time_) return;
  // Spread the host stamps of the k new samples evenly over (wake, read].
  const std::size_t k = queue_.size() - first;
  const std::int64_t span = std::max<std::int64_t>(t_read_ns - t_wake_ns, 0);
  for (std::size_t i = 0; i + 1 < k; ++i) {
    queue_[first + i].t_ns = t_read_ns - span + span * static_cast<std::int64_t>(i + 1) /
                                                    static_cast<std::int64_t>(k);
  }
}

Result<std::optional<Sample>, SourceError> SerialSource::next(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    if (waker_.stopped()) {
      closePort();
      setState(SourceState::stopped, options_.path + ": stopped");
      return std::optional<Sample>{};
    }
    if (head_ < queue_.size()) {
      std::optional<Sample> s = queue_[head_++];
      if (head_ == queue_.size()) {
        queue_.clear();
        head_ = 0;
      }
      std::lock_guard lock(mutex_);
      ++status_.samples;
      return s;
    }
    auto now = Clock::now();
    if (fd_ < 0) {
      if (now >= next_attempt_) {
        if (auto why = tryOpen()) {
          backoff_ = std::min(backoff_ * 2, options_.reconnect_max);
          next_attempt_ = now + backoff_;
          std::lock_guard lock(mutex_);
          if (status_.state != SourceState::connecting) status_.state = SourceState::disconnected;
          status_.detail = options_.path + " gone (" + *why + "); reconnecting, next try in " +
                           msText(backoff_);
        }
        continue;
      }
      if (now >= deadline) return std::optional<Sample>{};
      waker_.wait(-1, std::min(deadline, next_attempt_) - now);
      continue;
    }
    if (now >= deadline) return std::optional<Sample>{};
    const auto stall_at = last_bytes_ + options_.stall_after;
    if (now >= stall_at) {
      std::lock_guard lock(mutex_);
      if (status_.state == SourceState::streaming) {
        status_.state = SourceState::stalled;
        status_.detail = options_.path + ": no bytes for " + msText(options_.stall_after);
      }
    }
    const auto until = now < stall_at ? std::min(deadline, stall_at) : deadline;
    Waker::Wake w = Waker::Wake::readable;
    std::int64_t t_wake = 0;
    const bool unpolled = streaming_batches_ || read_again_;
    if (read_again_) {
      t_wake = monotonicNowNs();  // the last read filled the buffer: more is waiting already
    } else if (streaming_batches_) {
      // The last read returned bytes, so more are on their way: sleep for one batch and read
      // without polling, one wake-up for several lines (stop() still ends the sleep at once).
      t_wake = monotonicNowNs();
      if (waker_.wait(-1, std::min<Clock::duration>(options_.batch, until - now)) ==
          Waker::Wake::stopped) {
        continue;
      }
    } else {
      w = waker_.wait(fd_, until - now);
      if (w == Waker::Wake::stopped || w == Waker::Wake::timeout) continue;
      t_wake = monotonicNowNs();
      if (w == Waker::Wake::readable && options_.batch.count() > 0 &&
          waker_.wait(-1, options_.batch) == Waker::Wake::stopped) {
        continue;  // first bytes after a pause: let the rest of the batch arrive, then read
      }
    }
    // Readable or hung up: read what is there (a hang-up may still leave bytes to read).
    const ssize_t n = ::read(fd_, read_buf_.data(), read_buf_.size());
    if (n > 0) {
      last_bytes_ = Clock::now();
      streaming_batches_ = options_.batch.count() > 0;
      read_again_ = static_cast<std::size_t>(n) == read_buf_.size();
      consume(read_buf_.data(), static_cast<std::size_t>(n), t_wake, monotonicNowNs());
      continue;
    }
    streaming_batches_ = false;
    read_again_ = false;
    // A read without poll returns 0 when nothing arrived (a raw tty with VMIN = VTIME = 0 does
    // so even when non-blocking): not an end of file; poll tells a hang-up apart.
    if (unpolled && n == 0) continue;
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
      if (w != Waker::Wake::hangup) continue;
      lost("hang-up");
      continue;
    }
    lost(n == 0 ? std::string("end of file") : errnoText("read"));
  }
}

SourceStatus SerialSource::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

}  // namespace imucal::hw
