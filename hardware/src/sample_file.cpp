#include <imucal/hardware/sample_file.hpp>

#include "csv_detail.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <system_error>
#include <utility>

namespace imucal::hw {
namespace {

constexpr std::size_t kBufferBytes = std::size_t{1} << 20U;  // 1 MiB: also the longest line

using detail::conversionFor;
using detail::makeError;

}  // namespace

// ---------------------------------------------------------------------------------------------
// Counts

std::string DropCounts::summary() const {
  std::string parts;
  const auto add = [&parts](std::size_t n, const char* what) {
    if (n == 0) return;
    if (!parts.empty()) parts += ", ";
    parts += std::to_string(n);
    parts += ' ';
    parts += what;
  };
  add(saturated, "saturated");
  add(zero, "all-zero");
  add(malformed, "malformed");
  if (malformed != 0 && !malformed_lines.empty()) {
    parts += malformed_lines.size() == 1 ? " (line " : " (lines ";
    for (std::size_t i = 0; i < malformed_lines.size(); ++i) {
      if (i != 0) parts += ", ";
      parts += std::to_string(malformed_lines[i]);
    }
    if (malformed > malformed_lines.size()) parts += ", ...";
    parts += ')';
  }
  add(empty, "empty");
  add(preamble, "preamble");
  return parts.empty() ? "dropped nothing" : "dropped " + parts;
}

// ---------------------------------------------------------------------------------------------
// Reader

void SampleCsvReader::FileCloser::operator()(std::FILE* f) const {
  if (f != nullptr) std::fclose(f);
}

SampleCsvReader::SampleCsvReader(std::unique_ptr<std::FILE, FileCloser> file, std::string path,
                                 SampleLineParser parser, bool skip_bad,
                                 bool keep_zero_rows)
    : file_(std::move(file)),
      path_(std::move(path)),
      parser_(std::move(parser)),
      skip_bad_(skip_bad),
      keep_zero_rows_(keep_zero_rows),
      buf_(kBufferBytes) {}

CsvError SampleCsvReader::error(CsvError::Code code, std::string message) const {
  CsvError e;
  e.code = code;
  e.file = path_;
  e.line = line_no_;
  e.message = std::move(message);
  return e;
}

Result<std::optional<std::string_view>, CsvError> SampleCsvReader::nextLine() {
  for (;;) {
    if (begin_ < end_) {
      const char* b = buf_.data() + begin_;
      const auto* nl = static_cast<const char*>(std::memchr(b, '\n', end_ - begin_));
      if (nl != nullptr) {
        const auto len = static_cast<std::size_t>(nl - b);
        begin_ += len + 1;
        ++line_no_;
        return std::optional<std::string_view>(std::string_view(b, len));
      }
      if (eof_) {
        const std::string_view rest(b, end_ - begin_);
        begin_ = end_;
        ++line_no_;
        return std::optional<std::string_view>(rest);
      }
    } else if (eof_) {
      return std::optional<std::string_view>();
    }
    // Need more bytes: keep the partial line at the front and fill the rest.
    if (begin_ > 0) {
      std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
      end_ -= begin_;
      begin_ = 0;
    }
    if (end_ == buf_.size()) {
      CsvError e = error(CsvError::Code::line_too_long,
                         "line longer than " + std::to_string(buf_.size()) + " bytes");
      e.line = line_no_ + 1;
      return Unexpected{std::move(e)};
    }
    const std::size_t n = std::fread(buf_.data() + end_, 1, buf_.size() - end_, file_.get());
    end_ += n;
    read_bytes_ += n;
    if (n == 0) {
      if (std::ferror(file_.get()) != 0) {
        CsvError e = error(CsvError::Code::read_failed, std::string("read failed: ") + std::strerror(errno));
        e.line = line_no_ + 1;
        return Unexpected{std::move(e)};
      }
      eof_ = true;
    }
  }
}

Result<SampleCsvReader, CsvError> SampleCsvReader::open(const std::filesystem::path& path,
                                                        const CsvOptions& options) {
  const std::string file = path.string();
  const auto withFile = [&file](CsvError e) {
    e.file = file;
    return e;
  };
  if (auto why = options.scale.validate()) {
    return Unexpected{withFile(makeError(CsvError::Code::bad_options, *why))};
  }
  // With columns given the layout is known before the file is opened.
  std::optional<SampleLineParser> parser;
  if (!options.columns.empty()) {
    auto p = SampleLineParser::fromColumns(options.columns, options.scale, options.partial_axes);
    if (!p.ok()) return Unexpected{withFile(p.error())};
    parser.emplace(std::move(p).value());
  }
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(file.c_str(), "rb"));
  if (!f) {
    return Unexpected{withFile(makeError(CsvError::Code::open_failed,
                                         std::string("cannot open: ") + std::strerror(errno)))};
  }
  std::error_code size_error;
  const std::uintmax_t bytes = std::filesystem::file_size(path, size_error);
  if (parser) {
    SampleCsvReader reader(std::move(f), file, std::move(*parser), options.skip_bad,
                           options.keep_zero_rows);
    reader.file_bytes_ = size_error ? 0 : bytes;
    return reader;
  }

