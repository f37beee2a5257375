#include <imucal/transport/security.hpp>

#include <imucal/transport/participant.hpp>

#include <array>
#include <cctype>
#include <fstream>
#include <mutex>
#include <sstream>
#include <system_error>

namespace imucal::transport {

namespace fs = std::filesystem;

SecurityFiles securityFiles(const fs::path& dir, std::string_view role) {
  std::error_code ec;
  fs::path d = fs::absolute(dir, ec);
  if (ec) d = dir;
  d = d.lexically_normal();
  const std::string r(role);
  SecurityFiles f;
  f.identity_ca = d / "identity_ca.pem";
  f.permissions_ca = d / "permissions_ca.pem";
  f.governance = d / "governance.p7s";
  f.certificate = d / (r + "_cert.pem");
  f.private_key = d / (r + "_key.pem");
  f.permissions = d / (r + "_permissions.p7s");
  f.role = r;
  return f;
}

std::optional<std::string> roleNameProblem(std::string_view role) {
  if (role.empty() || role.size() > 32) return "a role name is 1..32 characters";
  for (const char c : role) {
    if (std::isalnum(static_cast<unsigned char>(c)) == 0 && c != '_' && c != '-') {
      return "role '" + std::string(role) + "': only letters, digits, '_' and '-'";
    }
  }
  return std::nullopt;
}

namespace {

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil).
std::int64_t daysFromCivil(std::int64_t y, unsigned m, unsigned d) {
  y -= m <= 2 ? 1 : 0;
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const auto yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<std::int64_t>(doe) - 719468;
}

std::optional<std::string> base64Decode(std::string_view text) {
  std::string out;
  unsigned acc = 0;
  int bits = 0;
  for (const char ch : text) {
    int v = -1;
    if (ch >= 'A' && ch <= 'Z') v = ch - 'A';
    else if (ch >= 'a' && ch <= 'z') v = ch - 'a' + 26;
    else if (ch >= '0' && ch <= '9') v = ch - '0' + 52;
    else if (ch == '+') v = 62;
    else if (ch == '/') v = 63;
    else if (ch == '=' || std::isspace(static_cast<unsigned char>(ch)) != 0) continue;
    else return std::nullopt;
    acc = (acc << 6U) | static_cast<unsigned>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<char>((acc >> static_cast<unsigned>(bits)) & 0xFFU));
    }
  }
  return out;
}

/// One DER element: its tag and the span of its contents.
struct Der {
  unsigned tag = 0;
  std::string_view body;
};
/// The element at the front of s (s moves past it); nullopt when s does not start with one.
std::optional<Der> takeDer(std::string_view& s) {
  if (s.size() < 2) return std::nullopt;
  const auto byte = [&s](std::size_t i) { return static_cast<unsigned char>(s[i]); };
  Der e;
  e.tag = byte(0);
  std::size_t len = byte(1);
  std::size_t head = 2;
  if (len & 0x80U) {
    const std::size_t n = len & 0x7FU;
    if (n == 0 || n > 4 || s.size() < 2 + n) return std::nullopt;
    len = 0;
    for (std::size_t i = 0; i < n; ++i) len = (len << 8U) | byte(2 + i);
    head += n;
  }
  if (s.size() - head < len) return std::nullopt;
  e.body = s.substr(head, len);
  s.remove_prefix(head + len);
  return e;
}

/// An ASN.1 UTCTime (YYMMDDHHMMSSZ) or GeneralizedTime (YYYYMMDDHHMMSSZ) [s since 1970 UTC].
std::optional<std::int64_t> derTime(const Der& e) {
  const std::string_view t = e.body;
  std::size_t year_digits = 0;
  if (e.tag == 0x17 && t.size() == 13) year_digits = 2;
  else if (e.tag == 0x18 && t.size() == 15) year_digits = 4;
  else return std::nullopt;
  if (t.back() != 'Z') return std::nullopt;
  for (std::size_t i = 0; i + 1 < t.size(); ++i) {
    if (std::isdigit(static_cast<unsigned char>(t[i])) == 0) return std::nullopt;
  }
  const auto num = [&t](std::size_t at, std::size_t n) {
    int v = 0;
    for (std::size_t i = 0; i < n; ++i) v = v * 10 + (t[at + i] - '0');
    return v;
  };
  int year = num(0, year_digits);
  if (year_digits == 2) year += year < 50 ? 2000 : 1900;  // RFC 5280, 4.1.2.5.1
  const std::size_t p = year_digits;
  const int mon = num(p, 2), day = num(p + 2, 2), h = num(p + 4, 2), mi = num(p + 6, 2), sec = num(p + 8, 2);
  if (mon < 1 || mon > 12 || day < 1 || day > 31 || h > 23 || mi > 59 || sec > 60) return std::nullopt;
  return daysFromCivil(year, static_cast<unsigned>(mon), static_cast<unsigned>(day)) * 86400 + h * 3600 + mi * 60 + sec;
}

