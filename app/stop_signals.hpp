#pragma once
// SIGINT and SIGTERM, from main()'s first statement to the end.
//
// main() installs the start-up handler first of all: it only records the signal (an atomic
// store). A command that runs until stopped (run, record, echo, simulate --publish) checks the
// record before and after its slow start-up steps (state load, DDS participant) and once its own
// handler (ScopedStopSignals) has taken over; a signal seen there ends it with
// exitStoppedAtStartup(): a one-line message and exit code 128 + the signal (130 for SIGINT, 143
// for SIGTERM), before anything was written. Every other command gets the default action back
// (releaseStartupStopSignals) before it runs, so a signal ends it as usual.
#include <atomic>
#include <csignal>
#include <iostream>
#include <string>

namespace imucal::app {

/// The first SIGINT or SIGTERM received since main() began, 0 if none.
inline std::atomic<int>& stopSignalSeen() {
  static std::atomic<int> seen{0};  // lock-free int: a store is async-signal-safe
  return seen;
}

/// The exit code of a command stopped during its start-up: 128 + the signal, as a shell reports a
/// process the signal ended (130 SIGINT, 143 SIGTERM).
inline int stoppedExitCode(int sig) { return 128 + sig; }

extern "C" inline void imucal_record_stop_signal(int sig) {
  int none = 0;
  stopSignalSeen().compare_exchange_strong(none, sig);
}

/// The first statement of main(): SIGINT and SIGTERM are recorded from here on.
inline void installStartupStopSignals() {
  struct sigaction sa {};
  sa.sa_handler = imucal_record_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

/// "stopped by SIGTERM during start-up; <untouched>" on stderr after "imucal <who>: "; returns
/// stoppedExitCode(sig).
inline int exitStoppedAtStartup(const std::string& who, int sig, const std::string& untouched) {
  std::cerr << "imucal" << (who.empty() ? "" : " " + who) << ": stopped by "
            << (sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "signal " + std::to_string(sig))
            << " during start-up; " << untouched << '\n';
  return stoppedExitCode(sig);
}

/// For a command that does not watch for a stop: the default action of SIGINT and SIGTERM again;
/// returns the signal that came before (0: none), which the caller reports with
/// exitStoppedAtStartup().
inline int releaseStartupStopSignals() {
  struct sigaction sa {};
  sa.sa_handler = SIG_DFL;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  return stopSignalSeen().load();
}

/// SIGINT and SIGTERM for the commands that run until stopped (run, record): one handler for both
/// while the object lives, the previous handlers (the start-up one) restored after. A signal that
/// came before (stopSignalSeen()) is the caller's to check once this object exists.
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
