// imucal run [--source sim|replay:FILE|dds|serial:..|mpu9250:..] [--sensor-id ID] [--state FILE]
//            [--reset] [--domain N] [--duration S] [--speed X|max]
//
// The calibration service (issue 4): samples from a source through the online estimators, the
// accepted calibration versioned and applied to every sample, the results to a sink (DDS when
// built with the transport), the state saved to --state and resumed from it.
#include <atomic>
#include <chrono>
#include <climits>
#include <cstdint>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <sstream>

#include <unistd.h>

#include "commands.hpp"
#include "dds_options.hpp"
#include "field_option.hpp"
#include "json_io.hpp"
#include "stop_signals.hpp"
#include "terminal_text.hpp"
#include <imucal/transport/ros_bridge.hpp>
#include <imucal/transport/ros_source.hpp>
#include <imucal/transport/service_bridge.hpp>
#include <imucal/transport/standby.hpp>
#include <imucal/service/run_loop.hpp>
#include <imucal/service/service.hpp>
#include <imucal/service/shard.hpp>
#include <imucal/service/sources.hpp>
#include <imucal/service/state_file.hpp>

namespace imucal::app {

namespace {

std::atomic<service::RunStop*> g_stop{nullptr};

extern "C" void onRunSignal(int /*sig*/) {
  if (service::RunStop* s = g_stop.load()) s->stop();  // an atomic store and the source's stop()
}

struct RunArgs {
  std::string source = "sim";
  std::string sensor_id = "imu0";
  bool sensor_id_given = false;  ///< --sensor-id was on the command line (ros2: else the frame_id)
  std::string state;
  bool reset = false;
  int domain = 0;
  double duration_s = 0.0;
  std::string speed = "1";
  FieldOptions field;  // --field, --field-ned, --location, --date (field_option.hpp)
  double forgetting_s = 0.0;
  double save_interval_s = 1.0;
  double checkpoint_s = 30.0;
  bool reliable_corrected = false;
  std::string corrected = "sample";  ///< --corrected sample|batch|both|none (transport::CorrectedOutput)
  double batch_ms = 0.0;             ///< --batch-ms: the longest a corrected batch is held [ms]
  std::string full_scale;      ///< "accel=16,gyro=2000,mag=4900" (any of them) [g, deg/s, uT]
  std::size_t max_sensors = 1024;
  double sensor_idle_s = -1.0;  ///< < 0: the defaults (300 s without a calibration, never with one)
  bool ros = false;             ///< also publish the ROS 2 topics (transport/ros_bridge.hpp)
  std::optional<std::string> ros_namespace;  ///< --ros-namespace (default /imucal/{sensor_id})
  std::optional<std::string> frame_id;       ///< --frame-id (default {sensor_id})
  SecurityOptions security;                  ///< --security DIR --role NAME (dds_options.hpp)
  std::int32_t strength = 0;  ///< --strength: OWNERSHIP_STRENGTH of the writers (docs/standby.md)
  double lease_s = 1.0;       ///< --lease: their liveliness lease [s]
  std::string shard;          ///< --shard i/n (service/shard.hpp)
  std::string sensors;        ///< --sensors GLOB[,GLOB...]
};

/// Parses --full-scale "accel=16,gyro=2000,mag=4900" (any of the three, in any order) into fs;
/// why it cannot, or nothing.
std::optional<std::string> parseFullScale(const std::string& text, service::FullScale& fs) {
  std::istringstream in(text);
  for (std::string item; std::getline(in, item, ',');) {
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq);
    double* dst = key == "accel" ? &fs.accel_g : key == "gyro" ? &fs.gyro_dps : key == "mag" ? &fs.mag_uT : nullptr;
    if (eq == std::string::npos || dst == nullptr) {
      return "--full-scale '" + text + "': expected accel=G,gyro=DPS,mag=UT (any of them)";
    }
    try {
      std::size_t used = 0;
      const std::string v = item.substr(eq + 1);
      *dst = std::stod(v, &used);
      if (used != v.size()) throw std::invalid_argument("");
    } catch (const std::exception&) {
      return "--full-scale '" + text + "': " + key + " is not a number";
    }
  }
  return std::nullopt;
}

int fail(const std::string& msg, int code = kExitFailed) {
  std::cerr << "imucal run: " << msg << '\n';
  return code;
}

/// A SIGINT/SIGTERM received since main() began, checked around the slow start-up steps (state
/// load, DDS participant): the run ends before its loop, with the state file as it was.
int stoppedAtStartup(int sig) { return exitStoppedAtStartup("run", sig, "state untouched"); }

const char* shortState(OnlineState s) {
  return s == OnlineState::calibrated ? "calibrated" : (s == OnlineState::converging ? "converging" : "collecting");
}

std::string sensorLine(const service::SensorSummary& m) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os << terminalSafe(m.id) << ": " << m.samples << " samples";  // also drawn by stdio (LiveLine)
  if (m.present[0]) {
    os.precision(0);
    os << " | accel " << shortState(m.state[0]) << " cov " << 100 * m.accel_coverage << "%";
    os.precision(3);
    os << " res " << m.accel_residual << " g v" << m.version[0];
    if (m.restarts[0] > 0) os << " restarts " << m.restarts[0];
  }
  if (m.present[2]) {
    os.precision(0);
    os << " | mag " << shortState(m.state[2]) << " cov " << 100 * m.mag_coverage << "%";
    os.precision(2);
    os << " res " << m.mag_residual << " uT v" << m.version[2];
    if (m.restarts[2] > 0) os << " restarts " << m.restarts[2];
  }
  if (m.present[1]) os << " | gyro " << shortState(m.state[1]) << " v" << m.version[1];
  if (m.nonfinite > 0) os << " | " << m.nonfinite << " with NaN/inf rejected";
  if (m.out_of_range > 0) os << " | " << m.out_of_range << " with values out of range left out";
  return os.str();
}

