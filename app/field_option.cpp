// The local magnetic field on the command line (field_option.hpp).
#include "field_option.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <sstream>
#include <system_error>
#include <vector>

#ifndef IMUCAL_WMM_SOURCE_FILE
#define IMUCAL_WMM_SOURCE_FILE ""
#endif
#ifndef IMUCAL_WMM_INSTALLED_FILE
#define IMUCAL_WMM_INSTALLED_FILE ""
#endif

namespace imucal::app {

namespace {

// The Earth's field at the surface is 22..67 µT: a bare value outside [5, 1000] is another unit.
constexpr double kBareGaussBelow_uT = 5.0;
constexpr double kBareNanoteslaAbove_uT = 1000.0;

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

/// A number and the unit after it; the unit's factor to µT, or 0 for a bare number.
struct ValueWithUnit {
  double value = 0.0;
  double to_uT = 0.0;  // 0: no unit
};

Result<ValueWithUnit, std::string> splitUnit(std::string_view text, std::string_view option) {
  const std::string quoted = std::string(option) + " '" + std::string(text) + "'";
  text = trim(text);
  std::string_view number = text;
  if (!number.empty() && number.front() == '+') number.remove_prefix(1);
  ValueWithUnit v;
  const auto [end, ec] = std::from_chars(number.data(), number.data() + number.size(), v.value);
  if (ec != std::errc{}) {
    return Unexpected{quoted + ": not a number with a unit (e.g. 47.8uT, 47835nT, 0.478G)"};
  }
  if (!std::isfinite(v.value)) return Unexpected{quoted + ": not a finite number"};
  const std::string_view unit = trim(std::string_view(end, static_cast<std::size_t>(number.data() + number.size() - end)));
  if (unit.empty()) {
    v.to_uT = 0.0;
  } else if (unit == "uT" || unit == "\xC2\xB5T" || unit == "\xCE\xBCT") {  // uT, µ (micro sign), μ (mu)
    v.to_uT = 1.0;
  } else if (unit == "nT") {
    v.to_uT = 1e-3;
  } else if (unit == "G" || unit == "gauss") {
    v.to_uT = 100.0;
  } else {
    return Unexpected{quoted + ": unknown unit '" + std::string(unit) +
                      "': use uT (or µT), nT or G (gauss), e.g. 47.8uT, 47835nT, 0.478G"};
  }
  return v;
}

/// The refusal of a bare number that looks like nT or gauss, or "" when it looks like µT.
std::string bareHint(std::string_view option, const std::string& shown, double magnitude) {
  if (magnitude > kBareNanoteslaAbove_uT) {
    return std::string(option) + " " + shown + ": a bare number is uT, and " + fmt(magnitude) +
           " uT is far above the Earth's field (22..67 uT): if it is in nT, write " + shown +
           "nT (add the unit: uT, nT or G)";
  }
  if (magnitude < kBareGaussBelow_uT) {
    return std::string(option) + " " + shown + ": a bare number is uT, and " + fmt(magnitude) +
           " uT is far below the Earth's field (22..67 uT): if it is in gauss, write " + shown +
           "G; if it really is uT, write " + shown + "uT (add the unit: uT, nT or G); for field units "
           "(|B| = 1), leave --field out";
  }
  return "";
}

std::vector<std::string_view> splitCommas(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = s.find(',', start);
    out.push_back(s.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

bool plainNumber(std::string_view s, double& v) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc{} && end == s.data() + s.size() && std::isfinite(v);
}

std::string dateText(double year) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", year);
  return buf;
}

std::string yearText(double year) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", year);
  return buf;
}

}  // namespace

Result<double, std::string> parseFieldValue(std::string_view text, std::string_view option, bool allow_negative) {
  auto v = splitUnit(text, option);
  if (!v) return Unexpected{v.error()};
  const std::string shown(trim(text));
  if (!allow_negative && !(v.value().value > 0.0)) {
    return Unexpected{std::string(option) + " " + shown + ": the field's magnitude must be above 0"};
  }
  if (v.value().to_uT == 0.0) {
    if (std::string why = bareHint(option, shown, std::abs(v.value().value)); !why.empty()) {
      return Unexpected{why};
    }
    return v.value().value;
  }
  return v.value().value * v.value().to_uT;
}

