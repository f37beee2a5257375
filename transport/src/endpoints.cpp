// Writers and readers: per message type, the IDL struct, its topic and QoS, and the
// conversions (Traits<Msg>); the generic code is in Writer<Msg> / Reader<Msg>.
#include <imucal/transport/endpoints.hpp>

#include <algorithm>
#include <cstring>
#include <functional>
#include <thread>

#include "check.hpp"
#include "imucal.h"

namespace imucal::transport {

using detail::check;

namespace {

// --- field conversions -----------------------------------------------------------------------

void putId(const std::string& id, char (&dst)[kMaxSensorIdLength + 1]) {
  if (std::string why = sensorIdProblem(id); !why.empty()) throw Error(why, 0);
  std::memcpy(dst, id.data(), id.size());
  dst[id.size()] = '\0';
}
template <std::size_t N>
void getString(const char (&src)[N], std::string& dst) {
  dst.assign(src, strnlen(src, N));
}
/// src cut to the N − 1 bytes of dst, at a UTF-8 sequence boundary (no half character).
template <std::size_t N>
void putString(const std::string& src, char (&dst)[N]) {
  std::size_t n = std::min(src.size(), N - 1);
  if (n < src.size()) {
    while (n > 0 && (static_cast<unsigned char>(src[n]) & 0xC0) == 0x80) --n;  // src[n] continues a sequence
  }
  std::memcpy(dst, src.data(), n);
  dst[n] = '\0';
}
void putVec(const Vec3& v, double (&dst)[3]) {
  dst[0] = v.x();
  dst[1] = v.y();
  dst[2] = v.z();
}
void getVec(const double (&src)[3], Vec3& v) { v = Vec3(src[0], src[1], src[2]); }
void putMat(const Mat3& m, double (&dst)[9]) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) dst[3 * r + c] = m(r, c);
}
void getMat(const double (&src)[9], Mat3& m) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = src[3 * r + c];
}

imucal_msg_SensorKind toIdl(Sensor s) {
  switch (s) {
    case Sensor::accel: return imucal_msg_SENSOR_ACCEL;
    case Sensor::gyro: return imucal_msg_SENSOR_GYRO;
    case Sensor::mag: return imucal_msg_SENSOR_MAG;
  }
  return imucal_msg_SENSOR_ACCEL;
}
Sensor fromIdl(imucal_msg_SensorKind k) {
  switch (k) {
    case imucal_msg_SENSOR_GYRO: return Sensor::gyro;
    case imucal_msg_SENSOR_MAG: return Sensor::mag;
    default: return Sensor::accel;
  }
}
imucal_msg_CalState toIdl(OnlineState s) {
  switch (s) {
    case OnlineState::collecting: return imucal_msg_STATE_COLLECTING;
    case OnlineState::converging: return imucal_msg_STATE_CONVERGING;
    case OnlineState::calibrated: return imucal_msg_STATE_CALIBRATED;
  }
  return imucal_msg_STATE_COLLECTING;
}
OnlineState fromIdl(imucal_msg_CalState s) {
  switch (s) {
    case imucal_msg_STATE_CONVERGING: return OnlineState::converging;
    case imucal_msg_STATE_CALIBRATED: return OnlineState::calibrated;
    default: return OnlineState::collecting;
  }
}

void toIdl(const Calibration& c, imucal_msg_Calibration& d) {
  putMat(c.A, d.A);
  putVec(c.b, d.b);
  d.radius = c.radius;
  putMat(c.A_std, d.A_std);
  putVec(c.b_std, d.b_std);
  putVec(c.gyro_bias_dps, d.gyro_bias_dps);
  putVec(c.gyro_scale, d.gyro_scale);
  putVec(c.gyro_bias_std_dps, d.gyro_bias_std_dps);
  putVec(c.gyro_scale_std, d.gyro_scale_std);
  d.gyro_temp_ref_c = c.gyro_temp_ref_c;
  putVec(c.gyro_temp_slope_dps_per_c, d.gyro_temp_slope_dps_per_c);
  putVec(c.gyro_temp_slope_std_dps_per_c, d.gyro_temp_slope_std_dps_per_c);
}
void fromIdl(const imucal_msg_Calibration& d, Calibration& c) {
  getMat(d.A, c.A);
  getVec(d.b, c.b);
  c.radius = d.radius;
  getMat(d.A_std, c.A_std);
  getVec(d.b_std, c.b_std);
  getVec(d.gyro_bias_dps, c.gyro_bias_dps);
  getVec(d.gyro_scale, c.gyro_scale);
  getVec(d.gyro_bias_std_dps, c.gyro_bias_std_dps);
  getVec(d.gyro_scale_std, c.gyro_scale_std);
  c.gyro_temp_ref_c = d.gyro_temp_ref_c;
  getVec(d.gyro_temp_slope_dps_per_c, c.gyro_temp_slope_dps_per_c);
  getVec(d.gyro_temp_slope_std_dps_per_c, c.gyro_temp_slope_std_dps_per_c);
}
void toIdl(const Quality& q, imucal_msg_Quality& d) {
  d.coverage = q.coverage;
  d.residual = q.residual;
  d.samples = q.samples;
}
void fromIdl(const imucal_msg_Quality& d, Quality& q) {
  q.coverage = d.coverage;
  q.residual = d.residual;
  q.samples = d.samples;
}

