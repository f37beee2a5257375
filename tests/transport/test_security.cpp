// DDS Security (issue 21, docs/security.md). SecurityConfig: the configuration a participant is
// made with (transport/security.hpp): the receive-buffer request kept with a user's
// CYCLONEDDS_URI unless it sets its own, the Security section last, certificate dates read from
// the DER. SecurityDds, cross-process on loopback with folders made by `imucal security init`
// (skipped when openssl or Cyclone's security plugins are missing): a participant without a
// certificate, or with one of another CA, receives no sample of any imucal topic; a source may
// not write imucal/params; forged params never reach a secured echo; the secured chain
// simulate --publish -> run --source dds -> echo gives the plain chain's calibrations. Domains
// 152..156 and 164.
#include <gtest/gtest.h>

#include <imucal/transport/transport.hpp>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_harness.hpp"

namespace {

namespace fs = std::filesystem;
namespace tp = imucal::transport;
using Json = nlohmann::json;
using namespace std::chrono_literals;

using imucal::test::Child;
using imucal::test::Finished;
using imucal::test::readFile;
using imucal::test::signalChild;
using imucal::test::waitChild;

const std::string kHelper = IMUCAL_TEST_BINARY_DIR "/secure_endpoint_helper";
const std::string kLoopbackUri = "file://" IMUCAL_SOURCE_DIR "/config/cyclonedds-loopback.xml";

// --- the configuration --------------------------------------------------------------------------

/// What Cyclone made of a configuration: the participant is created with Tracing of the config
/// category appended (a later fragment), and the trace's line of `key` returned.
std::string tracedSetting(std::uint32_t domain, const std::string& config, const fs::path& trace, const std::string& key) {
  {
    tp::Participant p(domain, config + ",<CycloneDDS><Domain id=\"any\"><Tracing><Category>config</Category><OutputFile>" +
                                  trace.string() + "</OutputFile></Tracing></Domain></CycloneDDS>");
  }
  std::istringstream in(readFile(trace));
  for (std::string line; std::getline(in, line);) {
    if (line.find("config: " + key + ":") != std::string::npos) return line;
  }
  return "(no line of " + key + " in " + trace.string() + ")";
}

class SecurityConfig : public imucal::test::CliTest {};

TEST_F(SecurityConfig, WithoutCycloneddsUriOrSecurityItIsTheTunedLoopbackConfig) {
  EXPECT_EQ(tp::composeConfig(std::nullopt, std::nullopt), tp::tunedLoopbackConfig());
  EXPECT_EQ(tp::composeConfig(std::string(), std::nullopt), tp::tunedLoopbackConfig());
}

TEST_F(SecurityConfig, AUsersCycloneddsUriKeepsTheReceiveBufferRequestUnlessItSetsItsOwn) {
  const std::optional<std::uint64_t> request = tp::receiveBufferRequest();
  if (!request) GTEST_SKIP() << "/proc/sys/net/core/rmem_max is not readable here";
  const std::string composed = tp::composeConfig(kLoopbackUri, std::nullopt);
  EXPECT_EQ(composed, tp::receiveBufferFragment() + "," + kLoopbackUri);
  // Cyclone applies it (before the fix, CYCLONEDDS_URI alone left the minimum at its default).
  const std::string key = "Domain/Internal/SocketReceiveBufferSize[@min]";
  const std::string kept = tracedSetting(164, composed, file("kept.log"), key);
  EXPECT_EQ(kept.find("default"), std::string::npos) << kept;
  ::setenv("CYCLONEDDS_URI", kLoopbackUri.c_str(), 1);
  EXPECT_EQ(tp::defaultConfig(), composed);
  ::unsetenv("CYCLONEDDS_URI");
  // A user's own setting comes later and wins (64 KiB: granted by any kernel).
  const std::string own = kLoopbackUri +
                          ",<CycloneDDS><Domain id=\"any\"><Internal><SocketReceiveBufferSize min=\"65536B\"/>"
                          "</Internal></Domain></CycloneDDS>";
  const std::string users = tracedSetting(164, tp::composeConfig(own, std::nullopt), file("own.log"), key);
  EXPECT_NE(users.find(": 64 KiB"), std::string::npos) << users;
}

TEST_F(SecurityConfig, TheSecuritySectionComesLastWithTheRolesFiles) {
  const tp::SecurityFiles f = tp::securityFiles("/etc/imucal/sec", "source");
  EXPECT_EQ(f.certificate, fs::path("/etc/imucal/sec/source_cert.pem"));
  EXPECT_EQ(f.private_key, fs::path("/etc/imucal/sec/source_key.pem"));
  EXPECT_EQ(f.permissions, fs::path("/etc/imucal/sec/source_permissions.p7s"));
  EXPECT_EQ(f.governance, fs::path("/etc/imucal/sec/governance.p7s"));
  const std::string fragment = tp::securityConfigFragment(f);
  for (const char* part : {"<IdentityCA>file:/etc/imucal/sec/identity_ca.pem</IdentityCA>",
                           "<IdentityCertificate>file:/etc/imucal/sec/source_cert.pem</IdentityCertificate>",
                           "<PrivateKey>file:/etc/imucal/sec/source_key.pem</PrivateKey>",
                           "<PermissionsCA>file:/etc/imucal/sec/permissions_ca.pem</PermissionsCA>",
                           "<Governance>file:/etc/imucal/sec/governance.p7s</Governance>",
                           "<Permissions>file:/etc/imucal/sec/source_permissions.p7s</Permissions>",
                           "<Library path=\"dds_security_auth\"", "<Library path=\"dds_security_ac\"",
                           "<Library path=\"dds_security_crypto\""}) {
    EXPECT_NE(fragment.find(part), std::string::npos) << part;
  }
  EXPECT_EQ(tp::composeConfig(std::nullopt, f), tp::tunedLoopbackConfig() + "," + fragment);
  EXPECT_EQ(tp::composeConfig(kLoopbackUri, f), tp::composeConfig(kLoopbackUri, std::nullopt) + "," + fragment);
  // An '&' of a path is escaped: the fragment stays XML.
  EXPECT_NE(tp::securityConfigFragment(tp::securityFiles("/a&b", "app")).find("file:/a&amp;b/app_cert.pem"),
            std::string::npos);
  tp::setProcessSecurity(f);
  EXPECT_EQ(tp::defaultConfig(), tp::composeConfig(std::nullopt, f));
  tp::setProcessSecurity(std::nullopt);
  EXPECT_EQ(tp::defaultConfig(), tp::tunedLoopbackConfig());
}

// A self-signed certificate made by `openssl req -x509 -newkey ec -pkeyopt
// ec_paramgen_curve:prime256v1 -nodes -days 36500 -subj /CN=t`: notBefore Dec 21 18:36:57 2026 GMT
// (UTCTime), notAfter Nov 27 18:36:57 2126 GMT (GeneralizedTime, past 2049), as `openssl x509
// -dates` prints them; the Unix times from `date -u -d '...' +%s`.
const char* const kCertificate = R"(-----BEGIN CERTIFICATE-----
MIIBbjCCARWgAwIBAgIUZtDTGFxeIAcCJElHHYmRU1DZAcQwCgYIKoZIzj0EAwIw
DDEKMAgGA1UEAwwBdDAgFw0yNjEyMjExODM2NTdaGA8yMTI2MTEyNzE4MzY1N1ow
DDEKMAgGA1UEAwwBdDBZMBMGByqGSM49AgEGCCqGSM49AwEHA0IABKy0Tgc++AGP
zqfDugFm+G7FK4MA7D0Eg6dvJuhno6zGUChdbuxxZgQfF/ubjHXs9JCtNizO3KOQ
U6pdQNF36TqjUzBRMB0GA1UdDgQWBBRcpQ8dLjfJMUUEHSNCxhgV050EjzAfBgNV
HSMEGDAWgBRcpQ8dLjfJMUUEHSNCxhgV050EjzAPBgNVHRMBAf8EBTADAQH/MAoG
CCqGSM49BAMCA0cAMEQCIFDxiIs/+00dpGyflV1O+SDv2t7KdHT61bmxECe34xRG
AiATxw5JMJS2JQiAQ7hnVNORDqQNBDOb2y+R91TPbgpANw==
-----END CERTIFICATE-----
)";
constexpr std::int64_t kNotBefore = 1797878217;
constexpr std::int64_t kNotAfter = 4951478217;

