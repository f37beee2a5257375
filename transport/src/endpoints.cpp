// The endpoints of the imucal topics (idl/imucal.idl): per message type, the IDL struct, its
// topic and QoS, and the conversions (Traits<Msg>); the generic code is in endpoint_impl.hpp.
#include <imucal/transport/endpoints.hpp>

#include <algorithm>
#include <cstddef>
#include <cstring>

#include "endpoint_impl.hpp"
#include "imucal.h"

namespace imucal::transport {

using detail::getMat;
using detail::getVec;
using detail::putMat;
using detail::putVec;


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

}  // namespace

namespace detail {

// --- per-topic traits ------------------------------------------------------------------------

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
  static constexpr QosDefaults qos{true, true, 1, 1, false, true};  // EXCLUSIVE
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
  static constexpr QosDefaults qos{true, true, 1, 1, false, true};  // EXCLUSIVE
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
    putString(m.shard, d.shard);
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
    getString(d.shard, m.shard);
  }
};

template <>
struct Traits<CorrectedMessage> {
  using Idl = imucal_msg_Corrected;
  static const dds_topic_descriptor_t* descriptor() { return &imucal_msg_Corrected_desc; }
  static constexpr const char* topic = kCorrectedTopic;
  static constexpr QosDefaults qos{false, false, 8, 64, false, true};  // EXCLUSIVE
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

/// imucal/corrected_batch: the entries converted as Traits<CorrectedMessage> converts a sample;
/// the writer's IDL sample keeps a buffer of kCorrectedBatchMax entries, allocated at the first
/// write and reused (no allocation per write here).
template <>
struct Traits<CorrectedBatchMessage> {
  using Idl = imucal_msg_CorrectedBatch;
  static const dds_topic_descriptor_t* descriptor() { return &imucal_msg_CorrectedBatch_desc; }
  static constexpr const char* topic = kCorrectedBatchTopic;
  static constexpr QosDefaults qos = Traits<CorrectedMessage>::qos;  // whatever corrected's is
  static_assert(kCorrectedBatchMax == imucal_msg_CORRECTED_BATCH_MAX);
  template <class Entry>
  static void toEntry(const CorrectedMessage& m, Entry& e) {
    imucal_msg_Corrected d;
    Traits<CorrectedMessage>::toIdl(m, d);
    static_assert(sizeof(e.sensor_id) == sizeof(d.sensor_id));
    std::memcpy(e.sensor_id, d.sensor_id, std::strlen(d.sensor_id) + 1);
    e.stamp_ns = d.stamp_ns;
    std::memcpy(e.accel_g, d.accel_g, sizeof e.accel_g);
    std::memcpy(e.accel_unit, d.accel_unit, sizeof e.accel_unit);
    std::memcpy(e.gyro_rad_s, d.gyro_rad_s, sizeof e.gyro_rad_s);
    std::memcpy(e.mag_uT, d.mag_uT, sizeof e.mag_uT);
    std::memcpy(e.mag_unit, d.mag_unit, sizeof e.mag_unit);
    e.present = d.present;
    e.accel_accepted = d.accel_accepted;
    e.gyro_accepted = d.gyro_accepted;
    e.mag_accepted = d.mag_accepted;
  }
  template <class Entry>
  static void fromEntry(const Entry& e, CorrectedMessage& m) {
    imucal_msg_Corrected d;
    std::memcpy(d.sensor_id, e.sensor_id, sizeof d.sensor_id);
    d.stamp_ns = e.stamp_ns;
    std::memcpy(d.accel_g, e.accel_g, sizeof d.accel_g);
    std::memcpy(d.accel_unit, e.accel_unit, sizeof d.accel_unit);
    std::memcpy(d.gyro_rad_s, e.gyro_rad_s, sizeof d.gyro_rad_s);
    std::memcpy(d.mag_uT, e.mag_uT, sizeof d.mag_uT);
    std::memcpy(d.mag_unit, e.mag_unit, sizeof d.mag_unit);
    d.present = e.present;
    d.accel_accepted = e.accel_accepted;
    d.gyro_accepted = e.gyro_accepted;
    d.mag_accepted = e.mag_accepted;
    Traits<CorrectedMessage>::fromIdl(d, m);
  }
  static void toIdl(const CorrectedBatchMessage& m, Idl& d) {
    if (m.samples.size() > kCorrectedBatchMax) {
      throw Error("a corrected batch of " + std::to_string(m.samples.size()) + " samples (at most " +
                      std::to_string(kCorrectedBatchMax) + ")",
                  0);
    }
    putId(m.group, d.group);
    if (d.samples._buffer == nullptr) {
      d.samples._buffer = static_cast<imucal_msg_CorrectedEntry*>(
          dds_alloc(kCorrectedBatchMax * sizeof(imucal_msg_CorrectedEntry)));
      if (d.samples._buffer == nullptr) throw Error("a corrected batch: out of memory", 0);
      d.samples._maximum = static_cast<uint32_t>(kCorrectedBatchMax);
      d.samples._release = false;  // freed by release(), not by Cyclone
    }
    for (std::size_t i = 0; i < m.samples.size(); ++i) toEntry(m.samples[i], d.samples._buffer[i]);
    d.samples._length = static_cast<uint32_t>(m.samples.size());
  }
  static void fromIdl(const Idl& d, CorrectedBatchMessage& m) {
    getString(d.group, m.group);
    m.samples.resize(d.samples._length);
    for (std::size_t i = 0; i < m.samples.size(); ++i) fromEntry(d.samples._buffer[i], m.samples[i]);
  }
  static void release(Idl& d) {
    dds_free(d.samples._buffer);
    d.samples._buffer = nullptr;
    d.samples._maximum = d.samples._length = 0;
  }
};

/// imucal/raw_batch: as the corrected batch. RawEntry has Raw's members in Raw's order (the IDL
/// says so), so the two C structs have one layout and an entry is a Raw, copied whole.
template <>
struct Traits<RawBatchMessage> {
  using Idl = imucal_msg_RawBatch;
  static const dds_topic_descriptor_t* descriptor() { return &imucal_msg_RawBatch_desc; }
  static constexpr const char* topic = kRawBatchTopic;
  // raw's reliability, but one key holds a whole gateway's stream (raw keeps 256 samples per
  // sensor: 2.56 s at 100 Hz): the reader keeps kRawBatchReaderDepth batches of a group, as
  // long a stall of the service as raw allows at 1000 sensors × 100 Hz in batches of 100.
  static constexpr QosDefaults qos{Traits<RawMessage>::qos.reliable, false, Traits<RawMessage>::qos.writer_depth,
                                   kRawBatchReaderDepth};
  static_assert(kRawBatchMax == imucal_msg_RAW_BATCH_MAX);
  static_assert(sizeof(imucal_msg_RawEntry) == sizeof(imucal_msg_Raw) &&
                offsetof(imucal_msg_RawEntry, present) == offsetof(imucal_msg_Raw, present) &&
                offsetof(imucal_msg_RawEntry, temperature) == offsetof(imucal_msg_Raw, temperature) &&
                offsetof(imucal_msg_RawEntry, stamp_ns) == offsetof(imucal_msg_Raw, stamp_ns));
  static void toIdl(const RawBatchMessage& m, Idl& d) {
    if (m.samples.size() > kRawBatchMax) {
      throw Error("a raw batch of " + std::to_string(m.samples.size()) + " samples (at most " +
                      std::to_string(kRawBatchMax) + ")",
                  0);
    }
    putId(m.group, d.group);
    if (d.samples._buffer == nullptr) {
      d.samples._buffer = static_cast<imucal_msg_RawEntry*>(dds_alloc(kRawBatchMax * sizeof(imucal_msg_RawEntry)));
      if (d.samples._buffer == nullptr) throw Error("a raw batch: out of memory", 0);
      d.samples._maximum = static_cast<uint32_t>(kRawBatchMax);
      d.samples._release = false;  // freed by release(), not by Cyclone
    }
    for (std::size_t i = 0; i < m.samples.size(); ++i) {
      imucal_msg_Raw r;
      Traits<RawMessage>::toIdl(m.samples[i], r);
      std::memcpy(&d.samples._buffer[i], &r, sizeof r);
    }
    d.samples._length = static_cast<uint32_t>(m.samples.size());
  }
  static void fromIdl(const Idl& d, RawBatchMessage& m) {
    getString(d.group, m.group);
    m.samples.resize(d.samples._length);
    for (std::size_t i = 0; i < m.samples.size(); ++i) {
      imucal_msg_Raw r;
      std::memcpy(&r, &d.samples._buffer[i], sizeof r);
      Traits<RawMessage>::fromIdl(r, m.samples[i]);
    }
  }
  static void release(Idl& d) {
    dds_free(d.samples._buffer);
    d.samples._buffer = nullptr;
    d.samples._maximum = d.samples._length = 0;
  }
};

}  // namespace detail

template class Writer<RawMessage>;
template class Writer<ParamsMessage>;
template class Writer<StatusMessage>;
template class Writer<CorrectedMessage>;
template class Writer<CorrectedBatchMessage>;
template class Writer<RawBatchMessage>;
template class Reader<RawMessage>;
template class Reader<ParamsMessage>;
template class Reader<StatusMessage>;
template class Reader<CorrectedMessage>;
template class Reader<CorrectedBatchMessage>;
template class Reader<RawBatchMessage>;

}  // namespace imucal::transport
