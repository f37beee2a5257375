#pragma once
// `--source` specifications: which SampleSource a command reads, and its options.
//
//   serial:/dev/ttyUSB0?baud=115200&columns=ax,ay,az,gx,gy,gz,mx,my,mz&units=raw
//   mpu9250:/dev/i2c-1?addr=0x68&rate=100
//   replay:FILE[?realtime=1&skip_bad=1&columns=...&units=raw]
//   sim[?rate=100&seed=1&realtime=0&duration=60]
//
// Options follow a `?` as key=value pairs joined by `&` (the last `?` of the text starts them,
// so a file name may contain one if it is followed by `?` and options). Unknown keys and bad
// values are errors that name the key (sourceSpecHelp() lists them all).
#include <imucal/estimator/result.hpp>
#include <imucal/hardware/source.hpp>

#include <map>
#include <memory>
#include <string>
#include <string_view>

namespace imucal::service {

struct SourceSpec {
  std::string kind;                           ///< serial, mpu9250, replay, sim
  std::string target;                         ///< device path or file ("" for sim)
  std::map<std::string, std::string> params;  ///< key=value options
};

/// Splits the options after a `?` ("key=value&key=value"; an empty pair is skipped, a key
/// without '=' has the value ""); the error names an empty key or a key given twice.
[[nodiscard]] Result<std::map<std::string, std::string>, std::string> parseSourceOptions(std::string_view options);

/// Splits a specification; an error message for an unknown kind or malformed options.
[[nodiscard]] Result<SourceSpec, std::string> parseSourceSpec(std::string_view text);

/// Why opening failed: a usage error (a bad spec: exit 2) or a job failure (exit 1).
struct OpenSourceError {
  bool usage = false;
  std::string message;
};

/// Opens the source a parsed specification names.
[[nodiscard]] Result<std::unique_ptr<hw::SampleSource>, OpenSourceError> openSource(const SourceSpec& spec);
/// Parses the specification and opens the source it names.
[[nodiscard]] Result<std::unique_ptr<hw::SampleSource>, OpenSourceError> openSource(
    std::string_view text);

/// The help text of the specification syntax (for --help).
[[nodiscard]] std::string sourceSpecHelp();

/// What a source dropped or saw, in one line: "dropped/seen 3 malformed, 1 disconnects", or
/// "dropped nothing".
[[nodiscard]] std::string describeDrops(const hw::SourceStatus& st);

}  // namespace imucal::service
