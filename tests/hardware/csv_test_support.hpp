#pragma once
// Small helpers for the sample CSV tests: synthetic files in a per-test temporary folder.
#include <gtest/gtest.h>

#include <imucal/hardware/sample_file.hpp>

#include <filesystem>
#include <fstream>
#include <string>

namespace imucal::hw::test {

/// Writes `content` byte for byte to a file named after the running test.
inline std::filesystem::path writeTempFile(const std::string& content, const std::string& suffix = ".csv") {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / "imucal_hardware_tests" / info->test_suite_name();
  std::filesystem::create_directories(dir);
  const std::filesystem::path path = dir / (std::string(info->name()) + suffix);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << content;
  return path;
}

inline CsvOptions withColumns(std::initializer_list<const char*> names, Units units = Units::engineering) {
  CsvOptions o;
  for (const char* n : names) o.columns.emplace_back(n);
  o.scale.units = units;
  return o;
}

}  // namespace imucal::hw::test
