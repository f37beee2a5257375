// bench_dds: the DDS path of the service on loopback, measured against Cyclone's own ddsperf in
// the same run (docs/dds.md).
//
//   bench_dds [--sensors 1000] [--rate 100] [--seconds 10] [--latency-sensors 10]
//             [--latency-seconds 5] [--domain 140] [--service "imucal run --source dds ..."]
//             [--no-ddsperf] [--no-pipeline] [--batch] [--relay-listener] [--rounds 3] [--concurrent]
//             [--phases paced,closed,throughput] [--taking waitset,listener] [--security DIR]
//             [--service-batch CMD] [--service-batches CMD] [--relay-too] [--relay-batch]
//             [--throughput-rounds N]
//
// Several middle processes in one run (issue 21): every --service (read on imucal/corrected),
// --service-batch (read on imucal/corrected_batch) and --service-batches (fed imucal/raw_batch,
// read on imucal/corrected_batch) is one, in order, and --relay-too adds the relay (with
// --relay-batch it writes imucal/corrected_batch) as the first; each runs on a domain of its own (the first
// on --domain, the next on --domain + 2, ...; ddsperf on --domain + 1), which each command names
// as {domain}. Every latency round runs each of them in turn, then ddsperf, and prints each one's
// ratio to the first one's; the throughput phase runs each in turn, --throughput-rounds times.
//
// --no-pipeline: the relay only copies raw to corrected (the DDS path alone); --batch: write
// batching (transport::setWriteBatching) with a flush per slice / per taken batch;
// --relay-listener: the relay takes in the reader's data-available listener (Cyclone's receive
// thread) instead of a waitset thread. --security DIR (a folder of `imucal security init`): DDS
// Security, this process and ddsperf with the role bench, the relay with service (a --service
// command takes its own --security and --role); docs/security.md.
// This process writes imucal/raw and reads imucal/corrected. The process in the middle is, by
// default, this program re-executed as a relay (`bench_dds --relay`): it takes imucal/raw, runs
// OnlinePipeline (the estimators of `imucal calibrate --method online`, one per sensor_id)
// on every sample, corrects it with the current estimates (imucal::correct) and writes
// imucal/corrected. With --service, that command is started instead (e.g. `imucal run --source
// dds`); it must copy the raw stamp into the corrected stamp.
//
// Each raw sample's stamp is CLOCK_MONOTONIC [ns] taken just before its dds_write, so the
// latency of a corrected sample is now − stamp when it is taken (both processes on one clock).
// Phases: (1) latency, paced, in --rounds rounds: --latency-sensors × 100 Hz, evenly spaced, for
// --latency-seconds with the corrected samples taken by a waitset thread, then by the reader's
// listener, each followed by ddsperf ping/pong paced at the same rate in the same trigger mode
// (so that both see the same moments of a shared machine; the ratio is per round, then the median
// of the rounds); (2) latency, closed loop, in rounds alike: the next raw sample written as soon
// as the last one's corrected sample is taken, against ddsperf's ping/pong as fast as it goes;
// (3) throughput: --sensors × --rate for --seconds, written in 1 ms slices. Then ddsperf pub/sub.
// --phases and --taking pick phases and ways of taking (comma lists; default all of them).
// --concurrent: ddsperf's paced ping/pong runs at the same time as ours, on its own domain (both
// light: 1000 round trips/s each), so that both see the very same moments of the machine.
// ddsperf prints its one-hop latency (half its round trip), the figure the target refers to; it
// gets the config the service runs with (transport::tunedLoopbackConfig(), written to a temporary
// file) and a 160-byte payload (about an imucal/raw sample).
#include <imucal/transport/transport.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include <csignal>
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/online_pipeline.hpp>
#include "service_streams.hpp"

extern char** environ;

namespace {

namespace tp = imucal::transport;
namespace fs = std::filesystem;
using namespace std::chrono_literals;
using imucal::Channel;
using imucal::Sample;

std::int64_t monoNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000LL + ts.tv_nsec;
}

volatile std::sig_atomic_t g_stop = 0;
extern "C" void onTerm(int /*sig*/) { g_stop = 1; }

// --- the relay: raw -> pipeline -> corrected ---------------------------------------------------

struct SensorState {
  imucal::OnlinePipeline pipeline;
  std::int64_t last_t = -1;
};

/// The current estimates of a pipeline as calibrations to apply: accel and mag once past
/// collecting, gyro once initialised (the service applies accepted ones only; the relay times the
/// same correct() on what it has).
struct CurrentCalibrations {
  std::array<imucal::Calibration, 3> cal;
  imucal::Correction correction;
  explicit CurrentCalibrations(const imucal::OnlineRun& run) {
    using imucal::Sensor;
    const auto use = [this](Sensor s, const imucal::Calibration& c) {
      cal[imucal::index(s)] = c;
      correction.cal[imucal::index(s)] = &cal[imucal::index(s)];
    };
    if (run.accel && run.accel->estimate().state != imucal::OnlineState::collecting) {
      use(Sensor::accel, imucal::calibrationOf(run.accel->estimate()));
    }
    if (run.mag && run.mag->estimate().state != imucal::OnlineState::collecting) {
      use(Sensor::mag, imucal::calibrationOf(run.mag->estimate()));
    }
    if (run.gyro && run.gyro->estimate().initialised) use(Sensor::gyro, imucal::calibrationOf(run.gyro->estimate()));
  }
};

