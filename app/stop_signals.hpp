#pragma once
// SIGINT and SIGTERM for the commands that run until stopped (run, record): one handler for both
// while the object lives, the previous handlers restored after.
#include <csignal>

namespace imucal::app {

class ScopedStopSignals {
 public:
  /// `handler` must be async-signal-safe (an atomic store, a source's stop()).
  explicit ScopedStopSignals(void (*handler)(int)) {
    struct sigaction sa {};
    sa.sa_handler = handler;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
  }
  ~ScopedStopSignals() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  ScopedStopSignals(const ScopedStopSignals&) = delete;
  ScopedStopSignals& operator=(const ScopedStopSignals&) = delete;

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

}  // namespace imucal::app
