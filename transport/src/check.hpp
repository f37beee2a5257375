#pragma once
// The one place where Cyclone DDS return codes become errors.
#include <imucal/transport/error.hpp>

#include <dds/dds.h>

#include <string>

namespace imucal::transport::detail {

/// rc when it is not negative (an entity handle, a count, DDS_RETCODE_OK); else throws
/// Error(what, rc) with dds_strretcode's text.
inline dds_return_t check(dds_return_t rc, const char* what) {
  if (rc < 0) throw Error(what, rc);
  return rc;
}

/// The same with the context in two parts ("writing ", a topic name), joined only on failure:
/// no string is built on the per-sample paths.
inline dds_return_t check(dds_return_t rc, const char* what, const char* topic) {
  if (rc < 0) throw Error(std::string(what) + topic, rc);
  return rc;
}

}  // namespace imucal::transport::detail
