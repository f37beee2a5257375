// The hot standby's version rule (Service::seenVersion, takeOver: docs/standby.md) and the
// shards (service/shard.hpp), in process: a primary and a standby that started 30 s later run
// on the same samples; a subscriber that takes the primary's params, then the standby's after
// it takes over, sees versions that only go up and a calibration that moves by less than its
// standard deviation. The FNV-1a hash has its published values and spreads ids evenly; a
// service with a shard ignores the other shard's samples without state.
#include <gtest/gtest.h>

#include <imucal/service/service.hpp>
#include <imucal/service/shard.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "scenario_steps.hpp"

namespace imucal::service {
namespace {

/// What one service publishes, in order.
struct Published {
  Sensor kind;
  Accepted acc;
};
class ListSink final : public ServiceSink {
 public:
  void onParams(const ParamsUpdate& p) override { params.push_back({p.kind, *p.accepted}); }
  void onStatus(const StatusUpdate& s) override { status_versions[index(s.kind)] = s.version; }
  void onCorrected(std::string_view, const CorrectedSample&) override {}
  std::vector<Published> params;
  std::array<std::uint64_t, 3> status_versions{};
};

struct StandbyRun {
  std::vector<Published> subscriber;      ///< what a subscriber of the owner took, in order
  std::size_t primary_before_switch = 0;  ///< of them, the primary's
  std::array<std::uint64_t, 3> standby_own{};  ///< the standby's versions counted by itself
};

/// The primary runs from the first sample, the standby from `standby_from_s`; the primary dies
/// at `kill_s`. rule: the standby is told nothing, the primary's versions, or adopts its
/// calibrations; with either of the two it takes over at the kill.
enum class Rule { none, versions, adopt };

StandbyRun runStandby(double standby_from_s, double kill_s, Rule rule) {
  const bool with_rule = rule != Rule::none;
  const auto steps = scenario(21, 165.0);
  ListSink a_sink, b_sink;
  Service a(ServiceOptions{}, a_sink), b(ServiceOptions{}, b_sink);
  if (rule == Rule::adopt) b.setFollowing(true);  // as transport::ParamsWatch does while a stronger one lives
  StandbyRun r;
  std::size_t a_seen = 0;
  bool switched = false;
  const std::int64_t t0 = steps.front().sample.t_ns;
  for (const auto& st : steps) {
    const double t = static_cast<double>(st.sample.t_ns - t0) * 1e-9;
    if (!switched && t >= kill_s) {
      switched = true;
      r.primary_before_switch = r.subscriber.size();
      b_sink.params.clear();  // what the standby published before was not the owner's: not taken
      if (with_rule) b.takeOver();
    }
    if (!switched) {
      a.update("imu0", st.sample);
      for (; a_seen < a_sink.params.size(); ++a_seen) {
        r.subscriber.push_back(a_sink.params[a_seen]);
        const Published& p = a_sink.params[a_seen];
        if (rule == Rule::versions) b.seenVersion("imu0", p.kind, p.acc.version);
        if (rule == Rule::adopt) b.adopt("imu0", p.kind, p.acc.est, p.acc.version);
      }
    }
    if (t >= standby_from_s) b.update("imu0", st.sample);
    if (switched) {
      for (const Published& p : b_sink.params) r.subscriber.push_back(p);
      b_sink.params.clear();
    }
  }
  for (Sensor k : kSensors) r.standby_own[index(k)] = b.accepted("imu0", k)->version;
  return r;
}

/// Checks the subscriber's view: versions only go up per key, and the standby's first params of
/// a key after the switch are within `ellipsoid_std` (accel, mag bias) and `gyro_std` (gyro bias)
/// of the larger standard deviation of the two from the primary's last; returns the largest move
/// [std] per kind.
std::array<double, 3> checkSwitch(const StandbyRun& r, double ellipsoid_std, double gyro_std) {
  EXPECT_GT(r.primary_before_switch, 3U);
  EXPECT_GT(r.subscriber.size(), r.primary_before_switch);  // the standby published after the switch
  std::array<std::uint64_t, 3> last{};
  std::array<const Accepted*, 3> before{};
  std::array<bool, 3> compared{};
  std::array<double, 3> worst{};
  for (std::size_t i = 0; i < r.subscriber.size(); ++i) {
    const Published& p = r.subscriber[i];
    const std::size_t k = index(p.kind);
    EXPECT_GT(p.acc.version, last[k]) << name(p.kind) << " message " << i;
    last[k] = p.acc.version;
    if (i < r.primary_before_switch) {
      before[k] = &r.subscriber[i].acc;
    } else if (!compared[k] && before[k] != nullptr) {
      compared[k] = true;  // the standby's first after the switch against the primary's last
      const Calibration& x = p.acc.est.cal;
      const Calibration& y = before[k]->est.cal;
      for (int j = 0; j < 3; ++j) {
        const bool gyro = p.kind == Sensor::gyro;
        const double d = gyro ? std::abs(x.gyro_bias_dps(j) - y.gyro_bias_dps(j)) : std::abs(x.b(j) - y.b(j));
        const double sd = gyro ? std::max(x.gyro_bias_std_dps(j), y.gyro_bias_std_dps(j)) : std::max(x.b_std(j), y.b_std(j));
        EXPECT_GT(sd, 0.0);
        EXPECT_LE(d, (gyro ? gyro_std : ellipsoid_std) * sd) << name(p.kind) << " bias axis " << j;
        worst[k] = std::max(worst[k], d / sd);
      }
    }
  }
  for (Sensor k : kSensors) EXPECT_TRUE(compared[index(k)]) << name(k) << ": the standby published nothing after the switch";
  return worst;
}

TEST(Standby, StartedTogetherTheStandbyContinuesAboveThePrimarysVersionsWithTheSameCalibration) {
  // The same deterministic pipeline on the same samples: the very same calibration, at higher
  // versions (told only the versions, not adopting).
  const StandbyRun r = runStandby(0.0, 150.0, Rule::versions);
  const auto worst = checkSwitch(r, 0.0, 0.0);
  for (Sensor k : kSensors) EXPECT_EQ(worst[index(k)], 0.0) << name(k);
}

TEST(Standby, StartedLaterTheStandbysVersionsStillNeverGoBackAndItsCalibrationDoesNotJump) {
  // 30 s later, told only the versions: the ellipsoids agree within one standard deviation; the
  // gyro filter, which started from its prior 30 s later, within 4 (measured: 2.5).
  (void)checkSwitch(runStandby(30.0, 150.0, Rule::versions), 1.0, 4.0);
  // Following the owner (what `imucal run` does, transport::ParamsWatch: it adopts the owner's
  // calibrations and decides nothing itself meanwhile): it goes on with the primary's last,
  // exactly.
  const auto worst = checkSwitch(runStandby(30.0, 150.0, Rule::adopt), 0.0, 0.0);
  for (Sensor k : kSensors) EXPECT_EQ(worst[index(k)], 0.0) << name(k);
}

TEST(Standby, WithoutTheRuleTheLaterStandbysOwnVersionsWouldGoBack) {
  // The property above can fail: the standby that started 30 s later counted fewer versions
  // than the primary published, so its own numbers are below the primary's last.
  const StandbyRun r = runStandby(30.0, 150.0, Rule::none);
  std::array<std::uint64_t, 3> primary_last{};
  for (std::size_t i = 0; i < r.primary_before_switch; ++i) {
    primary_last[index(r.subscriber[i].kind)] = r.subscriber[i].acc.version;
  }
  bool some_back = false;
  for (std::size_t i = r.primary_before_switch; i < r.subscriber.size(); ++i) {
    some_back |= r.subscriber[i].acc.version <= primary_last[index(r.subscriber[i].kind)];
  }
  EXPECT_TRUE(some_back);
}

TEST(Standby, ANewVersionIsAboveTheHighestSeenAndAReannouncementToo) {
  const auto steps = scenario(5, 60.0);
  ListSink sink;
  Service svc(ServiceOptions{}, sink);
  svc.seenVersion("imu0", Sensor::accel, 41);
  svc.seenVersion("imu0", Sensor::accel, 7);  // lower: the highest stays
  svc.seenVersion("imu0", Sensor::mag, Service::kMaxSeenVersion);  // refused: it would overflow uint32
  EXPECT_EQ(svc.seenVersion("imu0", Sensor::accel), 41U);
  EXPECT_EQ(svc.seenVersion("imu0", Sensor::mag), 0U);
  for (const auto& st : steps) svc.update("imu0", st.sample);
  ASSERT_FALSE(sink.params.empty());
  std::array<std::uint64_t, 3> first{};
  for (const Published& p : sink.params) {
    if (first[index(p.kind)] == 0) first[index(p.kind)] = p.acc.version;
  }
  EXPECT_EQ(first[index(Sensor::accel)], 42U);
  EXPECT_EQ(first[index(Sensor::mag)], 1U);
  EXPECT_EQ(sink.status_versions[index(Sensor::accel)], svc.accepted("imu0", Sensor::accel)->version);
  // Taking over: every accepted kind again, one above max(own, seen).
  const std::uint64_t own = svc.accepted("imu0", Sensor::accel)->version;
  svc.seenVersion("imu0", Sensor::accel, own + 10);
  sink.params.clear();
  const std::size_t republished = svc.takeOver();
  EXPECT_EQ(republished, sink.params.size());
  ASSERT_FALSE(sink.params.empty());
  for (const Published& p : sink.params) {
    if (p.kind == Sensor::accel) {
      EXPECT_EQ(p.acc.version, own + 11);
    }
  }
  // After a restore, publishAccepted() re-announces above what another service published.
  const ServiceState saved = svc.saveState();
  ListSink sink2;
  Service again(ServiceOptions{}, sink2);
  ASSERT_FALSE(again.restore(saved).has_value());
  again.seenVersion("imu0", Sensor::accel, own + 100);
  again.publishAccepted();
  for (const Published& p : sink2.params) {
    if (p.kind == Sensor::accel) {
      EXPECT_EQ(p.acc.version, own + 101);
    }
    if (p.kind == Sensor::mag) {
      EXPECT_EQ(p.acc.version, saved.sensors[0].accepted[index(Sensor::mag)].version);
    }
  }
}

// --- shards --------------------------------------------------------------------------------------

TEST(Shard, Fnv1a64HasThePublishedValues) {
  // The reference values of the FNV-1a 64 test suite (Fowler, Noll, Vo).
  EXPECT_EQ(fnv1a64(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(fnv1a64("a"), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(fnv1a64("foobar"), 0x85944171f73967e8ULL);
  // And one of this fleet's ids, by the Python of shard.hpp.
  EXPECT_EQ(fnv1a64("imu0"), 0xee5b54c576d1c35eULL);  // shard 0 of 2
  EXPECT_EQ(ShardFilter::parseShard("0/2").value().owns("imu0"), true);
}

TEST(Shard, TheHashSpreads1000IdsEvenly) {
  for (const std::uint64_t n : {2ULL, 3ULL, 4ULL, 7ULL}) {
    std::vector<int> count(n, 0);
    for (int i = 0; i < 1000; ++i) ++count[fnv1a64("imu" + std::to_string(i)) % n];
    // Chi-square with n − 1 degrees of freedom; below its 0.999 quantile (at most 24.3 for 6
    // degrees) for a uniform hash.
    double chi2 = 0.0;
    const double e = 1000.0 / static_cast<double>(n);
    for (const int c : count) chi2 += (c - e) * (c - e) / e;
    const double q999[] = {0, 10.83, 13.82, 16.27, 18.47, 20.52, 22.46};
    EXPECT_LT(chi2, q999[n - 1]) << n << " shards";
    for (std::uint64_t i = 0; i < n; ++i) {
      auto f = ShardFilter::parseShard(std::to_string(i) + "/" + std::to_string(n));
      ASSERT_TRUE(f.ok());
      int owned = 0;
      for (int j = 0; j < 1000; ++j) owned += f.value().owns("imu" + std::to_string(j)) ? 1 : 0;
      EXPECT_EQ(owned, count[i]);
    }
  }
}

TEST(Shard, OptionErrorsSayWhatIsWrong) {
  const auto err = [](std::string_view t) {
    auto f = ShardFilter::parseShard(t);
    return f.ok() ? std::string() : f.error();
  };
  EXPECT_NE(err("2/2").find("i must be 0..1"), std::string::npos);
  EXPECT_NE(err("0/0").find("n must be 1..65536"), std::string::npos);
  EXPECT_NE(err("1").find("expected i/n"), std::string::npos);
  EXPECT_NE(err("-1/2").find("whole numbers"), std::string::npos);
  EXPECT_NE(err("1/2x").find("whole numbers"), std::string::npos);
  EXPECT_NE(err("a/2").find("whole numbers"), std::string::npos);
  EXPECT_EQ(err("1/2"), "");
  EXPECT_EQ(ShardFilter::parseShard("1/2").value().describe(), "1/2");
  auto g = ShardFilter::parseGlobs("a,,b");
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.error().find("empty pattern"), std::string::npos);
  EXPECT_FALSE(ShardFilter::parseGlobs("").ok());
  auto globs = ShardFilter::parseGlobs("left-*,imu?");
  ASSERT_TRUE(globs.ok());
  EXPECT_EQ(globs.value().describe(), "glob:left-*,imu?");
  EXPECT_TRUE(globs.value().owns("left-3"));
  EXPECT_TRUE(globs.value().owns("imu7"));
  EXPECT_FALSE(globs.value().owns("imu17"));
  EXPECT_FALSE(globs.value().owns("right-3"));
}

TEST(Shard, TheServiceIgnoresOtherShardsBeforeAnyEstimatorAndCountsOnlyItsOwnSensors) {
  const auto steps = scenario(3, 5.0);
  const ShardFilter f = ShardFilter::parseShard("0/2").value();
  std::vector<std::string> mine, theirs;
  for (int i = 0; mine.size() < 3 || theirs.size() < 3; ++i) {
    const std::string id = "imu" + std::to_string(i);
    (f.owns(id) ? mine : theirs).push_back(id);
  }
  ServiceOptions o;
  o.owns = [&f](std::string_view id) { return f.owns(id); };
  o.max_sensors = 3;  // room for this shard's three only
  ListSink sink;
  Service svc(o, sink);
  for (const auto& st : steps) {
    for (int i = 0; i < 3; ++i) {
      svc.update(mine[static_cast<std::size_t>(i)], st.sample);
      svc.update(theirs[static_cast<std::size_t>(i)], st.sample);
    }
  }
  EXPECT_EQ(svc.sensors(), 3U);
  for (const std::string& id : theirs) EXPECT_EQ(svc.pipeline(id), nullptr) << id;
  for (const std::string& id : mine) EXPECT_NE(svc.pipeline(id), nullptr) << id;
  EXPECT_EQ(svc.drops().other_shard, 3 * steps.size());
  EXPECT_EQ(svc.drops().over_cap, 0U);  // ignored, not refused
  EXPECT_EQ(svc.dropped(), 0U);
  // A state with the other shard's sensors restores only this shard's.
  ListSink all_sink;
  Service all(ServiceOptions{}, all_sink);
  for (const auto& st : steps) {
    all.update(mine[0], st.sample);
    all.update(theirs[0], st.sample);
  }
  Service sharded(o, sink);
  ASSERT_FALSE(sharded.restore(all.saveState()).has_value());
  EXPECT_EQ(sharded.sensors(), 1U);
  EXPECT_NE(sharded.pipeline(mine[0]), nullptr);
  // Versions seen for another shard's sensors are not kept.
  sharded.seenVersion(theirs[0], Sensor::accel, 5);
  EXPECT_EQ(sharded.seenVersion(theirs[0], Sensor::accel), 0U);
  sharded.seenVersion(mine[0], Sensor::accel, 5);
  EXPECT_EQ(sharded.seenVersion(mine[0], Sensor::accel), 5U);
}

}  // namespace
}  // namespace imucal::service
