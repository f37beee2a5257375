#include <imucal/hardware/waker.hpp>

#include <cerrno>
#include <cstdint>
#include <cstring>

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

namespace imucal::hw {

std::optional<std::string> Waker::create(Waker& out) {
  auto s = std::make_unique<State>();
  s->event_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (s->event_fd < 0) return std::string("eventfd: ") + std::strerror(errno);
  out = Waker();
  out.state_ = std::move(s);
  return std::nullopt;
}

Waker::Waker(Waker&& other) noexcept : state_(std::move(other.state_)) {}

Waker& Waker::operator=(Waker&& other) noexcept {
  if (this != &other) {
    if (state_ && state_->event_fd >= 0) ::close(state_->event_fd);
    state_ = std::move(other.state_);
  }
  return *this;
}

Waker::~Waker() {
  if (state_ && state_->event_fd >= 0) ::close(state_->event_fd);
}

void Waker::stop() noexcept {
  if (!state_) return;
  state_->stopped.store(true, std::memory_order_release);
  const std::uint64_t one = 1;
  // A full counter (EAGAIN) still leaves the eventfd readable: nothing to handle.
  [[maybe_unused]] const ssize_t n = ::write(state_->event_fd, &one, sizeof one);
}

Waker::Wake Waker::wait(int fd, std::chrono::nanoseconds timeout) const {
  using clock = std::chrono::steady_clock;
  const auto deadline = clock::now() + timeout;
  for (;;) {
    if (stopped()) return Wake::stopped;
    pollfd fds[2];
    nfds_t n = 0;
    fds[n++] = pollfd{state_ ? state_->event_fd : -1, POLLIN, 0};
    if (fd >= 0) fds[n++] = pollfd{fd, POLLIN, 0};
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - clock::now() + std::chrono::microseconds(999));
    const int ms = left.count() < 0 ? 0 : static_cast<int>(std::min<std::int64_t>(left.count(), 1 << 30));
    const int rc = ::poll(fds, n, ms);
    if (rc < 0) {
      if (errno == EINTR) continue;
      return Wake::hangup;
    }
    if (stopped()) return Wake::stopped;
    if (rc == 0) {
      if (clock::now() >= deadline) return Wake::timeout;
      continue;
    }
    if (n == 2) {
      if ((fds[1].revents & POLLIN) != 0) return Wake::readable;
      if ((fds[1].revents & (POLLHUP | POLLERR | POLLNVAL)) != 0) return Wake::hangup;
    }
  }
}

}  // namespace imucal::hw
