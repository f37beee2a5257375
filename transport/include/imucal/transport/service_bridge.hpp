#pragma once
// The service over DDS (docs/dds.md): DdsSink publishes what the service decides on imucal/params,
// imucal/status and imucal/corrected; runDdsLoop feeds the service from imucal/raw (every
// sensor_id it sees gets its own pipeline). The participant comes from imucal::transport, whose
// default configuration is the repository's loopback one (or CYCLONEDDS_URI when set).
#include <imucal/transport/transport.hpp>

#include <imucal/service/run_loop.hpp>
#include <imucal/service/service.hpp>

#include <chrono>
#include <functional>

namespace imucal::transport {

/// Which corrected topics the service publishes (`imucal run --corrected`).
enum class CorrectedOutput { sample, batch, both, none };
/// "sample", "batch", "both", "none".
const char* name(CorrectedOutput c);
/// The CorrectedOutput named text, or nothing.
std::optional<CorrectedOutput> parseCorrectedOutput(std::string_view text);

struct DdsSinkOptions {
  bool reliable_corrected = false;  ///< imucal/corrected and imucal/corrected_batch RELIABLE
  CorrectedOutput corrected = CorrectedOutput::sample;
  /// imucal/corrected_batch: a batch is sent when it holds kCorrectedBatchMax samples, else at
  /// the first flush() at least this long after its first sample (0: at every flush, i.e. after
  /// every batch of raw samples the loop took) [ns of the sink's clock].
  std::chrono::nanoseconds batch_hold{0};
  std::string batch_group = kDefaultBatchGroup;  ///< CorrectedBatch.group (1..63 bytes)
  /// The sink's clock [ns, monotonic] (tests); empty: std::chrono::steady_clock.
  std::function<std::int64_t()> clock_ns{};
  /// Strength and liveliness lease of every writer (EXCLUSIVE topics; docs/standby.md).
  WriterOwnership ownership{};
};

class DdsSink final : public service::ServiceSink {
 public:
  /// Creates the three writers on the participant (throws Error), EXCLUSIVE with this ownership
  /// strength and liveliness lease (WriterOwnership; a hot standby: docs/standby.md).
  explicit DdsSink(Participant& participant, bool reliable_corrected = false, const WriterOwnership& ownership = {});
  /// The writers options asks for: params, status, and the corrected topics of options.corrected,
  /// all with options.ownership (throws Error; an invalid batch_group too).
  DdsSink(Participant& participant, DdsSinkOptions options);
  /// Sends a batch still held (sendHeld()).
  ~DdsSink() override;
  void onParams(const service::ParamsUpdate& p) override;
  void onStatus(const service::StatusUpdate& s) override;
  void onCorrected(std::string_view sensor_id, const CorrectedSample& c) override;
  /// What every status says in its shard field (ShardFilter::describe(); "": every sensor).
  void setShard(std::string_view shard) { sm_.shard.assign(shard.substr(0, kMaxShardLength)); }
  /// While quiet, params and status are not written (a standby while a stronger service lives:
  /// ParamsWatch, standby.hpp); corrected always is.
  void setQuiet(bool quiet) { quiet_ = quiet; }
  [[nodiscard]] bool quiet() const { return quiet_; }
  /// Flushes the writers (the service enables write batching: docs/dds.md); sends the corrected
  /// batch if it is due (DdsSinkOptions::batch_hold).
  void flush() override;
  /// Sends the corrected batch now, due or not, and flushes (the end of a run).
  void sendHeld();
  /// Corrected samples held in the batch not sent yet.
  [[nodiscard]] std::size_t held() const { return batch_.samples.size(); }
  /// Write errors survived (each also counted, the first kept in words).
  [[nodiscard]] std::uint64_t errors() const { return errors_; }
  [[nodiscard]] const std::string& firstError() const { return first_error_; }

 private:
  /// Runs a write or flush: a DDS error is counted and its first text kept, the service goes on.
  template <class F>
  void survive(F&& write) {
    try {
      write();
    } catch (const std::exception& e) {
      if (errors_++ == 0) first_error_ = e.what();
    }
  }
  void writeBatch();
  [[nodiscard]] std::int64_t now() const;
  DdsSinkOptions o_;
  ParamsWriter params_;
  StatusWriter status_;
  std::optional<CorrectedWriter> corrected_;
  std::optional<CorrectedBatchWriter> corrected_batch_;
  ParamsMessage pm_;
  StatusMessage sm_;
  CorrectedMessage cm_;
  CorrectedBatchMessage batch_;
  std::int64_t batch_first_ns_ = 0;  ///< the sink's clock at the held batch's first sample
  std::uint64_t errors_ = 0;
  std::string first_error_;
  bool quiet_ = false;
};

/// Takes raw samples from imucal/raw until stop (or duration_s of host time), feeding each to the
/// service under its sensor_id; saves the state like runSourceLoop. A sample that finds Cyclone's
/// receive thread rested (10 µs since the reader's data-available listener last returned) is
/// processed there; a stream is taken in batches on this thread, which the listener wakes. One
/// mutex serialises the two.
/// batches: also imucal/raw_batch (every entry as if it had come alone on imucal/raw, taken with
/// the raw samples on the same paths). tick: the longest the service thread sleeps without data
/// before it flushes the sink again (which sends a held corrected batch that is due:
/// DdsSinkOptions::batch_hold).
[[nodiscard]] service::RunLoopResult runDdsLoop(service::Service& svc, RawReader& reader,
                                                const service::RunLoopOptions& options, service::RunStop& stop,
                                                RawBatchReader* batches = nullptr,
                                                std::chrono::nanoseconds tick = std::chrono::milliseconds(5));

}  // namespace imucal::transport
