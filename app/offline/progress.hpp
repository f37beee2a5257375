#pragma once
// A progress bar for long jobs (reading or replaying an hour-long log): drawn on stderr when
// stderr is a terminal, silent otherwise, so scripts, pipes and tests see no control characters.
// IMUCAL_PROGRESS=0 turns it off on a terminal too, IMUCAL_PROGRESS=1 forces it on (for tests).
#include <chrono>
#include <cstdint>
#include <string>

namespace imucal::app {

class Progress {
 public:
  /// label: what is being done ("reading log.csv"); total: the expected count (0 = unknown).
  Progress(std::string label, std::uint64_t total);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  /// The count done so far (and, when it changes, a new estimate of the total). Cheap: redraws
  /// at most every 0.1 s.
  void update(std::uint64_t done, std::uint64_t total);
  void update(std::uint64_t done) { update(done, total_); }
  /// Draws 100 % and ends the line (once; the destructor calls it too).
  void finish();

  /// Whether a bar is drawn: stderr is a terminal and IMUCAL_PROGRESS is not 0, or it is 1.
  [[nodiscard]] static bool enabled();

 private:
  void draw(std::uint64_t done);
  std::string label_;
  std::uint64_t total_ = 0;
  std::uint64_t done_ = 0;
  bool on_ = false;
  bool drawn_ = false;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point next_draw_;
};

}  // namespace imucal::app