TEST_F(SecurityConfig, CertificateDatesAreReadFromTheDer) {
  const auto v = tp::certificateValidity(kCertificate);
  ASSERT_TRUE(v) << v.error();
  EXPECT_EQ(v->not_before_s, kNotBefore);
  EXPECT_EQ(v->not_after_s, kNotAfter);
  EXPECT_FALSE(tp::certificateValidity("no certificate here"));
  std::string damaged = kCertificate;
  damaged.replace(damaged.find('\n') + 1, 8, "AAAAAAAA");
  EXPECT_FALSE(tp::certificateValidity(damaged));
}

TEST_F(SecurityConfig, MissingFilesAndDatesOutOfRangeAreNamed) {
  const fs::path d = file("sec");
  fs::create_directories(d);
  for (const char* name : {"identity_ca.pem", "permissions_ca.pem", "governance.p7s", "app_cert.pem", "app_key.pem",
                           "app_permissions.p7s"}) {
    imucal::test::writeFile(d / name, kCertificate);  // a certificate where one is read; any text elsewhere
  }
  const tp::SecurityFiles f = tp::securityFiles(d, "app");
  EXPECT_EQ(tp::securityProblem(f, kNotBefore + 100), std::nullopt);
  const auto early = tp::securityProblem(f, kNotBefore - 1);
  ASSERT_TRUE(early);
  EXPECT_NE(early->find("identity_ca.pem: the identity CA's certificate is not valid before 2026-12-21 18:36:57 UTC"),
            std::string::npos)
      << *early;
  const auto late = tp::securityProblem(f, kNotAfter);
  ASSERT_TRUE(late);
  EXPECT_NE(late->find("expired at 2126-11-27 18:36:57 UTC"), std::string::npos) << *late;
  fs::remove(d / "app_key.pem");
  const auto missing = tp::securityProblem(f, kNotBefore + 100);
  ASSERT_TRUE(missing);
  EXPECT_NE(missing->find((d / "app_key.pem").string() + ": no such file (the role's private key"), std::string::npos)
      << *missing;
  EXPECT_TRUE(tp::roleNameProblem("a b"));
  EXPECT_TRUE(tp::roleNameProblem(""));
  EXPECT_FALSE(tp::roleNameProblem("host-7_b"));
}

