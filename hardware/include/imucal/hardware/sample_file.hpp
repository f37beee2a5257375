#pragma once
/// Reading and writing whole sample files (CSV) in imucal's engineering units.
///
/// A sample file has one sample a line, LF or CRLF; each line follows the rules of
/// line_parser.hpp (separators, quoting, columns, malformed, saturated, zero) and the units of
/// units.hpp. Whatever the input, the Sample that leaves the reader is in engineering units and
/// is finite.
///
/// The rules of a whole file (each one has a test in tests/hardware/):
/// - Without CsvOptions::columns the header is the first line that is neither blank nor a
///   comment (a UTF-8 byte order mark at the start of such a file is skipped).
/// - Before the first data line, a line whose first field is neither a number nor nan/inf (a
///   terminal program's banner, or a header when columns are given) is counted as `preamble` and
///   skipped; after it, such a line is malformed.
/// - Malformed lines stop the reader by default; with CsvOptions::skip_bad they are counted and
///   skipped. Besides the malformed lines of line_parser.hpp, a stamped sample whose time is below
///   the last stamped sample's is malformed (time going back; equal stamps are kept).
/// - Saturated samples are always dropped and counted.
/// - Zero rows are dropped and counted unless CsvOptions::keep_zero_rows.
/// - Empty lines are counted and skipped; comments are skipped.
/// - A line longer than the reader's buffer (1 MiB) is an error (line_too_long).
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>
#include <imucal/hardware/line_parser.hpp>
#include <imucal/hardware/units.hpp>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <ostream>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace imucal::hw {

/// What a reader skipped, and why.
struct DropCounts {
  std::size_t saturated = 0;  ///< samples with a component at or beyond full scale
  std::size_t zero = 0;       ///< samples whose every sensor component is 0 (logger artefact)
  std::size_t malformed = 0;  ///< malformed lines skipped (skip_bad)
  std::size_t empty = 0;      ///< blank lines or lines of separators only
  std::size_t preamble = 0;   ///< non-numeric lines before the first data line
  std::vector<std::size_t> malformed_lines;  ///< the first kMaxListedLines malformed line numbers

  static constexpr std::size_t kMaxListedLines = 5;

  /// Samples dropped (saturated + zero + malformed); empty and preamble lines are not samples.
  [[nodiscard]] std::size_t samples() const { return saturated + zero + malformed; }
  /// One line: "dropped 24 saturated, 1 malformed (line 4684)", or "dropped nothing".
  [[nodiscard]] std::string summary() const;
};

/// How to read a sample file.
struct CsvOptions {
  std::vector<std::string> columns;  ///< empty: the file's first line is a header naming them
  bool skip_bad = false;             ///< count and skip malformed lines instead of stopping
  ScaleOptions scale;
  /// Accept a sensor with only some of its axes (e.g. the single-axis captures of a two-point
  /// calibration); the missing axes read 0. Off by default: a tumble needs all three.
  bool partial_axes = false;
  /// Keep rows whose every sensor component is exactly 0 instead of dropping them as a logger
  /// artefact: in a coarsely quantised still capture (a BNO055 gyro at 16 LSB/(deg/s)) they are
  /// real readings.
  bool keep_zero_rows = false;
};

/// Streams samples from a file in constant memory (a 1 MiB buffer).
class SampleCsvReader {
 public:
  /// Opens the file, validates the options and (without columns) reads the header line.
  static Result<SampleCsvReader, CsvError> open(const std::filesystem::path& path,
                                                const CsvOptions& options);

  /// The next valid sample; nullopt at the end of the file; an error for a malformed line
  /// (unless skip_bad) or an I/O error.
  Result<std::optional<Sample>, CsvError> next();

  [[nodiscard]] const DropCounts& drops() const { return drops_; }
  [[nodiscard]] std::uint8_t channels() const { return parser_.channels(); }
  /// The number of the last line read (1-based).
  [[nodiscard]] std::size_t line() const { return line_no_; }
  /// An estimate of the lines still to read, from the file size and the line lengths seen in the
  /// buffer: a hint for reserve(), not a count.
  [[nodiscard]] std::size_t estimatedRemainingLines() const;

