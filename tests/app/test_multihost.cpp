// Issue 21, item 4: several hosts, tested here. Two network namespaces joined by a veth pair
// stand for two hosts: the service (`imucal run --source dds`) runs in host A, and a publisher
// (`imucal simulate --publish`) and subscribers (`imucal echo`) run in host B, every process with
// a Cyclone DDS configuration for its namespace's veth (unicast peers, no multicast; written by
// the test, CYCLONEDDS_URI set for the children only). The chain must work across the pair: the
// late `echo params` in B receives a calibration of every simulated sensor that agrees with the
// simulator's truth (4 sigma), and every corrected sample B receives is the correction of the
// exact raw sample by the calibration in force (the params B received live), or the raw sample
// itself before the first acceptance. A second test runs the same chain with DDS Security
// (`imucal security init`, `--security DIR --role NAME`) and is skipped while that command does
// not exist.
//
// What the test creates and removes: namespaces imucal-<pid>-a and imucal-<pid>-b, a veth pair
// imc<pid>a / imc<pid>b created directly inside them (it never exists in the root namespace),
// 169.254.213.1/30 and .2/30 on it (link-local, meaningful only inside the pair), IPv6 disabled on
// it (where sysctl can) so that its counters count only DDS. Removed by the fixture in every case (RAII; the
// processes still in a namespace are ended by PID first), and stale ones of a dead test process
// by a sweep at start-up. Skipped (GTEST_SKIP, with the reason) when not root, without `ip`, or
// when namespaces cannot be created. docs/deployment.md explains the configuration files.
#include <gtest/gtest.h>

#include <imucal/simulation/scenario.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cli_harness.hpp"

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace std::chrono_literals;

using imucal::test::Child;
using imucal::test::Finished;
using imucal::test::kImucal;
using imucal::test::readFile;
using imucal::test::Redirect;
using imucal::test::signalChild;
using imucal::test::spawnChild;
using imucal::test::waitChild;
using imucal::test::writeFile;

constexpr const char* kNsPrefix = "imucal-";  ///< namespaces imucal-<pid>-a / -b (the sweep's pattern)

/// The `ip` executable of iproute2, or empty when there is none.
std::string findIp() {
  for (const char* p : {"/usr/sbin/ip", "/sbin/ip", "/usr/bin/ip", "/bin/ip"}) {
    if (::access(p, X_OK) == 0) return p;
  }
  return {};
}

/// Runs `ip args...` to its end, its output in files of `dir` (stdin /dev/null).
Finished runIp(const std::string& ip, const std::vector<std::string>& args, const fs::path& dir) {
  std::vector<std::string> argv{ip};
  argv.insert(argv.end(), args.begin(), args.end());
  Child c = spawnChild(argv, {"/dev/null", dir / "ip.stdout", dir / "ip.stderr"});
  return waitChild(c);
}

/// The PIDs of the processes in network namespace ns (`ip netns pids`).
std::vector<pid_t> pidsIn(const std::string& ip, const std::string& ns, const fs::path& dir) {
  std::vector<pid_t> out;
  std::istringstream in(runIp(ip, {"netns", "pids", ns}, dir).out);
  for (long p = 0; in >> p;) {
    if (p > 0) out.push_back(static_cast<pid_t>(p));
  }
  return out;
}

/// Ends every process still in ns (SIGKILL by PID: they are this test's children, or those of a
/// dead run of it) and deletes the namespace, which takes its end of the veth pair, and so the
/// pair, with it.
void removeNamespace(const std::string& ip, const std::string& ns, const fs::path& dir) {
  for (int round = 0; round < 50; ++round) {
    const std::vector<pid_t> pids = pidsIn(ip, ns, dir);
    if (pids.empty()) break;
    for (const pid_t p : pids) {
      if (p != ::getpid()) (void)::kill(p, SIGKILL);
    }
    std::this_thread::sleep_for(20ms);  // reaped by their parent (waitChild) or init
  }
  (void)runIp(ip, {"netns", "del", ns}, dir);
}

