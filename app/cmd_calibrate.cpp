// imucal calibrate FILE ...  and  imucal demo
#include <imucal/simulation/tumble.hpp>

#include <cmath>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "calibrate.hpp"
#include "commands.hpp"
#include "field_option.hpp"
#include "input.hpp"
#include "online_trace.hpp"
#include "params_file.hpp"

namespace imucal::app {

namespace {

struct CalibrateArgs {
  std::string file;
  std::string sensor = "all";
  std::string method = "all";
  int iterations = 20;
  double percentile = 1.0;
  FieldOptions field;  // --field, --field-ned, --location, --date (field_option.hpp)
  std::string validate;
  std::string truth;
  std::string out;
  std::string trace;
  std::size_t trace_every = 50;
  double rate_hz = 50.0;
  double forgetting_s = 0.0;
  bool json = false;
  bool force = false;
  bool show_matrices = false;
  std::optional<double> split;
  std::vector<std::string> params;
  InputOptions input;
};

CalibrateSettings settingsFrom(const std::string& sensor, const std::string& method,
                               int iterations, double percentile,
                               std::optional<double> field_uT) {
  CalibrateSettings s;
  if (sensor == "accel") s.sensors = {Sensor::accel};
  if (sensor == "mag") s.sensors = {Sensor::mag};
  if (method != "all") s.methods = {*parseEllipsoidMethod(method)};
  s.lab_iterations = iterations;
  s.naive_percentile = percentile;
  s.field_uT = field_uT;
  return s;
}

void addMethodOptions(CLI::App* cmd, std::string& method, int& iterations, double& percentile) {
  std::string help;
  std::vector<std::string> names;
  for (const EllipsoidMethodInfo& info : kEllipsoidMethods) {
    help += std::string(info.name) + " (" + info.summary + "), ";
    names.emplace_back(info.name);
  }
  names.emplace_back("all");
  cmd->add_option("--method", method, help + "or all")->check(CLI::IsMember(names))->capture_default_str();
  cmd->add_option("--iterations", iterations, "Iterations of the lab method")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--percentile", percentile,
                  "Naive method: robust extremes are the p-th and (100-p)-th percentiles [%]")
      ->check(finiteRange(0.0, 49.9))
      ->capture_default_str();
}

/// The magnetometer's radius [µT] from --field/--field-ned/--location, or nullopt (1, field
/// units); false after printing a usage error. Shared by calibrate and demo, so both default alike.
bool resolveRadius(const char* command, const FieldOptions& field, std::optional<double>& radius_uT) {
  auto f = resolveField(field, std::cerr);
  if (!f) {
    std::cerr << "imucal " << command << ": " << f.error() << '\n';
    return false;
  }
  if (f.value()) {
    radius_uT = f.value()->magnitude_uT;
    std::cerr << "imucal " << command << ": magnetometer radius: " << f.value()->note << '\n';
  }
  return true;
}
constexpr const char* kFieldWhat = "the corrected magnetometer vectors then have this length";
constexpr const char* kFieldDefault =
    "default: 1, in field units, the lab's scaling; the same in calibrate and demo";

int runCalibrate(const CalibrateArgs& a) {
  if (std::string why = outputClash({{"FILE", a.file}, {"--validate", a.validate}, {"--truth", a.truth}},
                                    {{"--out", a.out}, {"--trace", a.trace}});
      !why.empty()) {
    std::cerr << "imucal calibrate: " << why << '\n';
    return kExitUsage;
  }
  if (std::string why = checkOutputWritable({{"--out", a.out}, {"--trace", a.trace}}); !why.empty()) {
    std::cerr << "imucal calibrate: " << why << '\n';
    return kExitUsage;
  }
  if (!a.trace.empty() && a.method != "online" && a.method != "all") {
    std::cerr << "imucal calibrate: --trace traces the online estimators: use --method online "
                 "(or all)\n";
    return kExitUsage;
  }
  std::optional<double> field_uT;
  if (!resolveRadius("calibrate", a.field, field_uT)) return kExitUsage;
  auto train = loadSamples(a.file, a.input);
  if (!train) {
    std::cerr << "imucal calibrate: " << train.error() << '\n';
    return kExitFailed;
  }
  std::optional<hw::SampleLog> valid;
  if (!a.validate.empty()) {
    auto v = loadSamples(a.validate, a.input);
    if (!v) {
      std::cerr << "imucal calibrate: " << v.error() << '\n';
      return kExitFailed;
    }
    valid = std::move(v).value();
  }
  std::optional<SensorTruthFile> truth;
  if (!a.truth.empty()) {
    auto t = readTruth(a.truth);
    if (!t) {
      std::cerr << "imucal calibrate: " << t.error() << '\n';
      return kExitFailed;
    }
    truth = t.value();
  }
  CalibrateSettings settings = settingsFrom(a.sensor, a.method, a.iterations, a.percentile, field_uT);
  if (std::string why = addGivenCalibrations(a.params, settings); !why.empty()) {
    std::cerr << "imucal calibrate: --params: " << why << '\n';
    return kExitFailed;
  }
  settings.rate_hz = a.rate_hz;
  settings.forgetting_time_s = a.forgetting_s;
  settings.trace_every = a.trace_every;
  std::ostringstream trace;
  if (!a.trace.empty()) settings.trace = &trace;
  // Keep the sensors the file has; asking for one it lacks is an error.
  std::vector<Sensor> present;
  for (Sensor s : settings.sensors) {
    if ((train.value().channels & static_cast<std::uint8_t>(channelOf(s))) != 0) {
      present.push_back(s);
    } else if (a.sensor != "all") {
      std::cerr << "imucal calibrate: " << a.file << " has no " << name(s) << " columns ("
                << (s == Sensor::accel ? "ax,ay,az" : "mx,my,mz") << ")\n";
      return kExitFailed;
    }
  }
  if (present.empty()) {
    std::cerr << "imucal calibrate: " << a.file
              << " has neither accelerometer (ax,ay,az) nor magnetometer (mx,my,mz) columns\n";
    return kExitFailed;
  }
  settings.sensors = present;
  for (Sensor s : present) {
    if (truth && !(s == Sensor::accel ? truth->accel : truth->mag)) {
      std::cerr << "imucal calibrate: " << a.truth << " holds no " << name(s)
                << " truth: no parameter errors for it\n";
    }
    if (valid && (valid->channels & static_cast<std::uint8_t>(channelOf(s))) == 0) {
      std::cerr << "imucal calibrate: " << a.validate << " has no " << name(s) << " columns ("
                << (s == Sensor::accel ? "ax,ay,az" : "mx,my,mz") << "): no validation of " << name(s) << '\n';
    }
  }
  std::span<const Sample> tspan(train.value().samples);
  std::optional<std::span<const Sample>> vspan;
  if (valid) vspan = std::span<const Sample>(valid->samples);
  if (a.split) {
    if (std::string why = splitTrainValid(*a.split, tspan, vspan); !why.empty()) {
      std::cerr << "imucal calibrate: " << why << " (" << a.file << ")\n";
      return kExitUsage;
    }
    std::cerr << "imucal calibrate: --split " << *a.split << ": samples 1.." << tspan.size() << " train, "
              << tspan.size() + 1 << ".." << train.value().samples.size() << " validate\n";
  }
  const CalibrationReport report = runCalibration(tspan, vspan, truth ? &*truth : nullptr, settings);

  if (!a.trace.empty()) {
    const std::vector<FileText> files{{a.trace, trace.str()},
                                      csvMetaFile(a.trace, "imucal calibrate --method online --trace", traceColumns(),
                                                  kTraceNotes)};
    if (auto w = writeFilesAtomically(files); !w) {
      std::cerr << "imucal calibrate: " << w.error() << '\n';
      return kExitFailed;
    }
    std::cerr << "wrote " << a.trace << '\n';
  }
  if (a.json) {
    std::cout << dumpJson(reportJson(report), 2) << '\n';
  } else {
    printTable(std::cout, report, a.show_matrices);
  }
  for (const SensorReport& s : report.sensors) {
    for (const MethodResult& m : s.methods) {
      if (!m.fit) {
        std::cerr << "imucal calibrate: " << name(s.sensor) << " " << name(m.method) << " "
                  << name(m.status) << ": " << m.error << '\n';
      } else if (!m.warning.empty()) {
        std::cerr << "imucal calibrate: warning: " << name(s.sensor) << " " << name(m.method)
                  << " is weak: " << m.warning << '\n';
      }
    }
  }
  // The job succeeded when the method --out saves (mle with --method all) succeeded on every
  // sensor: another method refusing or failing is reported above, not a failure of the job.
  const bool saved_ok = report.savedSucceeded(settings.methods);
  // A weak saved fit (naive or lab where the data do not determine it) is shown, but the job
  // did not determine a calibration: exit 1, and no --out, unless --force accepts it.
  const std::vector<std::string> weak = report.savedWarnings(settings.methods);
  const bool saved_weak = !weak.empty() && !a.force;
  if (!a.out.empty()) {
    // Write only a successful set: a good file must never be replaced by a doubtful one.
    if (!saved_ok) {
      std::cerr << "imucal calibrate: not writing " << a.out << ": the " << name(CalibrationReport::savedMethod(settings.methods))
                << " calibration it saves did not succeed (the existing file, if any, is left as it was)\n";
      return kExitFailed;
    }
    if (saved_weak) {
      std::cerr << "imucal calibrate: not writing " << a.out << ": the calibration it saves is weak (" << weak.front()
                << "); pass --force to write it anyway\n";
      return kExitFailed;
    }
    auto w = writeFileAtomically(a.out, dumpJson(paramsJson(report, train.value().drops), 2) + "\n");
    if (!w) {
      std::cerr << "imucal calibrate: " << w.error() << '\n';
      return kExitFailed;
    }
    std::cerr << "wrote " << a.out << '\n';
    if (report.gyro && report.gyro->verdict.state != OnlineState::calibrated) {
      std::cerr << "imucal calibrate: the gyro estimate is not in " << a.out << ": "
                << name(report.gyro->verdict.state) << ", " << report.gyro->verdict.reason << '\n';
    }
  }
  if (saved_ok && saved_weak) {
    std::cerr << "imucal calibrate: the " << name(CalibrationReport::savedMethod(settings.methods))
              << " calibration is weak (exit 1; --force accepts it)\n";
  }
  return saved_ok && !saved_weak ? kExitOk : kExitFailed;
}

}  // namespace

