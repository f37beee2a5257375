// Monte-Carlo efficiency study of the online ellipsoid estimator (issue 3, Acceptance "Accuracy"):
// over many seeds of the simulated lab case, how close does OnlineEllipsoid's bias error come to
// the Cramér–Rao bound, and are the standard deviations it reports honest?
//
// For every seed the simulator draws the lab's truth (D, b) of the accelerometer and the
// magnetometer and a tumble of --samples samples at 50 Hz, either along a smooth rotation
// (Path::smooth, samples in time order: the online case) or at independent random attitudes
// (Path::random). Each sensor is fed sample by sample into its own OnlineEllipsoid (default
// options, radius = |v_world|), then solve() is called once and the estimate compared with the
// truth. Per (coverage, path, sensor), over the seeds whose estimate exists:
//
//   RMS bias error   sqrt(mean_k |b̂_k − b_k|²)                               [sensor unit]
//   CRB RMS          sqrt(mean_k tr C_k), C_k the 3×3 bias bound of dataset k [sensor unit]
//   ratio            RMS bias error / CRB RMS (1 = efficient)
//   ±se              standard error of the ratio from the seeds' scatter (relative s.e. of the
//                    mean of |b̂ − b|², halved)
//   NEES             mean_k e_kᵀ·P_k⁻¹·e_k, e_k = b̂_k − b_k, P_k the reported 3×3 bias
//                    covariance (solved by LDLT, not inverted). With honest P_k and Gaussian
//                    errors, Σ_k NEES_k ~ χ²(3K), so the mean lies in [χ²_{0.025}(3K)/K,
//                    χ²_{0.975}(3K)/K] with probability 95 % (Wilson–Hilferty quantiles).
//   rep std/CRB      sqrt(mean_k Σ_i bias_std_i² / mean_k tr C_k): the reported standard
//                    deviation against the bound (1 = it reports the bound)
//   σ̂/σ             mean of the estimated noise level over the true σ
//   cal              seeds whose estimate reached OnlineState::calibrated
//
// The bound is tests/support/crb_reference.hpp (independent of the estimator): the Fisher
// information of m = D·v + b + n with unknown unit directions, projected on the surface normal.
//
// Acceptance (issue 3): ratio ≤ 1.20 on full coverage and ≤ 1.50 on the hemisphere, for every
// path and sensor, no seed without an estimate; NEES mean inside its 95 % band.
// Exit codes: 0 all met; 1 a ratio target missed or an estimate missing; 4 the ratios are met but
// a NEES mean lies outside its band; 2 bad arguments; 3 the simulator failed.
#include <imucal/estimator/online_ellipsoid.hpp>
#include <imucal/estimator/statistics.hpp>
#include <imucal/simulation/tumble.hpp>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <Eigen/Cholesky>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "crb_reference.hpp"

namespace {

using imucal::Mat3;
using imucal::Vec3;
namespace sim = imucal::sim;

enum class Which { accel, mag };
constexpr std::array<Which, 2> kSensors = {Which::accel, Which::mag};
constexpr std::array<sim::Path, 2> kPaths = {sim::Path::smooth, sim::Path::random};

const char* name(Which w) { return w == Which::accel ? "accel" : "mag"; }
const char* unit(Which w) { return w == Which::accel ? "g" : "uT"; }
const char* name(sim::Coverage c) { return c == sim::Coverage::full ? "full" : "hemisphere"; }
const char* name(sim::Path p) { return p == sim::Path::smooth ? "smooth" : "random"; }
double target(sim::Coverage c) { return c == sim::Coverage::full ? 1.20 : 1.50; }

/// Quantile p of χ²(k) by Wilson–Hilferty: k·(1 − 2/(9k) + z_p·√(2/(9k)))³ (relative error
/// below 0.1 % for k ≥ 30, which is every band here).
double chi2Quantile(double k, double z_p) {
  const double h = 2.0 / (9.0 * k);
  const double c = 1.0 - h + z_p * std::sqrt(h);
  return k * c * c * c;
}
constexpr double kZ975 = 1.959963984540054;

struct Accumulator {
  int ok = 0;
  int failed = 0;
  int calibrated = 0;
  double sum_bias_sq = 0;
  double sum_bias_sq2 = 0;
  double sum_crb_trace = 0;
  double sum_reported_var = 0;
  double sum_nees = 0;
  double sum_sigma_ratio = 0;
  double sum_matrix_sq = 0;
  std::uint64_t updates = 0;
  std::uint64_t rejected_still = 0;
  std::uint64_t rejected_gate = 0;
  double update_seconds = 0;