/// The start-up sweep: namespaces imucal-<pid>-a/b whose owner process no longer exists (a run
/// killed by a timeout or a crash) are removed.
void sweepStaleNamespaces(const std::string& ip, const fs::path& dir) {
  static const std::regex kName(std::string("^") + kNsPrefix + "([0-9]+)-[ab]$");
  std::istringstream in(runIp(ip, {"netns", "list"}, dir).out);
  for (std::string line; std::getline(in, line);) {
    const std::string name = line.substr(0, line.find(' '));  // "name (id: N)"
    std::smatch m;
    if (!std::regex_match(name, m, kName)) continue;
    const long owner = std::stol(m[1].str());
    if (owner == ::getpid()) continue;
    if (::kill(static_cast<pid_t>(owner), 0) == 0 || errno != ESRCH) continue;  // alive: not ours to touch
    removeNamespace(ip, name, dir);
  }
}

/// The inode of a network namespace file (/run/netns/NAME or /proc/PID/ns/net), 0 if none.
ino_t nsInode(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 ? st.st_ino : 0;
}

/// One host of the pair.
struct Host {
  std::string ns;       ///< network namespace
  std::string veth;     ///< its end of the pair
  std::string address;  ///< IPv4 address on it
  std::string peer;     ///< the other host's address
};

/// Cyclone DDS (0.10) configuration of one host: only its veth, no multicast, unicast discovery
/// of the peers (its own address, for the other processes of the same host, and the other
/// host's), participant indices 0..9 probed at each peer, and the receive-buffer request the
/// project's loopback configuration makes (docs/dds.md) when the kernel allows it. Shown in
/// docs/deployment.md.
std::string cycloneConfig(const Host& h) {
  std::string internal;
  std::ifstream rmem("/proc/sys/net/core/rmem_max");
  std::uint64_t rmem_max = 0;
  if (rmem >> rmem_max && rmem_max > 0) {
    const std::uint64_t req = std::min<std::uint64_t>(4U << 20U, rmem_max);
    internal = "    <Internal>\n      <SocketReceiveBufferSize min=\"" + std::to_string(req) +
               "B\"/>\n    </Internal>\n";
  }
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
         "<CycloneDDS xmlns=\"https://cdds.io/config\">\n"
         "  <Domain id=\"any\">\n"
         "    <General>\n"
         "      <Interfaces>\n"
         "        <NetworkInterface name=\"" + h.veth + "\"/>\n"
         "      </Interfaces>\n"
         "      <AllowMulticast>false</AllowMulticast>\n"
         "    </General>\n"
         "    <Discovery>\n"
         "      <ParticipantIndex>auto</ParticipantIndex>\n"
         "      <MaxAutoParticipantIndex>9</MaxAutoParticipantIndex>\n"
         "      <Peers>\n"
         "        <Peer address=\"" + h.address + "\"/>\n"
         "        <Peer address=\"" + h.peer + "\"/>\n"
         "      </Peers>\n"
         "    </Discovery>\n" +
         internal +
         "  </Domain>\n"
         "</CycloneDDS>\n";
}

/// A veth pair's counters inside its namespace (`ip -s -j link show`).
struct Counters {
  std::uint64_t rx_packets = 0, rx_bytes = 0, tx_packets = 0, tx_bytes = 0;
};

