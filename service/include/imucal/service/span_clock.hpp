#pragma once
// The span that --duration limits in run and record: the sample time since the first sample while
// samples with time stamps arrive, and host time while the source sends nothing (or has no time
// stamps), on top of the span reached so far, so a live source that goes quiet (or never starts)
// still ends the command at --duration.
#include <chrono>
#include <cstdint>
#include <limits>
#include <optional>

namespace imucal::service {

/// a − b, saturated at the int64 limits (stamps from a file or a peer can be anywhere) [ns].
[[nodiscard]] inline std::int64_t saturatingSub(std::int64_t a, std::int64_t b) {
  std::int64_t d = 0;
  if (__builtin_sub_overflow(a, b, &d)) return a > b ? std::numeric_limits<std::int64_t>::max() : std::numeric_limits<std::int64_t>::min();
  return d;
}

/// a + b, saturated at the int64 limits [ns].
[[nodiscard]] inline std::int64_t saturatingAdd(std::int64_t a, std::int64_t b) {
  std::int64_t d = 0;
  if (__builtin_add_overflow(a, b, &d)) return b > 0 ? std::numeric_limits<std::int64_t>::max() : std::numeric_limits<std::int64_t>::min();
  return d;
}

class SpanClock {
 public:
  using Clock = std::chrono::steady_clock;
  explicit SpanClock(Clock::time_point start) : last_host_(start) {}

  /// A sample arrived at host time `now`; `t_ns` is its stamp if it has one [ns].
  /// The span starts at the first sample (the wait for it only counts while there is none).
  void sample(Clock::time_point now, std::optional<std::int64_t> t_ns) {
    if (!started_) {
      started_ = true;
      span_ns_ = 0;
      timed_ = t_ns.has_value();
      t0_ns_ = t_ns.value_or(0);
    } else if (t_ns && timed_) {
      span_ns_ = saturatingSub(*t_ns, t0_ns_);
    } else {
      span_ns_ = saturatingAdd(span_ns_, std::chrono::duration_cast<std::chrono::nanoseconds>(now - last_host_).count());
    }
    last_host_ = now;
  }
  /// The span at host time `now` [ns]: the last sample's, plus the host time since it.
  [[nodiscard]] std::int64_t spanNs(Clock::time_point now) const {
    return saturatingAdd(span_ns_, std::chrono::duration_cast<std::chrono::nanoseconds>(now - last_host_).count());
  }

 private:
  bool started_ = false;
  bool timed_ = false;     ///< the first sample had a stamp: t0_ns_
  std::int64_t t0_ns_ = 0;
  std::int64_t span_ns_ = 0;
  Clock::time_point last_host_;
};

}  // namespace imucal::service