CLI::Validator fieldValueTransform(const std::string& option) {
  return CLI::Validator(
      [option](std::string& text) -> std::string {
        auto v = parseFieldValue(text, option);
        if (!v) return v.error();
        char buf[40];
        std::snprintf(buf, sizeof buf, "%.17g", v.value());
        text = buf;
        return std::string();
      },
      "VALUE[uT|nT|G]", "field value");
}

Result<Vec3, std::string> parseFieldNed(std::string_view text, std::string_view option) {
  const std::string quoted = std::string(option) + " '" + std::string(text) + "'";
  const auto parts = splitCommas(text);
  if (parts.size() != 3) {
    return Unexpected{quoted + ": expected three components north,east,down (e.g. 22.83,5.39,41.69uT "
                      "or 22825.7nT,5393.9nT,41690.9nT), found " + std::to_string(parts.size())};
  }
  std::array<ValueWithUnit, 3> c;
  for (std::size_t k = 0; k < 3; ++k) {
    auto v = splitUnit(parts[k], option);
    if (!v) return Unexpected{quoted + ": component " + std::to_string(k + 1) + ": " + v.error()};
    c[k] = v.value();
  }
  // One unit after the last applies to all three; otherwise each carries its own or none does.
  const bool last_only = c[2].to_uT != 0.0 && c[0].to_uT == 0.0 && c[1].to_uT == 0.0;
  if (last_only) {
    c[0].to_uT = c[2].to_uT;
    c[1].to_uT = c[2].to_uT;
  } else if ((c[0].to_uT == 0.0) != (c[1].to_uT == 0.0) || (c[1].to_uT == 0.0) != (c[2].to_uT == 0.0)) {
    return Unexpected{quoted + ": give a unit on every component, on none (uT), or once after the last "
                      "for all three (e.g. 22825.7,5393.9,41690.9nT)"};
  }
  Vec3 ned;
  for (int k = 0; k < 3; ++k) ned(k) = c[static_cast<std::size_t>(k)].value * (c[static_cast<std::size_t>(k)].to_uT == 0.0 ? 1.0 : c[static_cast<std::size_t>(k)].to_uT);
  if (c[0].to_uT == 0.0) {
    if (std::string why = bareHint(option, std::string(trim(text)), ned.norm()); !why.empty()) {
      return Unexpected{why + " (the vector's length is judged)"};
    }
  }
  if (!(ned.norm() > 0.0)) return Unexpected{quoted + ": the field is zero"};
  return ned;
}

Result<GeodeticLocation, std::string> parseLocation(std::string_view text, std::string_view option) {
  const std::string quoted = std::string(option) + " '" + std::string(text) + "'";
  const auto parts = splitCommas(text);
  if (parts.size() < 2 || parts.size() > 3) {
    return Unexpected{quoted + ": expected LAT,LON or LAT,LON,HEIGHT_KM (geodetic degrees, north and "
                      "east positive; height above the WGS-84 ellipsoid in km), e.g. 36.9914,-122.0609,0.1"};
  }
  GeodeticLocation loc;
  double* const fields[] = {&loc.latitude_deg, &loc.longitude_deg, &loc.height_km};
  static const char* const kNames[] = {"latitude", "longitude", "height"};
  for (std::size_t k = 0; k < parts.size(); ++k) {
    if (!plainNumber(parts[k], *fields[k])) {
      return Unexpected{quoted + ": the " + kNames[k] + " '" + std::string(trim(parts[k])) +
                        "' is not a number (decimal degrees, km for the height)"};
    }
  }
  if (std::abs(loc.latitude_deg) > 90.0) {
    return Unexpected{quoted + ": the latitude " + fmt(loc.latitude_deg) + " deg is not in -90..90"};
  }
  if (loc.longitude_deg <= -180.0 - 1e-12 || loc.longitude_deg > 360.0) {
    return Unexpected{quoted + ": the longitude " + fmt(loc.longitude_deg) + " deg is not in -180..360"};
  }
  if (loc.longitude_deg > 180.0) loc.longitude_deg -= 360.0;  // 0..360 east, as NOAA's test values give it
  if (loc.height_km < -10.0 || loc.height_km > 1000.0) {
    return Unexpected{quoted + ": the height " + fmt(loc.height_km) +
                      " km is not in -10..1000 km (it is in km above the ellipsoid, not m)"};
  }
  return loc;
}

