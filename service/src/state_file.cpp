#include <imucal/service/state_file.hpp>
#include <imucal/service/text.hpp>  // checkSensorId

#include <imucal/service/json_guard.hpp>
#include <imucal/service/state_compact.hpp>
#include <imucal/service/shard.hpp>  // fnv1a64, the checksum
#include "state_doc.hpp"
#include <imucal/version.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string_view>
#include <unordered_set>
#include <utility>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

namespace imucal::service {

namespace {

using json = nlohmann::json;

// --- writing ------------------------------------------------------------------------------

template <class M>
json mat(const M& m) {
  json a = json::array();
  for (Eigen::Index i = 0; i < m.size(); ++i) a.push_back(m.data()[i]);  // column-major
  return a;
}
json vec3(const Vec3& v) { return json::array({v(0), v(1), v(2)}); }
/// Row-major 3×3 (as the params file).
json mat3(const Mat3& m) {
  return json::array({vec3(m.row(0).transpose()), vec3(m.row(1).transpose()), vec3(m.row(2).transpose())});
}
json quat(const Quat& q) { return json::array({q.w(), q.x(), q.y(), q.z()}); }

json calJson(const EllipsoidCalibration& c) { return {{"A", mat3(c.A)}, {"b", vec3(c.b)}, {"radius", c.radius}}; }

json estimateJson(const CalibrationEstimate& e) {
  const Calibration& c = e.cal;
  return {{"cal", calJson(c.ellipsoid())},
          {"b_std", vec3(c.b_std)},
          {"A_std", mat3(c.A_std)},
          {"gyro_bias_dps", vec3(c.gyro_bias_dps)},
          {"gyro_bias_std_dps", vec3(c.gyro_bias_std_dps)},
          {"gyro_scale", vec3(c.gyro_scale)},
          {"gyro_scale_std", vec3(c.gyro_scale_std)},
          {"gyro_temp_ref_c", c.gyro_temp_ref_c},
          {"gyro_temp_slope_dps_per_c", vec3(c.gyro_temp_slope_dps_per_c)},
          {"gyro_temp_slope_std_dps_per_c", vec3(c.gyro_temp_slope_std_dps_per_c)},
          {"coverage", e.quality.coverage},
          {"residual", e.quality.residual},
          {"samples", e.quality.samples},
          {"stamp_ns", e.stamp_ns}};
}

json acceptedJson(const Accepted& a) {
  return {{"valid", a.valid}, {"version", a.version}, {"current", a.current}, {"estimate", estimateJson(a.est)}};
}

json countersJson(const OnlineCounters& c) {
  return {{"applied", c.applied},       {"rejected_nonfinite", c.rejected_nonfinite},
          {"rejected_still", c.rejected_still}, {"rejected_gate", c.rejected_gate},
          {"solves", c.solves},         {"failed_solves", c.failed_solves},
          {"restarts", c.restarts},     {"drift_refreshes", c.drift_refreshes}};
}

/// Vectors as one flat array of triples.
json triples(const std::vector<Vec3>& vs) {
  json a = json::array();
  for (const Vec3& v : vs) {
    a.push_back(v(0));
    a.push_back(v(1));
    a.push_back(v(2));
  }
  return a;
}

// --- the latest restart of an ellipsoid (issue 18), "last_restart": null or
//     {"t_ns": stamp, "cause": "gate_run" | "change" | "diverged", "reason": text}

/// A restart reason is at most this long [bytes].
constexpr std::size_t kMaxRestartReasonBytes = 1024;

/// Why `reason` cannot be a restart reason (longer than kMaxRestartReasonBytes, not valid UTF-8 or
/// with a control character: text.hpp's rule, terminalSafe() would change it), or nothing.
std::optional<std::string> restartReasonProblem(const std::string& reason) {
  if (reason.size() > kMaxRestartReasonBytes) {
    return "longer than " + std::to_string(kMaxRestartReasonBytes) + " bytes (" + std::to_string(reason.size()) + ")";
  }
  if (terminalSafe(reason) != reason) return "not valid UTF-8 text without control characters: " + printableBytes(reason, 80);
  return std::nullopt;
}

json restartJson(const std::optional<RestartEvent>& r) {
  if (!r) return nullptr;
  return {{"t_ns", r->t_ns}, {"cause", name(r->cause)}, {"reason", r->reason}};
}

json ellipsoidJson(const OnlineEllipsoidState& s) {
  const json ring = triples(s.ring);
  const OnlineEstimate& e = s.estimate;
  json j = {{"initialised", s.initialised},
          {"start", triples(s.start)},
          {"origin", vec3(s.origin)},
          {"scale", s.scale},
          {"moments", s.moments},
          {"gated_in_a_row", s.gated_in_a_row},
          {"undetermined", s.undetermined},
          {"direction_spread", s.direction_spread},
          {"weight_sum", s.weight_sum},
          {"last_t_ns", s.last_t_ns},
          {"have_t", s.have_t},
          {"since_solve", s.since_solve},
          {"ring", ring},
          {"ring_head", s.ring_head},
          {"sum_recent", vec3(s.sum_recent)},
          {"sum_older", vec3(s.sum_older)},
          {"cells", s.cells},
          {"have_estimate", s.have_estimate},
          {"theta", mat(s.theta)},
          {"s2_last", s.s2_last},
          {"v_last", mat(s.v_last)},
          {"gate_fast_sq", s.gate_fast_sq},
          {"s2_sensor", s.s2_sensor},
          {"change_cusum", s.change_cusum},
          {"drift", {{"e", s.drift_e}, {"g", s.drift_g}, {"var", s.drift_var}}},
          {"estimate",
           {{"state", static_cast<int>(e.state)},
            {"cal", calJson(e.cal)},
            {"covariance", mat(e.covariance)},
            {"bias_std", vec3(e.bias_std)},
            {"noise_sigma", e.noise_sigma},
            {"coverage", e.coverage},
            {"samples", e.samples},
            {"reason", e.reason}}},
          {"counters", countersJson(s.counters)},
          {"last_restart", restartJson(s.last_restart)}};
  if (s.change_suspect_t_ns) {
    // A change being confirmed (OnlineEllipsoidOptions::change_confirm); absent otherwise.
    j["change_check"] = {{"t_ns", *s.change_suspect_t_ns}, {"peak", s.change_peak},
                         {"window", s.change_window}, {"cells", s.change_cells}, {"fit", s.change_fit}};
  }
  return j;
}

json gyroJson(const GyroFilterState& s) {
  const GyroFilterOptions& o = s.options;
  const GyroFilterCounters& c = s.counters;
  return {{"options",
           {{"gyro_noise_dps", o.gyro_noise_dps},
            {"accel_direction_std_rad", o.accel_direction_std_rad},
            {"mag_direction_std_rad", o.mag_direction_std_rad},
            {"accel_direction_floor_rad", o.accel_direction_floor_rad},
            {"mag_direction_floor_rad", o.mag_direction_floor_rad},
            {"use_mag", o.use_mag},
            {"still_rate_hz", o.stillness.nominal_rate_hz},
            {"still_accel_std_max_g", o.stillness.accel_std_max_g}}},
          {"accel_cal", calJson(s.accel_cal)},
          {"mag_cal", calJson(s.mag_cal)},
          {"initialised", s.initialised},
          {"have_time", s.have_time},
          {"last_t_ns", s.last_t_ns},
          {"q_wb", quat(s.q_wb)},
          {"bias_dps", vec3(s.bias_dps)},
          {"scale", vec3(s.scale)},
          {"R_a", mat3(s.R_a)},
          {"R_m", mat3(s.R_m)},
          {"P", mat(s.P)},
          {"consider",
           {{"on", s.consider}, {"P_xc", mat(s.P_xc)}, {"C_accel", mat(s.C_accel)}, {"C_mag", mat(s.C_mag)}}},
          {"dip_sum", s.dip_sum},
          {"dip_n", s.dip_n},
          {"counters",
           json::array({c.samples, c.rejected_nonfinite, c.predictions, c.rejected_dt, c.accel_applied,
            c.accel_rejected_norm, c.accel_rejected_gate, c.mag_applied, c.mag_rejected_norm,
            c.mag_rejected_gate, c.still_bias_applied, c.zero_rate_applied, c.zero_rate_rejected_gate,
            c.rejected_numerical, c.attitude_resets, c.rejected_range})}};
}

json gyroTempJson(const GyroTemperatureState& s) {
  const GyroTemperatureOptions& o = s.options;
  const GyroTemperatureCounters& c = s.counters;
  return {{"options",
           {{"initial_bias_std_dps", o.initial_bias_std_dps},
            {"initial_slope_std_dps_per_c", o.initial_slope_std_dps_per_c},
            {"bias_walk_dps_per_sqrt_s", o.bias_walk_dps_per_sqrt_s},
            {"gate_chi2", o.gate_chi2},
            {"still_chunk_s", o.still_chunk_s},
            {"still_floor_dps", o.still_floor_dps},
            {"moving_interval_s", o.moving_interval_s},
            {"moving_min_s", o.moving_min_s},
            {"filter_pair_max_std_dps", o.filter_pair_max_std_dps}}},
          {"referenced", s.referenced},
          {"ref_c", s.ref_c},
          {"x", mat(s.x)},
          {"P", mat(s.P)},
          {"offset_dps", vec3(s.offset_dps)},
          {"have_time", s.have_time},
          {"last_t_ns", s.last_t_ns},
          {"temp_range_c", json::array({s.temp_min_c, s.temp_max_c})},
          {"counters",
           json::array({c.applied, c.rejected_nonfinite, c.rejected_gate, c.rejected_numerical, c.still_pairs,
                        c.filter_pairs, c.filter_uninformative})}};
}

json settingsJson(const OnlineSettings& s) {
  return {{"accel_radius", s.accel_radius},
          {"mag_radius", s.mag_radius},
          {"rate_hz", s.rate_hz},
          {"forgetting_time_s", s.forgetting_time_s},
          {"gyro_noise_dps", s.gyro_noise_dps}};
}

/// The first number of j that is not finite (nlohmann would write it as null, which no reader
/// takes back), as `path: inf`; path is extended while walking and restored.
std::optional<std::string> firstNonFinite(const json& j, std::string& path) {
  if (j.is_number_float()) {
    const double v = j.get<double>();
    if (std::isfinite(v)) return std::nullopt;
    return path + ": " + (std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf"));
  }
  const std::size_t n = path.size();
  if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i) {
      path += "[" + std::to_string(i) + "]";
      if (auto bad = firstNonFinite(j[i], path)) return bad;
      path.resize(n);
    }
  } else if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      path += (n == 0 ? "" : ".") + it.key();
      if (auto bad = firstNonFinite(*it, path)) return bad;
      path.resize(n);
    }
  }
  return std::nullopt;
}