// --- across processes ---------------------------------------------------------------------------

/// Two folders made by `imucal security init` (two unrelated sets of CAs) for the whole suite, or
/// the reason the suite is skipped.
struct Folders {
  fs::path root;
  fs::path a;  ///< the deployment's
  fs::path b;  ///< another CA's (an outsider with certificates of its own)
  std::string skip;
};
Folders& folders() {
  static Folders f;
  return f;
}

class SecurityDds : public imucal::test::CliTest {
 public:
  static void SetUpTestSuite() {
    Folders& f = folders();
    f.root = fs::temp_directory_path() / ("imucal_tests." + std::to_string(::getpid()) + ".security");
    fs::remove_all(f.root);
    f.a = f.root / "a";
    f.b = f.root / "b";
    const auto imucal = [&f](const std::vector<std::string>& args) {
      std::vector<std::string> argv{imucal::test::kImucal};
      argv.insert(argv.end(), args.begin(), args.end());
      Child c = imucal::test::spawnChild(argv, {"/dev/null", f.root.string() + ".out", f.root.string() + ".err"});
      return waitChild(c);
    };
    for (const fs::path& d : {f.a, f.b}) {
      const Finished r = imucal({"security", "init", d.string(), "--days", "2"});
      if (r.exit_code != 0) {
        f.skip = "imucal security init failed (openssl missing?): " + r.err;
        return;
      }
    }
    // Identities added later with the CAs of a: a second sensor host, a dashboard.
    for (const auto& [name, like] : {std::pair{"host2", "source"}, std::pair{"dashboard", "app"}}) {
      const Finished r = imucal({"security", "add-role", f.a.string(), name, "--like", like, "--days", "2"});
      EXPECT_EQ(r.exit_code, 0) << r.err;
    }
    try {  // Cyclone's security plugins: a secured participant in this process
      tp::Participant p(164, tp::composeConfig(std::nullopt, tp::securityFiles(f.a, "app")));
    } catch (const tp::Error& e) {
      f.skip = std::string("no secured DDS participant (Cyclone's security plugins libdds_security_auth, _ac, "
                           "_crypto missing?): ") + e.what();
    }
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(folders().root, ec);
    fs::remove(folders().root.string() + ".out", ec);
    fs::remove(folders().root.string() + ".err", ec);
  }

