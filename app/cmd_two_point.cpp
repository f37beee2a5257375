// imucal two-point UP DOWN --sensor accel|mag --axis x|y|z [--reference R]
//        two-point --x UP,DOWN --y UP,DOWN --z UP,DOWN [--out P.json | --merge P.json]
#include <imucal/estimator/naive.hpp>
#include <imucal/estimator/static_segments.hpp>  // --static (issue 6, item 6)

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

#include "commands.hpp"
#include "field_option.hpp"
#include "input.hpp"
#include "json_io.hpp"
#include "params_file.hpp"

#include <imucal/service/json_guard.hpp>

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
  std::vector<std::string> pairs[3];  // --x, --y, --z UP,DOWN (issue 20)
  bool axis_given = false;            // --axis was on the command line
  std::string out;                    // --out P.json
  std::string merge;                  // --merge P.json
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

// --- issue 20, item 1: all three axes in one command, and a params file (--out, --merge) --------
constexpr const char* kAxisNames[3] = {"x", "y", "z"};

/// The column of an axis: ax..az, mx..mz.
std::string axisColumn(Sensor sensor, int axis) {
  return std::string(sensor == Sensor::accel ? "a" : "m") + kAxisNames[axis];
}

/// The input options for the captures of one axis with --x/--y/--z: a --columns of one column of
/// the sensor (--columns ax) means one-column captures, each holding the axis it calibrates.
InputOptions optionsForAxis(const InputOptions& in, Sensor sensor, int axis) {
  InputOptions o = in;
  if (!in.columns.empty() && in.columns.find(',') == std::string::npos) {
    for (int k = 0; k < 3; ++k) {
      if (in.columns == axisColumn(sensor, k)) o.columns = axisColumn(sensor, axis);
    }
  }
  return o;
}

/// One axis's result as the params file records it (its "two_point" block).
Json axisJson(const TwoPointAxis& t, double reference, std::optional<double> field, const std::string& up,
              const std::string& down) {
  Json j = {{"reference", reference}, {"offset", t.offset},   {"offset_std", t.offset_std},
          {"scale", t.scale},       {"scale_std", t.scale_std}, {"up_mean", t.up_mean},
          {"down_mean", t.down_mean}, {"n_up", t.n_up},     {"n_down", t.n_down},
          {"up", up},               {"down", down}};
  if (field) j["field"] = *field;  // the whole vector's length (--field-ned, --location): the radius
  return j;
}

/// The start of a params file: --merge FILE's document, or a new one.
Result<Json, std::string> baseDocument(const std::string& merge) {
  if (merge.empty()) return newParamsDocument();
  auto text = service::readBoundedFile(merge, service::kMaxSmallJsonBytes);
  if (!text) return Unexpected{text.error() + " (--merge)"};
  auto j = service::parseJson<Json>(text.value(), merge, service::kMaxSmallJsonBytes);
  if (!j) return Unexpected{j.error()};
  const auto format = j.value().is_object() ? j.value().find("format") : j.value().end();
  if (format == j.value().end() || !format->is_string() || *format != "imucal.params/1") {
    return Unexpected{merge + ": not an imucal.params/1 file (--merge adds to a params file)"};
  }
  if (j.value().contains("two_point") && !j.value()["two_point"].is_object()) {
    return Unexpected{merge + ": two_point: expected an object"};
  }
  return std::move(j).value();
}