// --- reading ------------------------------------------------------------------------------

/// A problem in the document at a path.
struct Bad {
  std::string what;
};

/// A field reader that knows where it is, for messages like `sensors[0].accepted.accel.version`.
class Node {
 public:
  Node(const json& j, std::string path) : j_(j), path_(std::move(path)) {}
  [[noreturn]] void fail(const std::string& m) const { throw Bad{(path_.empty() ? "document" : path_) + ": " + m}; }
  [[nodiscard]] Node at(const char* key) const {
    if (!j_.is_object()) fail("not an object");
    auto it = j_.find(key);
    if (it == j_.end()) Node(j_, sub(key)).fail("missing");
    return {*it, sub(key)};
  }
  [[nodiscard]] bool has(const char* key) const { return j_.is_object() && j_.contains(key); }
  [[nodiscard]] bool isNull() const { return j_.is_null(); }
  [[nodiscard]] Node at(std::size_t i) const {
    if (!j_.is_array()) fail("not an array");
    if (i >= j_.size()) fail("too short");
    return {j_[i], path_ + "[" + std::to_string(i) + "]"};
  }
  [[nodiscard]] std::size_t size() const {
    if (!j_.is_array()) fail("not an array");
    return j_.size();
  }
  void expectSize(std::size_t n) const {
    if (size() != n) fail("has " + std::to_string(j_.size()) + " entries, expected " + std::to_string(n));
  }
  [[nodiscard]] double num() const {
    if (!j_.is_number()) fail(j_.is_null() ? "null (not a number: NaN or infinity?)" : "not a number");
    const double v = j_.get<double>();
    if (!std::isfinite(v)) fail("not finite");
    return v;
  }
  [[nodiscard]] double nonneg() const {
    const double v = num();
    if (v < 0.0) fail("negative");
    return v;
  }
  [[nodiscard]] std::int64_t i64() const {
    if (!j_.is_number_integer()) fail("not an integer");
    if (j_.is_number_unsigned() && j_.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)) fail("out of range");
    return j_.get<std::int64_t>();
  }
  [[nodiscard]] std::uint64_t u64() const {
    if (!j_.is_number_integer()) fail("not an integer");
    if (!j_.is_number_unsigned() && j_.get<std::int64_t>() < 0) fail("negative");
    return j_.get<std::uint64_t>();
  }
  [[nodiscard]] bool boolean() const {
    if (!j_.is_boolean()) fail("not true or false");
    return j_.get<bool>();
  }
  [[nodiscard]] std::string str() const {
    if (!j_.is_string()) fail("not a string");
    return j_.get<std::string>();
  }
  [[nodiscard]] Vec3 vec3() const {
    expectSize(3);
    return {at(std::size_t{0}).num(), at(1).num(), at(2).num()};
  }
  [[nodiscard]] Mat3 mat3() const {
    expectSize(3);
    Mat3 m;
    for (int i = 0; i < 3; ++i) m.row(i) = at(static_cast<std::size_t>(i)).vec3().transpose();
    return m;
  }
  template <class M>
  void mat(M& m) const {
    expectSize(static_cast<std::size_t>(m.size()));
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = at(static_cast<std::size_t>(i)).num();
  }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  [[nodiscard]] std::string sub(const char* key) const { return path_.empty() ? key : path_ + "." + key; }
  const json& j_;
  std::string path_;
};

