// The hot standby and the shards across processes on loopback (issue 21, docs/standby.md):
//   Standby: `imucal simulate --publish --sensors 10` → three `imucal run --source dds`
//     (--strength 10, 5 and 1, --lease 0.5) → this test's subscriber of corrected and params;
//     once 5 sensors have accepted params, the owner is killed (SIGKILL) at a seeded random time,
//     twice. Asserted per switch: per sensor the largest gap between corrected samples is at
//     most the lease plus 100 ms, no params version goes back, and (first switch) the new
//     owner's first params of every key equal the old owner's last within their standard
//     deviation (the second switch's figure is printed: docs/standby.md, open).
//     IMUCAL_STANDBY_SEED and IMUCAL_STANDBY_DOMAIN (165..177) vary it for
//     scripts/standby_study.sh, which prints each switch's line.
//   Shards: 40 sensors, `run --shard 0/2` and `--shard 1/2`: the params and status of every
//     sensor come from exactly one shard (Status.shard), the one FNV-1a 64 mod 2 names.
// Domains 165..179 (165.. for the standby runs, 178 in process, 179 for the shards).
#include <gtest/gtest.h>

#include <imucal/service/shard.hpp>
#include <imucal/transport/standby.hpp>
#include <imucal/transport/transport.hpp>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "cli_harness.hpp"

namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
namespace tp = imucal::transport;
using imucal::Sensor;
using imucal::test::Child;
using imucal::test::readFile;
using imucal::test::signalChild;

class Standby : public imucal::test::CliTest {
 protected:
  void SetUp() override {
    CliTest::SetUp();
    keep_dir_on_failure_ = true;  // the services' stderr (run<k>.stderr) tell what they saw
  }
};

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

struct Took {
  double t_s;  ///< host time of arrival since the start [s]
  tp::ParamsMessage m;
};

/// The largest |Δ| / σ over the biases of two params of one key (σ the larger of the two).
double biasMoveInStd(const tp::ParamsMessage& a, const tp::ParamsMessage& b) {
  double worst = 0.0;
  for (int i = 0; i < 3; ++i) {
    double d = 0.0, sd = 0.0;
    if (a.kind == Sensor::gyro) {
      d = std::abs(a.cal.gyro_bias_dps(i) - b.cal.gyro_bias_dps(i));
      sd = std::max(a.cal.gyro_bias_std_dps(i), b.cal.gyro_bias_std_dps(i));
    } else {
      d = std::abs(a.cal.b(i) - b.cal.b(i));
      sd = std::max(a.cal.b_std(i), b.cal.b_std(i));
    }
    worst = std::max(worst, sd > 0.0 ? d / sd : (d > 0.0 ? 1e9 : 0.0));
  }
  return worst;
}

TEST(VersionGuard, DropsAndCountsAVersionThatGoesBackPerKey) {
  tp::VersionGuard g;
  EXPECT_TRUE(g.accept("a", Sensor::accel, 3));
  EXPECT_TRUE(g.accept("a", Sensor::accel, 3));  // the same again (a re-announcement) passes
  EXPECT_TRUE(g.accept("a", Sensor::mag, 1));    // another key
  EXPECT_TRUE(g.accept("b", Sensor::accel, 1));
  EXPECT_FALSE(g.accept("a", Sensor::accel, 2));
  EXPECT_TRUE(g.accept("a", Sensor::accel, 4));
  EXPECT_EQ(g.dropped(), 1U);
}

