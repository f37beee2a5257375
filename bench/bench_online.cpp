// Speed of the online ellipsoid estimator (issue 3, Acceptance "Speed": accel + mag + gyro
// together at most 1 µs per 9-DOF sample on one core).
//
//   BM_OnlineAccelStream/N    ns per update() of one OnlineEllipsoid (accelerometer, default
//                             options) over a whole smooth tumble of N samples at 50 Hz, from a
//                             fresh estimator: the amortised cost including the periodic solves
//                             (one every solve_interval = 100 accepted samples) and the cold start
//   BM_OnlineAccelSteady      ns per update() of a warmed estimator (3000 samples in) streaming on
//                             along the same tumble: the steady-state amortised cost
//   BM_OnlineAccelNoSolve     the same with solve_interval = 2^31−1: the per-sample cost without
//                             solves (power sums, stillness window, gate, coverage, info update)
//   BM_OnlineMagSteady        the steady-state cost for the magnetometer (same class, µT data)
//   BM_OnlineAccelSolve       one solve() of a warmed estimator (the 10×10 eigenproblems, Newton
//                             refinement, Cholesky of the 9×9 information)
//
// Data are simulated once outside the timed loop (seed fixed, lab case, smooth path, quantised).
// Streaming benchmarks shift the timestamps on every pass over the buffer so that time keeps
// increasing; items_per_second is samples/s.
#include <benchmark/benchmark.h>

#include <imucal/estimator/online_ellipsoid.hpp>
#include <imucal/simulation/tumble.hpp>

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace {

using imucal::OnlineEllipsoid;
using imucal::OnlineEllipsoidOptions;
using imucal::Vec3;

constexpr std::size_t kSamples = 60'000;  // 20 minutes at 50 Hz
constexpr std::size_t kWarm = 3'000;

struct Stream {
  std::vector<Vec3> accel_g;
  std::vector<Vec3> mag_uT;
  std::vector<std::int64_t> t_ns;
  double mag_radius_uT = 1.0;
  std::int64_t period_ns = 0;  ///< span of the buffer plus one sample, for the time shift
  bool ok = false;
};

const Stream& tumble() {
  static const Stream s = [] {
    Stream r;
    imucal::sim::TumbleOptions o;
    o.path = imucal::sim::Path::smooth;
    o.samples = kSamples;
    o.rate_hz = 50.0;
    o.seed = 20240611;
    auto sim = imucal::sim::simulateTumble(o);
    if (!sim) return r;
    for (const imucal::Sample& x : sim.value().samples) {
      r.accel_g.push_back(x.accel_g);
      r.mag_uT.push_back(x.mag_uT);
      r.t_ns.push_back(x.t_ns);
    }
    r.mag_radius_uT = sim.value().mag.radius();
    r.period_ns = r.t_ns.back() - r.t_ns.front() + (r.t_ns[1] - r.t_ns[0]);
    r.ok = true;
    return r;
  }();
  return s;
}

void BM_OnlineAccelStream(benchmark::State& state) {
  const Stream& d = tumble();
  if (!d.ok) {
    state.SkipWithError("simulateTumble failed");
    return;
  }
  const auto n = static_cast<std::size_t>(state.range(0));
  std::uint64_t solves = 0;
  for (auto _ : state) {
    OnlineEllipsoid est;
    for (std::size_t i = 0; i < n; ++i) benchmark::DoNotOptimize(est.update(d.accel_g[i], d.t_ns[i]));
    benchmark::DoNotOptimize(est.estimate().cal.b.data());
    solves = est.counters().solves;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(n));
  state.counters["solves_per_pass"] = static_cast<double>(solves);
}

/// Streams on from a warmed estimator; sensor 0 = accel, 1 = mag.
void steady(benchmark::State& state, int sensor, const OnlineEllipsoidOptions& opt) {
  const Stream& d = tumble();
  if (!d.ok) {
    state.SkipWithError("simulateTumble failed");
    return;
  }
  const std::vector<Vec3>& m = sensor == 0 ? d.accel_g : d.mag_uT;
  OnlineEllipsoid est(opt);
  for (std::size_t i = 0; i < kWarm; ++i) (void)est.update(m[i], d.t_ns[i]);
  std::size_t i = kWarm;
  std::int64_t shift = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(est.update(m[i], d.t_ns[i] + shift));
    if (++i == m.size()) {
      i = 0;
      shift += d.period_ns;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  const auto& c = est.counters();
  const double total = static_cast<double>(c.applied + c.rejected_still + c.rejected_gate + c.rejected_nonfinite);
  state.counters["applied_fraction"] = static_cast<double>(c.applied) / total;
  state.counters["state_calibrated"] = est.estimate().state == imucal::OnlineState::calibrated ? 1 : 0;
}

void BM_OnlineAccelSteady(benchmark::State& state) { steady(state, 0, {}); }

void BM_OnlineAccelNoSolve(benchmark::State& state) {
  // Warm-up solves happen as usual (the first one after min_samples); afterwards none.
  OnlineEllipsoidOptions opt;
  opt.solve_interval = std::numeric_limits<int>::max();
  steady(state, 0, opt);
}

void BM_OnlineMagSteady(benchmark::State& state) {
  OnlineEllipsoidOptions opt;
  opt.radius = tumble().mag_radius_uT;
  steady(state, 1, opt);
}

void BM_OnlineAccelSolve(benchmark::State& state) {
  const Stream& d = tumble();
  if (!d.ok) {
    state.SkipWithError("simulateTumble failed");
    return;
  }
  OnlineEllipsoid est;
  for (std::size_t i = 0; i < kWarm; ++i) (void)est.update(d.accel_g[i], d.t_ns[i]);
  for (auto _ : state) {
    const bool ok = est.solve();
    if (!ok) {
      state.SkipWithError("solve failed");
      break;
    }
    benchmark::DoNotOptimize(est.estimate().cal.b.data());
  }
}

}  // namespace

BENCHMARK(BM_OnlineAccelStream)->Arg(3'000)->Arg(60'000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_OnlineAccelSteady);
BENCHMARK(BM_OnlineAccelNoSolve);
BENCHMARK(BM_OnlineMagSteady);
BENCHMARK(BM_OnlineAccelSolve)->Unit(benchmark::kMicrosecond);
