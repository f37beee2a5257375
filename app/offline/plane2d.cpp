#include "plane2d.hpp"

#include <imucal/hardware/sample_csv.hpp>
#include <imucal/service/json_guard.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iostream>

#include "json_io.hpp"
#include "wording.hpp"

namespace imucal::app {

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trimQuotes(std::string s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!s.empty() && blank(s.front())) s.erase(s.begin());
  while (!s.empty() && blank(s.back())) s.pop_back();
  if (s.size() >= 2 && (s.front() == '"' || s.front() == '\'') && s.back() == s.front()) {
    s = s.substr(1, s.size() - 2);
  }
  return s;
}

/// The fields of a header line: at commas or semicolons, else at runs of blanks.
std::vector<std::string> splitHeader(const std::string& line) {
  std::vector<std::string> out;
  const bool delimited = line.find_first_of(",;") != std::string::npos;
  std::string cur;
  for (const char c : line) {
    const bool sep = delimited ? (c == ',' || c == ';') : (c == ' ' || c == '\t');
    if (sep) {
      if (delimited || !cur.empty()) out.push_back(trimQuotes(cur));
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty() || delimited) out.push_back(trimQuotes(cur));
  while (!out.empty() && out.back().empty()) out.pop_back();
  return out;
}

bool isNumber(const std::string& s) {
  double v = 0.0;
  const char* b = s.data();
  const char* e = s.data() + s.size();
  if (b != e && *b == '+') ++b;
  const auto r = std::from_chars(b, e, v);
  return r.ec == std::errc() && r.ptr == e;
}

/// The first line that is neither blank nor a comment, or nullopt.
std::optional<std::string> firstLine(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    if (first && line.size() >= 3 && line.compare(0, 3, "\xEF\xBB\xBF") == 0) line.erase(0, 3);
    first = false;
    const std::string t = trimQuotes(line);
    if (t.empty() || t.front() == '#') continue;
    if (t.find_first_not_of(",; \t") == std::string::npos) continue;
    return line;
  }
  return std::nullopt;
}

constexpr const char* kPlanes[3] = {"xy", "xz", "yz"};

struct Layout {
  std::vector<std::string> names;  ///< canonical names for the reader (x, y mapped)
  PlanePoints shape;               ///< sensor, axes, generic, columns (no points)
};

Result<Layout, std::string> resolve(const std::string& where, std::vector<std::string> names,
                                    const PlaneRequest& rq) {
  Layout l;
  const auto has = [&names](const char* n) { return std::find(names.begin(), names.end(), n) != names.end(); };
  const bool gx = has("x");
  const bool gy = has("y");
  int count[3] = {0, 0, 0};  // axes named per sensor (accel, gyro, mag)
  std::array<std::array<bool, 3>, 3> axis{};
  for (const std::string& n : names) {
    const auto c = hw::columnFromName(n);
    if (!c) continue;
    const int ci = static_cast<int>(*c) - static_cast<int>(hw::Column::ax);
    if (ci < 0 || ci >= 9) continue;
    ++count[ci / 3];
    axis[static_cast<std::size_t>(ci / 3)][static_cast<std::size_t>(ci % 3)] = true;
  }
  PlanePoints& s = l.shape;
  if (gx || gy) {
    if (!(gx && gy)) return Unexpected{where + ": names " + (gx ? "x" : "y") + " but not " + (gx ? "y" : "x") + ": a 2D file needs both"};
    if (count[0] + count[2] != 0) {
      return Unexpected{where + ": names both x, y and sensor columns; name the two plane axes one way (x,y or e.g. mx,my)"};
    }
    s.generic = true;
    s.sensor = rq.sensor.value_or("mag") == "accel" ? Sensor::accel : Sensor::mag;
    const std::string plane = rq.plane.value_or("xy");
    s.axis0 = plane[0] - 'x';
    s.axis1 = plane[1] - 'x';
    const std::string prefix = s.sensor == Sensor::accel ? "a" : "m";
    for (std::string& n : names) {
      if (n == "x") n = prefix + plane[0];
      else if (n == "y") n = prefix + plane[1];
    }
    s.columns = "x,y";
    l.names = std::move(names);
    return l;
  }
  std::optional<Sensor> sensor;
  if (rq.sensor) {
    sensor = *rq.sensor == "accel" ? Sensor::accel : Sensor::mag;
  } else if (count[2] > 0) {
    sensor = Sensor::mag;
  } else if (count[0] > 0) {
    sensor = Sensor::accel;
  }
  const auto si = [](Sensor x) { return x == Sensor::accel ? 0 : 2; };
  if (!sensor || count[si(*sensor)] == 0) {
    return Unexpected{where + ": no " + (sensor ? std::string(name(*sensor)) + " " : std::string()) +
                      "columns for a 2D fit: name the plane's two columns (--columns x,y for a "
                      "headerless file of x, y pairs, or e.g. --columns mx,my)"};
  }
  s.sensor = *sensor;
  const std::size_t k = static_cast<std::size_t>(si(*sensor));
  const char p = s.sensor == Sensor::accel ? 'a' : 'm';
  if (count[k] == 1) {
    return Unexpected{where + ": only one " + name(*sensor) + " axis; a 2D fit needs two (e.g. " + p + "x," + p + "y)"};
  }
  if (count[k] == 2) {
    std::string found;
    for (int j = 0; j < 3; ++j) {
      if (axis[k][static_cast<std::size_t>(j)]) found += static_cast<char>('x' + j);
    }
    if (rq.plane && *rq.plane != found) {
      return Unexpected{where + ": --plane " + *rq.plane + " but the file holds only the " + found +
                        " axes of " + name(*sensor)};
    }
    s.axis0 = found[0] - 'x';
    s.axis1 = found[1] - 'x';
  } else {
    const std::string plane = rq.plane.value_or("xy");
    s.axis0 = plane[0] - 'x';
    s.axis1 = plane[1] - 'x';
  }
  s.columns = std::string{p, static_cast<char>('x' + s.axis0), ',', p, static_cast<char>('x' + s.axis1)};
  // Keep only the sensor's two axes and the time: another sensor's partial columns would not read.
  for (std::string& n : names) {
    const auto c = hw::columnFromName(n);
    if (!c || *c == hw::Column::t || *c == hw::Column::t_ms) continue;
    const int ci = static_cast<int>(*c) - static_cast<int>(hw::Column::ax);
    const bool keep = ci >= 0 && ci < 9 && ci / 3 == static_cast<int>(k) && (ci % 3 == s.axis0 || ci % 3 == s.axis1);
    if (!keep) n = "_";
  }
  l.names = std::move(names);
  return l;
}

}  // namespace

