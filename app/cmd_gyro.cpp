// imucal gyro bias|drift|allan|scale FILE ... (issue 6), and the gyro cases of imucal simulate.
#include <imucal/estimator/gyro_characterisation.hpp>
#include <imucal/estimator/units.hpp>
#include <imucal/simulation/gyro_cases.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>

#include "commands.hpp"
#include "gyro_timing.hpp"
#include "input.hpp"
#include "json_io.hpp"
#include "gyro_scale_figure.hpp"

namespace imucal::app {

namespace {

constexpr const char* kAxisName[3] = {"x", "y", "z"};
/// gyro scale warns when the median K is beyond this factor from 1 (a MEMS gyro's scale error is
/// a few %; a hand's stops are a few degrees of 90 or 180).
constexpr double kScaleFarFactor = 1.25;

/// Options every gyro subcommand shares.
struct GyroCommon {
  std::string file;
  std::optional<double> rate_hz;
  std::optional<double> duration_s;
  bool json = false;
  InputOptions input;
};

/// A gyro log as the characterisation functions take it.
struct GyroLog {
  std::vector<Vec3> rate_dps;
  std::vector<double> t_s;       ///< per sample, from the file's time stamps or k·dt
  double dt_s = 0.0;             ///< nominal sample interval
  std::array<bool, 3> axes{true, true, true};  ///< gyro axes present in the file
  std::string rate_source;       ///< how dt was found, for the report
  std::size_t saturated = 0;     ///< samples dropped at the range's rails (none in t_s)
  std::size_t zero_rows = 0;     ///< all-zero rows dropped (unless --keep-zero-rows)
  bool rate_from_stamps = false; ///< dt from the file's time column (else --rate, --duration or 50 Hz)
};

int fail(const std::string& sub, const std::string& msg) {
  std::cerr << "imucal gyro " << sub << ": " << msg << '\n';
  return kExitFailed;
}

Result<GyroLog, std::string> loadGyro(const GyroCommon& c) {
  auto csv = csvOptions(c.input);
  if (!csv) return Unexpected{csv.error()};
  GyroLog g;
  if (!csv.value().columns.empty()) {
    g.axes = {false, false, false};
    for (const std::string& name : csv.value().columns) {
      const auto col = hw::columnFromName(name);
      if (col == hw::Column::gx) g.axes[0] = true;
      if (col == hw::Column::gy) g.axes[1] = true;
      if (col == hw::Column::gz) g.axes[2] = true;
    }
    if (!g.axes[0] && !g.axes[1] && !g.axes[2]) {
      return Unexpected{std::string("--columns names no gyro column (gx, gy, gz)")};
    }
    // A capture of one axis (e.g. 'reading, 0' files): the missing axes read 0 and are not
    // reported.
    csv.value().partial_axes = !(g.axes[0] && g.axes[1] && g.axes[2]);
  }
  auto log = hw::readSampleCsv(c.file, csv.value());
  if (!log) {
    std::string msg = log.error().describe();
    if (log.error().code == hw::CsvError::Code::malformed_line) {
      msg += " (use --skip-bad to skip and count malformed lines)";
    }
    return Unexpected{msg};
  }
  const hw::SampleLog& l = log.value();
  std::cerr << c.file << ": " << counted(l.samples.size(), "sample") << "; " << l.drops.summary() << '\n';
  if ((l.channels & static_cast<std::uint8_t>(Channel::gyro)) == 0) {
    return Unexpected{c.file + ": no gyro columns (name them with --columns gx,gy,gz)"};
  }
  g.saturated = l.drops.saturated;
  g.zero_rows = l.drops.zero;
  g.rate_dps.reserve(l.samples.size());
  for (const Sample& s : l.samples) g.rate_dps.push_back(s.gyro_dps);
  const std::size_t n = g.rate_dps.size();
  if (n < 3) return Unexpected{c.file + ": fewer than 3 gyro samples"};
  auto timing = gyroTiming(c.file, l, c.rate_hz, c.duration_s);
  if (!timing) return Unexpected{timing.error()};
  GyroTiming& tm = timing.value();
  if (tm.irregular > 0) {
    std::cerr << c.file << ": " << tm.irregular << " of " << n - 1
              << " time steps differ from the median by more than half of it; bias, drift and "
                 "allan assume uniform steps (scale integrates over the time stamps)\n";
  }
  if (tm.not_increasing) {
    std::cerr << c.file << ": time stamps not increasing after sample " << *tm.not_increasing
              << "; using the nominal interval instead\n";
  }
  g.dt_s = tm.dt_s;
  g.t_s = std::move(tm.t_s);
  g.rate_source = std::move(tm.rate_source);
  g.rate_from_stamps = g.rate_source.find("time stamps") != std::string::npos;
  std::cerr << c.file << ": " << n << " gyro samples at " << 1.0 / g.dt_s << " Hz ("
            << g.rate_source << "), " << static_cast<double>(n) * g.dt_s << " s\n";
  return g;
}

/// A per-axis array in JSON with null for the axes the file does not hold or the data do not show.
Json axisArray(const std::array<std::optional<double>, 3>& v, const std::array<bool, 3>& axes) {
  Json j = Json::array();
  for (std::size_t a = 0; a < 3; ++a) {
    if (axes[a] && v[a]) j.push_back(*v[a]);
    else j.push_back(nullptr);
  }
  return j;
}
Json axisArray(const Vec3& v, const std::array<bool, 3>& axes) {
  return axisArray(std::array<std::optional<double>, 3>{v(0), v(1), v(2)}, axes);
}

std::string fmt(const std::optional<double>& v, const char* f = "%10.4f") {
  if (!v) return "         -";
  char buf[64];
  std::snprintf(buf, sizeof buf, f, *v);
  return buf;
}

void addCommon(CLI::App& cmd, GyroCommon& c) {
  cmd.add_option("FILE", c.file, "Gyro log (CSV; gx,gy,gz in deg/s, or raw counts with --device)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd.add_option("--rate", c.rate_hz,
                 "Sample rate [Hz]; default: from the file's time column, else 50 Hz")
      ->check(finiteRange(1e-6, 1e7));
  cmd.add_option("--duration", c.duration_s,
                 "Known length of the log [s] (e.g. 3600 for a free-running one-hour log): "
                 "rate = samples / duration")
      ->check(finiteRange(1e-6, 1e9));
  cmd.add_flag("--json", c.json, "Print the result as JSON (keys carry their units)");
  addInputOptions(cmd, c.input);
}

/// The mean of a separate stationary capture (--bias-file), read with the log's reader options
/// but its own rate (its time column, else --rate, else 50 Hz), after skip_s of warm-up.
Result<GyroBias, std::string> biasFromFile(const GyroCommon& c, const std::string& file, double skip_s) {
  GyroCommon bc = c;
  bc.file = file;
  bc.duration_s.reset();
  auto bg = loadGyro(bc);
  if (!bg) return Unexpected{bg.error()};
  GyroBiasOptions bo;
  bo.skip_s = skip_s;
  bo.window_s = 0.0;
  auto b = estimateGyroBias(bg.value().rate_dps, bg.value().dt_s, bo);
  if (!b) return Unexpected{file + ": " + b.error()};
  return b.value();
}

// --- bias -------------------------------------------------------------------------------------

struct BiasArgs {
  GyroCommon c;
  GyroBiasOptions o;
};

int runBias(const BiasArgs& a) {
  auto g = loadGyro(a.c);
  if (!g) return fail("bias", g.error());
  auto b = estimateGyroBias(g.value().rate_dps, g.value().dt_s, a.o);
  if (!b) return fail("bias", b.error());
  const GyroBias& r = b.value();
  const auto& ax = g.value().axes;
  if (a.c.json) {
    Json j{{"bias_dps", axisArray(r.bias_dps, ax)},
           {"stderr_dps", axisArray(r.stderr_dps, ax)},
           {"std_dps", axisArray(r.std_dps, ax)},
           {"samples", r.samples},
           {"skip_s", a.o.skip_s},
           {"window_s", r.duration_s},
           {"rate_hz", 1.0 / g.value().dt_s}};
    std::cout << dumpJson(j, 2) << '\n';
    return kExitOk;
  }
  std::printf("gyro bias over %.3f s (%zu samples) after skipping %.3f s, at %.4g Hz:\n",
              r.duration_s, r.samples, a.o.skip_s, 1.0 / g.value().dt_s);
  std::printf("  axis   bias [deg/s]   std err [deg/s]   sample std [deg/s]\n");
  for (int j = 0; j < 3; ++j) {
    if (!ax[static_cast<std::size_t>(j)]) continue;
    std::printf("  %s    %12.6f   %15.6f   %18.6f\n", kAxisName[j], r.bias_dps(j),
                r.stderr_dps(j), r.std_dps(j));
  }
  std::printf("  (standard error = std/sqrt(N), for white noise)\n");
  return kExitOk;
}

// --- drift ------------------------------------------------------------------------------------

struct DriftArgs {
  GyroCommon c;
  GyroDriftOptions o;
  std::string bias_file;
  double bias_skip_s = 0.0;
  std::vector<double> bias_dps;  ///< --bias x,y,z [deg/s]
};

int runDrift(const DriftArgs& a) {
  GyroDriftOptions o = a.o;
  std::string bias_source = "the mean of the first " + fmt(o.reference_s, "%.1f") + " s of the log";
  Json bias_json{{"source", "reference"}, {"reference_s", o.reference_s}};
  if (!a.bias_file.empty()) {
    auto b = biasFromFile(a.c, a.bias_file, a.bias_skip_s);
    if (!b) return fail("drift", "--bias-file: " + b.error());
    o.bias_dps = b.value().bias_dps;
    char buf[160];
    std::snprintf(buf, sizeof buf, " (%zu samples, %.1f s after a %.1f s skip)", b.value().samples,
                  b.value().duration_s, a.bias_skip_s);
    bias_source = "the mean of " + a.bias_file + buf;
    bias_json = {{"source", "file"}, {"file", a.bias_file}, {"samples", b.value().samples},
                 {"duration_s", b.value().duration_s}, {"skip_s", a.bias_skip_s},
                 {"stderr_dps", toJson(b.value().stderr_dps)}};
  } else if (!a.bias_dps.empty()) {
    o.bias_dps = Vec3(a.bias_dps[0], a.bias_dps[1], a.bias_dps[2]);
    bias_source = "the --bias given";
    bias_json = {{"source", "option"}};
  }
  auto g = loadGyro(a.c);
  if (!g) return fail("drift", g.error());
  auto d = analyseGyroDrift(g.value().rate_dps, g.value().dt_s, o);
  if (!d) return fail("drift", d.error());
  const GyroDrift& r = d.value();
  const auto& ax = g.value().axes;
  if (a.c.json) {
    Json bias = Json::array();
    Json angle = Json::array();
    for (std::size_t j = 0; j < 3; ++j) {
      bias.push_back(ax[j] ? Json(r.bias_dps[j]) : Json(nullptr));
      angle.push_back(ax[j] ? Json(r.angle_deg[j]) : Json(nullptr));
    }
    Json j{{"drift_deg_per_h", axisArray(r.drift_deg_per_h, ax)},
           {"final_angle_deg", axisArray(r.final_angle_deg, ax)},
           {"reference_bias_dps", axisArray(r.reference_bias_dps, ax)},
           {"reference_s", o.bias_dps ? Json(nullptr) : Json(a.o.reference_s)},
           {"bias_subtracted", bias_json},
           {"bias_range_dps", axisArray(r.bias_range_dps, ax)},
           {"window_s", a.o.window_s},
           {"t_s", r.t_s},
           {"bias_dps", bias},
           {"angle_deg", angle},
           {"duration_s", r.duration_s},
           {"skip_s", a.o.skip_s},
           {"samples", r.samples},
           {"rate_hz", 1.0 / g.value().dt_s}};
    std::cout << dumpJson(j, 2) << '\n';
    return kExitOk;
  }
  std::printf("gyro drift over %.1f s (%zu samples, %.4g Hz), bias subtracted: %s\n", r.duration_s,
              r.samples, 1.0 / g.value().dt_s, bias_source.c_str());
  std::printf("  axis   bias subtracted [deg/s]   angle [deg]   drift [deg/h]   moving-mean range "
              "[deg/s]\n");
  for (int j = 0; j < 3; ++j) {
    if (!ax[static_cast<std::size_t>(j)]) continue;
    std::printf("  %s    %23.6f   %11.3f   %13.3f   %24.6f\n", kAxisName[j],
                r.reference_bias_dps(j), r.final_angle_deg(j), r.drift_deg_per_h(j),
                r.bias_range_dps(j));
  }
  std::printf("  moving mean over %.1f s windows:\n      t [s]", a.o.window_s);
  for (int j = 0; j < 3; ++j) {
    if (ax[static_cast<std::size_t>(j)]) std::printf("   bias %s [deg/s]  angle %s [deg]", kAxisName[j], kAxisName[j]);
  }
  std::printf("\n");
  const std::size_t stride = std::max<std::size_t>(1, r.t_s.size() / 30);
  for (std::size_t i = 0; i < r.t_s.size(); i += stride) {
    std::printf("  %9.1f", r.t_s[i]);
    for (std::size_t j = 0; j < 3; ++j) {
      if (ax[j]) std::printf("   %14.6f  %14.3f", r.bias_dps[j][i], r.angle_deg[j][i]);
    }
    std::printf("\n");
  }
  return kExitOk;
}

// --- allan ------------------------------------------------------------------------------------

struct AllanArgs {
  GyroCommon c;
  double skip_s = 0.0;
  AllanOptions o;
};

int runAllan(const AllanArgs& a) {
  auto g = loadGyro(a.c);
  if (!g) return fail("allan", g.error());
  const std::size_t first = static_cast<std::size_t>(std::llround(a.skip_s / g.value().dt_s));
  if (first >= g.value().rate_dps.size()) return fail("allan", "the skip is longer than the log");
  const std::span<const Vec3> rates = std::span<const Vec3>(g.value().rate_dps).subspan(first);
  auto ad = allanDeviation(rates, g.value().dt_s, a.o);
  if (!ad) return fail("allan", ad.error());
  const AllanDeviation& r = ad.value();
  const NoiseCoefficients c = fitNoiseCoefficients(r, a.o);
  // An axis that repeats its readings too often (stuck, or flat at its resolution:
  // kAllanMaxRepeatFraction) shows no noise to read: said, and left out like an absent axis.
  std::array<bool, 3> ax = g.value().axes;
  std::string flat_notes;
  for (std::size_t j = 0; j < 3; ++j) {
    if (!ax[j] || !r.flat[j]) continue;
    ax[j] = false;
    char buf[320];
    if (r.distinct_values[j] == 1) {
      std::snprintf(buf, sizeof buf, "g%s is stuck: all %zu samples read %.9g deg/s", kAxisName[j], r.samples,
                    rates.front()(static_cast<Eigen::Index>(j)));
    } else {
      std::snprintf(buf, sizeof buf,
                    "g%s is flat at its resolution: %.1f %% of successive samples are equal (%s%zu distinct "
                    "values); white noise of one step or more repeats in at most 27 %%, and above %.0f %% the "
                    "noise is below half a step",
                    kAxisName[j], 100.0 * r.repeat_fraction[j], r.distinct_values[j] >= 16 ? "at least " : "",
                    r.distinct_values[j], 100.0 * kAllanMaxRepeatFraction);
    }
    flat_notes += std::string(flat_notes.empty() ? "" : "; ") + buf;
  }
  if (!flat_notes.empty()) {
    if (!ax[0] && !ax[1] && !ax[2]) {
      return fail("allan", flat_notes + ": no Allan deviation, ARW or confidence interval can be read off");
    }
    std::cerr << "imucal gyro allan: warning: " << flat_notes << ": that axis is left out (no ARW)\n";
  }
  if (a.c.json) {
    Json adev = Json::array();
    Json lo = Json::array();
    Json hi = Json::array();
    for (std::size_t j = 0; j < 3; ++j) {
      adev.push_back(ax[j] ? Json(r.adev_dps[j]) : Json(nullptr));
      lo.push_back(ax[j] ? Json(r.lo_dps[j]) : Json(nullptr));
      hi.push_back(ax[j] ? Json(r.hi_dps[j]) : Json(nullptr));
    }
    Json j{{"tau_s", r.tau_s},
           {"adev_dps", adev},
           {"arw_deg_per_sqrt_h", axisArray(c.arw_deg_per_sqrt_h, ax)},
           {"bias_instability_deg_per_h", axisArray(c.bias_instability_deg_per_h, ax)},
           {"rrw_deg_per_h_per_sqrt_h", axisArray(c.rrw_deg_per_h_per_sqrt_h, ax)},
           {"bias_instability_tau_s", axisArray(c.bias_instability_tau_s, ax)},
           {"adev_lo_dps", lo},
           {"adev_hi_dps", hi},
           {"edf", r.edf},
           {"confidence", a.o.confidence},
           {"samples", r.samples},
           {"rate_hz", 1.0 / r.dt_s}};
    Json repeats = Json::array();
    Json flat = Json::array();
    for (std::size_t k = 0; k < 3; ++k) {
      repeats.push_back(g.value().axes[k] ? Json(r.repeat_fraction[k]) : Json(nullptr));
      flat.push_back(g.value().axes[k] ? Json(r.flat[k]) : Json(nullptr));
    }
    j["repeat_fraction"] = repeats;
    j["flat"] = flat;
    std::cout << dumpJson(j, 2) << '\n';
    return kExitOk;
  }
  std::printf("overlapping Allan deviation of %zu samples at %.4g Hz (%.1f s), %.1f %% "
              "confidence intervals:\n",
              r.samples, 1.0 / r.dt_s, static_cast<double>(r.samples) * r.dt_s,
              100.0 * a.o.confidence);
  std::printf("      tau [s]");
  for (int j = 0; j < 3; ++j) {
    if (ax[static_cast<std::size_t>(j)]) std::printf("   adev %s [deg/s] (interval)        ", kAxisName[j]);
  }
  std::printf("\n");
  for (std::size_t i = 0; i < r.tau_s.size(); ++i) {
    std::printf("  %11.4f", r.tau_s[i]);
    for (std::size_t j = 0; j < 3; ++j) {
      if (ax[j]) std::printf("   %.4e (%.4e..%.4e)", r.adev_dps[j][i], r.lo_dps[j][i], r.hi_dps[j][i]);
    }
    std::printf("\n");
  }
  std::printf("  axis   ARW [deg/sqrt(h)]   bias instability [deg/h] (at tau [s])   RRW "
              "[deg/h/sqrt(h)]\n");
  for (std::size_t j = 0; j < 3; ++j) {
    if (!ax[j]) continue;
    std::printf("  %s    %17s   %24s (%10s)   %20s\n", kAxisName[j],
                fmt(c.arw_deg_per_sqrt_h[j]).c_str(), fmt(c.bias_instability_deg_per_h[j]).c_str(),
                fmt(c.bias_instability_tau_s[j], "%10.2f").c_str(),
                fmt(c.rrw_deg_per_h_per_sqrt_h[j]).c_str());
  }
  std::printf("  (- : not shown by the data: no -1/2 or +1/2 slope region, or no minimum)\n");
  return kExitOk;
}

// --- scale ------------------------------------------------------------------------------------

struct ScaleArgs {
  GyroCommon c;
  GyroScaleOptions o;
  std::string bias_file;
  double bias_skip_s = 0.0;
  std::vector<double> angles_deg{180.0};
  std::string plot_dir;  ///< --plot: the K-against-speed figure into this folder
};

/// --plot DIR: gyro_scale_speed.png/.svg/.csv/.gp (report/gyro_scale_figure.hpp).
int plotScale(const std::string& dir, const GyroScale& r) {
  auto gp = report::findGnuplot("gnuplot");
  if (!gp) return fail("scale", "--plot: " + gp.error());
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir)) return fail("scale", "--plot: cannot create the folder " + dir);
  std::string warnings;
  auto w = report::renderFigure(report::scaleSpeedFigure("", r), dir, gp.value(), warnings);
  if (!w) return fail("scale", "--plot: " + w.error());
  if (!warnings.empty()) std::cerr << "imucal gyro scale: gnuplot said:\n" << warnings;
  std::cerr << "wrote " << (std::filesystem::path(dir) / "gyro_scale_speed.png").string()
            << " (K of each rotation against its peak rate; .svg, .csv and .gp beside it)\n";
  return kExitOk;
}

