// Speed of the batch ellipsoid fits on the lab case (issue 2, Acceptance): `lab` with 20
// iterations on 50 000 samples and `mle` on 3000 samples should each take a few milliseconds.
// naive on 50 000 and mle on 1000 and 50 000 show how the cost scales with N.
//
// The data are the accelerometer of the simulated lab case (seed fixed, full coverage, σ = 5 %,
// quantised), made once per sample count outside the timed loop. items_per_second is samples/s.
#include <benchmark/benchmark.h>

#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/simulation/tumble.hpp>

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace {

using imucal::EllipsoidFitOptions;
using imucal::EllipsoidMethod;
using imucal::Vec3;

constexpr std::uint64_t kSeed = 20240601;

/// Accelerometer readings [g] of the lab case with n samples, simulated once per n; empty when the
/// simulator refuses the options.
const std::vector<Vec3>& labAccel(std::size_t n) {
  static std::map<std::size_t, std::vector<Vec3>> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  imucal::sim::TumbleOptions o;
  o.samples = n;
  o.seed = kSeed;
  o.coverage = imucal::sim::Coverage::full;
  auto data = imucal::sim::simulateTumble(o);
  std::vector<Vec3> m;
  if (data) {
    m.reserve(n);
    for (const imucal::Sample& s : data.value().samples) m.push_back(s.accel_g);
  }
  return cache.emplace(n, std::move(m)).first->second;
}

void runFit(benchmark::State& state, EllipsoidMethod method) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const std::vector<Vec3>& m = labAccel(n);
  if (m.size() != n) {
    state.SkipWithError("simulateTumble failed");
    return;
  }
  EllipsoidFitOptions opt;
  opt.lab_iterations = 20;
  int iterations = 0;
  for (auto _ : state) {
    auto fit = imucal::fitEllipsoid(m, method, opt);
    if (!fit) {
      state.SkipWithError(fit.error().message.c_str());
      break;
    }
    iterations = fit.value().iterations;
    benchmark::DoNotOptimize(fit.value().cal.b.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(n));
  state.counters["fit_iterations"] = iterations;
}

void BM_EllipsoidNaive(benchmark::State& state) { runFit(state, EllipsoidMethod::naive); }
void BM_EllipsoidLab20(benchmark::State& state) { runFit(state, EllipsoidMethod::lab); }
void BM_EllipsoidMle(benchmark::State& state) { runFit(state, EllipsoidMethod::mle); }

}  // namespace

BENCHMARK(BM_EllipsoidNaive)->Arg(50'000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EllipsoidLab20)->Arg(50'000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EllipsoidMle)->Arg(1'000)->Arg(3'000)->Arg(50'000)->Unit(benchmark::kMillisecond);