 private:
  struct FileCloser {
    void operator()(std::FILE* f) const;
  };
  SampleCsvReader(std::unique_ptr<std::FILE, FileCloser> file, std::string path,
                  SampleLineParser parser, bool skip_bad, bool keep_zero_rows);
  /// The next physical line, or nullopt at the end; an error on I/O failure or an overlong line.
  Result<std::optional<std::string_view>, CsvError> nextLine();
  CsvError error(CsvError::Code code, std::string message) const;

  std::unique_ptr<std::FILE, FileCloser> file_;
  std::string path_;
  SampleLineParser parser_;
  bool skip_bad_ = false;
  bool keep_zero_rows_ = false;
  bool seen_data_ = false;
  bool eof_ = false;
  std::vector<char> buf_;
  std::size_t begin_ = 0;  ///< start of the unread part of buf_
  std::size_t end_ = 0;    ///< end of the valid part of buf_
  std::size_t line_no_ = 0;
  std::int64_t last_t_ns_ = 0;    ///< the last stamped sample's stamp [ns]
  std::size_t last_t_line_ = 0;   ///< and its line (0: none yet)
  std::uintmax_t file_bytes_ = 0;  ///< size at open (0 if unknown)
  std::uintmax_t read_bytes_ = 0;  ///< bytes read from the file so far
  DropCounts drops_;
};

/// A whole sample file in memory.
struct SampleLog {
  std::vector<Sample> samples;
  DropCounts drops;
  std::uint8_t channels = 0;  ///< Channel bit set of every sample
};

/// Progress of a long read: (lines read so far, estimated total lines).
using CsvProgress = std::function<void(std::size_t line, std::size_t estimated_lines)>;

/// Reads a whole file with SampleCsvReader; `progress`, if given, is called every 4096 samples.
[[nodiscard]] Result<SampleLog, CsvError> readSampleCsv(const std::filesystem::path& path,
                                                        const CsvOptions& options,
                                                        const CsvProgress& progress = {});

/// Writes samples as CSV: a header line naming the columns of `channels` in the order
/// t, ax, ay, az, gx, gy, gz, mx, my, mz, temp, then one line a sample. `t` is in seconds,
/// written exactly from t_ns (9 decimals). Engineering values use the shortest representation
/// that reads back to the same double; raw units write rounded integer counts (values beyond
/// int16 are written as they are, and a reader drops them as saturated).
class SampleCsvWriter {
 public:
  /// Validates the scale and writes the header line; scale.units chooses the units written.
  static Result<SampleCsvWriter, CsvError> create(std::ostream& out, std::uint8_t channels,
                                                  const ScaleOptions& scale = {});
  /// Writes one sample (only the channels given to create()). False once the stream is bad.
  bool write(const Sample& s);

 private:
  SampleCsvWriter(std::ostream& out, std::uint8_t channels, bool raw);
  std::ostream* out_;
  std::uint8_t channels_ = 0;
  bool raw_ = false;
  detail::Conversion conv_[3];  ///< by Sensor
  std::string line_;
};

/// Writes all samples with SampleCsvWriter; the number of data lines written, or an error.
/// scale.units chooses the units written.
[[nodiscard]] Result<std::size_t, CsvError> writeSampleCsv(std::ostream& out,
                                                           std::span<const Sample> samples,
                                                           std::uint8_t channels,
                                                           const ScaleOptions& scale = {});
/// The same, with the units given explicitly (they replace scale.units).
[[nodiscard]] Result<std::size_t, CsvError> writeSampleCsv(std::ostream& out,
                                                           std::span<const Sample> samples,
                                                           std::uint8_t channels, Units units,
                                                           ScaleOptions scale = {});

}  // namespace imucal::hw