std::string readAll(const fs::path& p, bool& ok) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  ok = static_cast<bool>(in) || in.eof();
  ok = ok && in.is_open();
  return os.str();
}

std::string utcText(std::int64_t s) {
  const std::int64_t days = s >= 0 ? s / 86400 : (s - 86399) / 86400;
  // civil_from_days (H. Hinnant)
  const std::int64_t z = days + 719468;
  const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const auto doe = static_cast<unsigned>(z - era * 146097);
  const unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const unsigned mp = (5 * doy + 2) / 153;
  const unsigned d = doy - (153 * mp + 2) / 5 + 1;
  const unsigned m = mp < 10 ? mp + 3 : mp - 9;
  const std::int64_t y = static_cast<std::int64_t>(yoe) + era * 400 + (m <= 2 ? 1 : 0);
  const std::int64_t sod = s - days * 86400;
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04lld-%02u-%02u %02lld:%02lld:%02lld UTC", static_cast<long long>(y), m, d,
                static_cast<long long>(sod / 3600), static_cast<long long>(sod / 60 % 60),
                static_cast<long long>(sod % 60));
  return buf;
}

/// path as the text of an XML element of Cyclone's configuration: & < > escaped.
std::string xmlText(const std::string& s) {
  std::string out;
  for (const char c : s) {
    if (c == '&') out += "&amp;";
    else if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else out.push_back(c);
  }
  return out;
}

std::mutex& securityMutex() {
  static std::mutex m;
  return m;
}
std::optional<SecurityFiles>& securitySlot() {
  static std::optional<SecurityFiles> s;
  return s;
}

}  // namespace

Result<CertificateValidity, std::string> certificateValidity(std::string_view pem) {
  constexpr std::string_view kBegin = "-----BEGIN CERTIFICATE-----";
  constexpr std::string_view kEnd = "-----END CERTIFICATE-----";
  const std::size_t b = pem.find(kBegin);
  const std::size_t e = b == std::string_view::npos ? b : pem.find(kEnd, b);
  if (e == std::string_view::npos) return Unexpected{std::string("no PEM certificate (BEGIN CERTIFICATE) in it")};
  const std::optional<std::string> der = base64Decode(pem.substr(b + kBegin.size(), e - b - kBegin.size()));
  if (!der) return Unexpected{std::string("the certificate's base64 is not valid")};
  std::string_view s = *der;
  const std::string bad = "the certificate is not a DER X.509 certificate";
  std::optional<Der> cert = takeDer(s);
  if (!cert || cert->tag != 0x30) return Unexpected{bad};
  std::string_view c = cert->body;
  std::optional<Der> tbs = takeDer(c);
  if (!tbs || tbs->tag != 0x30) return Unexpected{bad};
  std::string_view t = tbs->body;
  std::optional<Der> el = takeDer(t);
  if (el && el->tag == 0xA0) el = takeDer(t);  // [0] version: then the serial number
  if (!el || el->tag != 0x02) return Unexpected{bad};
  for (int i = 0; i < 2; ++i) {  // signature algorithm, issuer
    el = takeDer(t);
    if (!el || el->tag != 0x30) return Unexpected{bad};
  }
  std::optional<Der> validity = takeDer(t);
  if (!validity || validity->tag != 0x30) return Unexpected{bad};
  std::string_view v = validity->body;
  const std::optional<Der> nb = takeDer(v);
  const std::optional<Der> na = takeDer(v);
  const std::optional<std::int64_t> nb_s = nb ? derTime(*nb) : std::nullopt;
  const std::optional<std::int64_t> na_s = na ? derTime(*na) : std::nullopt;
  if (!nb_s || !na_s) return Unexpected{std::string("the certificate's validity dates cannot be read")};
  return CertificateValidity{*nb_s, *na_s};
}