double todayDecimalYear() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  auto y = decimalYearOfDate(utc.tm_year + 1900, utc.tm_mon + 1, utc.tm_mday);
  return y ? y.value() : 1900.0 + utc.tm_year;
}

Result<std::string, std::string> findWmmFile() {
  namespace fs = std::filesystem;
  std::vector<std::string> tried;
  if (const char* env = std::getenv("IMUCAL_WMM_FILE"); env != nullptr && *env != '\0') {
    std::error_code env_ec;  // a name too long or unreadable is "no such file", not an exception
    if (fs::is_regular_file(env, env_ec)) return std::string(env);
    return Unexpected{std::string("IMUCAL_WMM_FILE=") + env + ": no such file"};
  }
  std::vector<fs::path> candidates;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back(exe.parent_path().parent_path() / "share/imucal/wmm/WMM2025.COF");
  if (*IMUCAL_WMM_INSTALLED_FILE != '\0') candidates.emplace_back(IMUCAL_WMM_INSTALLED_FILE);
  if (*IMUCAL_WMM_SOURCE_FILE != '\0') candidates.emplace_back(IMUCAL_WMM_SOURCE_FILE);
  for (const fs::path& p : candidates) {
    if (fs::is_regular_file(p, ec)) return p.string();
    tried.push_back(p.string());
  }
  std::string list;
  for (const std::string& t : tried) list += (list.empty() ? "" : ", ") + t;
  return Unexpected{"the World Magnetic Model's coefficient file WMM2025.COF was not found (looked in " + list +
                    "); set IMUCAL_WMM_FILE to its path"};
}

Result<LoadedWmm, std::string> loadWmm() {
  auto path = findWmmFile();
  if (!path) return Unexpected{path.error()};
  std::ifstream in(path.value(), std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in && !in.eof()) return Unexpected{path.value() + ": cannot be read"};
  auto model = parseWmmCoefficients(text.str(), path.value());
  if (!model) return Unexpected{model.error()};
  return LoadedWmm{std::move(model).value(), path.value()};
}

Vec3 FieldAtLocation::nedMicrotesla() const { return Vec3(field.x_nT, field.y_nT, field.z_nT) * 1e-3; }

std::string FieldAtLocation::describe() const {
  return wmm.model.name + " at " + fmt(location.latitude_deg) + ", " + fmt(location.longitude_deg) + ", " +
         fmt(location.height_km) + " km on " + dateText(decimal_year);
}

Result<FieldAtLocation, std::string> fieldAtLocation(std::string_view location, std::string_view date,
                                                     bool force, std::ostream& warnings) {
  FieldAtLocation f;
  auto loc = parseLocation(location);
  if (!loc) return Unexpected{loc.error()};
  f.location = loc.value();
  if (f.location.height_km > 20.0) {
    warnings << "imucal: warning: --location height " << fmt(f.location.height_km)
             << " km above the ellipsoid (an aircraft or a satellite): the height is in km; if you meant m, write "
             << fmt(f.location.height_km / 1000.0) << "\n";
  }
  if (date.empty()) {
    f.decimal_year = todayDecimalYear();
  } else {
    auto y = parseWmmDate(date);
    if (!y) return Unexpected{"--date " + y.error()};
    f.decimal_year = y.value();
  }
  auto wmm = loadWmm();
  if (!wmm) return Unexpected{wmm.error()};
  f.wmm = std::move(wmm).value();
  const WmmModel& m = f.wmm.model;
  f.within_validity = f.decimal_year >= m.validFrom() && f.decimal_year <= m.validUntil();
  if (!f.within_validity) {
    const std::string why = "the date " + dateText(f.decimal_year) + " is outside " + m.name + "'s validity (" +
                            yearText(m.validFrom()) + " to " + yearText(m.validUntil()) + ")";
    if (!force) {
      return Unexpected{why + ": give a date in it with --date, or --force to extrapolate the secular "
                              "variation (its error grows by tens of nT a year)"};
    }
    warnings << "imucal: warning: " << why << "; --force: extrapolated, less accurate\n";
  }
  f.field = evaluateWmm(m, f.location.latitude_deg, f.location.longitude_deg, f.location.height_km, f.decimal_year);
  return f;
}

