#pragma once
// Shared bits of the DDS commands (echo, simulate --publish): SIGINT/SIGTERM as a stop flag.
#include <atomic>
#include <cstdint>
#include <string>

namespace imucal::app {

/// Installs SIGINT and SIGTERM handlers that set the flag returned (no SA_RESTART, so a blocked
/// wait returns early). Idempotent.
std::atomic<bool>& installStopSignals();

/// imucal simulate --publish (simulate_publish.cpp).
struct PublishArgs {
  int sensors = 1;
  double rate_hz = 50.0;
  double duration_s = 0.0;  ///< 0 = until SIGINT / SIGTERM
  std::uint32_t domain = 0;
  std::uint64_t seed = 1;
  std::string truth;        ///< per-sensor truth JSON file, or empty
  std::string id_prefix = "sim";
  bool wait_for_readers = false;
};
int simulatePublish(const PublishArgs& args);

}  // namespace imucal::app
