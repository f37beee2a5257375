// imucal two-point UP DOWN --sensor accel|mag --axis x|y|z [--reference R]
#include <imucal/estimator/naive.hpp>
#include <imucal/estimator/static_segments.hpp>  // --static (issue 6, item 6)

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "input.hpp"
#include "json_io.hpp"

namespace imucal::app {

namespace {

struct TwoPointArgs {
  std::string up;
  std::string down;
  std::string sensor = "accel";
  std::string axis = "x";
  std::optional<double> reference;
  bool json = false;
  bool static_only = false;  // --static (issue 6, item 6)
  InputOptions input;
};

// --- issue 6, item 6: keep only the static part of a capture ------------------------------------
/// The samples of the static segments (estimator/static_segments.hpp, level mode: the window std
/// within 2 σ̂ per axis) of one sensor; the rate from the time stamps, else the lab's 50 Hz (it
/// only sizes the 0.5-s window).
Result<std::vector<Sample>, std::string> staticPart(const std::string& path,
                                                    const std::vector<Sample>& all,
                                                    Sensor sensor) {
  std::vector<Vec3> x;
  std::vector<Sample> kept;
  for (const Sample& s : all) {
    if (s.has(channelOf(sensor))) {
      x.push_back(s.vec(sensor));
      kept.push_back(s);
    }
  }
  double rate_hz = 50.0;
  if (kept.size() > 1 && kept.front().has(Channel::time) && kept.back().t_ns > kept.front().t_ns) {
    rate_hz = static_cast<double>(kept.size() - 1) /
              (static_cast<double>(kept.back().t_ns - kept.front().t_ns) * 1e-9);
  }
  auto seg = detectStaticSegments(x, rate_hz, StaticSegmentOptions{});
  if (!seg) return Unexpected{path + ": " + seg.error()};
  std::vector<Sample> out;
  for (std::size_t k : staticIndices(seg.value())) out.push_back(kept[k]);
  std::cerr << path << ": --static keeps " << out.size() << " of " << kept.size()
            << " samples (" << seg.value().segments.size() << " segments)\n";
  return out;
}
// ---------------------------------------------------------------------------------------------

Result<std::vector<double>, std::string> axisValues(const std::string& path, const InputOptions& in,
                                                    Sensor sensor, int axis, bool static_only) {
  auto csv = csvOptions(in);
  if (!csv) return Unexpected{csv.error()};
  csv.value().partial_axes = true;  // a capture may hold only the axis under calibration
  auto log = hw::readSampleCsv(path, csv.value());
  if (!log) return Unexpected{log.error().describe()};
  std::cerr << path << ": " << counted(log.value().samples.size(), "sample") << "; "
            << log.value().drops.summary() << '\n';
  std::vector<double> v;
  if (static_only) {  // issue 6, item 6
    auto st = staticPart(path, log.value().samples, sensor);
    if (!st) return Unexpected{st.error()};
    log.value().samples = std::move(st).value();
  }
  for (const Sample& s : log.value().samples) {
    if (s.has(channelOf(sensor))) v.push_back(s.vec(sensor)(axis));
  }
  if (v.empty()) return Unexpected{path + ": no " + std::string(name(sensor)) + " samples"};
  return v;
}

int runTwoPoint(const TwoPointArgs& a) {
  const Sensor sensor = a.sensor == "mag" ? Sensor::mag : Sensor::accel;
  const int axis = a.axis[0] - 'x';
  if (sensor == Sensor::mag && !a.reference) {
    std::cerr << "imucal two-point: for the magnetometer give --reference, the component of the "
                 "local field along the axis [uT] (e.g. the vertical or the horizontal component)\n";
    return kExitUsage;
  }
  const double reference = a.reference.value_or(1.0);
  auto up = axisValues(a.up, a.input, sensor, axis, a.static_only);
  if (!up) {
    std::cerr << "imucal two-point: " << up.error() << '\n';
    return kExitFailed;
  }
  auto down = axisValues(a.down, a.input, sensor, axis, a.static_only);
  if (!down) {
    std::cerr << "imucal two-point: " << down.error() << '\n';
    return kExitFailed;
  }
  // A capture reads 0 on the axes it lacks (a file may hold only the axis under calibration):
  // exact zeros in both mean that axis is not in the files, not that its scale is 0.
  auto allZero = [](const std::vector<double>& v) {
    return std::all_of(v.begin(), v.end(), [](double x) { return x == 0.0; });
  };
  if (allZero(up.value()) && allZero(down.value())) {
    std::cerr << "imucal two-point: every " << name(sensor) << " " << a.axis << " value of both captures is 0: "
              << "the files have no " << (sensor == Sensor::accel ? "a" : "m") << a.axis
              << " column (name it in the header or with --columns)\n";
    return kExitFailed;
  }
  auto r = twoPointAxis(up.value(), down.value(), reference);
  if (!r) {
    std::cerr << "imucal " << r.error().message << '\n';  // it begins with "two-point: "
    return kExitFailed;
  }
  const TwoPointAxis& t = r.value();
  if (t.scale < 0.0) {
    std::cerr << "imucal two-point: warning: the scale is negative: UP reads below DOWN, so the "
                 "captures look swapped (or the axis points against the reference)\n";
  }
  const std::string u = unit(sensor);
  if (a.json) {
    Json j{{"sensor", name(sensor)},   {"axis", a.axis},
           {"reference", reference},   {"offset", t.offset},
           {"offset_std", t.offset_std}, {"scale", t.scale},
           {"scale_std", t.scale_std}, {"up_mean", t.up_mean},
           {"down_mean", t.down_mean}, {"n_up", t.n_up},
           {"n_down", t.n_down},       {"units", {{"offset", u}, {"scale", u + " per reference unit"}}}};
    std::cout << dumpJson(j, 2) << '\n';
  } else {
    std::printf("%s %s two-point against reference %g:\n", name(sensor), a.axis.c_str(), reference);
    std::printf("  up mean   %14.6f %s (n = %zu)\n  down mean %14.6f %s (n = %zu)\n", t.up_mean,
                u.c_str(), t.n_up, t.down_mean, u.c_str(), t.n_down);
    std::printf("  offset    %14.6f +- %.6f %s\n  scale     %14.6f +- %.6f %s per reference unit\n",
                t.offset, t.offset_std, u.c_str(), t.scale, t.scale_std, u.c_str());
    std::printf("  corrected = (reading - offset) / scale\n");
  }
  return kExitOk;
}

}  // namespace

Command addTwoPointCommand(CLI::App& root) {
  auto a = std::make_shared<TwoPointArgs>();
  CLI::App* cmd = root.add_subcommand(
      "two-point",
      "Naive per-axis calibration from two static captures, the axis pointing up (along the "
      "reference) and then down: offset = (up + down)/2, scale = (up - down)/(2 reference), "
      "with standard errors");
  cmd->add_option("UP", a->up, "Capture with the axis along the reference (CSV)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("DOWN", a->down, "Capture with the axis against the reference (CSV)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--sensor", a->sensor, "accel or mag")
      ->check(CLI::IsMember({"accel", "mag"}))
      ->capture_default_str();
  cmd->add_option("--axis", a->axis, "x, y or z")
      ->check(CLI::IsMember({"x", "y", "z"}))
      ->capture_default_str();
  cmd->add_option("--reference", a->reference,
                  "Reference component along the axis: 1 g for the accelerometer (default), the "
                  "local field component in uT for the magnetometer (required)");
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->add_flag("--static", a->static_only,
                "Use only the static part of each capture (drops the handling at the start and "
                "end; the static-segment detector of 'imucal gyro scale', docs/gyro.md)");
  addInputOptions(*cmd, a->input);
  return {cmd, [a] { return runTwoPoint(*a); }};
}

}  // namespace imucal::app