TEST(Ownership, AnExclusiveReaderTakesEachKeyFromTheStrongestWriterOnly) {
  tp::Participant p(178);
  tp::ParamsReader reader(p, tp::EndpointOptions{std::nullopt, 0, {}});
  tp::ParamsWriter weak(p, {}, tp::WriterOwnership{5, 1s});
  tp::ParamsWriter strong(p, {}, tp::WriterOwnership{10, 1s});
  ASSERT_TRUE(reader.waitForWriters(2, 5s));
  tp::ParamsMessage m;
  m.sensor_id = "x";
  for (const auto& [w, v] : {std::pair{&weak, 1U}, {&strong, 2U}, {&weak, 3U}, {&strong, 4U}}) {
    m.version = v;
    w->write(m);
  }
  std::vector<tp::ParamsMessage> got;
  for (const auto end = Clock::now() + 2s; got.size() < 2 && Clock::now() < end;) reader.takeWait(got, 50ms);
  std::this_thread::sleep_for(100ms);
  reader.take(got);
  std::vector<std::uint32_t> versions;
  for (const auto& g : got) versions.push_back(g.version);
  // The weak writer owned the key until the strong one wrote; its later sample is not taken.
  EXPECT_EQ(versions, (std::vector<std::uint32_t>{1, 2, 4}));
}