Command addCalibrateCommand(CLI::App& root) {
  auto a = std::make_shared<CalibrateArgs>();
  CLI::App* cmd = root.add_subcommand(
      "calibrate",
      "Fit the accelerometer and/or magnetometer ellipsoid of a tumble log with one or all "
      "methods and print the norm mean and std before and after (training, and validation with "
      "--validate); with --truth the parameter errors; with --out save the calibration");
  cmd->add_option("FILE", a->file, "Tumble sample file (CSV)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--sensor", a->sensor, "accel, mag, or all (those the file has)")
      ->check(CLI::IsMember({"accel", "mag", "all"}))
      ->capture_default_str();
  addMethodOptions(cmd, a->method, a->iterations, a->percentile);
  CLI::Option* validate = cmd->add_option("--validate", a->validate,
                  "Validation file: apply the training calibration to it and report its norms")
      ->check(CLI::ExistingFile);
  cmd->add_option("--split", a->split,
                  "Train on the first fraction F of FILE's samples (0 < F < 1) and validate on the rest, "
                  "e.g. 0.5 for the lab's first and second half")
      ->check(finiteRange(1e-9, 1.0 - 1e-9))
      ->excludes(validate);
  cmd->add_option("--params", a->params,
                  "A calibration to compare (imucal.params/1: calibrate --out, two-point --out): a row "
                  "'params' of the table on the training and validation data; repeatable")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--force", a->force,
                "Accept a weak naive or lab calibration (one the data do not determine: its warning "
                "says why): exit 0, and --out writes it; also lets --location extrapolate the field to a "
                "--date outside the model's validity (2025.0 to 2030.0), with a warning");
  cmd->add_flag("--show-matrices", a->show_matrices,
                "Print Atilde and Btilde (corrected / radius = Atilde m + Btilde, m in the file's unit) "
                "under each row, and where the vector's length is known (--truth, or --field in uT) the "
                "lab's Atilde, for data divided by that length first (Atilde times it)");
  cmd->add_option("--truth", a->truth,
                  "Truth of a simulation (imucal.truth/1, from 'imucal simulate --truth'): report "
                  "the bias error |b - b_true|, the rotation-free matrix error and the lab's Part 7 "
                  "check Adist*Atilde - I (Adist = |v| D, so that the ideal is 0)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out,
                  "Write the calibration (imucal.params/1 JSON; mle when --method all); an "
                  "existing file is replaced only when that method succeeded on every sensor");
  cmd->add_flag("--json", a->json, "Print the results as JSON instead of the table");
  cmd->add_option("--trace", a->trace,
                  "online: write the estimates and their standard deviations every --trace-every "
                  "samples (CSV; its columns and units in FILE.meta.json), to plot the convergence");
  cmd->add_option("--trace-every", a->trace_every, "online: samples between trace rows")
      ->check(CLI::Range(1, 100000000))
      ->capture_default_str();
  cmd->add_option("--rate", a->rate_hz,
                  "online: sample rate of a log without a time column [Hz]")
      ->check(finiteRange(0.001, 1e6))
      ->capture_default_str();
  cmd->add_option("--forgetting", a->forgetting_s,
                  "online: time constant of forgetting [s of motion], to track a drifting hard "
                  "iron; 0 = remember everything")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();
  addInputOptions(*cmd, a->input);
  addFieldOptions(*cmd, a->field, kFieldWhat, kFieldDefault);
  return {cmd, [a] { return runCalibrate(*a); }};
}

