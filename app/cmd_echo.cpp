// imucal echo params|status|corrected|raw: a DDS subscriber that prints what it receives, one line
// per message (JSON lines with --json), for users and tests.
#include <imucal/transport/standby.hpp>
#include <imucal/transport/transport.hpp>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <type_traits>

#include "commands.hpp"
#include "dds_cli.hpp"
#include "dds_options.hpp"
#include "json_io.hpp"
#include "stop_signals.hpp"
#include "terminal_text.hpp"

namespace imucal::app {

namespace {

using namespace std::chrono_literals;
namespace tp = transport;

struct EchoArgs {
  std::string topic;
  std::string sensor_id;
  std::uint64_t count = 0;  // 0 = no limit
  bool json = false;
  std::uint32_t domain = 0;
  double timeout_s = 0.0;   // 0 = no timeout
  bool reliable = false;
  SecurityOptions security;  // --security DIR --role NAME
  bool batch = false;       // corrected: read imucal/corrected_batch
  std::size_t max_keys = transport::kDefaultMaxInstances;  // the reader's bound on keys
};

Json calibrationJson(const Calibration& c, Sensor kind) {
  if (kind == Sensor::gyro) {
    return {{"gyro_bias_dps", toJson(c.gyro_bias_dps)},
            {"gyro_scale", toJson(c.gyro_scale)},
            {"gyro_bias_std_dps", toJson(c.gyro_bias_std_dps)},
            {"gyro_scale_std", toJson(c.gyro_scale_std)},
            {"gyro_temp_ref_c", c.gyro_temp_ref_c},
            {"gyro_temp_slope_dps_per_c", toJson(c.gyro_temp_slope_dps_per_c)},
            {"gyro_temp_slope_std_dps_per_c", toJson(c.gyro_temp_slope_std_dps_per_c)}};
  }
  // A and A_std as 3 rows of 3 numbers, as in the params and state files (docs/formats.md); the
  // IDL's A[9] is row-major, the same order read row by row.
  return {{"A", toJson(c.A)},       {"b", toJson(c.b)},         {"radius", c.radius},
          {"A_std", toJson(c.A_std)}, {"b_std", toJson(c.b_std)}};
}
Json qualityJson(const Quality& q) {
  return {{"coverage", q.coverage}, {"residual", q.residual}, {"samples", q.samples}};
}

std::string vecText(const Vec3& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "[%.6g %.6g %.6g]", v.x(), v.y(), v.z());
  return buf;
}
std::string num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}
std::string stampText(std::int64_t ns) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.6f", static_cast<double>(ns) * 1e-9);
  return buf;
}

/// The unit of an accel or mag calibration's bias and residual, as a field-name suffix.
std::string unitSuffix(Sensor k) { return k == Sensor::accel ? "_g" : "_uT"; }

/// " coverage=... residual_<unit>=... samples=..." of an ellipsoid (accel, mag).
std::string qualityText(const Quality& q, Sensor k) {
  return " coverage=" + num(q.coverage) + " residual" + unitSuffix(k) + "=" + num(q.residual) +
         " samples=" + num(q.samples);
}

// --- one line per message ----------------------------------------------------------------------

std::string line(const tp::RawMessage& m, bool json) {
  const Sample& s = m.sample;
  if (json) {
    Json j{{"topic", "raw"}, {"sensor_id", m.sensor_id}, {"stamp_ns", s.t_ns}, {"present", s.present}};
    if (s.has(Channel::accel)) j["accel"] = toJson(s.accel_g);
    if (s.has(Channel::gyro)) j["gyro"] = toJson(s.gyro_dps);
    if (s.has(Channel::mag)) j["mag"] = toJson(s.mag_uT);
    if (s.has(Channel::temp)) j["temperature"] = s.temp_c;
    return dumpJson(j);
  }
  std::string t = "raw " + terminalSafe(m.sensor_id) + " t_s=" + stampText(s.t_ns);
  if (s.has(Channel::accel)) t += " accel_g=" + vecText(s.accel_g);
  if (s.has(Channel::gyro)) t += " gyro_dps=" + vecText(s.gyro_dps);
  if (s.has(Channel::mag)) t += " mag_uT=" + vecText(s.mag_uT);
  if (s.has(Channel::temp)) t += " temp_c=" + num(s.temp_c);
  return t;
}

