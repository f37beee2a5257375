#include "calibrate.hpp"

#include <imucal/estimator/calibration.hpp>

#include <Eigen/SVD>

#include "online_trace.hpp"
#include "params_file.hpp"

#include <filesystem>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <cstdio>
#include <ostream>

namespace imucal::app {

const char* name(MethodStatus s) {
  switch (s) {
    case MethodStatus::ok: return "ok";
    case MethodStatus::refused: return "refused";
    case MethodStatus::failed: return "failed";
  }
  return "failed";
}

MethodStatus statusOf(FitError::Code c) {
  switch (c) {
    case FitError::Code::too_few_samples:
    case FitError::Code::planar:
    case FitError::Code::clustered:
    case FitError::Code::not_an_ellipsoid: return MethodStatus::refused;
    case FitError::Code::non_finite:
    case FitError::Code::no_convergence:
    case FitError::Code::invalid_options: return MethodStatus::failed;
  }
  return MethodStatus::failed;
}

EllipsoidMethod CalibrationReport::savedMethod(const std::vector<EllipsoidMethod>& methods) {
  if (methods.empty() || std::find(methods.begin(), methods.end(), EllipsoidMethod::mle) != methods.end()) {
    return EllipsoidMethod::mle;
  }
  return methods.front();
}

bool CalibrationReport::savedSucceeded(const std::vector<EllipsoidMethod>& methods) const {
  const EllipsoidMethod saved = savedMethod(methods);
  for (const SensorReport& s : sensors) {
    bool ok = false;
    for (const MethodResult& m : s.methods) ok = ok || (m.method == saved && m.fit);
    if (!ok) return false;
  }
  return true;
}

std::vector<std::string> CalibrationReport::savedWarnings(const std::vector<EllipsoidMethod>& methods) const {
  const EllipsoidMethod saved = savedMethod(methods);
  std::vector<std::string> out;
  for (const SensorReport& s : sensors) {
    for (const MethodResult& m : s.methods) {
      if (m.method == saved && m.fit && !m.warning.empty()) {
        out.push_back(std::string(name(s.sensor)) + " " + name(m.method) + ": " + m.warning);
      }
    }
  }
  return out;
}

bool CalibrationReport::allSucceeded() const {
  for (const SensorReport& s : sensors) {
    for (const MethodResult& m : s.methods) {
      if (!m.fit) return false;
    }
  }
  return true;
}

const EllipsoidFit* CalibrationReport::chosen(Sensor s) const {
  for (const SensorReport& r : sensors) {
    if (r.sensor != s) continue;
    const EllipsoidFit* first = nullptr;
    for (const MethodResult& m : r.methods) {
      if (!m.fit) continue;
      if (m.method == EllipsoidMethod::mle) return &*m.fit;
      if (first == nullptr) first = &*m.fit;
    }
    return first;
  }
  return nullptr;
}

std::vector<Vec3> vectorsOf(std::span<const Sample> samples, Sensor s) {
  std::vector<Vec3> v;
  v.reserve(samples.size());
  for (const Sample& x : samples) {
    if (x.has(channelOf(s))) v.push_back(x.vec(s));
  }
  return v;
}

std::vector<GivenCalibration> givenCalibrations(const ParamsFile& params, const std::string& path) {
  std::vector<GivenCalibration> out;
  const std::string file = std::filesystem::path(path).filename().string();
  for (Sensor s : {Sensor::accel, Sensor::mag}) {
    if (const SensorParams* p = params.ellipsoid(s)) {
      out.push_back({file + (p->method.empty() ? std::string() : " (" + p->method + ")"), s, p->cal.ellipsoid()});
    }
  }
  return out;
}

std::string addGivenCalibrations(const std::vector<std::string>& paths, CalibrateSettings& settings) {
  for (const std::string& path : paths) {
    auto p = readParamsFile(path);
    if (!p) return p.error();
    for (GivenCalibration& g : givenCalibrations(p.value(), path)) settings.given.push_back(std::move(g));
  }
  return {};
}

std::string splitTrainValid(double fraction, std::span<const Sample>& train,
                            std::optional<std::span<const Sample>>& valid) {
  const auto k = static_cast<std::size_t>(std::llround(fraction * static_cast<double>(train.size())));
  if (k < 2 || train.size() - k < 2) {
    std::ostringstream why;
    why << "--split " << fraction << " of " << train.size() << " samples leaves " << k << " for training and "
        << train.size() - k << " for validation: both need 2 or more";
    return why.str();
  }
  valid = train.subspan(k);
  train = train.first(k);
  return {};
}

Mat3 part7Check(const Mat3& atilde, const Mat3& D_true, double magnitude, bool aligned) {
  const Mat3 adist = magnitude * D_true;
  Mat3 at = atilde;
  if (aligned) {
    // Atilde·Adist = R·S (polar): R = U·Vᵀ from its SVD; Rᵀ·Atilde is the fit in the truth's frame.
    const Eigen::JacobiSVD<Mat3> svd(atilde * adist, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Mat3 R = svd.matrixU() * svd.matrixV().transpose();
    if (R.determinant() < 0.0) {  // a reflection: keep a proper rotation (flip the weakest axis)
      Mat3 U = svd.matrixU();
      U.col(2) = -U.col(2);
      R = U * svd.matrixV().transpose();
    }
    at = R.transpose() * atilde;
  }
  return adist * at - Mat3::Identity();
}

CalibrationReport runCalibration(std::span<const Sample> train,
                                 std::optional<std::span<const Sample>> valid,
                                 const SensorTruthFile* truth, const CalibrateSettings& settings) {
  CalibrationReport report;
  std::optional<OnlineRun> online;
  std::optional<OnlineHistory> accel_history, mag_history;
  if (std::find(settings.methods.begin(), settings.methods.end(), EllipsoidMethod::online) !=
      settings.methods.end()) {
    OnlineSettings os;
    os.accel_radius = 1.0;
    os.mag_radius = settings.field_uT.value_or(1.0);
    os.rate_hz = settings.rate_hz;
    os.forgetting_time_s = settings.forgetting_time_s;
    const OnlineObserver trace =
        settings.trace != nullptr ? onlineTrace(*settings.trace, settings.trace_every) : OnlineObserver{};
    // Every restart, and the last accepted estimate before it (the result when the estimator
    // restarted after its acceptance and was not accepted again).
    const auto watch = [](std::optional<OnlineHistory>& h, const OnlineEllipsoid& e, std::int64_t t_ns) {
      if (!h) h.emplace();
      if (e.counters().restarts != h->seen_restarts) {
        h->seen_restarts = e.counters().restarts;
        if (e.lastRestart()) h->restarts.push_back(*e.lastRestart());
      }
      if (e.revision() != h->seen_revision) {
        h->seen_revision = e.revision();
        if (e.estimate().state == OnlineState::calibrated) {
          if (auto f = e.fit()) {
            h->accepted = f.value();
            h->accepted_t_ns = t_ns;
          }
        }
      }
    };
    online = runOnline(train, os, [&](std::size_t i, const Sample& s, const OnlineRun& run) {
      if (run.accel) watch(accel_history, *run.accel, s.t_ns);
      if (run.mag) watch(mag_history, *run.mag, s.t_ns);
      if (trace) trace(i, s, run);
    });
    if (online->gyro) {
      GyroEstimate e = online->gyro->estimate();
      const GyroVerdict verdict = gyroVerdict(e, GyroGate{});
      std::optional<GyroTemperatureEstimate> temp;
      GyroTemperatureCounters tc;
      if (online->gyro_temp && online->gyro_temp->estimate().referenced) {
        e.bias_dps = calibrationOf(e, &*online->gyro_temp).gyro_bias_dps;  // raw bias at T0
        temp = online->gyro_temp->estimate();
        tc = online->gyro_temp->counters();
      }
      report.gyro = GyroReport{e, temp, tc, online->gyro->counters(), verdict};
    }
  }
  for (Sensor sensor : settings.sensors) {
    SensorReport sr;
    sr.sensor = sensor;
    if (sensor == Sensor::mag && settings.field_uT) {
      sr.radius = *settings.field_uT;
      sr.radius_unit = "uT";
    } else if (sensor == Sensor::mag) {
      sr.radius_unit = "field units";
    } else {
      sr.radius_unit = "g";
    }
    const std::vector<Vec3> m = vectorsOf(train, sensor);
    std::vector<Vec3> mv;
    if (valid) mv = vectorsOf(*valid, sensor);
    // A validation file without this sensor's columns validates nothing (not a mean of 0).
    const bool validated = mv.size() >= 2;
    sr.raw_train = normStats(m);
    if (validated) sr.raw_valid = normStats(mv);
    const std::optional<sim::SensorTruth>* t = nullptr;
    if (truth != nullptr) t = sensor == Sensor::accel ? &truth->accel : &truth->mag;
    if (t != nullptr && t->has_value()) {
      sr.lab_scale = (**t).v_world.norm();
    } else if (sr.radius_unit == unit(sensor)) {
      sr.lab_scale = sr.radius;
    }

    for (EllipsoidMethod method : settings.methods) {
      MethodResult mr;
      mr.method = method;
      EllipsoidFitOptions opt;
      opt.radius = sr.radius;
      opt.lab_iterations = settings.lab_iterations;
      opt.naive_percentile = settings.naive_percentile;
      opt.keep_weak = true;  // the lab's numbers on every file, with the warning where they are weak
      Result<EllipsoidFit, FitError> fit =
          Unexpected{FitError{FitError::Code::too_few_samples, "no samples of this sensor"}};
      bool online_refused = false;
      if (method == EllipsoidMethod::online) {
        const auto& est = sensor == Sensor::accel ? online->accel : online->mag;
        if (est) {
          // Only an accepted estimate is a calibration: one that has not passed the coverage and
          // uncertainty gates is reported as a failure with the estimator's reason, so --out
          // never writes it over a good file.
          const OnlineEstimate& e = est->estimate();
          sr.online = sensor == Sensor::accel ? accel_history : mag_history;
          const OnlineHistory* h = sr.online ? &*sr.online : nullptr;
          if (e.state == OnlineState::calibrated) {
            fit = est->fit();
            if (fit) fit.value().residual_rms = residualRms(m, fit.value().cal);
          } else if (h != nullptr && h->accepted && !h->restarts.empty() &&
                     h->restarts.back().t_ns >= h->accepted_t_ns) {
            // Restarted after an acceptance and not accepted since: the last accepted calibration
            // stays the result (as the service keeps it published), said so.
            fit = *h->accepted;
            fit.value().residual_rms = residualRms(m, fit.value().cal);
            const RestartEvent& r = h->restarts.back();
            char buf[160];
            std::snprintf(buf, sizeof buf, "accepted at t = %.3f s; the estimator restarted at t = %.3f s (%s)",
                          static_cast<double>(h->accepted_t_ns) * 1e-9, static_cast<double>(r.t_ns) * 1e-9,
                          name(r.cause));
            mr.note = std::string(buf) + " and has not been accepted since (now " + name(e.state) + ")";
          } else {
            online_refused = true;
            fit = Unexpected{FitError{FitError::Code::no_convergence,
                                      std::string("online: not calibrated (") + name(e.state) +
                                          "): " + e.reason}};
          }
        }
      } else {
        fit = fitEllipsoid(m, method, opt);
      }
      if (method == EllipsoidMethod::online) {
        const auto& est = sensor == Sensor::accel ? online->accel : online->mag;
        if (est) mr.coverage = est->estimate().coverage;  // the estimator's own, refused or not
      }
      if (!fit) {
        mr.status = online_refused ? MethodStatus::refused : statusOf(fit.error().code);
        mr.error = fit.error().message;
      } else {
        mr.fit = fit.value();
        if (method != EllipsoidMethod::online) {
          mr.coverage = mr.fit->coverage.fraction;
          mr.coverage_missing = mr.fit->coverage.missing;
          mr.warning = mr.fit->warning;
          if (mr.note.empty()) mr.note = mr.fit->note;
        }
        mr.train = normStats(m, mr.fit->cal);
        if (validated) mr.valid = normStats(mv, mr.fit->cal);
        if (t != nullptr && t->has_value()) {
          const sim::SensorTruth& truth_s = **t;
          mr.bias_error = biasError(mr.fit->cal.b, truth_s.b);
          mr.matrix_error =
              rotationFreeMatrixError(mr.fit->cal.atilde(), truth_s.D, truth_s.v_world.norm());
          mr.part7_check = part7Check(mr.fit->cal.atilde(), truth_s.D, truth_s.v_world.norm(), false);
          mr.part7_aligned = part7Check(mr.fit->cal.atilde(), truth_s.D, truth_s.v_world.norm(), true);
        }
      }
      sr.methods.push_back(std::move(mr));
    }
    for (const GivenCalibration& g : settings.given) {
      if (g.sensor != sensor || m.empty()) continue;
      GivenResult gr;
      gr.given = g;
      if (g.cal.radius > 0.0) gr.scale = sr.radius / g.cal.radius;
      const EllipsoidCalibration cal = gr.scaled();
      gr.train = normStats(m, cal);
      if (validated) gr.valid = normStats(mv, cal);
      const DirectionCoverage c = directionCoverage(m, cal.A, cal.b);
      gr.coverage = c.fraction;
      gr.coverage_missing = c.missing;
      if (t != nullptr && t->has_value()) {
        const sim::SensorTruth& truth_s = **t;
        gr.bias_error = biasError(cal.b, truth_s.b);
        gr.matrix_error = rotationFreeMatrixError(cal.atilde(), truth_s.D, truth_s.v_world.norm());
      }
      sr.given.push_back(std::move(gr));
    }
    report.sensors.push_back(std::move(sr));
  }
  return report;
}

namespace {

void printRow(std::ostream& out, const char* label, const NormStats& train,
              const std::optional<NormStats>& valid, const std::optional<double>& coverage,
              const std::optional<double>& bias_error, const std::optional<double>& matrix_error) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "  %-8s %12.6f %12.6f", label, train.mean, train.std);
  out << buf;
  if (valid) {
    std::snprintf(buf, sizeof buf, " %12.6f %12.6f", valid->mean, valid->std);
  } else {
    std::snprintf(buf, sizeof buf, " %12s %12s", "-", "-");
  }
  out << buf;
  if (coverage) {
    std::snprintf(buf, sizeof buf, " %9.0f", 100.0 * *coverage);
  } else {
    std::snprintf(buf, sizeof buf, " %9s", "-");
  }
  out << buf;
  if (bias_error) {
    std::snprintf(buf, sizeof buf, " %12.6f %12.6f", *bias_error, matrix_error.value_or(0.0));
    out << buf;
  }
  out << '\n';
}

}  // namespace