// --- per-topic traits ------------------------------------------------------------------------

struct QosDefaults {
  bool reliable = true;
  bool transient_local = false;
  int writer_depth = 1;
  int reader_depth = 1;
};

template <class Msg>
struct Traits;

template <>
struct Traits<RawMessage> {
  using Idl = imucal_msg_Raw;
  static const dds_topic_descriptor_t* descriptor() { return &imucal_msg_Raw_desc; }
  static constexpr const char* topic = kRawTopic;
  static constexpr QosDefaults qos{true, false, 64, 256};
  static void toIdl(const RawMessage& m, Idl& d) {
    putId(m.sensor_id, d.sensor_id);
    d.stamp_ns = m.sample.t_ns;
    putVec(m.sample.accel_g, d.accel);
    putVec(m.sample.gyro_dps, d.gyro);
    putVec(m.sample.mag_uT, d.mag);
    d.temperature = m.sample.temp_c;
    d.present = m.sample.present;
  }
  static void fromIdl(const Idl& d, RawMessage& m) {
    getString(d.sensor_id, m.sensor_id);
    m.sample.t_ns = d.stamp_ns;
    getVec(d.accel, m.sample.accel_g);
    getVec(d.gyro, m.sample.gyro_dps);
    getVec(d.mag, m.sample.mag_uT);
    m.sample.temp_c = d.temperature;
    m.sample.present = d.present;
  }
};

template <>
struct Traits<ParamsMessage> {
  using Idl = imucal_msg_Params;
  static const dds_topic_descriptor_t* descriptor() { return &imucal_msg_Params_desc; }
  static constexpr const char* topic = kParamsTopic;
  static constexpr QosDefaults qos{true, true, 1, 1};
  static void toIdl(const ParamsMessage& m, Idl& d) {
    putId(m.sensor_id, d.sensor_id);
    d.kind = transport::toIdl(m.kind);
    transport::toIdl(m.cal, d.cal);
    transport::toIdl(m.quality, d.quality);
    d.version = m.version;
    d.stamp_ns = m.stamp_ns;
  }
  static void fromIdl(const Idl& d, ParamsMessage& m) {
    getString(d.sensor_id, m.sensor_id);
    m.kind = transport::fromIdl(d.kind);
    transport::fromIdl(d.cal, m.cal);
    transport::fromIdl(d.quality, m.quality);
    m.version = d.version;
    m.stamp_ns = d.stamp_ns;
  }
};

template <>
struct Traits<StatusMessage> {
  using Idl = imucal_msg_Status;
  static const dds_topic_descriptor_t* descriptor() { return &imucal_msg_Status_desc; }
  static constexpr const char* topic = kStatusTopic;
  static constexpr QosDefaults qos{true, true, 1, 1};
  static void toIdl(const StatusMessage& m, Idl& d) {
    putId(m.sensor_id, d.sensor_id);
    d.kind = transport::toIdl(m.kind);
    d.stamp_ns = m.stamp_ns;
    d.state = transport::toIdl(m.state);
    const std::size_t n = std::min(m.reason.size(), kMaxReasonLength);
    std::memcpy(d.reason, m.reason.data(), n);
    d.reason[n] = '\0';
    transport::toIdl(m.quality, d.quality);
    transport::toIdl(m.estimate, d.estimate);
    d.accepted_version = m.accepted_version;
    const std::size_t w = std::min(m.writer.size(), kMaxWriterLength);
    std::memcpy(d.writer, m.writer.data(), w);
    d.writer[w] = '\0';
    d.restarts = m.restarts;
    d.restart_stamp_ns = m.restart_stamp_ns;
    putString(m.restart_cause, d.restart_cause);
    putString(m.restart_reason, d.restart_reason);
  }
  static void fromIdl(const Idl& d, StatusMessage& m) {
    getString(d.sensor_id, m.sensor_id);
    m.kind = transport::fromIdl(d.kind);
    m.stamp_ns = d.stamp_ns;
    m.state = transport::fromIdl(d.state);
    getString(d.reason, m.reason);
    transport::fromIdl(d.quality, m.quality);
    transport::fromIdl(d.estimate, m.estimate);
    m.accepted_version = d.accepted_version;
    getString(d.writer, m.writer);
    m.restarts = d.restarts;
    m.restart_stamp_ns = d.restart_stamp_ns;
    getString(d.restart_cause, m.restart_cause);
    getString(d.restart_reason, m.restart_reason);
  }
};

