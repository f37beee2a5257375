// Manual measurement (not part of the test suite): streams the default service scenario for
// 24 hours of simulated time at 100 Hz (8.64 million samples) at full speed, and reports the run
// time, the generator's memory before and after, the peak resident set size, and any non-finite
// value. Usage: scenario_stream_24h [hours = 24] [rate_hz = 100]
#include <imucal/simulation/scenario.hpp>

#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

int main(int argc, char** argv) {
  using namespace imucal;
  using namespace imucal::sim;
  const double hours = argc > 1 ? std::atof(argv[1]) : 24.0;
  const double rate = argc > 2 ? std::atof(argv[2]) : 100.0;
  ScenarioOptions o = defaultServiceScenario();
  o.base.rate_hz = rate;
  o.hard_iron_walk = HardIronWalk{1.0, 600.0};
  o.duration_s = hours * 3600.0;
  auto r = ScenarioGenerator::create(o);
  if (!r.ok()) {
    std::fprintf(stderr, "invalid scenario: %s\n", r.error().c_str());
    return 2;
  }
  ScenarioGenerator g = std::move(r).value();
  const std::size_t bytes_before = g.memoryBytes();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const long rss_before_kb = ru.ru_maxrss;
  long rss_1h_kb = 0;

  const auto t0 = std::chrono::steady_clock::now();
  std::size_t n = 0;
  std::size_t not_finite = 0;
  double checksum = 0;
  double max_norm_err = 0;
  while (!g.done()) {
    const ScenarioStep st = g.next();
    const Sample& s = st.sample;
    if (!s.accel_g.allFinite() || !s.gyro_dps.allFinite() || !s.mag_uT.allFinite() ||
        !st.q_wb.coeffs().allFinite()) {
      ++not_finite;
    }
    max_norm_err = std::max(max_norm_err, std::abs(st.q_wb.norm() - 1.0));
    checksum += s.mag_uT.x() + s.gyro_dps.y();  // keeps the work observable
    ++n;
    if (n == static_cast<std::size_t>(3600.0 * rate)) {  // after the first simulated hour
      getrusage(RUSAGE_SELF, &ru);
      rss_1h_kb = ru.ru_maxrss;
    }
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  getrusage(RUSAGE_SELF, &ru);
  std::printf("samples            %zu (%.1f h at %.0f Hz)\n", n, hours, rate);
  std::printf("run time           %.2f s (%.3f us per sample, %.2f M samples/s)\n", secs,
              1e6 * secs / static_cast<double>(n), static_cast<double>(n) / secs / 1e6);
  std::printf("generator memory   %zu bytes before, %zu after\n", bytes_before, g.memoryBytes());
  std::printf("peak RSS           %ld kB before the stream, %ld kB after 1 h, %ld kB at the end\n",
              rss_before_kb, rss_1h_kb, ru.ru_maxrss);
  std::printf("non-finite samples %zu, max | |q| - 1 | = %.3g, checksum %.6g\n", not_finite,
              max_norm_err, checksum);
  return not_finite == 0 && g.memoryBytes() == bytes_before ? 0 : 1;
}