/// The exit summary's lines on the latest restart of each estimator that restarted.
std::string restartLines(const service::SensorSummary& m) {
  std::string out;
  for (Sensor k : {Sensor::accel, Sensor::mag}) {
    const auto& r = m.last_restart[index(k)];
    if (!r) continue;
    char t[48];
    std::snprintf(t, sizeof t, "%.3f", static_cast<double>(r->t_ns) * 1e-9);
    out += "  " + terminalSafe(m.id) + " " + name(k) + ": " + std::to_string(m.restarts[index(k)]) +
           (m.restarts[index(k)] == 1 ? " restart" : " restarts") + ", the latest at t = " + t + " s (" +
           name(r->cause) + "): " + terminalSafe(r->reason) + "\n";
  }
  return out;
}

/// The live status on a terminal: one line per sensor (an aggregate beyond 8 sensors), redrawn.
class LiveLine {
 public:
  void draw(const service::Service& svc) {
    const auto sum = svc.summary();
    std::string text;
    if (lines_ > 0) text += "\x1b[" + std::to_string(lines_) + "F";  // back to the first line
    int n = 0;
    if (sum.size() <= 8) {
      for (const auto& m : sum) {
        text += "\x1b[2K" + sensorLine(m) + "\n";
        ++n;
      }
    } else {
      std::size_t cal[3] = {0, 0, 0};
      std::int64_t samples = 0;
      for (const auto& m : sum) {
        samples += m.samples;
        for (int k = 0; k < 3; ++k) cal[k] += m.state[static_cast<std::size_t>(k)] == OnlineState::calibrated ? 1 : 0;
      }
      text += "\x1b[2K" + std::to_string(sum.size()) + " sensors, " + std::to_string(samples) +
              " samples; calibrated: accel " + std::to_string(cal[0]) + ", mag " + std::to_string(cal[2]) +
              ", gyro " + std::to_string(cal[1]) + "\n";
      n = 1;
    }
    std::fputs(text.c_str(), stderr);
    std::fflush(stderr);
    lines_ = n;
  }

  /// Removes the live lines (the exit summary takes their place).
  void clear() {
    if (lines_ == 0) return;
    std::fputs(("\x1b[" + std::to_string(lines_) + "F\x1b[J").c_str(), stderr);
    lines_ = 0;
  }

 private:
  int lines_ = 0;
};