 protected:
  void SetUp() override {
    if (!folders().skip.empty()) GTEST_SKIP() << folders().skip;
    CliTest::SetUp();
    live_.reserve(32);  // start() hands out references into live_
    // The user's loopback CYCLONEDDS_URI: the composition of docs/security.md under test.
    ::setenv("CYCLONEDDS_URI", kLoopbackUri.c_str(), 1);
  }
  void TearDown() override {
    for (Child& p : live_) {
      if (p.pid > 0) {
        signalChild(p.pid, SIGKILL);
        waitChild(p);
      }
    }
    ::unsetenv("CYCLONEDDS_URI");
    if (folders().skip.empty()) CliTest::TearDown();
  }
  /// `imucal args...`, kept to be killed at the end.
  Child& start(const std::vector<std::string>& args) {
    EXPECT_LT(live_.size(), live_.capacity());
    live_.push_back(CliTest::start(args));
    return live_.back();
  }
  /// The helper with args, its stdout and stderr to files of the folder.
  Child& helper(const std::vector<std::string>& args) {
    EXPECT_LT(live_.size(), live_.capacity());
    const std::string k = "helper" + std::to_string(helpers_++);
    std::vector<std::string> argv{kHelper};
    argv.insert(argv.end(), args.begin(), args.end());
    live_.push_back(imucal::test::spawnChild(argv, {"/dev/null", file(k + ".out"), file(k + ".err")}));
    return live_.back();
  }
  static std::vector<std::string> secured(std::vector<std::string> args, const fs::path& dir, const std::string& role) {
    args.insert(args.end(), {"--security", dir.string(), "--role", role});
    return args;
  }
  /// The last params message per "sensor/kind" of a file of JSON lines, and every one seen.
  static std::map<std::string, Json> lastParams(const std::string& text, std::vector<Json>* all = nullptr) {
    std::map<std::string, Json> out;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) {
      if (line.empty() || line[0] != '{') continue;
      const Json j = Json::parse(line);
      if (j.at("topic") != "params") continue;
      out[j.at("sensor_id").get<std::string>() + "/" + j.at("kind").get<std::string>()] = j;
      if (all != nullptr) all->push_back(j);
    }
    return out;
  }
  /// "sensor/kind" -> accepted version, from the summary `imucal run` prints at its end.
  static std::map<std::string, std::uint32_t> summaryVersions(const std::string& err) {
    std::map<std::string, std::uint32_t> out;
    const std::regex sensor_line(R"(^(\w+): \d+ samples(.*)$)");
    const std::regex kind(R"((accel|mag|gyro) (?:collecting|converging|calibrated)[^|]*? v(\d+))");
    std::istringstream in(err);
    for (std::string line; std::getline(in, line);) {
      std::smatch m;
      if (!std::regex_match(line, m, sensor_line)) continue;
      const std::string id = m[1];
      const std::string rest = m[2];
      for (std::sregex_iterator it(rest.begin(), rest.end(), kind), end; it != end; ++it) {
        out[id + "/" + (*it)[1].str()] = static_cast<std::uint32_t>(std::stoul((*it)[2].str()));
      }
    }
    return out;
  }

  std::vector<Child> live_;
  int helpers_ = 0;
};

int exitOf(Child& c) {
  const Finished f = waitChild(c);
  return f.signal != 0 ? 128 + f.signal : f.exit_code;
}

TEST_F(SecurityDds, NoCertificateOrAnotherCasCertificateReceivesNoImucalTopic) {
  const Folders& f = folders();
  const std::string d = "152";
  start(secured({"run", "--source", "dds", "--domain", d}, f.a, "service"));
  start(secured({"simulate", "--publish", "--sensors", "1", "--rate", "100", "--duration", "20", "--domain", d}, f.a,
                "source"));
  helper({d, f.a.string(), "service", "forge", "1", "20"});  // params of an authorised writer
  const std::vector<std::string> topics{"raw", "params", "status", "corrected"};
  // The deployment's own app receives every topic: there is something to receive.
  std::vector<Child*> control;
  for (const std::string& t : topics) {
    control.push_back(&start(secured({"echo", t, "--domain", d, "--count", "1", "--timeout", "10"}, f.a, "app")));
  }
  // So does an app added with `security add-role` (a dashboard).
  control.push_back(&start(secured({"echo", "params", "--domain", d, "--count", "1", "--timeout", "10"}, f.a, "dashboard")));
  for (Child* c : control) EXPECT_EQ(exitOf(*c), 0) << readFile(c->err);
  // Meanwhile, with no certificate or with another CA's: nothing, on any topic.
  std::vector<Child*> outsiders;
  for (const std::string& t : topics) {
    outsiders.push_back(&start({"echo", t, "--domain", d, "--timeout", "3"}));
    outsiders.push_back(&start(secured({"echo", t, "--domain", d, "--timeout", "3"}, f.b, "app")));
  }
  for (Child* c : outsiders) {
    const Finished r = waitChild(*c);
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_EQ(r.out, "");
    EXPECT_NE(r.err.find("nothing received on imucal/"), std::string::npos) << r.err;
  }
}