/// Adds the axes to doc's two_point block and, once the sensor has all three, its calibration
/// A = diag(1/scale), b = offset (estimator/naive.hpp), radius the field's magnitude when the axes
/// recorded it, else the largest reference; checked by
/// reading it back as apply will.
Result<bool, std::string> addToParams(Json& doc, const std::string& where, Sensor sensor,
                                      const std::vector<std::pair<int, Json>>& axes) {
  Json& block = doc["two_point"][name(sensor)];
  if (block.is_null()) block = Json::object();
  if (!block.is_object()) return Unexpected{where + ": two_point." + name(sensor) + ": expected an object"};
  for (const auto& [axis, j] : axes) {
    if (block.contains(kAxisNames[axis])) {
      std::cerr << "imucal two-point: " << where << ": replacing the " << name(sensor) << " " << kAxisNames[axis]
                << " axis it had\n";
    }
    block[kAxisNames[axis]] = j;
  }
  std::string have;
  for (int k = 0; k < 3; ++k) {
    if (block.contains(kAxisNames[k])) have += std::string(have.empty() ? "" : ", ") + kAxisNames[k];
  }
  if (have != "x, y, z") {
    std::cerr << "imucal two-point: " << where << ": " << name(sensor) << " has the axes " << have
              << " of x, y, z: its calibration (A, b) is written once all three are there (add the others with "
                 "--merge " << where << ")\n";
    return false;
  }
  AxisCalibration axis_cal;
  Vec3 offset_std = Vec3::Zero();
  double radius = 0.0;
  std::size_t samples = 0;
  std::string references;
  bool same_reference = true;
  std::optional<double> field;  // the field's magnitude, when every axis recorded the same one
  bool fields_agree = true;
  for (int k = 0; k < 3; ++k) {
    const std::string at = where + ": two_point." + name(sensor) + "." + kAxisNames[k];
    const Json& e = block[kAxisNames[k]];
    for (const char* key : {"offset", "scale", "offset_std", "reference"}) {
      if (!e.is_object() || !e.contains(key) || !e[key].is_number() || !std::isfinite(e[key].get<double>())) {
        return Unexpected{at + "." + key + ": not a finite number"};
      }
    }
    axis_cal.offset(k) = e["offset"].get<double>();
    axis_cal.scale(k) = e["scale"].get<double>();
    if (axis_cal.scale(k) <= 0.0) {
      // A = diag(1/scale) would mirror the axis: the captures are swapped, or the axis pointed
      // against the reference in UP.
      return Unexpected{at + ".scale: " + std::to_string(axis_cal.scale(k)) +
                        " is not positive (UP reads below DOWN: swapped captures?): not writing a calibration that "
                        "mirrors the axis"};
    }
    offset_std(k) = e["offset_std"].get<double>();
    const double ref = std::fabs(e["reference"].get<double>());
    same_reference = same_reference && (k == 0 || ref == radius);
    radius = std::max(radius, ref);
    if (e.contains("field") && e["field"].is_number() && std::isfinite(e["field"].get<double>()) &&
        e["field"].get<double>() > 0.0) {
      const double f = e["field"].get<double>();
      fields_agree = fields_agree && (k == 0 || (field && *field == f));
      field = f;
    } else {
      fields_agree = false;
    }
    references += std::string(k == 0 ? "" : ", ") + kAxisNames[k] + " " + std::to_string(ref);
    for (const char* key : {"n_up", "n_down"}) {
      if (e.contains(key) && e[key].is_number_unsigned()) samples += e[key].get<std::size_t>();
    }
  }
  // The corrected vectors (m − offset)/scale have the length of the whole vector, not of the
  // component each axis was captured against: the radius is the field's magnitude when known.
  const bool field_known = field && fields_agree;
  if (field_known) {
    radius = *field;
  } else if (sensor == Sensor::mag) {
    std::cerr << "imucal two-point: mag: the params' radius is the reference, " << radius << " " << unit(sensor)
              << ": right when each axis was captured along the whole field (--component total); for a "
                 "component, give the field with --field-ned or --location and --component, which records "
                 "its magnitude\n";
  }
  if (!same_reference && !field_known) {
    std::cerr << "imucal two-point: " << name(sensor) << ": the axes were made against different references ("
              << references << " " << unit(sensor) << "): the corrected vectors are in " << unit(sensor)
              << " whatever the reference, and the params' radius is the largest, " << radius << " " << unit(sensor)
              << '\n';
  }
  if (doc.contains(name(sensor)) && doc[name(sensor)].is_object() &&
      doc[name(sensor)].value("method", std::string()) != "two-point") {
    std::cerr << "imucal two-point: " << where << ": replacing its " << doc[name(sensor)].value("method", std::string("?"))
              << " " << name(sensor) << " calibration by the two-point one\n";
  }
  SensorParams p;
  p.sensor = sensor;
  const EllipsoidCalibration e = toEllipsoidCalibration(axis_cal, radius);
  p.cal.A = e.A;
  p.cal.b = e.b;
  p.cal.radius = e.radius;
  p.method = "two-point";
  p.unit = unit(sensor);
  // A magnetometer made against a reference of 1 is in field units (as calibrate without --field).
  p.radius_unit = sensor == Sensor::mag && radius == 1.0 ? "field units" : unit(sensor);
  p.samples = samples;
  Json entry = paramsEntryJson(p);
  entry["b_std"] = toJson(offset_std);
  doc[name(sensor)] = entry;
  if (auto back = parseParams(dumpJson(doc), where); !back) return Unexpected{back.error()};
  return true;
}
// ---------------------------------------------------------------------------------------------