std::string PlanePoints::plane() const {
  return std::string{static_cast<char>('x' + axis0), static_cast<char>('x' + axis1)};
}

std::string PlanePoints::unit() const { return generic ? std::string() : std::string(imucal::unit(sensor)); }

Result<PlanePoints, std::string> loadPlanePoints(const std::string& path, const InputOptions& input,
                                                 const PlaneRequest& request) {
  auto csv = csvOptions(input);
  if (!csv) return Unexpected{csv.error()};
  std::vector<std::string> names;
  std::string where;
  if (!input.columns.empty()) {
    for (const std::string& n : hw::splitColumnList(input.columns)) names.push_back(lower(n));
    where = "--columns " + input.columns;
    for (const std::string& n : names) {
      if (n != "x" && n != "y" && !hw::columnFromName(n)) {
        return Unexpected{where + ": unknown column '" + n + "' (x, y for the plane's two axes, or " +
                          "t, t_ms, ax..mz, _ to skip one)"};
      }
    }
  } else {
    const auto line = firstLine(path);
    if (!line) return Unexpected{path + ": no header line (name the columns: --columns x,y)"};
    const std::vector<std::string> fields = splitHeader(*line);
    if (!fields.empty() && isNumber(fields.front())) {
      return Unexpected{path + ": no header (the first line is data): name the columns, e.g. "
                               "--columns x,y for x, y pairs, or --columns t,mx,my"};
    }
    for (const std::string& f : fields) {
      const std::string n = lower(f);
      if (n == "x" || n == "y") {
        names.push_back(n);
      } else if (auto c = hw::columnFromHeaderName(f)) {
        names.emplace_back(hw::columnName(*c));
      } else {
        names.emplace_back("_");
      }
    }
    where = path + ": header '" + trimQuotes(*line).substr(0, 80) + "'";
  }
  auto layout = resolve(where, std::move(names), request);
  if (!layout) return Unexpected{layout.error()};
  csv.value().columns = layout.value().names;  // a header line is then skipped as preamble
  csv.value().partial_axes = true;
  auto log = hw::readSampleCsv(path, csv.value());
  if (!log) {
    std::string msg = log.error().describe();
    if (log.error().code == hw::CsvError::Code::malformed_line) msg += " (use --skip-bad to skip and count malformed lines)";
    return Unexpected{msg};
  }
  if (input.columns.empty() && log.value().drops.preamble > 0) --log.value().drops.preamble;  // the header
  std::cerr << path << ": " << counted(log.value().samples.size(), "sample") << "; " << log.value().drops.summary() << '\n';
  PlanePoints out = layout.value().shape;
  out.has_time = (log.value().channels & static_cast<std::uint8_t>(Channel::time)) != 0;
  for (std::size_t i = 0; i < log.value().samples.size(); ++i) {
    const Sample& s = log.value().samples[i];
    if (!s.has(channelOf(out.sensor))) continue;
    const Vec3 v = s.vec(out.sensor);
    out.p.emplace_back(v(out.axis0), v(out.axis1));
    out.t_s.push_back(out.has_time ? static_cast<double>(s.t_ns) * 1e-9 : static_cast<double>(i) / 50.0);
  }
  if (out.p.empty()) return Unexpected{path + ": no " + out.columns + " points"};
  return out;
}

