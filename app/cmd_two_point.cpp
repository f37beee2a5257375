// imucal two-point UP DOWN --sensor accel|mag --axis x|y|z [--reference R]
#include <imucal/estimator/naive.hpp>
#include <imucal/estimator/static_segments.hpp>  // --static (issue 6, item 6)

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "field_option.hpp"
#include "input.hpp"
#include "json_io.hpp"

namespace imucal::app {

namespace {

struct TwoPointArgs {
  std::string up;
  std::string down;
  std::string sensor = "accel";
  std::string axis = "x";
  std::string reference;   // --reference: g for accel, a field value with its unit for mag
  FieldOptions field;      // --field-ned, --location, --date (field_option.hpp)
  std::string component;   // --component: which of the field's components the axis points along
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

/// The reference along the axis: 1 g (or --reference) for the accelerometer; for the
/// magnetometer --reference with its unit, or the --component of --field-ned or --location [µT].
Result<double, std::string> twoPointReference(const TwoPointArgs& a, Sensor sensor) {
  if (sensor == Sensor::accel) {
    if (a.field.given() || !a.component.empty()) {
      return Unexpected{std::string("--field-ned, --location and --component are for --sensor mag")};
    }
    if (a.reference.empty()) return 1.0;
    double g = 0.0;
    std::size_t used = 0;
    try {
      g = std::stod(a.reference, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != a.reference.size() || !std::isfinite(g) || g == 0.0) {
      return Unexpected{"--reference '" + a.reference + "': the accelerometer's reference is a number in g (e.g. 1)"};
    }
    return g;
  }
  if (!a.reference.empty()) {
    if (!a.component.empty()) return Unexpected{std::string("--component goes with --field-ned or --location, not --reference")};
    auto r = parseFieldValue(a.reference, "--reference", /*allow_negative=*/true);
    if (!r) return Unexpected{r.error()};
    return r.value();
  }
  if (!a.field.given()) {
    return Unexpected{std::string(
        "for the magnetometer give the field's component along the axis: --reference VALUE with its unit "
        "(47.8uT, 41690.9nT, 0.417G), or --field-ned N,E,D or --location LAT,LON[,H] with --component")};
  }
  auto f = resolveField(a.field, std::cerr);
  if (!f) return Unexpected{f.error()};
  const Vec3 ned = *f.value()->ned_uT;
  const double values[] = {ned.x(), ned.y(), ned.z(), std::hypot(ned.x(), ned.y()), ned.norm()};
  const char* const names[] = {"north", "east", "down", "horizontal", "total"};
  const std::string from = f.value()->model ? f.value()->model->describe() : "--field-ned";
  if (a.component.empty()) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "north %.3f, east %.3f, down %.3f, horizontal %.3f, total %.3f uT", values[0],
                  values[1], values[2], values[3], values[4]);
    return Unexpected{"say which component of the field the axis pointed along in the UP capture with --component "
                      "north|east|down|horizontal|total (" + from + ": " + buf + ")"};
  }
  for (int k = 0; k < 5; ++k) {
    if (a.component == names[k]) {
      std::fprintf(stderr, "imucal two-point: reference: the %s component %.4f uT (%s)\n", names[k], values[k],
                   from.c_str());
      return values[k];
    }
  }
  return Unexpected{"--component '" + a.component + "' is not north, east, down, horizontal or total"};
}

int runTwoPoint(const TwoPointArgs& a) {
  const Sensor sensor = a.sensor == "mag" ? Sensor::mag : Sensor::accel;
  const int axis = a.axis[0] - 'x';
  auto reference_or = twoPointReference(a, sensor);
  if (!reference_or) {
    std::cerr << "imucal two-point: " << reference_or.error() << '\n';
    return kExitUsage;
  }
  const double reference = reference_or.value();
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
                  "Reference component along the axis: for the accelerometer in g (default 1); for the "
                  "magnetometer the local field's component with its unit, 41.69uT, 41690.9nT or 0.4169G "
                  "(a bare number is uT; one that looks like nT or gauss is refused), or use --field-ned or "
                  "--location with --component");
  cmd->add_option("--component", a->component,
                  "mag with --field-ned or --location: the component of the field the axis pointed along in "
                  "the UP capture: north (X), east (Y), down (Z), horizontal (H, the axis level and pointing "
                  "at magnetic north) or total (F, the axis along the field); DOWN points against it")
      ->check(CLI::IsMember({"north", "east", "down", "horizontal", "total"}));
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->add_flag("--static", a->static_only,
                "Use only the static part of each capture (drops the handling at the start and "
                "end; the static-segment detector of 'imucal gyro scale', docs/gyro.md)");
  addInputOptions(*cmd, a->input);
  addFieldOptions(*cmd, a->field, "", "", /*with_field=*/false);
  return {cmd, [a] { return runTwoPoint(*a); }};
}

}  // namespace imucal::app