  // The header is the first line that is neither blank nor a comment.
  auto placeholder = SampleLineParser::fromColumns(std::vector<std::string>{"ax", "ay", "az"}, options.scale);
  if (!placeholder.ok()) return Unexpected{withFile(placeholder.error())};
  SampleCsvReader reader(std::move(f), file, std::move(placeholder).value(), options.skip_bad,
                         options.keep_zero_rows);
  reader.file_bytes_ = size_error ? 0 : bytes;
  for (;;) {
    auto line = reader.nextLine();
    if (!line.ok()) return Unexpected{line.error()};
    if (!line.value()) {
      return Unexpected{reader.error(CsvError::Code::no_header,
                                     "no header line (name the columns for a headerless log)")};
    }
    std::string_view text = *line.value();
    if (reader.line_no_ == 1 && text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") {
      text.remove_prefix(3);  // a UTF-8 byte order mark
    }
    const ParsedLine kind = reader.parser_.parse(text);
    if (kind.kind == LineKind::empty) {
      ++reader.drops_.empty;
      continue;
    }
    if (kind.kind == LineKind::comment) continue;
    auto header = SampleLineParser::fromHeader(text, options.scale, options.partial_axes);
    if (!header.ok()) {
      return Unexpected{reader.error(header.error().code, header.error().message)};
    }
    reader.parser_ = std::move(header).value();
    return reader;
  }
}

std::size_t SampleCsvReader::estimatedRemainingLines() const {
  const std::size_t buffered = end_ - begin_;
  if (buffered == 0) return 0;
  const std::size_t newlines = static_cast<std::size_t>(
      std::count(buf_.begin() + static_cast<std::ptrdiff_t>(begin_), buf_.begin() + static_cast<std::ptrdiff_t>(end_), '\n'));
  const std::uintmax_t consumed = read_bytes_ - buffered;
  if (eof_ || file_bytes_ <= consumed) return newlines + 1;
  const auto remaining = static_cast<double>(file_bytes_ - consumed);
  const double per_byte = static_cast<double>(std::max<std::size_t>(newlines, 1)) / static_cast<double>(buffered);
  constexpr double kCap = static_cast<double>(std::size_t{1} << 26U);  // a hint, not a promise
  return static_cast<std::size_t>(std::min(remaining * per_byte + 1.0, kCap));
}

