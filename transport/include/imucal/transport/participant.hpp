#pragma once
/// RAII over the Cyclone DDS C API: move-only entity handles, and the participant of a domain
/// created with the project's configuration.
///
/// Configuration: every Participant creates (or joins, within this process) its domain with
/// dds_create_domain(domain_id, config) before the participant exists. The default config is
/// CYCLONEDDS_URI when set and non-empty (a real deployment's own Cyclone configuration; the
/// socket receive-buffer request is kept unless it sets its own), else the project's loopback
/// config (config/cyclonedds-loopback.xml, embedded at build time: lo only, no multicast, peer
/// 127.0.0.1); then the process's DDS Security section when it has one (security.hpp). So
/// nothing this project runs leaves loopback unless the user says so.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace imucal::transport {

namespace detail {
struct DomainRef;  // one DDS domain of this process (participant.cpp)
}

/// A DDS entity handle (dds_entity_t) deleted with dds_delete when the owner goes. Move-only.
/// Deleting an entity deletes its children (a participant its topics, readers, writers,
/// waitsets); a handle whose parent is already gone is released silently.
class Entity {
 public:
  Entity() = default;
  explicit Entity(std::int32_t handle) : handle_(handle) {}
  Entity(Entity&& o) noexcept : handle_(o.release()) {}
  Entity& operator=(Entity&& o) noexcept;
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  ~Entity() { reset(); }

  [[nodiscard]] std::int32_t get() const noexcept { return handle_; }
  [[nodiscard]] explicit operator bool() const noexcept { return handle_ > 0; }
  std::int32_t release() noexcept {
    const std::int32_t h = handle_;
    handle_ = 0;
    return h;
  }
  void reset() noexcept;

 private:
  std::int32_t handle_ = 0;
};

/// Write batching (Cyclone's Internal/WriteBatch, dds_write_set_batch): with it, a write is
/// queued until Writer::flush() or a full packet, so a burst of small samples goes out in few
/// datagrams. Cyclone sets it on the domains that exist in this process when it is called, so
/// call it after creating the Participant (before, it has no effect). Off by default; every
/// writer of the domain must then be flushed.
void setWriteBatching(bool enable);

/// The project's loopback configuration (the text of config/cyclonedds-loopback.xml).
[[nodiscard]] std::string_view loopbackConfig();

/// The socket receive buffer tunedLoopbackConfig() asks for [bytes] (Linux grants twice the
/// request, for its bookkeeping). Cyclone's default asks for 1 MiB; at 100 000 samples/s (about
/// 20 MB/s) the 2 MiB granted, a tenth of a second of data, overflowed on a 2-core machine
/// whenever a receiving thread fell behind; 8 MiB did not (docs/dds.md).
inline constexpr std::uint64_t kReceiveBufferRequest = 4u << 20;
/// What to ask for: kReceiveBufferRequest capped at the kernel's limit (net.core.rmem_max), so
/// that Cyclone, which refuses a domain whose explicit minimum it cannot get, always gets it;
/// nullopt when the limit cannot be read.
[[nodiscard]] std::optional<std::uint64_t> receiveBufferRequest();
/// loopbackConfig() with Internal/SocketReceiveBufferSize min = receiveBufferRequest() (the
/// text unchanged when that is nullopt): what a process of this project runs with.
[[nodiscard]] std::string tunedLoopbackConfig();
/// composeConfig(CYCLONEDDS_URI, processSecurity()) (security.hpp): CYCLONEDDS_URI when set and
/// not empty (after the receive-buffer request, which it may override), else
/// tunedLoopbackConfig(); then the process's Security section, when it has one.
[[nodiscard]] std::string defaultConfig();

/// The highest domain id of Cyclone's default port mapping (7400 + 250 · id + ... < 65536).
inline constexpr std::uint32_t kMaxDomainId = 230;

class Participant {
 public:
  /// Domain ids 0..kMaxDomainId (Cyclone's default port mapping). config: XML text or a
  /// CYCLONEDDS_URI-style list ("file:///path.xml"); nullopt = defaultConfig(). Several
  /// Participants of one domain in one process share the domain (the config must then be the
  /// same). Throws Error (invalid id, bad config, no such interface, ...).
  explicit Participant(std::uint32_t domain_id, std::optional<std::string> config = std::nullopt);
  Participant(Participant&&) noexcept;
  Participant& operator=(Participant&&) noexcept;
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;
  ~Participant();

  [[nodiscard]] std::int32_t handle() const noexcept { return participant_.get(); }
  [[nodiscard]] std::uint32_t domainId() const noexcept { return domain_id_; }

 private:
  std::shared_ptr<detail::DomainRef> domain_;  // destroyed after participant_ (declared first)
  Entity participant_;
  std::uint32_t domain_id_ = 0;
};

}  // namespace imucal::transport