EllipsoidCalibration readCal(const Node& n) {
  EllipsoidCalibration c;
  c.A = n.at("A").mat3();
  c.b = n.at("b").vec3();
  c.radius = n.at("radius").num();
  if (!(c.radius > 0.0)) n.at("radius").fail("must be positive");
  return c;
}

/// An accepted or current calibration. Its radius is 0 for gyro and for accel or mag before any
/// acceptance (files of imucal 0.1 have 1 there); an accepted accel or mag radius is positive.
CalibrationEstimate readEstimate(const Node& n, Sensor kind, bool valid) {
  CalibrationEstimate e;
  Calibration& c = e.cal;
  const Node cal = n.at("cal");
  c.A = cal.at("A").mat3();
  c.b = cal.at("b").vec3();
  c.radius = cal.at("radius").nonneg();
  if (valid && kind != Sensor::gyro && !(c.radius > 0.0)) cal.at("radius").fail("must be positive");
  c.b_std = n.at("b_std").vec3();
  c.A_std = n.at("A_std").mat3();
  c.gyro_bias_dps = n.at("gyro_bias_dps").vec3();
  c.gyro_bias_std_dps = n.at("gyro_bias_std_dps").vec3();
  c.gyro_scale = n.at("gyro_scale").vec3();
  c.gyro_scale_std = n.at("gyro_scale_std").vec3();
  if (n.has("gyro_temp_ref_c")) {  // optional: files written before issue 18 have no temperature model
    c.gyro_temp_ref_c = n.at("gyro_temp_ref_c").num();
    c.gyro_temp_slope_dps_per_c = n.at("gyro_temp_slope_dps_per_c").vec3();
    c.gyro_temp_slope_std_dps_per_c = n.at("gyro_temp_slope_std_dps_per_c").vec3();
    if (c.gyro_temp_slope_std_dps_per_c.minCoeff() < 0) n.fail("a standard deviation is negative");
  }
  if (c.b_std.minCoeff() < 0 || c.A_std.minCoeff() < 0 || c.gyro_bias_std_dps.minCoeff() < 0 ||
      c.gyro_scale_std.minCoeff() < 0) {
    n.fail("a standard deviation is negative");
  }
  if (!(c.gyro_scale.minCoeff() > 0.0)) n.at("gyro_scale").fail("must be positive");
  e.quality.coverage = n.at("coverage").nonneg();
  e.quality.residual = n.at("residual").nonneg();
  e.quality.samples = n.at("samples").nonneg();
  e.stamp_ns = n.at("stamp_ns").i64();
  return e;
}

