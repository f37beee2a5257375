// Monte-Carlo efficiency study of the ellipsoid fits (issue 2, Acceptance): over many seeds of
// the simulated lab case, how close does each method's bias error come to the Cramér–Rao bound?
//
// For every seed the simulator draws the lab's truth (D, b) for the accelerometer and the
// magnetometer and a tumble of --samples attitudes; each sensor is fitted on its own by naive,
// lab (20 iterations) and mle. Per (coverage, sensor, method), over the seeds whose fit succeeded:
//
//   RMS bias error   sqrt(mean_k |b̂_k − b_k|²)                               [sensor unit]
//   CRB RMS          sqrt(mean_k tr C_k), C_k the 3×3 bias bound of dataset k [sensor unit]
//   ratio            RMS bias error / CRB RMS (1 = efficient; < 1 only by chance or by bias
//                    towards the truth, since the bound holds for unbiased estimators)
//   ±se              standard error of the ratio from the seeds' own scatter: the standard error
//                    of the mean of |b̂ − b|², halved in relative terms (ratio ∝ its square root)
//   RMS matrix error sqrt(mean_k e_k²), e_k = rotationFreeMatrixError(Atilde, D, |v_world|) [1]
//   reported/CRB     mle only: mean_k Σ bias_std² / mean_k tr C_k, the honesty of the reported
//                    covariance (1 = the reported variance matches the bound)
//
// The bound is computed by tests/support/crb_reference.hpp independently of the estimator: the
// Fisher information of m = D·v + b + n with unknown unit directions, each sample's information
// projected on the surface normal, pseudo-inverted for the unobservable rotation.
//
// Acceptance: the mle ratio is at most 1.10 on full coverage and 1.25 on the hemisphere, for both
// sensors, with no failed fit. The program exits with 1 when mle misses a target, 2 on bad
// arguments, 3 when the simulator or the output file fails.
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/statistics.hpp>
#include <imucal/simulation/tumble.hpp>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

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

using imucal::EllipsoidMethod;
using imucal::Mat3;
using imucal::Vec3;
namespace sim = imucal::sim;

constexpr std::array<EllipsoidMethod, 3> kMethods = {EllipsoidMethod::naive, EllipsoidMethod::lab,
                                                     EllipsoidMethod::mle};
enum class Which { accel, mag };
constexpr std::array<Which, 2> kSensors = {Which::accel, Which::mag};

const char* name(Which w) { return w == Which::accel ? "accel" : "mag"; }
const char* unit(Which w) { return w == Which::accel ? "g" : "uT"; }
const char* name(sim::Coverage c) { return c == sim::Coverage::full ? "full" : "hemisphere"; }
double target(sim::Coverage c) { return c == sim::Coverage::full ? 1.10 : 1.25; }

/// Sums over the seeds of one (coverage, sensor, method).
struct Accumulator {
  int ok = 0;
  int failed = 0;
  std::map<std::string, int> failure_reasons;
  double sum_bias_sq = 0;       ///< Σ |b̂ − b|² [unit²]
  double sum_bias_sq2 = 0;      ///< Σ |b̂ − b|⁴ [unit⁴], for the standard error of the ratio
  double sum_crb_trace = 0;     ///< Σ tr C [unit²], over the successful fits
  double sum_matrix_sq = 0;     ///< Σ rotation-free matrix error² [1]
  double sum_reported_var = 0;  ///< Σ Σ_i bias_std_i² [unit²]
  double fit_seconds = 0;       ///< total wall time in fitEllipsoid [s]

