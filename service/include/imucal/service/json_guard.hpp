#pragma once
// Reading JSON that comes from outside (the state file, the params and truth files) without ever
// crashing: a file is read only up to a size bound, and the text is scanned before it is parsed
// for what nlohmann's parser turns into an exception or a deep recursion: nesting deeper than a
// bound (100 000 '[' overflowed the stack in the copy and dump of the parsed tree) and numbers
// beyond the range of a double (`1e999`: nlohmann throws out_of_range). parseJson then catches
// every exception the parser can still throw (syntax, ill-formed UTF-8 in a string) and says
// where. The callers read fields with their own checks (type, range, finiteness).
//
// This header needs no JSON library: parseJson is a template over the caller's nlohmann type
// (nlohmann::json, nlohmann::ordered_json), instantiated where that is included.
#include <imucal/estimator/result.hpp>

#include <cstddef>
#include <exception>
#include <optional>
#include <string>
#include <string_view>

namespace imucal::service {

inline constexpr int kMaxJsonDepth = 64;  ///< nested arrays and objects; imucal's files need < 10
inline constexpr std::size_t kMaxStateFileBytes = std::size_t{256} << 20;  ///< 256 MiB (~10 000 sensors)
inline constexpr std::size_t kMaxSmallJsonBytes = std::size_t{4} << 20;    ///< params and truth files: 4 MiB

/// Reads the whole file at path if it has at most max_bytes; else, or when it cannot be read, an
/// error that names the file and, for a large one, both sizes.
[[nodiscard]] Result<std::string, std::string> readBoundedFile(const std::string& path, std::size_t max_bytes);

/// What would make JSON text unsafe to hand to the parser: more than max_bytes, nesting deeper
/// than max_depth, or a number beyond the range of a double. The message names the field's path
/// (`sensors[0].estimator.accel.moments[25]`) and the line and column. Syntax is not checked
/// here (the parser does it); nullopt when none of these is found.
[[nodiscard]] std::optional<std::string> jsonTextProblem(std::string_view text, std::size_t max_bytes,
                                                         int max_depth = kMaxJsonDepth);

/// At most max bytes of s as they may be shown in a message (text.hpp's terminalSafe), then "..."
/// when s is longer.
[[nodiscard]] std::string printableBytes(std::string_view s, std::size_t max = 64);

/// The message of a JSON library exception without its "[json.exception.parse_error.101] " tag,
/// with control and non-ASCII bytes shown as \xNN (it may quote the input).
[[nodiscard]] std::string jsonErrorText(const std::exception& e);

/// Parses text as a Json (a nlohmann type) after jsonTextProblem; never throws. The error starts
/// with `where` (the file).
template <class Json>
[[nodiscard]] Result<Json, std::string> parseJson(std::string_view text, const std::string& where,
                                                  std::size_t max_bytes, int max_depth = kMaxJsonDepth) {
  if (auto why = jsonTextProblem(text, max_bytes, max_depth)) return Unexpected{where + ": " + *why};
  try {
    return Json::parse(text.begin(), text.end());
  } catch (const std::exception& e) {
    return Unexpected{where + ": not valid JSON (truncated or corrupt?): " + jsonErrorText(e)};
  }
}

}  // namespace imucal::service