Accepted readAccepted(const Node& n, Sensor kind) {
  Accepted a;
  a.valid = n.at("valid").boolean();
  a.version = n.at("version").u64();
  a.current = n.at("current").boolean();
  a.est = readEstimate(n.at("estimate"), kind, a.valid);
  if (a.valid != (a.version > 0)) n.fail("valid and version disagree");
  return a;
}

OnlineCounters readCounters(const Node& n) {
  OnlineCounters c;
  c.applied = n.at("applied").u64();
  c.rejected_nonfinite = n.at("rejected_nonfinite").u64();
  c.rejected_still = n.at("rejected_still").u64();
  c.rejected_gate = n.at("rejected_gate").u64();
  c.solves = n.at("solves").u64();
  c.failed_solves = n.at("failed_solves").u64();
  c.restarts = n.at("restarts").u64();
  // Files written before the drift model have neither; its state then starts from zero.
  if (n.has("drift_refreshes")) c.drift_refreshes = n.at("drift_refreshes").u64();
  return c;
}

OnlineEllipsoidState readEllipsoid(const Node& n) {
  OnlineEllipsoidState s;
  s.initialised = n.at("initialised").boolean();
  // The start window held before the first solve; files written before the robust start have
  // none (their estimators had accumulated every sample at once).
  if (n.has("start")) {
    const Node start = n.at("start");
    if (start.size() % 3 != 0 || start.size() > 3 * static_cast<std::size_t>(OnlineEllipsoidOptions::kMaxStartWindow)) {
      start.fail("must hold at most " + std::to_string(OnlineEllipsoidOptions::kMaxStartWindow) + " triples");
    }
    for (std::size_t i = 0; i < start.size(); i += 3) {
      s.start.emplace_back(start.at(i).num(), start.at(i + 1).num(), start.at(i + 2).num());
    }
  }
  s.origin = n.at("origin").vec3();
  s.scale = n.at("scale").num();
  const Node m = n.at("moments");
  m.expectSize(s.moments.size());
  for (std::size_t i = 0; i < s.moments.size(); ++i) s.moments[i] = m.at(i).num();
  s.gated_in_a_row = n.at("gated_in_a_row").u64();
  s.undetermined = n.at("undetermined").boolean();
  s.direction_spread = n.at("direction_spread").num();
  s.weight_sum = n.at("weight_sum").nonneg();
  s.last_t_ns = n.at("last_t_ns").i64();
  s.have_t = n.at("have_t").boolean();
  s.since_solve = n.at("since_solve").u64();
  const Node ring = n.at("ring");
  if (ring.size() % 3 != 0 || ring.size() > 3 * 512) ring.fail("must hold at most 512 triples");
  for (std::size_t i = 0; i < ring.size(); i += 3) {
    s.ring.emplace_back(ring.at(i).num(), ring.at(i + 1).num(), ring.at(i + 2).num());
  }
  const std::int64_t head = n.at("ring_head").i64();
  if (head < 0 || head > 512) n.at("ring_head").fail("out of range");
  s.ring_head = static_cast<int>(head);
  s.sum_recent = n.at("sum_recent").vec3();
  s.sum_older = n.at("sum_older").vec3();
  const Node cells = n.at("cells");
  cells.expectSize(s.cells.size());
  for (std::size_t i = 0; i < s.cells.size(); ++i) s.cells[i] = cells.at(i).nonneg();
  s.have_estimate = n.at("have_estimate").boolean();
  n.at("theta").mat(s.theta);
  s.s2_last = n.at("s2_last").nonneg();
  n.at("v_last").mat(s.v_last);
  s.gate_fast_sq = n.at("gate_fast_sq").nonneg();
  s.s2_sensor = n.at("s2_sensor").nonneg();
  s.change_cusum = n.at("change_cusum").nonneg();
  if (n.has("drift")) {
    const Node d = n.at("drift");
    s.drift_e = d.at("e").nonneg();
    s.drift_g = d.at("g").nonneg();
    s.drift_var = d.at("var").nonneg();
  }
  if (n.has("change_check")) {
    // A change being confirmed when the state was saved (OnlineEllipsoidOptions::change_confirm).
    const Node c = n.at("change_check");
    s.change_suspect_t_ns = c.at("t_ns").i64();
    s.change_peak = c.at("peak").nonneg();
    const Node w = c.at("window");
    s.change_window.resize(w.size());
    for (std::size_t i = 0; i < s.change_window.size(); ++i) s.change_window[i] = w.at(i).nonneg();
    s.change_cells = c.at("cells").u64();
    // The window's sums for its own noise level (since session 12; absent before: zeros, so the
    // window is judged against σ̂ alone): count, Σ n̂n̂ᵀ (xx xy xz yy yz zz), Σ n̂ρ, Σ ρ².
    if (c.has("fit")) {
      const Node f = c.at("fit");
      if (f.size() != s.change_fit.size()) f.fail("expected " + std::to_string(s.change_fit.size()) + " numbers");
      for (std::size_t i = 0; i < s.change_fit.size(); ++i) {
        const bool square = i == 0 || i == 1 || i == 4 || i == 6 || i == 10;  // count, xx, yy, zz, Σρ²
        s.change_fit[i] = square ? f.at(i).nonneg() : f.at(i).num();
      }
    }
  }
  const Node e = n.at("estimate");
  const std::int64_t st = e.at("state").i64();
  if (st < 0 || st > 2) e.at("state").fail("unknown state");
  s.estimate.state = static_cast<OnlineState>(st);
  s.estimate.cal = readCal(e.at("cal"));
  e.at("covariance").mat(s.estimate.covariance);
  s.estimate.bias_std = e.at("bias_std").vec3();
  s.estimate.noise_sigma = e.at("noise_sigma").nonneg();
  s.estimate.coverage = e.at("coverage").nonneg();
  s.estimate.samples = e.at("samples").nonneg();
  s.estimate.reason = e.at("reason").str();
  s.counters = readCounters(n.at("counters"));
  // The latest restart: absent in files written before issue 18, null when there was none.
  if (n.has("last_restart") && !n.at("last_restart").isNull()) {
    const Node r = n.at("last_restart");
    RestartEvent ev;
    ev.t_ns = r.at("t_ns").i64();
    const std::string cause = r.at("cause").str();
    bool known = false;
    for (RestartCause c : {RestartCause::gate_run, RestartCause::change, RestartCause::diverged}) {
      if (cause == name(c)) {
        ev.cause = c;
        known = true;
      }
    }
    if (!known) r.at("cause").fail("unknown cause '" + printableBytes(cause) + "' (gate_run, change or diverged)");
    ev.reason = r.at("reason").str();
    if (auto why = restartReasonProblem(ev.reason)) r.at("reason").fail(*why);
    if (s.counters.restarts == 0) r.fail("a restart, but counters.restarts is 0");
    s.last_restart = std::move(ev);
  }
  return s;
}

