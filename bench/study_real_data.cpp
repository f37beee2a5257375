// The online ellipsoids on the real recordings (issue 18, items 1 and 2): every real tumble of
// ../shared/data/real (accel and mag) is split into its first half (train) and its second half
// (validate). The training half is replayed through the online estimators (runOnline, the
// estimators of `calibrate --method online` and of the service) and the batch MLE is fitted on
// the same half; both calibrations are then applied to the second half. Printed per file and
// sensor, as a markdown table (docs/real-data.md):
//
//   samples      samples per half (train / validate)
//   raw          std of |m| of the validation half [sensor unit]
//   mle          std of |A·(m − b)| of the validation half with the MLE of the training half
//                [radius unit: g, or 1 = the local field]; "-" when the MLE fails
//   online       the online outcome (accepted, or refused) and, when accepted, its held-out std
//   ratio        online std / mle std (acceptance: ≤ 1.05 where the MLE validates better than raw,
//                i.e. where the MLE's relative std, std/mean, is below the raw one)
//   reason       the estimator's reason, its coverage, samples, σ̂, restarts and gate rejections
//
// Raw and corrected stds are in different units, so "better than raw" compares the relative
// std (std/mean) of the norms.
//
// --full FILE (with --device, --columns as `imucal calibrate` takes them) replays a whole log
// instead and prints every restart (time, cause, reason) and, per sensor, the fraction of the
// log after --settle-s seconds during which the estimator's state is calibrated, and the fraction
// during which a calibration accepted earlier is available (the latest accepted one stays in use
// across a restart until a new one passes). Then, whether the first 45, 60, 75 and 90 s determine
// each sensor: the batch MLE of those seconds (bias std, coverage, the "determinate" rule of the
// halves) and the online state at that time, both biases against a reference, the MLE of the log
// up to the sensor's first restart (the error the bias std claims to bound).
//
// Exit codes: 0 every acceptance met; 1 a file where the MLE validates but online misses (refused
// or ratio above 1.05); 2 bad arguments or the data folder missing.
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/online_pipeline.hpp>
#include <imucal/estimator/statistics.hpp>
#include <imucal/hardware/sample_file.hpp>
#include <imucal/hardware/units.hpp>

#include <CLI/CLI.hpp>

#include "jayala_reader.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace {

using namespace imucal;
namespace fs = std::filesystem;

struct Recording {
  std::string name;                  ///< path under the data folder (or the folder of jayala's files)
  std::string device;                ///< raw-count preset, or empty (engineering units)
  std::vector<std::string> columns;  ///< empty: the file has a header
  bool skip_bad = false;
  bool jayala = false;               ///< six one-column files, joined row by row
};

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

/// Every real tumble of the data folder, with the options scripts/real-data gives them.
std::vector<Recording> recordings() {
  const auto c = split;
  return {
      {"mpu9250-xzhou-2020/part8_tumble_mag_2min.csv", "mpu9250", c("mx,my,mz"), true, false},
      {"mpu9250-xzhou-2020/part8_tumble_accel_3min.csv", "mpu9250", c("ax,ay,az"), false, false},
      {"mpu9250-jayala-2020/", "mpu9250", {}, false, true},
      {"icm20948-jsantiago-2021/Lab3_part8_tumble1.csv", "icm20948", c("ax,ay,az,_,mx,my,mz"), false, false},
      {"ext-ckexplorer-2023/acc_log.csv", "", {}, false, false},
      {"ext-ckexplorer-2023/acc_mag_log.csv", "", {}, false, false},
      {"bno055-jsickafoose-2022/AccelUncal.csv", "bno055", c("ax,ay,az"), false, false},
      {"bno055-jsickafoose-2022/MagUncal.csv", "bno055", c("mx,my,mz"), false, false},
      {"bno055-hhuan-2025/AccelMagTumbleNoCal.csv", "bno055", {}, true, false},
      {"bno055-hhuan-2025/acc_raw.csv", "bno055", c("ax,ay,az"), false, false},
      {"bno055-hhuan-2025/mag_raw.csv", "bno055", c("mx,my,mz"), false, false},
      {"bno055-jrevino-2022/AccelTumbleData.csv", "bno055", c("ax,ay,az"), false, false},
      {"bno055-jrevino-2022/MagTumbleData.csv", "bno055", c("mx,my,mz"), false, false},
  };
}

