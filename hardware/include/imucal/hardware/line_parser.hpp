#pragma once
/// One text line of a sample file or a serial stream parsed into a Sample, with a verdict.
///
/// The columns of a line are named either by a header line or, for headerless logs as a
/// microcontroller prints them over a serial line, by the caller (`--columns ax,ay,az`). Column
/// names and their units:
///
///   t [s]   t_ms [ms]   ax ay az [g]   gx gy gz [deg/s]   mx my mz [µT]   temp [°C]
///   `_` or `-` names a column to ignore.
///
/// In raw units the sensor columns (ax..mz) hold integer counts (units.hpp); `t`, `t_ms` and
/// `temp` are always in their own units. A sample the parser calls valid is in engineering units
/// and finite.
///
/// Real logs are messy; the rules for one line (each one has a test in tests/hardware/):
/// - `#` lines are comments; a trailing CR is ignored; separators are commas, semicolons (with
///   optional spaces around them: `, `) or, on a line with neither, runs of spaces and tabs;
///   values may be quoted (`"123"`); trailing empty fields and fields beyond the named columns
///   are ignored.
/// - A line that is empty or holds only separators (`,,`) is `empty`.
/// - A line whose first field is neither a number nor nan/inf (a terminal program's banner such
///   as PuTTY's `=~=~=~= PuTTY log ...`, or a header when columns are given) is `text`; whether
///   that is preamble or malformed is the caller's rule (sample_file.hpp, serial_source.hpp).
/// - Malformed: a missing or blank named field (`33,2,` is "expected 3 values, found 2"), a value
///   that is not a number, `nan` or `inf`, a non-integer count in raw units (`92.958`), a time out
///   of the int64 ns range, a data line with both ',' and ';' (decimal commas: `0,5;1,25`).
/// - Saturated: any sensor component at or beyond its full scale (the rule is in units.hpp).
/// - Zero: every present sensor component is exactly 0, an artefact of loggers that print an
///   all-zero row before the first reading.
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>
#include <imucal/hardware/units.hpp>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace imucal::hw {

/// The columns a sample file can hold.
enum class Column : std::uint8_t { ignore, t, t_ms, ax, ay, az, gx, gy, gz, mx, my, mz, temp };

/// The canonical name of a column ("t", "ax", ..., "_" for ignore).
[[nodiscard]] std::string_view columnName(Column c);

/// A column named by the caller (--columns): exactly one of the names above, case-insensitive,
/// or `_` / `-` for ignore. nullopt for anything else.
[[nodiscard]] std::optional<Column> columnFromName(std::string_view name);

/// A column named in a file's header, leniently: case-insensitive, surrounding spaces and
/// quotes stripped, and a few unambiguous spellings accepted (`Accel_x`, `acc_x`, `gyro_x`,
/// `mag_x`, `time`, `timestamp`, `time(s)`, `timestamp(ms)`, `time_ms`, `temperature`).
/// nullopt for an unknown name (the column is then ignored).
[[nodiscard]] std::optional<Column> columnFromHeaderName(std::string_view name);

/// Splits a column list such as "ax,ay,az,_,mx,my,mz" at commas (spaces trimmed).
[[nodiscard]] std::vector<std::string> splitColumnList(std::string_view list);

/// Why parsing a layout, or reading or writing a sample file, failed.
struct CsvError {
  enum class Code : std::uint8_t {
    bad_options,    ///< ScaleOptions::validate() failed
    bad_columns,    ///< a column list or header that names no usable layout
    no_header,      ///< the file ended before a header line (and no columns were given)
    open_failed,    ///< the file could not be opened
    read_failed,    ///< an I/O error while reading
    malformed_line, ///< a malformed data line (without skip_bad)
    line_too_long,  ///< a line longer than the reader's buffer (1 MiB)
    write_failed,   ///< the output stream went bad
  };
  Code code = Code::malformed_line;
  std::string file;       ///< the file, empty when not reading one
  std::size_t line = 0;   ///< 1-based line number, 0 when not about one line
  std::string message;    ///< what is wrong, e.g. "expected 3 values, found 2"

  /// "FILE:LINE: message" (the parts that are known).
  [[nodiscard]] std::string describe() const;
};

/// The result of parsing one line.
enum class LineKind : std::uint8_t {
  sample,     ///< a valid sample
  comment,    ///< a `#` line
  empty,      ///< blank or only separators
  text,       ///< the first field is not a number (a header or a banner); `reason` says why
  malformed,  ///< `reason` says why
  saturated,  ///< parsed, but a component is at or beyond full scale
  zero,       ///< parsed, but every sensor component is 0
};

struct ParsedLine {
  LineKind kind = LineKind::empty;
  Sample sample;       ///< valid for sample (and, for information, saturated and zero)
  std::string reason;  ///< for text and malformed
};

/// The line-level parser: pure, no I/O, no state between lines (a serial reader or a fuzzer
/// calls parse() on each line it gets). A sensor named by one of its axes needs all three
/// unless `partial_axes` (then the missing axes read 0; see CsvOptions::partial_axes).
class SampleLineParser {
 public:
  /// Columns named by the caller; every name must be known (see columnFromName()).
  static Result<SampleLineParser, CsvError> fromColumns(std::span<const std::string> names,
                                                        const ScaleOptions& scale,
                                                        bool partial_axes = false);
  /// Columns named by a header line, leniently (see columnFromHeaderName()); unknown names ignored.
  static Result<SampleLineParser, CsvError> fromHeader(std::string_view header_line,
                                                       const ScaleOptions& scale,
                                                       bool partial_axes = false);

  /// Parses one line (without its line ending; a trailing '\r' is ignored).
  [[nodiscard]] ParsedLine parse(std::string_view line) const;

  /// The Channel bit set of the samples this layout produces.
  [[nodiscard]] std::uint8_t channels() const { return channels_; }
  [[nodiscard]] const std::vector<Column>& columns() const { return columns_; }

 private:
  static Result<SampleLineParser, CsvError> build(std::vector<Column> columns,
                                                  const ScaleOptions& scale, bool partial_axes);

  std::vector<Column> columns_;
  std::size_t needed_ = 0;  ///< fields needed: index of the last named column + 1
  std::uint8_t channels_ = 0;
  bool raw_ = false;
  detail::Conversion conv_[3];  ///< by Sensor
};

}  // namespace imucal::hw