Quat readQuat(const Node& n) {
  n.expectSize(4);
  return {n.at(std::size_t{0}).num(), n.at(1).num(), n.at(2).num(), n.at(3).num()};
}

GyroFilterState readGyro(const Node& n) {
  GyroFilterState s;
  const Node o = n.at("options");
  s.options.gyro_noise_dps = o.at("gyro_noise_dps").num();
  s.options.accel_direction_std_rad = o.at("accel_direction_std_rad").num();
  s.options.mag_direction_std_rad = o.at("mag_direction_std_rad").num();
  s.options.accel_direction_floor_rad = o.at("accel_direction_floor_rad").nonneg();
  s.options.mag_direction_floor_rad = o.at("mag_direction_floor_rad").nonneg();
  s.options.use_mag = o.at("use_mag").boolean();
  s.options.stillness.nominal_rate_hz = o.at("still_rate_hz").num();
  s.options.stillness.accel_std_max_g = o.at("still_accel_std_max_g").num();
  if (auto why = s.options.validate()) o.fail(*why);
  s.accel_cal = readCal(n.at("accel_cal"));
  s.mag_cal = readCal(n.at("mag_cal"));
  s.initialised = n.at("initialised").boolean();
  s.have_time = n.at("have_time").boolean();
  s.last_t_ns = n.at("last_t_ns").i64();
  s.q_wb = readQuat(n.at("q_wb"));
  s.bias_dps = n.at("bias_dps").vec3();
  s.scale = n.at("scale").vec3();
  s.R_a = n.at("R_a").mat3();
  s.R_m = n.at("R_m").mat3();
  n.at("P").mat(s.P);
  if (n.has("consider")) {  // optional: files written before session 6 have none
    const Node k = n.at("consider");
    s.consider = k.at("on").boolean();
    k.at("P_xc").mat(s.P_xc);
    k.at("C_accel").mat(s.C_accel);
    k.at("C_mag").mat(s.C_mag);
  }
  s.dip_sum = n.at("dip_sum").num();
  s.dip_n = n.at("dip_n").i64();
  const Node c = n.at("counters");
  // 16 counters; files written before rejected_range have the first 15 (it starts from 0).
  if (c.size() != 15) c.expectSize(16);
  std::int64_t* f[16] = {&s.counters.samples, &s.counters.rejected_nonfinite, &s.counters.predictions,
                         &s.counters.rejected_dt, &s.counters.accel_applied, &s.counters.accel_rejected_norm,
                         &s.counters.accel_rejected_gate, &s.counters.mag_applied, &s.counters.mag_rejected_norm,
                         &s.counters.mag_rejected_gate, &s.counters.still_bias_applied,
                         &s.counters.zero_rate_applied, &s.counters.zero_rate_rejected_gate,
                         &s.counters.rejected_numerical, &s.counters.attitude_resets,
                         &s.counters.rejected_range};
  for (std::size_t i = 0; i < c.size(); ++i) {
    *f[i] = c.at(i).i64();
    if (*f[i] < 0) c.at(i).fail("negative");
  }
  return s;
}

