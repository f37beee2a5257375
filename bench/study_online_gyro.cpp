// Monte-Carlo study of the gyro bias while moving (issue 18, item 4): how close does the online
// pipeline's gyro bias come to the bound, on every seed, with an honest covariance?
//
// For every seed the simulator (simulateTumble, Path::smooth) draws the lab's accel and mag truth
// (D, b; noise 5 % of |v_world|), a gyro bias U(−1, 1) deg/s, scale 1 + U(±3 %) and white noise
// 0.01 deg/s/√Hz (σ = 0.01·√50 = 0.0707 deg/s per sample at 50 Hz), and a 60 s smooth tumble at
// 50 Hz. The samples go through OnlinePipeline (accel and mag OnlineEllipsoid, the gyro filter,
// estimator/include/imucal/estimator/online_pipeline.hpp) with OnlineSettings' defaults (as
// `calibrate --method online` runs it: gyro_noise_dps 0.1 unless --gyro-noise-dps), and the final
// gyro bias is compared with the truth. Over the seeds:
//
//   estimate     seeds whose pipeline has a gyro filter at the end (and how many of them pass
//                the GyroGate that calibrate and the service accept with)
//   start        mean time of the gyro filter's first sample of information [s]
//   median/worst |b̂_i − b_i| per axis [deg/s]
//   NEES         Σ_k e_kᵀ·P_bb,k⁻¹·e_k over the seeds with an estimate, ~ χ²(3K) when honest;
//                its two-sided 95 % band (Wilson–Hilferty)
//
// The bound (docs/online_gyro.md, "The bound"): an ideal filter that knows the true accel and mag
// calibrations (A = D⁻¹, b: exact frames, so no misalignment states), the true gyro noise, and
// has every sample from the first. The bias is constant, so its filtered posterior at the last
// sample is the smoothed (all-data) posterior: √diag(P_bb) at the end is the Bayesian Cramér–Rao
// bound of the problem (the prior, 3 deg/s, is negligible), evaluated along each seed's path;
// its Monte-Carlo RMS error is reported beside it as a check of the linearisation. Ratio = the
// pipeline's RMS error per axis over the bound's RMS per axis.
//
// Exit codes: 0 the acceptance of issue 18 item 4 is met (an estimate on every seed, median per
// axis <= 0.03 deg/s, worst <= 0.1 deg/s, NEES in its band); 1 it is not; 2 bad arguments; 3 the
// simulator failed.
#include <imucal/estimator/online_pipeline.hpp>
#include <imucal/simulation/tumble.hpp>

#include <CLI/CLI.hpp>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace {

using imucal::Mat3;
using imucal::Vec3;
namespace sim = imucal::sim;

double chi2Quantile(double k, double z_p) {
  const double h = 2.0 / (9.0 * k);
  const double c = 1.0 - h + z_p * std::sqrt(h);
  return k * c * c * c;
}
constexpr double kZ975 = 1.959963984540054;

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// One estimator's results over the seeds.
struct Tally {
  std::vector<double> err[3];  // |error| per axis [deg/s]
  double sq[3] = {0, 0, 0};    // Σ error² per axis
  double var[3] = {0, 0, 0};   // Σ reported variance per axis
  double nees = 0.0;
  double std_max = 0.0;        // largest reported std of any axis [deg/s]
  int n = 0;
  int accepted = 0;
  double start_sum_s = 0.0;
  void add(const Vec3& e, const Mat3& P) {
    for (int i = 0; i < 3; ++i) {
      err[i].push_back(std::abs(e[i]));
      sq[i] += e[i] * e[i];
      var[i] += P(i, i);
      std_max = std::max(std_max, std::sqrt(P(i, i)));
    }
    nees += e.dot(P.llt().solve(e));
    ++n;
  }
  [[nodiscard]] double rms(int i) const { return std::sqrt(sq[i] / std::max(1, n)); }
  [[nodiscard]] double repStd(int i) const { return std::sqrt(var[i] / std::max(1, n)); }
  [[nodiscard]] double worst(int i) const {
    return err[i].empty() ? NAN : *std::max_element(err[i].begin(), err[i].end());
  }
};

