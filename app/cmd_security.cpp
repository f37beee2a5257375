// imucal security init DIR [--days N] [--domain-range MIN-MAX] [--force] | add-role DIR NAME
// [--like ROLE] [--days N] [--force]: the files of DDS
// Security (docs/security.md) made with the openssl command line: two CAs, an identity per role,
// the governance document and a permissions document per role, all signed (S/MIME); add-role one
// more identity with the CAs of DIR.
#include <imucal/transport/participant.hpp>
#include <imucal/transport/security.hpp>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "commands.hpp"

extern char** environ;

namespace imucal::app {

namespace {

namespace fs = std::filesystem;

struct InitArgs {
  std::string dir;
  int days = 365;
  std::string domain_range = "0-230";
  bool force = false;
};

struct AddRoleArgs {
  std::string dir;
  std::string name;
  std::string like = "app";
  int days = 365;
  bool force = false;
};

/// What a role may publish and subscribe (topic expressions of DDS Security: '*' matches any
/// characters, '/' included). imucal/corrected* also covers a later batched corrected topic.
struct RoleGrant {
  std::string role;
  std::vector<std::string> publish;
  std::vector<std::string> subscribe;
  bool any_partition = false;  ///< also in any partition (ddsperf's ping and pong use partitions)
};
const std::vector<RoleGrant>& roleGrants() {
  static const std::vector<RoleGrant> g{
      {"service", {"imucal/params", "imucal/status", "imucal/corrected*", "rt/*"}, {"*"}},
      {"source", {"imucal/raw"}, {"imucal/params", "imucal/status"}},
      {"app", {}, {"imucal/*", "rt/*"}},
      {"bench", {"imucal/raw", "DDSPerf*"}, {"imucal/*", "DDSPerf*"}, true},
  };
  return g;
}

/// The topics the governance document protects: every imucal topic, the ROS 2 topics of
/// `run --ros` (and of a ros2: source), and ddsperf's (bench_dds --security).
const char* const kProtectedTopics[] = {"imucal/*", "rt/*", "DDSPerf*"};

int fail(const std::string& msg, int code = kExitFailed) {
  std::cerr << "imucal security: " << msg << '\n';
  return code;
}

/// "YYYY-MM-DDTHH:MM:SS" of a Unix time, UTC (the form of a grant's validity).
std::string isoUtc(std::time_t t) {
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  return buf;
}

/// Runs `openssl args...` (no shell), its stderr to err_file; "" on success, else why.
std::string runOpenssl(const std::vector<std::string>& args, const fs::path& err_file) {
  std::vector<std::string> argv{"openssl"};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> argv_p;
  for (std::string& s : argv) argv_p.push_back(s.data());
  argv_p.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, "openssl", &fa, nullptr, argv_p.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    return rc == ENOENT ? "the openssl command is not installed (Debian: apt-get install openssl)"
                        : std::string("cannot start openssl: ") + std::strerror(rc);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return std::string("waiting for openssl: ") + std::strerror(errno);
  }
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return {};
  std::ifstream in(err_file);
  std::ostringstream os;
  os << in.rdbuf();
  std::string cmd = "openssl";
  for (const std::string& a : args) cmd += " " + a;
  std::string err = os.str();
  while (!err.empty() && (err.back() == '\n' || err.back() == '\r')) err.pop_back();
  return cmd + " failed" + (WIFEXITED(status) ? " (exit " + std::to_string(WEXITSTATUS(status)) + ")" : " (killed)") +
         (err.empty() ? "" : ":\n  " + err);
}

bool writeText(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  return static_cast<bool>(out);
}

std::string domainsXml(int lo, int hi, const char* indent) {
  return std::string(indent) + "<domains><id_range><min>" + std::to_string(lo) + "</min><max>" + std::to_string(hi) +
         "</max></id_range></domains>\n";
}

std::string governanceXml(int lo, int hi) {
  std::string x =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<!-- imucal's DDS Security governance (imucal security init; docs/security.md) -->\n"
      "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" "
      "xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd\">\n"
      "  <domain_access_rules>\n"
      "    <domain_rule>\n" +
      domainsXml(lo, hi, "      ") +
      "      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>\n"
      "      <enable_join_access_control>true</enable_join_access_control>\n"
      "      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>\n"
      "      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>\n"
      "      <!-- NONE: every submessage of the topics below is already encrypted and authenticated\n"
      "           (metadata and data ENCRYPT), and so is discovery; RTPS protection would encrypt\n"
      "           each message once more (docs/security.md) -->\n"
      "      <rtps_protection_kind>NONE</rtps_protection_kind>\n"
      "      <topic_access_rules>\n";
  for (const char* t : kProtectedTopics) {
    x += std::string("        <topic_rule>\n          <topic_expression>") + t +
         "</topic_expression>\n"
         "          <enable_discovery_protection>true</enable_discovery_protection>\n"
         "          <enable_liveliness_protection>true</enable_liveliness_protection>\n"
         "          <enable_read_access_control>true</enable_read_access_control>\n"
         "          <enable_write_access_control>true</enable_write_access_control>\n"
         "          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>\n"
         "          <data_protection_kind>ENCRYPT</data_protection_kind>\n"
         "        </topic_rule>\n";
  }
  x += "      </topic_access_rules>\n    </domain_rule>\n  </domain_access_rules>\n</dds>\n";
  return x;
}

/// The subject of a role's certificate (-subj /O=imucal/CN=ROLE), as a grant names it.
std::string subjectOf(const std::string& role) { return "O=imucal,CN=" + role; }

std::string permissionsXml(const RoleGrant& g, int lo, int hi, std::time_t from, std::time_t to) {
  std::string x =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<!-- imucal's DDS Security permissions of the role " + g.role +
      " (imucal security init; docs/security.md) -->\n"
      "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" "
      "xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd\">\n"
      "  <permissions>\n"
      "    <grant name=\"imucal_" + g.role + "\">\n"
      "      <subject_name>" + subjectOf(g.role) + "</subject_name>\n"
      "      <validity>\n"
      "        <not_before>" + isoUtc(from) + "</not_before>\n"
      "        <not_after>" + isoUtc(to) + "</not_after>\n"
      "      </validity>\n"
      "      <allow_rule>\n" + domainsXml(lo, hi, "        ");
  // Without <partitions>, a rule covers the default partition only (DDS Security 9.4.1.3.2.3).
  const auto topics = [&x, &g](const char* what, const std::vector<std::string>& list) {
    if (list.empty()) return;
    x += std::string("        <") + what + ">\n          <topics>\n";
    for (const std::string& t : list) x += "            <topic>" + t + "</topic>\n";
    x += "          </topics>\n";
    if (g.any_partition) x += "          <partitions><partition>*</partition></partitions>\n";
    x += std::string("        </") + what + ">\n";
  };
  topics("publish", g.publish);
  topics("subscribe", g.subscribe);
  x += "      </allow_rule>\n      <default>DENY</default>\n    </grant>\n  </permissions>\n</dds>\n";
  return x;
}

/// "MIN-MAX" or "N" into [lo, hi] within 0..kMaxDomainId; why not.
std::optional<std::string> parseDomainRange(const std::string& text, int& lo, int& hi) {
  const std::size_t dash = text.find('-');
  try {
    std::size_t used = 0;
    const std::string a = text.substr(0, dash);
    lo = std::stoi(a, &used);
    if (used != a.size()) throw std::invalid_argument("");
    hi = lo;
    if (dash != std::string::npos) {
      const std::string b = text.substr(dash + 1);
      hi = std::stoi(b, &used);
      if (used != b.size()) throw std::invalid_argument("");
    }
  } catch (const std::exception&) {
    return "--domain-range '" + text + "': expected MIN-MAX or N (DDS domain ids)";
  }
  const int top = static_cast<int>(transport::kMaxDomainId);
  if (lo < 0 || hi > top || lo > hi) {
    return "--domain-range '" + text + "': expected 0 <= MIN <= MAX <= " + std::to_string(top);
  }
  return std::nullopt;
}

/// A 63-bit random serial number, in hex (certificates of one CA must differ in serial).
std::string randomSerial(std::mt19937_64& rng) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "0x%016llx", static_cast<unsigned long long>(rng() >> 1U));
  return buf;
}