std::string noRotation(const GyroScale& r) {
  return "no rotation through the known angle was found (" + std::to_string(r.ignored.size()) +
         " smaller motions ignored): check --angle";
}

int runScale(const ScaleArgs& a) {
  auto g = loadGyro(a.c);
  if (!g) return fail("scale", g.error());
  GyroScaleOptions o = a.o;
  if (a.angles_deg.size() == 1) o.angle_deg = a.angles_deg[0];
  else o.angle_sequence_deg = a.angles_deg;
  if (!a.bias_file.empty()) {
    auto b = biasFromFile(a.c, a.bias_file, a.bias_skip_s);
    if (!b) return fail("scale", "--bias-file: " + b.error());
    o.fallback_bias_dps = b.value().bias_dps;
  }
  auto s = gyroScaleFromRotations(g.value().rate_dps, g.value().t_s, o);
  if (!s) {
    std::string msg = s.error();
    if (msg.find("no static period") != std::string::npos) {
      msg = "the log has no static period before or after a rotation, so no bias to subtract";
      if (a.bias_file.empty()) msg += ": give a stationary capture's bias with --bias-file FILE";
      if (g.value().zero_rows > 0 && !a.c.input.keep_zero_rows) {
        msg += std::string(a.bias_file.empty() ? ";" : ":") + " " + std::to_string(g.value().zero_rows) +
               " all-zero rows were dropped, which in a coarsely quantised still part are real readings "
               "(--keep-zero-rows keeps them)";
      }
      msg += "; or a shorter --min-static (now " + fmt(o.segments.min_static_s, "%.3g") + " s)";
    }
    return fail("scale", msg);
  }
  const GyroScale& r = s.value();
  // K far from 1: a MEMS gyro's scale factor is within a few % of its nominal sensitivity, so a
  // K of 0.105 (1714 deg integrated for 180) says the time axis or the sensitivity is wrong.
  if (!r.rotations.empty()) {
    std::vector<double> ks;
    double integrated = 0.0;
    double known = 0.0;
    for (const GyroRotation& q : r.rotations) {
      ks.push_back(q.scale);
      integrated += std::abs(q.integrated_deg);
      known += std::abs(q.angle_deg);
    }
    std::nth_element(ks.begin(), ks.begin() + static_cast<std::ptrdiff_t>(ks.size() / 2), ks.end());
    const double k_med = ks[ks.size() / 2];
    if (k_med < 1.0 / kScaleFarFactor || k_med > kScaleFarFactor) {
      const double rate = 1.0 / g.value().dt_s;
      char buf[700];
      std::snprintf(buf, sizeof buf,
                    "imucal gyro scale: warning: the rotations integrate to %.0f deg for %.0f deg of --angle "
                    "(median K = %.4g), far from 1: a gyro's scale is within a few %% of nominal, so the time "
                    "axis or the sensitivity is wrong, or --angle. ",
                    integrated, known, k_med);
      std::cerr << buf;
      if (g.value().rate_from_stamps) {
        std::snprintf(buf, sizeof buf,
                      "The time column gives %.4g Hz: is it in the unit its name says (t in s, t_ms in ms)? "
                      "--rate %.4g (which overrides it) would make K = 1",
                      rate, rate / k_med);
      } else {
        std::snprintf(buf, sizeof buf, "The rate is %.4g Hz (%s): --rate %.4g would make K = 1", rate,
                      g.value().rate_source.c_str(), rate / k_med);
      }
      std::cerr << buf;
      // A power of two is a full-scale range mix-up of raw counts (250/500/1000/2000 deg/s).
      const double l2 = std::log2(k_med);
      if (std::abs(l2 - std::round(l2)) < 0.05 && std::abs(l2) >= 0.95) {
        std::cerr << "; K near " << std::exp2(std::round(l2)) << " also fits a wrong --gyro-range of raw counts";
      }
      std::cerr << '\n';
    }
  }
  // What makes a K wrong without an error: samples dropped at the range's rails inside a rotation
  // (it then integrates too little), and rotations about one axis that disagree.
  if (g.value().saturated != 0) {
    std::cerr << "imucal gyro scale: warning: " << g.value().saturated
              << " saturated samples were dropped; a rotation through them integrates too little "
                 "and gives too large a K: rotate slower or record at a wider range\n";
  }
  for (int axis = 0; axis < 3; ++axis) {
    const GyroRotation* lo = nullptr;
    const GyroRotation* hi = nullptr;
    for (const GyroRotation& q : r.rotations) {
      if (q.axis != axis) continue;
      if (lo == nullptr || q.scale < lo->scale) lo = &q;
      if (hi == nullptr || q.scale > hi->scale) hi = &q;
    }
    if (lo != nullptr && lo != hi &&
        hi->scale - lo->scale > 3.0 * std::hypot(hi->scale_std, lo->scale_std)) {
      std::cerr << "imucal gyro scale: warning: the rotations about " << kAxisName[axis]
                << " disagree: K = " << lo->scale << " at " << lo->t_begin_s << " s and " << hi->scale << " at "
                << hi->t_begin_s << " s, more than 3 standard deviations apart: their mean is doubtful\n";
    }
  }
  const auto& ax = g.value().axes;
  const std::vector<double>& t = g.value().t_s;
  auto rotJson = [&](const GyroRotation& q) {
    return Json{{"axis", kAxisName[q.axis]},
                {"angle_deg", q.angle_deg},
                {"integrated_deg", q.integrated_deg},
                {"scale", q.scale},
                {"peak_rate_dps", q.peak_rate_dps},
                {"integrated_std_deg", q.integrated_std_deg},
                {"scale_std", q.scale_std},
                {"integrated_all_axes_deg", toJson(q.other_axes_deg)},
                {"bias_dps", toJson(q.bias_dps)},
                {"t_begin_s", q.t_begin_s},
                {"t_end_s", q.t_end_s}};
  };
  if (a.c.json) {
    Json rots = Json::array();
    for (const GyroRotation& q : r.rotations) rots.push_back(rotJson(q));
    Json ign = Json::array();
    for (const GyroRotation& q : r.ignored) ign.push_back(rotJson(q));
    Json segs = Json::array();
    for (const SignalSegment& sg : r.segmentation.segments) {
      segs.push_back({{"static", sg.is_static},
                      {"begin_s", t[sg.begin]},
                      {"end_s", t[sg.end - 1]},
                      {"samples", sg.size()}});
    }
    Json j{{"bias_dps", axisArray(r.bias_dps, ax)},
           {"rotations", rots},
           {"scale", axisArray(r.scale, ax)},
           {"angle_deg", a.angles_deg},
           {"ignored", ign},
           {"segments", segs},
           {"noise_sigma_dps", toJson(r.segmentation.noise_sigma)},
           {"rate_hz", 1.0 / g.value().dt_s},
           {"model", "true rate = scale * (reading - bias)"}};
    std::cout << dumpJson(j, 2) << '\n';
    if (r.rotations.empty()) return fail("scale", noRotation(r));
    return a.plot_dir.empty() ? kExitOk : plotScale(a.plot_dir, r);
  }
  std::printf("gyro scale factor by angle integration, known angle %s deg (true rate = K * "
              "(reading - bias)):\n",
              o.angle_sequence_deg.empty() ? fmt(o.angle_deg, "%.3f").c_str() : "sequence");
  std::printf("  segments:");
  for (const SignalSegment& sg : r.segmentation.segments) {
    std::printf(" %s %.2f-%.2f s;", sg.is_static ? "static" : "moving", t[sg.begin], t[sg.end - 1]);
  }
  std::printf("\n  bias of the static samples [deg/s]: %.6f %.6f %.6f\n", r.bias_dps(0),
              r.bias_dps(1), r.bias_dps(2));
  std::printf("  axis   t [s]            angle [deg]   integrated [deg]        K     +-      "
              "peak rate [deg/s]\n");
  for (const GyroRotation& q : r.rotations) {
    std::printf("  %s    %6.2f-%6.2f   %11.3f   %11.3f +- %5.3f   %8.5f %.5f   %10.2f\n",
                kAxisName[q.axis], q.t_begin_s, q.t_end_s, q.angle_deg, q.integrated_deg,
                q.integrated_std_deg, q.scale, q.scale_std, q.peak_rate_dps);
  }
  for (const GyroRotation& q : r.ignored) {
    std::printf("  ignored: %s %.2f-%.2f s integrates to %.3f deg (below %.0f %% of the angle)\n",
                kAxisName[q.axis], q.t_begin_s, q.t_end_s, q.integrated_deg,
                100.0 * o.min_fraction);
  }
  std::printf("  K per axis: %s %s %s\n", fmt(r.scale[0], "%.5f").c_str(),
              fmt(r.scale[1], "%.5f").c_str(), fmt(r.scale[2], "%.5f").c_str());
  if (r.rotations.empty()) return fail("scale", noRotation(r));
  return a.plot_dir.empty() ? kExitOk : plotScale(a.plot_dir, r);
}

}  // namespace

