// Issue 3, Acceptance "Stability": hours of the default service scenario (simulation/scenario.hpp
// defaultServiceScenario: tumble, still, a magnetic disturbance, a drifting hard iron, gyro bias
// random walk, temperature ramp) at 100 Hz through the whole online pipeline as estimator/src/online_pipeline.cpp
// runs it (accel and mag OnlineEllipsoid, gyro filter with its stillness detector), at full speed.
//
// Checks, at every checkpoint (--checkpoint-s of simulated time):
//  - every estimate finite; the gyro filter's covariance symmetric positive definite (Cholesky);
//    the ellipsoid covariances factorise (Cholesky) once calibrated;
//  - the error of the gyro bias and of the accelerometer bias against the truth, in units of
//    their reported standard deviation (z = |error| / std, worst axis).
// Over every still segment (the device rests: nothing new to learn about accel/mag), the change
// of the accelerometer and magnetometer bias estimates from the segment's start to its end, in
// units of the std at its start (the acceptance: no drift beyond the standard deviation).
// Prints a table per hour and a summary; exit code 1 when NaN or a loss of positive
// definiteness was seen, or an ellipsoid estimate drifted beyond its std while still.
//
//   study_stability [--hours 24] [--seed 1] [--checkpoint-s 600] [--forgetting-s 0]
//                   [--mag-bias-walk W] [--mag-bias-wander S]   (the mag ellipsoid's drift model)
#include <imucal/simulation/scenario.hpp>

#include <CLI/CLI.hpp>
#include <Eigen/Cholesky>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <optional>

#include <imucal/estimator/online_pipeline.hpp>

