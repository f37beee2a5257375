#pragma once
/// The loops that feed a Service: from a SampleSource (runSourceLoop) and, in transport/, from
/// DDS (runDdsLoop, service_bridge.hpp). Both save the state file through a LoopKeeper and stop
/// on a RunStop, which a signal handler may set.
#include <imucal/service/service.hpp>
#include <imucal/service/state_compact.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <optional>
#include <string>

namespace imucal::hw {
class SampleSource;
}

namespace imucal::service {

struct RunLoopOptions {
  double speed = 0.0;            ///< 1 = real time by the samples' time stamps; 0 = as fast as possible
  double duration_s = 0.0;       ///< stop after this span of sample time (0: until the source ends)
  std::string sensor_id = "imu0";  ///< of every sample, unless the source names it (SampleSource::sensorId())
  std::string state_path;        ///< "" = no state file
  double save_interval_s = 1.0;  ///< at most one state save per this host time, for accepted changes [s]
  double checkpoint_s = 30.0;    ///< also save the estimator state this often (host time; 0: never) [s]
  /// Called about every tick_s of host time (live status line) and once at the end.
  std::function<void(const Service&, bool final)> on_tick;
  double tick_s = 0.5;
  /// Called at every poll of the loop (between samples, on the thread that runs the service,
  /// at least every 100 ms): what else the service is to be told (the versions other services
  /// publish: transport::ParamsWatch, docs/standby.md). It keeps its own rate.
  std::function<void(Service&)> on_poll;
  /// Told what the user should know while the loop runs (a long wait for a paced sample, a
  /// failed state save and its retry).
  std::function<void(const std::string&)> on_notice;
  /// A failed state save is retried after save_retry_s, doubling up to save_retry_max_s, while
  /// the loop goes on serving; after max_failed_saves failures in a row the loop stops with the
  /// last one's error (the file keeps the last good state).
  double save_retry_s = 1.0;      ///< [s]
  double save_retry_max_s = 60.0; ///< [s]
  int max_failed_saves = 10;
};

struct RunLoopResult {
  bool ok = true;
  std::string error;         ///< why the loop stopped with an error (source or state file)
  std::size_t samples = 0;
  std::size_t saves = 0;
  std::size_t failed_saves = 0;  ///< state saves that failed (each reported through on_notice)
  bool stopped = false;      ///< by stop()
  /// The largest forward step between consecutive stamps of a source (a recording's pause, or a
  /// corrupt stamp, which can also end --duration at once) and the stamp before it [ns].
  std::int64_t largest_gap_ns = 0;
  std::int64_t gap_after_ns = 0;
};

/// A stop flag for the loop that a signal handler may set (async-signal-safe: an atomic store
/// and the source's stop()).
class RunStop {
 public:
  void stop() noexcept;
  [[nodiscard]] bool stopped() const noexcept { return stopped_.load(std::memory_order_acquire); }
  void attach(hw::SampleSource* src) noexcept { source_.store(src, std::memory_order_release); }

 private:
  std::atomic<bool> stopped_{false};
  std::atomic<hw::SampleSource*> source_{nullptr};
};

/// The periodic duties of a loop: state saves (accepted changes, rate-limited; checkpoints) and
/// the on_tick callback. A failed save is reported (on_notice, res.failed_saves) and retried with
/// backoff (RunLoopOptions::save_retry_s); poll() returns false once max_failed_saves saves in a
/// row have failed (res.error says why).
/// A periodic save takes a snapshot of the service here (Service::saveState: ~50 ms for 1000
/// sensors) and encodes and writes it on a background thread (the JSON of 1000 sensors is
/// ~22 MB, ~0.7 s to encode: bench_service), so the loop keeps taking samples meanwhile; one
/// save at a time, and the next one no sooner than 10 × the last one took after it (so saving
/// takes at most ~10 % of a core however many sensors there are). save() is synchronous (the
/// final save): it waits for a save in flight, then writes the current state, once; false when
/// that failed. To a compact state file (*.cbor, state_compact.hpp) a save after the first one
/// copies only the sensors that changed since the save before (Service::saveChanged) and appends
/// them to its journal.
class LoopKeeper {
 public:
  LoopKeeper(Service& service, const RunLoopOptions& options, RunLoopResult& result);
  ~LoopKeeper();  ///< waits for a save in flight
  LoopKeeper(const LoopKeeper&) = delete;
  LoopKeeper& operator=(const LoopKeeper&) = delete;
  bool poll();
  bool save();

 private:
  using Clock = std::chrono::steady_clock;
  bool finishSave(bool wait);  ///< collects a save in flight; false when the failures are too many
  bool failed(const std::string& why);  ///< counts and reports a failed save; false: too many
  void succeeded();
  Service& service_;
  const RunLoopOptions& o_;
  RunLoopResult& res_;
  Clock::time_point last_save_, last_checkpoint_, last_tick_;
  std::future<std::optional<std::string>> in_flight_;  ///< the background save's error, if any
  std::atomic<Clock::rep> last_took_{0};                ///< duration of the last background save
  int failed_in_a_row_ = 0;
  Clock::time_point retry_at_;  ///< no save before this while saves fail
  std::unique_ptr<CompactStateWriter> compact_;  ///< saves to a compact state file
};

/// Feeds a source's samples to the service under one sensor id, paced by --speed, saving the
/// state file on accepted changes (rate-limited), every checkpoint and at the end.
[[nodiscard]] RunLoopResult runSourceLoop(Service& service, hw::SampleSource& source,
                                          const RunLoopOptions& options, RunStop& stop);

}  // namespace imucal::service