/// Removes a staging folder on every exit path.
struct RemoveOnExit {
  fs::path dir;
  ~RemoveOnExit() {
    std::error_code ec;
    if (!dir.empty()) fs::remove_all(dir, ec);
  }
};

/// What one run makes: the CAs and the governance (init), and the identities of grants.
struct Plan {
  fs::path dir;
  int days = 365;
  int lo = 0;  ///< the DDS domains covered
  int hi = 0;
  bool force = false;
  bool make_cas = false;  ///< init: new CAs and governance; else the CAs of dir (add-role)
  std::vector<RoleGrant> grants;
};

int make(const Plan& plan) {
  const fs::path& dir = plan.dir;
  const std::string shown = dir.string();
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    return fail("cannot create the folder " + shown + (ec ? ": " + ec.message() : ": not a folder"));
  }
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    return fail("the folder " + shown + " is not writable: " + std::strerror(errno));
  }
  const fs::path ca_dir = dir / "ca";

  // Every file made, as (staging name, final path, private key?).
  struct Out {
    std::string name;
    fs::path final_path;
    bool key;
  };
  std::vector<Out> outs;
  if (plan.make_cas) {
    outs = {{"identity_ca.pem", dir / "identity_ca.pem", false},
            {"permissions_ca.pem", dir / "permissions_ca.pem", false},
            {"identity_ca_key.pem", ca_dir / "identity_ca_key.pem", true},
            {"permissions_ca_key.pem", ca_dir / "permissions_ca_key.pem", true},
            {"governance.xml", dir / "governance.xml", false},
            {"governance.p7s", dir / "governance.p7s", false}};
  } else {
    for (const fs::path& p : {dir / "identity_ca.pem", dir / "permissions_ca.pem", ca_dir / "identity_ca_key.pem",
                              ca_dir / "permissions_ca_key.pem"}) {
      if (!fs::exists(p, ec)) return fail(p.string() + ": no such file (the CAs of `imucal security init " + shown + "`)");
    }
  }
  for (const RoleGrant& g : plan.grants) {
    const std::string& r = g.role;
    outs.push_back({r + "_cert.pem", dir / (r + "_cert.pem"), false});
    outs.push_back({r + "_key.pem", dir / (r + "_key.pem"), true});
    outs.push_back({r + "_permissions.xml", dir / (r + "_permissions.xml"), false});
    outs.push_back({r + "_permissions.p7s", dir / (r + "_permissions.p7s"), false});
  }
  if (!plan.force) {
    std::string existing;
    for (const Out& o : outs) {
      if (fs::exists(o.final_path, ec)) existing += "\n  " + o.final_path.string();
    }
    if (!existing.empty()) {
      return fail("refusing to overwrite the files of " + shown + " (--force replaces them" +
                  (plan.make_cas ? "; every identity of the old CAs then stops working" : "") + "):" + existing);
    }
  }

  // Everything is made in a private staging folder (mode 0700) in DIR, then moved in place.
  std::string tmpl = (dir / ".imucal-security-XXXXXX").string();
  if (::mkdtemp(tmpl.data()) == nullptr) return fail("cannot create a folder in " + shown + ": " + std::strerror(errno));
  const RemoveOnExit cleanup{tmpl};
  const fs::path st = tmpl;
  const fs::path err = st / "openssl.err";
  const auto in = [&st](const std::string& name) { return (st / name).string(); };
  const std::string ca_cert = plan.make_cas ? in("identity_ca.pem") : (dir / "identity_ca.pem").string();
  const std::string ca_key = plan.make_cas ? in("identity_ca_key.pem") : (ca_dir / "identity_ca_key.pem").string();
  const std::string pca_cert = plan.make_cas ? in("permissions_ca.pem") : (dir / "permissions_ca.pem").string();
  const std::string pca_key = plan.make_cas ? in("permissions_ca_key.pem") : (ca_dir / "permissions_ca_key.pem").string();
  const std::string days = std::to_string(plan.days);
  const auto now = static_cast<std::time_t>(std::chrono::duration_cast<std::chrono::seconds>(
                                                std::chrono::system_clock::now().time_since_epoch())
                                                .count());
  const std::time_t until = now + static_cast<std::time_t>(plan.days) * 86400;
  const std::vector<std::string> ec_key{"-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"};
  std::random_device rd;
  std::mt19937_64 rng((static_cast<std::uint64_t>(rd()) << 32U) ^ rd());

  const auto openssl = [&err](std::vector<std::string> args) { return runOpenssl(args, err); };
  const auto withKey = [&ec_key](std::vector<std::string> head, const std::vector<std::string>& tail) {
    head.insert(head.end(), ec_key.begin(), ec_key.end());
    head.insert(head.end(), tail.begin(), tail.end());
    return head;
  };
  if (plan.make_cas) {
    for (const char* ca : {"identity", "permissions"}) {
      const std::string c = ca;
      if (std::string why = openssl(withKey({"req", "-x509", "-sha256"},
                                            {"-keyout", in(c + "_ca_key.pem"), "-out", in(c + "_ca.pem"), "-days", days,
                                             "-set_serial", randomSerial(rng), "-subj", "/O=imucal/CN=imucal " + c + " CA"}));
          !why.empty()) {
        return fail(why);
      }
    }
  }
  for (const RoleGrant& g : plan.grants) {
    const std::string& r = g.role;
    if (std::string why = openssl(withKey({"req", "-new", "-sha256"},
                                          {"-keyout", in(r + "_key.pem"), "-out", in(r + ".csr"), "-subj",
                                           "/O=imucal/CN=" + r}));
        !why.empty()) {
      return fail(why);
    }
    if (std::string why = openssl({"x509", "-req", "-sha256", "-in", in(r + ".csr"), "-CA", ca_cert, "-CAkey", ca_key,
                                   "-set_serial", randomSerial(rng), "-days", days, "-out", in(r + "_cert.pem")});
        !why.empty()) {
      return fail(why);
    }
  }
  const auto sign = [&](const std::string& xml_name, const std::string& text) {
    if (!writeText(st / xml_name, text)) return "cannot write " + in(xml_name);
    const std::string p7s = xml_name.substr(0, xml_name.size() - 4) + ".p7s";
    return openssl({"smime", "-sign", "-text", "-in", in(xml_name), "-out", in(p7s), "-signer", pca_cert, "-inkey",
                    pca_key});
  };
  if (plan.make_cas) {
    if (std::string why = sign("governance.xml", governanceXml(plan.lo, plan.hi)); !why.empty()) return fail(why);
  }
  for (const RoleGrant& g : plan.grants) {
    if (std::string why = sign(g.role + "_permissions.xml", permissionsXml(g, plan.lo, plan.hi, now, until));
        !why.empty()) {
      return fail(why);
    }
  }

  // In place: the keys readable by their owner only, the CA keys in DIR/ca (mode 0700).
  if (plan.make_cas) {
    fs::create_directories(ca_dir, ec);
    if (ec || ::chmod(ca_dir.c_str(), 0700) != 0) return fail("cannot create " + ca_dir.string());
  }
  for (const Out& o : outs) {
    const fs::path from = st / o.name;
    if (::chmod(from.c_str(), o.key ? 0600 : 0644) != 0) return fail("cannot set the mode of " + from.string());
    fs::rename(from, o.final_path, ec);
    if (ec) return fail("cannot move " + from.string() + " to " + o.final_path.string() + ": " + ec.message());
  }

  std::cout << "imucal security: created in " << shown << " (valid " << isoUtc(now) << " .. " << isoUtc(until)
            << " UTC, DDS domains " << plan.lo << ".." << plan.hi << "):\n";
  if (plan.make_cas) {
    std::cout << "  identity_ca.pem, permissions_ca.pem   the two CAs' certificates (every host needs both)\n"
              << "  ca/identity_ca_key.pem, ca/permissions_ca_key.pem   their private keys (mode 0600): only to sign\n"
              << "                                        new identities and documents; keep them off the hosts\n"
              << "  governance.xml, governance.p7s        the domain's rules, and the signed copy Cyclone reads\n";
  }
  for (const RoleGrant& g : plan.grants) {
    std::string pub;
    for (const std::string& t : g.publish) pub += (pub.empty() ? "" : " ") + t;
    std::string sub;
    for (const std::string& t : g.subscribe) sub += (sub.empty() ? "" : " ") + t;
    std::cout << "  " << g.role << "_cert.pem, " << g.role << "_key.pem (0600), " << g.role << "_permissions.xml/.p7s: "
              << "publishes " << (pub.empty() ? "nothing" : pub) << "; subscribes " << sub << '\n';
  }
  std::cout << "Use: imucal run|echo|record|simulate --publish ... --security " << shown << " --role "
            << (plan.make_cas ? std::string("ROLE") : plan.grants.front().role) << '\n';
  return kExitOk;
}

