#include "trace_file.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <istream>
#include <limits>
#include <map>
#include <optional>
#include <string_view>

namespace imucal::app::report {

namespace {

std::vector<std::string_view> splitFields(std::string_view line) {
  std::vector<std::string_view> f;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i) {
    if (i == line.size() || line[i] == ',') {
      std::string_view v = line.substr(start, i - start);
      while (!v.empty() && (v.front() == ' ' || v.front() == '\t')) v.remove_prefix(1);
      while (!v.empty() && (v.back() == ' ' || v.back() == '\t' || v.back() == '\r')) v.remove_suffix(1);
      f.push_back(v);
      start = i + 1;
    }
  }
  return f;
}

std::string stripCr(std::string s) {
  if (!s.empty() && s.back() == '\r') s.pop_back();
  return s;
}

bool isBlank(const std::string& s) { return s.find_first_not_of(" \t\r,") == std::string::npos; }

}  // namespace

bool isTraceHeader(const std::string& line) {
  bool sensor = false;
  bool state = false;
  for (std::string_view f : splitFields(line)) {
    sensor = sensor || f == "sensor";
    state = state || f == "state";
  }
  return sensor && state;
}

std::string firstDataLine(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  for (int n = 0; n < 1000 && std::getline(in, line); ++n) {
    line = stripCr(line);
    if (isBlank(line) || line.front() == '#') continue;
    return line;
  }
  return {};
}

Result<std::vector<TraceRow>, std::string> readTrace(std::istream& in, const std::string& where) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  std::vector<TraceRow> rows;
  std::map<std::string, std::size_t, std::less<>> col;
  std::string line;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    line = stripCr(line);
    if (isBlank(line) || line.front() == '#') continue;
    const std::vector<std::string_view> f = splitFields(line);
    const std::string at = where + ":" + std::to_string(line_no) + ": ";
    if (col.empty()) {
      if (!isTraceHeader(line)) {
        return Unexpected{at + "not an online trace: the header must name the columns t, "
                               "sensor, state, ... (as 'imucal calibrate --trace' writes them)"};
      }
      for (std::size_t i = 0; i < f.size(); ++i) col.emplace(std::string(f[i]), i);
      for (const char* need : {"t", "sensor", "state", "bx", "by", "bz", "bx_std", "by_std", "bz_std"}) {
        if (col.find(need) == col.end()) return Unexpected{at + "the trace header has no '" + need + "' column"};
      }
      continue;
    }
    auto num = [&](const char* name) -> Result<double, std::string> {
      const auto it = col.find(name);
      if (it == col.end() || it->second >= f.size() || f[it->second].empty()) return kNaN;
      const std::string_view v = f[it->second];
      double x = 0.0;
      const auto r = std::from_chars(v.data(), v.data() + v.size(), x);
      if (r.ec != std::errc{} || r.ptr != v.data() + v.size() || !std::isfinite(x)) {
        return Unexpected{at + "column " + name + ": '" + std::string(v) + "' is not a finite number"};
      }
      return x;
    };
    auto text = [&](const char* name) -> std::string {
      const auto it = col.find(name);
      return it == col.end() || it->second >= f.size() ? std::string() : std::string(f[it->second]);
    };
    TraceRow r;
    r.sensor = text("sensor");
    r.state = text("state");
    if (r.sensor != "accel" && r.sensor != "mag" && r.sensor != "gyro") {
      return Unexpected{at + "unknown sensor '" + r.sensor + "' (accel, mag or gyro)"};
    }
    if (r.isRestart()) {
      r.cause = text("cause");
      r.reason = text("reason");
      if (r.sensor == "gyro" || r.cause.empty()) {
        return Unexpected{at + "a restart row needs an accel or mag sensor and a cause"};
      }
    }
    auto t = num("t");
    if (!t) return Unexpected{t.error()};
    if (!std::isfinite(t.value())) return Unexpected{at + "no time"};
    r.t_s = t.value();
    const std::pair<const char*, double*> scalars[] = {
        {"samples", &r.samples}, {"coverage", &r.coverage}, {"noise_sigma", &r.noise_sigma}};
    for (const auto& [name, dst] : scalars) {
      auto v = num(name);
      if (!v) return Unexpected{v.error()};
      *dst = v.value();
    }
    static const char* const kB[3] = {"bx", "by", "bz"};
    static const char* const kBs[3] = {"bx_std", "by_std", "bz_std"};
    static const char* const kS[3] = {"sx", "sy", "sz"};
    static const char* const kSs[3] = {"sx_std", "sy_std", "sz_std"};
    static const char* const kA[9] = {"A00", "A01", "A02", "A10", "A11", "A12", "A20", "A21", "A22"};
    for (int i = 0; i < 3; ++i) {
      for (const auto& [name, dst] : {std::pair{kB[i], &r.b[i]}, std::pair{kBs[i], &r.b_std[i]},
                                      std::pair{kS[i], &r.s[i]}, std::pair{kSs[i], &r.s_std[i]}}) {
        auto v = num(name);
        if (!v) return Unexpected{v.error()};
        *dst = v.value();
      }
    }
    for (int i = 0; i < 9; ++i) {
      auto v = num(kA[i]);
      if (!v) return Unexpected{v.error()};
      r.A[static_cast<std::size_t>(i)] = v.value();
    }
    rows.push_back(std::move(r));
  }
  if (col.empty()) return Unexpected{where + ": empty: no trace header"};
  if (rows.empty()) return Unexpected{where + ": the trace has a header but no rows"};
  return rows;
}

Result<std::vector<TraceRow>, std::string> readTraceFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Unexpected{path + ": cannot open"};
  return readTrace(in, path);
}

}  // namespace imucal::app::report
