// imucal simulate --publish: K simulated IMUs (the service scenario, seed + i each) published on
// imucal/raw in real time, a drop-in source for another process's `imucal run --source dds`.
#include <imucal/simulation/scenario.hpp>
#include <imucal/transport/transport.hpp>

#include <chrono>
#include <csignal>
#include <iostream>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "dds_cli.hpp"
#include "json_io.hpp"
#include "stop_signals.hpp"

namespace imucal::app {

namespace {
std::atomic<bool> g_stop{false};
extern "C" void imucal_dds_cli_on_stop(int /*sig*/) { g_stop.store(true); }

Json truthOf(const sim::SensorTruth& t) {
  return {{"D", toJson(t.D)},
          {"b", toJson(t.b)},
          {"v_world", toJson(t.v_world)},
          {"noise_sigma", t.noise_sigma},
          {"A", toJson(t.idealA())},
          {"radius", t.radius()}};
}
}  // namespace

std::atomic<bool>& installStopSignals() {
  static const ScopedStopSignals signals(imucal_dds_cli_on_stop);  // once; restored at exit
  return g_stop;
}

int simulatePublish(const PublishArgs& a) {
  auto fail = [](const std::string& msg) {
    std::cerr << "imucal simulate --publish: " << msg << '\n';
    return kExitFailed;
  };
  std::vector<sim::ScenarioGenerator> gens;
  std::vector<std::string> ids;
  Json truth{{"format", "imucal.truth-sensors/1"},
             {"model", "the service scenario (simulation/scenario.hpp) with seed + i per sensor; "
                       "ideal correction A = inv(D); gyro bias is the initial bias (it walks)"},
             {"seed", a.seed},
             {"rate_hz", a.rate_hz},
             {"sensors", Json::object()}};
  for (int i = 0; i < a.sensors; ++i) {
    sim::ScenarioOptions so = sim::defaultServiceScenario();
    so.base.seed = a.seed + static_cast<std::uint64_t>(i);
    so.base.rate_hz = a.rate_hz;
    auto g = sim::ScenarioGenerator::create(so);
    if (!g) return fail(g.error());
    ids.push_back(a.id_prefix + std::to_string(i));
    const sim::GyroTruth& gt = g.value().gyro();
    truth["sensors"][ids.back()] = {{"seed", so.base.seed},
                                    {"accel", truthOf(g.value().accel())},
                                    {"mag", truthOf(g.value().mag())},
                                    {"gyro",
                                     {{"bias_dps", toJson(gt.bias_dps)},
                                      {"scale", toJson(gt.scale)},
                                      {"noise_dps", gt.noise_dps}}}};
    gens.push_back(std::move(g).value());
  }
  std::atomic<bool>& stop = installStopSignals();
  if (const int sig = stopSignalSeen().load()) return exitStoppedAtStartup("simulate", sig, "nothing published or written");
  if (!a.truth.empty()) {
    auto ok = writeFileAtomically(a.truth, dumpJson(truth, 2) + "\n");
    if (!ok) return fail(ok.error());
  }
  try {
    transport::Participant participant(a.domain);
    transport::setWriteBatching(true);  // the samples of one period leave together (flush below)
    transport::RawWriter writer(participant);
    if (a.wait_for_readers) {
      while (!stop.load() && !writer.waitForReaders(1, std::chrono::milliseconds(100))) {
      }
    }
    const auto period = std::chrono::duration<double>(1.0 / a.rate_hz);
    const std::uint64_t total =
        a.duration_s > 0.0 ? static_cast<std::uint64_t>(std::llround(a.duration_s * a.rate_hz)) : 0;
    const auto t0 = std::chrono::steady_clock::now();
    std::uint64_t k = 0;
    bool behind_warned = false;
    transport::RawMessage m;
    std::cerr << "publishing " << a.sensors << " simulated sensor(s) (" << ids.front()
              << (a.sensors > 1 ? ".." + ids.back() : std::string()) << ") at " << a.rate_hz
              << " Hz on imucal/raw, DDS domain " << a.domain << '\n';
    while (!stop.load() && (total == 0 || k < total)) {
      const auto due = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                period * static_cast<double>(k));
      std::this_thread::sleep_until(due);
      for (std::size_t i = 0; i < gens.size(); ++i) {
        m.sensor_id = ids[i];
        m.sample = gens[i].next().sample;
        writer.write(m);
      }
      writer.flush();
      ++k;
      // Said once: more than this machine can simulate and send, so time runs slow.
      const double behind_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - due).count();
      if (!behind_warned && behind_s > 1.0) {
        behind_warned = true;
        const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::cerr << "imucal simulate: warning: publishing runs " << behind_s << " s behind real time: "
                  << a.sensors << " sensors at " << a.rate_hz << " Hz ask for " << a.sensors * a.rate_hz
                  << " samples/s, this machine sends about "
                  << static_cast<double>(k * gens.size()) / elapsed_s << "\n";
      }
    }
    const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::cerr << "published " << k * gens.size() << " samples (" << k << " per sensor) in " << elapsed_s << " s"
              << (stop.load() ? ", stopped by a signal" : "") << '\n';
  } catch (const transport::Error& e) {
    return fail(e.what());
  }
  return kExitOk;
}

}  // namespace imucal::app