template <>
struct Traits<CorrectedMessage> {
  using Idl = imucal_msg_Corrected;
  static const dds_topic_descriptor_t* descriptor() { return &imucal_msg_Corrected_desc; }
  static constexpr const char* topic = kCorrectedTopic;
  static constexpr QosDefaults qos{false, false, 8, 64};
  static void toIdl(const CorrectedMessage& m, Idl& d) {
    const CorrectedSample& c = m.sample;
    putId(m.sensor_id, d.sensor_id);
    d.stamp_ns = c.t_ns;
    putVec(c.accel_g, d.accel_g);
    putVec(c.accel_unit, d.accel_unit);
    putVec(c.gyro_rad_s, d.gyro_rad_s);
    putVec(c.mag_uT, d.mag_uT);
    putVec(c.mag_unit, d.mag_unit);
    d.present = c.present;
    d.accel_accepted = c.accepted[index(Sensor::accel)];
    d.gyro_accepted = c.accepted[index(Sensor::gyro)];
    d.mag_accepted = c.accepted[index(Sensor::mag)];
  }
  static void fromIdl(const Idl& d, CorrectedMessage& m) {
    CorrectedSample& c = m.sample;
    getString(d.sensor_id, m.sensor_id);
    c.t_ns = d.stamp_ns;
    getVec(d.accel_g, c.accel_g);
    getVec(d.accel_unit, c.accel_unit);
    getVec(d.gyro_rad_s, c.gyro_rad_s);
    getVec(d.mag_uT, c.mag_uT);
    getVec(d.mag_unit, c.mag_unit);
    c.present = d.present;
    c.accepted[index(Sensor::accel)] = d.accel_accepted;
    c.accepted[index(Sensor::gyro)] = d.gyro_accepted;
    c.accepted[index(Sensor::mag)] = d.mag_accepted;
  }
};

// --- QoS and helpers -------------------------------------------------------------------------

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

void applyQos(const QosDefaults& d, const EndpointOptions& o, bool writer, dds_qos_t* q) {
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
}

template <class Msg>
Entity createTopic(Participant& p) {
  return Entity(check(dds_create_topic(p.handle(), Traits<Msg>::descriptor(), Traits<Msg>::topic,
                                       nullptr, nullptr),
                      (std::string("creating topic ") + Traits<Msg>::topic).c_str()));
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

dds_duration_t toDds(std::chrono::nanoseconds t) {
  if (t.count() < 0) return 0;
  return static_cast<dds_duration_t>(t.count());
}

}  // namespace

// --- Writer ----------------------------------------------------------------------------------

template <class Msg>
struct Writer<Msg>::Impl {
  typename Traits<Msg>::Idl sample{};
};

template <class Msg>
Writer<Msg>::Writer(Participant& participant, const EndpointOptions& options)
    : topic_(createTopic<Msg>(participant)), impl_(std::make_unique<Impl>()) {
  Qos qos;
  applyQos(Traits<Msg>::qos, options, true, qos.q);
  writer_ = Entity(check(dds_create_writer(participant.handle(), topic_.get(), qos.q, nullptr),
                         (std::string("creating a writer of ") + Traits<Msg>::topic).c_str()));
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
  check(dds_write(writer_.get(), &impl_->sample), "writing ", Traits<Msg>::topic);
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
  Impl() {
    for (std::size_t i = 0; i < kBatch; ++i) ptrs[i] = &samples[i];
  }
};

template <class Msg>
Reader<Msg>::Reader(Participant& participant, const EndpointOptions& options)
    : topic_(createTopic<Msg>(participant)), impl_(std::make_unique<Impl>()) {
  Qos qos;
  applyQos(Traits<Msg>::qos, options, false, qos.q);
  const std::string what = std::string("creating a reader of ") + Traits<Msg>::topic;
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
              "taking from ", Traits<Msg>::topic);
    for (dds_return_t i = 0; i < n; ++i) {
      if (!im.infos[static_cast<std::size_t>(i)].valid_data) continue;
      Traits<Msg>::fromIdl(im.samples[static_cast<std::size_t>(i)], out.emplace_back());
      ++got;
    }
    if (static_cast<std::size_t>(n) < want) break;
  }
  return got;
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
  check(rc, (std::string("setting the data-available listener of ") + Traits<Msg>::topic).c_str());
}

template <class Msg>
bool Reader<Msg>::wait(std::chrono::nanoseconds timeout) {
  if (!waitset_) {
    // Made on the first wait: a reader only taken in its listener does without, and without
    // the read condition that Cyclone would otherwise evaluate and signal on every sample.
    const std::string what = std::string("waiting for ") + Traits<Msg>::topic;
    const dds_entity_t participant = check(dds_get_participant(reader_.get()), what.c_str());
    Entity ws(check(dds_create_waitset(participant), what.c_str()));
    // The read condition is the reader's child: deleted with it.
    const dds_entity_t cond = check(dds_create_readcondition(reader_.get(), DDS_ANY_STATE), what.c_str());
    check(dds_waitset_attach(ws.get(), cond, 0), what.c_str());
    waitset_ = std::move(ws);
  }
  const dds_return_t n =
      check(dds_waitset_wait(waitset_.get(), nullptr, 0, toDds(timeout)), "waiting for ", Traits<Msg>::topic);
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

template class Writer<RawMessage>;
template class Writer<ParamsMessage>;
template class Writer<StatusMessage>;
template class Writer<CorrectedMessage>;
template class Reader<RawMessage>;
template class Reader<ParamsMessage>;
template class Reader<StatusMessage>;
template class Reader<CorrectedMessage>;

}  // namespace imucal::transport