TEST_F(SecurityDds, BadSecurityOptionsAreUsageErrorsThatNameTheFile) {
  const Folders& f = folders();
  struct Case {
    std::vector<std::string> args;
    std::string says;
  };
  const std::string a = f.a.string();
  const std::vector<Case> cases{
      {{"echo", "params", "--security", file("none").string(), "--role", "app"},
       "--security " + file("none").string() + ": no such folder (make it with `imucal security init"},
      {{"run", "--source", "dds", "--security", a, "--role", "host9"},
       (f.a / "host9_cert.pem").string() + ": no such file (the role's certificate"},
      {{"record", "--source", "ros2:/imu/data_raw", "--out", file("r.csv").string(), "--security", a, "--role", "x"},
       (f.a / "x_cert.pem").string() + ": no such file"},
      {{"simulate", "--publish", "--security", a}, "--security requires --role"},
      {{"echo", "raw", "--role", "app"}, "--role requires --security"},
      {{"echo", "raw", "--security", a, "--role", "a/b"}, "only letters, digits, '_' and '-'"},
      {{"simulate", "--out", file("s.csv").string(), "--security", a, "--role", "source"},
       "not used with --case lab: --security, --role"},
      {{"security", "add-role", a, "new", "--like", "boss"}, "--like: boss not in {"},
  };
  for (const Case& c : cases) {
    const Finished r = run(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args.front() << ": " << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos) << r.err;
  }
  // An existing folder is not overwritten without --force; an existing role neither.
  const Finished again = run({"security", "init", a});
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.err.find("refusing to overwrite the files of " + a), std::string::npos) << again.err;
  const Finished role = run({"security", "add-role", a, "host2", "--like", "source"});
  EXPECT_EQ(role.exit_code, 1);
  EXPECT_NE(role.err.find((f.a / "host2_cert.pem").string()), std::string::npos) << role.err;
  // The keys are their owner's only.
  for (const fs::path& key : {f.a / "service_key.pem", f.a / "host2_key.pem", f.a / "ca" / "identity_ca_key.pem"}) {
    EXPECT_EQ(fs::status(key).permissions() & (fs::perms::group_all | fs::perms::others_all), fs::perms::none)
        << key;
  }
}

// Also the identities `security add-role --like` made: they have the grant of their model.
TEST_F(SecurityDds, OnlyTheServiceMayCreateAParamsWriterAndOnlyASourceARawWriter) {
  const Folders& f = folders();
  const std::string d = "153";
  struct Case {
    const char* role;
    const char* mode;
    int exit_code;
  };
  const std::vector<Case> cases{{"source", "params", 3}, {"app", "params", 3},   {"app", "raw", 3},
                                {"service", "raw", 3},   {"source", "raw", 0},     {"service", "params", 0},
                                {"host2", "raw", 0},     {"host2", "params", 3},   {"dashboard", "raw", 3}};
  std::vector<Child*> runs;
  for (const Case& c : cases) runs.push_back(&helper({d, f.a.string(), c.role, c.mode}));
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const Finished r = waitChild(*runs[i]);
    EXPECT_EQ(r.exit_code, cases[i].exit_code) << cases[i].role << " " << cases[i].mode << ": " << r.err;
    if (cases[i].exit_code == 0) {
      EXPECT_EQ(r.out, "created\n");
    } else {
      EXPECT_EQ(r.out, "");
      EXPECT_NE(r.err.find(std::string("imucal/") + cases[i].mode), std::string::npos) << r.err;
    }
  }
}