Command addGyroCommand(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand(
      "gyro",
      "Gyroscope characterisation from logs: bias, drift, Allan deviation, scale factor "
      "(rates in deg/s, time in s)");
  cmd->require_subcommand(1);

  auto b = std::make_shared<BiasArgs>();
  CLI::App* cb = cmd->add_subcommand(
      "bias", "Bias per axis [deg/s] of a stationary log after a warm-up, with its standard error");
  addCommon(*cb, b->c);
  cb->add_option("--skip", b->o.skip_s, "Warm-up skipped at the start [s]")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();
  cb->add_option("--window", b->o.window_s,
                 "Averaging time after the skip [s]; 0 = the rest of the log")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();

  auto d = std::make_shared<DriftArgs>();
  CLI::App* cd = cmd->add_subcommand(
      "drift",
      "Bias over time of a long stationary log (moving mean [deg/s]) and the integrated angle "
      "after subtracting a bias, as drift [deg/h] per axis: the mean of a separate capture "
      "(--bias-file, the lab's Part 5), a given --bias, or else the first --reference s of the log");
  addCommon(*cd, d->c);
  cd->add_option("--skip", d->o.skip_s, "Warm-up skipped at the start [s]")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();
  cd->add_option("--window", d->o.window_s, "Moving-mean window [s]")
      ->check(finiteRange(1e-9, 1e9))
      ->capture_default_str();
  cd->add_option("--step", d->o.step_s, "Spacing of the moving-mean points [s]; 0 = the window")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();
  CLI::Option* ref = cd->add_option("--reference", d->o.reference_s,
                                     "Without --bias-file or --bias: the bias subtracted is the mean of the "
                                     "first REFERENCE seconds of the log [s]")
      ->check(finiteRange(1e-9, 1e9))
      ->capture_default_str();
  CLI::Option* bf = cd->add_option("--bias-file", d->bias_file,
                                   "A separate stationary capture (e.g. the lab's 10 s before the hour) whose "
                                   "mean is the bias subtracted (same reader options; its own time column or "
                                   "--rate)")
      ->check(CLI::ExistingFile);
  cd->add_option("--bias-skip", d->bias_skip_s, "Warm-up skipped in the --bias-file [s]")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str()
      ->needs(bf);
  CLI::Option* bv = cd->add_option("--bias", d->bias_dps, "The bias subtracted, x,y,z [deg/s] (e.g. from 'imucal gyro bias')")
      ->delimiter(',')
      ->expected(3)
      ->check(finiteRange(-1e6, 1e6))
      ->excludes(bf);
  ref->excludes(bf)->excludes(bv);

  auto al = std::make_shared<AllanArgs>();
  CLI::App* ca = cmd->add_subcommand(
      "allan",
      "Overlapping Allan deviation [deg/s] at log-spaced cluster times [s] with confidence "
      "intervals; angle random walk [deg/sqrt(h)], bias instability [deg/h], rate random walk "
      "[deg/h/sqrt(h)]. An axis whose successive samples are equal more than half of the time "
      "(stuck, or noise below one step of its resolution) is said and left out; exit 1 when "
      "every axis is");
  addCommon(*ca, al->c);
  ca->add_option("--skip", al->skip_s, "Warm-up skipped at the start [s]")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();
  ca->add_option("--per-decade", al->o.points_per_decade, "Cluster times per decade of tau")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  ca->add_option("--confidence", al->o.confidence,
                 "Two-sided confidence of the intervals (0.6827 = 1 sigma)")
      ->check(finiteRange(0.01, 0.999))
      ->capture_default_str();

  auto sc = std::make_shared<ScaleArgs>();
  CLI::App* cs = cmd->add_subcommand(
      "scale",
      "Scale factor K (true rate = K * (reading - bias)) by integrating rotations through a "
      "known angle [deg] between static periods, per axis and per rotation, against the peak "
      "rate [deg/s]");
  addCommon(*cs, sc->c);
  cs->add_option("--angle", sc->angles_deg,
                 "Known angle of each rotation [deg]; a comma-separated list gives the angle of "
                 "each rotation in order (e.g. 90,180,90 for 0 -> +90 -> -90 -> 0)")
      ->delimiter(',')
      ->check(finiteRange(1e-6, 1e6))
      ->capture_default_str();
  cs->add_option("--bias-file", sc->bias_file,
                 "Stationary log whose mean is the bias where a rotation has no static period "
                 "before or after it (same reader options and rate)")
      ->check(CLI::ExistingFile);
  cs->add_option("--bias-skip", sc->bias_skip_s, "Warm-up skipped in the --bias-file [s]")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();
  cs->add_option("--static-window", sc->o.segments.window_s,
                 "Window of the static/moving detector [s]")
      ->check(finiteRange(1e-6, 1e6))
      ->capture_default_str();
  cs->add_option("--min-static", sc->o.segments.min_static_s,
                 "Shortest static period [s]; shorter pauses count as motion")
      ->check(finiteRange(0.0, 1e6))
      ->capture_default_str();
  cs->add_option("--plot", sc->plot_dir,
                 "Also draw K of each rotation against its peak rate [deg/s] into this folder "
                 "(gyro_scale_speed.png, .svg, .csv, .gp; needs gnuplot; 'imucal report --angle' draws it too)");
  cs->add_option("--min-fraction", sc->o.min_fraction,
                 "A rotation integrates to at least this fraction of the angle; smaller motions "
                 "are reported as ignored")
      ->check(finiteRange(0.01, 1.0))
      ->capture_default_str();

  CLI::App* subs[4] = {cb, cd, ca, cs};
  return {cmd, [b, d, al, sc, subs]() -> int {
            if (subs[0]->parsed()) return runBias(*b);
            if (subs[1]->parsed()) return runDrift(*d);
            if (subs[2]->parsed()) return runAllan(*al);
            if (subs[3]->parsed()) return runScale(*sc);
            return kExitUsage;
          }};
}

