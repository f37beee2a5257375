#include "json_io.hpp"

#include <imucal/service/json_guard.hpp>
#include <imucal/version.hpp>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace imucal::app {

Json toJson(const Mat3& m) {
  Json rows = Json::array();
  for (int i = 0; i < 3; ++i) rows.push_back({m(i, 0), m(i, 1), m(i, 2)});
  return rows;
}

Json toJson(const Vec3& v) { return Json::array({v(0), v(1), v(2)}); }

Result<Vec3, std::string> vec3FromJson(const Json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) return Unexpected{where + ": expected an array of 3 numbers"};
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    const Json& e = j[static_cast<std::size_t>(i)];
    if (!e.is_number() || !std::isfinite(e.get<double>())) {
      return Unexpected{where + ": element " + std::to_string(i) + " is not a finite number"};
    }
    v(i) = e.get<double>();
  }
  return v;
}

Result<Mat3, std::string> mat3FromJson(const Json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) return Unexpected{where + ": expected 3 rows of 3 numbers"};
  Mat3 m;
  for (int i = 0; i < 3; ++i) {
    auto row = vec3FromJson(j[static_cast<std::size_t>(i)], where + " row " + std::to_string(i));
    if (!row) return Unexpected{row.error()};
    m.row(i) = row.value().transpose();
  }
  return m;
}

Json normStatsJson(const NormStats& s) {
  return {{"n", s.n}, {"mean", s.mean}, {"std", s.std}, {"min", s.min}, {"max", s.max}};
}

Json newParamsDocument() {
  Json j;
  j["format"] = "imucal.params/1";
  j["writer"] = kVersionText;
  j["model"] = "corrected = A (m - b), |corrected| = radius; corrected / radius = Atilde m + Btilde";
  j["units"] = {{"accel", "g"}, {"mag", "uT"}};
  return j;
}

Json paramsEntry(const EllipsoidFit& fit, const hw::DropCounts& drops) {
  Json e;
  e["A"] = toJson(fit.cal.A);
  e["b"] = toJson(fit.cal.b);
  e["radius"] = fit.cal.radius;
  e["Atilde"] = toJson(fit.cal.atilde());
  e["Btilde"] = toJson(fit.cal.btilde());
  e["method"] = name(fit.method);
  e["samples"] = fit.samples;
  e["residual_rms"] = fit.residual_rms;
  if (fit.method == EllipsoidMethod::mle) {
    e["noise_sigma"] = fit.noise_sigma;
    e["b_std"] = toJson(fit.bias_std);
  }
  e["dropped"] = {{"saturated", drops.saturated}, {"malformed", drops.malformed},
                  {"zero", drops.zero}};
  return e;
}

namespace {
Json truthEntry(const sim::SensorTruth& t) {
  return {{"D", toJson(t.D)},
          {"b", toJson(t.b)},
          {"v_world", toJson(t.v_world)},
          {"noise_sigma", t.noise_sigma},
          {"lsb_per_unit", t.lsb_per_unit}};
}

Result<sim::SensorTruth, std::string> truthFrom(const Json& j, const std::string& where) {
  if (!j.is_object()) return Unexpected{where + ": expected an object"};
  sim::SensorTruth t;
  for (const char* key : {"D", "b", "v_world"}) {
    if (!j.contains(key)) return Unexpected{where + ": missing \"" + key + "\""};
  }
  auto D = mat3FromJson(j["D"], where + ".D");
  if (!D) return Unexpected{D.error()};
  auto b = vec3FromJson(j["b"], where + ".b");
  if (!b) return Unexpected{b.error()};
  auto v = vec3FromJson(j["v_world"], where + ".v_world");
  if (!v) return Unexpected{v.error()};
  t.D = D.value();
  t.b = b.value();
  t.v_world = v.value();
  if (j.contains("noise_sigma")) {
    const Json& n = j["noise_sigma"];
    if (!n.is_number() || !(n.get<double>() >= 0.0)) return Unexpected{where + ".noise_sigma: not a number >= 0"};
    t.noise_sigma = n.get<double>();
  }
  return t;
}
}  // namespace

