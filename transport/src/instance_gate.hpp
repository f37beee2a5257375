#pragma once
// InstanceGate: the bound on the keys (instances) one reader holds, enforced by a Cyclone topic
// filter (docs/dds.md, "A reader's bound on keys"). Private to transport/.
//
// Why a filter and not RESOURCE_LIMITS: a DDS reader keeps an instance for every key a live
// writer has written, samples taken or not, so a peer inventing sensor ids grows it without
// bound (`scripts/flood_study.sh build ids 15 197 plain`: a plain reader grew by 655 MB in 18 s).
// RESOURCE_LIMITS.max_instances bounds that, but Cyclone 0.10 treats a RELIABLE sample it rejects
// as not delivered and retries it, which stalls delivery from every writer (`... limits`: the
// good source's samples stopped too). A sample a topic filter refuses counts as delivered and is
// dropped: the flood is cut off, the other writers go on.
#include <dds/dds.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <mutex>
#include <unordered_map>

namespace imucal::transport::detail {

class InstanceGate {
 public:
  /// At most `capacity` keys (>= 1) at a time; a full gate looks for keys the reader has
  /// dropped at most once per `sweep_every`.
  explicit InstanceGate(std::size_t capacity, std::chrono::nanoseconds sweep_every = std::chrono::seconds(1));
  InstanceGate(const InstanceGate&) = delete;
  InstanceGate& operator=(const InstanceGate&) = delete;

  /// The topic filter (mode DDS_TOPIC_FILTER_SAMPLEINFO_ARG, arg = the gate): called by Cyclone
  /// for every data sample before the reader stores it, with the reader's lock held, on the
  /// delivering thread. A known key passes; a new key passes while fewer than capacity are known.
  static bool admit(const dds_sample_info_t* info, void* gate) noexcept;
  /// Installs the filter on a topic entity (before its reader is created).
  void installOn(dds_entity_t topic);

  /// Samples of new keys refused since the gate was made.
  [[nodiscard]] std::uint64_t refused() const noexcept { return refused_.load(std::memory_order_relaxed); }

  /// When a sample was refused since the last sweep and sweep_every has passed: forgets the keys
  /// `held` says the reader no longer holds (Cyclone drops an instance once its writers are gone
  /// and its last sample is taken). A key that passed the filter while the sweep ran is kept.
  /// Not from admit's thread with the reader's lock held: `held` reads the reader.
  void sweepIfDue(const std::function<bool(dds_instance_handle_t)>& held);
  /// False while no sample was refused since the last sweep (no lock: take()'s fast path).
  [[nodiscard]] bool sweepMayBeDue() const noexcept { return refused_since_sweep_.load(std::memory_order_relaxed); }

 private:
  bool pass(dds_instance_handle_t key) noexcept;

  const std::size_t capacity_;
  const std::chrono::nanoseconds sweep_every_;
  std::mutex m_;
  std::unordered_map<dds_instance_handle_t, std::uint64_t> keys_;  ///< key -> the epoch it last passed in
  std::uint64_t epoch_ = 0;
  std::atomic<bool> refused_since_sweep_{false};
  std::chrono::steady_clock::time_point last_sweep_{};
  std::atomic<std::uint64_t> refused_{0};
};

}  // namespace imucal::transport::detail
