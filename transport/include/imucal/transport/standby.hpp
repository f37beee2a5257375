#pragma once
/// The hot standby on the service's and the subscriber's side (docs/standby.md).
///
/// Several `imucal run` on the same raw stream publish params, status and corrected with
/// OWNERSHIP EXCLUSIVE (endpoints.hpp), each with its own --strength; subscribers take every
/// key from the strongest live one. Versions never go back at a switch because of three rules:
///   - a service publishes params and status only while no live params writer of another
///     service is stronger (ParamsWatch sets DdsSink::setQuiet; corrected always, so that the
///     switch waits for nothing but the lease), so the services that are not the owner never
///     race the new owner with numbers of their own;
///   - it is told every version the owner publishes (its imucal/params reader is EXCLUSIVE too:
///     it takes the owner's only), and a new version of a key is max(own, seen) + 1
///     (Service::seenVersion);
///   - when it becomes the strongest live service (the owner died or left) it re-decides and
///     publishes every accepted calibration at such a version (Service::takeOver), so the
///     subscribers get the new owner's calibration at once, above the old owner's numbers.
/// A subscriber may also guard itself: VersionGuard drops (and counts) a params or status sample
/// whose version of its key is below the last one taken (`imucal echo` does).
#include <imucal/transport/endpoints.hpp>
#include <imucal/transport/service_bridge.hpp>

#include <imucal/service/service.hpp>

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace imucal::transport {

/// Reads imucal/params for a running service and gates its sink (call poll() from the thread
/// that runs the service: RunLoopOptions::on_poll).
class ParamsWatch {
 public:
  /// A params reader on the participant (throws Error); sink: the service's, of this strength;
  /// the reader holds at most max_keys (sensor_id, kind) keys (EndpointOptions::max_instances).
  ParamsWatch(Participant& participant, DdsSink& sink, std::int32_t strength,
              std::size_t max_keys = kDefaultMaxInstances);
  ~ParamsWatch();
  ParamsWatch(const ParamsWatch&) = delete;
  ParamsWatch& operator=(const ParamsWatch&) = delete;
  /// At most every `every` of host time: the versions that arrived → Service::seenVersion;
  /// whether a live params writer of another participant is stronger → DdsSink::setQuiet, and
  /// when none is any more → Service::takeOver.
  void poll(service::Service& svc, std::chrono::nanoseconds every = std::chrono::milliseconds(10));
  /// Times this service became the strongest after a stronger one was seen (take-overs).
  [[nodiscard]] std::uint64_t takeOvers() const { return take_overs_; }
  [[nodiscard]] bool quiet() const { return quiet_; }
  /// DDS errors while polling (counted; the service goes on).
  [[nodiscard]] std::uint64_t errors() const { return errors_; }

  /// Told when this service becomes a standby and when it takes over.
  std::function<void(const std::string&)> on_notice;

  struct Alive;  ///< the liveliness listener's map (standby.cpp)

 private:
  [[nodiscard]] bool strongerAlive(std::int32_t& stronger);
  ParamsReader reader_;
  DdsSink& sink_;
  std::int32_t strength_;
  std::unique_ptr<Alive> alive_;
  std::map<std::int64_t, std::int32_t> strengths_;  ///< of the matched writers (by instance handle)
  std::array<std::uint8_t, 16> own_participant_{};
  std::vector<ParamsMessage> batch_;
  std::chrono::steady_clock::time_point next_{};
  bool quiet_ = false;
  int again_ = 4;  ///< re-announcements done after the last take-over (4: all)
  std::chrono::steady_clock::time_point taken_at_{};
  std::uint64_t take_overs_ = 0;
  std::uint64_t errors_ = 0;
};

/// A subscriber's guard against a version that goes back, per (sensor_id, kind).
class VersionGuard {
 public:
  /// True (and remembered) when version is at or above the last one taken for the key; false
  /// (counted in dropped()) when it goes back.
  bool accept(std::string_view sensor_id, Sensor kind, std::uint64_t version);
  [[nodiscard]] std::uint64_t dropped() const { return dropped_; }

 private:
  std::unordered_map<std::string, std::array<std::uint64_t, 3>> last_;
  std::uint64_t dropped_ = 0;
};

}  // namespace imucal::transport
