// imucal apply PARAMS FILE [--out CORRECTED.csv] [--json]: a saved calibration (imucal.params/1,
// from calibrate --out or two-point --out) applied to a sample file (issue 20, item 1).
#include <imucal/estimator/calibration.hpp>
#include <imucal/estimator/statistics.hpp>

#include <Eigen/SVD>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "calibrate.hpp"
#include "commands.hpp"
#include "input.hpp"
#include "params_file.hpp"

namespace imucal::app {

namespace {

/// How far (a factor either way) the median length of the corrected readings |A (m - b)| may be
/// from the params' radius before apply says the params and the file are not in the same units.
/// Every reading of the sensor the params were made for is corrected to about the radius, in a
/// tumble or a static capture alike, whatever its bias; raw counts against g are a factor 1000
/// (BNO055 mg) to 16384 (MPU-9250 at 2 g) away, AK8963 counts against uT a factor 6.7.
constexpr double kUnitMismatchFactor = 1.5;

/// The median of |m|, or 0 for none.
double medianNorm(const std::vector<Vec3>& m) {
  std::vector<double> n;
  n.reserve(m.size());
  for (const Vec3& x : m) n.push_back(x.norm());
  if (n.empty()) return 0.0;
  auto mid = n.begin() + static_cast<std::ptrdiff_t>(n.size() / 2);
  std::nth_element(n.begin(), mid, n.end());
  return *mid;
}

struct ApplyArgs {
  std::string params;
  std::string file;
  std::string out;
  bool json = false;
  bool force = false;
  InputOptions input;
};

/// One sensor's outcome.
struct Applied {
  Sensor sensor = Sensor::accel;
  std::string method;       ///< "" for the gyro
  std::string unit;         ///< of the readings
  std::string out_unit;     ///< of the corrected vectors
  double radius = 0.0;      ///< 0 for the gyro
  NormStats before;
  NormStats after;
};

void printStats(const char* label, const NormStats& s) {
  std::printf("  %-8s %8zu %14.6f %14.6f %14.6f %14.6f\n", label, s.n, s.mean, s.std, s.min, s.max);
}

int runApply(const ApplyArgs& a) {
  if (std::string why = outputClash({{"PARAMS", a.params}, {"FILE", a.file}}, {{"--out", a.out}}); !why.empty()) {
    std::cerr << "imucal apply: " << why << '\n';
    return kExitUsage;
  }
  if (std::string why = checkOutputWritable({{"--out", a.out}}); !why.empty()) {
    std::cerr << "imucal apply: " << why << '\n';
    return kExitUsage;
  }
  auto params = readParamsFile(a.params);
  if (!params) {
    std::cerr << "imucal apply: " << params.error() << '\n';
    return kExitFailed;
  }
  const ParamsFile& p = params.value();
  // imucal reads every sample file into g, deg/s and uT (raw counts with --units raw / --device):
  // a calibration in any other unit cannot apply to them.
  for (Sensor s : kSensors) {
    const std::string have = s == Sensor::gyro ? (p.gyro ? p.gyro->unit : unit(s))
                                               : (p.ellipsoid(s) ? p.ellipsoid(s)->unit : unit(s));
    if (have != unit(s)) {
      std::cerr << "imucal apply: " << a.params << ": the " << name(s) << " calibration is in '" << have
                << "', but imucal reads the samples in " << unit(s)
                << " (raw counts too, converted with --units raw and --device or the --*-lsb-* options)\n";
      return kExitFailed;
    }
  }
  auto log = loadSamples(a.file, a.input);
  if (!log) {
    std::cerr << "imucal apply: " << log.error() << '\n';
    return kExitFailed;
  }
  const std::vector<Sample>& samples = log.value().samples;
  const std::uint8_t channels = log.value().channels;

  std::vector<Applied> applied;
  for (Sensor s : kSensors) {
    const bool in_file = (channels & static_cast<std::uint8_t>(channelOf(s))) != 0;
    const bool in_params = s == Sensor::gyro ? p.gyro.has_value() : p.ellipsoid(s) != nullptr;
    if (in_params && !in_file) {
      std::cerr << "imucal apply: " << a.file << " has no " << name(s) << " columns: its calibration in "
                << a.params << " is not used\n";
      continue;
    }
    if (in_file && !in_params) {
      std::cerr << "imucal apply: " << a.params << " holds no " << name(s) << " calibration: " << name(s)
                << " is passed through uncorrected\n";
      continue;
    }
    if (!in_file) continue;
    Applied r;
    r.sensor = s;
    r.unit = unit(s);
    const std::vector<Vec3> m = vectorsOf(samples, s);
    r.before = normStats(m);
    if (s == Sensor::gyro) {
      std::vector<Vec3> c;
      c.reserve(m.size());
      for (const Sample& x : samples) {
        if (x.has(Channel::gyro)) c.push_back(correctedGyroDps(p.gyro->cal, x));
      }
      r.out_unit = "deg/s";
      r.after = normStats(c);
    } else {
      const SensorParams& sp = *p.ellipsoid(s);
      r.method = sp.method;
      r.out_unit = sp.radius_unit;
      r.radius = sp.cal.radius;
      r.after = normStats(m, sp.cal.ellipsoid());  // as calibrate computes its "after" norms
      // The file is in the units of the params when its readings are corrected to about the radius.
      std::vector<Vec3> corrected;
      corrected.reserve(m.size());
      for (const Vec3& x : m) corrected.push_back(sp.cal.A * (x - sp.cal.b));
      const double median = medianNorm(corrected);
      std::ostringstream why;
      if (!(median > sp.cal.radius / kUnitMismatchFactor && median < sp.cal.radius * kUnitMismatchFactor)) {
        why << "the readings of " << a.file << " corrected by the params have a median length of " << median << " "
            << sp.radius_unit << " where the params' radius is " << sp.cal.radius << " " << sp.radius_unit;
      }
      if (!why.str().empty()) {
        std::cerr << "imucal apply: " << name(s) << ": " << why.str()
                  << ": the params and the file are not in the same units (params made from raw counts applied to "
                  << unit(s) << ", or the reverse?): read " << a.file
                  << " with the --units/--device options the params were made with"
                  << (a.force ? " (applied anyway: --force)" : "; --force applies them anyway") << '\n';
        if (!a.force) return kExitFailed;
      }
    }
    applied.push_back(r);
  }
  if (applied.empty()) {
    std::cerr << "imucal apply: " << a.params << " and " << a.file << " have no sensor in common: nothing to apply\n";
    return kExitFailed;
  }

  if (!a.out.empty()) {
    std::vector<Sample> corrected = samples;
    for (Sample& x : corrected) {
      if (p.accel && x.has(Channel::accel)) x.accel_g = p.accel->cal.ellipsoid().correct(x.accel_g);
      if (p.mag && x.has(Channel::mag)) x.mag_uT = p.mag->cal.ellipsoid().correct(x.mag_uT);
      if (p.gyro && x.has(Channel::gyro)) x.gyro_dps = correctedGyroDps(p.gyro->cal, x);
    }
    std::ostringstream csv;
    auto w = hw::writeSampleCsv(csv, corrected, channels, hw::Units::engineering);
    if (!w) {
      std::cerr << "imucal apply: " << a.out << ": " << w.error().describe() << '\n';
      return kExitFailed;
    }
    if (auto f = writeFileAtomically(a.out, csv.str()); !f) {
      std::cerr << "imucal apply: " << f.error() << '\n';
      return kExitFailed;
    }
    std::string units;
    for (const Applied& r : applied) units += std::string(units.empty() ? "" : ", ") + name(r.sensor) + " in " + r.out_unit;
    std::cerr << "wrote " << a.out << " (" << counted(corrected.size(), "corrected sample") << "; " << units << ")\n";
  }

  if (a.json) {
    Json j;
    j["format"] = "imucal.apply/1";
    j["params"] = a.params;
    j["params_writer"] = p.writer;
    j["file"] = a.file;
    j["samples"] = samples.size();
    if (!a.out.empty()) j["out"] = a.out;
    for (const Applied& r : applied) {
      Json e;
      if (r.sensor != Sensor::gyro) {
        e["method"] = r.method;
        e["radius"] = r.radius;
      }
      e["unit"] = r.unit;              // of the readings (before)
      e["corrected_unit"] = r.out_unit;  // of the corrected vectors (after), as in --out
      e["before"] = normStatsJson(r.before);
      e["after"] = normStatsJson(r.after);
      j[name(r.sensor)] = e;
    }
    std::cout << dumpJson(j, 2) << '\n';
    return kExitOk;
  }
  std::printf("%s applied to %s (%zu samples); norms, std with N-1:\n", a.params.c_str(), a.file.c_str(),
              samples.size());
  for (const Applied& r : applied) {
    if (r.sensor == Sensor::gyro) {
      std::printf("gyro: rate before [deg/s], after (reading - bias(T)) / scale [deg/s]\n");
    } else {
      std::printf("%s (%s, radius %g %s): before [%s], after |A (m - b)| [%s]\n", name(r.sensor),
                  r.method.empty() ? "method not given" : r.method.c_str(), r.radius, r.out_unit.c_str(),
                  r.unit.c_str(), r.out_unit.c_str());
    }
    std::printf("  %-8s %8s %14s %14s %14s %14s\n", "", "n", "mean", "std", "min", "max");
    printStats("before", r.before);
    printStats("after", r.after);
  }
  return kExitOk;
}

}  // namespace

Command addApplyCommand(CLI::App& root) {
  auto a = std::make_shared<ApplyArgs>();
  CLI::App* cmd = root.add_subcommand(
      "apply",
      "Apply a saved calibration (imucal.params/1, from 'calibrate --out' or 'two-point --out', any "
      "method) to a sample file: print the norm mean, std, min and max per sensor before and after, "
      "and with --out write the corrected samples");
  cmd->add_option("PARAMS", a->params, "Params file (imucal.params/1 JSON)")->required()->check(CLI::ExistingFile);
  cmd->add_option("FILE", a->file, "Sample file (CSV), read with the options below")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out,
                  "Write the corrected samples (CSV: the file's columns, a header line first; accel "
                  "in g, gyro in deg/s, mag in the params' radius unit: uT with calibrate --field, "
                  "else field units; t in s)");
  cmd->add_flag("--json", a->json, "Print the norms as JSON instead of the table");
  cmd->add_flag("--force", a->force,
                "Apply even when the readings' lengths say the params and the file are in "
                "different units (the median length of the corrected readings a factor 1.5 from the "
                "params' radius)");
  addInputOptions(*cmd, a->input);
  return {cmd, [a] { return runApply(*a); }};
}

}  // namespace imucal::app