TEST_F(SecurityDds, ForgedParamsNeverReachASecuredEchoWhichSeesTheServicesCalibrations) {
  const Folders& f = folders();
  const std::string d = "154";
  Child& run = start(secured({"run", "--source", "dds", "--domain", d}, f.a, "service"));
  // Forgers: version 9999 with a 0.5 g accel bias for sim0..sim2, without a certificate and with
  // another CA's service identity.
  helper({d, "-", "x", "forge", "3", "30"});
  helper({d, f.b.string(), "service", "forge", "3", "30"});
  Child& echo = start(secured({"echo", "params", "--json", "--domain", d}, f.a, "app"));  // until SIGTERM
  Child& sim = start(secured({"simulate", "--publish", "--sensors", "3", "--rate", "100", "--duration", "10",
                              "--domain", d, "--wait-for-reader", "--seed", "1"},
                             f.a, "source"));
  // The forgers work: a plain echo and one of the other CA see the forgery.
  Child& plain = start({"echo", "params", "--json", "--domain", d, "--count", "1", "--timeout", "10"});
  Child& other = start(secured({"echo", "params", "--json", "--domain", d, "--count", "1", "--timeout", "10"}, f.b, "app"));
  for (Child* c : {&plain, &other}) {
    const Finished r = waitChild(*c);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto p = lastParams(r.out);
    ASSERT_EQ(p.size(), 1U) << r.out;
    EXPECT_EQ(p.begin()->second.at("version"), 9999) << r.out;
  }
  EXPECT_EQ(exitOf(sim), 0);
  std::this_thread::sleep_for(500ms);  // the last accepted params reach the echo
  signalChild(run.pid, SIGTERM);
  const Finished service = waitChild(run);
  ASSERT_EQ(service.exit_code, 0) << service.err;
  signalChild(echo.pid, SIGTERM);
  const Finished seen = waitChild(echo);
  EXPECT_EQ(seen.exit_code, 0) << seen.err;
  std::vector<Json> all;
  const auto last = lastParams(seen.out, &all);
  ASSERT_FALSE(all.empty()) << seen.err;
  for (const Json& j : all) {
    EXPECT_LT(j.at("version").get<std::uint32_t>(), 9999U) << j.dump();
    if (j.at("kind") == "accel") {
      EXPECT_NE(j.at("cal").at("b")[0].get<double>(), 0.5) << j.dump();
    }
  }
  // Exactly the service's calibrations: its last accepted version of every key, no other key.
  std::map<std::string, std::uint32_t> accepted;
  for (const auto& [key, version] : summaryVersions(service.err)) {
    if (version > 0) accepted[key] = version;
  }
  ASSERT_FALSE(accepted.empty()) << service.err;
  std::map<std::string, std::uint32_t> echoed;
  for (const auto& [key, j] : last) echoed[key] = j.at("version").get<std::uint32_t>();
  EXPECT_EQ(echoed, accepted) << service.err;
}

TEST_F(SecurityDds, TheSecuredChainGivesThePlainChainsCalibrations) {
  const Folders& f = folders();
  struct Chain {
    std::string domain;
    bool secure;
    Child* run = nullptr;
    Child* sim = nullptr;
  };
  std::vector<Chain> chains{{"155", true}, {"156", false}};
  const auto with = [&f](const Chain& c, std::vector<std::string> args, const char* role) {
    return c.secure ? secured(std::move(args), f.a, role) : args;
  };
  for (Chain& c : chains) {
    c.run = &start(with(c, {"run", "--source", "dds", "--domain", c.domain}, "service"));
    c.sim = &start(with(c,
                        {"simulate", "--publish", "--sensors", "3", "--rate", "100", "--duration", "10", "--domain",
                         c.domain, "--wait-for-reader", "--seed", "1"},
                        "source"));
  }
  for (Chain& c : chains) EXPECT_EQ(exitOf(*c.sim), 0);
  std::this_thread::sleep_for(500ms);
  // Late joiners: the current params of every key (TRANSIENT_LOCAL).
  std::vector<Child*> echoes;
  for (Chain& c : chains) {
    echoes.push_back(&start(with(c, {"echo", "params", "--json", "--domain", c.domain, "--timeout", "2.5"}, "app")));
  }
  std::vector<std::map<std::string, Json>> params;
  for (Child* e : echoes) {
    const Finished r = waitChild(*e);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    params.push_back(lastParams(r.out));
  }
  for (Chain& c : chains) {
    signalChild(c.run->pid, SIGTERM);
    EXPECT_EQ(exitOf(*c.run), 0);
  }
  // Both chains took every raw sample (RELIABLE, the publisher waits for the service) and the
  // pipeline is deterministic: the same calibrations, to the last bit.
  ASSERT_GE(params[1].size(), 2U) << "too few accepted calibrations to compare";
  ASSERT_EQ(params[0].size(), params[1].size());
  for (const auto& [key, plain] : params[1]) {
    ASSERT_EQ(params[0].count(key), 1U) << key;
    const Json& sec = params[0].at(key);
    EXPECT_EQ(sec.at("version"), plain.at("version")) << key;
    EXPECT_EQ(sec.at("cal"), plain.at("cal")) << key;
    EXPECT_EQ(sec.at("quality"), plain.at("quality")) << key;
  }
}

}  // namespace
