#include <imucal/hardware/line_parser.hpp>

#include "csv_detail.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <system_error>
#include <utility>

namespace imucal::hw {
namespace {

using detail::conversionFor;
using detail::isBlank;
using detail::lowerCopy;
using detail::makeError;
using detail::trim;

/// Trims spaces and one pair of surrounding double (or single) quotes.
std::string_view unquote(std::string_view s) {
  s = trim(s);
  if (s.size() >= 2 && ((s.front() == '"' && s.back() == '"') || (s.front() == '\'' && s.back() == '\''))) {
    s = trim(s.substr(1, s.size() - 2));
  }
  return s;
}

/// Splits one line into fields. On a line with a comma or semicolon those separate the fields
/// (and spaces around them are trimmed); otherwise runs of spaces and tabs do.
class FieldCursor {
 public:
  FieldCursor(std::string_view line, bool delimited)
      : p_(line.data()), end_(line.data() + line.size()), delimited_(delimited) {}

  /// The next field (trimmed, unquoted), or false after the last one.
  bool next(std::string_view& field) {
    if (done_) return false;
    if (delimited_) {
      const char* q = p_;
      while (q != end_ && *q != ',' && *q != ';') ++q;
      field = unquote(std::string_view(p_, static_cast<std::size_t>(q - p_)));
      if (q == end_) {
        done_ = true;
      } else {
        p_ = q + 1;
      }
      return true;
    }
    while (p_ != end_ && isBlank(*p_)) ++p_;
    if (p_ == end_) {
      done_ = true;
      return false;
    }
    const char* q = p_;
    while (q != end_ && !isBlank(*q)) ++q;
    field = unquote(std::string_view(p_, static_cast<std::size_t>(q - p_)));
    p_ = q;
    return true;
  }