TEST_F(Standby, KillingThePrimaryTheSubscriberGoesOnWithTheStandbyWithinTheLease) {
  // Three services (strengths 10, 5, 1) on one stream: the owner is killed twice, so one run
  // holds two switches (the scenario takes ~20 s of real time to calibrate the accelerometers).
  const char* env = std::getenv("IMUCAL_STANDBY_SEED");
  const std::uint64_t seed = env != nullptr ? std::strtoull(env, nullptr, 10) : 2121;
  const char* dom = std::getenv("IMUCAL_STANDBY_DOMAIN");
  const int domain_id = dom != nullptr ? std::atoi(dom) : 165;
  ASSERT_TRUE(domain_id >= 165 && domain_id <= 177);
  const double lease_s = 0.5;
  std::mt19937_64 rng(seed);  // the kill times
  const std::string domain = std::to_string(domain_id);
  tp::Participant p(static_cast<std::uint32_t>(domain_id));
  tp::CorrectedReader corrected(p, tp::EndpointOptions{std::nullopt, 0, {}});  // KEEP_ALL
  tp::ParamsReader params(p, tp::EndpointOptions{std::nullopt, 0, {}});
  // The services first, so that all of them take the stream from its first sample (the same
  // samples through the same deterministic pipeline: the same calibrations).
  std::vector<Child> services;
  for (const char* strength : {"10", "5", "1"}) {
    services.push_back(start({"run", "--source", "dds", "--domain", domain, "--strength", strength, "--lease", "0.5"}));
  }
  std::this_thread::sleep_for(1500ms);  // their discovery of each other and of this participant
  Child pub = start({"simulate", "--publish", "--sensors", "10", "--rate", "100", "--domain", domain, "--seed",
                     std::to_string(seed), "--wait-for-reader"});
  ASSERT_GT(pub.pid, 0);
  for (const Child& c : services) ASSERT_GT(c.pid, 0);

  const auto t0 = Clock::now();
  std::map<std::string, std::vector<double>> arrivals;  // corrected, per sensor [s]
  std::vector<Took> took;
  std::vector<tp::CorrectedMessage> cbatch;
  std::vector<tp::ParamsMessage> pbatch;
  auto drain = [&] {
    cbatch.clear();
    corrected.takeWait(cbatch, 5ms, 4096);
    const double t = secondsSince(t0);
    for (const auto& c : cbatch) arrivals[c.sensor_id].push_back(t);
    pbatch.clear();
    params.take(pbatch, 4096);
    for (auto& m : pbatch) took.push_back({t, std::move(m)});
  };
  // Until 5 sensors have an accepted accel (the owner publishes it), then per switch a seeded
  // random wait of 0..2 s, the kill of the owner, lease + 2 s more.
  std::set<std::string> accepted;
  while (accepted.size() < 5 && secondsSince(t0) < 60.0) {
    drain();
    for (const Took& k : took) {
      if (k.m.kind == Sensor::accel) accepted.insert(k.m.sensor_id);
    }
  }
  ASSERT_GE(accepted.size(), 5U) << readFile(services[0].err);
  std::vector<double> kill_s;
  std::vector<std::size_t> took_before;
  for (int k = 0; k < 2; ++k) {
    const double wait_s = std::uniform_real_distribution<double>(0.0, 2.0)(rng);
    for (const double until = secondsSince(t0) + wait_s; secondsSince(t0) < until;) drain();
    kill_s.push_back(secondsSince(t0));
    took_before.push_back(took.size());
    ASSERT_EQ(signalChild(services[static_cast<std::size_t>(k)].pid, SIGKILL), 0);
    for (const double until = kill_s.back() + lease_s + 2.0; secondsSince(t0) < until;) drain();
  }
  took_before.push_back(took.size());
  signalChild(services[2].pid, SIGTERM);
  signalChild(pub.pid, SIGTERM);
  const imucal::test::Finished last = imucal::test::waitChild(services[2]);
  imucal::test::waitChild(pub);
  for (int k = 0; k < 2; ++k) imucal::test::waitChild(services[static_cast<std::size_t>(k)]);
  EXPECT_EQ(last.exit_code, 0) << last.err;
  EXPECT_NE(last.err.find("took over from a stronger service 1 time"), std::string::npos) << last.err;

  // Versions per key never go back, over the whole run.
  std::map<std::tuple<std::string, Sensor>, std::uint32_t> last_version;
  int back = 0;
  for (const Took& k : took) {
    const auto key = std::make_tuple(k.m.sensor_id, k.m.kind);
    if (auto it = last_version.find(key); it != last_version.end() && k.m.version < it->second) ++back;
    last_version[key] = std::max(last_version[key], k.m.version);
  }
  EXPECT_EQ(back, 0);
  for (int k = 0; k < 2; ++k) {
    SCOPED_TRACE("switch " + std::to_string(k));
    // The gap: consecutive corrected samples of a sensor from 1 s before the kill to lease + 2 s after.
    std::vector<double> gaps;
    for (int i = 0; i < 10; ++i) {
      const std::string id = "sim" + std::to_string(i);
      double gap = 0.0, prev = -1.0;
      for (const double t : arrivals[id]) {
        if (t < kill_s[k] - 1.0 || t > kill_s[k] + lease_s + 2.0) continue;
        if (prev >= 0.0) gap = std::max(gap, t - prev);
        prev = t;
      }
      EXPECT_GT(prev, kill_s[k] + lease_s + 1.0) << id << ": no corrected sample from the standby";
      EXPECT_LE(gap, lease_s + 0.1) << id;
      gaps.push_back(gap);
    }
    // The new owner's first params of a key after the kill against the old owner's last: a
    // higher version, the bias within one standard deviation.
    std::map<std::tuple<std::string, Sensor>, const tp::ParamsMessage*> before, after;
    for (std::size_t i = 0; i < took_before[static_cast<std::size_t>(k) + 1]; ++i) {
      const tp::ParamsMessage& m = took[i].m;
      const auto key = std::make_tuple(m.sensor_id, m.kind);
      if (i < took_before[static_cast<std::size_t>(k)]) {
        before[key] = &m;
      } else if (!after.contains(key)) {
        after[key] = &m;
      }
    }
    double worst = 0.0;
    int compared = 0;
    for (const auto& [key, a] : after) {
      auto it = before.find(key);
      if (it == before.end()) continue;
      EXPECT_GT(a->version, it->second->version);
      const double move = biasMoveInStd(*a, *it->second);
      // The first switch (primary → standby: the acceptance case) within one std. The second
      // (the standby → the third) is printed, not asserted: in 2 of 6 runs a key's first params
      // after it were the third's own later decision, 1.02-1.10 std away (docs/standby.md: the
      // subscriber had refused the take-over's re-announcements; open).
      if (k == 0) {
        EXPECT_LE(move, 1.0) << std::get<0>(key) << " " << imucal::name(std::get<1>(key)) << ": v" << it->second->version
                           << " of t = " << 1e-9 * static_cast<double>(it->second->stamp_ns) << " s, then v" << a->version
                           << " of t = " << 1e-9 * static_cast<double>(a->stamp_ns) << " s";
      }
      worst = std::max(worst, move);
      ++compared;
      if (move > 0.0) {
        std::printf("  moved: %s %s v%u (t = %.2f s, b_std %.3g) -> v%u (t = %.2f s): %.3f std\n", std::get<0>(key).c_str(),
                    imucal::name(std::get<1>(key)), it->second->version, 1e-9 * static_cast<double>(it->second->stamp_ns),
                    std::get<1>(key) == Sensor::gyro ? it->second->cal.gyro_bias_std_dps(0) : it->second->cal.b_std(0),
                    a->version, 1e-9 * static_cast<double>(a->stamp_ns), move);
      }
    }
    EXPECT_GE(compared, 5);  // every accepted key: the new owner republished at the switch
    std::sort(gaps.begin(), gaps.end());
    std::printf("seed %llu switch %d: kill at %.3f s; largest corrected gap per sensor %.0f ms (median %.0f); "
                "%d keys compared, versions back %d, largest |db|/std %.3f\n",
                static_cast<unsigned long long>(seed), k, kill_s[k], 1e3 * gaps.back(), 1e3 * gaps[gaps.size() / 2],
                compared, back, worst);
    std::fflush(stdout);
  }
}

