#include "params_file.hpp"

#include <imucal/service/json_guard.hpp>

#include <Eigen/SVD>

#include <cmath>
#include <sstream>

namespace imucal::app {

namespace {

/// A's condition number beyond which it is refused as singular: the correction would amplify a
/// reading's rounding by more than this (a real calibration is below ~10).
constexpr double kMaxConditionA = 1e12;

std::string shortNum(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

/// j[key] as a string, absent -> fallback; present but not a string -> error.
Result<std::string, std::string> optionalString(const Json& j, const char* key, const std::string& where,
                                                const std::string& fallback) {
  const auto it = j.find(key);
  if (it == j.end()) return fallback;
  if (!it->is_string()) return Unexpected{where + "." + key + ": expected a string"};
  return it->get<std::string>();
}

/// A finite number; with `positive` also > 0.
Result<double, std::string> numberAt(const Json& j, const char* key, const std::string& where, bool positive) {
  const auto it = j.find(key);
  if (it == j.end()) return Unexpected{where + ": missing \"" + key + "\""};
  if (!it->is_number() || !std::isfinite(it->get<double>())) {
    return Unexpected{where + "." + key + ": not a finite number"};
  }
  const double v = it->get<double>();
  if (positive && !(v > 0.0)) return Unexpected{where + "." + key + ": " + shortNum(v) + " is not > 0"};
  return v;
}

Result<Vec3, std::string> vec3At(const Json& j, const char* key, const std::string& where) {
  const auto it = j.find(key);
  if (it == j.end()) return Unexpected{where + ": missing \"" + key + "\""};
  return vec3FromJson(*it, where + "." + key);
}

/// The unit a params file gives a sensor (top-level "units"), or the sensor's own.
Result<std::string, std::string> unitOf(const Json& doc, Sensor s, const std::string& where) {
  const auto u = doc.find("units");
  if (u == doc.end()) return std::string(unit(s));
  if (!u->is_object()) return Unexpected{where + ": units: expected an object {\"accel\": \"g\", ...}"};
  return optionalString(*u, name(s), where + ": units", unit(s));
}

Result<SensorParams, std::string> sensorFrom(const Json& doc, Sensor s, const std::string& where) {
  const Json& j = doc[name(s)];
  const std::string at = where + ": " + name(s);
  if (!j.is_object()) return Unexpected{at + ": expected an object"};
  SensorParams p;
  p.sensor = s;
  const auto a = j.find("A");
  if (a == j.end()) return Unexpected{at + ": missing \"A\""};
  if (a->is_array() && a->size() == 9) {
    return Unexpected{at + ".A: 9 numbers in one row; a params file has A as 3 rows of 3 numbers "
                           "[[a11, a12, a13], [a21, a22, a23], [a31, a32, a33]]"};
  }
  auto A = mat3FromJson(*a, at + ".A");
  if (!A) return Unexpected{A.error()};
  const Eigen::JacobiSVD<Mat3> svd(A.value());
  const Vec3 sv = svd.singularValues();
  if (!(sv(2) > 0.0) || sv(0) / sv(2) > kMaxConditionA) {
    return Unexpected{at + ".A: singular (singular values " + shortNum(sv(0)) + ", " + shortNum(sv(1)) + ", " +
                      shortNum(sv(2)) + "): not a calibration"};
  }
  auto b = vec3At(j, "b", at);
  if (!b) return Unexpected{b.error()};
  auto radius = numberAt(j, "radius", at, /*positive=*/true);
  if (!radius) return Unexpected{radius.error()};
  p.cal.A = A.value();
  p.cal.b = b.value();
  p.cal.radius = radius.value();
  if (j.contains("b_std")) {
    auto bs = vec3FromJson(j["b_std"], at + ".b_std");
    if (!bs) return Unexpected{bs.error()};
    p.cal.b_std = bs.value();
  }
  auto method = optionalString(j, "method", at, "");
  if (!method) return Unexpected{method.error()};
  p.method = method.value();
  auto u = unitOf(doc, s, where);
  if (!u) return Unexpected{u.error()};
  p.unit = u.value();
  // Files of imucal <= 0.2 have no radius_unit: a magnetometer fitted without --field has
  // radius 1 in field units.
  const std::string fallback = s == Sensor::mag ? (p.cal.radius == 1.0 ? "field units" : "uT") : "g";
  auto ru = optionalString(j, "radius_unit", at, fallback);
  if (!ru) return Unexpected{ru.error()};
  p.radius_unit = ru.value();
  if (const auto n = j.find("samples"); n != j.end()) {
    if (!n->is_number_unsigned()) return Unexpected{at + ".samples: not a count (an integer >= 0)"};
    p.samples = n->get<std::size_t>();
  }
  if (j.contains("residual_rms")) {
    auto r = numberAt(j, "residual_rms", at, false);
    if (!r) return Unexpected{r.error()};
    p.residual_rms = r.value();
  }
  if (const auto rn = j.find("raw_norm"); rn != j.end()) {
    const std::string rat = at + ".raw_norm";
    if (!rn->is_object()) return Unexpected{rat + ": expected an object {\"n\", \"mean\", \"std\", \"min\", \"max\"}"};
    NormStats st;
    const auto n = rn->find("n");
    if (n == rn->end() || !n->is_number_unsigned()) return Unexpected{rat + ".n: not a count (an integer >= 0)"};
    st.n = n->get<std::size_t>();
    double* fields[] = {&st.mean, &st.std, &st.min, &st.max};
    const char* keys[] = {"mean", "std", "min", "max"};
    for (int k = 0; k < 4; ++k) {
      auto v = numberAt(*rn, keys[k], rat, false);
      if (!v) return Unexpected{v.error()};
      *fields[k] = v.value();
    }
    p.raw_norm = st;
  }
  return p;
}

Result<GyroParams, std::string> gyroFrom(const Json& doc, const std::string& where) {
  const Json& j = doc["gyro"];
  const std::string at = where + ": gyro";
  if (!j.is_object()) return Unexpected{at + ": expected an object"};
  GyroParams g;
  auto bias = vec3At(j, "bias", at);
  if (!bias) return Unexpected{bias.error()};
  auto scale = vec3At(j, "scale", at);
  if (!scale) return Unexpected{scale.error()};
  for (int i = 0; i < 3; ++i) {
    if (scale.value()(i) == 0.0) return Unexpected{at + ".scale: element " + std::to_string(i) + " is 0"};
  }
  g.cal.A = Mat3::Identity();
  g.cal.b = Vec3::Zero();
  g.cal.radius = 0.0;
  g.cal.gyro_bias_dps = bias.value();
  g.cal.gyro_scale = scale.value();
  for (const char* key : {"bias_std", "scale_std"}) {
    if (!j.contains(key)) continue;
    auto v = vec3FromJson(j[key], at + "." + key);
    if (!v) return Unexpected{v.error()};
    (std::string(key) == "bias_std" ? g.cal.gyro_bias_std_dps : g.cal.gyro_scale_std) = v.value();
  }
  if (const auto t = j.find("temperature"); t != j.end()) {
    const std::string tat = at + ".temperature";
    if (!t->is_object()) return Unexpected{tat + ": expected an object"};
    auto ref = numberAt(*t, "ref_c", tat, false);
    if (!ref) return Unexpected{ref.error()};
    auto slope = vec3At(*t, "slope", tat);
    if (!slope) return Unexpected{slope.error()};
    g.cal.gyro_temp_ref_c = ref.value();
    g.cal.gyro_temp_slope_dps_per_c = slope.value();
    if (t->contains("slope_std")) {
      auto ss = vec3FromJson((*t)["slope_std"], tat + ".slope_std");
      if (!ss) return Unexpected{ss.error()};
      g.cal.gyro_temp_slope_std_dps_per_c = ss.value();
    }
  }
  auto u = unitOf(doc, Sensor::gyro, where);
  if (!u) return Unexpected{u.error()};
  g.unit = u.value();
  auto state = optionalString(j, "state", at, "");
  if (!state) return Unexpected{state.error()};
  g.state = state.value();
  return g;
}

}  // namespace

const SensorParams* ParamsFile::ellipsoid(Sensor s) const {
  if (s == Sensor::accel) return accel ? &*accel : nullptr;
  if (s == Sensor::mag) return mag ? &*mag : nullptr;
  return nullptr;
}

Result<ParamsFile, std::string> parseParams(const std::string& text, const std::string& where) {
  auto parsed = service::parseJson<Json>(text, where, service::kMaxSmallJsonBytes);
  if (!parsed) return Unexpected{parsed.error()};
  const Json& j = parsed.value();
  try {
    const auto format = j.is_object() ? j.find("format") : j.end();
    if (!j.is_object() || format == j.end() || !format->is_string() || *format != "imucal.params/1") {
      std::string hint;
      if (format != j.end() && format->is_string()) {
        hint = " (its format is \"" + service::printableBytes(format->get<std::string>()) + "\"";
        if (*format == "imucal.calibration-report/1") hint += ": that is calibrate --json's report; calibrate --out writes the params";
        hint += ")";
      }
      return Unexpected{where + ": not an imucal.params/1 file (no \"format\": \"imucal.params/1\")" + hint};
    }
    ParamsFile f;
    auto writer = optionalString(j, "writer", where, "");
    if (!writer) return Unexpected{writer.error()};
    f.writer = writer.value();
    for (Sensor s : {Sensor::accel, Sensor::mag}) {
      if (!j.contains(name(s))) continue;
      auto p = sensorFrom(j, s, where);
      if (!p) return Unexpected{p.error()};
      (s == Sensor::accel ? f.accel : f.mag) = std::move(p).value();
    }
    if (j.contains("gyro")) {
      auto g = gyroFrom(j, where);
      if (!g) return Unexpected{g.error()};
      f.gyro = std::move(g).value();
    }
    if (!f.accel && !f.mag && !f.gyro) {
      return Unexpected{where + ": holds no calibration (no accel, mag or gyro)" +
                        std::string(j.contains("two_point") ? ": its two-point axes are not all there yet (add the "
                                                              "others with two-point --merge)"
                                                            : "")};
    }
    return f;
  } catch (const std::exception& e) {  // a type the checks above missed: refused, never a crash
    return Unexpected{where + ": " + service::jsonErrorText(e)};
  }
}

Result<ParamsFile, std::string> readParamsFile(const std::filesystem::path& path) {
  auto text = service::readBoundedFile(path.string(), service::kMaxSmallJsonBytes);
  if (!text) return Unexpected{text.error() + " (the params file)"};
  return parseParams(text.value(), path.string());
}

Json paramsEntryJson(const SensorParams& p) {
  const EllipsoidCalibration e = p.cal.ellipsoid();
  Json j;
  j["A"] = toJson(e.A);
  j["b"] = toJson(e.b);
  j["radius"] = e.radius;
  j["radius_unit"] = p.radius_unit;
  j["Atilde"] = toJson(e.atilde());
  j["Btilde"] = toJson(e.btilde());
  j["method"] = p.method;
  if (p.samples) j["samples"] = *p.samples;
  if (p.residual_rms) j["residual_rms"] = *p.residual_rms;
  if (p.raw_norm) j["raw_norm"] = normStatsJson(*p.raw_norm);
  return j;
}

}  // namespace imucal::app
