// Overlapping Allan deviation speed (issue 6: "one hour at 100 Hz in well under a second").
// Each benchmark computes the whole curve (10 points per decade, 3 axes, confidence intervals)
// and the noise coefficients of a simulated stationary log; the log is made once, outside the
// timing. Cost is O(N) per cluster time, so the 1-hour case should take about 6× the 10-minute
// one and 2× the 1-hour case at 50 Hz.
//   build-*/bin/bench_allan --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <imucal/estimator/gyro_characterisation.hpp>
#include <imucal/simulation/gyro_cases.hpp>

#include <vector>

namespace {

std::vector<imucal::Vec3> stationary(double duration_s, double rate_hz) {
  imucal::sim::GyroCaseOptions o;
  o.duration_s = duration_s;
  o.rate_hz = rate_hz;
  o.seed = 1;
  auto c = imucal::sim::simulateGyroStationary(o);
  std::vector<imucal::Vec3> r;
  for (const auto& s : c.value().samples) r.push_back(s.gyro_dps);
  return r;
}

void BM_Allan(benchmark::State& state) {
  const double duration_s = static_cast<double>(state.range(0));
  const double rate_hz = static_cast<double>(state.range(1));
  const std::vector<imucal::Vec3> r = stationary(duration_s, rate_hz);
  const imucal::AllanOptions o;
  for (auto _ : state) {
    auto a = imucal::allanDeviation(r, 1.0 / rate_hz, o);
    auto c = imucal::fitNoiseCoefficients(a.value(), o);
    benchmark::DoNotOptimize(c);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(r.size()));
  state.counters["samples"] = static_cast<double>(r.size());
}
BENCHMARK(BM_Allan)
    ->Args({600, 100})
    ->Args({3600, 50})
    ->Args({3600, 100})
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime();

}  // namespace