GyroTemperatureState readGyroTemp(const Node& n) {
  GyroTemperatureState s;
  const Node o = n.at("options");
  s.options.initial_bias_std_dps = o.at("initial_bias_std_dps").num();
  s.options.initial_slope_std_dps_per_c = o.at("initial_slope_std_dps_per_c").num();
  s.options.bias_walk_dps_per_sqrt_s = o.at("bias_walk_dps_per_sqrt_s").nonneg();
  s.options.gate_chi2 = o.at("gate_chi2").num();
  s.options.still_chunk_s = o.at("still_chunk_s").num();
  s.options.still_floor_dps = o.at("still_floor_dps").num();
  s.options.moving_interval_s = o.at("moving_interval_s").num();
  s.options.moving_min_s = o.at("moving_min_s").nonneg();
  s.options.filter_pair_max_std_dps = o.at("filter_pair_max_std_dps").num();
  if (auto why = s.options.validate()) o.fail(*why);
  s.referenced = n.at("referenced").boolean();
  s.ref_c = n.at("ref_c").num();
  n.at("x").mat(s.x);
  n.at("P").mat(s.P);
  s.offset_dps = n.at("offset_dps").vec3();
  s.have_time = n.at("have_time").boolean();
  s.last_t_ns = n.at("last_t_ns").i64();
  const Node r = n.at("temp_range_c");
  r.expectSize(2);
  s.temp_min_c = r.at(std::size_t{0}).num();
  s.temp_max_c = r.at(1).num();
  if (s.temp_min_c > s.temp_max_c) r.fail("minimum above maximum");
  const Node c = n.at("counters");
  c.expectSize(7);
  std::int64_t* f[7] = {&s.counters.applied,      &s.counters.rejected_nonfinite, &s.counters.rejected_gate,
                        &s.counters.rejected_numerical, &s.counters.still_pairs, &s.counters.filter_pairs,
                        &s.counters.filter_uninformative};
  for (std::size_t i = 0; i < 7; ++i) {
    *f[i] = c.at(i).i64();
    if (*f[i] < 0) c.at(i).fail("negative");
  }
  // What restore() would refuse is refused here, with the field's place.
  if (auto t = GyroTemperature::restore(s); !t) n.fail(t.error());
  return s;
}

OnlineSettings readSettings(const Node& n) {
  OnlineSettings s;
  s.accel_radius = n.at("accel_radius").num();
  s.mag_radius = n.at("mag_radius").num();
  s.rate_hz = n.at("rate_hz").num();
  s.forgetting_time_s = n.at("forgetting_time_s").nonneg();
  s.gyro_noise_dps = n.at("gyro_noise_dps").num();
  if (!(s.accel_radius > 0) || !(s.mag_radius > 0) || !(s.rate_hz > 0) || !(s.gyro_noise_dps > 0)) {
    n.fail("radii, rate and gyro noise must be positive");
  }
  return s;
}

SensorState readSensor(const Node& n) {
  SensorState s;
  s.id = n.at("id").str();
  if (auto why = checkSensorId(s.id)) n.at("id").fail(*why);
  const std::int64_t ch = n.at("channels").i64();
  if (ch < 0 || ch > 255) n.at("channels").fail("out of range");
  s.channels = static_cast<std::uint8_t>(ch);
  s.samples = n.at("samples").i64();
  if (s.samples < 0) n.at("samples").fail("negative");
  const Node acc = n.at("accepted");
  for (Sensor k : kSensors) s.accepted[index(k)] = readAccepted(acc.at(name(k)), k);
  const Node est = n.at("estimator");
  if (est.has("accel")) s.accel = readEllipsoid(est.at("accel"));
  if (est.has("mag")) s.mag = readEllipsoid(est.at("mag"));
  if (est.has("gyro")) s.gyro = readGyro(est.at("gyro"));
  if (est.has("gyro_temp")) {  // optional: files written before issue 18 have none
    if (!s.gyro) est.at("gyro_temp").fail("a gyro temperature model without a gyro filter");
    s.gyro_temp = readGyroTemp(est.at("gyro_temp"));
  }
  s.gyro_start_sample = est.at("gyro_start_sample").i64();
  return s;
}

}  // namespace

namespace detail {

std::string checksumOf(std::string_view text) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(service::fnv1a64(text)));
  return std::string("fnv1a64:") + buf;
}

Result<json, std::string> sensorDocument(const SensorState& s, std::size_t i) {
  const std::string where = "sensors[" + std::to_string(i) + "] \"" + printableBytes(s.id) + "\"";
  // What the reader refuses is not written: a saved file always loads.
  if (s.id.empty()) return Unexpected{"sensors[" + std::to_string(i) + "].id: empty"};
  try {
    (void)json(s.id).dump();
  } catch (const json::exception&) {
    return Unexpected{where + ".id: not valid UTF-8"};
  }
  for (const auto& [kind, e] : {std::pair{"accel", &s.accel}, std::pair{"mag", &s.mag}}) {
    if (*e && (*e)->last_restart) {
      if (auto why = restartReasonProblem((*e)->last_restart->reason)) {
        return Unexpected{where + ".estimator." + kind + ".last_restart.reason: " + *why};
      }
    }
  }
  json acc = json::object();
  for (Sensor k : kSensors) acc[name(k)] = acceptedJson(s.accepted[index(k)]);
  json est = json::object();
  if (s.accel) est["accel"] = ellipsoidJson(*s.accel);
  if (s.mag) est["mag"] = ellipsoidJson(*s.mag);
  if (s.gyro) est["gyro"] = gyroJson(*s.gyro);
  if (s.gyro_temp) est["gyro_temp"] = gyroTempJson(*s.gyro_temp);
  est["gyro_start_sample"] = s.gyro_start_sample;
  json one = {{"id", s.id}, {"channels", s.channels}, {"samples", s.samples}, {"accepted", acc}, {"estimator", est}};
  std::string path = where;
  if (auto bad = firstNonFinite(one, path)) return Unexpected{*bad};
  try {
    (void)one.dump();  // ill-formed UTF-8 in a text (an estimator's reason) throws here
  } catch (const json::exception& e) {
    return Unexpected{where + ": cannot encode: " + jsonErrorText(e)};
  }
  return one;
}

