#include "gyro_timing.hpp"

#include <algorithm>
#include <cmath>

namespace imucal::app {

Result<GyroTiming, std::string> gyroTiming(const std::string& file, const hw::SampleLog& log,
                                           std::optional<double> rate_hz,
                                           std::optional<double> duration_s) {
  const std::vector<Sample>& s = log.samples;
  const std::size_t n = s.size();
  const auto step = [&s](std::size_t k) { return static_cast<double>(s[k + 1].t_ns - s[k].t_ns) * 1e-9; };
  GyroTiming g;
  const bool timed = (log.channels & static_cast<std::uint8_t>(Channel::time)) != 0;
  bool use_stamps = false;
  if (rate_hz) {
    g.dt_s = 1.0 / *rate_hz;
    g.rate_source = "--rate";
  } else if (duration_s) {
    g.dt_s = *duration_s / static_cast<double>(n);
    g.rate_source = "--duration (samples / duration)";
  } else if (timed && n >= 2) {
    std::vector<double> d;
    d.reserve(n - 1);
    for (std::size_t k = 0; k + 1 < n; ++k) d.push_back(step(k));
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
    g.dt_s = d[d.size() / 2];
    if (!(g.dt_s > 0.0)) {
      return Unexpected{file + ": the time stamps do not increase (median step " +
                        std::to_string(g.dt_s) + " s); give --rate"};
    }
    g.rate_source = "the file's time stamps (median step)";
    use_stamps = true;
    for (std::size_t k = 0; k + 1 < n; ++k) {
      if (std::abs(step(k) - g.dt_s) > 0.5 * g.dt_s) ++g.irregular;
      if (use_stamps && s[k + 1].t_ns <= s[k].t_ns) {
        g.not_increasing = k;
        use_stamps = false;
      }
    }
  } else {
    g.dt_s = 1.0 / 50.0;
    g.rate_source = "assumed: no time column; give --rate or --duration";
  }
  g.t_s.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    g.t_s[k] = use_stamps ? static_cast<double>(s[k].t_ns - s[0].t_ns) * 1e-9
                          : static_cast<double>(k) * g.dt_s;
  }
  return g;
}

}  // namespace imucal::app
