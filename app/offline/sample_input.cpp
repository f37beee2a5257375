#include "sample_input.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "progress.hpp"
#include "wording.hpp"

namespace imucal::app {

std::string shortNumber(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

Result<hw::CsvOptions, std::string> csvOptions(const InputOptions& opt) {
  hw::CsvOptions csv;
  if (!opt.device.empty()) {
    auto preset = hw::devicePreset(opt.device);
    if (!preset) return Unexpected{"unknown device '" + opt.device + "'"};
    csv.scale = *preset;
  }
  const bool raw_units = opt.units == "raw" || (opt.units.empty() && !opt.device.empty());
  csv.scale.units = raw_units ? hw::Units::raw : hw::Units::engineering;
  const bool raw = csv.scale.units == hw::Units::raw;
  // Raw counts of a device preset saturate at the preset's ranges (a BNO055 gyro at 2000 deg/s);
  // otherwise the defaults of InputOptions apply.
  if (!raw || opt.device.empty()) {
    csv.scale.accel_range_g = raw ? 2 : 16;
    csv.scale.gyro_range_dps = raw ? 250 : 2000;
  }
  if (opt.accel_range_g) csv.scale.accel_range_g = *opt.accel_range_g;
  if (opt.gyro_range_dps) csv.scale.gyro_range_dps = *opt.gyro_range_dps;
  csv.scale.mag_bits = opt.mag_bits;
  if (opt.accel_lsb_per_g) csv.scale.accel_lsb_per_g = opt.accel_lsb_per_g;
  if (opt.gyro_lsb_per_dps) csv.scale.gyro_lsb_per_dps = opt.gyro_lsb_per_dps;
  if (opt.mag_lsb_per_uT) csv.scale.mag_lsb_per_uT = opt.mag_lsb_per_uT;
  if (auto why = csv.scale.validate()) return Unexpected{*why};
  if (!opt.columns.empty()) csv.columns = hw::splitColumnList(opt.columns);
  csv.skip_bad = opt.skip_bad;
  csv.keep_zero_rows = opt.keep_zero_rows;
  return csv;
}

namespace {

/// hw::readSampleCsv with a progress bar on a terminal (an hour-long log takes a while).
Result<hw::SampleLog, hw::CsvError> readSamplesWithProgress(const std::string& path,
                                                             const hw::CsvOptions& options) {
  Progress progress("reading " + path, 0);
  auto log = hw::readSampleCsv(path, options, [&progress](std::size_t line, std::size_t total) {
    progress.update(line, total);
  });
  progress.finish();
  return log;
}

}  // namespace

Result<hw::SampleLog, std::string> loadSamples(const std::string& path, const InputOptions& opt) {
  auto csv = csvOptions(opt);
  if (!csv) return Unexpected{csv.error()};
  return loadSamples(path, csv.value());
}

Result<hw::SampleLog, std::string> loadSamples(const std::string& path, const hw::CsvOptions& csv) {
  auto log = readSamplesWithProgress(path, csv);
  if (!log) {
    std::string msg = log.error().describe();
    if (log.error().code == hw::CsvError::Code::malformed_line) {
      msg += " (use --skip-bad to skip and count malformed lines)";
    }
    return Unexpected{msg};
  }
  std::cerr << path << ": " << counted(log.value().samples.size(), "sample") << "; "
            << log.value().drops.summary() << '\n';
  for (const std::string& hint : unitHints(log.value())) std::cerr << path << ": warning: " << hint << '\n';
  if (log.value().samples.empty()) return Unexpected{path + ": no samples to work with"};
  return std::move(log).value();
}

namespace {
/// The median length of a channel's vectors, if the log has at least 10 of them.
std::optional<double> medianNorm(const hw::SampleLog& log, Sensor s) {
  std::vector<double> n;
  for (const Sample& x : log.samples) {
    if (x.has(channelOf(s))) n.push_back(x.vec(s).norm());
  }
  if (n.size() < 10) return std::nullopt;
  auto mid = n.begin() + static_cast<std::ptrdiff_t>(n.size() / 2);
  std::nth_element(n.begin(), mid, n.end());
  return *mid;
}
}  // namespace

std::vector<std::string> unitHints(const hw::SampleLog& log) {
  std::vector<std::string> hints;
  if (log.samples.empty() && log.drops.saturated > 0) {
    hints.push_back("every sample is at or beyond its full-scale range: raw counts need --units raw "
                    "(and --device or the --*-lsb-* options), a wider range --accel-range/--gyro-range");
  }
  // The lengths a tumble or a static capture has near the Earth's surface: about 1 g, and a
  // field of 25..65 uT (with room for a hard iron).
  if (auto a = medianNorm(log, Sensor::accel); a && (*a < 0.5 || *a > 2.0)) {
    hints.push_back("the accelerometer's median |a| is " + shortNumber(*a) +
                    " g, far from 1 g: m/s^2 would read 9.8 (divide by 9.80665), raw counts need "
                    "--units raw (and --device)");
  }
  // IMU logs run at about 1 Hz .. 10 kHz: outside that, the time column is likely in another
  // unit than its name says (seconds in a t_ms column reads as 1000 x the rate).
  std::vector<std::int64_t> steps;
  for (std::size_t k = 1; k < log.samples.size(); ++k) {
    if (log.samples[k].has(Channel::time) && log.samples[k - 1].has(Channel::time)) {
      steps.push_back(log.samples[k].t_ns - log.samples[k - 1].t_ns);
    }
  }
  if (steps.size() >= 10) {
    auto mid = steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2);
    std::nth_element(steps.begin(), mid, steps.end());
    const double hz = *mid > 0 ? 1e9 / static_cast<double>(*mid) : 0.0;
    if (hz > 0.0 && (hz < 1.0 || hz > 10000.0)) {
      hints.push_back("the median time step gives " + shortNumber(hz) +
                      " Hz: is the time column in the unit its name says (t in s, t_ms in ms)?");
    }
  }
  if (auto m = medianNorm(log, Sensor::mag); m && (*m < 10.0 || *m > 200.0)) {
    hints.push_back("the magnetometer's median |m| is " + shortNumber(*m) +
                    " uT, where the Earth's field is 25..65 uT: gauss would read ~0.5 (x100), nT "
                    "~50000 (/1000), raw counts need --units raw (and --device)" +
                    (*m > 200.0 ? std::string("; a hard iron this large is possible, but rare") : std::string()));
  }
  return hints;
}

}  // namespace imucal::app
