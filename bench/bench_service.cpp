// bench_service: CPU per raw sample of the service of `imucal run` (service/src/service.cpp) in process,
// without DDS (a sink that drops everything), for one sensor and for many sensors fed round robin
// as `run --source dds` sees them (docs/dds.md: what limits the DDS service's throughput).
//
//   BM_ServiceStartup/K   the first 500 samples (5 s at 100 Hz) of K sensors from a cold start:
//                         the ellipsoids collect and solve often, the gyro filter is not running
//   BM_ServiceSteady/K    samples 3000.. of K sensors (after 30 s of the default service scenario:
//                         the ellipsoids hand over, the gyro filter runs)
//
// Each sample of the loop is one Service::update (pipeline, accept decisions, correction, status
// once a second per sensor); items_per_second is raw samples per second on one core.
#include <benchmark/benchmark.h>

#include <cstddef>
#include <string>
#include <vector>

#include <imucal/service/service.hpp>
#include <imucal/service/state_file.hpp>
#include "service_streams.hpp"

namespace {

using imucal::Sample;

const std::vector<std::vector<Sample>>& data() {
  static const auto d = imucal::bench::serviceStreams(8, 6000);
  return d;
}

imucal::service::ServiceOptions options() {
  imucal::service::ServiceOptions o;
  o.online.rate_hz = 100.0;
  return o;
}

std::vector<std::string> ids(std::size_t k) {
  std::vector<std::string> v;
  for (std::size_t i = 0; i < k; ++i) v.push_back("sensor" + std::to_string(i));
  return v;
}

/// Feeds samples [from, to) of every sensor, round robin (sample k of every sensor, then k + 1).
void feed(imucal::service::Service& svc, const std::vector<std::string>& id, std::size_t from, std::size_t to) {
  const auto& d = data();
  for (std::size_t k = from; k < to; ++k) {
    for (std::size_t i = 0; i < id.size(); ++i) svc.update(id[i], d[i % d.size()][k]);
  }
}

void BM_ServiceStartup(benchmark::State& state) {
  const auto id = ids(static_cast<std::size_t>(state.range(0)));
  (void)data();  // simulated before the clock runs
  imucal::service::NullSink sink;
  for (auto _ : state) {
    state.PauseTiming();
    auto svc = std::make_unique<imucal::service::Service>(options(), sink);
    state.ResumeTiming();
    feed(*svc, id, 0, 500);
    state.PauseTiming();
    svc.reset();
    state.ResumeTiming();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(id.size()) * 500);
}
BENCHMARK(BM_ServiceStartup)->Arg(1)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_ServiceSteady(benchmark::State& state) {
  const auto id = ids(static_cast<std::size_t>(state.range(0)));
  imucal::service::NullSink sink;
  imucal::service::Service svc(options(), sink);
  feed(svc, id, 0, 3000);
  std::size_t k = 3000;
  for (auto _ : state) {
    feed(svc, id, k, k + 100);
    k += 100;
    if (k + 100 > data().front().size()) state.SkipWithError("ran out of simulated samples");
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(id.size()) * 100);
}
BENCHMARK(BM_ServiceSteady)->Arg(1)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond)->Iterations(20);

/// A state save of K sensors (after 3000 samples each): the snapshot (Service::saveState, taken
/// where the service runs) and the JSON encoding (encodeState) apart.
void BM_ServiceSnapshot(benchmark::State& state) {
  const auto id = ids(static_cast<std::size_t>(state.range(0)));
  imucal::service::NullSink sink;
  imucal::service::Service svc(options(), sink);
  feed(svc, id, 0, 3000);
  for (auto _ : state) benchmark::DoNotOptimize(svc.saveState());
}
BENCHMARK(BM_ServiceSnapshot)->Arg(1000)->Unit(benchmark::kMillisecond)->Iterations(5);

void BM_ServiceEncodeState(benchmark::State& state) {
  const auto id = ids(static_cast<std::size_t>(state.range(0)));
  imucal::service::NullSink sink;
  imucal::service::Service svc(options(), sink);
  feed(svc, id, 0, 3000);
  const imucal::service::ServiceState st = svc.saveState();
  std::size_t bytes = 0;
  for (auto _ : state) bytes = imucal::service::encodeState(st).value().size();
  state.counters["bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_ServiceEncodeState)->Arg(1000)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