/// The reference along the axis: 1 g (or --reference) for the accelerometer; for the
/// magnetometer --reference with its unit, or the --component of --field-ned or --location [µT].
Result<double, std::string> twoPointReference(const TwoPointArgs& a, Sensor sensor, std::optional<double>& magnitude) {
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
      magnitude = values[4];
      return values[k];
    }
  }
  return Unexpected{"--component '" + a.component + "' is not north, east, down, horizontal or total"};
}

int runTwoPoint(const TwoPointArgs& a) {
  const Sensor sensor = a.sensor == "mag" ? Sensor::mag : Sensor::accel;
  // The axes to calibrate: the positional UP DOWN for --axis, or --x/--y/--z UP,DOWN.
  std::vector<std::pair<int, std::pair<std::string, std::string>>> axes;
  const bool positional = !a.up.empty() || !a.down.empty();
  for (int k = 0; k < 3; ++k) {
    if (!a.pairs[k].empty()) axes.push_back({k, {a.pairs[k][0], a.pairs[k][1]}});
  }
  if (positional && !axes.empty()) {
    std::cerr << "imucal two-point: give either UP DOWN (with --axis) or --x/--y/--z UP,DOWN, not both\n";
    return kExitUsage;
  }
  if (!positional && axes.empty()) {
    std::cerr << "imucal two-point: give the captures: UP DOWN (with --axis) for one axis, or --x UP,DOWN "
                 "--y UP,DOWN --z UP,DOWN\n";
    return kExitUsage;
  }
  if (positional && (a.up.empty() || a.down.empty())) {
    std::cerr << "imucal two-point: give both UP and DOWN captures\n";
    return kExitUsage;
  }
  if (!axes.empty() && a.axis_given) {
    std::cerr << "imucal two-point: --axis goes with UP DOWN; --x/--y/--z name their axis\n";
    return kExitUsage;
  }
  if (positional) axes.push_back({a.axis[0] - 'x', {a.up, a.down}});
  std::optional<double> field_magnitude;  // with --field-ned or --location [uT]
  auto reference_or = twoPointReference(a, sensor, field_magnitude);
  if (!reference_or) {
    std::cerr << "imucal two-point: " << reference_or.error() << '\n';
    return kExitUsage;
  }
  const std::string params_out = !a.out.empty() ? a.out : a.merge;
  {
    std::vector<NamedPath> inputs;
    for (const auto& [k, files] : axes) {
      inputs.push_back({"UP", files.first});
      inputs.push_back({"DOWN", files.second});
    }
    if (std::string why = outputClash(inputs, {{!a.out.empty() ? "--out" : "--merge", params_out}}); !why.empty()) {
      std::cerr << "imucal two-point: " << why << '\n';
      return kExitUsage;
    }
    if (std::string why = checkOutputWritable({{"--out", a.out}}); !why.empty()) {
      std::cerr << "imucal two-point: " << why << '\n';
      return kExitUsage;
    }
  }
  const double reference = reference_or.value();
  const std::string u = unit(sensor);
  Json axes_json = Json::object();
  Json single;
  std::vector<std::pair<int, Json>> records;
  for (const auto& [axis, files] : axes) {
    const std::string axis_name = kAxisNames[axis];
    const InputOptions in = positional ? a.input : optionsForAxis(a.input, sensor, axis);
    auto up = axisValues(files.first, in, sensor, axis, a.static_only);
    if (!up) {
      std::cerr << "imucal two-point: " << up.error() << '\n';
      return kExitFailed;
    }
    auto down = axisValues(files.second, in, sensor, axis, a.static_only);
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
      std::cerr << "imucal two-point: every " << name(sensor) << " " << axis_name << " value of both captures is 0: "
                << "the files have no " << axisColumn(sensor, axis)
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
      std::cerr << "imucal two-point: warning: the " << axis_name << " scale is negative: UP reads below DOWN, so "
                   "the captures look swapped (or the axis points against the reference)\n";
    }
    records.push_back({axis, axisJson(t, reference, field_magnitude, files.first, files.second)});
    if (a.json) {
      Json j{{"sensor", name(sensor)},   {"axis", axis_name},
             {"reference", reference},   {"offset", t.offset},
             {"offset_std", t.offset_std}, {"scale", t.scale},
             {"scale_std", t.scale_std}, {"up_mean", t.up_mean},
             {"down_mean", t.down_mean}, {"n_up", t.n_up},
             {"n_down", t.n_down},       {"units", {{"offset", u}, {"scale", u + " per reference unit"}}}};
      if (positional) {
        single = j;
      } else {
        j.erase("sensor");
        j.erase("axis");
        axes_json[axis_name] = j;
      }
    } else {
      std::printf("%s %s two-point against reference %g:\n", name(sensor), axis_name.c_str(), reference);
      std::printf("  up mean   %14.6f %s (n = %zu)\n  down mean %14.6f %s (n = %zu)\n", t.up_mean,
                  u.c_str(), t.n_up, t.down_mean, u.c_str(), t.n_down);
      std::printf("  offset    %14.6f +- %.6f %s\n  scale     %14.6f +- %.6f %s per reference unit\n",
                  t.offset, t.offset_std, u.c_str(), t.scale, t.scale_std, u.c_str());
      std::printf("  corrected = (reading - offset) / scale\n");
    }
  }
  bool complete = false;
  if (!params_out.empty()) {
    auto doc = baseDocument(a.merge);
    if (!doc) {
      std::cerr << "imucal two-point: " << doc.error() << '\n';
      return kExitFailed;
    }
    auto added = addToParams(doc.value(), params_out, sensor, records);
    if (!added) {
      std::cerr << "imucal two-point: " << added.error() << '\n';
      return kExitFailed;
    }
    complete = added.value();
    if (auto w = writeFileAtomically(params_out, dumpJson(doc.value(), 2) + "\n"); !w) {
      std::cerr << "imucal two-point: " << w.error() << '\n';
      return kExitFailed;
    }
    std::cerr << "wrote " << params_out
              << (complete ? std::string(" (") + name(sensor) + ": A = diag(1/scale), b = offset, method two-point)"
                           : std::string(" (") + name(sensor) + " axes only, no calibration yet)")
              << '\n';
  }
  if (a.json) {
    if (positional && params_out.empty()) {
      std::cout << dumpJson(single, 2) << '\n';
    } else {
      Json j{{"sensor", name(sensor)}, {"axes", positional ? Json::object() : axes_json}};
      if (positional) {
        single.erase("sensor");
        j["axes"][single.value("axis", std::string("x"))] = single;
        j["axes"].begin()->erase("axis");
      }
      if (!params_out.empty()) {
        j["params"] = params_out;
        j["complete"] = complete;
      }
      std::cout << dumpJson(j, 2) << '\n';
    }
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
      "with standard errors. One axis: UP DOWN --axis A; the whole sensor: --x UP,DOWN --y UP,DOWN "
      "--z UP,DOWN (with --columns ax: one-column captures, each read as the axis it calibrates); "
      "--out or --merge write a params file for 'imucal apply'");
  cmd->add_option("UP", a->up, "Capture with the axis along the reference (CSV); one axis, with --axis")
      ->check(CLI::ExistingFile);
  cmd->add_option("DOWN", a->down, "Capture with the axis against the reference (CSV)")
      ->check(CLI::ExistingFile);
  for (int k = 0; k < 3; ++k) {
    const std::string axis = kAxisNames[k];
    cmd->add_option("--" + axis, a->pairs[k],
                    "UP,DOWN: the two captures of the " + axis + " axis (instead of UP DOWN --axis " + axis +
                        "); --x, --y and --z together calibrate the whole sensor")
        ->delimiter(',')
        ->expected(2)
        ->check(CLI::ExistingFile);
  }
  cmd->add_option("--sensor", a->sensor, "accel or mag")
      ->check(CLI::IsMember({"accel", "mag"}))
      ->capture_default_str();
  cmd->add_option("--axis", a->axis, "x, y or z: the axis of UP DOWN")
      ->check(CLI::IsMember({"x", "y", "z"}))
      ->capture_default_str()
      ->each([a](const std::string&) { a->axis_given = true; });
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
  cmd->add_option("--out", a->out,
                  "Write a params file (imucal.params/1, for 'imucal apply'): once the sensor has all "
                  "three axes its calibration A = diag(1/scale), b = offset, radius the reference "
                  "(1 g; mag: the field's magnitude with --field-ned or --location, else the reference), "
                  "method two-point; every axis's result under two_point; a negative scale is refused");
  cmd->add_option("--merge", a->merge,
                  "Add the axes to this params file (its other calibrations kept; an axis it has is "
                  "replaced) and write it back, or to --out when given")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--static", a->static_only,
                "Use only the static part of each capture (drops the handling at the start and "
                "end; the static-segment detector of 'imucal gyro scale', docs/gyro.md)");
  addInputOptions(*cmd, a->input);
  addFieldOptions(*cmd, a->field, "", "", /*with_field=*/false);
  return {cmd, [a] { return runTwoPoint(*a); }};
}

}  // namespace imucal::app
