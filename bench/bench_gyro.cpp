// Speed of the online gyro estimators (issue 3, Acceptance: Speed and Stability).
//
//   BM_GyroFilterTumble    ns per 9-DOF sample of GyroFilter::update (stillness detector,
//                          prediction, accel and mag direction updates) on a 100 Hz tumble
//   BM_GyroFilterStill     the same on stationary data (zero-rate updates instead of prediction)
//   BM_StillnessDetector   ns per sample of the stillness detector alone
//   BM_OnlinePipeline      ns per 9-DOF sample of the whole online pipeline (estimator/src/online_pipeline.cpp:
//                          accel + mag OnlineEllipsoid + gyro filter + stillness), issue 3 Speed
//   BM_OnlinePipelineTemperature  the same with a die temperature in every sample: the gyro
//                          temperature model's pre-correction and pairs too (issue 18)
// (The 24 h stability run is bench/study_stability.cpp.)
//
// Data are simulated once outside the timed loop (seeded); the timestamps are shifted on every
// pass over the buffer so that time keeps increasing. items_per_second is samples/s.
#include <benchmark/benchmark.h>

#include <imucal/estimator/gyro_filter.hpp>
#include <imucal/estimator/stillness.hpp>
#include <imucal/simulation/tumble.hpp>

#include <imucal/estimator/online_pipeline.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

