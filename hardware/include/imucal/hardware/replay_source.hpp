#pragma once
/// Replays a sample file (the CSV that `imucal record` writes, or any file SampleCsvReader reads)
/// as a SampleSource, in constant memory (the reader's 1 MiB buffer).
///
/// By default samples come as fast as next() is called. With `realtime` they are paced by their
/// time column: sample k is delivered no earlier than start + (t_k − t_0) on the host's monotonic
/// clock (a file without a time column cannot be paced: bad_spec). Time stamps are the file's.
#include <imucal/hardware/sample_file.hpp>
#include <imucal/hardware/source.hpp>
#include <imucal/hardware/waker.hpp>

#include <filesystem>
#include <memory>
#include <mutex>

namespace imucal::hw {

struct ReplayOptions {
  std::filesystem::path path;
  CsvOptions csv;         ///< columns (empty: the file's header), units, skip_bad
  bool realtime = false;  ///< pace by the time column
};

class ReplaySource final : public SampleSource {
 public:
  static Result<std::unique_ptr<ReplaySource>, SourceError> open(const ReplayOptions& options);

  Result<std::optional<Sample>, SourceError> next(std::chrono::milliseconds timeout) override;
  void stop() noexcept override { waker_.stop(); }
  [[nodiscard]] SourceStatus status() const override;
  [[nodiscard]] std::uint8_t channels() const override { return reader_.channels(); }
  [[nodiscard]] std::string describe() const override { return "replay:" + options_.path.string(); }

  /// What the reader dropped (saturated, zero, malformed with skip_bad, ...).
  [[nodiscard]] DropCounts drops() const;

  ReplaySource(SampleCsvReader reader, ReplayOptions options, Waker waker);

 private:
  void syncStatus();

  SampleCsvReader reader_;
  ReplayOptions options_;
  Waker waker_;
  std::optional<Sample> pending_;  ///< read ahead, waiting for its time (realtime)
  std::int64_t t0_file_ns_ = 0;
  std::chrono::steady_clock::time_point t0_host_;
  bool started_ = false;
  mutable std::mutex mutex_;
  SourceStatus status_;
};

}  // namespace imucal::hw