Result<json, std::string> settingsDocument(const OnlineSettings& s) {
  json settings = settingsJson(s);
  std::string path = "settings";
  if (auto bad = firstNonFinite(settings, path)) return Unexpected{*bad};
  return settings;
}

std::optional<std::string> formatProblem(const json& doc, const char* format, const std::string& where) {
  if (!doc.is_object()) return where + ": not an object (not an imucal state file)";
  auto f = doc.find("format");
  if (f == doc.end() || !f->is_string()) return where + ": no \"format\" (not an imucal state file)";
  if (const std::string have = f->get<std::string>(); have != format) {
    // Another version of the state file, or another of imucal's files (a params file, a truth).
    const std::string family = std::string(format).substr(0, std::string(format).find('/') + 1);
    const bool same = have.rfind(family, 0) == 0;
    return where + ": format \"" + printableBytes(have) + "\" is not " + format +
           (same ? " (incompatible version)" : " (not a state file)");
  }
  return std::nullopt;
}

Result<SensorState, std::string> readSensorDocument(const json& j, const std::string& path) {
  try {
    return readSensor(Node(j, path));
  } catch (const Bad& b) {
    return Unexpected{b.what};
  } catch (const std::exception& e) {  // a type the checks missed: refused, never a crash
    return Unexpected{path + ": " + jsonErrorText(e)};
  }
}

Result<ServiceState, std::string> readStateBody(const json& doc, const std::string& where) {
  try {
    const Node root(doc, "");
    ServiceState st;
    if (auto w = doc.find("writer"); w != doc.end()) {  // absent in the files of imucal 0.1
      if (!w->is_string() || w->get_ref<const std::string&>().size() > kMaxWriterLength) {
        root.at("writer").fail("must be a text of at most " + std::to_string(kMaxWriterLength) + " bytes");
      }
      st.writer = w->get<std::string>();
    }
    st.settings = readSettings(root.at("settings"));
    const Node sensors = root.at("sensors");
    std::unordered_set<std::string> seen;
    for (std::size_t i = 0; i < sensors.size(); ++i) {
      st.sensors.push_back(readSensor(sensors.at(i)));
      if (!seen.insert(st.sensors.back().id).second) {
        sensors.at(i).fail("sensor id '" + printableBytes(st.sensors.back().id) + "' twice");
      }
    }
    return st;
  } catch (const Bad& b) {
    return Unexpected{where + ": " + b.what};
  } catch (const std::exception& e) {  // a type the checks above missed: refused, never a crash
    return Unexpected{where + ": " + jsonErrorText(e)};
  }
}

}  // namespace detail

Result<std::string, std::string> encodeState(const ServiceState& state) {
  json sensors = json::array();
  for (std::size_t i = 0; i < state.sensors.size(); ++i) {
    auto one = detail::sensorDocument(state.sensors[i], i);
    if (!one) return Unexpected{one.error()};
    sensors.push_back(std::move(one).value());
  }
  auto settings = detail::settingsDocument(state.settings);
  if (!settings) return Unexpected{settings.error()};
  json doc = {{"format", kStateFormat},
              {"writer", kVersionText},
              {"settings", std::move(settings).value()},
              {"sensors", std::move(sensors)}};
  try {
    doc["checksum"] = detail::checksumOf(doc.dump());
    return doc.dump() + "\n";
  } catch (const json::exception& e) {  // ill-formed UTF-8 in a text (an estimator's reason)
    return Unexpected{std::string("cannot encode: ") + jsonErrorText(e)};
  }
}

Result<ServiceState, std::string> decodeState(const std::string& text, const std::string& where) {
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] != '{') {
    if (isCompactState(text)) return decodeCompactState(text, where);
    return Unexpected{where + ": not an imucal state file (not JSON: it begins with '" +
                      printableBytes(std::string_view(text).substr(first, text.find('\n', first) - first), 20) + "')"};
  }
  auto parsed = parseJson<json>(text, where, kMaxStateFileBytes);
  if (!parsed) return Unexpected{parsed.error()};
  json doc = std::move(parsed).value();
  if (!doc.is_object()) return Unexpected{where + ": not a JSON object"};
  if (auto why = detail::formatProblem(doc, kStateFormat, where)) return Unexpected{*why};
  auto c = doc.find("checksum");
  if (c == doc.end() || !c->is_string()) return Unexpected{where + ": no checksum"};
  const std::string stored = c->get<std::string>();
  json body = doc;
  body.erase("checksum");
  const std::string actual = detail::checksumOf(body.dump());
  if (stored != actual) {
    return Unexpected{where + ": checksum mismatch (stored " + stored + ", content " + actual +
                      "): the file was modified or damaged"};
  }
  return detail::readStateBody(doc, where);
}