std::optional<std::string> securityProblem(const SecurityFiles& f, std::int64_t now_s) {
  const std::array<std::pair<const fs::path*, const char*>, 6> files{{
      {&f.identity_ca, "the identity CA's certificate"},
      {&f.permissions_ca, "the permissions CA's certificate"},
      {&f.governance, "the signed governance document"},
      {&f.certificate, "the role's certificate"},
      {&f.private_key, "the role's private key"},
      {&f.permissions, "the role's signed permissions document"},
  }};
  for (const auto& [path, what] : files) {
    const std::string p = path->string();
    if (p.find('$') != std::string::npos) {
      return p + ": a path with '$' cannot be given to Cyclone DDS (it expands ${...} in its configuration)";
    }
    bool ok = false;
    const std::string text = readAll(*path, ok);
    if (!ok) {
      std::error_code ec;
      const bool exists = fs::exists(*path, ec);
      return p + ": " + (exists ? "cannot be read" : "no such file") + " (" + what + "; made by `imucal security init`" +
             (path == &f.certificate || path == &f.private_key || path == &f.permissions
                  ? ", for the roles service, source, app and bench: docs/security.md adds others"
                  : "") +
             ")";
    }
    if (text.empty()) return p + ": empty (" + std::string(what) + ")";
    if (path == &f.identity_ca || path == &f.permissions_ca || path == &f.certificate) {
      const auto validity = certificateValidity(text);
      if (!validity) return p + ": " + validity.error();
      if (now_s < validity->not_before_s) {
        return p + ": " + what + " is not valid before " + utcText(validity->not_before_s) + " (now " + utcText(now_s) +
               "; check the clock)";
      }
      if (now_s >= validity->not_after_s) {
        return p + ": " + what + " expired at " + utcText(validity->not_after_s) + " (now " + utcText(now_s) +
               "; docs/security.md says how to renew it)";
      }
    }
  }
  return std::nullopt;
}

std::string securityConfigFragment(const SecurityFiles& f) {
  const auto uri = [](const fs::path& p) { return "file:" + xmlText(p.string()); };
  return "<CycloneDDS><Domain id=\"any\"><Security>"
         "<Authentication>"
         "<Library path=\"dds_security_auth\" initFunction=\"init_authentication\" "
         "finalizeFunction=\"finalize_authentication\"/>"
         "<IdentityCA>" + uri(f.identity_ca) + "</IdentityCA>"
         "<IdentityCertificate>" + uri(f.certificate) + "</IdentityCertificate>"
         "<PrivateKey>" + uri(f.private_key) + "</PrivateKey>"
         "</Authentication>"
         "<AccessControl>"
         "<Library path=\"dds_security_ac\" initFunction=\"init_access_control\" "
         "finalizeFunction=\"finalize_access_control\"/>"
         "<PermissionsCA>" + uri(f.permissions_ca) + "</PermissionsCA>"
         "<Governance>" + uri(f.governance) + "</Governance>"
         "<Permissions>" + uri(f.permissions) + "</Permissions>"
         "</AccessControl>"
         "<Cryptographic>"
         "<Library path=\"dds_security_crypto\" initFunction=\"init_crypto\" finalizeFunction=\"finalize_crypto\"/>"
         "</Cryptographic>"
         "</Security></Domain></CycloneDDS>";
}

std::string receiveBufferFragment() {
  const std::optional<std::uint64_t> request = receiveBufferRequest();
  if (!request) return {};
  return "<CycloneDDS><Domain id=\"any\"><Internal><SocketReceiveBufferSize min=\"" + std::to_string(*request) +
         "B\"/></Internal></Domain></CycloneDDS>";
}

std::string composeConfig(const std::optional<std::string>& user_uri, const std::optional<SecurityFiles>& security) {
  std::string text;
  if (user_uri && !user_uri->empty()) {
    // The tuning first: a SocketReceiveBufferSize of the user's own comes later and wins.
    text = receiveBufferFragment();
    if (!text.empty()) text += ",";
    text += *user_uri;
  } else {
    text = tunedLoopbackConfig();
  }
  if (security) text += "," + securityConfigFragment(*security);
  return text;
}

void setProcessSecurity(std::optional<SecurityFiles> files) {
  std::lock_guard lock(securityMutex());
  securitySlot() = std::move(files);
}

std::optional<SecurityFiles> processSecurity() {
  std::lock_guard lock(securityMutex());
  return securitySlot();
}

}  // namespace imucal::transport
