#pragma once
// The service over DDS (docs/dds.md): DdsSink publishes what the service decides on imucal/params,
// imucal/status and imucal/corrected; runDdsLoop feeds the service from imucal/raw (every
// sensor_id it sees gets its own pipeline). The participant comes from imucal::transport, whose
// default configuration is the repository's loopback one (or CYCLONEDDS_URI when set).
#include <imucal/transport/transport.hpp>

#include <imucal/service/run_loop.hpp>
#include <imucal/service/service.hpp>

namespace imucal::transport {

class DdsSink final : public service::ServiceSink {
 public:
  /// Creates the three writers on the participant (throws Error), EXCLUSIVE with this ownership
  /// strength and liveliness lease (WriterOwnership; a hot standby: docs/standby.md).
  explicit DdsSink(Participant& participant, bool reliable_corrected = false, const WriterOwnership& ownership = {});
  void onParams(const service::ParamsUpdate& p) override;
  void onStatus(const service::StatusUpdate& s) override;
  void onCorrected(std::string_view sensor_id, const CorrectedSample& c) override;
  /// What every status says in its shard field (ShardFilter::describe(); "": every sensor).
  void setShard(std::string_view shard) { sm_.shard.assign(shard.substr(0, kMaxShardLength)); }
  /// While quiet, params and status are not written (a standby while a stronger service lives:
  /// ParamsWatch, standby.hpp); corrected always is.
  void setQuiet(bool quiet) { quiet_ = quiet; }
  [[nodiscard]] bool quiet() const { return quiet_; }
  /// Flushes the three writers (the service enables write batching: docs/dds.md).
  void flush() override;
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
  ParamsWriter params_;
  StatusWriter status_;
  CorrectedWriter corrected_;
  ParamsMessage pm_;
  StatusMessage sm_;
  CorrectedMessage cm_;
  std::uint64_t errors_ = 0;
  std::string first_error_;
  bool quiet_ = false;
};

/// Takes raw samples from imucal/raw until stop (or duration_s of host time), feeding each to the
/// service under its sensor_id; saves the state like runSourceLoop. A sample that finds Cyclone's
/// receive thread rested (10 µs since the reader's data-available listener last returned) is
/// processed there; a stream is taken in batches on this thread, which the listener wakes. One
/// mutex serialises the two.
[[nodiscard]] service::RunLoopResult runDdsLoop(service::Service& svc, RawReader& reader,
                                                const service::RunLoopOptions& options, service::RunStop& stop);

}  // namespace imucal::transport
