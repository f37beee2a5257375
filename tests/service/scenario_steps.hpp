#pragma once
// The service tests' input: the simulator's default service scenario (tumble 60 s, still 20 s,
// tumble with a disturbance 60 s, still 30 s, then the drifting hard iron), seeded.
#include <gtest/gtest.h>

#include <imucal/simulation/scenario.hpp>

#include <cstdint>
#include <utility>
#include <vector>

namespace imucal::service {

inline std::vector<sim::ScenarioStep> scenario(std::uint64_t seed, double seconds) {
  sim::ScenarioOptions so = sim::defaultServiceScenario();
  so.base.seed = seed;
  so.duration_s = seconds;
  auto gen = sim::ScenarioGenerator::create(so);
  EXPECT_TRUE(gen.ok());
  sim::ScenarioGenerator g = std::move(gen).value();
  std::vector<sim::ScenarioStep> out;
  while (!g.done()) out.push_back(g.next());
  return out;
}

}  // namespace imucal::service