void printTable(std::ostream& out, const CalibrationReport& report, bool show_matrices) {
  for (const SensorReport& s : report.sensors) {
    const bool has_truth = !s.methods.empty() && s.methods.front().bias_error.has_value();
    out << name(s.sensor) << ": norm of the raw vectors in " << unit(s.sensor)
        << ", of the corrected vectors in " << s.radius_unit << " (std with N-1)\n";
    char buf[256];
    std::snprintf(buf, sizeof buf, "  %-8s %12s %12s %12s %12s %9s", "method", "train mean",
                  "train std", "valid mean", "valid std", "cover [%]");
    out << buf;
    if (has_truth) {
      std::string bias_head = std::string("|db| [") + unit(s.sensor) + "]";
      std::snprintf(buf, sizeof buf, " %12s %12s", bias_head.c_str(), "|dA| (rel)");
      out << buf;
    }
    out << '\n';
    printRow(out, "raw", s.raw_train, s.raw_valid, std::nullopt, std::nullopt, std::nullopt);
    for (const MethodResult& m : s.methods) {
      if (!m.fit) {
        out << "  " << name(m.method) << ": " << name(m.status) << ": " << m.error << '\n';
        continue;
      }
      printRow(out, name(m.method), m.train, m.valid, m.coverage, m.bias_error, m.matrix_error);
      if (!m.note.empty()) out << "    (" << name(m.method) << ": " << m.note << ")\n";
      if (!m.warning.empty()) out << "    (" << name(m.method) << ": warning, weak fit: " << m.warning << ")\n";
      if (show_matrices) {
        const Mat3 at = m.fit->cal.atilde();
        const Vec3 bt = m.fit->cal.btilde();
        for (int i = 0; i < 3; ++i) {
          std::snprintf(buf, sizeof buf, "    %-14s %12.6g %12.6g %12.6g   %-8s %12.6g\n", i == 0 ? "Atilde" : "",
                        at(i, 0), at(i, 1), at(i, 2), i == 0 ? "Btilde" : "", bt(i));
          out << buf;
        }
        if (s.lab_scale && std::abs(*s.lab_scale - 1.0) > 1e-12) {
          // The lab fits data divided by the vector's length first: its Atilde is this one times it.
          const Mat3 lab = at * *s.lab_scale;
          for (int i = 0; i < 3; ++i) {
            std::snprintf(buf, sizeof buf, "    %-14s %12.6g %12.6g %12.6g\n", i == 0 ? "Atilde (lab)" : "", lab(i, 0),
                          lab(i, 1), lab(i, 2));
            out << buf;
          }
          std::snprintf(buf, sizeof buf, "    (the lab's Atilde: data in units of |v| = %.6g %s, Btilde the same)\n",
                        *s.lab_scale, unit(s.sensor));
          out << buf;
        }
      }
      if (m.part7_check && m.part7_aligned) {
        for (int i = 0; i < 3; ++i) {
          const Mat3& c = *m.part7_check;
          const Mat3& r = *m.part7_aligned;
          std::snprintf(buf, sizeof buf, "    %-14s %10.5f %10.5f %10.5f   %-15s %10.5f %10.5f %10.5f\n",
                        i == 0 ? "Adist*Atilde-I" : "", c(i, 0), c(i, 1), c(i, 2), i == 0 ? "R-aligned" : "",
                        r(i, 0), r(i, 1), r(i, 2));
          out << buf;
        }
      }
    }
    for (const GivenResult& g : s.given) {
      printRow(out, "params", g.train, g.valid, g.coverage, g.bias_error, g.matrix_error);
      out << "    (params: " << g.given.label;
      if (g.scale != 1.0) out << ", corrected norms scaled by " << g.scale << " to the radius " << s.radius << " " << s.radius_unit;
      out << ")\n";
    }
  }
  if (std::any_of(report.sensors.begin(), report.sensors.end(), [](const SensorReport& s) {
        return std::any_of(s.methods.begin(), s.methods.end(), [](const MethodResult& m) { return m.part7_check.has_value(); });
      })) {
    out << "Adist*Atilde-I: the lab's Part 7 check, Adist = |v_true| D_true (the truth's distortion for a vector of "
           "length 1, so the ideal is 0 in any unit); it holds the rotation a tumble cannot see. R-aligned: the "
           "same with the fit turned by that rotation (Atilde Adist = R S, S symmetric), 0 up to the noise.\n";
  }
  printRestarts(out, report);
  if (report.gyro) {
    const GyroEstimate& g = report.gyro->estimate;
    char buf[256];
    out << "gyro (online filter: attitude, bias, scale; true rate = (reading - bias) / scale)\n";
    std::snprintf(buf, sizeof buf, "  bias  [deg/s] %10.5f %10.5f %10.5f   std %8.5f %8.5f %8.5f\n",
                  g.bias_dps(0), g.bias_dps(1), g.bias_dps(2), g.bias_std_dps(0), g.bias_std_dps(1),
                  g.bias_std_dps(2));
    out << buf;
    std::snprintf(buf, sizeof buf, "  scale [1]     %10.5f %10.5f %10.5f   std %8.5f %8.5f %8.5f\n",
                  g.scale(0), g.scale(1), g.scale(2), g.scale_std(0), g.scale_std(1), g.scale_std(2));
    out << buf;
    if (const auto& t = report.gyro->temperature) {
      std::snprintf(buf, sizeof buf,
                    "  temperature: bias(T) = bias + slope (T - %.2f C), T seen %.2f..%.2f C\n"
                    "  slope [deg/s/C] %10.5f %10.5f %10.5f   std %8.5f %8.5f %8.5f\n",
                    t->ref_c, t->temp_min_c, t->temp_max_c, t->slope_dps_per_c(0), t->slope_dps_per_c(1),
                    t->slope_dps_per_c(2), t->slope_std_dps_per_c(0), t->slope_std_dps_per_c(1),
                    t->slope_std_dps_per_c(2));
      out << buf;
    }
    out << "  " << name(report.gyro->verdict.state) << ": " << report.gyro->verdict.reason << '\n';
  }
}

