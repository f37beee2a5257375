#pragma once
// Simulated 100 Hz streams of the default service scenario (simulation/scenario.hpp) for the
// service benchmarks (bench_dds, bench_service): stream i has seed 1 + i; sensors share them.
#include <imucal/simulation/scenario.hpp>

#include <cstddef>
#include <stdexcept>
#include <vector>

namespace imucal::bench {

inline std::vector<std::vector<Sample>> serviceStreams(std::size_t streams, std::size_t samples) {
  std::vector<std::vector<Sample>> out;
  for (std::size_t i = 0; i < streams; ++i) {
    sim::ScenarioOptions so = sim::defaultServiceScenario();
    so.base.seed = 1 + i;
    so.base.rate_hz = 100.0;
    auto g = sim::ScenarioGenerator::create(so);
    if (!g) throw std::runtime_error(g.error());
    auto& v = out.emplace_back();
    v.reserve(samples);
    for (std::size_t k = 0; k < samples; ++k) v.push_back(g.value().next().sample);
  }
  return out;
}

}  // namespace imucal::bench