Result<std::optional<Sample>, CsvError> SampleCsvReader::next() {
  for (;;) {
    auto line = nextLine();
    if (!line.ok()) return Unexpected{line.error()};
    if (!line.value()) return std::optional<Sample>();
    ParsedLine p = parser_.parse(*line.value());
    if ((p.kind == LineKind::sample || (p.kind == LineKind::zero && keep_zero_rows_)) &&
        p.sample.has(Channel::time)) {
      if (last_t_line_ != 0 && p.sample.t_ns < last_t_ns_) {
        // A corrupt stamp or a logger restarted in mid-file: what comes after it is not one
        // time line, and a pipeline fed it would stop or stall at the jump.
        p.kind = LineKind::malformed;
        p.reason = "time goes back: t = " + std::to_string(static_cast<double>(p.sample.t_ns) * 1e-9) +
                   " s after t = " + std::to_string(static_cast<double>(last_t_ns_) * 1e-9) + " s on line " +
                   std::to_string(last_t_line_);
      } else {
        last_t_ns_ = p.sample.t_ns;
        last_t_line_ = line_no_;
      }
    }
    switch (p.kind) {
      case LineKind::sample:
        seen_data_ = true;
        return std::optional<Sample>(p.sample);
      case LineKind::comment:
        continue;
      case LineKind::empty:
        ++drops_.empty;
        continue;
      case LineKind::saturated:
        seen_data_ = true;
        ++drops_.saturated;
        continue;
      case LineKind::zero:
        seen_data_ = true;
        if (keep_zero_rows_) return std::optional<Sample>(p.sample);
        ++drops_.zero;
        continue;
      case LineKind::text:
        if (!seen_data_) {
          ++drops_.preamble;
          continue;
        }
        [[fallthrough]];
      case LineKind::malformed:
        seen_data_ = true;
        if (!skip_bad_) return Unexpected{error(CsvError::Code::malformed_line, std::move(p.reason))};
        ++drops_.malformed;
        if (drops_.malformed_lines.size() < DropCounts::kMaxListedLines) {
          drops_.malformed_lines.push_back(line_no_);
        }
        continue;
    }
  }
}

Result<SampleLog, CsvError> readSampleCsv(const std::filesystem::path& path, const CsvOptions& options,
                                          const CsvProgress& progress) {
  auto opened = SampleCsvReader::open(path, options);
  if (!opened.ok()) return Unexpected{opened.error()};
  SampleCsvReader reader = std::move(opened).value();
  SampleLog log;
  log.channels = reader.channels();
  // Reading the first sample fills the buffer, which gives the line-length estimate: one
  // allocation instead of a doubling vector over a large file.
  bool reserved = false;
  for (;;) {
    auto s = reader.next();
    if (!s.ok()) return Unexpected{s.error()};
    if (!s.value()) break;
    if (!reserved) {
      log.samples.reserve(reader.estimatedRemainingLines() + 1);
      reserved = true;
    }
    log.samples.push_back(*s.value());
    if (progress && (log.samples.size() & 4095U) == 0) {
      progress(reader.line(), reader.line() + reader.estimatedRemainingLines());
    }
  }
  log.drops = reader.drops();
  return log;
}

// ---------------------------------------------------------------------------------------------
// Writer

