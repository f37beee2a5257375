#pragma once
// The generic part of the typed endpoints (endpoints.hpp): QoS from a topic's defaults and the
// options, and Writer<Msg> / Reader<Msg> over Cyclone's C API. Private to transport/: each
// file of Traits specialisations (endpoints.cpp: the imucal topics; ros_endpoints.cpp: the
// ROS 2 ones) includes it and instantiates the endpoints of its messages.
#include <imucal/transport/endpoints.hpp>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <functional>
#include <string>
#include <thread>

#include "check.hpp"
#include "instance_gate.hpp"

namespace imucal::transport::detail {

// --- field conversions (row-major matrices, as the IDL carries them) --------------------------

inline void putVec(const Vec3& v, double (&dst)[3]) {
  dst[0] = v.x();
  dst[1] = v.y();
  dst[2] = v.z();
}
inline void getVec(const double (&src)[3], Vec3& v) { v = Vec3(src[0], src[1], src[2]); }
inline void putMat(const Mat3& m, double (&dst)[9]) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) dst[3 * r + c] = m(r, c);
}
inline void getMat(const double (&src)[9], Mat3& m) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = src[3 * r + c];
}

/// A topic's default QoS (EndpointOptions overrides reliability and depth).
struct QosDefaults {
  bool reliable = true;
  bool transient_local = false;
  int writer_depth = 1;
  int reader_depth = 1;
  bool xcdr1 = false;  ///< set the data representation to XCDR1 explicitly (the ROS 2 topics)
  /// OWNERSHIP EXCLUSIVE (readers and writers), with the writer's strength and liveliness lease
  /// from WriterOwnership (the hot standby: docs/standby.md).
  bool exclusive = false;
};

/// Per message type: `using Idl` (the idlc struct), `descriptor()`, `topic` (the default name;
/// EndpointOptions::topic overrides it), `qos`, and `toIdl` / `fromIdl`. A toIdl may point the
/// Idl's unbounded strings into the message (valid while write() runs); a reader's samples own
/// theirs (Cyclone allocates them, the reader frees them).
template <class Msg>
struct Traits;

/// Owns a dds_qos_t.
struct Qos {
  dds_qos_t* q = dds_create_qos();
  Qos() {
    if (q == nullptr) throw Error("dds_create_qos: out of memory", 0);
  }
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  ~Qos() { dds_delete_qos(q); }
};

inline void applyQos(const QosDefaults& d, const EndpointOptions& o, bool writer, dds_qos_t* q,
                     const WriterOwnership& own = {}) {
  const bool reliable = o.reliable.value_or(d.reliable);
  if (reliable) {
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  } else {
    dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  }
  const int depth = o.depth.value_or(writer ? d.writer_depth : d.reader_depth);
  if (depth < 0) throw Error("history depth " + std::to_string(depth) + " is negative", 0);
  if (depth == 0) {
    dds_qset_history(q, DDS_HISTORY_KEEP_ALL, DDS_LENGTH_UNLIMITED);
  } else {
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
  }
  if (d.transient_local) {
    dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
    if (writer) {
      // What a late joiner gets: the last sample of every instance, however many there are.
      dds_qset_durability_service(q, 0, DDS_HISTORY_KEEP_LAST, depth == 0 ? 1 : depth,
                                  DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED,
                                  DDS_LENGTH_UNLIMITED);
    }
  } else {
    dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  }
  if (d.exclusive) {
    dds_qset_ownership(q, DDS_OWNERSHIP_EXCLUSIVE);
    if (writer) {
      dds_qset_ownership_strength(q, own.strength);
      const std::chrono::nanoseconds lease = own.lease;
      if (lease.count() <= 0) throw Error("liveliness lease " + std::to_string(lease.count()) + " ns is not positive", 0);
      // AUTOMATIC: Cyclone keeps it alive by the process's own traffic and its participant's
      // liveliness messages, and a reader's proxy of it expires after the lease without them.
      dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, static_cast<dds_duration_t>(lease.count()));
    }
  }
  if (d.xcdr1) {
    const dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
    dds_qset_data_representation(q, 1, &xcdr1);
  }
}

/// The topic an endpoint uses: EndpointOptions::topic, else the type's default.
template <class Msg>
std::string topicName(const EndpointOptions& o) {
  return o.topic.empty() ? std::string(Traits<Msg>::topic) : o.topic;
}

template <class Msg>
Entity createTopic(Participant& p, const std::string& name) {
  return Entity(check(dds_create_topic(p.handle(), Traits<Msg>::descriptor(), name.c_str(), nullptr, nullptr),
                      ("creating topic " + name).c_str()));
}