std::optional<std::vector<Sample>> readRecording(const fs::path& root, const Recording& r, std::string& error) {
  if (r.jayala) return test::readJayala(root / r.name, error);
  hw::CsvOptions o;
  o.columns = r.columns;
  o.skip_bad = r.skip_bad;
  if (!r.device.empty()) o.scale = *hw::devicePreset(r.device);
  auto log = hw::readSampleCsv(root / r.name, o);
  if (!log) {
    error = log.error().message;
    return std::nullopt;
  }
  return std::move(log.value().samples);
}

struct Outcome {
  std::size_t n_train = 0;
  std::size_t n_valid = 0;
  NormStats raw;
  std::optional<NormStats> mle;
  std::string mle_error;
  double mle_bias_std = 0;  ///< the MLE's largest bias std over its radius [1]
  double mle_coverage = 0;  ///< fraction of the 54 direction cells the MLE-corrected training half fills [1]
  bool accepted = false;
  std::optional<NormStats> online;
  std::string reason;
};

std::string fmt(double v, int digits = 4) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

/// The fraction of the 54 cells of a cube map (6 faces × 3×3, as OnlineEllipsoid's coverage)
/// that hold at least 3 of the corrected directions A·(m − b) [1].
double coverage(std::span<const Vec3> m, const EllipsoidCalibration& cal) {
  std::array<int, 54> cells{};
  for (const Vec3& x : m) {
    const Vec3 u = cal.correct(x);
    int axis = 0;
    u.cwiseAbs().maxCoeff(&axis);
    const double a = std::abs(u(axis));
    if (!(a > 0.0)) continue;
    const auto bin = [a](double v) { return std::min(2, std::max(0, static_cast<int>((v / a + 1.0) * 1.5))); };
    const int face = 2 * axis + (u(axis) < 0 ? 1 : 0);
    ++cells[static_cast<std::size_t>(face * 9 + bin(u((axis + 1) % 3)) * 3 + bin(u((axis + 2) % 3)))];
  }
  int seen = 0;
  for (int c : cells) seen += c >= 3 ? 1 : 0;
  return seen / 54.0;
}

/// The estimator's figures behind its outcome.
std::string describe(const OnlineEllipsoid& e) {
  const OnlineEstimate& est = e.estimate();
  const OnlineCounters& c = e.counters();
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "coverage %.2f, %.0f samples, σ̂ %.3g, restarts %llu, gated %llu, still %llu, failed solves %llu",
                est.coverage, est.samples, est.noise_sigma, static_cast<unsigned long long>(c.restarts),
                static_cast<unsigned long long>(c.rejected_gate), static_cast<unsigned long long>(c.rejected_still),
                static_cast<unsigned long long>(c.failed_solves));
  return buf;
}