  [[nodiscard]] double rmsBias() const { return ok > 0 ? std::sqrt(sum_bias_sq / ok) : NAN; }
  [[nodiscard]] double crbRms() const { return ok > 0 ? std::sqrt(sum_crb_trace / ok) : NAN; }
  [[nodiscard]] double ratio() const { return rmsBias() / crbRms(); }
  [[nodiscard]] double ratioSe() const {
    if (ok < 2) return NAN;
    const double mean = sum_bias_sq / ok;
    const double var = (sum_bias_sq2 - ok * mean * mean) / (ok - 1);
    return ratio() * 0.5 * std::sqrt(var / ok) / mean;
  }
  [[nodiscard]] double neesMean() const { return ok > 0 ? sum_nees / ok : NAN; }
  [[nodiscard]] double neesLow() const { return chi2Quantile(3.0 * ok, -kZ975) / ok; }
  [[nodiscard]] double neesHigh() const { return chi2Quantile(3.0 * ok, kZ975) / ok; }
  [[nodiscard]] bool neesInBand() const { return neesMean() >= neesLow() && neesMean() <= neesHigh(); }
  [[nodiscard]] double reportedStdOverCrb() const { return std::sqrt(sum_reported_var / sum_crb_trace); }
  [[nodiscard]] double sigmaRatio() const { return ok > 0 ? sum_sigma_ratio / ok : NAN; }
  [[nodiscard]] double rmsMatrix() const { return ok > 0 ? std::sqrt(sum_matrix_sq / ok) : NAN; }
  [[nodiscard]] double nsPerUpdate() const { return updates > 0 ? 1e9 * update_seconds / static_cast<double>(updates) : NAN; }
};

struct Key {
  sim::Coverage coverage;
  sim::Path path;
  Which sensor;
  bool operator<(const Key& o) const {
    return std::tie(coverage, path, sensor) < std::tie(o.coverage, o.path, o.sensor);
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Monte-Carlo efficiency of the online ellipsoid estimator against the Cramér–Rao bound"};
  int seeds = 50;
  std::size_t samples = 3000;
  double noise = 0.05;
  std::string coverage_arg = "both";
  std::string json_path;
  app.add_option("--seeds", seeds, "number of seeds (datasets), 1..N")->check(CLI::PositiveNumber);
  app.add_option("--samples", samples, "samples per dataset (50 Hz)")->check(CLI::Range(100, 100'000'000));
  app.add_option("--noise", noise, "noise σ as a fraction of |v_world|")->check(CLI::PositiveNumber);
  app.add_option("--coverage", coverage_arg, "full, hemisphere or both")
      ->check(CLI::IsMember({"full", "hemisphere", "both"}));
  app.add_option("--json", json_path, "also write the results to this JSON file");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }

  std::vector<sim::Coverage> coverages;
  if (coverage_arg != "hemisphere") coverages.push_back(sim::Coverage::full);
  if (coverage_arg != "full") coverages.push_back(sim::Coverage::hemisphere);

