#include <imucal/transport/participant.hpp>
#include <imucal/transport/security.hpp>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>

#include "check.hpp"
#include "loopback_config.hpp"

namespace imucal::transport {

using detail::check;

Entity& Entity::operator=(Entity&& o) noexcept {
  if (this != &o) {
    reset();
    handle_ = o.release();
  }
  return *this;
}

void Entity::reset() noexcept {
  if (handle_ > 0) {
    // A child of an already deleted entity is gone too: the error is expected and harmless.
    (void)dds_delete(handle_);
  }
  handle_ = 0;
}

void setWriteBatching(bool enable) { dds_write_set_batch(enable); }

std::string_view loopbackConfig() { return detail::kLoopbackConfigXml; }

std::optional<std::uint64_t> receiveBufferRequest() {
  std::ifstream f("/proc/sys/net/core/rmem_max");
  std::uint64_t rmem_max = 0;
  if (!(f >> rmem_max) || rmem_max == 0) return std::nullopt;
  return std::min<std::uint64_t>(kReceiveBufferRequest, rmem_max);
}

std::string tunedLoopbackConfig() {
  std::string xml(loopbackConfig());
  const std::optional<std::uint64_t> request = receiveBufferRequest();
  const std::size_t end = xml.rfind("</Domain>");
  if (!request || end == std::string::npos) return xml;
  xml.insert(end, "  <Internal>\n      <SocketReceiveBufferSize min=\"" + std::to_string(*request) +
                      "B\"/>\n    </Internal>\n  ");
  return xml;
}

std::string defaultConfig() {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  return composeConfig(uri != nullptr ? std::optional<std::string>(uri) : std::nullopt, processSecurity());
}

/// One DDS domain of this process, created with its configuration; deleted (with every entity
/// in it) when the last Participant of it goes.
namespace detail {
struct DomainRef {
  std::uint32_t id = 0;
  std::string config;
  Entity domain;
};
}  // namespace detail

namespace {
std::mutex& registryMutex() {
  static std::mutex m;
  return m;
}
std::map<std::uint32_t, std::weak_ptr<detail::DomainRef>>& registry() {
  static std::map<std::uint32_t, std::weak_ptr<detail::DomainRef>> r;
  return r;
}
}  // namespace

Participant::Participant(std::uint32_t domain_id, std::optional<std::string> config)
    : domain_id_(domain_id) {
  if (domain_id > kMaxDomainId) {
    throw Error("DDS domain " + std::to_string(domain_id) + " is out of range (0.." +
                    std::to_string(kMaxDomainId) + ")",
                0);
  }
  std::string text = config ? std::move(*config) : defaultConfig();
  {
    std::lock_guard lock(registryMutex());
    auto& slot = registry()[domain_id];
    domain_ = slot.lock();
    if (domain_ && domain_->config != text) {
      throw Error("DDS domain " + std::to_string(domain_id) +
                      " already exists in this process with another configuration",
                  0);
    }
    if (!domain_) {
      auto ref = std::make_shared<detail::DomainRef>();
      ref->id = domain_id;
      ref->config = text;
      ref->domain = Entity(check(dds_create_domain(domain_id, ref->config.c_str()),
                                 ("creating DDS domain " + std::to_string(domain_id) +
                                  " (check the Cyclone DDS configuration)")
                                     .c_str()));
      slot = ref;
      domain_ = std::move(ref);
    }
  }
  participant_ = Entity(check(dds_create_participant(domain_id, nullptr, nullptr),
                              ("creating a participant in DDS domain " +
                               std::to_string(domain_id))
                                  .c_str()));
}

Participant::Participant(Participant&&) noexcept = default;
Participant& Participant::operator=(Participant&& o) noexcept {
  if (this != &o) {
    participant_ = std::move(o.participant_);
    std::lock_guard lock(registryMutex());
    domain_ = std::move(o.domain_);
    domain_id_ = o.domain_id_;
  }
  return *this;
}

Participant::~Participant() {
  participant_.reset();
  std::lock_guard lock(registryMutex());
  domain_.reset();  // the last one deletes the domain
}

}  // namespace imucal::transport