namespace {

using imucal::Vec3;

struct Worst {
  double value = 0.0;
  void add(double v) { value = std::max(value, std::isfinite(v) ? v : 1e300); }
};

bool ellipsoidSpd(const imucal::OnlineEllipsoid& e) {
  const auto& est = e.estimate();
  if (est.state == imucal::OnlineState::collecting) return true;
  if (!est.covariance.allFinite()) return false;
  const Eigen::LLT<imucal::Mat9> llt(est.covariance);
  return llt.info() == Eigen::Success;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"24 h stability of the online pipeline on the default service scenario at 100 Hz"};
  double hours = 24.0;
  std::uint64_t seed = 1;
  double checkpoint_s = 600.0;
  double forgetting_s = 0.0;
  app.add_option("--hours", hours, "simulated duration [h]")->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "scenario seed");
  app.add_option("--checkpoint-s", checkpoint_s, "simulated time between checks [s]")
      ->check(CLI::PositiveNumber);
  app.add_option("--forgetting-s", forgetting_s,
                 "forgetting time constant of the ellipsoids [s of accepted data]; 0 = none")
      ->check(CLI::NonNegativeNumber);
  double mag_bias_walk = imucal::OnlineEllipsoidOptions{}.bias_walk;
  double mag_bias_wander = imucal::OnlineEllipsoidOptions{}.bias_wander;
  app.add_option("--mag-bias-walk", mag_bias_walk,
                 "hard-iron random-walk density of the mag ellipsoid's drift model [field/sqrt(s)]; 0 = none")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--mag-bias-wander", mag_bias_wander,
                 "bound of the hard-iron drift model: stationary std [field]")
      ->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  imucal::sim::ScenarioOptions so = imucal::sim::defaultServiceScenario();
  so.base.rate_hz = 100.0;
  so.base.seed = seed;
  so.duration_s = hours * 3600.0;
  auto made = imucal::sim::ScenarioGenerator::create(so);
  if (!made) {
    std::fprintf(stderr, "study_stability: scenario: %s\n", made.error().c_str());
    return 2;
  }
  imucal::sim::ScenarioGenerator gen = std::move(made).value();
  imucal::OnlineSettings settings;
  settings.accel_radius = gen.accel().radius();
  settings.mag_radius = gen.mag().radius();
  settings.rate_hz = 100.0;
  settings.gyro_noise_dps = gen.gyro().noise_dps;
  settings.forgetting_time_s = forgetting_s;
  settings.mag_bias_walk = mag_bias_walk;
  settings.mag_bias_wander = mag_bias_wander;
  std::printf("mag hard-iron drift model: walk %.3g field/sqrt(s), wander %.3g field; forgetting %.3g s\n",
              mag_bias_walk, mag_bias_wander, forgetting_s);
  const auto ch = [](imucal::Channel c) { return static_cast<std::uint8_t>(c); };
  imucal::OnlinePipeline pipe(settings, ch(imucal::Channel::time) | ch(imucal::Channel::accel) |
                                                 ch(imucal::Channel::gyro) |
                                                 ch(imucal::Channel::mag) | ch(imucal::Channel::temp));

  const std::size_t total = *gen.totalSamples();
  const auto every = static_cast<std::size_t>(std::llround(checkpoint_s * 100.0));
  std::int64_t checks = 0, nonfinite = 0, not_spd = 0;
  Worst gyro_z, accel_z;       // per hour
  Worst gyro_z_all, accel_z_all;
  Worst still_accel, still_mag;  // max |Δ bias| / std over still segments
  std::int64_t still_segments = 0, still_accel_over = 0, still_mag_over = 0;
  std::optional<std::pair<Vec3, Vec3>> still_start_accel, still_start_mag;  // (b, std)
  bool prev_still_segment = false;

  std::printf("%6s %8s %9s %9s %11s %11s %9s %9s %10s\n", "hour", "checks", "nonfinite",
              "not_spd", "gyro_z_max", "accel_z_max", "gyro_err", "gyro_std", "still_segs");
  const auto t0 = std::chrono::steady_clock::now();
  const auto c0 = std::clock();
  imucal::sim::ScenarioStep step;
  for (std::size_t k = 0; k < total; ++k) {
    step = gen.next();
    pipe.update(step.sample);
    const imucal::OnlineRun& run = pipe.run();
    // Still segments of the schedule: snapshot at the start, compare at the end.
    const bool still_segment = step.kind == imucal::sim::SegmentKind::still;
    if (still_segment != prev_still_segment) {
      const auto snap = [](const imucal::OnlineEllipsoid& e) -> std::optional<std::pair<Vec3, Vec3>> {
        if (e.estimate().state != imucal::OnlineState::calibrated) return std::nullopt;
        return std::make_pair(e.estimate().cal.b, e.estimate().bias_std);
      };
      const auto moved = [](const imucal::OnlineEllipsoid& e, const std::pair<Vec3, Vec3>& s0) {
        return (e.estimate().cal.b - s0.first).cwiseQuotient(s0.second).cwiseAbs().maxCoeff();
      };
      if (still_segment) {
        still_start_accel = snap(*run.accel);
        still_start_mag = snap(*run.mag);
      } else {
        ++still_segments;
        if (still_start_accel) {
          const double z = moved(*run.accel, *still_start_accel);
          still_accel.add(z);
          if (z > 1.0) ++still_accel_over;
        }
        if (still_start_mag) {
          const double z = moved(*run.mag, *still_start_mag);
          still_mag.add(z);
          if (z > 1.0) ++still_mag_over;
        }
      }
      prev_still_segment = still_segment;
    }
    if ((k + 1) % every != 0 && k + 1 != total) continue;
    ++checks;
    bool finite = run.accel->estimate().cal.A.allFinite() && run.accel->estimate().cal.b.allFinite() &&
                  run.mag->estimate().cal.A.allFinite() && run.mag->estimate().cal.b.allFinite();
    if (!ellipsoidSpd(*run.accel) || !ellipsoidSpd(*run.mag)) ++not_spd;
    if (run.gyro) {
      const imucal::GyroEstimate e = run.gyro->estimate();
      finite = finite && e.bias_dps.allFinite() && e.scale.allFinite() && e.q_wb.coeffs().allFinite() &&
               run.gyro->covariance().allFinite();
      if (!run.gyro->covarianceIsPositiveDefinite()) ++not_spd;
      const double z = (e.bias_dps - step.gyro_bias_dps).cwiseQuotient(e.bias_std_dps).cwiseAbs().maxCoeff();
      gyro_z.add(z);
      gyro_z_all.add(z);
    }
    if (run.accel->estimate().state == imucal::OnlineState::calibrated) {
      const auto& a = run.accel->estimate();
      const double z = (a.cal.b - gen.accel().b).cwiseQuotient(a.bias_std).cwiseAbs().maxCoeff();
      accel_z.add(z);
      accel_z_all.add(z);
    }
    if (!finite) ++nonfinite;
    const double t_h = static_cast<double>(k + 1) / 100.0 / 3600.0;
    const bool hour_end = std::fmod(static_cast<double>(k + 1), 360000.0) < 0.5 || k + 1 == total;
    if (hour_end) {
      double err = 0.0, sd = 0.0;
      if (run.gyro) {
        const imucal::GyroEstimate e = run.gyro->estimate();
        err = (e.bias_dps - step.gyro_bias_dps).cwiseAbs().maxCoeff();
        sd = e.bias_std_dps.maxCoeff();
      }
      std::printf("%6.2f %8lld %9lld %9lld %11.2f %11.2f %9.4f %9.4f %10lld\n", t_h,
                  static_cast<long long>(checks), static_cast<long long>(nonfinite),
                  static_cast<long long>(not_spd), gyro_z.value, accel_z.value, err, sd,
                  static_cast<long long>(still_segments));
      gyro_z = {};
      accel_z = {};
    }
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu_s = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  const imucal::OnlineRun& run = pipe.run();
  std::printf("\nsamples %zu (%.2f h at 100 Hz), wall %.1f s, CPU %.1f s (%.0f ns per sample incl. "
              "simulation)\n", total, hours, wall_s, cpu_s, 1e9 * cpu_s / static_cast<double>(total));
  std::printf("checkpoints %lld: non-finite %lld, covariance not positive definite %lld\n",
              static_cast<long long>(checks), static_cast<long long>(nonfinite),
              static_cast<long long>(not_spd));
  std::printf("gyro bias |error|/std, worst axis, max over checkpoints: %.2f\n", gyro_z_all.value);
  std::printf("accel bias |error|/std, worst axis, max over checkpoints: %.2f\n", accel_z_all.value);
  std::printf("still segments %lld: accel bias moved > 1 std in %lld (max %.2f std), mag in %lld "
              "(max %.2f std)\n", static_cast<long long>(still_segments),
              static_cast<long long>(still_accel_over), still_accel.value,
              static_cast<long long>(still_mag_over), still_mag.value);
  if (run.gyro) {
    const auto& c = run.gyro->counters();
    std::printf("gyro filter: rejected_numerical %lld, attitude resets %lld, still biases %lld\n",
                static_cast<long long>(c.rejected_numerical), static_cast<long long>(c.attitude_resets),
                static_cast<long long>(c.still_bias_applied));
  }
  const bool ok = nonfinite == 0 && not_spd == 0 && still_accel_over == 0 && still_mag_over == 0;
  std::printf("%s\n", ok ? "PASS" : "FAIL");
  return ok ? 0 : 1;
}