std::string line(const tp::ParamsMessage& m, bool json) {
  if (json) {
    return dumpJson(Json{{"topic", "params"},
                {"sensor_id", m.sensor_id},
                {"kind", name(m.kind)},
                {"version", m.version},
                {"stamp_ns", m.stamp_ns},
                {"cal", calibrationJson(m.cal, m.kind)},
                {"quality", qualityJson(m.quality)}});
  }
  std::string t = "params " + terminalSafe(m.sensor_id) + " " + name(m.kind) + " v" + std::to_string(m.version);
  if (m.kind == Sensor::gyro) {
    t += " bias_dps=" + vecText(m.cal.gyro_bias_dps) + " scale=" + vecText(m.cal.gyro_scale) +
         " samples=" + num(m.quality.samples);
    if (m.cal.gyro_temp_slope_std_dps_per_c.maxCoeff() > 0.0) {  // a temperature model
      t += " temp_ref_c=" + num(m.cal.gyro_temp_ref_c) + " temp_slope_dps_per_c=" + vecText(m.cal.gyro_temp_slope_dps_per_c);
    }
  } else {
    const std::string u = unitSuffix(m.kind);
    t += " b" + u + "=" + vecText(m.cal.b) + " b_std" + u + "=" + vecText(m.cal.b_std) + " radius=" +
         num(m.cal.radius) + qualityText(m.quality, m.kind);
  }
  return t;
}

std::string line(const tp::StatusMessage& m, bool json) {
  if (json) {
    return dumpJson(Json{{"topic", "status"},
                {"sensor_id", m.sensor_id},
                {"kind", name(m.kind)},
                {"stamp_ns", m.stamp_ns},
                {"state", name(m.state)},
                {"reason", m.reason},
                {"quality", qualityJson(m.quality)},
                {"estimate", calibrationJson(m.estimate, m.kind)},
                {"accepted_version", m.accepted_version},
                {"writer", m.writer},
                {"shard", m.shard},
                {"restarts", m.restarts},
                {"restart", m.restarts == 0 ? Json(nullptr)
                                            : Json{{"stamp_ns", m.restart_stamp_ns},
                                                   {"cause", m.restart_cause},
                                                   {"reason", m.restart_reason}}}});
  }
  return "status " + terminalSafe(m.sensor_id) + " " + name(m.kind) + " " + name(m.state) +
         (m.kind == Sensor::gyro ? " samples=" + num(m.quality.samples) : qualityText(m.quality, m.kind)) +
         " accepted=v" + std::to_string(m.accepted_version) + " (" + terminalSafe(m.reason) + ")" +
         (m.shard.empty() ? std::string() : " shard=" + terminalSafe(m.shard)) +
         (m.restarts == 0 ? std::string()
                          : " restarts=" + std::to_string(m.restarts) + " last=" + terminalSafe(m.restart_cause) +
                                "@" + std::to_string(m.restart_stamp_ns) + "ns (" + terminalSafe(m.restart_reason) + ")");
}

std::string line(const tp::CorrectedMessage& m, bool json) {
  const CorrectedSample& c = m.sample;
  const auto accepted = [&c](Sensor s) { return c.accepted[index(s)]; };
  if (json) {
    Json j{{"topic", "corrected"}, {"sensor_id", m.sensor_id}, {"stamp_ns", c.t_ns}, {"present", c.present}};
    if (c.has(Channel::accel)) {
      j["accel_g"] = toJson(c.accel_g);
      j["accel_unit"] = toJson(c.accel_unit);
      j["accel_accepted"] = accepted(Sensor::accel);
    }
    if (c.has(Channel::gyro)) {
      j["gyro_rad_s"] = toJson(c.gyro_rad_s);
      j["gyro_accepted"] = accepted(Sensor::gyro);
    }
    if (c.has(Channel::mag)) {
      j["mag_uT"] = toJson(c.mag_uT);
      j["mag_unit"] = toJson(c.mag_unit);
      j["mag_accepted"] = accepted(Sensor::mag);
    }
    return dumpJson(j);
  }
  std::string t = "corrected " + terminalSafe(m.sensor_id) + " t_s=" + stampText(c.t_ns);
  auto flag = [](bool a) { return a ? "" : "*"; };
  if (c.has(Channel::accel)) t += " accel_g=" + vecText(c.accel_g) + flag(accepted(Sensor::accel));
  if (c.has(Channel::gyro)) t += " gyro_rad_s=" + vecText(c.gyro_rad_s) + flag(accepted(Sensor::gyro));
  if (c.has(Channel::mag)) t += " mag_uT=" + vecText(c.mag_uT) + flag(accepted(Sensor::mag));
  return t;
}