namespace {

struct DemoArgs {
  std::size_t samples = 1000;
  std::uint64_t seed = 1;
  std::string coverage = "full";
  std::string method = "all";
  int iterations = 20;
  double percentile = 1.0;
  FieldOptions field;  // --field, --field-ned, --location, --date (field_option.hpp)
};

int runDemo(const DemoArgs& a) {
  sim::TumbleOptions o;
  o.samples = 2 * a.samples;
  o.seed = a.seed;
  o.coverage = a.coverage == "hemisphere" ? sim::Coverage::hemisphere : sim::Coverage::full;
  auto data = sim::simulateTumble(o);
  if (!data) {
    std::cerr << "imucal demo: " << data.error() << '\n';
    return kExitFailed;
  }
  const std::span<const Sample> all(data.value().samples);
  const auto train = all.first(a.samples);
  const auto valid = all.subspan(a.samples);
  SensorTruthFile truth{data.value().accel, data.value().mag};
  // The simulated field is 47.6 uT, but like calibrate the corrected magnetometer is in field
  // units (1) unless --field/--field-ned/--location say otherwise (issue 20).
  std::optional<double> field_uT;
  if (!resolveRadius("demo", a.field, field_uT)) return kExitUsage;
  CalibrateSettings s = settingsFrom("all", a.method, a.iterations, a.percentile, field_uT);
  std::cout << "imucal demo: simulated tumble (the lab's model: distortion D = I + 0.2 diag(U-0.5) "
               "+ 0.04 (U-0.5), bias U(-0.5,0.5)|v|, noise 5 % of |v|, 16-bit counts), "
            << a.samples << " training and " << a.samples << " validation samples, seed "
            << a.seed << ", " << a.coverage << " coverage.\n"
            << "Errors against the truth: |db| = |b - b_true|, |dA| = ||S - I||_F with "
               "A D |v| = R S (the rotation a tumble cannot see removed).\n\n";
  const CalibrationReport report = runCalibration(train, valid, &truth, s);
  printTable(std::cout, report);
  return report.allSucceeded() ? kExitOk : kExitFailed;
}

}  // namespace

Command addDemoCommand(CLI::App& root) {
  auto a = std::make_shared<DemoArgs>();
  CLI::App* cmd = root.add_subcommand(
      "demo",
      "Simulate a tumble (accelerometer and magnetometer), calibrate it with every method and "
      "print the lab's comparison table on training and validation data, with the errors "
      "against the known truth");
  cmd->add_option("--samples", a->samples, "Training samples (as many again for validation)")
      ->check(CLI::Range(10, 10000000))
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "Random seed")->capture_default_str();
  cmd->add_option("--coverage", a->coverage, "full, or hemisphere (never upside down)")
      ->check(CLI::IsMember({"full", "hemisphere"}))
      ->capture_default_str();
  addMethodOptions(cmd, a->method, a->iterations, a->percentile);
  addFieldOptions(*cmd, a->field, kFieldWhat, kFieldDefault);
  return {cmd, [a] { return runDemo(*a); }};
}

}  // namespace imucal::app