int runInit(const InitArgs& a) {
  Plan plan;
  if (auto why = parseDomainRange(a.domain_range, plan.lo, plan.hi)) return fail(*why, kExitUsage);
  plan.dir = a.dir;
  plan.days = a.days;
  plan.force = a.force;
  plan.make_cas = true;
  plan.grants = roleGrants();
  return make(plan);
}

int runAddRole(const AddRoleArgs& a) {
  if (auto why = transport::roleNameProblem(a.name)) return fail(*why, kExitUsage);
  const fs::path dir = a.dir;
  // The domains of the governance init wrote.
  std::ifstream gov(dir / "governance.xml");
  std::ostringstream text;
  text << gov.rdbuf();
  const std::string g = text.str();
  const std::size_t min_at = g.find("<min>");
  const std::size_t max_at = g.find("<max>");
  Plan plan;
  if (!gov || min_at == std::string::npos || max_at == std::string::npos) {
    return fail((dir / "governance.xml").string() + ": no domain range in it (a folder of `imucal security init`?)");
  }
  plan.lo = std::atoi(g.c_str() + min_at + 5);
  plan.hi = std::atoi(g.c_str() + max_at + 5);
  plan.dir = dir;
  plan.days = a.days;
  plan.force = a.force;
  for (const RoleGrant& r : roleGrants()) {
    if (r.role == a.like) plan.grants.push_back(r);
  }
  plan.grants.front().role = a.name;
  return make(plan);
}

}  // namespace

