// imucal simulate --case lab|partial|ellipse2d|stationary|rotation ...
#include <imucal/estimator/units.hpp>
#include <imucal/hardware/sample_csv.hpp>
#include <imucal/simulation/gyro_cases.hpp>
#include <imucal/simulation/tumble.hpp>
#include <imucal/transport/participant.hpp>

#include <algorithm>
#include <iostream>
#include <memory>
#include <sstream>

#include "commands.hpp"
#include "dds_cli.hpp"
#include "dds_options.hpp"
#include "json_io.hpp"
#include "stop_signals.hpp"

namespace imucal::app {

namespace {

struct SimulateArgs {
  std::string scenario = "lab";
  std::size_t samples = 1000;
  std::uint64_t seed = 1;
  std::string out;
  std::string truth;
  std::string units = "eng";
  std::string path = "random";
  double noise = 0.05;
  double rate_hz = 50.0;
  double duration_s = 3600.0;  // gyro cases
  double angle_deg = 180.0;    // rotation case
  double arc_deg = 360.0;      // ellipse2d: the arc covered
  bool publish = false;        // --publish: K sensors over DDS instead of a file
  bool duration_given = false;
  std::vector<std::string> given;  ///< the options on the command line (for the check below)
  PublishArgs pub;
  SecurityOptions security;  // --publish: --security DIR --role NAME
};

/// Options that do nothing for what was asked: named, so the user does not believe them used
/// (--samples 5 with --case stationary wrote 180 000 samples).
std::string unusedOptions(const SimulateArgs& a) {
  std::vector<std::string> applies;
  if (a.publish) {
    applies = {"--sensors", "--rate", "--duration", "--seed", "--truth", "--domain", "--wait-for-reader", "--publish",
               "--security", "--role"};
  } else if (a.scenario == "stationary") {
    applies = {"--case", "--duration", "--rate", "--seed", "--out", "--truth"};
  } else if (a.scenario == "rotation") {
    applies = {"--case", "--angle", "--rate", "--seed", "--out", "--truth"};
  } else if (a.scenario == "ellipse2d") {
    applies = {"--case", "--samples", "--rate", "--noise", "--seed", "--out", "--truth", "--arc"};
  } else {
    applies = {"--case", "--samples", "--rate", "--noise", "--seed", "--out", "--truth", "--units", "--path"};
  }
  std::string unused;
  for (const std::string& o : a.given) {
    if (std::find(applies.begin(), applies.end(), o) == applies.end()) unused += (unused.empty() ? "" : ", ") + o;
  }
  if (unused.empty()) return {};
  std::string takes;
  for (const std::string& o : applies) takes += (takes.empty() ? "" : ", ") + o;
  return "not used with " + (a.publish ? std::string("--publish") : "--case " + a.scenario) + ": " + unused +
         " (it takes " + takes + ")";
}

int fail(const std::string& msg) {
  std::cerr << "imucal simulate: " << msg << '\n';
  return kExitFailed;
}

/// The lab's hypothetical 2D sensor: a magnetometer turned in the horizontal plane (mz = 0).
int simulateEllipse(const SimulateArgs& a) {
  sim::Ellipse2dOptions o;
  o.samples = a.samples;
  o.seed = a.seed;
  o.noise_sigma = a.noise * o.radius;
  o.arc_rad = a.arc_deg * kDegToRad;
  auto data = sim::simulateEllipse2d(o);
  if (!data) return fail(data.error());
  std::vector<Sample> samples;
  samples.reserve(data.value().points.size());
  for (std::size_t i = 0; i < data.value().points.size(); ++i) {
    Sample s;
    s.t_ns = static_cast<std::int64_t>(static_cast<double>(i) * 1e9 / a.rate_hz);
    s.mag_uT << data.value().points[i], 0.0;
    s.set(Channel::time);
    s.set(Channel::mag);
    samples.push_back(s);
  }
  std::ostringstream csv;
  const auto channels = static_cast<std::uint8_t>(static_cast<std::uint8_t>(Channel::time) |
                                                  static_cast<std::uint8_t>(Channel::mag));
  auto w = hw::writeSampleCsv(csv, samples, channels, hw::Units::engineering);
  if (!w) return fail(w.error().describe());
  std::ostringstream notes;
  notes << "a 2D sensor in mx,my (mz unused, 0); (x-x0)^2/a^2 + (y-y0)^2/b^2 = R^2 with R = "
        << data.value().truth.radius;
  std::vector<FileText> files{{a.out, csv.str()}};
  files.push_back(csvMetaFile(a.out,
                              "imucal simulate --case ellipse2d --seed " + std::to_string(a.seed) +
                                  " --samples " + std::to_string(a.samples),
                              sampleCsvColumns(channels, false), notes.str()));
  if (!a.truth.empty()) {
    const sim::Ellipse2dTruth& t = data.value().truth;
    Json j{{"format", "imucal.truth/1"},
           {"ellipse2d",
            {{"x0", t.center(0)}, {"y0", t.center(1)}, {"a", t.semi_axes(0)}, {"b", t.semi_axes(1)},
             {"rotation_rad", t.rotation_rad}, {"radius", t.radius}, {"noise_sigma", t.noise_sigma},
             {"arc_start_deg", 0.0}, {"arc_deg", a.arc_deg}}}};
    files.push_back({a.truth, dumpJson(j, 2) + "\n"});
  }
  if (auto ok = writeFilesAtomically(files); !ok) return fail(ok.error());
  std::cerr << "wrote " << counted(samples.size(), "sample") << " to " << a.out << '\n';
  return kExitOk;
}

int runSimulate(const SimulateArgs& a) {
  if (std::string why = unusedOptions(a); !why.empty()) {
    std::cerr << "imucal simulate: " << why << '\n';
    return kExitUsage;
  }
  if (a.publish) {
    PublishArgs p = a.pub;
    p.rate_hz = a.rate_hz;
    p.seed = a.seed;
    p.truth = a.truth;
    p.duration_s = a.duration_given ? a.duration_s : 0.0;
    if (const int rc = applySecurityOptions(a.security, "simulate")) return rc;
    return simulatePublish(p);
  }
  // A simulation to a file does not watch for a stop: the signals' default action again.
  if (const int sig = releaseStartupStopSignals()) return exitStoppedAtStartup("simulate", sig, "nothing written");
  if (a.out.empty()) {
    std::cerr << "imucal simulate: --out is required (or --publish)\n";
    return kExitUsage;
  }
  if (std::string why = outputClash({}, {{"--out", a.out}, {"--truth", a.truth}}); !why.empty() ||
      !(why = checkOutputWritable({{"--out", a.out}, {"--truth", a.truth}})).empty()) {
    std::cerr << "imucal simulate: " << why << '\n';
    return kExitUsage;
  }
  if (a.scenario == "ellipse2d") return simulateEllipse(a);
  if (a.scenario == "stationary" || a.scenario == "rotation") {  // gyro cases (cmd_gyro.cpp)
    sim::GyroCaseOptions g;
    g.seed = a.seed;
    g.rate_hz = a.rate_hz;
    g.duration_s = a.duration_s;
    g.angle_deg = a.angle_deg;
    return simulateGyroCase(a.scenario, g, a.out, a.truth);
  }
  sim::TumbleOptions o;
  o.samples = a.samples;
  o.seed = a.seed;
  o.coverage = a.scenario == "partial" ? sim::Coverage::hemisphere : sim::Coverage::full;
  o.path = a.path == "smooth" ? sim::Path::smooth : sim::Path::random;
  o.noise_fraction = a.noise;
  o.rate_hz = a.rate_hz;
  hw::ScaleOptions scale;  // MPU-9250 defaults: ±2 g, ±250 deg/s, 16-bit AK8963
  if (a.units == "raw") {
    // Quantise to the counts the file will hold, so that reading it back is exact.
    scale.units = hw::Units::raw;
    o.accel_lsb_per_g = 16384.0;
    o.mag_lsb_per_uT = 1.0 / 0.15;
    scale.gyro_range_dps = 2000;
  }
  auto data = sim::simulateTumble(o);
  if (!data) return fail(data.error());
  std::uint8_t channels = static_cast<std::uint8_t>(Channel::time) |
                          static_cast<std::uint8_t>(Channel::accel) |
                          static_cast<std::uint8_t>(Channel::mag);
  if (data.value().gyro) channels |= static_cast<std::uint8_t>(Channel::gyro);
  std::ostringstream csv;
  auto w = hw::writeSampleCsv(csv, data.value().samples, channels, scale);
  if (!w) return fail(w.error().describe());
  std::vector<FileText> files{{a.out, csv.str()}};
  files.push_back(csvMetaFile(
      a.out,
      "imucal simulate --case " + a.scenario + " --seed " + std::to_string(a.seed) + " --samples " +
          std::to_string(a.samples) + " --path " + a.path + " --units " + a.units,
      sampleCsvColumns(channels, a.units == "raw"),
      a.units == "raw" ? "raw counts: accel 16384 LSB/g, gyro 16.4 LSB/(deg/s), mag 0.15 uT/LSB; read back "
                         "with --units raw --gyro-range 2000"
                       : "engineering units"));
  if (!a.truth.empty()) files.push_back({a.truth, dumpJson(truthJson(data.value(), o), 2) + "\n"});
  if (auto ok = writeFilesAtomically(files); !ok) return fail(ok.error());
  std::cerr << "wrote " << counted(data.value().samples.size(), "sample") << " to " << a.out
            << (a.units == "raw" ? " (raw counts: read back with --units raw --gyro-range 2000)" : "")
            << '\n';
  return kExitOk;
}

}  // namespace

Command addSimulateCommand(CLI::App& root) {
  auto a = std::make_shared<SimulateArgs>();
  CLI::App* cmd = root.add_subcommand(
      "simulate",
      "Write simulated data with known truth: 'lab' is the lab's tumble (accel and mag seen "
      "through random attitudes with distortion, bias, 5 % noise, 16-bit counts), 'partial' the "
      "same never turned upside down (a hemisphere), 'ellipse2d' the lab's 2D sensor (a part of it with --arc); "
      "'stationary' a still gyro log (bias random walk, angle random walk, temperature ramp) "
      "of --duration, 'rotation' a gyro log with +-angle rotations about x, y, z through "
      "--angle with a true scale factor per axis (docs/gyro.md)");
  cmd->add_option("--case", a->scenario, "lab, partial, ellipse2d, stationary or rotation")
      ->check(CLI::IsMember({"lab", "partial", "ellipse2d", "stationary", "rotation"}))
      ->capture_default_str();
  cmd->add_option("--samples", a->samples, "Number of samples")
      ->check(CLI::Range(1, 100000000))
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "Random seed (same seed, same data)")->capture_default_str();
  cmd->add_option("--out", a->out, "Output sample file (CSV: a header line and data rows; the command and units in OUT.meta.json); required without --publish");
  cmd->add_option("--truth", a->truth, "Also write the truth (imucal.truth/1 JSON)");
  cmd->add_option("--units", a->units,
                  "eng (g, deg/s, uT) or raw (MPU-9250 counts: 16384 LSB/g, 16.4 LSB/(deg/s) at "
                  "2000 deg/s, 0.15 uT/LSB)")
      ->check(CLI::IsMember({"eng", "raw"}))
      ->capture_default_str();
  cmd->add_option("--path", a->path,
                  "random: independent random attitudes (the lab's); smooth: a smooth random "
                  "rotation sampled at --rate with consistent gyro samples")
      ->check(CLI::IsMember({"random", "smooth"}))
      ->capture_default_str();
  cmd->add_option("--noise", a->noise, "Noise standard deviation as a fraction of |v|")
      ->check(finiteRange(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--rate", a->rate_hz, "Sample rate [Hz]")
      ->check(finiteRange(0.001, 100000.0))
      ->capture_default_str();
  cmd->add_option("--duration", a->duration_s, "stationary: length of the log [s]")
      ->check(finiteRange(0.001, 1e7))
      ->capture_default_str();
  cmd->add_option("--angle", a->angle_deg, "rotation: angle of each rotation [deg]")
      ->check(finiteRange(1.0, 3600.0))
      ->capture_default_str();
  cmd->add_option("--arc", a->arc_deg,
                  "ellipse2d: the arc of the ellipse the points cover [deg], from 0 deg "
                  "counter-clockwise (the lab's 'only part of it'; 90 = a quarter turn)")
      ->check(finiteRange(1.0, 360.0))
      ->capture_default_str();
  cmd->add_flag("--publish", a->publish,
                 "Publish --sensors simulated IMUs (the service scenario with seed + i, ids "
                 "sim0..simK-1) on DDS topic imucal/raw in real time at --rate for --duration s "
                 "(default: until Ctrl-C); --truth writes every sensor's truth (docs/dds.md)");
  cmd->add_option("--sensors", a->pub.sensors, "--publish: number of simulated sensors")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--domain", a->pub.domain, "--publish: DDS domain id (0..230)")
      ->check(CLI::Range(0U, transport::kMaxDomainId))
      ->capture_default_str();
  cmd->add_flag("--wait-for-reader", a->pub.wait_for_readers,
                "--publish: start publishing once a reader of imucal/raw is matched");
  addSecurityOptions(*cmd, a->security, "--publish: source");
  cmd->callback([a, cmd] {
    a->duration_given = cmd->count("--duration") > 0;
    for (const CLI::Option* o : cmd->get_options()) {
      if (o->count() > 0 && !o->get_lnames().empty()) a->given.push_back("--" + o->get_lnames().front());
    }
  });
  return {cmd, [a] { return runSimulate(*a); }, /*watches_stop=*/true};
}

}  // namespace imucal::app
