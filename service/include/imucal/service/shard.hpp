#pragma once
/// Which sensors a service runs when a fleet is split over several (`imucal run --shard i/n` or
/// `--sensors GLOB`, docs/standby.md). The filter acts in Service::update before any estimator:
/// a sample of another shard's sensor is ignored and counted (ServiceDrops::other_shard), makes
/// no estimator state and does not count towards max_sensors.
///
/// --shard i/n: the sensor with id S belongs to shard fnv1a64(S) mod n, where fnv1a64 is the
/// 64-bit FNV-1a hash of the id's bytes (offset basis 0xcbf29ce484222325, prime 0x100000001b3,
/// each byte XORed in, then multiplied, modulo 2^64). Any tool can compute it; e.g. in Python:
///   h = 0xcbf29ce484222325
///   for b in sensor_id.encode(): h = ((h ^ b) * 0x100000001b3) % 2**64
///   shard = h % n
/// --sensors GLOB[,GLOB...]: the ids that match one of the fnmatch(3) patterns (no flags: '*',
/// '?', '[...]'; '/' is an ordinary character).
#include <imucal/estimator/result.hpp>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace imucal::service {

/// 64-bit FNV-1a of the bytes.
[[nodiscard]] constexpr std::uint64_t fnv1a64(std::string_view bytes) noexcept {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const char c : bytes) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ULL;
  }
  return h;
}

class ShardFilter {
 public:
  /// Every sensor.
  ShardFilter() = default;
  /// "i/n" with 0 <= i < n, n in 1..65536; the error says what is wrong.
  [[nodiscard]] static Result<ShardFilter, std::string> parseShard(std::string_view text);
  /// "GLOB[,GLOB...]": fnmatch(3) patterns, none empty; the error says what is wrong.
  [[nodiscard]] static Result<ShardFilter, std::string> parseGlobs(std::string_view text);

  [[nodiscard]] bool owns(std::string_view sensor_id) const;
  /// "" (every sensor), "1/2", or "glob:imu*,left-*": what Status.shard says (cut to 31 bytes there).
  [[nodiscard]] std::string describe() const;
  [[nodiscard]] bool all() const { return count_ == 0 && globs_.empty(); }

 private:
  std::uint64_t index_ = 0, count_ = 0;  ///< count_ 0: no hash shard
  std::vector<std::string> globs_;
  std::string text_;
};

}  // namespace imucal::service
