#pragma once
/// Typed writers and readers of the four topics. QoS per topic (idl/imucal.idl, docs/dds.md):
///
///   topic              reliability              durability       history (per key)
///   imucal/raw         RELIABLE                 VOLATILE         KEEP_LAST 64 (reader 256)
///   imucal/params      RELIABLE                 TRANSIENT_LOCAL  KEEP_LAST 1
///   imucal/status      RELIABLE                 TRANSIENT_LOCAL  KEEP_LAST 1
///   imucal/corrected   BEST_EFFORT (option)     VOLATILE         KEEP_LAST 8 (reader 64)
///   imucal/corrected_batch  the QoS of imucal/corrected (the same QosDefaults)
///   imucal/raw_batch   the QoS of imucal/raw, but the reader keeps kRawBatchReaderDepth per group
///
/// params, status and corrected are OWNERSHIP EXCLUSIVE (a hot standby, docs/standby.md): a
/// reader takes each key from the strongest live writer only (WriterOwnership::strength); a
/// writer of them offers LIVELINESS AUTOMATIC with WriterOwnership::lease (default kDefaultLease),
/// so a reader moves to the next writer within that lease after the owner dies (kill -9 too).
/// A SHARED reader does not match an EXCLUSIVE writer: every reader of these topics must be
/// EXCLUSIVE too (these endpoints are).
///
/// TRANSIENT_LOCAL writers also set the durability service to KEEP_LAST 1 with unlimited
/// instances, so a late-joining reader receives the latest sample of every key.
/// A corrected reader is BEST_EFFORT by default so that it matches either kind of writer.
///
/// Every call throws Error on a DDS failure. Not thread-safe per object (one thread per endpoint);
/// different endpoints may be used from different threads.
#include <imucal/transport/messages.hpp>
#include <imucal/transport/participant.hpp>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace imucal::transport {

/// EndpointOptions::max_instances unless set: a fleet of 16 384 sensors per reader.
inline constexpr std::size_t kDefaultMaxInstances = 16384;

struct EndpointOptions {
  /// Overrides the topic's default reliability (true = RELIABLE). Writers and readers must be
  /// compatible: a RELIABLE reader matches only a RELIABLE writer.
  std::optional<bool> reliable;
  /// Overrides the KEEP_LAST depth (per key); 0 = KEEP_ALL.
  std::optional<int> depth;
  /// Overrides the topic name (the ROS 2 topics have one per sensor: ros.hpp); "" = the type's.
  std::string topic;
  /// A reader's bound on the keys (sensor ids; batch groups) it holds at a time (>= 1): samples
  /// of a new key beyond it are dropped and counted (Reader::refusedNewKeys), so a peer inventing
  /// keys cannot grow the process; keys whose writers are gone make room again (docs/dds.md).
  /// Ignored by writers.
  std::size_t max_instances = kDefaultMaxInstances;
};

/// The liveliness lease of the writers of the EXCLUSIVE topics unless WriterOwnership::lease says
/// otherwise (`imucal run --lease`, default 1 s).
inline constexpr std::chrono::nanoseconds kDefaultLease = std::chrono::seconds(1);

/// A writer on an EXCLUSIVE topic (params, status, corrected; ignored on the others).
struct WriterOwnership {
  /// OWNERSHIP_STRENGTH: readers take each key from the strongest live writer [1].
  std::int32_t strength = 0;
  /// LIVELINESS AUTOMATIC with this lease: readers consider the writer gone when nothing came
  /// from its process for this long [ns] (> 0).
  std::chrono::nanoseconds lease = kDefaultLease;
};

template <class Msg>
class Writer {
 public:
  explicit Writer(Participant& participant, const EndpointOptions& options = {},
                  const WriterOwnership& ownership = {});
  Writer(Writer&&) noexcept;
  Writer& operator=(Writer&&) noexcept;
  ~Writer();