int runRun(const RunArgs& a) {
  if (const int rc = applySecurityOptions(a.security, "run")) return rc;  // before any DDS participant
  double speed = 0.0;
  if (a.speed != "max") {
    try {
      std::size_t used = 0;
      speed = std::stod(a.speed, &used);
      if (used != a.speed.size() || !(speed > 0.0) || !std::isfinite(speed)) throw std::invalid_argument("");
    } catch (const std::exception&) {
      return fail("--speed '" + a.speed + "' must be a positive number or max", kExitUsage);
    }
  }

  service::ServiceOptions so;
  so.online.forgetting_time_s = a.forgetting_s;
  auto field = resolveField(a.field, std::cerr);
  if (!field) return fail(field.error(), kExitUsage);
  if (field.value()) {
    so.online.mag_radius = field.value()->magnitude_uT;
    so.mag_field_uT = field.value()->magnitude_uT;
    std::cerr << "imucal run: magnetometer radius: " << field.value()->note << '\n';
  }

  if (!a.full_scale.empty()) {
    if (auto why = parseFullScale(a.full_scale, so.full_scale)) return fail(*why, kExitUsage);
  }
  so.max_sensors = a.max_sensors;
  if (a.sensor_idle_s >= 0.0) {
    so.idle_uncalibrated_s = a.sensor_idle_s;
    so.idle_calibrated_s = a.sensor_idle_s;
  }
  so.on_notice = [](const std::string& what) { std::cerr << "imucal run: " << what << '\n'; };
  service::ShardFilter shard;  // --shard / --sensors: the sensors this process runs
  if (!a.shard.empty() || !a.sensors.empty()) {
    if (!a.shard.empty() && !a.sensors.empty()) return fail("--shard and --sensors exclude each other", kExitUsage);
    auto parsed = a.shard.empty() ? service::ShardFilter::parseGlobs(a.sensors) : service::ShardFilter::parseShard(a.shard);
    if (!parsed) return fail(parsed.error(), kExitUsage);
    shard = std::move(parsed).value();
    so.owns = [&shard](std::string_view id) { return shard.owns(id); };
  }

  if (auto why = so.validate()) return fail(*why, kExitUsage);

  // --ros: the ROS 2 topics next to imucal/* (docs/ros2.md).
  transport::RosSinkOptions ros_out;
  if (!a.ros && (a.ros_namespace || a.frame_id)) {
    return fail(std::string(a.ros_namespace ? "--ros-namespace" : "--frame-id") + " needs --ros", kExitUsage);
  }
  if (a.ros_namespace) ros_out.ros_namespace = *a.ros_namespace;
  if (a.frame_id) ros_out.frame_id = *a.frame_id;
  if (auto why = transport::RosSinkOptions{ros_out.ros_namespace, "{sensor_id}", {}, {}}.validate()) {
    return fail("--ros-namespace: " + *why, kExitUsage);
  }
  if (ros_out.frame_id.empty()) return fail("--frame-id: the frame id is empty", kExitUsage);
  ros_out.on_notice = [](const std::string& what) { std::cerr << "imucal run: " << what << '\n'; };

  const std::optional<transport::CorrectedOutput> corrected_out = transport::parseCorrectedOutput(a.corrected);
  if (!corrected_out) return fail("--corrected '" + a.corrected + "': expected sample, batch, both or none", kExitUsage);
  const bool batched = *corrected_out == transport::CorrectedOutput::batch || *corrected_out == transport::CorrectedOutput::both;
  if (a.batch_ms > 0.0 && !batched) return fail("--batch-ms needs --corrected batch or both", kExitUsage);

  // The source's specification, parsed once; sim and replay are paced here, by --speed.
  const bool dds_source = a.source == "dds";
  // ros2:IMU[,MAG]: a ROS 2 driver over DDS (transport/ros_source.hpp), not in service::openSource.
  const bool ros_source = a.source.rfind("ros2:", 0) == 0;
  transport::RosSourceOptions ros_in;
  service::SourceSpec spec;
  if (ros_source) {
    if (auto why = transport::parseRosSourceSpec(std::string_view(a.source).substr(5), ros_in)) return fail(*why, kExitUsage);
    ros_in.domain = static_cast<std::uint32_t>(a.domain);
    if (a.sensor_id_given) ros_in.sensor_id = a.sensor_id;
    ros_in.on_notice = [](const std::string& what) { std::cerr << "imucal run: " << what << '\n'; };
  } else if (!dds_source) {
    auto parsed = service::parseSourceSpec(a.source);
    if (!parsed) {
      std::string why = parsed.error();
      if (why.rfind("unknown source", 0) == 0) {
        why += "; run also takes dds (every sensor_id on imucal/raw) and ros2:IMU_TOPIC[,MAG_TOPIC] (a ROS 2 driver)";
      }
      return fail(why, kExitUsage);
    }
    spec = std::move(parsed).value();
    if (spec.kind == "sim" || spec.kind == "replay") spec.params.try_emplace("realtime", "0");
  }

  if (const int sig = stopSignalSeen().load()) return stoppedAtStartup(sig);
  // The state file first: a bad one, or one that cannot be written, stops the command before
  // anything is written.
  if (spec.kind == "replay") {
    if (std::string why = outputClash({{"the replay file", spec.target}}, {{"--state", a.state}}); !why.empty()) {
      return fail(why, kExitUsage);
    }
  }
  std::optional<service::StateLock> state_lock;  // held until the run returns: one process per state file
  if (!a.state.empty()) {
    if (auto why = service::checkStateWritable(a.state)) return fail("--state " + a.state + ": cannot save the state: " + *why);
    auto locked = service::StateLock::acquire(a.state);
    if (!locked) return fail("--state " + locked.error());
    state_lock.emplace(std::move(locked).value());
  }
  std::optional<service::ServiceState> resumed;
  if (!a.state.empty() && !a.reset) {
    std::vector<std::string> notes;  // a compact state's save cut short or stale journal, left out
    auto loaded = service::loadStateFile(a.state, &notes);
    for (const std::string& n : notes) std::cerr << "imucal run: note: " << terminalSafe(n) << "\n";
    if (!loaded) {
      return fail("cannot resume: " + loaded.error() +
                  "\n  the file is left as it is; if it is the state of an earlier run, --reset starts from scratch "
                  "and overwrites it (check that --state names a state file, not a recording)");
    }
    resumed = std::move(loaded).value();
  }

  if (const int sig = stopSignalSeen().load()) return stoppedAtStartup(sig);
  std::unique_ptr<hw::SampleSource> src;
  if (ros_source) {
    auto opened = transport::RosSource::open(ros_in);
    if (!opened) return fail(opened.error().describe());
    src = std::move(opened).value();
  } else if (!dds_source) {
    auto opened = service::openSource(spec);
    if (!opened) return fail(opened.error().message, opened.error().usage ? kExitUsage : kExitFailed);
    src = std::move(opened).value();
  }

  // DDS: one participant (the transport's configuration: the repository's loopback one unless
  // CYCLONEDDS_URI says otherwise), the three writers and, for --source dds, the raw reader.
  std::optional<transport::Participant> participant;
  std::optional<transport::DdsSink> dds_sink;
  std::optional<transport::RosSink> ros_sink;  // forwards to dds_sink
  std::optional<transport::RawReader> raw_reader;
  std::optional<transport::RawBatchReader> raw_batch_reader;  // imucal/raw_batch, read with imucal/raw
  const std::size_t raw_keys = 4 * so.max_sensors;  // each raw reader's bound on keys
  std::optional<transport::ParamsWatch> params_watch;  // the versions of a standby (docs/standby.md)
  try {
    participant.emplace(static_cast<std::uint32_t>(a.domain));
    // Batched writes: the loops flush after every batch of samples (every sample when paced), so
    // a burst of corrected samples leaves in few datagrams (docs/dds.md).
    transport::setWriteBatching(true);
    const transport::WriterOwnership ownership{
        a.strength, std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::duration<double>(a.lease_s))};
    // A shard's batches under a group of its own: the batch topic is EXCLUSIVE per group, so two
    // shards on one group would hide each other's; a primary and its standby share theirs.
    const std::string batch_group =
        shard.describe().empty() ? std::string(transport::kDefaultBatchGroup) : ("shard " + shard.describe()).substr(0, 63);
    dds_sink.emplace(*participant, transport::DdsSinkOptions{
                                       .reliable_corrected = a.reliable_corrected,
                                       .corrected = *corrected_out,
                                       .batch_hold = std::chrono::microseconds(std::llround(a.batch_ms * 1e3)),
                                       .batch_group = batch_group,
                                       .clock_ns = {},
                                       .ownership = ownership});
    dds_sink->setShard(shard.describe());
    if (a.ros) ros_sink.emplace(*participant, *dds_sink, ros_out);
    if (dds_source) {
      // At most 4 x --max-sensors sensor ids (and batch groups) held by each reader: a peer
      // inventing ids costs a bounded amount of memory (docs/dds.md, a reader's bound on keys).
      transport::EndpointOptions bounded;
      bounded.max_instances = raw_keys;
      raw_reader.emplace(*participant, bounded);
      raw_batch_reader.emplace(*participant, bounded);
    }
    params_watch.emplace(*participant, *dds_sink, a.strength, 12 * so.max_sensors);  // 3 kinds, 4 x the ids
    params_watch->on_notice = [](const std::string& what) { std::cerr << "imucal run: " << what << '\n'; };
  } catch (const std::exception& e) {
    return fail(std::string("DDS (domain ") + std::to_string(a.domain) + "): " + e.what());
  }
  if (const int sig = stopSignalSeen().load()) return stoppedAtStartup(sig);
  service::Service svc(so, ros_sink ? static_cast<service::ServiceSink&>(*ros_sink) : *dds_sink);
  if (ros_sink) ros_sink->attach(svc);  // its gyro noise: the stillness detector's
  if (resumed) {
    if (auto why = svc.restore(*resumed)) {
      return fail("cannot resume from " + a.state + ": " + *why +
                  "\n  the file is left as it is; --reset starts from scratch and overwrites it");
    }
    std::ostringstream os;
    os << "resumed from " << a.state << ":";
    for (const auto& m : svc.summary()) {
      os << " " << m.id << " (" << m.samples << " samples; accel v" << m.version[0] << ", gyro v" << m.version[1]
         << ", mag v" << m.version[2] << ")";
    }
    std::cerr << "imucal run: " << os.str() << '\n';
    params_watch->poll(svc, std::chrono::nanoseconds::zero());  // what another service published already
    svc.publishAccepted();
    svc.flush();
  }

  service::RunStop stop;
  if (src) stop.attach(src.get());
  g_stop.store(&stop);
  struct ClearStop {
    ~ClearStop() { g_stop.store(nullptr); }
  } clear_stop;  // declared first: cleared after the handlers are restored
  const ScopedStopSignals signals(onRunSignal);
  // A signal before this handler took over (from here on it stops the loop, which saves).
  if (const int sig = stopSignalSeen().load()) return stoppedAtStartup(sig);

  service::RunLoopOptions lo;
  lo.speed = ros_source ? 0.0 : speed;  // a live ROS stream is never paced
  lo.duration_s = a.duration_s;
  lo.sensor_id = a.sensor_id;
  lo.state_path = a.state;
  lo.save_interval_s = a.save_interval_s;
  lo.checkpoint_s = a.checkpoint_s;
  lo.on_notice = [](const std::string& what) { std::cerr << "imucal run: " << what << '\n'; };
  lo.on_poll = [&params_watch](service::Service& running) { params_watch->poll(running); };
  LiveLine live;
  if (::isatty(STDERR_FILENO) == 1) {
    lo.on_tick = [&live](const service::Service& running, bool final) {
      if (final) {
        live.clear();
      } else {
        live.draw(running);
      }
    };
  }
  // A held corrected batch waits at most --batch-ms (the DDS loop's idle tick is at most that).
  const auto tick = std::chrono::microseconds(a.batch_ms > 0.0 ? std::min<long long>(5000, std::llround(a.batch_ms * 1e3)) : 5000);
  const service::RunLoopResult res = src ? service::runSourceLoop(svc, *src, lo, stop) : transport::runDdsLoop(svc, *raw_reader, lo, stop, raw_batch_reader ? &*raw_batch_reader : nullptr, tick);
  dds_sink->sendHeld();
  for (const auto& m : svc.summary()) std::cerr << sensorLine(m) << '\n' << restartLines(m);
  std::cerr << "imucal run: " << counted(res.samples, "sample") << " from "
            << (src ? src->describe() : "imucal/raw (" + std::to_string(svc.sensors()) + " sensors)");
  if (src) std::cerr << "; " << service::describeDrops(src->status());
  if (const service::ServiceDrops& d = svc.drops(); d.samples() != 0 || d.expired != 0) {
    if (d.no_stamp != 0) std::cerr << "; " << d.no_stamp << " without a time stamp dropped";
    if (d.bad_stamp != 0) std::cerr << "; " << d.bad_stamp << " with a stamp beyond +-2^62 ns dropped";
    if (d.bad_id != 0) std::cerr << "; " << d.bad_id << " with a bad sensor id dropped";
    if (d.over_cap != 0) std::cerr << "; " << d.over_cap << " of new ids beyond --max-sensors " << so.max_sensors << " refused";
    if (d.expired != 0) std::cerr << "; " << counted(d.expired, "idle sensor") << " forgotten";
  }
  if (raw_reader) {
    const std::uint64_t refused = raw_reader->refusedNewKeys() + raw_batch_reader->refusedNewKeys();
    if (refused != 0) {
      std::cerr << "; " << counted(refused, "DDS sample") << " of new keys dropped while " << raw_keys
                << " sensor ids or batch groups were held (4 x --max-sensors)";
    }
  }
  if (svc.drops().other_shard != 0) std::cerr << "; " << svc.drops().other_shard << " of other shards' sensors ignored";
  if (params_watch->takeOvers() != 0) {
    std::cerr << "; took over from a stronger service " << counted(params_watch->takeOvers(), "time")
              << " (calibrations published again above its versions)";
  } else if (params_watch->quiet()) {
    std::cerr << "; standby: a stronger service publishes params and status";
  }
  if (dds_sink->errors() != 0) std::cerr << "; " << dds_sink->errors() << " DDS write errors (first: " << dds_sink->firstError() << ")";
  if (ros_sink) {
    const transport::RosSinkCounters& rc = ros_sink->counters();
    std::cerr << "; ROS: " << counted(rc.imu, "Imu") << ", " << counted(rc.mag, "MagneticField") << ", "
              << counted(rc.calibrations, "Calibration") << " written";
    if (rc.unread != 0) std::cerr << " (" << rc.unread << " not made: no subscriber)";
    if (rc.bad_stamp != 0) std::cerr << ", " << rc.bad_stamp << " with a stamp beyond ROS time (2038) not published";
    if (rc.errors != 0) std::cerr << ", " << rc.errors << " DDS write errors (first: " << ros_sink->firstError() << ")";
  }
  if (!a.state.empty() && res.ok) std::cerr << "; state saved to " << a.state << " (" << counted(res.saves, "save") << ")";
  if (res.failed_saves != 0) std::cerr << "; " << counted(res.failed_saves, "failed state save");
  if (res.stopped) std::cerr << " (stopped by a signal)";
  if (res.largest_gap_ns > 1'000'000'000) {  // worth a word at any IMU rate
    std::cerr << "; the stamps jump " << static_cast<double>(res.largest_gap_ns) * 1e-9 << " s after t = "
              << static_cast<double>(res.gap_after_ns) * 1e-9 << " s (a pause, or a corrupt stamp)";
  }
  std::cerr << '\n';
  if (!res.ok) return fail(res.error);
  // A recording that gave nothing to calibrate failed, like an empty file (issue 17).
  if (spec.kind == "replay" && !res.stopped && res.samples <= svc.dropped()) {
    return fail(src->describe() + ": no usable sample (" + service::describeDrops(src->status()) + ")");
  }
  return kExitOk;
}

}  // namespace

