// bench_state: the cost of saving the service's state (`imucal run --state FILE`), JSON against
// the compact state (FILE.cbor: state_compact.hpp), for K = 1, 100 and 1000 sensors whose states
// are those of the default service scenario after 40 s at 100 Hz (every sensor's accel, mag and
// gyro calibrated: counter all3 is the fraction of sensors so).
//
//   BM_Snapshot/K            the service thread's part of a full save (Service::saveState)
//   BM_SnapshotChanged10/K   its part of an incremental save, 10 % of the sensors changed since the
//                            save before (Service::saveChanged; a sample to each of them first)
//   BM_EncodeJson/K, BM_EncodeCompact/K     the background thread's encoding (counter bytes: the file)
//   BM_DecodeJson/K, BM_DecodeCompact/K     reading it back (the checks included)
//   BM_JournalSave10/K       the background part of an incremental save to a compact file (one
//                            journal entry of the 10 % changed sensors, appended and fsynced;
//                            counter bytes: the entry, on_disk: base + journal after the save)
//
// docs/service.md (State file) has a table of one run and the command.
#include <benchmark/benchmark.h>

#include <cstddef>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <unistd.h>

#include <imucal/service/service.hpp>
#include <imucal/service/state_compact.hpp>
#include <imucal/service/state_file.hpp>
#include "service_streams.hpp"

namespace {

using imucal::Sample;
using namespace imucal::service;

constexpr std::size_t kWarmSamples = 4000;   // 40 s at 100 Hz: every estimator calibrated
constexpr std::size_t kStreamSamples = 6000;

const std::vector<std::vector<Sample>>& data() {
  static const auto d = imucal::bench::serviceStreams(8, kStreamSamples);
  return d;
}

/// A service of K sensors fed kWarmSamples each (made once per K), and the next sample of each.
struct Fleet {
  NullSink sink;
  std::unique_ptr<Service> svc;
  std::vector<std::string> ids;
  std::vector<std::size_t> next;
  std::size_t round = 0;
  double all3 = 0;

  explicit Fleet(std::size_t k) {
    ServiceOptions o;
    o.online.rate_hz = 100.0;
    svc = std::make_unique<Service>(o, sink);
    for (std::size_t i = 0; i < k; ++i) ids.push_back("sensor" + std::to_string(i));
    const auto& d = data();
    for (std::size_t t = 0; t < kWarmSamples; ++t) {
      for (std::size_t i = 0; i < k; ++i) svc->update(ids[i], d[i % d.size()][t]);
    }
    next.assign(k, kWarmSamples);
    std::size_t n = 0;
    for (const SensorSummary& m : svc->summary()) {
      bool all = true;
      for (imucal::OnlineState s : m.state) all = all && s == imucal::OnlineState::calibrated;
      n += all ? 1 : 0;
    }
    all3 = static_cast<double>(n) / static_cast<double>(k);
  }
  /// One more sample to a tenth of the sensors (another tenth each call; at least one sensor).
  void touchTenth() {
    const std::size_t k = ids.size();
    const std::size_t n = std::max<std::size_t>(1, k / 10);
    const auto& d = data();
    for (std::size_t j = 0; j < n; ++j) {
      const std::size_t i = (round * n + j) % k;
      if (next[i] >= kStreamSamples) next[i] = kWarmSamples;  // (never reached in these runs)
      svc->update(ids[i], d[i % d.size()][next[i]++]);
    }
    ++round;
  }
};

Fleet& fleet(std::size_t k) {
  static std::map<std::size_t, std::unique_ptr<Fleet>> fleets;
  auto& f = fleets[k];
  if (!f) f = std::make_unique<Fleet>(k);
  return *f;
}

std::size_t K(const benchmark::State& state) { return static_cast<std::size_t>(state.range(0)); }

void BM_Snapshot(benchmark::State& state) {
  Fleet& f = fleet(K(state));
  for (auto _ : state) benchmark::DoNotOptimize(f.svc->saveState());
  state.counters["all3"] = f.all3;
}

void BM_SnapshotChanged10(benchmark::State& state) {
  Fleet& f = fleet(K(state));
  (void)f.svc->saveChanged(true);
  std::size_t changed = 0;
  for (auto _ : state) {
    state.PauseTiming();
    f.touchTenth();
    state.ResumeTiming();
    StateDelta d = f.svc->saveChanged(false);
    changed = d.changed.size();
    benchmark::DoNotOptimize(d);
  }
  state.counters["changed"] = static_cast<double>(changed);
}

void BM_EncodeJson(benchmark::State& state) {
  const ServiceState st = fleet(K(state)).svc->saveState();
  std::size_t bytes = 0;
  for (auto _ : state) bytes = encodeState(st).value().size();
  state.counters["bytes"] = static_cast<double>(bytes);
}

void BM_EncodeCompact(benchmark::State& state) {
  const ServiceState st = fleet(K(state)).svc->saveState();
  std::size_t bytes = 0;
  for (auto _ : state) bytes = encodeCompactState(st, 1).value().size();
  state.counters["bytes"] = static_cast<double>(bytes);
}

void BM_DecodeJson(benchmark::State& state) {
  const std::string text = encodeState(fleet(K(state)).svc->saveState()).value();
  for (auto _ : state) {
    auto st = decodeState(text, "bench");
    if (!st) state.SkipWithError(st.error().c_str());
    benchmark::DoNotOptimize(st);
  }
}

void BM_DecodeCompact(benchmark::State& state) {
  const std::string bytes = encodeCompactState(fleet(K(state)).svc->saveState(), 1).value();
  for (auto _ : state) {
    auto st = decodeCompactState(bytes, "bench");
    if (!st) state.SkipWithError(st.error().c_str());
    benchmark::DoNotOptimize(st);
  }
}

void BM_JournalSave10(benchmark::State& state) {
  Fleet& f = fleet(K(state));
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("bench_state." + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "s.cbor").string();
  CompactStateWriter w(path);
  if (auto why = w.saveDelta(f.svc->saveChanged(true))) state.SkipWithError(why->c_str());
  std::size_t entry = 0, full = w.fullSaves();
  for (auto _ : state) {
    state.PauseTiming();
    f.touchTenth();
    StateDelta d = f.svc->saveChanged(false);
    const std::size_t before = w.journalBytes();
    state.ResumeTiming();
    if (auto why = w.saveDelta(std::move(d))) state.SkipWithError(why->c_str());
    if (w.journalBytes() > before) entry = w.journalBytes() - before;
  }
  state.counters["bytes"] = static_cast<double>(entry);
  state.counters["on_disk"] = static_cast<double>(w.baseBytes() + w.journalBytes());
  state.counters["compactions"] = static_cast<double>(w.fullSaves() - full);
  std::filesystem::remove_all(dir);
}

#define IMUCAL_STATE_BENCH(fn, iters) \
  BENCHMARK(fn)->Arg(1)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond)->Iterations(iters)

IMUCAL_STATE_BENCH(BM_Snapshot, 5);
IMUCAL_STATE_BENCH(BM_SnapshotChanged10, 5);
IMUCAL_STATE_BENCH(BM_EncodeJson, 3);
IMUCAL_STATE_BENCH(BM_EncodeCompact, 3);
IMUCAL_STATE_BENCH(BM_DecodeJson, 3);
IMUCAL_STATE_BENCH(BM_DecodeCompact, 3);
IMUCAL_STATE_BENCH(BM_JournalSave10, 4);

}  // namespace