void printRestarts(std::ostream& out, const CalibrationReport& report) {
  for (const SensorReport& s : report.sensors) {
    if (!s.online || s.online->restarts.empty()) continue;
    const auto& rs = s.online->restarts;
    out << name(s.sensor) << " online: " << rs.size() << (rs.size() == 1 ? " restart" : " restarts") << '\n';
    for (std::size_t i = 0; i < rs.size() && i < kListedRestarts; ++i) {
      char t[40];
      std::snprintf(t, sizeof t, "%.3f", static_cast<double>(rs[i].t_ns) * 1e-9);
      out << "  t = " << t << " s (" << name(rs[i].cause) << "): " << rs[i].reason << '\n';
    }
    if (rs.size() > kListedRestarts) out << "  ... and " << rs.size() - kListedRestarts << " more\n";
  }
}

namespace {
Json gyroJson(const GyroReport& g) {
  Json j = {{"bias", toJson(g.estimate.bias_dps)},
          {"bias_std", toJson(g.estimate.bias_std_dps)},
          {"scale", toJson(g.estimate.scale)},
          {"scale_std", toJson(g.estimate.scale_std)},
          {"model", "true rate = (reading - bias) / scale, per axis, deg/s"},
          {"predictions", g.counters.predictions},
          {"state", name(g.verdict.state)},
          {"reason", g.verdict.reason}};
  if (const auto& t = g.temperature) {
    // bias is the raw gyro's at ref_c; the model string says how the temperature enters.
    j["model"] = "true rate = (reading - (bias + temperature.slope (T - temperature.ref_c))) / scale, per axis, deg/s";
    j["temperature"] = {{"ref_c", t->ref_c},
                        {"slope", toJson(t->slope_dps_per_c)},
                        {"slope_std", toJson(t->slope_std_dps_per_c)},
                        {"slope_unit", "deg/s per degC"},
                        {"range_c", Json::array({t->temp_min_c, t->temp_max_c})},
                        {"pairs",
                         {{"still", g.temperature_counters.still_pairs},
                          {"filter", g.temperature_counters.filter_pairs},
                          {"applied", g.temperature_counters.applied},
                          {"rejected", g.temperature_counters.rejected_gate + g.temperature_counters.rejected_nonfinite +
                                           g.temperature_counters.rejected_numerical}}}};
  }
  return j;
}
}  // namespace