class MultiHost : public imucal::test::CliTest {
 protected:
  void SetUp() override {
    CliTest::SetUp();
    keep_dir_on_failure_ = true;
    live_.reserve(16);  // start() hands out references into live_
    if (::geteuid() != 0) GTEST_SKIP() << "needs root to create network namespaces (euid " << ::geteuid() << ")";
    ip_ = findIp();
    if (ip_.empty()) GTEST_SKIP() << "no `ip` (iproute2) in /usr/sbin, /sbin, /usr/bin or /bin";
    sweepStaleNamespaces(ip_, dir_);
    const std::string pid = std::to_string(static_cast<long>(::getpid()));
    a_ = {kNsPrefix + pid + "-a", "imc" + pid + "a", "169.254.213.1", "169.254.213.2"};
    b_ = {kNsPrefix + pid + "-b", "imc" + pid + "b", "169.254.213.2", "169.254.213.1"};
    for (const Host* h : {&a_, &b_}) {
      const Finished f = runIp(ip_, {"netns", "add", h->ns}, dir_);
      if (f.exit_code != 0) {
        removeAll();
        GTEST_SKIP() << "cannot create network namespace " << h->ns << ": " << f.err;
      }
      created_.push_back(h->ns);
    }
    // The pair is made inside the namespaces: neither end ever exists in the root namespace.
    const std::vector<std::vector<std::string>> steps = {
        {"link", "add", a_.veth, "netns", a_.ns, "type", "veth", "peer", "name", b_.veth, "netns", b_.ns},
        {"-n", a_.ns, "addr", "add", a_.address + "/30", "dev", a_.veth},
        {"-n", b_.ns, "addr", "add", b_.address + "/30", "dev", b_.veth},
        {"-n", a_.ns, "link", "set", "lo", "up"},
        {"-n", b_.ns, "link", "set", "lo", "up"},
        {"-n", a_.ns, "link", "set", a_.veth, "up"},
        {"-n", b_.ns, "link", "set", b_.veth, "up"}};
    for (const auto& s : steps) {
      const Finished f = runIp(ip_, s, dir_);
      if (f.exit_code != 0) {
        std::string cmd = "ip";
        for (const std::string& w : s) cmd += " " + w;
        removeAll();
        GTEST_SKIP() << "cannot set up the namespaces (" << cmd << "): " << f.err;
      }
    }
    // IPv6 off on the pair (router solicitations and the like), so that its counters count DDS;
    // best effort (no sysctl, or no IPv6): the checks below hold either way.
    for (const Host* h : {&a_, &b_}) {
      (void)runIp(ip_, {"netns", "exec", h->ns, "sysctl", "-q", "-w", "net.ipv6.conf." + h->veth + ".disable_ipv6=1"}, dir_);
    }
    writeFile(dir_ / "cyclone-a.xml", cycloneConfig(a_));
    writeFile(dir_ / "cyclone-b.xml", cycloneConfig(b_));
  }

  void TearDown() override {
    removeAll();
    CliTest::TearDown();
  }

  /// Ends our children by PID, then anything left in the namespaces, and deletes them.
  void removeAll() {
    for (Child& p : live_) {
      if (p.pid > 0) {
        signalChild(p.pid, SIGKILL);
        waitChild(p);
      }
    }
    for (const std::string& ns : created_) removeNamespace(ip_, ns, dir_);
    created_.clear();
  }

  /// Starts `imucal args...` in host h (`ip netns exec`, which execs imucal in place: the PID is
  /// imucal's) with CYCLONEDDS_URI naming that host's configuration; stdout and stderr to
  /// <name>.stdout / <name>.stderr of the folder.
  Child& startIn(const Host& h, const std::string& name, const std::vector<std::string>& args) {
    EXPECT_LT(live_.size(), live_.capacity());
    std::vector<std::string> argv{ip_, "netns", "exec", h.ns, kImucal};
    argv.insert(argv.end(), args.begin(), args.end());
    const fs::path config = dir_ / (&h == &a_ ? "cyclone-a.xml" : "cyclone-b.xml");
    live_.push_back(spawnChild(argv, {"/dev/null", dir_ / (name + ".stdout"), dir_ / (name + ".stderr")},
                               {"CYCLONEDDS_URI=file://" + config.string()}));
    procs_.emplace_back(name, &h);
    pids_.push_back(live_.back().pid);
    return live_.back();
  }