int relay(std::uint32_t domain, bool pipeline, bool batching, bool listener, bool batch_topic) {
  std::signal(SIGTERM, onTerm);
  std::signal(SIGINT, onTerm);
  tp::Participant p(domain);
  tp::setWriteBatching(batching);  // after the participant: Cyclone applies it to existing domains
  tp::RawReader in(p, {.reliable = std::nullopt, .depth = 4096, .topic = {}});
  // imucal/corrected, or (--relay-batch) imucal/corrected_batch: a batch per take, full ones at once.
  std::optional<tp::CorrectedWriter> out;
  std::optional<tp::CorrectedBatchWriter> out_batch;
  if (batch_topic) {
    out_batch.emplace(p);
  } else {
    out.emplace(p);
  }
  tp::CorrectedBatchMessage held;
  held.samples.reserve(tp::kCorrectedBatchMax);
  std::unordered_map<std::string, SensorState> sensors;
  imucal::OnlineSettings settings;
  settings.rate_hz = 100.0;
  const std::uint8_t channels =
      static_cast<std::uint8_t>(static_cast<unsigned>(Channel::time) | static_cast<unsigned>(Channel::accel) |
                                static_cast<unsigned>(Channel::gyro) | static_cast<unsigned>(Channel::mag));
  std::vector<tp::RawMessage> batch;
  tp::CorrectedMessage c;
  std::uint64_t n = 0;
  std::int64_t busy_ns = 0;
  std::vector<std::int64_t> hop1;  // raw stamp -> taken here, latency-phase sensors
  auto handle = [&] {  // what has been taken, into corrected
    const std::int64_t b0 = monoNs();
    for (const tp::RawMessage& raw : batch) {
      if (raw.sensor_id.rfind("lat", 0) == 0) hop1.push_back(b0 - raw.sample.t_ns);  // latency phase
      auto it = sensors.find(raw.sensor_id);
      if (it == sensors.end()) {
        it = sensors.emplace(raw.sensor_id, SensorState{imucal::OnlinePipeline(settings, channels)}).first;
      }
      SensorState& s = it->second;
      if (pipeline && raw.sample.t_ns > s.last_t) {  // the pipeline needs increasing stamps
        s.pipeline.update(raw.sample);
        s.last_t = raw.sample.t_ns;
      }
      c.sensor_id = raw.sensor_id;
      c.sample = imucal::correct(raw.sample, CurrentCalibrations(s.pipeline.run()).correction);
      if (out) {
        out->write(c);
      } else {
        held.samples.push_back(c);
        if (held.samples.size() == tp::kCorrectedBatchMax) {
          out_batch->write(held);
          held.samples.clear();
        }
      }
      ++n;
    }
    if (out_batch && !held.samples.empty()) {
      out_batch->write(held);
      held.samples.clear();
    }
    if (out) out->flush();
    if (out_batch) out_batch->flush();
    busy_ns += monoNs() - b0;
  };
  if (listener) {  // on Cyclone's receive thread, as `imucal run` does with a lone sample
    in.onDataAvailable([&] {
      batch.clear();
      if (in.take(batch, 1024) > 0) handle();
    });
    while (g_stop == 0) std::this_thread::sleep_for(20ms);
    in.onDataAvailable({});
  } else {
    while (g_stop == 0) {
      batch.clear();
      if (in.takeWait(batch, 100ms, 1024) > 0) handle();
    }
  }
  if (!hop1.empty()) {
    std::sort(hop1.begin(), hop1.end());
    std::cerr << "relay: first hop (raw written -> taken in the relay) median "
              << static_cast<double>(hop1[hop1.size() / 2]) / 1e3 << " us (n = " << hop1.size() << ")\n";
  }
  std::cerr << "relay: " << n << " samples, " << sensors.size() << " sensors, "
            << (n > 0 ? static_cast<double>(busy_ns) / static_cast<double>(n) / 1e3 : 0.0)
            << " us per sample between takes (pipeline, correct, write)\n";
  return 0;
}

// --- child processes ---------------------------------------------------------------------------

pid_t spawnArgs(const std::vector<std::string>& args, const std::optional<fs::path>& out,
                const std::vector<std::string>& extra_env = {}) {
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  if (out) posix_spawn_file_actions_addopen(&fa, 1, out->c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::vector<std::string> env_store;
  for (char** e = environ; *e != nullptr; ++e) {
    if (std::strncmp(*e, "CYCLONEDDS_URI=", 15) != 0 || extra_env.empty()) env_store.emplace_back(*e);
  }
  for (const auto& e : extra_env) env_store.push_back(e);
  std::vector<char*> envp;
  for (auto& e : env_store) envp.push_back(e.data());
  envp.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawnp(&pid, argv[0], &fa, nullptr, argv.data(), envp.data()) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&fa);
  return pid;
}

