#pragma once
/// DDS Security (OMG DDS Security 1.1, Cyclone DDS 0.10's plugins dds_security_auth, _ac and
/// _crypto) for imucal's participants, from a folder made by `imucal security init` and a role
/// (docs/security.md).
///
/// The configuration a Participant is created with (defaultConfig()) is composed as a Cyclone
/// CYCLONEDDS_URI-style list, where a later element overrides an earlier one (dds_create_domain
/// takes the same list; checked with Cyclone 0.10.2):
///   1. the socket receive-buffer request (receiveBufferFragment()), so that a user's
///      CYCLONEDDS_URI keeps it unless it sets SocketReceiveBufferSize itself;
///   2. the user's CYCLONEDDS_URI when set and not empty, else the loopback configuration;
///   3. the Security section of the process's identity (setProcessSecurity()), when set.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include <imucal/estimator/result.hpp>

namespace imucal::transport {

/// The roles `imucal security init` makes an identity for, and what each may do (the grants of
/// its permissions document; docs/security.md): service writes imucal/params, imucal/status,
/// imucal/corrected* and rt/* (the ROS out topics) and reads everything; source writes
/// imucal/raw and reads params and status; app only reads imucal/* and rt/*; bench (bench_dds
/// and ddsperf) writes imucal/raw and DDSPerf* and reads imucal/* and DDSPerf*.
inline constexpr const char* kSecurityRoles[] = {"service", "source", "app", "bench"};

/// The files of one participant's identity in a security folder DIR (role NAME):
///   DIR/identity_ca.pem          the identity CA's certificate (authenticates every peer)
///   DIR/permissions_ca.pem       the permissions CA's certificate (checks the signed documents)
///   DIR/governance.p7s           the domain's rules (S/MIME, signed by the permissions CA)
///   DIR/NAME_cert.pem, NAME_key.pem   the identity: certificate (signed by the identity CA) and key
///   DIR/NAME_permissions.p7s     what NAME may publish and subscribe (S/MIME, permissions CA)
struct SecurityFiles {
  std::filesystem::path identity_ca;
  std::filesystem::path permissions_ca;
  std::filesystem::path governance;
  std::filesystem::path certificate;
  std::filesystem::path private_key;
  std::filesystem::path permissions;
  std::string role;
};

/// The paths of role's files in dir (made absolute; not checked).
[[nodiscard]] SecurityFiles securityFiles(const std::filesystem::path& dir, std::string_view role);

/// Why role cannot name an identity (1..32 of [A-Za-z0-9_-]), or nothing.
[[nodiscard]] std::optional<std::string> roleNameProblem(std::string_view role);

/// A certificate's validity [s since 1970-01-01 UTC].
struct CertificateValidity {
  std::int64_t not_before_s = 0;
  std::int64_t not_after_s = 0;
};
/// The validity of the first certificate of a PEM text (its DER: Certificate.tbsCertificate.
/// validity, UTCTime or GeneralizedTime); why not, when the text holds no readable certificate.
[[nodiscard]] Result<CertificateValidity, std::string> certificateValidity(std::string_view pem);

/// Why the files cannot be used at now_s [s since 1970 UTC]: a missing or unreadable file, a
/// certificate not yet valid or expired, a path Cyclone's configuration cannot hold; each
/// message names the file. Nothing when they look usable (Cyclone checks signatures and grants
/// when the participant is created).
[[nodiscard]] std::optional<std::string> securityProblem(const SecurityFiles& files, std::int64_t now_s);

/// The Cyclone configuration fragment of files: <CycloneDDS><Domain id="any"><Security> with the
/// three plugins and file: URIs of the six files.
[[nodiscard]] std::string securityConfigFragment(const SecurityFiles& files);

/// The receive-buffer request (receiveBufferRequest()) as a configuration fragment, or "" when
/// the kernel's limit cannot be read.
[[nodiscard]] std::string receiveBufferFragment();

/// The configuration described at the top: user_uri (CYCLONEDDS_URI's text) or, when nullopt or
/// empty, tunedLoopbackConfig(); then security's section, when given.
[[nodiscard]] std::string composeConfig(const std::optional<std::string>& user_uri,
                                        const std::optional<SecurityFiles>& security);

/// The identity every Participant of this process created with the default configuration uses
/// from now on (nullopt: none, the default). Set once, before the first Participant.
void setProcessSecurity(std::optional<SecurityFiles> files);
[[nodiscard]] std::optional<SecurityFiles> processSecurity();

}  // namespace imucal::transport
