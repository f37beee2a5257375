#include "gyro_scale_figure.hpp"

#include <algorithm>
#include <cmath>

#include "html.hpp"

namespace imucal::app::report {

Figure scaleSpeedFigure(const std::string& prefix, const GyroScale& r) {
  static constexpr const char* kAxis[3] = {"x", "y", "z"};
  static constexpr const char* kColour[3] = {"#d62728", "#2ca02c", "#1f77b4"};
  Figure f;
  f.name = prefix + "gyro_scale_speed";
  f.title = "gyro: scale factor K of each rotation against its peak rate";
  f.width = 900;
  f.height = 550;
  Table t;
  std::vector<double> axis, peak, k, k_std, t_mid;
  double lo = 1.0;
  double hi = 1.0;
  for (const GyroRotation& q : r.rotations) {
    axis.push_back(q.axis);
    peak.push_back(std::abs(q.peak_rate_dps));
    k.push_back(q.scale);
    k_std.push_back(q.scale_std);
    t_mid.push_back(0.5 * (q.t_begin_s + q.t_end_s));
    lo = std::min(lo, q.scale - 2.0 * q.scale_std);
    hi = std::max(hi, q.scale + 2.0 * q.scale_std);
  }
  t.addColumn("axis", axis);
  t.addColumn("peak_rate_dps", peak);
  t.addColumn("K", k);
  t.addColumn("K_std", k_std);
  t.addColumn("t_mid_s", t_mid);
  const std::size_t ti = f.addTable(std::move(t), "",
                                    "one row per rotation: axis (0 = x, 1 = y, 2 = z), |peak rate| [deg/s], "
                                    "K = known angle / integrated angle, its std, middle of the rotation [s]");
  Panel p;
  p.title = "K = known / integrated angle (error bars: 1 std); dashed: K = 1";
  p.xlabel = "|peak rate| of the rotation [deg/s]";
  p.ylabel = "K";
  const double pad = std::max(0.01, 0.15 * (hi - lo));
  p.set.push_back("set yrange [" + num(lo - pad, 8) + ":" + num(hi + pad, 8) + "]");
  p.set.push_back("set xrange [0:*]");
  p.set.push_back("set key below horizontal");
  for (int a = 0; a < 3; ++a) {
    bool any = false;
    for (const GyroRotation& q : r.rotations) any = any || q.axis == a;
    if (!any) continue;
    const std::string sel = "($1==" + std::to_string(a) + "?";
    p.curves.push_back({ti, "2:" + sel + "$3:1/0):4",
                        std::string("yerrorbars pt 7 ps 1.2 lc rgb '") + kColour[a] + "'",
                        std::string("about ") + kAxis[a] + (r.scale[static_cast<std::size_t>(a)]
                                                                ? " (mean K " + num(*r.scale[static_cast<std::size_t>(a)], 4) + ")"
                                                                : std::string())});
  }
  p.functions.push_back({"1", "lines dt 2 lw 1.5 lc rgb '#000000'", "K = 1"});
  f.panels.push_back(std::move(p));
  f.caption = "Each rotation's K against how fast it turned. A K that rises or falls with the rate is a "
              "speed-dependent scale (or saturation at the fast end: samples at the range's rails integrate "
              "too little and give too large a K); a spread larger than the error bars is the hand's stops.";
  return f;
}

}  // namespace imucal::app::report
