#pragma once
// The service's state file (`imucal run --state FILE`): the accepted calibration of every sensor
// and the estimator state needed to resume, as versioned JSON with a checksum. A FILE named
// *.cbor holds the same document in CBOR, with an incremental journal (state_compact.hpp); the
// readers take either by its content, whatever the name.
//
//   {"format": "imucal.state/1", "writer": "imucal 0.2.0",
//    "settings": {"accel_radius": 1, "mag_radius": 1, "forgetting_time_s": 0, ...},
//    "sensors": [{"id": "imu0", "channels": 31, "samples": 12345,
//                 "accepted": {"accel": {...}, "gyro": {...}, "mag": {...}},
//                 "estimator": {"accel": {...}, "mag": {...}, "gyro": {...}, "gyro_start_sample": N}}],
//    "checksum": "fnv1a64:0123456789abcdef"}
//
// The checksum is FNV-1a (64 bit) of the compact dump of the document without "checksum"
// (nlohmann's dump is deterministic: sorted keys, shortest round-trip doubles).
//
// Reading never crashes and never loads what it would not write: the file is at most
// kMaxStateFileBytes (256 MiB) and nested at most kMaxJsonDepth (64) levels, a number beyond
// double range (`1e999`) is refused (json_guard.hpp), then the format, the checksum and every field
// (type, range, finiteness: no NaN is ever loaded) are checked; the first problem is reported with
// the file and the field's path.
//
// Writing refuses what the reader would refuse (a non-finite number, which JSON would write as
// null, an empty id or one that is not UTF-8), naming the sensor and the field, e.g.
// `sensors[3] "imu7".estimator.accel.moments[25]: inf`, and then leaves the file as it was: a
// saved file always loads. It is atomic: a temporary file of its own in the same folder
// (FILE.tmp.XXXXXX, mkstemp), fsync, rename over FILE, fsync of the folder, so FILE is always
// either the old or the new complete document, even after kill -9 or a power cut; the temporary
// file is removed on every failure.
//
// One process per state file: StateLock holds an exclusive flock(2) on FILE.lock (not on FILE,
// which every save replaces by a new file) for the life of `imucal run`; a second run on the same
// file is refused at start with the holder's pid, which the lock file holds. The lock is the
// kernel's: it goes with the process, however it ends (kill -9 too), so there is never a stale
// lock; FILE.lock itself stays beside FILE (removing it would let two processes lock two
// different files of that name). flock is local to one host (not across NFS clients).
#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/gyro_filter.hpp>
#include <imucal/estimator/online_ellipsoid.hpp>
#include <imucal/estimator/online_pipeline.hpp>
#include <imucal/estimator/result.hpp>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace imucal::service {

/// The accepted calibration of one sensor: what applications use.
struct Accepted {
  bool valid = false;          ///< something has been accepted
  std::uint64_t version = 0;   ///< bumped at every meaningful change (0: never accepted)
  bool current = false;        ///< the estimator still agrees (it is calibrated)
  CalibrationEstimate est;
};

struct SensorState {
  std::string id;
  std::uint8_t channels = 0;         ///< Channel bits the sensor has had so far (its estimators)
  std::int64_t samples = 0;          ///< samples seen by the pipeline
  std::array<Accepted, 3> accepted;  ///< by Sensor (index())
  std::optional<OnlineEllipsoidState> accel, mag;
  std::optional<GyroFilterState> gyro;
  std::optional<GyroTemperatureState> gyro_temp;  ///< absent in files before issue 18
  std::int64_t gyro_start_sample = -1;
};

struct ServiceState {
  /// The imucal that wrote the file (its kVersionText, e.g. "imucal 0.2.0 (git 1a2b3c4)"); empty
  /// for files of imucal 0.1. Informational: encodeState() always writes the running version.
  std::string writer;
  OnlineSettings settings;           ///< the pipeline settings the state was made with
  std::vector<SensorState> sensors;
};

/// An incremental snapshot (Service::saveChanged): the ids of every sensor a full snapshot would
/// hold, in its order, and the states of those among them that changed since the last snapshot.
struct StateDelta {
  std::string writer;
  OnlineSettings settings;
  std::vector<std::string> ids;
  std::vector<SensorState> changed;  ///< each of them is in ids
};

inline constexpr const char* kStateFormat = "imucal.state/1";
inline constexpr std::size_t kMaxWriterLength = 200;  ///< of ServiceState::writer [bytes]

/// The JSON text of a state (with its checksum), newline-terminated; or why it cannot be written
/// (a number that is not finite, an id that is empty or not UTF-8: the sensor and the field).
[[nodiscard]] Result<std::string, std::string> encodeState(const ServiceState& state);
/// Parses and checks a state document; the error names `where` (the file) and the field.
[[nodiscard]] Result<ServiceState, std::string> decodeState(const std::string& text,
                                                           const std::string& where);

/// Loads FILE: nullopt when it does not exist, the state when it is valid, else an error saying
/// what is wrong (the file is never modified).
[[nodiscard]] Result<std::optional<ServiceState>, std::string> loadStateFile(const std::string& path);
/// The same; what the user should know about a state that loads (a compact state's journal whose
/// last save was cut short, a stale journal: state_compact.hpp) is added to notes.
[[nodiscard]] Result<std::optional<ServiceState>, std::string> loadStateFile(const std::string& path,
                                                                             std::vector<std::string>* notes);
/// Whether saveStateFile can write FILE: its folder exists and is writable and FILE is not a
/// folder; else why not. Checked at start, so that a service is not stopped hours later.
[[nodiscard]] std::optional<std::string> checkStateWritable(const std::string& path);
/// Writes FILE atomically (FILE.tmp.XXXXXX, fsync, rename, fsync of the folder); the error says
/// why, and FILE is then as it was and no temporary file is left. A FILE named *.cbor is written
/// compact (state_compact.hpp: a new base, its journal removed); any other name as JSON.
[[nodiscard]] std::optional<std::string> saveStateFile(const std::string& path, const ServiceState& state);

/// The exclusive lock of one state file (FILE.lock, flock), held while the object lives.
class StateLock {
 public:
  /// Locks FILE (creating FILE.lock and writing this process's pid into it), or says why not:
  /// another process holds it (its pid), or the folder cannot be written.
  [[nodiscard]] static Result<StateLock, std::string> acquire(const std::string& state_path);
  StateLock(StateLock&& other) noexcept;
  StateLock& operator=(StateLock&& other) noexcept;
  StateLock(const StateLock&) = delete;
  StateLock& operator=(const StateLock&) = delete;
  ~StateLock();  ///< releases the lock
  [[nodiscard]] const std::string& lockPath() const { return lock_path_; }

 private:
  StateLock(int fd, std::string lock_path);
  int fd_ = -1;
  std::string lock_path_;
};

}  // namespace imucal::service