  const auto t0 = std::chrono::steady_clock::now();
  std::map<Key, Accumulator> acc;
  for (const sim::Coverage coverage : coverages) {
    for (const sim::Path path : kPaths) {
      for (int seed = 1; seed <= seeds; ++seed) {
        sim::TumbleOptions o;
        o.samples = samples;
        o.seed = static_cast<std::uint64_t>(seed);
        o.coverage = coverage;
        o.path = path;
        o.rate_hz = 50.0;
        o.noise_fraction = noise;
        auto data = sim::simulateTumble(o);
        if (!data) {
          std::cerr << "simulateTumble failed (seed " << seed << "): " << data.error() << "\n";
          return 3;
        }
        const sim::TumbleData& d = data.value();
        for (const Which sensor : kSensors) {
          const sim::SensorTruth& truth = sensor == Which::accel ? d.accel : d.mag;
          const std::vector<Vec3>& v_true = sensor == Which::accel ? d.accel_body_true : d.mag_body_true;
          Accumulator& a = acc[Key{coverage, path, sensor}];
          imucal::OnlineEllipsoidOptions eo;
          eo.radius = truth.radius();
          imucal::OnlineEllipsoid est(eo);
          const auto u0 = std::chrono::steady_clock::now();
          for (const imucal::Sample& s : d.samples) {
            (void)est.update(sensor == Which::accel ? s.accel_g : s.mag_uT, s.t_ns);
          }
          const bool solved = est.solve();
          a.update_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - u0).count();
          a.updates += d.samples.size();
          a.rejected_still += est.counters().rejected_still;
          a.rejected_gate += est.counters().rejected_gate;
          const imucal::OnlineEstimate& e = est.estimate();
          if (!solved || e.state == imucal::OnlineState::collecting) {
            ++a.failed;
            continue;
          }
          ++a.ok;
          a.calibrated += e.state == imucal::OnlineState::calibrated ? 1 : 0;
          const Vec3 err = e.cal.b - truth.b;
          const double e2 = err.squaredNorm();
          a.sum_bias_sq += e2;
          a.sum_bias_sq2 += e2 * e2;
          a.sum_crb_trace += imucal::test::biasCramerRao(truth.D, v_true, truth.noise_sigma).trace();
          a.sum_reported_var += e.bias_std.squaredNorm();
          const Mat3 P = e.covariance.topLeftCorner<3, 3>();
          a.sum_nees += err.dot(Eigen::LDLT<Mat3>(P).solve(err));
          a.sum_sigma_ratio += e.noise_sigma / truth.noise_sigma;
          const double me = imucal::rotationFreeMatrixError(e.cal.atilde(), truth.D, truth.radius());
          a.sum_matrix_sq += me * me;
        }
      }
    }
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::printf("Online ellipsoid efficiency: lab case, %d seeds (1..%d), N = %zu samples at 50 Hz, "
              "noise σ = %.3g·|v|\n", seeds, seeds, samples, noise);
  std::printf("(accel |v| = 1 g; mag |v| = 47.6 µT; bias errors in the sensor unit; default options)\n\n");
  std::printf("%-10s %-6s %-5s %4s %4s %4s %11s %11s %6s %6s %6s %15s %7s %6s %7s %7s\n", "coverage",
              "path", "sensor", "ok", "fail", "cal", "RMS b err", "CRB RMS", "ratio", "±se", "NEES",
              "NEES 95% band", "rep/CRB", "σ̂/σ", "RMS mat", "ns/upd");
  bool ratio_pass = true;
  bool nees_pass = true;
  std::vector<std::string> misses;
  nlohmann::json out;
  out["config"] = {{"seeds", seeds}, {"samples", samples}, {"noise_fraction", noise},
                   {"coverage", coverage_arg}, {"rate_hz", 50.0}};
  out["results"] = nlohmann::json::array();
  for (const sim::Coverage coverage : coverages) {
    for (const sim::Path path : kPaths) {
      for (const Which sensor : kSensors) {
        const Accumulator& a = acc[Key{coverage, path, sensor}];
        std::printf("%-10s %-6s %-5s %4d %4d %4d %8.5f %-2s %8.5f %-2s %6.3f %6.3f %6.3f  [%5.3f, %5.3f] "
                    "%7.3f %6.3f %7.4f %7.0f\n",
                    name(coverage), name(path), name(sensor), a.ok, a.failed, a.calibrated,
                    a.rmsBias(), unit(sensor), a.crbRms(), unit(sensor), a.ratio(), a.ratioSe(),
                    a.neesMean(), a.neesLow(), a.neesHigh(), a.reportedStdOverCrb(), a.sigmaRatio(),
                    a.rmsMatrix(), a.nsPerUpdate());
        const bool ratio_ok = a.failed == 0 && a.ok > 0 && a.ratio() <= target(coverage);
        const bool nees_ok = a.ok > 0 && a.neesInBand();
        char buf[200];
        if (!ratio_ok) {
          ratio_pass = false;
          std::snprintf(buf, sizeof buf, "%s %s %s: ratio %.3f (target <= %.2f), %d seeds without estimate",
                        name(coverage), name(path), name(sensor), a.ratio(), target(coverage), a.failed);
          misses.emplace_back(buf);
        }
        if (!nees_ok) {
          nees_pass = false;
          std::snprintf(buf, sizeof buf, "%s %s %s: NEES mean %.3f outside its 95 %% band [%.3f, %.3f]",
                        name(coverage), name(path), name(sensor), a.neesMean(), a.neesLow(), a.neesHigh());
          misses.emplace_back(buf);
        }
        out["results"].push_back({{"coverage", name(coverage)},
                                  {"path", name(path)},
                                  {"sensor", name(sensor)},
                                  {"unit", unit(sensor)},
                                  {"ok", a.ok},
                                  {"failed", a.failed},
                                  {"calibrated", a.calibrated},
                                  {"rms_bias_error", a.rmsBias()},
                                  {"crb_rms", a.crbRms()},
                                  {"ratio", a.ratio()},
                                  {"ratio_standard_error", a.ratioSe()},
                                  {"nees_mean", a.neesMean()},
                                  {"nees_band", {a.neesLow(), a.neesHigh()}},
                                  {"reported_std_over_crb", a.reportedStdOverCrb()},
                                  {"sigma_hat_over_sigma", a.sigmaRatio()},
                                  {"rms_matrix_error", a.rmsMatrix()},
                                  {"rejected_still", a.rejected_still},
                                  {"rejected_gate", a.rejected_gate},
                                  {"ns_per_update", a.nsPerUpdate()},
                                  {"target_ratio", target(coverage)},
                                  {"meets_ratio", ratio_ok},
                                  {"nees_in_band", nees_ok}});
      }
    }
  }
  std::printf("\nratio = RMS bias error / CRB RMS; ±se its standard error over the seeds; NEES = mean of\n"
              "eᵀP⁻¹e with P the reported bias covariance (3 when honest); rep/CRB = sqrt(mean Σ bias_std² /\n"
              "mean tr CRB); σ̂/σ = mean estimated noise over the true; RMS mat = RMS rotation-free matrix\n"
              "error; ns/upd = wall time per update() including the periodic solves (this program, not a\n"
              "benchmark); cal = seeds that reached 'calibrated'.\n");
  std::printf("Targets (issue 3): ratio <= 1.20 full, <= 1.50 hemisphere; NEES mean in its 95 %% band.\n");
  std::printf("Elapsed: %.2f s\n", elapsed);
  const int rc = !ratio_pass ? 1 : (!nees_pass ? 4 : 0);
  std::printf("RESULT: %s\n", rc == 0 ? "PASS" : (rc == 1 ? "FAIL (ratio)" : "FAIL (NEES only)"));
  for (const auto& s : misses) std::printf("  %s\n", s.c_str());
  out["elapsed_s"] = elapsed;
  out["pass"] = rc == 0;
  if (!json_path.empty()) {
    std::ofstream f(json_path);
    f << out.dump(2) << "\n";
    if (!f) {
      std::cerr << "cannot write " << json_path << "\n";
      return 3;
    }
  }
  return rc;
}