void print(const char* what, const Tally& t, int seeds) {
  std::printf("%-34s estimate %2d/%d", what, t.n, seeds);
  if (t.n == 0) {
    std::printf("\n");
    return;
  }
  const double dof = 3.0 * t.n;
  std::printf("  median |err| %.4f %.4f %.4f  worst %.4f %.4f %.4f  RMS %.4f %.4f %.4f  "
              "rep.std %.4f %.4f %.4f (max %.4f)  NEES %.1f (%.0f dof, 95%% %.1f..%.1f)\n",
              median(t.err[0]), median(t.err[1]), median(t.err[2]), t.worst(0), t.worst(1),
              t.worst(2), t.rms(0), t.rms(1), t.rms(2), t.repStd(0), t.repStd(1), t.repStd(2), t.std_max,
              t.nees, dof, chi2Quantile(dof, -kZ975), chi2Quantile(dof, kZ975));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Gyro bias while moving: the online pipeline on 60 s smooth tumbles against the bound"};
  int seeds = 60;
  std::uint64_t first_seed = 1;
  double seconds = 60.0;
  double gyro_noise_dps = imucal::OnlineSettings{}.gyro_noise_dps;
  bool verbose = false;
  double replay_s = imucal::OnlineSettings{}.gyro_replay_s;
  bool field_units = false;
  bool hemisphere = false;
  bool diagnose = false;
  app.add_option("--seeds", seeds, "number of seeds")->check(CLI::PositiveNumber);
  app.add_option("--first-seed", first_seed, "first seed (seeds first-seed .. first-seed + N − 1)");
  app.add_option("--seconds", seconds, "tumble length at 50 Hz [s]")->check(CLI::Range(5.0, 3600.0));
  app.add_option("--gyro-noise-dps", gyro_noise_dps,
                 "OnlineSettings::gyro_noise_dps handed to the pipeline [deg/s per sample]")
      ->check(CLI::PositiveNumber);
  app.add_option("--replay-s", replay_s,
                 "OnlineSettings::gyro_replay_s: samples held for the gyro filter's start (0: none, "
                 "the pipeline before issue 18) [s]")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--verbose", verbose, "one line per seed");
  app.add_flag("--field-units", field_units,
               "mag radius 1 (field units), as calibrate runs without --field");
  app.add_flag("--hemisphere", hemisphere, "tumbles that never turn upside down");
  app.add_flag("--diagnose", diagnose,
               "also: the ideal filter started where the pipeline's started (the cost of the late "
               "start), and a filter given the pipeline's final calibrations and covariances from "
               "the first sample (the cost of the calibration errors)");
  CLI11_PARSE(app, argc, argv);

  constexpr double kRateHz = 50.0;
  const double true_noise_dps = 0.01 * std::sqrt(kRateHz);  // 0.01 deg/s/√Hz
  const auto t0 = std::chrono::steady_clock::now();
  Tally pipe_t, ideal_t, late_t, final_t, known_scale_t;
  double start_update_us_max = 0.0;  // the longest update() that started the gyro filter [µs]
  for (int k = 0; k < seeds; ++k) {
    const std::uint64_t seed = first_seed + static_cast<std::uint64_t>(k);
    sim::TumbleOptions o;
    o.samples = static_cast<std::size_t>(std::lround(seconds * kRateHz));
    o.seed = seed;
    o.path = sim::Path::smooth;
    o.coverage = hemisphere ? sim::Coverage::hemisphere : sim::Coverage::full;
    o.rate_hz = kRateHz;
    o.noise_fraction = 0.05;
    o.gyro_bias_max_dps = 1.0;
    o.gyro_scale_error_max = 0.03;
    o.gyro_noise_dps = true_noise_dps;
    auto data = sim::simulateTumble(o);
    if (!data) {
      std::fprintf(stderr, "study_online_gyro: seed %llu: simulator: %s\n",
                   static_cast<unsigned long long>(seed), data.error().c_str());
      return 3;
    }
    const sim::TumbleData& d = data.value();
    const Vec3 bias = d.gyro->bias_dps;

    // The pipeline, as calibrate --method online runs it.
    imucal::OnlineSettings settings;
    settings.accel_radius = d.accel.radius();
    settings.mag_radius = field_units ? 1.0 : d.mag.radius();
    settings.rate_hz = kRateHz;
    settings.gyro_noise_dps = gyro_noise_dps;
    settings.gyro_replay_s = replay_s;
    const auto channels = static_cast<std::uint8_t>(
        static_cast<std::uint8_t>(imucal::Channel::time) | static_cast<std::uint8_t>(imucal::Channel::accel) |
        static_cast<std::uint8_t>(imucal::Channel::gyro) | static_cast<std::uint8_t>(imucal::Channel::mag));
    imucal::OnlinePipeline pipe(settings, channels);
    for (const imucal::Sample& s : d.samples) {
      const auto u0 = std::chrono::steady_clock::now();
      const imucal::PipelineChanges ch = pipe.update(s);
      if (ch.gyro_started) {  // this update also ran the filter over the held samples
        const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - u0).count();
        start_update_us_max = std::max(start_update_us_max, us);
      }
    }
    const imucal::OnlineRun& run = pipe.run();
    Vec3 pe = Vec3::Constant(NAN);
    std::string verdict = "no gyro filter";
    if (run.gyro) {
      const imucal::GyroEstimate e = run.gyro->estimate();
      verdict = imucal::gyroVerdict(e, imucal::GyroGate{}).reason;
      pe = e.bias_dps - bias;
      pipe_t.add(pe, run.gyro->covariance().block<3, 3>(3, 3));
      if (imucal::gyroVerdict(e, imucal::GyroGate{}).state == imucal::OnlineState::calibrated) ++pipe_t.accepted;
      pipe_t.start_sum_s += static_cast<double>(run.gyro_start_sample) / kRateHz;
    }

    // The bound: true calibrations, true noise, every sample.
    imucal::GyroFilterOptions go;
    go.gyro_noise_dps = true_noise_dps;
    go.accel_direction_std_rad = o.noise_fraction;
    go.mag_direction_std_rad = o.noise_fraction;
    go.estimate_misalignment = false;
    go.stillness.nominal_rate_hz = kRateHz;
    imucal::EllipsoidCalibration ca, cm;
    ca.A = d.accel.idealA();
    ca.b = d.accel.b;
    ca.radius = d.accel.radius();
    cm.A = d.mag.idealA();
    cm.b = d.mag.b;
    cm.radius = d.mag.radius();
    auto ideal = imucal::GyroFilter::create(go, ca, cm);
    if (!ideal) {
      std::fprintf(stderr, "study_online_gyro: ideal filter: %s\n", ideal.error().c_str());
      return 3;
    }
    for (const imucal::Sample& s : d.samples) (void)ideal.value().update(s);
    const Vec3 ie = ideal.value().estimate().bias_dps - bias;
    ideal_t.add(ie, ideal.value().covariance().block<3, 3>(3, 3));
    if (diagnose && run.gyro) {
      const auto start = static_cast<std::size_t>(run.gyro_start_sample);
      auto late = imucal::GyroFilter::create(go, ca, cm);
      for (std::size_t i = start; i < d.samples.size(); ++i) (void)late.value().update(d.samples[i]);
      late_t.add(late.value().estimate().bias_dps - bias, late.value().covariance().block<3, 3>(3, 3));
      // The pipeline's options, its final calibrations, from the first sample.
      const imucal::OnlineEstimate& ea = run.accel->estimate();
      const imucal::OnlineEstimate& em = run.mag->estimate();
      imucal::GyroFilterOptions fo = run.gyro->options();
      auto fin = imucal::GyroFilter::create(fo, ea.cal, em.cal);
      fin.value().setAccelCalibration(ea.cal, 0.0, ea.covariance);
      fin.value().setMagCalibration(em.cal, 0.0, em.covariance);
      for (const imucal::Sample& s : d.samples) (void)fin.value().update(s);
      final_t.add(fin.value().estimate().bias_dps - bias, fin.value().covariance().block<3, 3>(3, 3));
      // The bound with the gyro scale known: gyro/s = ω + b/s + n/s, the filter's scale pinned at 1.
      imucal::GyroFilterOptions ko = go;
      ko.initial_scale_std = 1e-9;
      ko.scale_walk_per_sqrt_s = 0.0;
      auto known = imucal::GyroFilter::create(ko, ca, cm);
      const Vec3 s_true = d.gyro->scale;
      for (imucal::Sample s : d.samples) {
        s.gyro_dps = s.gyro_dps.cwiseQuotient(s_true);
        (void)known.value().update(s);
      }
      known_scale_t.add(known.value().estimate().bias_dps - bias.cwiseQuotient(s_true),
                        known.value().covariance().block<3, 3>(3, 3));
    }
    if (verbose) {
      std::printf("seed %4llu  start %5.1f s  pipeline err %+.4f %+.4f %+.4f  ideal err %+.4f %+.4f %+.4f\n",
                  static_cast<unsigned long long>(seed),
                  run.gyro ? static_cast<double>(run.gyro_start_sample) / kRateHz : NAN, pe[0], pe[1],
                  pe[2], ie[0], ie[1], ie[2]);
      std::printf("           %s\n", verdict.c_str());
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("study_online_gyro: %d seeds from %llu, %.0f s smooth tumbles at 50 Hz, gyro noise %.4f deg/s "
              "(filter told %.4f), replay %.0f s, %.1f s wall\n",
              seeds, static_cast<unsigned long long>(first_seed), seconds, true_noise_dps, gyro_noise_dps,
              replay_s, wall);
  print("pipeline", pipe_t, seeds);
  if (pipe_t.n > 0) {
    std::printf("%-34s accepted by GyroGate %d/%d, gyro start after %.1f s on average, the update that "
                "started it (and replayed the held samples) took at most %.0f us\n", "", pipe_t.accepted,
                pipe_t.n, pipe_t.start_sum_s / pipe_t.n, start_update_us_max);
  }
  print("bound (ideal filter, true cal)", ideal_t, seeds);
  if (diagnose) {
    print("ideal filter from the pipeline start", late_t, seeds);
    print("final online cal from sample 0", final_t, seeds);
    print("bound with the gyro scale known", known_scale_t, seeds);
  }
  if (pipe_t.n > 0) {
    std::printf("ratio RMS error / bound (rep.std of the ideal filter): %.2f %.2f %.2f\n",
                pipe_t.rms(0) / ideal_t.repStd(0), pipe_t.rms(1) / ideal_t.repStd(1),
                pipe_t.rms(2) / ideal_t.repStd(2));
  }
  bool ok = pipe_t.n == seeds;
  for (int i = 0; i < 3 && ok; ++i) ok = median(pipe_t.err[i]) <= 0.03 && pipe_t.worst(i) <= 0.1;
  if (ok) {
    const double dof = 3.0 * pipe_t.n;
    ok = pipe_t.nees >= chi2Quantile(dof, -kZ975) && pipe_t.nees <= chi2Quantile(dof, kZ975);
  }
  std::printf("acceptance (estimate on every seed, median <= 0.03, worst <= 0.1 deg/s, NEES in band): %s\n",
              ok ? "met" : "NOT met");
  return ok ? 0 : 1;
}