  /// Waits for c to end, at most `limit` (a bound against a hang, not a timed assertion); past it
  /// the child is killed and the test fails.
  Finished waitAtMost(Child& c, std::chrono::seconds limit, const std::string& what) {
    const auto end = std::chrono::steady_clock::now() + limit;
    auto ended = [&c] {  // without reaping it: waitChild does
      siginfo_t info{};
      return ::waitid(P_PID, static_cast<id_t>(c.pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == c.pid;
    };
    while (c.pid > 0 && !ended() && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(20ms);
    if (c.pid > 0 && !ended()) {
      ADD_FAILURE() << what << " did not end within " << limit.count() << " s; killed";
      signalChild(c.pid, SIGKILL);
    }
    return waitChild(c);
  }

  /// Checks that the running child is imucal itself (the `ip netns exec` has exec'd) in the
  /// network namespace of its host.
  void expectInItsNamespace(const Child& c, const Host& h, const std::string& what) {
    std::string exe;
    for (int k = 0; k < 250; ++k) {  // polled: at most 5 s for the exec
      std::error_code ec;
      exe = fs::read_symlink("/proc/" + std::to_string(c.pid) + "/exe", ec).string();
      if (exe.find("imucal") != std::string::npos) break;
      std::this_thread::sleep_for(20ms);
    }
    EXPECT_EQ(fs::path(exe).filename(), "imucal") << what << " (pid " << c.pid << ")";
    const ino_t want = nsInode("/run/netns/" + h.ns);
    EXPECT_NE(want, 0U) << h.ns;
    EXPECT_EQ(nsInode("/proc/" + std::to_string(c.pid) + "/ns/net"), want) << what << " is not in " << h.ns;
    EXPECT_NE(nsInode("/proc/self/ns/net"), want) << "the test itself is in " << h.ns;
  }

  Counters counters(const Host& h) {
    const Finished f = runIp(ip_, {"-n", h.ns, "-s", "-j", "link", "show", "dev", h.veth}, dir_);
    EXPECT_EQ(f.exit_code, 0) << f.err;
    const json j = json::parse(f.out, nullptr, false);
    Counters c;
    if (j.is_discarded() || !j.is_array() || j.empty()) {
      ADD_FAILURE() << "ip -s -j link: " << f.out;
      return c;
    }
    const json& s = j[0].at("stats64");
    c.rx_packets = s.at("rx").at("packets").get<std::uint64_t>();
    c.rx_bytes = s.at("rx").at("bytes").get<std::uint64_t>();
    c.tx_packets = s.at("tx").at("packets").get<std::uint64_t>();
    c.tx_bytes = s.at("tx").at("bytes").get<std::uint64_t>();
    return c;
  }

  /// The names of the links in host h's namespace.
  std::set<std::string> linksIn(const Host& h) {
    const Finished f = runIp(ip_, {"-n", h.ns, "-j", "link", "show"}, dir_);
    std::set<std::string> names;
    const json j = json::parse(f.out, nullptr, false);
    if (!j.is_array()) return names;
    for (const json& l : j) names.insert(l.at("ifname").get<std::string>());
    return names;
  }

  /// The chain across the pair; `sec(role)` gives the extra options of a process of that role
  /// (empty for the plain chain).
  /// With `secured`, also a subscriber in B without security, which must receive nothing.
  void runChain(const std::string& domain, bool secured,
                const std::function<std::vector<std::string>(const std::string&)>& sec);

  std::string ip_;
  Host a_, b_;
  std::vector<std::string> created_;
  std::vector<Child> live_;
  std::vector<std::pair<std::string, const Host*>> procs_;
  std::vector<pid_t> pids_;
};

std::vector<json> jsonLines(const fs::path& p) {
  std::vector<json> out;
  std::istringstream in(readFile(p));
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) out.push_back(json::parse(line));
  }
  return out;
}

imucal::Vec3 vec(const json& j) { return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()}; }
imucal::Mat3 mat(const json& j) {
  imucal::Mat3 m;
  for (int r = 0; r < 3; ++r) m.row(r) = vec(j.at(r)).transpose();
  return m;
}