Json truthJson(const sim::TumbleData& data, const sim::TumbleOptions& options) {
  Json j;
  j["format"] = "imucal.truth/1";
  j["model"] = "m = D * v_body + b + n, n ~ N(0, noise_sigma^2 I); ideal correction A = inv(D)";
  j["seed"] = options.seed;
  j["samples"] = data.samples.size();
  j["accel"] = truthEntry(data.accel);
  j["mag"] = truthEntry(data.mag);
  if (data.gyro) {
    j["gyro"] = {{"bias_dps", toJson(data.gyro->bias_dps)},
                 {"scale", toJson(data.gyro->scale)},
                 {"noise_dps", data.gyro->noise_dps}};
  }
  return j;
}

Result<SensorTruthFile, std::string> parseTruth(const std::string& text, const std::string& where) {
  auto parsed = service::parseJson<Json>(text, where, service::kMaxSmallJsonBytes);
  if (!parsed) return Unexpected{parsed.error()};
  const Json& j = parsed.value();
  try {
    const auto format = j.is_object() ? j.find("format") : j.end();
    if (!j.is_object() || format == j.end() || !format->is_string() || *format != "imucal.truth/1") {
      return Unexpected{where + ": not an imucal.truth/1 file (no \"format\": \"imucal.truth/1\")"};
    }
    SensorTruthFile f;
    for (const char* key : {"accel", "mag"}) {
      if (!j.contains(key)) continue;
      auto t = truthFrom(j[key], where + ": " + key);
      if (!t) return Unexpected{t.error()};
      (std::string(key) == "accel" ? f.accel : f.mag) = t.value();
    }
    return f;
  } catch (const std::exception& e) {  // a type the checks above missed: refused, never a crash
    return Unexpected{where + ": " + service::jsonErrorText(e)};
  }
}

Result<SensorTruthFile, std::string> readTruth(const std::filesystem::path& path) {
  auto text = service::readBoundedFile(path.string(), service::kMaxSmallJsonBytes);
  if (!text) return Unexpected{text.error() + " (the truth file)"};
  return parseTruth(text.value(), path.string());
}

namespace {

std::filesystem::path temporaryFor(const std::filesystem::path& path) {
  return path.string() + ".tmp." + std::to_string(static_cast<long>(::getpid()));
}

void removeAll(const std::vector<std::filesystem::path>& tmps) {
  std::error_code ec;
  for (const auto& t : tmps) std::filesystem::remove(t, ec);
}

/// The same file: equivalent when both exist, else the same absolute, normalised path.
bool sameFile(const std::filesystem::path& a, const std::filesystem::path& b) {
  std::error_code ec;
  if (std::filesystem::exists(a, ec) && std::filesystem::exists(b, ec)) {
    const bool eq = std::filesystem::equivalent(a, b, ec);
    if (!ec) return eq;
  }
  const auto full = [](const std::filesystem::path& p) {
    std::error_code e;
    const auto c = std::filesystem::weakly_canonical(std::filesystem::absolute(p, e), e);
    return e ? std::filesystem::absolute(p, e).lexically_normal() : c;
  };
  return full(a) == full(b);
}

}  // namespace

Result<bool, std::string> writeFileAtomically(const std::filesystem::path& path,
                                              const std::string& text) {
  return writeFilesAtomically({FileText{path, text}});
}