// --- imucal simulate --case stationary|rotation --------------------------------------------

int simulateGyroCase(const std::string& scenario, const sim::GyroCaseOptions& o,
                     const std::string& out, const std::string& truth) {
  auto c = scenario == "rotation" ? sim::simulateGyroRotation(o) : sim::simulateGyroStationary(o);
  if (!c) {
    std::cerr << "imucal simulate: " << c.error() << '\n';
    return kExitFailed;
  }
  const auto channels = static_cast<std::uint8_t>(static_cast<std::uint8_t>(Channel::time) |
                                                  static_cast<std::uint8_t>(Channel::gyro) |
                                                  static_cast<std::uint8_t>(Channel::temp));
  std::ostringstream csv;
  auto w = hw::writeSampleCsv(csv, c.value().samples, channels, hw::Units::engineering);
  if (!w) {
    std::cerr << "imucal simulate: " << w.error().describe() << '\n';
    return kExitFailed;
  }
  std::vector<FileText> files{{out, csv.str()}};
  std::ostringstream cmd;
  cmd << "imucal simulate --case " << scenario << " --seed " << o.seed << " --rate " << o.rate_hz
      << (scenario == "rotation" ? " --angle " : " --duration ")
      << (scenario == "rotation" ? o.angle_deg : o.duration_s);
  files.push_back(csvMetaFile(out, cmd.str(), sampleCsvColumns(channels, false),
                              "reading = rate/K + bias + noise"));
  if (!truth.empty()) {
    const sim::GyroCase& g = c.value();
    Vec3 mean = Vec3::Zero();
    for (const Vec3& b : g.bias_dps) mean += b;
    mean /= static_cast<double>(g.bias_dps.size());
    Json rots = Json::array();
    for (const sim::SimulatedRotation& q : g.rotations) {
      rots.push_back({{"axis", kAxisName[q.axis]},
                      {"angle_deg", q.angle_deg},
                      {"peak_rate_dps", q.peak_rate_dps},
                      {"t_begin_s", q.t_begin_s},
                      {"t_end_s", q.t_end_s}});
    }
    const double t_end = static_cast<double>(g.bias_dps.size()) * g.dt_s;
    Json j{{"format", "imucal.truth/1"},
           {"gyro",
            {{"case", scenario},
             {"rate_hz", o.rate_hz},
             {"samples", g.samples.size()},
             {"duration_s", t_end},
             {"model", "reading = rate/scale + bias(t) + temp_coeff*(T - T0) + white noise"},
             {"scale", toJson(o.scale)},
             {"bias0_dps", toJson(o.bias0_dps)},
             {"bias_mean_dps", toJson(mean)},
             {"bias_end_dps", toJson(g.bias_dps.back())},
             {"arw_deg_per_sqrt_h", toJson(o.arw_deg_per_sqrt_h)},
             {"white_sigma_dps", toJson(Vec3(o.arw_deg_per_sqrt_h / kSqrtSecondsPerHour * std::sqrt(o.rate_hz)))},
             {"rrw_deg_per_h_per_sqrt_h", toJson(o.rrw_deg_per_h_per_sqrt_h)},
             {"temp0_c", o.temp0_c},
             {"temp_ramp_c_per_h", o.temp_ramp_c_per_h},
             {"temp_coeff_dps_per_c", toJson(o.temp_coeff_dps_per_c)},
             {"rotations", rots}}}};
    files.push_back({truth, dumpJson(j, 2) + "\n"});
  }
  if (auto ok = writeFilesAtomically(files); !ok) {
    std::cerr << "imucal simulate: " << ok.error() << '\n';
    return kExitFailed;
  }
  std::cerr << "wrote " << counted(c.value().samples.size(), "sample") << " to " << out << '\n';
  return kExitOk;
}

}  // namespace imucal::app