/// What a reader of Msg takes, as the messages echo prints: a corrected batch is its samples.
template <class Msg>
struct Printed {
  using type = Msg;
  static void append(Msg&& m, std::vector<Msg>& out) { out.push_back(std::move(m)); }
};
template <>
struct Printed<tp::CorrectedBatchMessage> {
  using type = tp::CorrectedMessage;
  static void append(tp::CorrectedBatchMessage&& m, std::vector<tp::CorrectedMessage>& out) {
    for (tp::CorrectedMessage& c : m.samples) out.push_back(std::move(c));
  }
};
/// A params or status message whose version of its key goes back (a writer that lost the
/// ownership, docs/standby.md) is dropped and counted; 0 in a status (none accepted) passes.
template <class Msg>
bool versionOk(tp::VersionGuard& guard, const Msg& m) {
  if constexpr (std::is_same_v<Msg, tp::ParamsMessage>) {
    return guard.accept(m.sensor_id, m.kind, m.version);
  } else if constexpr (std::is_same_v<Msg, tp::StatusMessage>) {
    return m.accepted_version == 0 || guard.accept(m.sensor_id, m.kind, m.accepted_version);
  } else {
    return true;
  }
}

template <class Msg>
int echo(const EchoArgs& a, const char* topic) {
  std::atomic<bool>& stop = installStopSignals();
  if (const int sig = stopSignalSeen().load()) return exitStoppedAtStartup("echo", sig, "nothing received");
  try {
    tp::Participant participant(a.domain);
    tp::EndpointOptions opt;
    if (a.reliable) opt.reliable = true;
    opt.max_instances = a.max_keys;
    tp::Reader<Msg> reader(participant, opt);
    std::uint64_t printed = 0;
    tp::VersionGuard guard;
    struct SayDropped {
      const tp::VersionGuard& g;
      const tp::Reader<Msg>& r;
      std::size_t max_keys;
      ~SayDropped() {
        if (g.dropped() != 0) std::cerr << "imucal echo: " << g.dropped() << " message(s) whose version went back dropped\n";
        if (r.refusedNewKeys() != 0) {
          std::cerr << "imucal echo: " << r.refusedNewKeys() << " message(s) of new keys dropped while " << max_keys
                    << " keys were held (--max-keys)\n";
        }
      }
    } say_dropped{guard, reader, a.max_keys};
    const auto start = std::chrono::steady_clock::now();
    const auto deadline =
        start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                    std::chrono::duration<double>(a.timeout_s));
    std::vector<Msg> taken;
    std::vector<typename Printed<Msg>::type> batch;
    while (!stop.load()) {
      auto slice = std::chrono::nanoseconds(100ms);
      if (a.timeout_s > 0.0) {
        const auto left = deadline - std::chrono::steady_clock::now();
        if (left <= std::chrono::steady_clock::duration::zero()) break;
        slice = std::min<std::chrono::nanoseconds>(slice, left);
      }
      batch.clear();
      taken.clear();
      reader.takeWait(taken, slice);
      for (Msg& m : taken) Printed<Msg>::append(std::move(m), batch);
      for (const auto& m : batch) {
        if (!a.sensor_id.empty() && m.sensor_id != a.sensor_id) continue;
        if (!versionOk(guard, m)) continue;
        std::cout << line(m, a.json) << '\n';
        if (++printed == a.count) break;
      }
      if (!batch.empty()) std::cout.flush();
      if (a.count > 0 && printed >= a.count) return kExitOk;
    }
    if (stop.load()) return kExitOk;
    std::ostringstream why;
    if (printed == 0) {
      why << "nothing received on " << topic << " within " << a.timeout_s << " s (DDS domain "
          << a.domain << (a.sensor_id.empty() ? "" : ", sensor_id " + a.sensor_id)
          << "; matched writers: " << reader.matchedWriters() << ")";
    } else if (a.count > 0) {
      why << "received " << printed << " of " << a.count << " messages on " << topic << " within "
          << a.timeout_s << " s";
    } else {
      return kExitOk;
    }
    std::cerr << "imucal echo: " << why.str() << '\n';
    return kExitFailed;
  } catch (const tp::Error& e) {
    std::cerr << "imucal echo: " << e.what() << '\n';
    return kExitFailed;
  }
}