namespace {

using imucal::EllipsoidCalibration;
using imucal::GyroFilter;
using imucal::GyroFilterOptions;
using imucal::Sample;
using imucal::Vec3;

constexpr double kRateHz = 100.0;
constexpr std::size_t kSamples = 60000;  // 10 minutes at 100 Hz

struct Data {
  std::vector<Sample> samples;
  EllipsoidCalibration accel_cal, mag_cal;
  bool ok = false;
};

const Data& tumble() {
  static const Data d = [] {
    Data r;
    imucal::sim::TumbleOptions o;
    o.path = imucal::sim::Path::smooth;
    o.samples = kSamples;
    o.rate_hz = kRateHz;
    o.seed = 20240607;
    auto sim = imucal::sim::simulateTumble(o);
    if (!sim) return r;
    r.samples = sim.value().samples;
    const auto& a = sim.value().accel;
    const auto& m = sim.value().mag;
    r.accel_cal = EllipsoidCalibration{a.idealA(), a.b, a.radius()};
    r.mag_cal = EllipsoidCalibration{m.idealA(), m.b, m.radius()};
    r.ok = true;
    return r;
  }();
  return d;
}

const Data& still() {
  static const Data d = [] {
    Data r;
    std::mt19937_64 rng(7);
    std::normal_distribution<double> n(0.0, 1.0);
    auto v = [&](double s) { return Vec3(s * n(rng), s * n(rng), s * n(rng)); };
    r.samples.resize(kSamples);
    for (std::size_t k = 0; k < kSamples; ++k) {
      Sample& s = r.samples[k];
      s.t_ns = std::llround(static_cast<double>(k) * 1e9 / kRateHz);
      s.gyro_dps = Vec3(1.0, -0.5, 0.3) + v(0.1);
      s.accel_g = Vec3(0.1, 0.2, 0.97).normalized() + v(0.003);
      s.mag_uT = Vec3(20.0, 5.0, 40.0) + v(0.3);
      s.present = 0x0F;  // time, accel, gyro, mag
    }
    r.mag_cal.radius = Vec3(20.0, 5.0, 40.0).norm();
    r.ok = true;
    return r;
  }();
  return d;
}

GyroFilterOptions benchOptions() {
  GyroFilterOptions o;
  o.accel_direction_std_rad = 0.05;
  o.mag_direction_std_rad = 0.05;
  o.accel_norm_tolerance = 0.2;
  o.mag_norm_tolerance = 0.2;
  o.stillness.nominal_rate_hz = kRateHz;
  o.stillness.accel_std_max_g = 0.08;
  return o;
}

void runFilter(benchmark::State& state, const Data& d) {
  if (!d.ok) {
    state.SkipWithError("simulation failed");
    return;
  }
  auto made = GyroFilter::create(benchOptions(), d.accel_cal, d.mag_cal);
  if (!made) {
    state.SkipWithError(made.error().c_str());
    return;
  }
  GyroFilter f = std::move(made).value();
  const std::int64_t span_ns = d.samples.back().t_ns + std::llround(1e9 / kRateHz);
  std::size_t k = 0;
  std::int64_t offset = 0;
  for (auto _ : state) {
    Sample s = d.samples[k];
    s.t_ns += offset;
    benchmark::DoNotOptimize(f.update(s));
    if (++k == d.samples.size()) {
      k = 0;
      offset += span_ns;
    }
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["accel_applied"] = static_cast<double>(f.counters().accel_applied);
  state.counters["mag_applied"] = static_cast<double>(f.counters().mag_applied);
  state.counters["zero_rate"] = static_cast<double>(f.counters().zero_rate_applied);
}

void BM_GyroFilterTumble(benchmark::State& state) { runFilter(state, tumble()); }
void BM_GyroFilterStill(benchmark::State& state) { runFilter(state, still()); }

void BM_StillnessDetector(benchmark::State& state) {
  const Data& d = tumble();
  imucal::StillnessOptions o;
  o.nominal_rate_hz = kRateHz;
  auto made = imucal::StillnessDetector::create(o);
  if (!d.ok || !made) {
    state.SkipWithError("setup failed");
    return;
  }
  imucal::StillnessDetector det = std::move(made).value();
  const std::int64_t span_ns = d.samples.back().t_ns + std::llround(1e9 / kRateHz);
  std::size_t k = 0;
  std::int64_t offset = 0;
  for (auto _ : state) {
    Sample s = d.samples[k];
    s.t_ns += offset;
    benchmark::DoNotOptimize(det.update(s));
    if (++k == d.samples.size()) {
      k = 0;
      offset += span_ns;
    }
  }
  state.SetItemsProcessed(state.iterations());
}

/// The whole online pipeline per 9-DOF sample, as estimator/src/online_pipeline.cpp runs it: accel and mag
/// OnlineEllipsoid (updates and their periodic solves), the gyro filter with its stillness
/// detector. The pipeline is first run once over the 10-minute tumble (untimed) so that both
/// ellipsoids are calibrated and the gyro filter runs; then samples are timed.
/// temperature: every sample gets a die temperature (a 10 °C ramp over each pass of the log), so
/// that the gyro temperature model runs (pre-correction and pair making, issue 18).
void onlinePipeline(benchmark::State& state, bool temperature) {
  const Data& d = tumble();
  if (!d.ok) {
    state.SkipWithError("simulation failed");
    return;
  }
  imucal::OnlineSettings settings;
  settings.accel_radius = d.accel_cal.radius;
  settings.mag_radius = d.mag_cal.radius;
  settings.rate_hz = kRateHz;
  imucal::OnlinePipeline pipe(settings, 0x0F);  // time, accel, gyro, mag
  for (const Sample& s : d.samples) pipe.update(s);
  if (!pipe.run().gyro) {
    state.SkipWithError("gyro filter did not start");
    return;
  }
  const std::int64_t span_ns = d.samples.back().t_ns + std::llround(1e9 / kRateHz);
  std::size_t k = 0;
  std::int64_t offset = span_ns;
  for (auto _ : state) {
    Sample s = d.samples[k];
    s.t_ns += offset;
    if (temperature) {
      s.temp_c = 25.0 + 10.0 * static_cast<double>(k) / static_cast<double>(d.samples.size());
      s.set(imucal::Channel::temp);
    }
    pipe.update(s);
    if (++k == d.samples.size()) {
      k = 0;
      offset += span_ns;
    }
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["accel_solves"] = static_cast<double>(pipe.run().accel->counters().solves);
  state.counters["gyro_accel_applied"] =
      static_cast<double>(pipe.run().gyro->counters().accel_applied);
  if (pipe.run().gyro_temp) {
    state.counters["temp_pairs"] = static_cast<double>(pipe.run().gyro_temp->counters().filter_pairs +
                                                       pipe.run().gyro_temp->counters().still_pairs);
  }
}

void BM_OnlinePipeline(benchmark::State& state) { onlinePipeline(state, false); }
void BM_OnlinePipelineTemperature(benchmark::State& state) { onlinePipeline(state, true); }

}  // namespace

BENCHMARK(BM_GyroFilterTumble);
BENCHMARK(BM_GyroFilterStill);
BENCHMARK(BM_StillnessDetector);
BENCHMARK(BM_OnlinePipeline);
BENCHMARK(BM_OnlinePipelineTemperature);