Command addRunCommand(CLI::App& root) {
  auto a = std::make_shared<RunArgs>();
  CLI::App* cmd = root.add_subcommand(
      "run", "The calibration service: calibrate a live stream sample by sample, publish the result");
  cmd->footer(service::sourceSpecHelp() + transport::rosSourceHelp() +
              "  dds   raw samples of every sensor_id on imucal/raw and imucal/raw_batch (DDS)\n"
              "\nThe default source is the simulator's service scenario (tumble, stillness, a\n"
              "magnetic disturbance, a drifting hard iron, gyro bias and scale). sim and replay\n"
              "are paced by their time stamps at --speed (1 = real time, max = as fast as possible).\n"
              "With --state the accepted calibration and the estimator state are saved atomically\n"
              "on every accepted change (at most once per --save-interval), every --checkpoint and\n"
              "at exit, and loaded at start; a corrupt or incompatible file stops the command and\n"
              "is left untouched (--reset starts from scratch). SIGINT/SIGTERM stop cleanly: the\n"
              "state is saved and the exit code is 0; one that comes during start-up (before the\n"
              "first sample) ends the run with exit code 130 (SIGINT) or 143 (SIGTERM), the\n"
              "state file untouched.\n"
              "\nEvery source's samples pass one gate (docs/service.md, limits and bad input):\n"
              "values beyond --full-scale are left out, stamps beyond +-2^62 ns, sensor ids\n"
              "that are not 1..63 bytes of UTF-8 without control characters and new ids beyond\n"
              "--max-sensors are dropped; all are counted in the summary. With --source dds the\n"
              "raw readers hold at most 4 x --max-sensors keys (sensor ids, batch groups) at a\n"
              "time; samples of new keys beyond are dropped and counted (keys whose writers are\n"
              "gone make room again). The state file keeps the sensors with an accepted\n"
              "calibration and at most 128 others (of 10 samples or more).\n"
              "\nWith --ros, per sensor S and NS = --ros-namespace with {sensor_id} = S (ROS 2 over\n"
              "the same DDS domain; docs/ros2.md):\n"
              "  rt/NS/imu/data_raw   sensor_msgs/Imu: linear_acceleration [m/s^2] (specific force,\n"
              "                       +9.81 up when level), angular_velocity [rad/s], covariances\n"
              "                       [(m/s^2)^2, (rad/s)^2], orientation_covariance[0] = -1;\n"
              "                       once accel and gyro (those S has) are accepted\n"
              "  rt/NS/imu/mag        sensor_msgs/MagneticField [T], covariance [T^2]; once mag is\n"
              "                       accepted\n"
              "  rt/NS/calibration/{accel,gyro,mag}  imucal_msgs/Calibration (SI), latched\n"
              "The first two BEST_EFFORT, KEEP_LAST 5 (ROS's sensor-data QoS), the calibrations\n"
              "RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1. header.stamp: the sample's stamp when it is\n"
              "Unix time (after 2000), else the system clock at S's first sample plus the sample\n"
              "time since; header.frame_id: --frame-id (default S).");
  cmd->add_option("--source", a->source, "Where samples come from (default sim)");
  CLI::Option* sensor_id = cmd->add_option("--sensor-id", a->sensor_id, "sensor_id of a single-sensor source (1..63 bytes, default imu0; ros2: the frame_id)");
  sensor_id->check([](const std::string& id) { return service::checkSensorId(id).value_or(""); }, "1..63 bytes");
  cmd->add_option("--state", a->state, "State file to resume from and save to: JSON, or compact (CBOR with an incremental journal) when its name ends in .cbor (imucal state show|convert)");
  cmd->add_flag("--reset", a->reset, "Start from scratch, ignoring (and then overwriting) --state");
  cmd->add_option("--domain", a->domain, "DDS domain id (0..230, default 0)")
      ->check(CLI::Range(0U, transport::kMaxDomainId));
  cmd->add_option("--duration", a->duration_s, "Stop after this span of sample time [s] from the first sample; host time for dds and while a source sends nothing (0: no limit)")
      ->check(finiteRange(0.0, 1e9));
  cmd->add_option("--speed", a->speed, "Pace sim and replay: 1 = real time, 10, or max (default 1)");
  addFieldOptions(*cmd, a->field, "the corrected magnetometer's radius",
                  "default: the fitted ellipsoid's own size in uT");
  cmd->add_option("--forgetting", a->forgetting_s,
                  "Forgetting time constant of the ellipsoids [s of accepted data] (0: none)")
      ->check(finiteRange(0.0, 1e9));
  cmd->add_option("--save-interval", a->save_interval_s, "At most one save per this time for accepted changes [s]; never sooner than 10x the last save's duration (a large state is written in the background)")
      ->check(finiteRange(0.0, 3600.0));
  cmd->add_option("--checkpoint", a->checkpoint_s, "Save the estimator state this often [s] (0: only on changes)")
      ->check(finiteRange(0.0, 1e6));
  cmd->add_option("--full-scale", a->full_scale,
                  "Full scale per kind, e.g. accel=16,gyro=2000,mag=4900 [g, deg/s, uT] (any of them; default "
                  "16 g, 2000 deg/s, 4900 uT): a sample's values beyond are left out and counted");
  cmd->add_option("--max-sensors", a->max_sensors,
                  "At most this many sensor ids at a time; samples of new ids beyond are refused and counted "
                  "(default 1024)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 20U));
  cmd->add_option("--sensor-idle", a->sensor_idle_s,
                  "Forget a sensor that sent nothing for this long [s of host time], calibrated or not (0: never; "
                  "default: 300 s for a sensor without an accepted calibration, never for one with)")
      ->check(finiteRange(0.0, 1e9));
  cmd->add_flag("--reliable-corrected", a->reliable_corrected, "Publish imucal/corrected (and corrected_batch) RELIABLE (default BEST_EFFORT)");
  cmd->add_option("--corrected", a->corrected,
                  "Corrected samples on imucal/corrected, one DDS sample each (sample: the default), on "
                  "imucal/corrected_batch, up to 256 samples of any sensors per DDS sample (batch: a fraction "
                  "of the DDS cost per sample, for fleets), both, or none");
  cmd->add_option("--batch-ms", a->batch_ms,
                  "--corrected batch|both: hold a batch for at most this long [ms] to fill it (0, the default: "
                  "a batch leaves after every batch of raw samples taken; a full batch leaves at once)")
      ->check(finiteRange(0.0, 1000.0));
  cmd->add_option("--strength", a->strength,
                  "OWNERSHIP_STRENGTH of the imucal/params, status and corrected writers (EXCLUSIVE): subscribers "
                  "take each sensor from the strongest live service; a hot standby runs with a lower one "
                  "(docs/standby.md) (default 0)")
      ->check(CLI::Range(0, INT32_MAX));
  cmd->add_option("--lease", a->lease_s,
                  "Liveliness lease of those writers [s]: subscribers move to the next strongest service within "
                  "this time after this one dies (default 1)")
      ->check(finiteRange(0.01, 3600.0));
  cmd->add_option("--shard", a->shard,
                  "Run only shard i of n (i/n, 0 <= i < n): the sensors whose FNV-1a 64 hash of the sensor_id's bytes "
                  "mod n is i (docs/standby.md); samples of the others are ignored and counted")
      ->type_name("I/N");
  cmd->add_option("--sensors", a->sensors,
                  "Run only the sensors whose id matches one of these fnmatch patterns (GLOB[,GLOB...], e.g. 'left-*,imu?'); "
                  "samples of the others are ignored and counted")
      ->type_name("GLOB");
  cmd->add_flag("--ros", a->ros,
                "Also publish ROS 2 topics per sensor in NS (--ros-namespace): NS/imu/data_raw (sensor_msgs/Imu: "
                "specific force [m/s^2], rate [rad/s], covariances, no orientation), NS/imu/mag (sensor_msgs/"
                "MagneticField [T]) once the calibrations in use are accepted, and NS/calibration/{accel,gyro,mag} "
                "(imucal_msgs/Calibration, SI, latched) at every accepted change");
  cmd->add_option("--ros-namespace", a->ros_namespace,
                  "ROS namespace of a sensor's topics with --ros; {sensor_id} is replaced by the sensor id (characters "
                  "a ROS name cannot hold become _) (default /imucal/{sensor_id})");
  cmd->add_option("--frame-id", a->frame_id,
                  "header.frame_id of the ROS messages with --ros; {sensor_id} is replaced (default the sensor id)");
  addSecurityOptions(*cmd, a->security, "run: service");
  return Command{cmd,
                 [a, sensor_id] {
                   a->sensor_id_given = sensor_id->count() > 0;
                   return runRun(*a);
                 },
                 /*watches_stop=*/true};
}

}  // namespace imucal::app