 private:
  const char* p_;
  const char* end_;
  bool delimited_;
  bool done_ = false;
};

bool hasDelimiter(std::string_view line) {
  return std::memchr(line.data(), ',', line.size()) != nullptr ||
         std::memchr(line.data(), ';', line.size()) != nullptr;
}

/// Drops one leading '+' (std::from_chars does not accept it).
std::string_view dropPlus(std::string_view s) {
  if (s.size() >= 2 && s.front() == '+' && s[1] != '-' && s[1] != '+') s.remove_prefix(1);
  return s;
}

/// Whether the text starts like a number (sign, digit or decimal point): a banner or a header
/// does not.
bool startsLikeNumber(std::string_view s) {
  if (!s.empty() && (s.front() == '+' || s.front() == '-')) s.remove_prefix(1);
  if (!s.empty() && s.front() == '.') s.remove_prefix(1);
  return !s.empty() && s.front() >= '0' && s.front() <= '9';
}

/// nan, inf or infinity (any case, with a sign): a number that is not finite, which makes the
/// line malformed, where other text at its start would make it a banner or a header.
bool isNonFiniteWord(std::string_view s) {
  if (!s.empty() && (s.front() == '+' || s.front() == '-')) s.remove_prefix(1);
  auto is = [s](std::string_view w) {
    return s.size() == w.size() &&
           std::equal(s.begin(), s.end(), w.begin(), [](char a, char b) { return (a | 0x20) == b; });
  };
  return is("nan") || is("inf") || is("infinity");
}

enum class NumStatus : std::uint8_t { ok, not_number, not_finite, out_of_range, not_integer };

NumStatus parseDouble(std::string_view s, double& out) {
  s = dropPlus(s);
  const char* b = s.data();
  const char* e = b + s.size();
  const auto r = std::from_chars(b, e, out, std::chars_format::general);
  if (r.ec == std::errc::result_out_of_range) return NumStatus::out_of_range;
  if (r.ec != std::errc{} || r.ptr != e) return NumStatus::not_number;
  if (!std::isfinite(out)) return NumStatus::not_finite;
  return NumStatus::ok;
}

NumStatus parseCount(std::string_view s, std::int64_t& out) {
  s = dropPlus(s);
  const char* b = s.data();
  const char* e = b + s.size();
  const auto r = std::from_chars(b, e, out, 10);
  if (r.ec == std::errc{} && r.ptr == e) return NumStatus::ok;
  // Say whether it is a number at all, to make the message useful.
  double d = 0.0;
  const NumStatus as_double = parseDouble(s, d);
  if (as_double == NumStatus::ok) {
    return r.ec == std::errc::result_out_of_range ? NumStatus::out_of_range : NumStatus::not_integer;
  }
  return as_double;
}

/// Parses a plain decimal (no exponent) with at most `decimals` fraction digits exactly into
/// an integer in units of 10^-decimals. False when the text has another form or overflows.
bool parseFixed(std::string_view s, int decimals, std::int64_t& out) {
  bool negative = false;
  if (!s.empty() && (s.front() == '+' || s.front() == '-')) {
    negative = s.front() == '-';
    s.remove_prefix(1);
  }
  std::int64_t whole = 0;
  std::size_t i = 0;
  std::size_t digits = 0;
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  for (; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i, ++digits) {
    const int d = s[i] - '0';
    if (whole > (kMax - d) / 10) return false;
    whole = whole * 10 + d;
  }
  std::int64_t frac = 0;
  int frac_digits = 0;
  if (i < s.size() && s[i] == '.') {
    ++i;
    for (; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i, ++digits) {
      if (frac_digits == decimals) return false;
      frac = frac * 10 + (s[i] - '0');
      ++frac_digits;
    }
  }
  if (i != s.size() || digits == 0) return false;
  std::int64_t scale = 1;
  for (int k = 0; k < decimals; ++k) scale *= 10;
  std::int64_t frac_scale = 1;
  for (int k = frac_digits; k < decimals; ++k) frac_scale *= 10;
  if (whole > (std::numeric_limits<std::int64_t>::max() - frac * frac_scale) / scale) return false;
  const std::int64_t v = whole * scale + frac * frac_scale;
  out = negative ? -v : v;
  return true;
}

/// A time column into int64 ns: exact for plain decimals, else through a double.
NumStatus parseTime(std::string_view s, double ns_per_unit, int decimals, std::int64_t& t_ns) {
  std::int64_t fixed = 0;
  if (parseFixed(s, decimals, fixed)) {
    t_ns = fixed;  // units of 10^-decimals of the column unit == ns for (t: 9, t_ms: 6)
    return NumStatus::ok;
  }
  double v = 0.0;
  const NumStatus st = parseDouble(s, v);
  if (st != NumStatus::ok) return st;
  const double ns = v * ns_per_unit;
  // 2^63 ns is about 292 years; beyond it the time has no int64 representation.
  if (!(std::fabs(ns) < 9.2e18)) return NumStatus::out_of_range;
  t_ns = std::llround(ns);
  return NumStatus::ok;
}

Sensor sensorOf(Column c) {
  return c <= Column::az ? Sensor::accel : (c <= Column::gz ? Sensor::gyro : Sensor::mag);
}
int axisOf(Column c) { return (static_cast<int>(c) - static_cast<int>(Column::ax)) % 3; }

constexpr std::array<Column, 12> kKnownColumns = {Column::t,  Column::t_ms, Column::ax, Column::ay,
                                                  Column::az, Column::gx,   Column::gy, Column::gz,
                                                  Column::mx, Column::my,   Column::mz, Column::temp};

std::string knownColumnList() {
  std::string s;
  for (const Column c : kKnownColumns) {
    if (!s.empty()) s += ", ";
    s += columnName(c);
  }
  return s;
}

std::string numMessage(NumStatus st, Column c, std::string_view text) {
  std::string m;
  switch (st) {
    case NumStatus::not_number: m = "not a number"; break;
    case NumStatus::not_finite: m = "not a finite number"; break;
    case NumStatus::out_of_range: m = "number out of range"; break;
    case NumStatus::not_integer: m = "not an integer count (raw units)"; break;
    case NumStatus::ok: break;
  }
  m += " in column ";
  m += columnName(c);
  m += ": '";
  m.append(text.substr(0, 40));
  m += "'";
  return m;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Column names

std::string_view columnName(Column c) {
  switch (c) {
    case Column::ignore: return "_";
    case Column::t: return "t";
    case Column::t_ms: return "t_ms";
    case Column::ax: return "ax";
    case Column::ay: return "ay";
    case Column::az: return "az";
    case Column::gx: return "gx";
    case Column::gy: return "gy";
    case Column::gz: return "gz";
    case Column::mx: return "mx";
    case Column::my: return "my";
    case Column::mz: return "mz";
    case Column::temp: return "temp";
  }
  return "?";
}

std::optional<Column> columnFromName(std::string_view name) {
  const std::string n = lowerCopy(trim(name));
  if (n == "_" || n == "-") return Column::ignore;
  for (const Column c : kKnownColumns) {
    if (n == columnName(c)) return c;
  }
  return std::nullopt;
}

std::optional<Column> columnFromHeaderName(std::string_view raw_name) {
  std::string n = lowerCopy(unquote(raw_name));
  if (n.empty()) return std::nullopt;
  if (auto c = columnFromName(n)) return c;

  // A unit in parentheses or brackets, only for time: "timestamp(ms)", "time [s]".
  std::string unit;
  if (const auto open = n.find_first_of("(["); open != std::string::npos && open > 0 &&
                                               (n.back() == ')' || n.back() == ']')) {
    unit = std::string(trim(std::string_view(n).substr(open + 1, n.size() - open - 2)));
    n = std::string(trim(std::string_view(n).substr(0, open)));
  }
  const bool time_base = n == "t" || n == "time" || n == "timestamp";
  if (time_base && (unit.empty() || unit == "s")) return Column::t;
  if (time_base && unit == "ms") return Column::t_ms;
  if (unit.empty() && (n == "t_s" || n == "time_s" || n == "timestamp_s")) return Column::t;
  if (unit.empty() && (n == "time_ms" || n == "timestamp_ms")) return Column::t_ms;
  if (!unit.empty()) return std::nullopt;  // a unit on a sensor column is not ours to guess
  if (n == "temperature") return Column::temp;

  // "<sensor>[_ -.]<axis>": Accel_x, acc_x, gyro x, mag.z, ...
  std::string compact;
  for (const char ch : n) {
    if (ch != '_' && ch != ' ' && ch != '-' && ch != '.') compact += ch;
  }
  if (compact.size() < 2) return std::nullopt;
  const char axis = compact.back();
  if (axis != 'x' && axis != 'y' && axis != 'z') return std::nullopt;
  const std::string prefix = compact.substr(0, compact.size() - 1);
  const int axis_index = axis - 'x';
  int sensor = -1;
  if (prefix == "a" || prefix == "acc" || prefix == "accel" || prefix == "accelerometer") sensor = 0;
  if (prefix == "g" || prefix == "gyr" || prefix == "gyro" || prefix == "gyroscope") sensor = 1;
  if (prefix == "m" || prefix == "mag" || prefix == "magnetometer") sensor = 2;
  if (sensor < 0) return std::nullopt;
  return static_cast<Column>(static_cast<int>(Column::ax) + 3 * sensor + axis_index);
}

std::vector<std::string> splitColumnList(std::string_view list) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t comma = list.find(',', start);
    const std::size_t stop = comma == std::string_view::npos ? list.size() : comma;
    out.emplace_back(trim(list.substr(start, stop - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (out.size() == 1 && out.front().empty()) out.clear();
  return out;
}

// ---------------------------------------------------------------------------------------------
// Errors

std::string CsvError::describe() const {
  std::string s;
  if (!file.empty()) s += file;
  if (line != 0) {
    if (!s.empty()) s += ':';
    s += std::to_string(line);
  }
  if (!s.empty()) s += ": ";
  s += message;
  return s;
}

// ---------------------------------------------------------------------------------------------
// Line parser

Result<SampleLineParser, CsvError> SampleLineParser::build(std::vector<Column> columns,
                                                           const ScaleOptions& scale,
                                                           bool partial_axes) {
  if (auto why = scale.validate()) return Unexpected{makeError(CsvError::Code::bad_options, *why)};
  SampleLineParser p;
  std::array<int, 13> seen{};
  std::size_t needed = 0;
  for (std::size_t i = 0; i < columns.size(); ++i) {
    const Column c = columns[i];
    if (c == Column::ignore) continue;
    if (seen[static_cast<std::size_t>(c)]++ != 0) {
      return Unexpected{makeError(CsvError::Code::bad_columns,
                                  "column '" + std::string(columnName(c)) + "' is named twice")};
    }
    needed = i + 1;
  }
  if (needed == 0) {
    return Unexpected{makeError(CsvError::Code::bad_columns,
                                "no known column (expected some of " + knownColumnList() + ")")};
  }
  const auto has = [&seen](Column c) { return seen[static_cast<std::size_t>(c)] != 0; };
  if (has(Column::t) && has(Column::t_ms)) {
    return Unexpected{makeError(CsvError::Code::bad_columns, "both t and t_ms are named; keep one")};
  }
  for (int s = 0; s < 3; ++s) {
    const auto first = static_cast<int>(Column::ax) + 3 * s;
    int count = 0;
    std::string found;
    for (int a = 0; a < 3; ++a) {
      const auto c = static_cast<Column>(first + a);
      if (has(c)) {
        ++count;
        if (!found.empty()) found += ", ";
        found += columnName(c);
      }
    }
    const auto sensor = static_cast<Sensor>(s);
    if (count != 0 && count != 3 && !partial_axes) {
      const auto c0 = static_cast<Column>(first);
      return Unexpected{makeError(
          CsvError::Code::bad_columns,
          std::string(name(sensor)) + " needs all three of " + std::string(columnName(c0)) + ", " +
              std::string(columnName(static_cast<Column>(first + 1))) + ", " +
              std::string(columnName(static_cast<Column>(first + 2))) + "; found only " + found)};
    }
    if (count != 0) p.channels_ = static_cast<std::uint8_t>(p.channels_ | static_cast<std::uint8_t>(channelOf(sensor)));
    p.conv_[s] = conversionFor(sensor, scale);
  }
  if (has(Column::t) || has(Column::t_ms)) {
    p.channels_ = static_cast<std::uint8_t>(p.channels_ | static_cast<std::uint8_t>(Channel::time));
  }
  if (has(Column::temp)) {
    p.channels_ = static_cast<std::uint8_t>(p.channels_ | static_cast<std::uint8_t>(Channel::temp));
  }
  columns.resize(needed);
  p.columns_ = std::move(columns);
  p.needed_ = needed;
  p.raw_ = scale.units == Units::raw;
  return p;
}

Result<SampleLineParser, CsvError> SampleLineParser::fromColumns(std::span<const std::string> names,
                                                                 const ScaleOptions& scale,
                                                                 bool partial_axes) {
  std::vector<Column> columns;
  columns.reserve(names.size());
  for (const std::string& n : names) {
    const auto c = columnFromName(n);
    if (!c) {
      return Unexpected{makeError(CsvError::Code::bad_columns,
                                  "unknown column '" + n + "' (known: " + knownColumnList() +
                                      "; _ or - to ignore one)")};
    }
    columns.push_back(*c);
  }
  return build(std::move(columns), scale, partial_axes);
}

Result<SampleLineParser, CsvError> SampleLineParser::fromHeader(std::string_view header_line,
                                                                const ScaleOptions& scale,
                                                                bool partial_axes) {
  while (!header_line.empty() && (header_line.back() == '\r' || header_line.back() == '\n')) {
    header_line.remove_suffix(1);
  }
  std::vector<Column> columns;
  FieldCursor cursor(header_line, hasDelimiter(header_line));
  std::string_view field;
  while (cursor.next(field)) columns.push_back(columnFromHeaderName(field).value_or(Column::ignore));
  auto r = build(std::move(columns), scale, partial_axes);
  if (!r.ok()) {
    CsvError e = r.error();
    e.message = "header '" + std::string(trim(header_line).substr(0, 80)) + "': " + e.message;
    if (e.code == CsvError::Code::bad_columns && e.message.find("no known column") != std::string::npos) {
      e.message += "; for a headerless log name the columns (--columns ax,ay,az)";
    }
    return Unexpected{std::move(e)};
  }
  return r;
}

ParsedLine SampleLineParser::parse(std::string_view line) const {
  ParsedLine out;
  while (!line.empty() && (line.back() == '\r' || line.back() == '\n')) line.remove_suffix(1);

  // One pass: is there anything but separators, and which separators?
  bool delimited = false;
  bool comma = false;
  bool semicolon = false;
  bool content = false;
  std::size_t first = line.size();
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (c == ',' || c == ';') {
      delimited = true;
      (c == ',' ? comma : semicolon) = true;
    } else if (!isBlank(c)) {
      if (!content) first = i;
      content = true;
    }
  }
  if (!content) {
    out.kind = LineKind::empty;
    return out;
  }
  if (line[first] == '#') {
    out.kind = LineKind::comment;
    return out;
  }
  if (comma && semicolon && startsLikeNumber(line.substr(first))) {
    // "0,123;0,456": read as separators, the commas would split every value in two.
    out.kind = LineKind::malformed;
    out.reason = "both ',' and ';' on one line: decimal commas (0,5)? values need a decimal point (0.5)";
    return out;
  }

  Sample& s = out.sample;
  s.present = channels_;
  FieldCursor cursor(line, delimited);
  std::string_view field;
  std::size_t index = 0;
  std::size_t last_filled = 0;       // 1 + index of the last non-empty field
  std::size_t first_blank = 0;       // 1 + index of the first blank named field
  bool first_field_checked = false;
  std::int64_t counts[3][3] = {};
  while (index < needed_ && cursor.next(field)) {
    const Column c = columns_[index];
    ++index;
    if (field.empty()) {
      if (c != Column::ignore && first_blank == 0) first_blank = index;
      continue;
    }
    if (!first_field_checked) {
      first_field_checked = true;
      if (!startsLikeNumber(field) && !isNonFiniteWord(field)) {
        out.kind = LineKind::text;
        out.reason = "not a number: '" + std::string(field.substr(0, 40)) + "'";
        return out;
      }
    }
    if (first_blank != 0) {
      out.kind = LineKind::malformed;
      out.reason = "blank value in column " + std::string(columnName(columns_[first_blank - 1]));
      return out;
    }
    last_filled = index;
    NumStatus st = NumStatus::ok;
    switch (c) {
      case Column::ignore: break;
      case Column::t: st = parseTime(field, 1e9, 9, s.t_ns); break;
      case Column::t_ms: st = parseTime(field, 1e6, 6, s.t_ns); break;
      case Column::temp: st = parseDouble(field, s.temp_c); break;
      default: {
        const Sensor sensor = sensorOf(c);
        const int axis = axisOf(c);
        const auto si = static_cast<std::size_t>(sensor);
        double v = 0.0;
        if (raw_) {
          std::int64_t count = 0;
          st = parseCount(field, count);
          v = conv_[si].toEngineering(count);
          counts[si][axis] = count;
        } else {
          st = parseDouble(field, v);
        }
        s.vec(sensor)[axis] = v;
        break;
      }
    }
    if (st != NumStatus::ok) {
      out.kind = LineKind::malformed;
      out.reason = numMessage(st, c, field);
      return out;
    }
  }
  if (last_filled == 0) {
    // Only blank fields among the named columns, but something beyond them: not a sample.
    out.kind = LineKind::malformed;
    out.reason = "no values in the named columns";
    return out;
  }
  if (last_filled < needed_) {
    out.kind = LineKind::malformed;
    out.reason = "expected " + std::to_string(needed_) + " values, found " + std::to_string(last_filled);
    return out;
  }

  bool any_sensor = false;
  bool all_zero = true;
  bool saturated = false;
  for (int si = 0; si < 3; ++si) {
    const auto sensor = static_cast<Sensor>(si);
    if (!s.has(channelOf(sensor))) continue;
    any_sensor = true;
    const Vec3& v = s.vec(sensor);
    const detail::Conversion& k = conv_[si];
    for (int a = 0; a < 3; ++a) {
      if (v[a] != 0.0) all_zero = false;
      if (raw_ ? k.saturatedRaw(counts[si][a], v[a]) : k.saturated(v[a])) saturated = true;
    }
  }
  if (any_sensor && all_zero) {
    out.kind = LineKind::zero;
  } else if (saturated) {
    out.kind = LineKind::saturated;
  } else {
    out.kind = LineKind::sample;
  }
  return out;
}

}  // namespace imucal::hw