  [[nodiscard]] double rmsBias() const { return ok > 0 ? std::sqrt(sum_bias_sq / ok) : NAN; }
  [[nodiscard]] double crbRms() const { return ok > 0 ? std::sqrt(sum_crb_trace / ok) : NAN; }
  [[nodiscard]] double ratio() const { return rmsBias() / crbRms(); }
  /// Standard error of ratio(): relative s.e. of mean |b̂ − b|², halved.
  [[nodiscard]] double ratioSe() const {
    if (ok < 2) return NAN;
    const double mean = sum_bias_sq / ok;
    const double var = (sum_bias_sq2 - ok * mean * mean) / (ok - 1);
    return ratio() * 0.5 * std::sqrt(var / ok) / mean;
  }
  [[nodiscard]] double rmsMatrix() const { return ok > 0 ? std::sqrt(sum_matrix_sq / ok) : NAN; }
  [[nodiscard]] double reportedOverCrb() const { return sum_reported_var / sum_crb_trace; }
  [[nodiscard]] double meanFitMs() const {
    const int n = ok + failed;
    return n > 0 ? 1e3 * fit_seconds / n : NAN;
  }
};

struct Key {
  sim::Coverage coverage;
  Which sensor;
  EllipsoidMethod method;
  bool operator<(const Key& o) const {
    return std::tie(coverage, sensor, method) < std::tie(o.coverage, o.sensor, o.method);
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Monte-Carlo efficiency of the ellipsoid fits against the Cramér–Rao bound"};
  int seeds = 200;
  std::size_t samples = 1000;
  double noise = 0.05;
  std::string coverage_arg = "both";
  std::string json_path;
  app.add_option("--seeds", seeds, "number of seeds (datasets), 1..N")->check(CLI::PositiveNumber);
  app.add_option("--samples", samples, "samples per dataset")->check(CLI::Range(10, 100'000'000));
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
    for (int seed = 1; seed <= seeds; ++seed) {
      sim::TumbleOptions o;
      o.samples = samples;
      o.seed = static_cast<std::uint64_t>(seed);
      o.coverage = coverage;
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
        std::vector<Vec3> m;
        m.reserve(d.samples.size());
        for (const imucal::Sample& s : d.samples) {
          m.push_back(sensor == Which::accel ? s.accel_g : s.mag_uT);
        }
        const double magnitude = truth.radius();
        const double crb_trace = imucal::test::biasCramerRao(truth.D, v_true, truth.noise_sigma).trace();
        for (const EllipsoidMethod method : kMethods) {
          Accumulator& a = acc[Key{coverage, sensor, method}];
          imucal::EllipsoidFitOptions fo;
          fo.radius = magnitude;
          fo.lab_iterations = 20;
          const auto f0 = std::chrono::steady_clock::now();
          auto fit = imucal::fitEllipsoid(m, method, fo);
          a.fit_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - f0).count();
          if (!fit) {
            ++a.failed;
            ++a.failure_reasons[imucal::name(fit.error().code)];
            continue;
          }
          const imucal::EllipsoidFit& f = fit.value();
          ++a.ok;
          const double e2 = (f.cal.b - truth.b).squaredNorm();
          a.sum_bias_sq += e2;
          a.sum_bias_sq2 += e2 * e2;
          a.sum_crb_trace += crb_trace;
          const double e = imucal::rotationFreeMatrixError(f.cal.atilde(), truth.D, magnitude);
          a.sum_matrix_sq += e * e;
          a.sum_reported_var += f.bias_std.squaredNorm();
        }
      }
    }
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::printf("Ellipsoid fit efficiency: lab case, %d seeds (1..%d), N = %zu samples, noise σ = %.3g·|v|\n",
              seeds, seeds, samples, noise);
  std::printf("(accel |v| = 1 g; mag |v| = |(22.770, 5.329, 41.510)| µT; bias errors in the sensor unit)\n\n");
  // "±se" is 3 columns wide but 4 bytes long: pad it by hand.
  std::printf("%-10s %-5s %-5s %5s %4s %12s %12s %7s    ±se %10s %9s %8s\n", "coverage", "sensor",
              "method", "ok", "fail", "RMS b err", "CRB RMS", "ratio", "RMS mat", "rep/CRB",
              "fit ms");
  bool pass = true;
  std::vector<std::string> misses;
  nlohmann::json out;
  out["config"] = {{"seeds", seeds}, {"samples", samples}, {"noise_fraction", noise},
                   {"coverage", coverage_arg}, {"lab_iterations", 20}};
  out["results"] = nlohmann::json::array();
  for (const sim::Coverage coverage : coverages) {
    for (const Which sensor : kSensors) {
      for (const EllipsoidMethod method : kMethods) {
        const Accumulator& a = acc[Key{coverage, sensor, method}];
        const bool is_mle = method == EllipsoidMethod::mle;
        char unit_buf[16];
        std::snprintf(unit_buf, sizeof unit_buf, " %s", unit(sensor));
        std::printf("%-10s %-5s %-5s %5d %4d %9.5f%-3s %9.5f%-3s %7.3f %6.3f %10.5f", name(coverage),
                    name(sensor), imucal::name(method), a.ok, a.failed, a.rmsBias(), unit_buf,
                    a.crbRms(), unit_buf, a.ratio(), a.ratioSe(), a.rmsMatrix());
        if (is_mle) {
          std::printf(" %9.3f", a.reportedOverCrb());
        } else {
          std::printf(" %9s", "-");
        }
        std::printf(" %8.3f\n", a.meanFitMs());
        nlohmann::json r = {{"coverage", name(coverage)},
                            {"sensor", name(sensor)},
                            {"unit", unit(sensor)},
                            {"method", imucal::name(method)},
                            {"ok", a.ok},
                            {"failed", a.failed},
                            {"failure_reasons", a.failure_reasons},
                            {"rms_bias_error", a.rmsBias()},
                            {"crb_rms", a.crbRms()},
                            {"ratio", a.ratio()},
                            {"ratio_standard_error", a.ratioSe()},
                            {"rms_matrix_error", a.rmsMatrix()},
                            {"mean_fit_ms", a.meanFitMs()}};
        if (is_mle) {
          r["reported_var_over_crb"] = a.reportedOverCrb();
          r["target_ratio"] = target(coverage);
          const bool ok = a.failed == 0 && a.ok > 0 && a.ratio() <= target(coverage);
          r["meets_target"] = ok;
          if (!ok) {
            pass = false;
            char buf[160];
            std::snprintf(buf, sizeof buf, "mle %s %s: ratio %.3f (target <= %.2f), %d failed fits",
                          name(coverage), name(sensor), a.ratio(), target(coverage), a.failed);
            misses.emplace_back(buf);
          }
        }
        for (const auto& [why, count] : a.failure_reasons) {
          std::printf("%-10s   %d × %s\n", "", count, why.c_str());
        }
        out["results"].push_back(r);
      }
    }
  }
  std::printf("\nratio = RMS bias error / CRB RMS (1 = at the bound); ±se = its standard error over the\n"
              "seeds; RMS mat = RMS rotation-free matrix error ‖S − I‖_F [1];\n"
              "rep/CRB = mean reported Σ bias_std² / mean tr(CRB) (mle's covariance honesty, 1 = honest).\n");
  std::printf("Targets (issue 2): mle ratio <= 1.10 on full coverage, <= 1.25 on the hemisphere, no failed fit.\n");
  std::printf("Elapsed: %.2f s\n", elapsed);
  if (pass) {
    std::printf("RESULT: PASS\n");
  } else {
    std::printf("RESULT: FAIL\n");
    for (const auto& s : misses) std::printf("  %s\n", s.c_str());
  }
  out["elapsed_s"] = elapsed;
  out["pass"] = pass;
  if (!json_path.empty()) {
    std::ofstream f(json_path);
    f << out.dump(2) << "\n";
    if (!f) {
      std::cerr << "cannot write " << json_path << "\n";
      return 3;
    }
  }
  return pass ? 0 : 1;
}
