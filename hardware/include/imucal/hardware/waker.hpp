#pragma once
/// A stop flag that a waiting source can sleep on: an eventfd plus an atomic flag. stop() is
/// async-signal-safe (an atomic store and one write(2)); wait() sleeps in poll(2) until a file
/// descriptor is readable, the timeout passes or stop() is called. Move-only RAII.
#include <chrono>
#include <cstdint>
#include <atomic>
#include <memory>
#include <optional>
#include <string>

namespace imucal::hw {

class Waker {
 public:
  /// An eventfd-backed waker; the error text when the kernel refuses one.
  static std::optional<std::string> create(Waker& out);
  Waker() = default;
  Waker(const Waker&) = delete;
  Waker& operator=(const Waker&) = delete;
  Waker(Waker&& other) noexcept;
  Waker& operator=(Waker&& other) noexcept;
  ~Waker();

  void stop() noexcept;
  [[nodiscard]] bool stopped() const noexcept {
    return state_ && state_->stopped.load(std::memory_order_acquire);
  }

  enum class Wake : std::uint8_t { timeout, readable, hangup, stopped };
  /// Sleeps until `fd` (when >= 0) is readable or hung up, the timeout passes, or stop().
  /// EINTR restarts the wait with the time that is left.
  Wake wait(int fd, std::chrono::nanoseconds timeout) const;

 private:
  struct State {
    std::atomic<bool> stopped{false};
    int event_fd = -1;
  };
  std::unique_ptr<State> state_;  // stable address: stop() from a signal handler
};

}  // namespace imucal::hw
