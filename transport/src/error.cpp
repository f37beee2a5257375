#include <imucal/transport/error.hpp>

#include <dds/dds.h>

namespace imucal::transport {

namespace {
std::string describe(const std::string& context, int code) {
  if (code == 0) return context;
  return context + ": " + dds_strretcode(code) + " (" + std::to_string(code) + ")";
}
}  // namespace

Error::Error(const std::string& context, int code)
    : std::runtime_error(describe(context, code)), code_(code) {}

}  // namespace imucal::transport