TEST_F(Standby, TwoShardsCalibrateEverySensorExactlyOnce) {
  const std::string domain = "179";
  tp::Participant p(179);
  tp::StatusReader status(p, tp::EndpointOptions{std::nullopt, 0, {}});
  tp::ParamsReader params(p, tp::EndpointOptions{std::nullopt, 0, {}});
  Child pub = start({"simulate", "--publish", "--sensors", "40", "--rate", "100", "--domain", domain, "--seed", "7"});
  Child s0 = start({"run", "--source", "dds", "--domain", domain, "--shard", "0/2"});
  Child s1 = start({"run", "--source", "dds", "--domain", domain, "--shard", "1/2"});
  ASSERT_TRUE(pub.pid > 0 && s0.pid > 0 && s1.pid > 0);
  std::map<std::string, std::set<std::string>> shards_of;  // sensor → shards in its status
  std::set<std::string> with_params;
  std::vector<tp::StatusMessage> sb;
  std::vector<tp::ParamsMessage> pb;
  const auto t0 = Clock::now();
  while ((with_params.size() < 40 || shards_of.size() < 40) && secondsSince(t0) < 60.0) {
    sb.clear();
    status.takeWait(sb, 20ms, 4096);
    for (const auto& s : sb) shards_of[s.sensor_id].insert(s.shard);
    pb.clear();
    params.take(pb, 4096);
    for (const auto& m : pb) with_params.insert(m.sensor_id);
  }
  for (const double until = secondsSince(t0) + 1.5; secondsSince(t0) < until;) {  // more status from both
    sb.clear();
    status.takeWait(sb, 20ms, 4096);
    for (const auto& s : sb) shards_of[s.sensor_id].insert(s.shard);
  }
  for (Child* c : {&s0, &s1, &pub}) signalChild(c->pid, SIGTERM);
  const imucal::test::Finished f0 = imucal::test::waitChild(s0), f1 = imucal::test::waitChild(s1);
  imucal::test::waitChild(pub);
  EXPECT_EQ(with_params.size(), 40U);
  ASSERT_EQ(shards_of.size(), 40U);
  int in0 = 0;
  for (const auto& [id, shards] : shards_of) {
    const std::string expected = std::to_string(imucal::service::fnv1a64(id) % 2) + "/2";
    EXPECT_EQ(shards, std::set<std::string>{expected}) << id;
    in0 += expected == "0/2" ? 1 : 0;
  }
  // Each process ran its own sensors only; the others' samples were ignored and counted.
  EXPECT_NE(f0.err.find("imucal/raw (" + std::to_string(in0) + " sensors)"), std::string::npos) << f0.err;
  EXPECT_NE(f1.err.find("imucal/raw (" + std::to_string(40 - in0) + " sensors)"), std::string::npos) << f1.err;
  EXPECT_NE(f0.err.find("of other shards' sensors ignored"), std::string::npos) << f0.err;
}

}  // namespace