template <class Pred>
bool pollUntil(Pred pred, std::chrono::nanoseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (true) {
    if (pred()) return true;
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

inline dds_duration_t toDds(std::chrono::nanoseconds t) {
  if (t.count() < 0) return 0;
  return static_cast<dds_duration_t>(t.count());
}

}  // namespace imucal::transport::detail

namespace imucal::transport {

using detail::applyQos;
using detail::check;
using detail::createTopic;
using detail::InstanceGate;
using detail::pollUntil;
using detail::Qos;
using detail::toDds;
using detail::topicName;
using detail::Traits;

// --- Writer ----------------------------------------------------------------------------------

template <class Msg>
struct Writer<Msg>::Impl {
  std::string topic;
  typename Traits<Msg>::Idl sample{};  ///< its strings point into the message being written
  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl() {  // a type whose toIdl keeps a buffer of its own in sample (a sequence) frees it
    if constexpr (requires { Traits<Msg>::release(sample); }) Traits<Msg>::release(sample);
  }
};

template <class Msg>
Writer<Msg>::Writer(Participant& participant, const EndpointOptions& options, const WriterOwnership& ownership)
    : impl_(std::make_unique<Impl>()) {
  impl_->topic = topicName<Msg>(options);
  topic_ = createTopic<Msg>(participant, impl_->topic);
  Qos qos;
  applyQos(Traits<Msg>::qos, options, true, qos.q, ownership);
  writer_ = Entity(check(dds_create_writer(participant.handle(), topic_.get(), qos.q, nullptr),
                         ("creating a writer of " + impl_->topic).c_str()));
}

template <class Msg>
Writer<Msg>::Writer(Writer&&) noexcept = default;
template <class Msg>
Writer<Msg>& Writer<Msg>::operator=(Writer&& o) noexcept {
  if (this != &o) {
    writer_.reset();
    topic_ = std::move(o.topic_);
    writer_ = std::move(o.writer_);
    impl_ = std::move(o.impl_);
  }
  return *this;
}
template <class Msg>
Writer<Msg>::~Writer() {
  writer_.reset();  // before its topic
}

template <class Msg>
void Writer<Msg>::write(const Msg& message) {
  Traits<Msg>::toIdl(message, impl_->sample);
  check(dds_write(writer_.get(), &impl_->sample), "writing ", impl_->topic.c_str());
}

template <class Msg>
void Writer<Msg>::flush() {
  dds_write_flush(writer_.get());
}

template <class Msg>
std::size_t Writer<Msg>::matchedReaders() const {
  dds_publication_matched_status_t st{};
  check(dds_get_publication_matched_status(writer_.get(), &st), "publication matched status");
  return st.current_count;
}

template <class Msg>
bool Writer<Msg>::waitForReaders(std::size_t n, std::chrono::nanoseconds timeout) const {
  return pollUntil([&] { return matchedReaders() >= n; }, timeout);
}

// --- Reader ----------------------------------------------------------------------------------

template <class Msg>
struct Reader<Msg>::Impl {
  static constexpr std::size_t kBatch = 256;
  std::vector<typename Traits<Msg>::Idl> samples = std::vector<typename Traits<Msg>::Idl>(kBatch);
  std::vector<void*> ptrs = std::vector<void*>(kBatch);
  std::vector<dds_sample_info_t> infos = std::vector<dds_sample_info_t>(kBatch);
  std::function<void()> on_data;  ///< the DATA_AVAILABLE listener's target (onDataAvailable)
  std::string topic;
  InstanceGate gate;  ///< the topic filter's argument: lives until the reader is gone
  explicit Impl(std::size_t max_instances) : gate(max_instances) {
    for (std::size_t i = 0; i < kBatch; ++i) ptrs[i] = &samples[i];
  }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl() {  // the strings and sequences Cyclone allocated in the samples (none in most types)
    for (auto& s : samples) dds_sample_free(&s, Traits<Msg>::descriptor(), DDS_FREE_CONTENTS);
  }
};

template <class Msg>
Reader<Msg>::Reader(Participant& participant, const EndpointOptions& options)
    : impl_(std::make_unique<Impl>(options.max_instances)) {
  impl_->topic = topicName<Msg>(options);
  topic_ = createTopic<Msg>(participant, impl_->topic);
  impl_->gate.installOn(topic_.get());  // a topic entity of this reader's own
  Qos qos;
  applyQos(Traits<Msg>::qos, options, false, qos.q);
  const std::string what = "creating a reader of " + impl_->topic;
  reader_ =
      Entity(check(dds_create_reader(participant.handle(), topic_.get(), qos.q, nullptr), what.c_str()));
}

template <class Msg>
Reader<Msg>::Reader(Reader&&) noexcept = default;
template <class Msg>
Reader<Msg>& Reader<Msg>::operator=(Reader&& o) noexcept {
  if (this != &o) {
    waitset_.reset();
    reader_.reset();
    topic_ = std::move(o.topic_);
    reader_ = std::move(o.reader_);
    waitset_ = std::move(o.waitset_);
    impl_ = std::move(o.impl_);
  }
  return *this;
}
template <class Msg>
Reader<Msg>::~Reader() {
  waitset_.reset();
  reader_.reset();  // before its topic
}

template <class Msg>
std::size_t Reader<Msg>::take(std::vector<Msg>& out, std::size_t max) {
  Impl& im = *impl_;
  std::size_t got = 0;
  while (got < max) {
    const std::size_t want = std::min(max - got, Impl::kBatch);
    const dds_return_t n =
        check(dds_take(reader_.get(), im.ptrs.data(), im.infos.data(), want,
                       static_cast<uint32_t>(want)),
              "taking from ", im.topic.c_str());
    for (dds_return_t i = 0; i < n; ++i) {
      if (!im.infos[static_cast<std::size_t>(i)].valid_data) continue;
      Traits<Msg>::fromIdl(im.samples[static_cast<std::size_t>(i)], out.emplace_back());
      ++got;
    }
    if (static_cast<std::size_t>(n) < want) break;
  }
  if (im.gate.sweepMayBeDue()) im.gate.sweepIfDue([&](dds_instance_handle_t key) {
    // Reads nothing (no sample here is ever READ: all are taken); only asks whether the
    // reader still holds the instance.
    const dds_return_t rc = dds_read_instance_mask(reader_.get(), im.ptrs.data(), im.infos.data(), 1, 1, key,
                                                   DDS_READ_SAMPLE_STATE | DDS_ANY_VIEW_STATE | DDS_ANY_INSTANCE_STATE);
    return rc != DDS_RETCODE_PRECONDITION_NOT_MET;
  });
  return got;
}

template <class Msg>
std::uint64_t Reader<Msg>::refusedNewKeys() const noexcept {
  return impl_->gate.refused();
}

template <class Msg>
void Reader<Msg>::onDataAvailable(std::function<void()> f) {
  const bool on = static_cast<bool>(f);
  // Removing first: dds_set_listener returns once a callback in progress has ended, so
  // impl_->on_data is never replaced while it runs.
  check(dds_set_listener(reader_.get(), nullptr), "removing the data-available listener");
  impl_->on_data = std::move(f);
  if (!on) return;
  dds_listener_t* l = dds_create_listener(&impl_->on_data);
  if (l == nullptr) throw Error("dds_create_listener: out of memory", 0);
  dds_lset_data_available(l, [](dds_entity_t /*reader*/, void* arg) {
    (*static_cast<std::function<void()>*>(arg))();
  });
  const dds_return_t rc = dds_set_listener(reader_.get(), l);  // copies the listener
  dds_delete_listener(l);
  check(rc, ("setting the data-available listener of " + impl_->topic).c_str());
}

template <class Msg>
bool Reader<Msg>::wait(std::chrono::nanoseconds timeout) {
  if (!waitset_) {
    // Made on the first wait: a reader only taken in its listener does without, and without
    // the read condition that Cyclone would otherwise evaluate and signal on every sample.
    const std::string what = "waiting for " + impl_->topic;
    const dds_entity_t participant = check(dds_get_participant(reader_.get()), what.c_str());
    Entity ws(check(dds_create_waitset(participant), what.c_str()));
    // The read condition is the reader's child: deleted with it.
    const dds_entity_t cond = check(dds_create_readcondition(reader_.get(), DDS_ANY_STATE), what.c_str());
    check(dds_waitset_attach(ws.get(), cond, 0), what.c_str());
    waitset_ = std::move(ws);
  }
  const dds_return_t n =
      check(dds_waitset_wait(waitset_.get(), nullptr, 0, toDds(timeout)), "waiting for ", impl_->topic.c_str());
  return n > 0;
}

template <class Msg>
std::size_t Reader<Msg>::takeWait(std::vector<Msg>& out, std::chrono::nanoseconds timeout,
                                  std::size_t max) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (true) {
    const std::size_t n = take(out, max);
    if (n > 0) return n;
    const auto left = end - std::chrono::steady_clock::now();
    if (left <= std::chrono::nanoseconds::zero()) return 0;
    // Waits for anything, invalid samples (disposals) included; loop until real data or time.
    if (!wait(std::chrono::duration_cast<std::chrono::nanoseconds>(left))) return take(out, max);
  }
}

template <class Msg>
std::size_t Reader<Msg>::matchedWriters() const {
  dds_subscription_matched_status_t st{};
  check(dds_get_subscription_matched_status(reader_.get(), &st), "subscription matched status");
  return st.current_count;
}

template <class Msg>
bool Reader<Msg>::waitForWriters(std::size_t n, std::chrono::nanoseconds timeout) const {
  return pollUntil([&] { return matchedWriters() >= n; }, timeout);
}

}  // namespace imucal::transport