Command addSecurityCommand(CLI::App& root) {
  auto a = std::make_shared<InitArgs>();
  CLI::App* cmd = root.add_subcommand("security", "DDS Security: make the certificates and signed documents that "
                                                  "--security DIR --role NAME uses (docs/security.md)");
  cmd->require_subcommand(1);
  cmd->footer(
      "With --security DIR --role NAME, run, echo, record and simulate --publish join the DDS\n"
      "domain authenticated (identity certificates of the identity CA), with access control\n"
      "(permissions documents signed by the permissions CA) and every imucal topic encrypted;\n"
      "participants without a certificate of the identity CA are refused. The files of DIR:\n"
      "  identity_ca.pem        certificate of the CA that signs the identities\n"
      "  permissions_ca.pem     certificate of the CA that signs governance and permissions\n"
      "  ca/*_ca_key.pem        the CAs' private keys (0600): keep them off the hosts\n"
      "  governance.xml/.p7s    the domain's rules: unauthenticated participants refused,\n"
      "                         discovery and liveliness encrypted, imucal/*, rt/* (ROS) and\n"
      "                         DDSPerf* access-controlled with metadata and data encrypted\n"
      "  NAME_cert.pem          the identity of role NAME (EC P-256), signed by the identity CA\n"
      "  NAME_key.pem           its private key (0600)\n"
      "  NAME_permissions.xml/.p7s  what NAME may publish and subscribe, valid --days from now\n"
      "The roles: service (run: writes imucal/params, imucal/status, imucal/corrected*, rt/*;\n"
      "reads everything), source (simulate --publish, a sensor host: writes imucal/raw; reads\n"
      "params and status), app (echo, record: reads imucal/* and rt/*), bench (bench_dds and\n"
      "ddsperf: writes imucal/raw and DDSPerf*). A participant needs identity_ca.pem,\n"
      "permissions_ca.pem, governance.p7s and its role's three files. `add-role DIR NAME --like\n"
      "ROLE` adds an identity (a host or an app of its own); docs/security.md rotates certificates.");
  CLI::App* init = cmd->add_subcommand(
      "init", "Create two CAs, an identity per role (service, source, app, bench), the governance and the "
              "permissions documents, signed (S/MIME), with the openssl command line");
  init->add_option("DIR", a->dir, "Folder to create the files in (created if missing)")->required();
  init->add_option("--days", a->days, "Validity of the certificates and the grants [days from now]")
      ->check(CLI::Range(1, 36500))
      ->capture_default_str();
  init->add_option("--domain-range", a->domain_range, "DDS domain ids the governance and the grants cover: MIN-MAX or N")
      ->capture_default_str();
  init->add_flag("--force", a->force, "Replace the files of an earlier init (every identity of the old CAs stops working)");
  auto r = std::make_shared<AddRoleArgs>();
  CLI::App* add = cmd->add_subcommand(
      "add-role", "Add an identity NAME to DIR with the grant of an existing role (--like): a key and a certificate "
                  "signed by DIR's identity CA, a permissions document signed by its permissions CA (needs DIR/ca/)");
  add->add_option("DIR", r->dir, "A folder made by `imucal security init`")->required();
  add->add_option("NAME", r->name, "The new role's name: 1..32 of letters, digits, '_' and '-'")->required();
  add->add_option("--like", r->like, "The role whose grant it gets")
      ->check(CLI::IsMember({"service", "source", "app", "bench"}))
      ->capture_default_str();
  add->add_option("--days", r->days, "Validity of the certificate and the grant [days from now]")
      ->check(CLI::Range(1, 36500))
      ->capture_default_str();
  add->add_flag("--force", r->force, "Replace NAME's files if it exists");
  return {cmd, [a, init, r, add] {
            if (init->parsed()) return runInit(*a);
            if (add->parsed()) return runAddRole(*r);
            return kExitUsage;
          }};
}

}  // namespace imucal::app
