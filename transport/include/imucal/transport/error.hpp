#pragma once
/// The one error type of imucal::transport: every negative Cyclone DDS return code becomes an
/// Error carrying the code and dds_strretcode's text, thrown by the layer (never exit()).
#include <stdexcept>
#include <string>

namespace imucal::transport {

class Error : public std::runtime_error {
 public:
  /// what() = "<context>: <dds_strretcode(code)> (<code>)", or just context when code is 0.
  Error(const std::string& context, int code);
  /// The Cyclone DDS return code (DDS_RETCODE_*; negative), or 0 for an error of this layer.
  [[nodiscard]] int code() const noexcept { return code_; }

 private:
  int code_ = 0;
};

}  // namespace imucal::transport