int runEcho(const EchoArgs& a) {
  if (const int rc = applySecurityOptions(a.security, "echo")) return rc;
  if (a.topic == "raw") return echo<tp::RawMessage>(a, tp::kRawTopic);
  if (a.topic == "params") return echo<tp::ParamsMessage>(a, tp::kParamsTopic);
  if (a.topic == "status") return echo<tp::StatusMessage>(a, tp::kStatusTopic);
  if (a.batch) return echo<tp::CorrectedBatchMessage>(a, tp::kCorrectedBatchTopic);
  return echo<tp::CorrectedMessage>(a, tp::kCorrectedTopic);
}

}  // namespace

Command addEchoCommand(CLI::App& root) {
  auto a = std::make_shared<EchoArgs>();
  CLI::App* cmd = root.add_subcommand(
      "echo",
      "Subscribe to an imucal DDS topic and print each message on one line (JSON lines with "
      "--json): params (accepted calibrations; a late start still receives the current one of "
      "every sensor), status (progress, ~1 Hz per sensor and kind), corrected (corrected vectors, "
      "per sample; a '*' marks a calibration not yet accepted), raw (raw samples). Exits after "
      "--count messages, at --timeout (exit 1 when nothing, or fewer than --count, arrived), or "
      "on Ctrl-C. Uses the loopback Cyclone DDS configuration unless CYCLONEDDS_URI is set; "
      "with --security, DDS Security (docs/security.md).");
  cmd->add_option("topic", a->topic, "params, status, corrected or raw")
      ->required()
      ->check(CLI::IsMember({"params", "status", "corrected", "raw"}));
  cmd->add_option("--sensor-id", a->sensor_id, "Print only this sensor (1..63 bytes)")
      ->check(transport::sensorIdProblem, "1..63 bytes");
  cmd->add_option("--count", a->count, "Exit after this many messages (0: no limit)")
      ->capture_default_str();
  cmd->add_flag("--json", a->json, "One JSON object per line, every field");
  cmd->add_option("--domain", a->domain, "DDS domain id (0..230)")
      ->check(CLI::Range(0U, transport::kMaxDomainId))
      ->capture_default_str();
  cmd->add_option("--timeout", a->timeout_s, "Give up after this many seconds (0: never)")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();
  cmd->add_flag("--reliable", a->reliable,
                "corrected: subscribe RELIABLE (matches only a service that publishes corrected "
                "RELIABLE)");
  cmd->add_option("--max-keys", a->max_keys,
                  "Hold at most this many keys at a time (params and status: sensor id and kind; raw and "
                  "corrected: sensor id; the batch topics: group); messages of new keys beyond are dropped "
                  "and counted (docs/dds.md, a reader's bound on keys)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 24U))
      ->capture_default_str();
  addSecurityOptions(*cmd, a->security, "echo: app");
  cmd->add_flag("--batch", a->batch,
                "corrected: read imucal/corrected_batch (imucal run --corrected batch|both) and print each "
                "sample of each batch as a line of its own, the same line as from imucal/corrected; --count "
                "counts samples");
  return {cmd, [a] {
            if (a->batch && a->topic != "corrected") {
              std::cerr << "imucal echo: --batch is for corrected only\n";
              return kExitUsage;
            }
            return runEcho(*a);
          },
          /*watches_stop=*/true};
}

}  // namespace imucal::app