Outcome evaluate(std::span<const Sample> train, std::span<const Sample> valid, Sensor s,
                 const std::optional<OnlineEllipsoid>& est, bool verbose) {
  Outcome o;
  std::vector<Vec3> m;
  std::vector<Vec3> mv;
  for (const Sample& x : train) {
    if (x.has(channelOf(s))) m.push_back(x.vec(s));
  }
  for (const Sample& x : valid) {
    if (x.has(channelOf(s))) mv.push_back(x.vec(s));
  }
  o.n_train = m.size();
  o.n_valid = mv.size();
  o.raw = normStats(mv);
  auto mle = fitEllipsoid(m, EllipsoidMethod::mle);
  if (mle) {
    o.mle = normStats(mv, mle.value().cal);
    o.mle_bias_std = mle.value().bias_std.maxCoeff() / mle.value().cal.sensorRadius();
    o.mle_coverage = coverage(m, mle.value().cal);
  } else {
    o.mle_error = mle.error().message;
  }
  if (est) {
    const OnlineEstimate& e = est->estimate();
    o.accepted = e.state == OnlineState::calibrated;
    if (o.accepted) o.online = normStats(mv, e.cal);
    o.reason = (o.accepted ? std::string("accepted") : std::string(name(e.state)) + ": " + e.reason) + " (" +
               describe(*est) + ")";
    if (verbose && est->fit()) {
      // The residual the estimate leaves on its own training data against its σ̂ [sensor unit].
      const double rms = residualRms(m, e.cal) / e.cal.radius * e.cal.sensorRadius();
      o.reason += "; training residual RMS " + fmt(rms, 4) + " = " + fmt(rms / e.noise_sigma, 2) + " σ̂";
    }
    if (verbose && est->lastRestart()) {
      o.reason += "; last restart at " + fmt(static_cast<double>(est->lastRestart()->t_ns) * 1e-9, 1) + " s (" +
                  name(est->lastRestart()->cause) + "): " + est->lastRestart()->reason;
    }
  } else {
    o.reason = "no estimator";
  }
  return o;
}

/// The MLE validates better than raw: its relative held-out std is below the raw one.
bool mleValidates(const Outcome& o) {
  return o.mle && o.mle->std / o.mle->mean < o.raw.std / o.raw.mean;
}
/// The MLE is determinate: its bias std is below the online gate's 0.02·radius and its corrected
/// training directions fill at least half the direction cells (the online gate's coverage).
bool mleDeterminate(const Outcome& o) { return o.mle && o.mle_bias_std < 0.02 && o.mle_coverage >= 0.5; }

int studyHalves(const fs::path& root, bool verbose) {
  std::cout << "| file | sensor | samples (train / valid) | raw held-out std | MLE held-out std | online | "
               "ratio online/MLE | reason |\n"
            << "|---|---|---|---|---|---|---|---|\n";
  int missed = 0;
  for (const Recording& r : recordings()) {
    std::string error;
    auto samples = readRecording(root, r, error);
    if (!samples) {
      std::cout << "| " << r.name << " | - | - | - | - | - | - | read failed: " << error << " |\n";
      continue;
    }
    const std::size_t half = samples->size() / 2;
    const std::span<const Sample> all(*samples);
    const auto train = all.first(half);
    const auto valid = all.subspan(half);
    OnlineSettings os;
    const OnlineRun run = runOnline(train, os);
    for (Sensor s : {Sensor::accel, Sensor::mag}) {
      bool any = false;
      for (const Sample& x : train) any = any || x.has(channelOf(s));
      if (!any) continue;
      const Outcome o = evaluate(train, valid, s, s == Sensor::accel ? run.accel : run.mag, verbose);
      const bool required = mleValidates(o) && mleDeterminate(o);
      const double ratio = o.online && o.mle ? o.online->std / o.mle->std : NAN;
      const bool ok = !required || (o.accepted && ratio <= 1.05);
      if (!ok) ++missed;
      std::cout << "| " << r.name << " | " << name(s) << " | " << o.n_train << " / " << o.n_valid << " | "
                << fmt(o.raw.std) << " " << unit(s) << " | "
                << (o.mle ? fmt(o.mle->std) + (!mleDeterminate(o) ? " (coverage " + fmt(o.mle_coverage, 2) + ", bias std " + fmt(o.mle_bias_std, 4) + " R: not determinate)" : !mleValidates(o) ? " (not better than raw)" : "") : "failed: " + o.mle_error)
                << " | " << (o.accepted ? "accepted, " + fmt(o.online->std) : std::string("refused")) << " | "
                << (std::isfinite(ratio) ? fmt(ratio, 3) : std::string("-")) << (ok ? "" : " **missed**") << " | "
                << o.reason << " |\n";
    }
  }
  std::cout << "\n" << (missed == 0 ? "every acceptance met" : std::to_string(missed) + " acceptance(s) missed")
            << "\n";
  return missed == 0 ? 0 : 1;
}

