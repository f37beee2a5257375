#include "online_trace.hpp"

#include <array>
#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

namespace imucal::app {

namespace {

void traceHeader(std::ostream& out) {
  bool first = true;
  for (const CsvColumn& c : traceColumns()) {
    out << (first ? "" : ",") << c.name;
    first = false;
  }
  out << '\n';
}

/// The restart row of an ellipsoid sensor: t, sensor, "restart", samples applied, the cause and
/// the reason (its commas and line breaks replaced, so it stays one CSV field).
void traceRestart(std::ostream& out, double t_s, const char* sensor, const OnlineEllipsoid& e) {
  const RestartEvent& r = *e.lastRestart();
  std::string reason = r.reason;
  for (char& c : reason) {
    if (c == ',') c = ';';
    if (c == '\n' || c == '\r') c = ' ';
  }
  out << t_s << ',' << sensor << ",restart," << e.counters().applied << ",,,,,,,,,,,,,,,,,,,,,,,," << name(r.cause)
      << ',' << reason << '\n';
}

void traceEllipsoid(std::ostream& out, double t_s, const char* sensor, const OnlineEllipsoid& e) {
  const OnlineEstimate& s = e.estimate();
  out << t_s << ',' << sensor << ',' << name(s.state) << ',' << e.counters().applied << ',' << s.coverage << ','
      << s.noise_sigma;
  for (int i = 0; i < 3; ++i) out << ',' << s.cal.b(i);
  for (int i = 0; i < 3; ++i) out << ',' << s.bias_std(i);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out << ',' << s.cal.A(i, j);
  }
  out << ",,,,,,,,\n";
}

void traceGyro(std::ostream& out, double t_s, const GyroFilter& g) {
  const GyroEstimate s = g.estimate();
  out << t_s << ",gyro," << (s.initialised ? "estimating" : "collecting") << ','
      << g.counters().predictions << ",,";
  for (int i = 0; i < 3; ++i) out << ',' << s.bias_dps(i);
  for (int i = 0; i < 3; ++i) out << ',' << s.bias_std_dps(i);
  out << ",,,,,,,,,";
  for (int i = 0; i < 3; ++i) out << ',' << s.scale(i);
  for (int i = 0; i < 3; ++i) out << ',' << s.scale_std(i);
  out << ",,\n";
}

}  // namespace

std::vector<CsvColumn> traceColumns() {
  const std::string u = "sensor unit (accel g, mag uT or field units, gyro deg/s)";
  std::vector<CsvColumn> c{{"t", "s"}, {"sensor", ""}, {"state", ""}, {"samples", "count"}, {"coverage", "1"},
                           {"noise_sigma", u}};
  for (const char* n : {"bx", "by", "bz", "bx_std", "by_std", "bz_std"}) c.push_back({n, u});
  for (const char* n : {"A00", "A01", "A02", "A10", "A11", "A12", "A20", "A21", "A22"}) c.push_back({n, "1"});
  for (const char* n : {"sx", "sy", "sz", "sx_std", "sy_std", "sz_std"}) c.push_back({n, "1"});
  c.push_back({"cause", ""});
  c.push_back({"reason", ""});
  return c;
}

const char* const kTraceNotes =
    "imucal online trace: per sensor every K samples; *_std are 1-sigma standard deviations. A row "
    "with state 'restart' is an estimator restart at that sample: its cause (gate_run, change, "
    "diverged) and reason (commas as ';')";

OnlineObserver onlineTrace(std::ostream& out, std::size_t every) {
  traceHeader(out);
  // Restarts are written at the sample they happen on, whatever `every` is.
  return [&out, every, seen = std::array<std::uint64_t, 2>{}](std::size_t i, const Sample& s,
                                                                const OnlineRun& run) mutable {
    const double t_s = static_cast<double>(s.t_ns) * 1e-9;
    if (run.accel && run.accel->counters().restarts != seen[0]) {
      seen[0] = run.accel->counters().restarts;
      if (run.accel->lastRestart()) traceRestart(out, t_s, "accel", *run.accel);
    }
    if (run.mag && run.mag->counters().restarts != seen[1]) {
      seen[1] = run.mag->counters().restarts;
      if (run.mag->lastRestart()) traceRestart(out, t_s, "mag", *run.mag);
    }
    if ((i + 1) % every != 0) return;
    if (run.accel) traceEllipsoid(out, t_s, "accel", *run.accel);
    if (run.mag) traceEllipsoid(out, t_s, "mag", *run.mag);
    if (run.gyro) traceGyro(out, t_s, *run.gyro);
  };
}

}  // namespace imucal::app
