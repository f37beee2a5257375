#pragma once
// Locating the real third-party recordings (../shared/data/real), which are not part of the
// repository. Tests call IMUCAL_REQUIRE_REAL_DATA(path) and skip with a message where absent.
#include <cstdlib>
#include <filesystem>
#include <string>

namespace imucal::test {

/// The folder of real recordings: $IMUCAL_REAL_DATA if set, else the one configured by CMake.
inline std::filesystem::path realDataDir() {
  if (const char* env = std::getenv("IMUCAL_REAL_DATA"); env != nullptr && *env != '\0') {
    return env;
  }
  return IMUCAL_REAL_DATA_DIR;
}

inline std::filesystem::path realDataFile(const std::string& relative) {
  return realDataDir() / relative;
}

}  // namespace imucal::test

/// Skips the current test (GTEST_SKIP) unless the real recording exists; binds its path to `var`.
#define IMUCAL_REAL_DATA_OR_SKIP(var, relative)                                              \
  const std::filesystem::path var = ::imucal::test::realDataFile(relative);                 \
  if (!std::filesystem::exists(var)) {                                                      \
    GTEST_SKIP() << "real recording " << var << " not found (../shared/data/real is absent)"; \
  }