bool isPlaneLog(const std::string& path, const InputOptions& input) {
  if (!input.columns.empty()) {
    const auto names = hw::splitColumnList(input.columns);
    if (std::any_of(names.begin(), names.end(), [](const std::string& n) { return lower(n) == "x"; })) return true;
  }
  std::vector<std::string> names;
  if (!input.columns.empty()) {
    for (const std::string& n : hw::splitColumnList(input.columns)) names.push_back(lower(n));
  } else {
    const auto line = firstLine(path);
    if (!line) return false;
    for (const std::string& f : splitHeader(*line)) {
      const std::string n = lower(f);
      if (n == "x" || n == "y") return true;
      const auto c = hw::columnFromHeaderName(f);
      names.emplace_back(c ? std::string(hw::columnName(*c)) : std::string("_"));
    }
  }
  int count[3] = {0, 0, 0};
  for (const std::string& n : names) {
    const auto c = hw::columnFromName(n);
    if (!c) continue;
    const int ci = static_cast<int>(*c) - static_cast<int>(hw::Column::ax);
    if (ci >= 0 && ci < 9) ++count[ci / 3];
  }
  if ((count[0] == 2 && count[2] != 3) || (count[2] == 2 && count[0] != 3)) return true;
  // A sensor whose one axis is 0 in every sample (and the other two not): a 2D simulation.
  if (count[0] != 3 && count[2] != 3) return false;
  auto csv = csvOptions(input);
  if (!csv) return false;
  // Streamed, and stopped at the first sample with all three axes non-zero for every sensor (a
  // tumble log is not read to its end).
  auto reader = hw::SampleCsvReader::open(path, csv.value());
  if (!reader) return false;
  std::array<std::array<bool, 3>, 2> nonzero{};  // accel, mag
  std::size_t n = 0;
  for (;;) {
    auto s = reader.value().next();
    if (!s || !s.value()) break;
    ++n;
    bool all = true;
    for (std::size_t k = 0; k < 2; ++k) {
      const Sensor sensor = k == 0 ? Sensor::accel : Sensor::mag;
      const bool has = (reader.value().channels() & static_cast<std::uint8_t>(channelOf(sensor))) != 0;
      for (int j = 0; j < 3 && has; ++j) {
        nonzero[k][static_cast<std::size_t>(j)] = nonzero[k][static_cast<std::size_t>(j)] || s.value()->vec(sensor)(j) != 0.0;
      }
      all = all && (!has || (nonzero[k][0] && nonzero[k][1] && nonzero[k][2]));
    }
    if (all) return false;
  }
  if (n < 5) return false;
  for (const auto& z : nonzero) {
    if (static_cast<int>(z[0]) + static_cast<int>(z[1]) + static_cast<int>(z[2]) == 2) return true;
  }
  return false;
}

Result<Ellipse2dTruthFile, std::string> readEllipse2dTruth(const std::string& path) {
  auto text = service::readBoundedFile(path, service::kMaxSmallJsonBytes);
  if (!text) return Unexpected{text.error() + " (the truth file)"};
  auto parsed = service::parseJson<Json>(text.value(), path, service::kMaxSmallJsonBytes);
  if (!parsed) return Unexpected{parsed.error()};
  const Json& j = parsed.value();
  if (!j.is_object() || !j.contains("ellipse2d") || !j["ellipse2d"].is_object()) {
    return Unexpected{path + ": no \"ellipse2d\" truth (write one with imucal simulate --case ellipse2d --truth FILE)"};
  }
  const Json& e = j["ellipse2d"];
  Ellipse2dTruthFile t;
  const auto get = [&](const char* key, double& v, bool required) -> std::string {
    if (!e.contains(key)) return required ? path + ": ellipse2d." + key + " is missing" : std::string();
    if (!e[key].is_number() || !std::isfinite(e[key].get<double>())) return path + ": ellipse2d." + key + " is not a finite number";
    v = e[key].get<double>();
    return {};
  };
  for (auto [key, v] : {std::pair<const char*, double*>{"x0", &t.x0}, {"y0", &t.y0}, {"a", &t.a}, {"b", &t.b},
                        {"radius", &t.radius}}) {
    if (std::string why = get(key, *v, true); !why.empty()) return Unexpected{why};
  }
  if (std::string why = get("rotation_rad", t.rotation_rad, false); !why.empty()) return Unexpected{why};
  if (std::string why = get("noise_sigma", t.noise_sigma, false); !why.empty()) return Unexpected{why};
  double arc = 0.0;
  if (e.contains("arc_deg")) {
    if (std::string why = get("arc_deg", arc, true); !why.empty()) return Unexpected{why};
    t.arc_deg = arc;
  }
  if (!(t.a > 0.0) || !(t.b > 0.0) || !(t.radius > 0.0)) return Unexpected{path + ": ellipse2d a, b and radius must be > 0"};
  return t;
}

}  // namespace imucal::app