int waitPid(pid_t pid) {
  int st = 0;
  if (waitpid(pid, &st, 0) != pid) return -1;
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

std::vector<std::string> splitWords(const std::string& s) {
  std::istringstream is(s);
  std::vector<std::string> v;
  for (std::string w; is >> w;) v.push_back(w);
  return v;
}

// --- statistics ----------------------------------------------------------------------------------

struct Latency {
  double median_us = 0, p90_us = 0, p99_us = 0, max_us = 0;
  std::size_t n = 0;
};
Latency latencyOf(std::vector<std::int64_t> ns) {
  Latency l;
  l.n = ns.size();
  if (ns.empty()) return l;
  std::sort(ns.begin(), ns.end());
  auto q = [&](double f) {
    return static_cast<double>(ns[std::min(ns.size() - 1, static_cast<std::size_t>(f * static_cast<double>(ns.size())))]) / 1e3;
  };
  l.median_us = q(0.5);
  l.p90_us = q(0.9);
  l.p99_us = q(0.99);
  l.max_us = static_cast<double>(ns.back()) / 1e3;
  return l;
}

/// The samples over a bound, in order of arrival: how many, in how many runs of consecutive
/// ones, the longest run. One long run is a stall of the machine or of one process; many short
/// ones are spread-out delays.
struct Slow {
  std::size_t n = 0, runs = 0, longest = 0;
};
Slow slowOf(const std::vector<std::int64_t>& ns_in_order, std::int64_t over_ns) {
  Slow s;
  std::size_t run = 0;
  for (const std::int64_t v : ns_in_order) {
    if (v <= over_ns) {
      run = 0;
      continue;
    }
    ++s.n;
    if (run++ == 0) ++s.runs;
    s.longest = std::max(s.longest, run);
  }
  return s;
}

// --- the measuring side --------------------------------------------------------------------------

struct PhaseResult {
  double seconds = 0;          // writing
  double drained_seconds = 0;  // from the first write to the last corrected sample received
  std::uint64_t written = 0;
  std::uint64_t received = 0;
  Latency latency;
  std::vector<std::int64_t> samples_ns;  // every latency, for pooling over rounds
};

using Streams = std::vector<std::vector<Sample>>;  // a few simulated streams, shared by the sensors

/// How this process takes the corrected samples: a thread waiting on the reader's waitset, or the
/// reader's data-available listener (Cyclone's receive thread, no hand-off). ddsperf is run in
/// the same mode.
enum class Taking { waitset, listener };

const char* nameOf(Taking t) { return t == Taking::listener ? "listener" : "waitset"; }

/// The corrected samples of one middle process: imucal/corrected, or imucal/corrected_batch
/// (each batch's samples, in order).
struct CorrectedIn {
  std::optional<tp::CorrectedReader> one;
  std::optional<tp::CorrectedBatchReader> batched;
  std::vector<tp::CorrectedBatchMessage> batches;
  CorrectedIn(tp::Participant& p, bool batch) {
    const tp::EndpointOptions o{.reliable = std::nullopt, .depth = 4096, .topic = {}};
    if (batch) {
      batched.emplace(p, o);
    } else {
      one.emplace(p, o);
    }
  }
  std::size_t take(std::vector<tp::CorrectedMessage>& out, std::size_t max) {
    if (one) return one->take(out, max);
    batches.clear();
    batched->take(batches, std::max<std::size_t>(1, max / 16));
    std::size_t n = 0;
    for (const auto& b : batches) {
      out.insert(out.end(), b.samples.begin(), b.samples.end());
      n += b.samples.size();
    }
    return n;
  }
  bool wait(std::chrono::nanoseconds t) { return one ? one->wait(t) : batched->wait(t); }
  void onDataAvailable(std::function<void()> f) {
    if (one) {
      one->onDataAvailable(std::move(f));
    } else {
      batched->onDataAvailable(std::move(f));
    }
  }
  bool waitForWriters(std::size_t n, std::chrono::nanoseconds t) const {
    return one ? one->waitForWriters(n, t) : batched->waitForWriters(n, t);
  }
};

/// The raw samples to one middle process: imucal/raw, or imucal/raw_batch (the samples written
/// between two flushes in batches of up to 256: a 1 ms slice of the throughput phase, one
/// sample in the latency phases).
struct RawOut {
  std::optional<tp::RawWriter> one;
  std::optional<tp::RawBatchWriter> batched;
  tp::RawBatchMessage held;
  RawOut(tp::Participant& p, bool batch) {
    const tp::EndpointOptions o{.reliable = std::nullopt, .depth = batch ? 256 : 4096, .topic = {}};
    if (batch) {
      batched.emplace(p, o);
      held.samples.reserve(tp::kRawBatchMax);
    } else {
      one.emplace(p, o);
    }
  }
  void write(const tp::RawMessage& m) {
    if (one) {
      one->write(m);
      return;
    }
    held.samples.push_back(m);
    if (held.samples.size() == tp::kRawBatchMax) send();
  }
  void send() {
    if (held.samples.empty()) return;
    batched->write(held);
    held.samples.clear();
  }
  void flush() {
    if (one) {
      one->flush();
    } else {
      send();
      batched->flush();
    }
  }
  bool waitForReaders(std::size_t n, std::chrono::nanoseconds t) const {
    return one ? one->waitForReaders(n, t) : batched->waitForReaders(n, t);
  }
};

/// Writes the latency sensors' samples and takes the corrected ones as `taking` says; the latency
/// of every corrected sample received. Paced (rate > 0): sensors × rate samples/s for seconds, in
/// slices of slice_ns. Closed loop (rate 0): one sample in flight, the next written by the thread
/// that took the last one's corrected sample (the listener or the waitset thread), as ddsperf's
/// ping as fast as it goes does; a sample not back within 20 ms (best effort: lost) is replaced.
PhaseResult runPhase(RawOut& w, CorrectedIn& r, const Streams& streams,
                     std::size_t& cursor, int sensors, double rate, double seconds,
                     std::int64_t slice_ns, const std::string& prefix, Taking taking) {
  const bool closed = rate <= 0.0;
  std::vector<std::int64_t> lat;
  lat.reserve(static_cast<std::size_t>((closed ? 50'000.0 : sensors * rate) * seconds) + 1024);
  std::uint64_t received = 0;
  std::atomic<std::int64_t> last_received{0};
  std::vector<std::string> ids;
  for (int i = 0; i < sensors; ++i) ids.push_back(prefix + std::to_string(i));
  tp::RawMessage m;
  std::uint64_t written = 0;
  int next_sensor = 0;
  auto writeOne = [&] {  // the next sample of the next sensor, stamped just before its write
    const auto& stream = streams[static_cast<std::size_t>(next_sensor) % streams.size()];
    const std::size_t k = (cursor + written / static_cast<std::uint64_t>(sensors)) % stream.size();
    m.sensor_id = ids[static_cast<std::size_t>(next_sensor)];
    m.sample = stream[k];
    m.sample.t_ns = monoNs();
    w.write(m);
    ++written;
    if (++next_sensor == sensors) next_sensor = 0;
  };
  std::atomic<bool> done{false};
  std::mutex write_mutex;  // closed loop: the taking thread and the watchdog below write
  std::atomic<std::int64_t> last_write{0};
  constexpr std::int64_t kLost = 20'000'000;  // [ns]
  auto writeNext = [&](bool only_if_lost) {
    const std::lock_guard<std::mutex> lock(write_mutex);
    if (only_if_lost && monoNs() - last_write.load() <= kLost) return;  // came back meanwhile
    writeOne();
    w.flush();
    last_write.store(monoNs());
  };
  std::vector<tp::CorrectedMessage> got;
  auto takeAll = [&] {  // on one thread at a time: the reader thread or the listener
    got.clear();
    r.take(got, 1024);
    const std::int64_t now = monoNs();
    bool ours = false;
    for (const auto& c : got) {
      if (c.sensor_id.rfind(prefix, 0) != 0) continue;
      lat.push_back(now - c.sample.t_ns);
      ++received;
      ours = true;
      last_received.store(now);
    }
    if (closed && ours && !done.load()) writeNext(false);
    return !got.empty();
  };
  std::thread reader;
  if (taking == Taking::listener) {
    r.onDataAvailable([&] { (void)takeAll(); });
  } else {
    reader = std::thread([&] {
      std::int64_t quiet_since = 0;
      while (true) {
        const bool any = r.wait(20ms) && takeAll();
        const std::int64_t now = monoNs();
        if (!done.load() || any) {
          quiet_since = now;
        } else if (now - quiet_since > 300'000'000) {
          break;  // 0.3 s without data after the writer finished
        }
      }
    });
  }
  const std::int64_t t0 = monoNs();
  if (closed) {
    const auto end = t0 + static_cast<std::int64_t>(seconds * 1e9);
    writeNext(false);
    while (monoNs() < end) {
      std::this_thread::sleep_for(10ms);  // seldom: ddsperf's ping thread wakes once a second
      if (monoNs() - last_write.load() > kLost) writeNext(true);  // lost: start again
    }
  } else {
    const double total_rate = sensors * rate;
    const auto total = static_cast<std::uint64_t>(total_rate * seconds);
    while (written < total) {
      // Samples due by now (at most one slice ahead).
      const std::int64_t now = monoNs();
      const auto due = std::min<std::uint64_t>(
          total, static_cast<std::uint64_t>(static_cast<double>(now - t0 + slice_ns) * total_rate / 1e9));
      while (written < due) writeOne();
      w.flush();
      // imucal/raw: wake for the next sample (a few per write, as sensors send them). imucal/raw_batch:
      // wake when a whole slice is due, so that a batch holds a slice as a gateway's would (100 samples
      // of 1000 sensors × 100 Hz per 1 ms; before session 15 the batches too held only the few
      // samples due since the last write: 1-10, ~20 000 batches a second).
      const std::int64_t next_due =
          w.batched ? t0 + static_cast<std::int64_t>(static_cast<double>(written) * 1e9 / total_rate)
                    : t0 + static_cast<std::int64_t>(static_cast<double>(written + 1) * 1e9 / total_rate) - slice_ns;
      const std::int64_t wait = next_due - monoNs();
      if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
    }
  }
  const double elapsed = static_cast<double>(monoNs() - t0) / 1e9;
  done = true;
  if (taking == Taking::listener) {
    // 0.3 s without data after the writer finished; then the listener is removed (which waits
    // for a callback in progress) before its results are read.
    for (std::int64_t quiet_since = monoNs(); monoNs() - std::max(quiet_since, last_received.load()) < 300'000'000;) {
      std::this_thread::sleep_for(5ms);
    }
    r.onDataAvailable({});
    (void)takeAll();
  } else {
    reader.join();
  }
  cursor += written / static_cast<std::uint64_t>(sensors);
  PhaseResult res;
  res.seconds = elapsed;
  res.drained_seconds = static_cast<double>(std::max(last_received.load(), t0) - t0) / 1e9;
  res.written = written;
  res.received = received;
  res.latency = latencyOf(lat);
  res.samples_ns = std::move(lat);
  return res;
}

// --- ddsperf ---------------------------------------------------------------------------------------

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// CPU time (user + system) a process has used so far [s], from /proc/PID/stat; 0 if unreadable.
double cpuSeconds(pid_t pid) {
  const std::string st = slurp("/proc/" + std::to_string(pid) + "/stat");
  const std::size_t close = st.rfind(')');  // the command name may contain spaces
  if (close == std::string::npos) return 0.0;
  std::istringstream is(st.substr(close + 2));
  std::string f;
  unsigned long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && is >> f; ++i) {
    if (i == 14) utime = std::stoull(f);
    if (i == 15) stime = std::stoull(f);
  }
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

/// The machine's count of UDP datagrams dropped for a full socket receive buffer (RcvbufErrors
/// in /proc/net/snmp); -1 if unreadable. Every process's sockets, so read it around a phase.
long long udpRcvbufErrors() {
  std::istringstream is(slurp("/proc/net/snmp"));
  std::vector<std::string> names;
  for (std::string line; std::getline(is, line);) {
    if (line.rfind("Udp: ", 0) != 0) continue;
    std::istringstream ls(line.substr(5));
    std::vector<std::string> f;
    for (std::string w; ls >> w;) f.push_back(w);
    if (names.empty()) {
      names = f;
      continue;
    }
    for (std::size_t i = 0; i < names.size() && i < f.size(); ++i) {
      if (names[i] == "RcvbufErrors") return std::stoll(f[i]);
    }
  }
  return -1;
}

double medianOf(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// Cyclone's ddsperf with the same config, on its own domain.
struct Ddsperf {
  std::uint32_t domain;
  fs::path config;
  fs::path dir;
  fs::path security = {};  ///< --security: the bench role's Security section, after config

  [[nodiscard]] std::vector<std::string> env() const {
    return {"CYCLONEDDS_URI=file://" + config.string() + (security.empty() ? "" : ",file://" + security.string())};
  }

  /// ping/pong for `seconds`, triggered by a waitset or a listener (both ends: ddsperf shares the
  /// mode), like our two ways of taking; as fast as it goes (each ping right after the last
  /// pong; rate_hz 0) or paced at rate_hz (idle in between, like our samples: on a VM a wake-up
  /// from idle costs more). What ddsperf prints is its one-hop latency, half the round trip:
  /// medians over the seconds of its per-second percentiles (the first second, with discovery,
  /// left out).
  std::optional<Latency> pingPong(double seconds, int rate_hz, Taking mode, const std::string& tag) const {
    const std::vector<std::string> env = this->env();
    const std::string dom = std::to_string(domain);
    const auto dur = static_cast<int>(std::ceil(seconds)) + 1;  // + the discovery second
    const fs::path ping_out = dir / ("ping_" + tag + ".txt");
    const pid_t pong = spawnArgs({"ddsperf", "-i", dom, "-D", std::to_string(dur + 2), "pong", nameOf(mode)},
                                 dir / ("pong_" + tag + ".txt"), env);
    std::this_thread::sleep_for(300ms);
    std::vector<std::string> args{"ddsperf", "-i", dom, "-D", std::to_string(dur), "ping"};
    if (rate_hz > 0) args.push_back(std::to_string(rate_hz) + "Hz");
    args.insert(args.end(), {"size", "160", nameOf(mode)});
    const pid_t ping = spawnArgs(args, ping_out, env);
    if (ping > 0) waitPid(ping);
    if (pong > 0) {
      ::kill(pong, SIGTERM);
      waitPid(pong);
    }
    const std::string text = slurp(ping_out);
    const std::regex re(R"(size 160 mean ([0-9.]+)us min ([0-9.]+)us 50% ([0-9.]+)us 90% ([0-9.]+)us 99% ([0-9.]+)us max ([0-9.]+)us cnt ([0-9]+))");
    std::vector<double> p50, p90, p99, mx;
    std::size_t cnt = 0;
    bool first = true;
    for (std::sregex_iterator it(text.begin(), text.end(), re), end; it != end; ++it) {
      if (first) {  // the first second includes discovery
        first = false;
        continue;
      }
      p50.push_back(std::stod((*it)[3]));
      p90.push_back(std::stod((*it)[4]));
      p99.push_back(std::stod((*it)[5]));
      mx.push_back(std::stod((*it)[6]));
      cnt += std::stoul((*it)[7]);
    }
    if (p50.empty()) return std::nullopt;
    return Latency{medianOf(p50), medianOf(p90), medianOf(p99), *std::max_element(mx.begin(), mx.end()), cnt};
  }

  /// pub as fast as possible, sub (waitset) counts: samples/s.
  std::optional<double> pubSub(double seconds) const {
    const std::vector<std::string> env = this->env();
    const std::string dom = std::to_string(domain);
    const auto dur = static_cast<int>(std::ceil(seconds));
    const pid_t sub = spawnArgs({"ddsperf", "-i", dom, "-D", std::to_string(dur + 2), "sub", "waitset"}, dir / "sub.txt", env);
    std::this_thread::sleep_for(300ms);
    const pid_t pub = spawnArgs({"ddsperf", "-i", dom, "-D", std::to_string(dur), "pub", "size", "160"}, dir / "pub.txt", env);
    if (pub > 0) waitPid(pub);
    if (sub > 0) {
      ::kill(sub, SIGTERM);
      waitPid(sub);
    }
    const std::string text = slurp(dir / "sub.txt");
    const std::regex re(R"(size 160 total .*? ([0-9.]+) kS/s)");
    std::vector<double> rates;
    for (std::sregex_iterator it(text.begin(), text.end(), re), end; it != end; ++it) {
      rates.push_back(std::stod((*it)[1]) * 1e3);
    }
    if (rates.size() > 2) return medianOf(std::vector<double>(rates.begin() + 1, rates.end() - 1));
    if (!rates.empty()) return medianOf(rates);
    return std::nullopt;
  }
};

void printLatency(const char* what, const Latency& l) {
  std::printf("  %-44s median %8.1f us  p90 %8.1f us  p99 %8.1f us  max %9.1f us  (n = %zu)\n",
              what, l.median_us, l.p90_us, l.p99_us, l.max_us, l.n);
}

/// A process in the middle: the command, what to call it, and which corrected topic it writes.
struct MiddleSpec {
  std::string label;
  std::vector<std::string> argv;  // {domain} replaced by its domain
  bool batch = false;             // it writes imucal/corrected_batch
  bool raw_batch = false;         // it is fed imucal/raw_batch
};

struct Args {
  int sensors = 1000;
  double rate = 100.0;
  double seconds = 10.0;
  int latency_sensors = 10;
  double latency_seconds = 5.0;
  std::uint32_t domain = 140;
  std::vector<MiddleSpec> services;  // --service / --service-batch, in order
  bool relay_too = false;       // --relay-too: the relay as one more middle process
  bool ddsperf = true;
  bool pipeline = true;
  bool batch = false;
  bool relay_listener = false;  // the relay takes in the reader's listener instead of a waitset thread
  bool relay_batch = false;     // the relay writes imucal/corrected_batch (and is read so)
  int rounds = 3;               // latency rounds (ours and ddsperf paced, in both modes)
  int throughput_rounds = 1;    // throughput phases per middle process, alternating between them
  bool concurrent = false;      // ddsperf runs at the same time as ours, not after it
  std::set<std::string> phases{"paced", "closed", "throughput"};  // --phases
  std::set<std::string> taking{"waitset", "listener"};             // --taking
  std::string security;  // --security DIR: roles bench (this process, ddsperf), service (the relay)
};

/// A running middle process with this process's endpoints on its domain.
struct Middle {
  MiddleSpec spec;
  std::uint32_t domain = 0;
  pid_t pid = -1;
  std::optional<tp::Participant> p;
  std::optional<RawOut> w;
  std::optional<CorrectedIn> r;
};

int measure(const Args& a, const char* self) {
  const fs::path dir = fs::temp_directory_path() / ("bench_dds_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path config = dir / "cyclonedds-loopback.xml";
  {
    std::ofstream(config) << tp::tunedLoopbackConfig();  // what the service runs with
  }
  std::printf("bench_dds: domain %u, loopback config (embedded; %s for ddsperf)\n", a.domain, config.c_str());
  std::vector<MiddleSpec> specs = a.services;
  if (specs.empty() || a.relay_too) {
    MiddleSpec relay{a.pipeline ? "relay" : "copy-relay",
                     {self, "--relay", "--domain", "{domain}", a.pipeline ? "--relay" : "--no-pipeline",
                      a.batch ? "--batch" : "--relay", a.relay_listener ? "--relay-listener" : "--relay",
                      a.relay_batch ? "--relay-batch" : "--relay"},
                     a.relay_batch};
    if (a.relay_batch) relay.label += "-batch";
    if (!a.security.empty()) relay.argv.insert(relay.argv.end(), {"--security", a.security});  // as service
    specs.insert(specs.begin(), relay);  // first: every other one's latency is also given as a ratio to it
  }
  // Middle k on domain + 2k (ddsperf on domain + 1).
  std::vector<Middle> mids(specs.size());
  for (std::size_t k = 0; k < specs.size(); ++k) {
    Middle& m = mids[k];
    m.spec = specs[k];
    m.domain = a.domain + 2 * static_cast<std::uint32_t>(k);
    if (m.spec.argv.end() == std::find(m.spec.argv.begin(), m.spec.argv.end(), "{domain}") && k > 0) {
      std::fprintf(stderr, "bench_dds: with several middle processes, each --service needs '--domain {domain}'\n");
      return 2;
    }
    for (auto& w : m.spec.argv) {
      if (w == "{domain}") w = std::to_string(m.domain);
    }
    std::string cmd;
    for (const auto& w : m.spec.argv) cmd += (cmd.empty() ? "" : " ") + w;
    std::printf("middle process %zu (%s, domain %u, fed %s, read on %s): %s\n", k + 1, m.spec.label.c_str(), m.domain,
                m.spec.raw_batch ? tp::kRawBatchTopic : tp::kRawTopic,
                m.spec.batch ? tp::kCorrectedBatchTopic : tp::kCorrectedTopic, cmd.c_str());
    m.pid = spawnArgs(m.spec.argv, std::nullopt);
    if (m.pid <= 0) {
      std::fprintf(stderr, "bench_dds: cannot start %s\n", m.spec.argv.front().c_str());
      return 1;
    }
  }
  fs::path security_xml;
  if (!a.security.empty()) {
    security_xml = dir / "security.xml";
    std::ofstream(security_xml) << tp::securityConfigFragment(tp::securityFiles(a.security, "bench"));
    std::printf("DDS Security: %s, role bench here and for ddsperf, service for the relay (a --service "
                "command gives its own --security and --role)\n", a.security.c_str());
  }
  int rc = 0;
  const Ddsperf ddsperf{a.domain + 1, config, dir, security_xml};
  const int paced_hz = 100 * a.latency_sensors;
  {
    for (Middle& m : mids) {
      m.p.emplace(m.domain);
      m.w.emplace(*m.p, m.spec.raw_batch);
      m.r.emplace(*m.p, m.spec.batch);
    }
    tp::setWriteBatching(a.batch);  // after the participants: Cyclone applies it to existing domains
    for (Middle& m : mids) {
      if (!m.w->waitForReaders(1, 10s) || !m.r->waitForWriters(1, 10s)) {
        std::fprintf(stderr, "bench_dds: middle process %s did not match within 10 s\n", m.spec.label.c_str());
        rc = 1;
      }
    }
    if (rc == 0) {
      std::this_thread::sleep_for(500ms);  // discovery settles
      const std::size_t need = static_cast<std::size_t>((a.rounds * 2 * a.latency_seconds + a.seconds * a.throughput_rounds) * std::max(1.0, a.rate)) + 16;
      const Streams streams = imucal::bench::serviceStreams(16, std::min<std::size_t>(need, 20000));
      std::vector<std::size_t> cursor(mids.size(), 0);
      // Warm-up: the pipelines' first solves.
      for (std::size_t k = 0; k < mids.size(); ++k) {
        (void)runPhase(*mids[k].w, *mids[k].r, streams, cursor[k], a.latency_sensors, 100.0, 1.0, 1'000'000, "lat", Taking::waitset);
      }
      // Latency, in rounds: each middle process's samples taken by a waitset, then ddsperf alike
      // with waitsets, then the same with listeners (the middle processes idle while another
      // runs), so that all see the same moments of this shared machine; the ratio of each round,
      // and their median. First paced (our sensors at 100 Hz, ddsperf at the same total rate),
      // then closed loop (the next sample when the last came back; ddsperf's ping as fast as it
      // goes). ddsperf prints half its round trip, its one-hop latency: process_pong records
      // (now - source timestamp) / 2 (ddsperf.c; the same division is in Debian's 0.10.2 binary).
      auto latencyRounds = [&](bool closed) {
        const char* pacing = closed ? "closed_loop" : "paced";
        // Two closed loops at once would compete for the cores: only paced rounds run together.
        const bool together = a.concurrent && !closed;
        if (closed) {
          std::printf("\nclosed loop: raw -> middle -> corrected (2 DDS hops), the next sample written when the last "
                      "came back, %d sensors in turn, %d rounds of %.1f s per mode and middle process; ddsperf "
                      "ping/pong as fast as it goes in between:\n",
                      a.latency_sensors, a.rounds, a.latency_seconds);
        } else {
          std::printf("\npaced: raw -> middle -> corrected (2 DDS hops), %d sensors x 100 Hz, %d rounds of %.1f s per "
                      "mode and middle process; ddsperf ping/pong paced at %d Hz %s:\n",
                      a.latency_sensors, a.rounds, a.latency_seconds, paced_hz,
                      together ? "at the same time (on its own domain)" : "in between");
        }
        const std::size_t nm = mids.size();
        std::vector<std::array<std::vector<std::int64_t>, 2>> pooled(nm);
        std::vector<std::array<std::vector<double>, 2>> ours(nm), ratio(nm), vs_first(nm);
        std::array<std::vector<double>, 2> theirs, theirs_p99;
        for (int round = 0; round < a.rounds; ++round) {
          for (const Taking mode : {Taking::waitset, Taking::listener}) {
            if (a.taking.count(nameOf(mode)) == 0) continue;
            const int m = static_cast<int>(mode);
            std::optional<Latency> d;
            auto runDdsperf = [&] {
              d = ddsperf.pingPong(a.latency_seconds * static_cast<double>(together ? nm : 1), closed ? 0 : paced_hz,
                                   mode, std::string(nameOf(mode)) + "_" + pacing);
            };
            std::thread beside;
            if (a.ddsperf && together) {
              beside = std::thread(runDdsperf);
              std::this_thread::sleep_for(1300ms);  // its discovery second, which it leaves out
            }
            std::vector<PhaseResult> l(nm);
            for (std::size_t k = 0; k < nm; ++k) {
              l[k] = runPhase(*mids[k].w, *mids[k].r, streams, cursor[k], a.latency_sensors, closed ? 0.0 : 100.0,
                              a.latency_seconds, 0, "lat", mode);
            }
            if (beside.joinable()) {
              beside.join();
            } else if (a.ddsperf) {
              runDdsperf();
            }
            if (d) {
              theirs[m].push_back(d->median_us);
              theirs_p99[m].push_back(d->p99_us);
            }
            for (std::size_t k = 0; k < nm; ++k) {
              const Slow slow = slowOf(l[k].samples_ns, 1'000'000);
              std::printf("  round %d, %-8s %-14s: median %7.1f us p99 %7.1f us (%lu of %lu; over 1 ms: %zu in %zu "
                          "runs, longest %zu)",
                          round + 1, nameOf(mode), mids[k].spec.label.c_str(), l[k].latency.median_us,
                          l[k].latency.p99_us, static_cast<unsigned long>(l[k].received),
                          static_cast<unsigned long>(l[k].written), slow.n, slow.runs, slow.longest);
              ours[k][m].push_back(l[k].latency.median_us);
              pooled[k][m].insert(pooled[k][m].end(), l[k].samples_ns.begin(), l[k].samples_ns.end());
              if (k > 0) {
                vs_first[k][m].push_back(l[k].latency.median_us / l[0].latency.median_us);
                std::printf("; / %s %.2f", mids[0].spec.label.c_str(), vs_first[k][m].back());
              }
              if (d) {
                ratio[k][m].push_back(l[k].latency.median_us / d->median_us);
                std::printf("; / ddsperf one-hop %.2f", ratio[k][m].back());
              }
              std::printf("\n");
            }
            if (d) {
              std::printf("  round %d, %-8s %-14s: one-hop median %7.1f us p99 %7.1f us\n", round + 1, nameOf(mode),
                          "ddsperf", d->median_us, d->p99_us);
            }
          }
        }
        for (const Taking mode : {Taking::waitset, Taking::listener}) {
          if (a.taking.count(nameOf(mode)) == 0) continue;
          const int m = static_cast<int>(mode);
          for (std::size_t k = 0; k < nm; ++k) {
            const Latency all = latencyOf(pooled[k][m]);
            const std::string what = mids[k].spec.label + ": raw written -> corrected taken, " + pacing + ", " + nameOf(mode);
            printLatency(what.c_str(), all);
            std::printf("RESULT %s %s taking=%s lat_median_us=%.1f lat_p99_us=%.1f round_medians_median_us=%.1f\n",
                        mids[k].spec.label.c_str(), pacing, nameOf(mode), all.median_us, all.p99_us, medianOf(ours[k][m]));
            if (!ratio[k][m].empty()) {
              std::printf("RESULT ratio %s %s taking=%s ddsperf_one_hop_median_us=%.1f median/ddsperf_one_hop=%.2f "
                          "(median of %zu rounds, min %.2f, max %.2f); ddsperf p99 (median of rounds) %.1f us, "
                          "pooled p99 / it %.2f\n",
                          mids[k].spec.label.c_str(), pacing, nameOf(mode), medianOf(theirs[m]), medianOf(ratio[k][m]),
                          ratio[k][m].size(), *std::min_element(ratio[k][m].begin(), ratio[k][m].end()),
                          *std::max_element(ratio[k][m].begin(), ratio[k][m].end()), medianOf(theirs_p99[m]),
                          all.p99_us / std::max(1e-9, medianOf(theirs_p99[m])));
            }
            if (!vs_first[k][m].empty()) {
              std::printf("RESULT ratio %s/%s %s taking=%s median_ratio=%.2f (median of %zu rounds, min %.2f, max %.2f); "
                          "pooled medians %.1f / %.1f us = %.2f\n",
                          mids[k].spec.label.c_str(), mids[0].spec.label.c_str(), pacing, nameOf(mode),
                          medianOf(vs_first[k][m]), vs_first[k][m].size(),
                          *std::min_element(vs_first[k][m].begin(), vs_first[k][m].end()),
                          *std::max_element(vs_first[k][m].begin(), vs_first[k][m].end()), all.median_us,
                          latencyOf(pooled[0][m]).median_us, all.median_us / latencyOf(pooled[0][m]).median_us);
            }
          }
        }
      };
      if (a.phases.count("paced") != 0) latencyRounds(false);
      if (a.phases.count("closed") != 0) latencyRounds(true);
      if (a.phases.count("throughput") != 0) {
        std::vector<std::vector<double>> cpu(mids.size());
        for (int round = 0; round < a.throughput_rounds; ++round) {
          for (std::size_t k = 0; k < mids.size(); ++k) {
            Middle& mid = mids[k];
            const double cpu0 = cpuSeconds(mid.pid);
            const long long overflows0 = udpRcvbufErrors();
            const PhaseResult thr =
                runPhase(*mid.w, *mid.r, streams, cursor[k], a.sensors, a.rate, a.seconds, 1'000'000, "thr", Taking::waitset);
            const double cpu_us =
                (cpuSeconds(mid.pid) - cpu0) * 1e6 / static_cast<double>(std::max<std::uint64_t>(1, thr.written));
            cpu[k].push_back(cpu_us);
            // Out: corrected samples over the time until the last one arrived, so a service that
            // falls behind (and drains its backlog after the writer stopped) is not credited with
            // the in rate.
            const double out_per_s = static_cast<double>(thr.received) / std::max(thr.seconds, thr.drained_seconds);
            std::printf("\n%s, throughput round %d: %d sensors x %.0f Hz for %.1f s: raw in %.0f /s, corrected out %.0f /s "
                        "(last received %.1f s after the first write; received %lu of %lu, %.3f %% lost)\n",
                        mid.spec.label.c_str(), round + 1, a.sensors, a.rate, thr.seconds,
                        static_cast<double>(thr.written) / thr.seconds, out_per_s, thr.drained_seconds,
                        static_cast<unsigned long>(thr.received), static_cast<unsigned long>(thr.written),
                        100.0 * (1.0 - static_cast<double>(thr.received) / static_cast<double>(std::max<std::uint64_t>(1, thr.written))));
            const long long overflows = udpRcvbufErrors() - overflows0;
            std::printf("  UDP datagrams dropped by full socket receive buffers (the machine's RcvbufErrors): %lld\n",
                        overflows0 < 0 ? -1 : overflows);
            printLatency("raw written -> corrected taken (loaded)", thr.latency);
            // The middle process's CPU per raw sample written does not depend on what else the
            // machine runs: the rate one core could sustain is 1e6 / cpu_us (its threads may use
            // more than one core).
            std::printf("  middle process CPU: %.2f us per raw sample over the throughput phase (one core: %.0f samples/s)\n",
                        cpu_us, cpu_us > 0 ? 1e6 / cpu_us : 0.0);
            std::printf("RESULT %s cpu_us_per_sample=%.2f lost=%lu dropped_datagrams=%lld\n", mid.spec.label.c_str(), cpu_us,
                        static_cast<unsigned long>(thr.written - std::min(thr.written, thr.received)), overflows);
            std::printf("RESULT %s loaded_median_us=%.1f loaded_p99_us=%.1f in_per_s=%.0f out_per_s=%.0f\n",
                        mid.spec.label.c_str(), thr.latency.median_us, thr.latency.p99_us,
                        static_cast<double>(thr.written) / thr.seconds, out_per_s);
          }
        }
        if (a.throughput_rounds > 1) {
          for (std::size_t k = 0; k < mids.size(); ++k) {
            std::printf("RESULT %s cpu_us_per_sample rounds:", mids[k].spec.label.c_str());
            for (double c : cpu[k]) std::printf(" %.2f", c);
            std::printf(" (median %.2f)\n", medianOf(cpu[k]));
          }
        }
      }
    }
  }
  for (Middle& m : mids) ::kill(m.pid, SIGTERM);
  for (Middle& m : mids) waitPid(m.pid);
  if (a.ddsperf && rc == 0 && a.phases.count("throughput") != 0) {
    std::printf("\nddsperf (same config, 160-byte KS samples):\n");
    if (const std::optional<double> rate = ddsperf.pubSub(a.latency_seconds)) {
      std::printf("  pub/sub as fast as possible: %.0f samples/s\nRESULT ddsperf sub_per_s=%.0f\n", *rate, *rate);
    } else {
      std::printf("  sub: no result (see %s)\n", (dir / "sub.txt").c_str());
    }
  }
  if (rc == 0 && !a.ddsperf) fs::remove_all(dir);
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  bool is_relay = false;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "bench_dds: %s needs a value\n", k.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (k == "--relay") is_relay = true;
    else if (k == "--sensors") a.sensors = std::stoi(val());
    else if (k == "--rate") a.rate = std::stod(val());
    else if (k == "--seconds") a.seconds = std::stod(val());
    else if (k == "--latency-sensors") a.latency_sensors = std::stoi(val());
    else if (k == "--latency-seconds") a.latency_seconds = std::stod(val());
    else if (k == "--domain") a.domain = static_cast<std::uint32_t>(std::stoul(val()));
    else if (k == "--service" || k == "--service-batch" || k == "--service-batches") {
      const std::vector<std::string> words = splitWords(val());
      if (words.empty()) {
        std::fprintf(stderr, "bench_dds: %s needs a command\n", k.c_str());
        return 2;
      }
      const bool batch = k == "--service-batch" || k == "--service-batches";
      const bool raw_batch = k == "--service-batches";
      a.services.push_back({"service" + std::to_string(a.services.size() + 1) + (raw_batch ? "-batches" : batch ? "-batch" : ""),
                            words, batch, raw_batch});
    }
    else if (k == "--relay-too") a.relay_too = true;
    else if (k == "--relay-batch") a.relay_batch = true;
    else if (k == "--throughput-rounds") a.throughput_rounds = std::max(1, std::stoi(val()));
    else if (k == "--no-ddsperf") a.ddsperf = false;
    else if (k == "--no-pipeline") a.pipeline = false;
    else if (k == "--batch") a.batch = true;
    else if (k == "--relay-listener") a.relay_listener = true;
    else if (k == "--rounds") a.rounds = std::max(1, std::stoi(val()));
    else if (k == "--concurrent") a.concurrent = true;
    else if (k == "--security") a.security = val();
    else if (k == "--phases" || k == "--taking") {
      const std::set<std::string> known = k == "--phases" ? Args{}.phases : Args{}.taking;  // the defaults: all
      std::set<std::string>& chosen = k == "--phases" ? a.phases : a.taking;
      chosen.clear();
      std::stringstream list(val());
      for (std::string item; std::getline(list, item, ',');) {
        if (known.count(item) == 0) {
          std::fprintf(stderr, "bench_dds: %s: unknown '%s'\n", k.c_str(), item.c_str());
          return 2;
        }
        chosen.insert(item);
      }
    } else {
      std::fprintf(stderr, "usage: bench_dds [--sensors N] [--rate HZ] [--seconds S] [--latency-sensors N] "
                           "[--latency-seconds S] [--domain D] [--service CMD]... [--service-batch CMD]... [--service-batches CMD]... [--relay-too] [--relay-batch] "
                           "[--throughput-rounds N] [--no-ddsperf] [--no-pipeline] [--batch] "
                           "[--relay-listener] [--rounds N] [--concurrent] [--phases paced,closed,throughput] "
                           "[--taking waitset,listener] [--security DIR]\n");
      return 2;
    }
  }
  if (!a.security.empty()) {  // DDS Security (docs/security.md): every participant of this process
    const tp::SecurityFiles files = tp::securityFiles(a.security, is_relay ? "service" : "bench");
    if (auto why = tp::securityProblem(files, std::chrono::duration_cast<std::chrono::seconds>(
                                                  std::chrono::system_clock::now().time_since_epoch())
                                                  .count())) {
      std::fprintf(stderr, "bench_dds: --security %s: %s\n", a.security.c_str(), why->c_str());
      return 2;
    }
    tp::setProcessSecurity(files);
  }
  try {
    if (is_relay) return relay(a.domain, a.pipeline, a.batch, a.relay_listener, a.relay_batch);
    return measure(a, "/proc/self/exe");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_dds: %s\n", e.what());
    return 1;
  }
}