Result<std::optional<ServiceState>, std::string> loadStateFile(const std::string& path) {
  return loadStateFile(path, nullptr);
}

Result<std::optional<ServiceState>, std::string> loadStateFile(const std::string& path, std::vector<std::string>* notes) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    if (ec) return Unexpected{path + ": " + ec.message()};
    // The journal of a compact state without its base: the base was removed (never by imucal).
    if (std::filesystem::exists(compactJournalPath(path), ec)) {
      return Unexpected{path + ": missing, but its journal " + compactJournalPath(path) +
                        " is there (the state's base file was removed or renamed?)"};
    }
    return std::optional<ServiceState>{};
  }
  auto text = readBoundedFile(path, kMaxStateFileBytes);
  if (!text) return Unexpected{text.error()};
  if (isCompactState(text.value())) {
    auto st = loadCompactStateFile(path, text.value(), notes);
    if (!st) return Unexpected{st.error()};
    return std::optional<ServiceState>{std::move(st).value()};
  }
  auto st = decodeState(text.value(), path);
  if (!st) return Unexpected{st.error()};
  return std::optional<ServiceState>{std::move(st).value()};
}

std::optional<std::string> checkStateWritable(const std::string& path) {
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return path + ": is a folder, not a file";
  if (!std::filesystem::is_directory(dir, ec)) return dir.string() + ": no such folder";
  if (::access(dir.c_str(), W_OK | X_OK) != 0) return dir.string() + ": cannot write there: " + std::strerror(errno);
  return std::nullopt;
}

std::optional<std::string> saveStateFile(const std::string& path, const ServiceState& state) {
  if (isCompactStatePath(path)) return saveCompactStateFile(path, state);
  auto text = encodeState(state);
  if (!text) return path + ": not saved (the file is left as it was): " + text.error();
  return detail::writeFileAtomically(path, text.value());
}

namespace detail {

std::optional<std::string> fsyncFolderOf(const std::string& path) {
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) return dir.string() + ": cannot open: " + std::strerror(errno);
  const bool ok = ::fsync(dfd) == 0;
  const int err = errno;
  ::close(dfd);
  if (!ok) return dir.string() + ": fsync failed: " + std::strerror(err);
  return std::nullopt;
}

std::optional<std::string> writeFileAtomically(const std::string& path, std::string_view body) {
  // A name of this save's own (two writers never share one), removed on every failure.
  std::string tmp = path + ".tmp.XXXXXX";
  const int fd = ::mkostemp(tmp.data(), O_CLOEXEC);
  if (fd < 0) return path + ": cannot create a temporary file beside it: " + std::strerror(errno);
  struct Temporary {
    const std::string& name;
    int fd;
    bool renamed = false;
    ~Temporary() {
      if (fd >= 0) ::close(fd);
      if (!renamed) ::unlink(name.c_str());
    }
  } guard{tmp, fd};
  const auto failed = [&](const char* what) {
    return path + ": not saved (the file is left as it was): " + what + " of " + tmp + " failed: " + std::strerror(errno);
  };
  if (::fchmod(fd, 0644) != 0) return failed("chmod");  // mkstemp makes 0600; as a plain open did
  std::size_t off = 0;
  while (off < body.size()) {
    const ssize_t n = ::write(fd, body.data() + off, body.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      return failed("write");
    }
    off += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) return failed("fsync");
  guard.fd = -1;
  if (::close(fd) != 0) return failed("close");
  if (::rename(tmp.c_str(), path.c_str()) != 0) return path + ": rename failed: " + std::strerror(errno);
  guard.renamed = true;
  (void)fsyncFolderOf(path);  // the rename is durable; failure here leaves a complete file either way
  return std::nullopt;
}

}  // namespace detail

// --- the lock -----------------------------------------------------------------------------

StateLock::StateLock(int fd, std::string lock_path) : fd_(fd), lock_path_(std::move(lock_path)) {}

StateLock::StateLock(StateLock&& o) noexcept : fd_(std::exchange(o.fd_, -1)), lock_path_(std::move(o.lock_path_)) {}

StateLock& StateLock::operator=(StateLock&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(o.fd_, -1);
    lock_path_ = std::move(o.lock_path_);
  }
  return *this;
}

StateLock::~StateLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the flock; the file stays (see the header)
}

Result<StateLock, std::string> StateLock::acquire(const std::string& state_path) {
  std::string lock_path = state_path + ".lock";
  const int fd = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (fd < 0) return Unexpected{lock_path + ": cannot create the lock file: " + std::strerror(errno)};
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    std::string holder;
    char buf[32] = {};
    const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
    ::close(fd);
    if (err != EWOULDBLOCK) return Unexpected{lock_path + ": cannot lock: " + std::strerror(err)};
    long pid = 0;
    if (n > 0 && std::sscanf(buf, "%ld", &pid) == 1 && pid > 0) {
      holder = "pid " + std::to_string(pid);
    } else {
      holder = "a process that has not written its pid yet";
    }
    return Unexpected{state_path + ": in use by another imucal run (" + holder + ", which holds " + lock_path +
                      "); two services on one state file would overwrite each other's sensors"};
  }
  const std::string pid = std::to_string(static_cast<long>(::getpid())) + "\n";
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    const std::string why = lock_path + ": cannot write the pid: " + std::strerror(errno);
    ::close(fd);
    return Unexpected{why};
  }
  return StateLock(fd, std::move(lock_path));
}

}  // namespace imucal::service