Json reportJson(const CalibrationReport& report) {
  Json j;
  j["format"] = "imucal.calibration-report/1";
  for (const SensorReport& s : report.sensors) {
    Json e;
    e["radius"] = s.radius;
    e["radius_unit"] = s.radius_unit;
    if (s.lab_scale) e["lab_scale"] = *s.lab_scale;
    e["raw"] = {{"train", normStatsJson(s.raw_train)}};
    if (s.raw_valid) e["raw"]["valid"] = normStatsJson(*s.raw_valid);
    for (const MethodResult& m : s.methods) {
      Json r;
      r["status"] = name(m.status);
      r["reason"] = m.error;  // why it was refused or failed; "" when ok
      if (!m.fit) {
        r["error"] = m.error;  // the same text (kept for readers of imucal 0.2's reports)
      } else {
        r["A"] = toJson(m.fit->cal.A);
        r["b"] = toJson(m.fit->cal.b);
        r["Atilde"] = toJson(m.fit->cal.atilde());
        r["Btilde"] = toJson(m.fit->cal.btilde());
        if (s.lab_scale) r["Atilde_lab"] = toJson(Mat3(m.fit->cal.atilde() * *s.lab_scale));
        r["residual_rms"] = m.fit->residual_rms;
        r["iterations"] = m.fit->iterations;
        r["train"] = normStatsJson(m.train);
        if (m.valid) r["valid"] = normStatsJson(*m.valid);
        if (m.bias_error) r["bias_error"] = *m.bias_error;
        if (m.matrix_error) r["matrix_error"] = *m.matrix_error;
        // The lab's Part 7 check Adist·Atilde − I (Adist = |v_true|·D_true), and R-aligned.
        if (m.part7_check) r["part7_check"] = toJson(*m.part7_check);
        if (m.part7_aligned) r["part7_check_aligned"] = toJson(*m.part7_aligned);
      }
      // The coverage of the training directions [0, 1], the faces it lacks, and the warning of a
      // weak fit ("" when the data determine it).
      if (m.coverage) r["coverage"] = *m.coverage;
      if (m.fit && m.method != EllipsoidMethod::online) r["coverage_missing"] = m.coverage_missing;
      if (m.fit) r["warning"] = m.warning;
      if (!m.note.empty()) r["note"] = m.note;
      if (m.method == EllipsoidMethod::online && s.online) {
        Json events = Json::array();
        for (const RestartEvent& x : s.online->restarts) {
          events.push_back({{"t", static_cast<double>(x.t_ns) * 1e-9}, {"cause", name(x.cause)}, {"reason", x.reason}});
        }
        r["restarts"] = events;  // every restart of the estimator: t [s], cause, reason
      }
      e["methods"][name(m.method)] = r;
    }
    if (!s.given.empty()) {
      Json given = Json::array();
      for (const GivenResult& g : s.given) {
        Json r = {{"label", g.given.label}, {"A", toJson(g.given.cal.A)}, {"b", toJson(g.given.cal.b)},
                  {"radius", g.given.cal.radius}, {"norm_scale", g.scale}, {"train", normStatsJson(g.train)}};
        if (g.valid) r["valid"] = normStatsJson(*g.valid);
        if (g.coverage) r["coverage"] = *g.coverage;
        r["coverage_missing"] = g.coverage_missing;
        if (g.bias_error) r["bias_error"] = *g.bias_error;
        if (g.matrix_error) r["matrix_error"] = *g.matrix_error;
        given.push_back(r);
      }
      e["given"] = given;  // calibrate --params: each given calibration on these data
    }
    j[name(s.sensor)] = e;
  }
  if (report.gyro) j["gyro"] = gyroJson(*report.gyro);
  return j;
}


Json paramsJson(const CalibrationReport& report, const hw::DropCounts& drops) {
  Json j = newParamsDocument();
  for (const SensorReport& s : report.sensors) {
    if (const EllipsoidFit* fit = report.chosen(s.sensor)) {
      j[name(s.sensor)] = paramsEntry(*fit, drops);
      j[name(s.sensor)]["radius_unit"] = s.radius_unit;  // "g", "uT" or "field units" (params_file.hpp)
      j[name(s.sensor)]["raw_norm"] = normStatsJson(s.raw_train);  // of the training readings (docs/formats.md)
    }
  }
  // Only what passed the gate, as the service publishes only what it accepted.
  if (report.gyro && report.gyro->verdict.state == OnlineState::calibrated) j["gyro"] = gyroJson(*report.gyro);
  return j;
}

}  // namespace imucal::app
