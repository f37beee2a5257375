#pragma once
/// The C++ side of the topics of idl/imucal.idl, in the estimator's vocabulary and units
/// (calibration.hpp: Calibration, Quality, CorrectedSample). The IDL structs themselves stay
/// inside transport/ (src/), which converts between the two.
#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/online_ellipsoid.hpp>
#include <imucal/estimator/types.hpp>
#include <imucal/service/text.hpp>  // checkSensorId

#include <cstdint>
#include <string>
#include <vector>

namespace imucal::transport {

/// sensor_id: 1..63 bytes (the IDL's string<63>); a writer refuses others with an Error.
inline constexpr std::size_t kMaxSensorIdLength = service::kMaxSensorIdBytes;
/// Why `id` cannot be a sensor_id, or empty when it can (service::checkSensorId: 1..63 bytes of
/// UTF-8 without control characters; what a writer checks, and a command-line option before
/// anything runs).
inline std::string sensorIdProblem(const std::string& id) { return service::checkSensorId(id).value_or(""); }
/// Status::reason is truncated to this many bytes.
inline constexpr std::size_t kMaxReasonLength = 255;
/// Status::restart_cause is truncated to this many bytes (the IDL's string<15>).
inline constexpr std::size_t kMaxCauseLength = 15;
/// Status::shard is truncated to this many bytes (the IDL's string<31>).
inline constexpr std::size_t kMaxShardLength = 31;
/// Status::writer is truncated to this many bytes (the IDL's string<63>).
inline constexpr std::size_t kMaxWriterLength = 63;

inline constexpr const char* kRawTopic = "imucal/raw";
inline constexpr const char* kParamsTopic = "imucal/params";
inline constexpr const char* kStatusTopic = "imucal/status";
inline constexpr const char* kCorrectedTopic = "imucal/corrected";
inline constexpr const char* kCorrectedBatchTopic = "imucal/corrected_batch";
/// At most this many samples in one imucal/corrected_batch message (the IDL's CORRECTED_BATCH_MAX).
inline constexpr std::size_t kCorrectedBatchMax = 256;
inline constexpr const char* kRawBatchTopic = "imucal/raw_batch";
/// At most this many samples in one imucal/raw_batch message (the IDL's RAW_BATCH_MAX).
inline constexpr std::size_t kRawBatchMax = 256;
/// The KEEP_LAST depth of an imucal/raw_batch reader, per group: 2560 batches, 2.56 s of a
/// 1000-sensor, 100 Hz gateway that writes one batch a millisecond (at most 2560 × 256 samples,
/// ~68 MB, held only while the service is behind).
inline constexpr int kRawBatchReaderDepth = 2560;
/// The group of a CorrectedBatchMessage or RawBatchMessage unless told otherwise.
inline constexpr const char* kDefaultBatchGroup = "all";

/// imucal/raw: one sample of one sensor (Sample::present says which channels are real).
struct RawMessage {
  std::string sensor_id;
  Sample sample;  ///< t_ns is the stamp [ns]
  /// Every field exactly equal.
  friend bool operator==(const RawMessage& a, const RawMessage& b) {
    return a.sensor_id == b.sensor_id && a.sample.t_ns == b.sample.t_ns &&
           a.sample.accel_g == b.sample.accel_g && a.sample.gyro_dps == b.sample.gyro_dps &&
           a.sample.mag_uT == b.sample.mag_uT && a.sample.temp_c == b.sample.temp_c &&
           a.sample.present == b.sample.present;
  }
};

/// imucal/params: the accepted calibration of (sensor_id, kind).
struct ParamsMessage {
  std::string sensor_id;
  Sensor kind = Sensor::accel;
  Calibration cal;
  Quality quality;
  std::uint32_t version = 0;  ///< increases with every accepted change of this key
  std::int64_t stamp_ns = 0;  ///< sample time of the acceptance [ns]
  friend bool operator==(const ParamsMessage&, const ParamsMessage&) = default;
};

/// imucal/status: progress of (sensor_id, kind), about once a second.
struct StatusMessage {
  std::string sensor_id;
  Sensor kind = Sensor::accel;
  std::int64_t stamp_ns = 0;
  OnlineState state = OnlineState::collecting;
  std::string reason;
  Quality quality;
  Calibration estimate;  ///< the current, not necessarily accepted, estimate
  std::uint32_t accepted_version = 0;  ///< version of the accepted params (0: none yet)
  std::string writer;  ///< the imucal that publishes it (kVersionText); cut to kMaxWriterLength
  std::uint32_t restarts = 0;         ///< restarts of this key's estimator so far (accel, mag)
  std::int64_t restart_stamp_ns = 0;  ///< sample time of the latest restart [ns] (0: none)
  std::string restart_cause;   ///< name(RestartCause) of the latest restart ("": none); cut to kMaxCauseLength
  std::string restart_reason;  ///< its reason in words ("": none); cut to kMaxReasonLength
  /// The shard that runs the sensor (`imucal run --shard 1/2` → "1/2", --sensors → "glob:imu*";
  /// "": every sensor); cut to kMaxShardLength (docs/standby.md).
  std::string shard{};
  friend bool operator==(const StatusMessage&, const StatusMessage&) = default;
};

/// imucal/corrected: the corrected vectors of one sample (imucal::correct()).
struct CorrectedMessage {
  std::string sensor_id;
  CorrectedSample sample;  ///< t_ns is the raw sample's stamp [ns]
  friend bool operator==(const CorrectedMessage&, const CorrectedMessage&) = default;
};

/// imucal/raw_batch (since issue 21): raw samples of several sensors in one message, in order;
/// group (1..63 bytes, the key) names the source. A writer refuses more than kRawBatchMax samples.
struct RawBatchMessage {
  std::string group = kDefaultBatchGroup;
  std::vector<RawMessage> samples;
  friend bool operator==(const RawBatchMessage&, const RawBatchMessage&) = default;
};

/// imucal/corrected_batch (since issue 21): the corrected samples of several sensors in one
/// message, in the order they were corrected. group (1..63 bytes, the key) names the publisher's
/// set of sensors: "all" by default; publishers of disjoint sets use groups of their own.
/// A writer refuses more than kCorrectedBatchMax samples (Error).
struct CorrectedBatchMessage {
  std::string group = kDefaultBatchGroup;
  std::vector<CorrectedMessage> samples;
  friend bool operator==(const CorrectedBatchMessage&, const CorrectedBatchMessage&) = default;
};

}  // namespace imucal::transport