Result<bool, std::string> writeFilesAtomically(const std::vector<FileText>& files) {
  std::vector<std::filesystem::path> tmps;
  for (const FileText& f : files) {
    std::error_code ec;
    if (std::filesystem::is_directory(f.path, ec)) {
      removeAll(tmps);
      return Unexpected{f.path.string() + ": is a folder, not a file"};
    }
    const std::filesystem::path tmp = temporaryFor(f.path);
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      const std::string why = std::strerror(errno);
      removeAll(tmps);
      return Unexpected{f.path.string() + ": cannot create (its temporary file " + tmp.filename().string() +
                        ": " + why + ")"};
    }
    tmps.push_back(tmp);
    out << f.text;
    out.flush();
    if (!out) {
      removeAll(tmps);
      return Unexpected{f.path.string() + ": write failed (disk full or over a size limit?)"};
    }
  }
  for (std::size_t i = 0; i < files.size(); ++i) {
    std::error_code ec;
    std::filesystem::rename(tmps[i], files[i].path, ec);
    if (ec) {
      const std::string why = ec.message();
      removeAll({tmps.begin() + static_cast<std::ptrdiff_t>(i), tmps.end()});
      return Unexpected{files[i].path.string() + ": cannot replace: " + why};
    }
  }
  return true;
}

std::vector<CsvColumn> sampleCsvColumns(std::uint8_t channels, bool raw) {
  const auto has = [channels](Channel c) { return (channels & static_cast<std::uint8_t>(c)) != 0; };
  std::vector<CsvColumn> cols;
  const auto add3 = [&](const char* prefix, const char* unit) {
    for (const char* axis : {"x", "y", "z"}) cols.push_back({std::string(prefix) + axis, raw ? "counts" : unit});
  };
  if (has(Channel::time)) cols.push_back({"t", "s"});
  if (has(Channel::accel)) add3("a", "g");
  if (has(Channel::gyro)) add3("g", "deg/s");
  if (has(Channel::mag)) add3("m", "uT");
  if (has(Channel::temp)) cols.push_back({"temp", raw ? "counts" : "C"});
  return cols;
}

std::filesystem::path csvMetaPath(const std::filesystem::path& csv) {
  std::filesystem::path p = csv;
  p += ".meta.json";
  return p;
}

FileText csvMetaFile(const std::filesystem::path& csv, const std::string& written_by,
                     const std::vector<CsvColumn>& columns, const std::string& notes) {
  Json cols = Json::array();
  for (const CsvColumn& c : columns) cols.push_back({{"name", c.name}, {"unit", c.unit}});
  Json j{{"format", "imucal.csv-meta/1"},
         {"file", csv.filename().string()},
         {"written_by", written_by},
         {"columns", cols},
         {"notes", notes}};
  return {csvMetaPath(csv), dumpJson(j, 2) + "\n"};
}

std::string outputClash(const std::vector<NamedPath>& inputs, const std::vector<NamedPath>& outputs) {
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    const NamedPath& o = outputs[i];
    if (o.path.empty()) continue;
    for (const NamedPath& in : inputs) {
      if (!in.path.empty() && sameFile(o.path, in.path)) {
        return o.option + " " + o.path + " is the same file as " + in.option + ": writing it would overwrite that input";
      }
    }
    for (std::size_t k = 0; k < i; ++k) {
      if (!outputs[k].path.empty() && sameFile(o.path, outputs[k].path)) {
        return o.option + " and " + outputs[k].option + " name the same file (" + o.path + "): one would overwrite the other";
      }
    }
  }
  return {};
}

std::string checkOutputWritable(const std::vector<NamedPath>& outputs) {
  namespace fs = std::filesystem;
  for (const NamedPath& o : outputs) {
    if (o.path.empty() || o.path == "-") continue;  // unset, or standard output
    const fs::path p(o.path);
    std::error_code ec;
    if (fs::is_directory(p, ec)) return o.option + ": " + o.path + " is a folder, not a file";
    const fs::path folder = p.parent_path().empty() ? fs::path(".") : p.parent_path();
    const fs::file_status st = fs::status(folder, ec);
    if (!fs::exists(st)) return o.option + ": folder " + folder.string() + " does not exist";
    if (!fs::is_directory(st)) return o.option + ": " + folder.string() + " is not a folder";
    if (::access(folder.c_str(), W_OK | X_OK) != 0) {
      return o.option + ": folder " + folder.string() + " is not writable";
    }
  }
  return {};
}

}  // namespace imucal::app