  /// Publishes one message (sensor_id must be 1..63 bytes, else Error).
  void write(const Msg& message);
  /// Sends what write batching (setWriteBatching) holds back; a no-op without it.
  void flush();
  /// Number of readers currently matched.
  [[nodiscard]] std::size_t matchedReaders() const;
  /// Waits until at least n readers are matched; false on timeout.
  bool waitForReaders(std::size_t n, std::chrono::nanoseconds timeout) const;
  [[nodiscard]] std::int32_t handle() const noexcept { return writer_.get(); }

 private:
  struct Impl;
  Entity topic_;   // destroyed after writer_
  Entity writer_;
  std::unique_ptr<Impl> impl_;
};

template <class Msg>
class Reader {
 public:
  explicit Reader(Participant& participant, const EndpointOptions& options = {});
  Reader(Reader&&) noexcept;
  Reader& operator=(Reader&&) noexcept;
  ~Reader();

  /// Takes up to max messages available now (never blocks) and appends them to out, in arrival
  /// order per key; returns how many. Disposals and unregistrations are skipped.
  std::size_t take(std::vector<Msg>& out, std::size_t max = 256);
  /// Blocks until data is available or the timeout passes; true when data is available. The
  /// first call makes the reader's waitset (a reader only taken in its listener has none), so
  /// it is not to be called from two threads at once.
  bool wait(std::chrono::nanoseconds timeout);
  /// wait() then take(): at most max messages; 0 after a timeout.
  std::size_t takeWait(std::vector<Msg>& out, std::chrono::nanoseconds timeout,
                       std::size_t max = 256);
  /// Calls f whenever data arrives (a DATA_AVAILABLE listener), on the thread that delivers it:
  /// Cyclone's receive thread for a writer in another process (the writing thread for one in
  /// this process). So the consumer takes and answers without a hand-off to another thread (one
  /// thread wake-up less per sample: docs/dds.md). Cyclone calls it once per delivered sample.
  /// f must not throw and must not delete this reader; while a listener is set, take() may be
  /// called from f or, under the caller's own lock, from other threads. An empty f removes the
  /// listener and returns once a call in progress has ended.
  void onDataAvailable(std::function<void()> f);
  /// Number of writers currently matched.
  [[nodiscard]] std::size_t matchedWriters() const;
  /// Waits until at least n writers are matched; false on timeout.
  bool waitForWriters(std::size_t n, std::chrono::nanoseconds timeout) const;
  /// Samples dropped because they carried a new key while EndpointOptions::max_instances keys
  /// were held (any thread).
  [[nodiscard]] std::uint64_t refusedNewKeys() const noexcept;
  [[nodiscard]] std::int32_t handle() const noexcept { return reader_.get(); }

 private:
  struct Impl;
  Entity topic_;  // destroyed after reader_, waitset_
  Entity reader_;
  Entity waitset_;
  std::unique_ptr<Impl> impl_;
};

using RawWriter = Writer<RawMessage>;
using RawReader = Reader<RawMessage>;
using ParamsWriter = Writer<ParamsMessage>;
using ParamsReader = Reader<ParamsMessage>;
using StatusWriter = Writer<StatusMessage>;
using StatusReader = Reader<StatusMessage>;
using CorrectedWriter = Writer<CorrectedMessage>;
using CorrectedReader = Reader<CorrectedMessage>;
using CorrectedBatchWriter = Writer<CorrectedBatchMessage>;
using RawBatchWriter = Writer<RawBatchMessage>;
using RawBatchReader = Reader<RawBatchMessage>;
using CorrectedBatchReader = Reader<CorrectedBatchMessage>;

extern template class Writer<RawMessage>;
extern template class Writer<ParamsMessage>;
extern template class Writer<StatusMessage>;
extern template class Writer<CorrectedMessage>;
extern template class Writer<CorrectedBatchMessage>;
extern template class Writer<RawBatchMessage>;
extern template class Reader<RawMessage>;
extern template class Reader<ParamsMessage>;
extern template class Reader<StatusMessage>;
extern template class Reader<CorrectedMessage>;
extern template class Reader<CorrectedBatchMessage>;
extern template class Reader<RawBatchMessage>;

}  // namespace imucal::transport
