// imucal record --source SPEC --out FILE.csv [--duration S] [--samples N]
//
// Writes the samples of a source to a sample CSV as they arrive (in FILE.csv.partial, renamed to
// FILE.csv when the recording ends as asked): the header, one line a sample; the source and the
// units are in FILE.csv.meta.json, written just before the rename. The file is flushed at least every
// kFlushInterval of host time (and at the end), so a crash of the program loses at most that
// much; memory does not grow with the length of the recording (the sources stream, the writer
// holds one line).
#include <imucal/hardware/sample_csv.hpp>

#include "json_io.hpp"

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "commands.hpp"
#include "dds_options.hpp"
#include "json_io.hpp"
#include "stop_signals.hpp"
#include <imucal/service/sources.hpp>
#include <imucal/service/span_clock.hpp>
#include <imucal/transport/participant.hpp>
#include <imucal/transport/ros_source.hpp>

namespace imucal::app {

namespace {

namespace fs = std::filesystem;

constexpr auto kFlushInterval = std::chrono::milliseconds(500);

std::atomic<hw::SampleSource*> g_recording{nullptr};

extern "C" void onStopSignal(int /*sig*/) {
  if (hw::SampleSource* s = g_recording.load()) s->stop();  // async-signal-safe (source.hpp)
}

struct RecordArgs {
  std::string source;
  std::string out;
  double duration_s = 0.0;
  std::size_t samples = 0;
  bool quiet = false;
  int domain = 0;  ///< DDS domain of a ros2: source
  SecurityOptions security;  ///< --security DIR --role NAME of a ros2: source
};

/// The source: ros2:... (a ROS 2 driver over DDS, transport/ros_source.hpp) or one of
/// service::openSource's.
Result<std::unique_ptr<hw::SampleSource>, service::OpenSourceError> openRecordSource(const RecordArgs& a) {
  if (a.source.rfind("ros2:", 0) != 0) return service::openSource(a.source);
  transport::RosSourceOptions ros;
  if (auto why = transport::parseRosSourceSpec(std::string_view(a.source).substr(5), ros)) {
    return Unexpected{service::OpenSourceError{true, *why}};
  }
  ros.domain = static_cast<std::uint32_t>(a.domain);
  ros.sensor_id = "record";  // the file has no sensor id: any frame_id will do (it must not change)
  ros.on_notice = [](const std::string& what) { std::cerr << "imucal record: " << what << '\n'; };
  auto opened = transport::RosSource::open(std::move(ros));
  if (!opened) return Unexpected{service::OpenSourceError{false, opened.error().describe()}};
  return std::unique_ptr<hw::SampleSource>(std::move(opened).value());
}

int fail(const std::string& msg, int code = kExitFailed) {
  std::cerr << "imucal record: " << msg << '\n';
  return code;
}


int runRecord(const RecordArgs& a) {
  if (const int rc = applySecurityOptions(a.security, "record")) return rc;
  if (std::string why = checkOutputWritable({{"--out", a.out}}); !why.empty()) return fail(why, kExitUsage);
  auto opened = openRecordSource(a);
  if (!opened) return fail(opened.error().message, opened.error().usage ? kExitUsage : kExitFailed);
  std::unique_ptr<hw::SampleSource> src = std::move(opened).value();
  if (const int sig = stopSignalSeen().load()) return exitStoppedAtStartup("record", sig, "nothing written");

  // The samples go to OUT.partial as they arrive and it becomes OUT only when the recording
  // ends as asked (end of source, --duration, --samples, a stop signal): a recording cut short
  // by an error, or a crash, never replaces an existing OUT, and what it got is kept.
  const std::string partial = a.out + ".partial";
  std::error_code ec;
  if (fs::is_directory(a.out, ec)) return fail(a.out + ": is a folder, not a file");
  if (fs::exists(partial, ec)) {
    return fail(partial + " exists: the samples of a recording that did not finish (an error or a "
                "crash); move or delete it first");
  }
  std::ofstream out(partial, std::ios::binary | std::ios::trunc);
  if (!out) return fail(partial + ": cannot create: " + std::strerror(errno));
  const std::uint8_t channels = src->channels();
  auto w = hw::SampleCsvWriter::create(out, channels);
  if (!w) return fail(a.out + ": " + w.error().message);
  hw::SampleCsvWriter writer = std::move(w).value();
  out.flush();

  g_recording.store(src.get());
  struct ClearStop {
    ~ClearStop() { g_recording.store(nullptr); }
  } clear_stop;  // declared first: cleared after the handlers are restored
  const ScopedStopSignals signals(onStopSignal);
  // A signal before this handler took over (from here on it ends the recording as asked).
  if (const int sig = stopSignalSeen().load()) {
    out.close();
    fs::remove(partial, ec);
    return exitStoppedAtStartup("record", sig, "nothing written");
  }

  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  auto last_flush = start;
  service::SpanClock span(start);
  const auto duration_ns = static_cast<std::int64_t>(a.duration_s * 1e9);
  std::size_t written = 0;
  std::size_t incomplete = 0;
  hw::SourceState last_state = hw::SourceState::streaming;
  int rc = kExitOk;
  for (;;) {
    auto r = src->next(std::chrono::milliseconds(200));
    if (!r) {
      rc = fail(r.error().describe());
      break;
    }
    const auto now = Clock::now();
    if (!r.value()) {
      const hw::SourceStatus st = src->status();
      if (st.state == hw::SourceState::ended || st.state == hw::SourceState::stopped) break;
      if (st.state != last_state && !a.quiet) std::cerr << src->describe() << ": " << name(st.state) << ": " << st.detail << '\n';
      last_state = st.state;
      if (a.duration_s > 0.0 && span.spanNs(now) >= duration_ns) break;  // quiet for the rest of it
    } else {
      const Sample& s = *r.value();
      if (last_state != hw::SourceState::streaming) {
        last_state = hw::SourceState::streaming;
        if (!a.quiet) std::cerr << src->describe() << ": streaming\n";
      }
      span.sample(now, s.has(Channel::time) ? std::optional<std::int64_t>(s.t_ns) : std::nullopt);
      if (a.duration_s > 0.0 && span.spanNs(now) >= duration_ns) break;
      if ((s.present & channels) != channels) {
        ++incomplete;  // a sample lacking a channel of the file (e.g. mag not ready) is not written
      } else {
        if (!writer.write(s)) {
          rc = fail(a.out + ": write failed after " + std::to_string(written) + " samples");
          break;
        }
        ++written;
        if (a.samples != 0 && written >= a.samples) break;
      }
    }
    if (now - last_flush >= kFlushInterval) {
      out.flush();
      last_flush = now;
    }
  }
  out.flush();
  if (!out && rc == kExitOk) rc = fail(partial + ": write failed");
  out.close();
  if (rc == kExitOk) {
    // The sidecar first (what the CSV's first line said before: imucal.csv-meta/1), so that
    // OUT never appears without it; a sidecar that cannot be written keeps OUT as it was.
    const bool timed = (channels & static_cast<std::uint8_t>(Channel::time)) != 0;
    const FileText meta = csvMetaFile(a.out, "imucal record --source " + a.source, sampleCsvColumns(channels, false),
                                      timed ? "t: the time stamps of the source" : "no time stamps");
    if (auto wm = writeFileAtomically(meta.path, meta.text); !wm) {
      rc = fail(wm.error() + " (the samples are in " + partial + ")");
    }
  }
  if (rc == kExitOk) {
    fs::rename(partial, a.out, ec);
    if (ec) rc = fail(a.out + ": cannot replace: " + ec.message() + " (the samples are in " + partial + ")");
  }
  const bool kept = rc == kExitOk;  // a failed rename set rc
  const hw::SourceStatus st = src->status();
  std::cerr << "recorded " << counted(written, "sample") << " from " << src->describe() << " to "
            << (kept ? a.out : partial) << "; " << service::describeDrops(st);
  if (incomplete != 0) std::cerr << "; " << incomplete << " incomplete samples not written";
  if (st.state == hw::SourceState::stopped) std::cerr << " (stopped by a signal)";
  if (!kept) std::cerr << "; cut short: " << a.out << " was left as it was";
  std::cerr << '\n';
  return rc;
}

}  // namespace

Command addRecordCommand(CLI::App& root) {
  auto a = std::make_shared<RecordArgs>();
  CLI::App* cmd = root.add_subcommand(
      "record", "Record the samples of a source (device, replay or simulator) to a sample CSV");
  cmd->footer(service::sourceSpecHelp() + transport::rosSourceHelp() +
              "      A ros2: recording holds the samples that carry a mag sample only (a sample file\n"
              "      has every column on every line): with a 200 Hz IMU and a 50 Hz mag, 50 a second.\n"
              "\nThe file gets a header and one line a sample in engineering units (t in s,\n"
              "accel g, gyro deg/s, mag uT, temp C); it is flushed every 0.5 s. Ctrl-C stops\n"
              "the recording cleanly. The samples go to FILE.partial while recording, which\n"
              "becomes FILE when the recording ends as asked; cut short by an error (or a crash)\n"
              "they stay in FILE.partial and an existing FILE is left as it was. SIGINT/SIGTERM\n"
              "during start-up (before the first sample) exit 130/143 with nothing written.");
  cmd->add_option("--source", a->source, "Where the samples come from (see below)")->required();
  cmd->add_option("--out", a->out, "Output sample file (CSV: a header line and data rows; the source and units in OUT.meta.json)")->required();
  cmd->add_option("--duration", a->duration_s,
                  "Stop after this span of sample time [s] from the first sample; host time for "
                  "sources without time, and while the source sends nothing")
      ->check(finiteRange(0.0, 1e9));
  cmd->add_option("--samples", a->samples, "Stop after this many samples (0: no limit)");
  cmd->add_option("--domain", a->domain, "DDS domain id of a ros2: source (ROS_DOMAIN_ID; 0..230, default 0)")
      ->check(CLI::Range(0U, transport::kMaxDomainId));
  cmd->add_flag("--quiet", a->quiet, "Do not report state changes of the source");
  addSecurityOptions(*cmd, a->security, "a ros2: source: app");
  return Command{cmd, [a] { return runRecord(*a); }, /*watches_stop=*/true};
}

}  // namespace imucal::app