int studyFull(const fs::path& file, const Recording& r, double settle_s) {
  std::string error;
  auto samples = readRecording(file.parent_path(), Recording{file.filename().string(), r.device, r.columns,
                                                             r.skip_bad, false},
                               error);
  if (!samples) {
    std::cerr << "study_real_data: " << error << "\n";
    return 2;
  }
  struct Track {
    std::uint64_t restarts = 0;
    double t_calibrated = 0;  ///< time after settle_s in state calibrated [s]
    double t_available = 0;   ///< time after settle_s with an accepted calibration available [s]
    bool ever = false;
  };
  std::array<Track, 3> track{};
  // At each checkpoint: the online estimator's state and reason, per sensor.
  const std::array<double, 4> checkpoints{45.0, 60.0, 75.0, 90.0};
  struct AtCheckpoint {
    std::string text;  ///< state, reason, figures
    Vec3 b = Vec3::Zero();
    bool have = false;  ///< an estimate exists
  };
  std::array<std::array<AtCheckpoint, 4>, 3> at_checkpoint{};
  std::size_t next_checkpoint = 0;
  std::vector<std::pair<Sensor, double>> restarts;  ///< sensor and time [s]
  double t_total = 0;
  double t_prev = -1;
  const double t0 = samples->empty() ? 0.0 : static_cast<double>(samples->front().t_ns) * 1e-9;
  OnlineSettings os;
  const OnlineObserver obs = [&](std::size_t, const Sample& s, const OnlineRun& run) {
    const double t = static_cast<double>(s.t_ns) * 1e-9 - t0;
    const double dt = t_prev >= 0 ? t - t_prev : 0.0;
    t_prev = t;
    if (t > settle_s) t_total += dt;
    if (next_checkpoint < checkpoints.size() && t >= checkpoints[next_checkpoint]) {
      for (Sensor k : {Sensor::accel, Sensor::mag}) {
        const auto& est = k == Sensor::accel ? run.accel : run.mag;
        if (!est) continue;
        const OnlineEstimate& e = est->estimate();
        char buf[160];
        std::snprintf(buf, sizeof buf, " [bias std %.4g, %.4g, %.4g %s = %.4f R]", e.bias_std(0), e.bias_std(1),
                      e.bias_std(2), unit(k), e.cal.sensorRadius() > 0.0 ? e.bias_std.maxCoeff() / e.cal.sensorRadius() : 0.0);
        at_checkpoint[static_cast<std::size_t>(k)][next_checkpoint] = {
            std::string(name(e.state)) + ": " + e.reason + " (" + describe(*est) + ")" + buf, e.cal.b,
            e.state != OnlineState::collecting};
      }
      ++next_checkpoint;
    }
    for (Sensor k : {Sensor::accel, Sensor::mag}) {
      const auto& est = k == Sensor::accel ? run.accel : run.mag;
      if (!est) continue;
      Track& tr = track[static_cast<std::size_t>(k)];
      if (est->counters().restarts != tr.restarts) {
        tr.restarts = est->counters().restarts;
        const RestartEvent& ev = *est->lastRestart();
        std::printf("%s restart %llu at %.2f s (%s): %s\n", name(k), static_cast<unsigned long long>(tr.restarts),
                    static_cast<double>(ev.t_ns) * 1e-9 - t0, name(ev.cause), ev.reason.c_str());
        restarts.push_back({k, static_cast<double>(ev.t_ns) * 1e-9 - t0});
      }
      const bool cal = est->estimate().state == OnlineState::calibrated;
      tr.ever = tr.ever || cal;
      if (t > settle_s) {
        if (cal) tr.t_calibrated += dt;
        if (tr.ever) tr.t_available += dt;
      }
    }
  };
  const OnlineRun run = runOnline(*samples, os, obs);
  std::printf("%zu samples, %.1f s; after %.0f s:\n", samples->size(), t_prev, settle_s);
  for (Sensor k : {Sensor::accel, Sensor::mag}) {
    const auto& est = k == Sensor::accel ? run.accel : run.mag;
    if (!est) continue;
    const Track& tr = track[static_cast<std::size_t>(k)];
    std::printf("  %s: calibrated %.1f %% of the time, an accepted calibration available %.1f %%; final: %s (%s)\n",
                name(k), 100.0 * tr.t_calibrated / t_total, 100.0 * tr.t_available / t_total,
                name(est->estimate().state), describe(*est).c_str());
  }
  // Do the first seconds determine the calibration? The batch MLE on the first checkpoints[i]
  // seconds, judged by the rule of studyHalves (mleDeterminate), next to the online state then;
  // both biases against a reference, the MLE of the log before the sensor's first restart (all
  // of it without one): the error the bias std claims to bound.
  const auto firstSeconds = [&](Sensor k, double from_s, double to_s) {
    std::vector<Vec3> m;
    for (std::size_t i = 0; i < samples->size(); ++i) {
      const Sample& s = (*samples)[i];
      const double ts = s.has(Channel::time) ? static_cast<double>(s.t_ns) * 1e-9 - t0 : static_cast<double>(i) / os.rate_hz;
      if (ts > from_s && ts <= to_s && s.has(channelOf(k))) m.push_back(s.vec(k));
    }
    return m;
  };
  for (Sensor k : {Sensor::accel, Sensor::mag}) {
    if (!(k == Sensor::accel ? run.accel : run.mag)) continue;
    double ref_end = t_prev;
    for (const auto& [kr, t] : restarts) {
      if (kr == k) {
        ref_end = t;
        break;
      }
    }
    const auto ref = fitEllipsoid(firstSeconds(k, -1.0, ref_end), EllipsoidMethod::mle);
    if (!ref) {
      std::printf("  %s: no reference (MLE of the first %.1f s: %s)\n", name(k), ref_end, ref.error().message.c_str());
      continue;
    }
    const Vec3 b_ref = ref.value().cal.b;
    const double radius = ref.value().cal.sensorRadius();
    std::printf("  %s reference: MLE of the first %.1f s, b (%.4g, %.4g, %.4g) %s, std %.2g %s\n", name(k), ref_end,
                b_ref(0), b_ref(1), b_ref(2), unit(k), ref.value().bias_std.maxCoeff(), unit(k));
    for (std::size_t c = 0; c < checkpoints.size(); ++c) {
      const std::vector<Vec3> m = firstSeconds(k, -1.0, checkpoints[c]);
      auto f = fitEllipsoid(m, EllipsoidMethod::mle);
      if (!f) {
        std::printf("  %s, first %.0f s (%zu samples): MLE failed: %s\n", name(k), checkpoints[c], m.size(),
                    f.error().message.c_str());
      } else {
        const double bias_std = f.value().bias_std.maxCoeff() / f.value().cal.sensorRadius();
        const double cov = coverage(m, f.value().cal);
        const Vec3 err = f.value().cal.b - b_ref;
        std::printf("  %s, first %.0f s (%zu samples): MLE bias std %.4f R, coverage %.2f, σ %.3g %s: %s; "
                    "its bias error against the reference %.4f R (largest axis: %.1f of its std)\n",
                    name(k), checkpoints[c], m.size(), bias_std, cov, f.value().noise_sigma, unit(k),
                    bias_std < 0.02 && cov >= 0.5 ? "determinate" : "not determinate",
                    err.cwiseAbs().maxCoeff() / radius, err.cwiseQuotient(f.value().bias_std).cwiseAbs().maxCoeff());
      }
      const AtCheckpoint& a = at_checkpoint[static_cast<std::size_t>(k)][c];
      std::printf("    online then: %s", a.text.c_str());
      if (a.have) std::printf("; bias error against the reference %.4f R", (a.b - b_ref).cwiseAbs().maxCoeff() / radius);
      std::printf("\n");
    }
  }
  // Was the sensor changed at each restart? The batch MLE of the `window_s` before and after it:
  // a bias step well beyond both bias stds says yes.
  constexpr double window_s = 120.0;
  for (const auto& [k, t] : restarts) {
    std::vector<Vec3> before;
    std::vector<Vec3> after;
    for (std::size_t i = 0; i < samples->size(); ++i) {
      // As runOnline stamps them: a sample without a time stamp is at i / rate.
      const Sample& s = (*samples)[i];
      const double ts = s.has(Channel::time) ? static_cast<double>(s.t_ns) * 1e-9 - t0 : static_cast<double>(i) / os.rate_hz;
      if (!s.has(channelOf(k))) continue;
      if (ts > t - window_s && ts <= t) before.push_back(s.vec(k));
      if (ts > t && ts <= t + window_s) after.push_back(s.vec(k));
    }
    auto fb = fitEllipsoid(before, EllipsoidMethod::mle);
    auto fa = fitEllipsoid(after, EllipsoidMethod::mle);
    if (!fb || !fa) {
      std::printf("  %s at %.1f s: MLE of the %.0f s before/after: %s\n", name(k), t, window_s,
                  !fb ? fb.error().message.c_str() : fa.error().message.c_str());
      continue;
    }
    const Vec3 db = fa.value().cal.b - fb.value().cal.b;
    const Vec3 sd = (fa.value().bias_std.cwiseAbs2() + fb.value().bias_std.cwiseAbs2()).cwiseSqrt();
    std::printf("  %s at %.1f s: MLE bias over the %.0f s before (%zu samples) and after (%zu): change "
                "(%.3g, %.3g, %.3g) %s = (%.1f, %.1f, %.1f) std; held-out std of the before-fit on the after "
                "data %.4f against the after-fit's own %.4f\n",
                name(k), t, window_s, before.size(), after.size(), db(0), db(1), db(2), unit(k), db(0) / sd(0),
                db(1) / sd(1), db(2) / sd(2), normStats(after, fb.value().cal).std,
                normStats(after, fa.value().cal).std);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The online ellipsoids on the real recordings: held-out accuracy against the batch MLE"};
  std::string data = "../shared/data/real";
  std::string full;
  std::string device;
  std::string columns;
  double settle_s = 60.0;
  bool verbose = false;
  bool skip_bad = false;
  app.add_option("--data", data, "the folder of the real recordings")->capture_default_str();
  app.add_option("--full", full, "replay this whole log instead (restarts and calibrated time)");
  app.add_option("--device", device, "with --full: raw-count preset (mpu9250, icm20948, bno055)");
  app.add_option("--columns", columns, "with --full: the file's columns (comma-separated)");
  app.add_option("--settle-s", settle_s, "with --full: the time not counted at the start [s]")->capture_default_str();
  app.add_flag("--skip-bad", skip_bad, "with --full: skip malformed lines");
  app.add_flag("--verbose", verbose, "also print the last restart of each estimator");
  CLI11_PARSE(app, argc, argv);
  if (!full.empty()) {
    if (!device.empty() && !hw::devicePreset(device)) {
      std::cerr << "study_real_data: unknown device " << device << "\n";
      return 2;
    }
    return studyFull(full, Recording{"", device, columns.empty() ? std::vector<std::string>{} : split(columns), skip_bad, false},
                     settle_s);
  }
  if (!fs::is_directory(data)) {
    std::cerr << "study_real_data: " << data << " not found (--data)\n";
    return 2;
  }
  return studyHalves(data, verbose);
}
