#include "instance_gate.hpp"

#include <imucal/transport/error.hpp>

#include <string>
#include <vector>

#include "check.hpp"

namespace imucal::transport::detail {

InstanceGate::InstanceGate(std::size_t capacity, std::chrono::nanoseconds sweep_every)
    : capacity_(capacity), sweep_every_(sweep_every) {
  if (capacity_ == 0) throw Error("a reader's bound on keys (max_instances) must be at least 1", 0);
  keys_.reserve(capacity_);  // admit() then never rehashes: no allocation but a node per new key
}

bool InstanceGate::admit(const dds_sample_info_t* info, void* gate) noexcept {
  return static_cast<InstanceGate*>(gate)->pass(info->instance_handle);
}

bool InstanceGate::pass(dds_instance_handle_t key) noexcept {
  const std::lock_guard<std::mutex> lock(m_);
  if (const auto it = keys_.find(key); it != keys_.end()) {
    it->second = epoch_;
    return true;
  }
  if (keys_.size() < capacity_) {
    try {
      keys_.emplace(key, epoch_);
      return true;
    } catch (...) {  // out of memory: refuse the key rather than throw through Cyclone's C frames
    }
  }
  refused_since_sweep_.store(true, std::memory_order_relaxed);
  refused_.fetch_add(1, std::memory_order_relaxed);
  return false;
}

void InstanceGate::installOn(dds_entity_t topic) {
  dds_topic_filter filter{};
  filter.mode = DDS_TOPIC_FILTER_SAMPLEINFO_ARG;
  filter.f.sampleinfo_arg = &InstanceGate::admit;
  filter.arg = this;
  check(dds_set_topic_filter_extended(topic, &filter), "setting a reader's bound on keys");
}

void InstanceGate::sweepIfDue(const std::function<bool(dds_instance_handle_t)>& held) {
  std::vector<dds_instance_handle_t> candidates;
  std::uint64_t started = 0;
  {
    const std::lock_guard<std::mutex> lock(m_);
    const auto now = std::chrono::steady_clock::now();
    if (!refused_since_sweep_.load(std::memory_order_relaxed) || now - last_sweep_ < sweep_every_) return;
    refused_since_sweep_.store(false, std::memory_order_relaxed);
    last_sweep_ = now;
    started = epoch_++;  // a key passing from here on carries a later epoch
    candidates.reserve(keys_.size());
    for (const auto& [key, epoch] : keys_) candidates.push_back(key);
  }
  std::vector<dds_instance_handle_t> gone;
  for (const dds_instance_handle_t key : candidates) {
    if (!held(key)) gone.push_back(key);  // without m_: held() takes the reader's lock
  }
  const std::lock_guard<std::mutex> lock(m_);
  for (const dds_instance_handle_t key : gone) {
    // Still of an epoch before the sweep: no sample of it passed since, so the reader's
    // instance, gone when held() looked, has not come back.
    if (const auto it = keys_.find(key); it != keys_.end() && it->second <= started) keys_.erase(it);
  }
}

}  // namespace imucal::transport::detail