bool FieldOptions::forced() const {
  if (cmd == nullptr) return false;
  const CLI::Option* o = cmd->get_option_no_throw("--force");
  return o != nullptr && o->count() > 0;
}

void addFieldOptions(CLI::App& cmd, FieldOptions& opt, const std::string& what, const std::string& default_text,
                     bool with_field) {
  opt.cmd = &cmd;
  CLI::Option* field = nullptr;
  if (with_field) {
    field = cmd.add_option("--field", opt.field,
                           "Magnitude of the local magnetic field with its unit: 47.8uT (or µT), 47835nT, "
                           "0.478G (gauss); a bare number is uT (one that looks like nT or gauss is refused): " +
                               what + " (" + default_text + ")");
  }
  CLI::Option* ned = cmd.add_option("--field-ned", opt.field_ned,
                                    "The field's north,east,down components (IGRF/WMM X,Y,Z, e.g. NOAA's "
                                    "calculator) with a unit each or once at the end: 22825.7,5393.9,41690.9nT; "
                                    "the magnitude is their length");
  CLI::Option* location = cmd.add_option("--location", opt.location,
                                         "LAT,LON[,HEIGHT_KM]: the field of the World Magnetic Model 2025 there "
                                         "(geodetic deg, north/east positive; km above the WGS-84 ellipsoid, "
                                         "default 0); see 'imucal field'");
  CLI::Option* date = cmd.add_option("--date", opt.date,
                                     "With --location: YYYY-MM-DD or a decimal year (default today, UTC); the model "
                                     "is valid 2025.0 to 2030.0");
  date->needs(location);
  ned->excludes(location);
  if (field != nullptr) {
    field->excludes(ned);
    field->excludes(location);
  }
  if (cmd.get_option_no_throw("--force") == nullptr) {
    cmd.add_flag("--force", opt.own_force,
                 "Use --location with a --date outside the model's validity (2025.0 to 2030.0), with a warning");
  }
}

Result<std::optional<ResolvedField>, std::string> resolveField(const FieldOptions& opt, std::ostream& warnings) {
  if (!opt.given()) return std::optional<ResolvedField>{};
  ResolvedField r;
  if (!opt.field.empty()) {
    auto v = parseFieldValue(opt.field, "--field");
    if (!v) return Unexpected{v.error()};
    r.magnitude_uT = v.value();
    r.note = "field " + fmt(r.magnitude_uT) + " uT (--field)";
  } else if (!opt.field_ned.empty()) {
    auto v = parseFieldNed(opt.field_ned, "--field-ned");
    if (!v) return Unexpected{v.error()};
    r.ned_uT = v.value();
    r.magnitude_uT = v.value().norm();
    r.note = "field " + fmt(r.magnitude_uT) + " uT (the length of --field-ned)";
  } else {
    auto f = fieldAtLocation(opt.location, opt.date, opt.forced(), warnings);
    if (!f) return Unexpected{f.error()};
    r.ned_uT = f.value().nedMicrotesla();
    r.magnitude_uT = f.value().field.f_nT * 1e-3;
    r.note = "field " + fmt(r.magnitude_uT) + " uT (" + f.value().describe() + ")";
    r.model = std::move(f).value();
  }
  return std::optional<ResolvedField>{std::move(r)};
}

}  // namespace imucal::app