namespace {

void appendInt(std::string& out, std::int64_t v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

void appendDouble(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest form that reads back exactly
  out.append(buf, r.ptr);
}

/// t_ns as seconds with 9 decimals, exactly.
void appendSeconds(std::string& out, std::int64_t t_ns) {
  const bool negative = t_ns < 0;
  // Work in unsigned so that INT64_MIN has a magnitude.
  const std::uint64_t mag = negative ? 0U - static_cast<std::uint64_t>(t_ns) : static_cast<std::uint64_t>(t_ns);
  if (negative) out += '-';
  char buf[24];
  auto r = std::to_chars(buf, buf + sizeof buf, mag / 1000000000U);
  out.append(buf, r.ptr);
  out += '.';
  std::uint64_t frac = mag % 1000000000U;
  char digits[9];
  for (int i = 8; i >= 0; --i) {
    digits[i] = static_cast<char>('0' + frac % 10U);
    frac /= 10U;
  }
  out.append(digits, 9);
}

}  // namespace

SampleCsvWriter::SampleCsvWriter(std::ostream& out, std::uint8_t channels, bool raw)
    : out_(&out), channels_(channels), raw_(raw) {}

Result<SampleCsvWriter, CsvError> SampleCsvWriter::create(std::ostream& out, std::uint8_t channels,
                                                          const ScaleOptions& scale) {
  if (auto why = scale.validate()) return Unexpected{makeError(CsvError::Code::bad_options, *why)};
  SampleCsvWriter w(out, channels, scale.units == Units::raw);
  for (int s = 0; s < 3; ++s) w.conv_[s] = conversionFor(static_cast<Sensor>(s), scale);
  const auto has = [channels](Channel c) { return (channels & static_cast<std::uint8_t>(c)) != 0; };
  std::string header;
  const auto col = [&header](std::string_view n) {
    if (!header.empty()) header += ',';
    header += n;
  };
  if (has(Channel::time)) col("t");
  if (has(Channel::accel)) { col("ax"); col("ay"); col("az"); }
  if (has(Channel::gyro)) { col("gx"); col("gy"); col("gz"); }
  if (has(Channel::mag)) { col("mx"); col("my"); col("mz"); }
  if (has(Channel::temp)) col("temp");
  if (header.empty()) return Unexpected{makeError(CsvError::Code::bad_columns, "no channels to write")};
  header += '\n';
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  if (!out.good()) return Unexpected{makeError(CsvError::Code::write_failed, "cannot write the header")};
  return w;
}

bool SampleCsvWriter::write(const Sample& s) {
  line_.clear();
  const auto has = [this](Channel c) { return (channels_ & static_cast<std::uint8_t>(c)) != 0; };
  bool first = true;
  const auto sep = [this, &first] {
    if (!first) line_ += ',';
    first = false;
  };
  if (has(Channel::time)) {
    sep();
    appendSeconds(line_, s.t_ns);
  }
  for (int si = 0; si < 3; ++si) {
    const auto sensor = static_cast<Sensor>(si);
    if (!has(channelOf(sensor))) continue;
    const detail::Conversion& k = conv_[si];
    for (int a = 0; a < 3; ++a) {
      sep();
      const double v = s.vec(sensor)[a];
      if (raw_) {
        const double count = k.toCounts(v);
        if (std::isfinite(count) && std::fabs(count) < 9.2e18) {
          appendInt(line_, std::llround(count));
        } else {
          appendDouble(line_, count);  // "nan" or "inf": a reader rejects it, as it should
        }
      } else {
        appendDouble(line_, v);
      }
    }
  }
  if (has(Channel::temp)) {
    sep();
    appendDouble(line_, s.temp_c);
  }
  line_ += '\n';
  out_->write(line_.data(), static_cast<std::streamsize>(line_.size()));
  return out_->good();
}

Result<std::size_t, CsvError> writeSampleCsv(std::ostream& out, std::span<const Sample> samples,
                                             std::uint8_t channels, const ScaleOptions& scale) {
  auto w = SampleCsvWriter::create(out, channels, scale);
  if (!w.ok()) return Unexpected{w.error()};
  SampleCsvWriter writer = std::move(w).value();
  std::size_t n = 0;
  for (const Sample& s : samples) {
    if (!writer.write(s)) {
      return Unexpected{makeError(CsvError::Code::write_failed,
                                  "write failed after " + std::to_string(n) + " samples")};
    }
    ++n;
  }
  return n;
}

Result<std::size_t, CsvError> writeSampleCsv(std::ostream& out, std::span<const Sample> samples,
                                             std::uint8_t channels, Units units, ScaleOptions scale) {
  scale.units = units;
  return writeSampleCsv(out, samples, channels, scale);
}

}  // namespace imucal::hw