std::vector<std::string> concat(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// The simulated fleet: seeds 2 and 3 of the service scenario at 100 Hz for 12 s. Both seeds'
// accel and mag are accepted by 10 s of that stream (`imucal run --source 'sim?seed=S&rate=100&
// duration=10' --speed max`, measured), so 12 s leaves margin and keeps each test near 15 s.
constexpr int kSensors = 2;
constexpr int kSeed = 2;
constexpr double kRateHz = 100.0;
const std::string kDurationS = "12";

void MultiHost::runChain(const std::string& domain, bool secured,
                         const std::function<std::vector<std::string>(const std::string&)>& sec) {
  const fs::path truth_file = dir_ / "truth.json";
  Child& run = startIn(a_, "run", concat({"run", "--source", "dds", "--domain", domain, "--state",
                                          (dir_ / "state.json").string()}, sec("service")));
  Child& live = startIn(b_, "params_live", concat({"echo", "params", "--json", "--domain", domain}, sec("app")));
  Child& corr = startIn(b_, "corrected", concat({"echo", "corrected", "--json", "--domain", domain}, sec("app")));
  Child& sim = startIn(b_, "simulate",
                       concat({"simulate", "--publish", "--sensors", std::to_string(kSensors), "--seed",
                               std::to_string(kSeed), "--rate", "100", "--duration", kDurationS, "--domain",
                               domain, "--truth", truth_file.string(), "--wait-for-reader"},
                              sec("source")));
  expectInItsNamespace(run, a_, "run");
  expectInItsNamespace(live, b_, "echo params");
  expectInItsNamespace(corr, b_, "echo corrected");
  expectInItsNamespace(sim, b_, "simulate");
  const Finished se = waitAtMost(sim, 60s, "simulate --publish");
  ASSERT_EQ(se.exit_code, 0) << se.err << readFile(dir_ / "run.stderr");
  std::this_thread::sleep_for(500ms);  // the last samples through the service and back

  // A late joiner in B: every current calibration arrives (TRANSIENT_LOCAL) across the pair.
  std::set<std::string> live_keys;
  for (const json& j : jsonLines(dir_ / "params_live.stdout")) {
    live_keys.insert(j.at("sensor_id").get<std::string>() + "/" + j.at("kind").get<std::string>());
  }
  ASSERT_FALSE(live_keys.empty()) << "no params crossed the pair; run: " << readFile(dir_ / "run.stderr");
  Child& late = startIn(b_, "params_late",
                        concat({"echo", "params", "--json", "--domain", domain, "--timeout", "10", "--count",
                                std::to_string(live_keys.size())},
                               sec("app")));
  const Finished le = waitAtMost(late, 30s, "late echo params");
  EXPECT_EQ(le.exit_code, 0) << le.err;
  if (secured) {
    // The same late subscription without a certificate: the calibrations are there (the secured
    // one just got them all), but not for it.
    Child& plain = startIn(b_, "params_plain", {"echo", "params", "--json", "--domain", domain, "--timeout", "3"});
    const Finished ue = waitAtMost(plain, 30s, "unsecured echo params");
    EXPECT_EQ(ue.exit_code, 1) << ue.err;
    EXPECT_EQ(ue.out, "") << "an unsecured participant received params";
  }

  for (Child* c : {&run, &corr, &live}) ASSERT_EQ(signalChild(c->pid, SIGTERM), 0);
  const Finished re = waitAtMost(run, 30s, "run");
  EXPECT_EQ(re.exit_code, 0) << re.err;
  EXPECT_NE(re.err.find("imucal/raw (2 sensors)"), std::string::npos) << re.err;
  const Finished ce = waitAtMost(corr, 30s, "echo corrected");
  EXPECT_EQ(ce.exit_code, 0) << ce.err;
  const Finished pe = waitAtMost(live, 30s, "echo params");
  EXPECT_EQ(pe.exit_code, 0) << pe.err;

  // Everything we started has ended, by PID, and nothing else is left in the namespaces.
  for (const pid_t p : pids_) EXPECT_NE(::kill(p, 0), 0) << "pid " << p << " still exists";
  EXPECT_TRUE(pidsIn(ip_, a_.ns, dir_).empty());
  EXPECT_TRUE(pidsIn(ip_, b_.ns, dir_).empty());

  // The truth: the late joiner's accel and mag of every sensor within 4 sigma of it, and the same
  // version as the last one B saw live.
  const json truth = json::parse(readFile(truth_file));
  std::map<std::string, json> late_params;
  for (const json& j : jsonLines(dir_ / "params_late.stdout")) {
    late_params[j.at("sensor_id").get<std::string>() + "/" + j.at("kind").get<std::string>()] = j;
  }
  std::map<std::string, std::vector<json>> live_params;  // per key, in the order received
  for (const json& j : jsonLines(dir_ / "params_live.stdout")) {
    live_params[j.at("sensor_id").get<std::string>() + "/" + j.at("kind").get<std::string>()].push_back(j);
  }
  for (int i = 0; i < kSensors; ++i) {
    const std::string id = "sim" + std::to_string(i);
    for (const char* kind : {"accel", "mag"}) {
      const std::string key = id + "/" + kind;
      const auto it = late_params.find(key);
      ASSERT_NE(it, late_params.end()) << key << " missing; late echo got:\n" << readFile(dir_ / "params_late.stdout");
      const json& cal = it->second.at("cal");
      const json& t = truth.at("sensors").at(id).at(kind);
      for (int k = 0; k < 3; ++k) {
        const double b = cal.at("b").at(k).get<double>();
        const double sd = cal.at("b_std").at(k).get<double>();
        const double bt = t.at("b").at(k).get<double>();
        EXPECT_GT(sd, 0.0);
        EXPECT_LE(std::abs(b - bt), 4.0 * sd) << key << " axis " << k << ": " << b << " vs " << bt << " (std " << sd << ")";
      }
      ASSERT_FALSE(live_params[key].empty()) << key;
      EXPECT_EQ(it->second.at("version"), live_params[key].back().at("version")) << key;
    }
  }

  // The corrected stream B received: each sample is the service's correction of the exact raw
  // sample (regenerated here from the same seed) by the accel calibration in force, the last one
  // accepted at a stamp before it (the params B received live); before the first acceptance, the
  // raw sample itself. And once calibrated, the spread of |accel| about 1 g is the ideal
  // correction's (truth A, b on the same samples), not the raw's.
  const auto rows = jsonLines(dir_ / "corrected.stdout");
  const auto published = static_cast<std::size_t>(kSensors * kRateHz * std::stod(kDurationS));
  EXPECT_GE(rows.size(), published / 2) << "corrected samples received in B of " << published << " published";
  for (int i = 0; i < kSensors; ++i) {
    const std::string id = "sim" + std::to_string(i);
    imucal::sim::ScenarioOptions so = imucal::sim::defaultServiceScenario();
    so.base.seed = kSeed + i;
    so.base.rate_hz = kRateHz;
    auto gen = imucal::sim::ScenarioGenerator::create(so);
    ASSERT_TRUE(gen);
    std::vector<imucal::Sample> raw;
    const json& ta = truth.at("sensors").at(id).at("accel");
    const imucal::Mat3 a_true = mat(ta.at("A"));
    const imucal::Vec3 b_true = vec(ta.at("b"));
    const std::vector<json>& versions = live_params["sim" + std::to_string(i) + "/accel"];
    int exact = 0, before = 0;
    double ss_c = 0.0, ss_ideal = 0.0, ss_raw = 0.0;
    for (const json& r : rows) {
      if (r.at("sensor_id") != id) continue;
      const std::int64_t t = r.at("stamp_ns").get<std::int64_t>();
      const auto k = static_cast<std::size_t>(std::llround(static_cast<double>(t) * kRateHz / 1e9));
      while (raw.size() <= k) raw.push_back(gen.value().next().sample);
      const imucal::Sample& s = raw[k];
      ASSERT_EQ(s.t_ns, t) << id;
      const imucal::Vec3 got = vec(r.at("accel_g"));
      const json* in_force = nullptr;
      for (const json& v : versions) {
        if (v.at("stamp_ns").get<std::int64_t>() < t) in_force = &v;
      }
      if (in_force == nullptr) {
        EXPECT_FALSE(r.at("accel_accepted").get<bool>()) << id << " at " << t;
        EXPECT_EQ(got, s.accel_g) << id << " at " << t;
        ++before;
        continue;
      }
      EXPECT_TRUE(r.at("accel_accepted").get<bool>()) << id << " at " << t;
      const json& cal = in_force->at("cal");
      const imucal::Vec3 want = mat(cal.at("A")) * (s.accel_g - vec(cal.at("b")));
      EXPECT_LE((got - want).norm(), 1e-12 * (1.0 + want.norm())) << id << " at " << t << " v" << in_force->at("version");
      ++exact;
      ss_c += std::pow(got.norm() - 1.0, 2);
      ss_ideal += std::pow((a_true * (s.accel_g - b_true)).norm() - 1.0, 2);
      ss_raw += std::pow(s.accel_g.norm() - 1.0, 2);
    }
    EXPECT_GE(exact, 50) << id << ": corrected samples after the first accel calibration (" << before << " before)";
    if (exact > 0) {
      const double rms_c = std::sqrt(ss_c / exact), rms_ideal = std::sqrt(ss_ideal / exact);
      std::cout << id << ": " << exact << " corrected samples checked against the accel calibration in force, " << before
                << " before it; rms(|accel| - 1 g) corrected " << rms_c << ", ideal " << rms_ideal << ", raw "
                << std::sqrt(ss_raw / exact) << "\n";
      EXPECT_NEAR(rms_c, rms_ideal, 0.2 * rms_ideal)
          << id << ": rms(|accel| - 1 g) corrected " << rms_c << ", ideal " << rms_ideal << ", raw "
          << std::sqrt(ss_raw / exact);
    }
  }

  // Nothing left the pair: the namespaces hold only lo and their veth end, neither end exists in
  // the root namespace, and what one end sent the other received (IPv6 is off on the pair, so the
  // counters are DDS only): the raw stream B -> A and the corrected stream A -> B.
  EXPECT_EQ(linksIn(a_), (std::set<std::string>{"lo", a_.veth}));
  EXPECT_EQ(linksIn(b_), (std::set<std::string>{"lo", b_.veth}));
  EXPECT_NE(runIp(ip_, {"link", "show", "dev", a_.veth}, dir_).exit_code, 0) << a_.veth << " in the root namespace";
  EXPECT_NE(runIp(ip_, {"link", "show", "dev", b_.veth}, dir_).exit_code, 0) << b_.veth << " in the root namespace";
  const Counters ca = counters(a_), cb = counters(b_);
  EXPECT_EQ(ca.tx_packets, cb.rx_packets);
  EXPECT_EQ(cb.tx_packets, ca.rx_packets);
  EXPECT_EQ(ca.tx_bytes, cb.rx_bytes);
  EXPECT_EQ(cb.tx_bytes, ca.rx_bytes);
  // A raw sample is more than 100 bytes on the wire (13 doubles), a corrected one more (16).
  EXPECT_GT(cb.tx_bytes, 100U * published) << "B -> A";
  EXPECT_GT(ca.tx_bytes, 100U * rows.size()) << "A -> B";
  std::cout << "veth A: tx " << ca.tx_packets << " packets " << ca.tx_bytes << " B, rx " << ca.rx_packets
            << " packets " << ca.rx_bytes << " B; corrected rows in B " << rows.size() << "\n";
}

TEST_F(MultiHost, ServiceInOneNamespaceCalibratesThePublisherOfAnotherOverAVethWithUnicastPeers) {
  runChain("190", /*secured=*/false, [](const std::string&) { return std::vector<std::string>{}; });
}

// The same chain with DDS Security: `imucal security init DIR` (run here in the root namespace;
// it only writes files) and every process with `--security DIR --role` service (run), source
// (simulate) or app (echo). And a subscriber in B without security receives nothing.
TEST_F(MultiHost, SecuredChainAcrossTheVethConvergesAndAnUnsecuredSubscriberGetsNothing) {
  const Finished help = run({"security", "--help"});
  if (help.exit_code != 0) {
    GTEST_SKIP() << "`imucal security --help` failed (exit " << help.exit_code
                 << "): this build has no DDS Security commands";
  }
  const fs::path sec_dir = dir_ / "security";
  const Finished init = run({"security", "init", sec_dir.string()});
  ASSERT_EQ(init.exit_code, 0) << init.err;
  runChain("191", /*secured=*/true, [&](const std::string& role) {
    return std::vector<std::string>{"--security", sec_dir.string(), "--role", role};
  });
}

}  // namespace
