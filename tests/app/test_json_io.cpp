// The truth reader of app/offline/json_io (`imucal calibrate --truth`), in process: whatever the
// bytes, an error naming the file and the field, never an exception or a crash.
#include <gtest/gtest.h>

#include "json_io.hpp"

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace imucal::app {
namespace {

namespace fs = std::filesystem;

const std::string kGood =
    R"({"format": "imucal.truth/1", "seed": 1,
        "accel": {"D": [[1.02, 0.01, 0], [0, 0.98, 0], [0, 0, 1]], "b": [0.01, -0.02, 0.03],
                  "v_world": [0, 0, 1], "noise_sigma": 0.005},
        "mag": {"D": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "b": [10, 20, 30], "v_world": [20, 0, 40]}})";

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

void expectRefused(const std::string& text, const std::string& expect) {
  auto r = parseTruth(text, "t.json");
  ASSERT_FALSE(r.ok()) << expect;
  EXPECT_NE(r.error().find(expect), std::string::npos) << r.error();
}

TEST(TruthFile, AValidFileIsRead) {
  auto r = parseTruth(kGood, "t.json");
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_TRUE(r.value().accel && r.value().mag);
  EXPECT_EQ(r.value().accel->D(0, 0), 1.02);
  EXPECT_EQ(r.value().accel->b(2), 0.03);
  EXPECT_EQ(r.value().accel->noise_sigma, 0.005);
  EXPECT_EQ(r.value().mag->v_world(2), 40.0);
}

TEST(TruthFile, HostileDocumentsAreRefusedNamingTheFileAndTheField) {
  // A number beyond double range (before: "not valid JSON", no field).
  expectRefused(replaced(kGood, "1.02", "1e999"), "t.json: accel.D[0][0]: 1e999 is beyond the range of a double (line 2, column 26)");
  // 100 000 levels of nesting (before: accepted without a word).
  expectRefused("{\"format\":\"imucal.truth/1\",\"x\":" + std::string(100000, '[') + std::string(100000, ']') + "}",
                "]: nested deeper than 64 levels (line 1, column ");
  // Wrong types (a format that is a number aborted the process: type_error.302).
  expectRefused(replaced(kGood, "\"imucal.truth/1\"", "5"), "t.json: not an imucal.truth/1 file");
  expectRefused("[1, 2]", "t.json: not an imucal.truth/1 file");
  expectRefused(replaced(kGood, "\"b\": [0.01, -0.02, 0.03]", "\"b\": {\"x\": 1}"),
                "t.json: accel.b: expected an array of 3 numbers");
  expectRefused(replaced(kGood, "[0, 0.98, 0]", "[0, \"0.98\", 0]"), "t.json: accel.D row 1: element 1 is not a finite number");
  expectRefused(replaced(kGood, "\"noise_sigma\": 0.005", "\"noise_sigma\": \"small\""),
                "t.json: accel.noise_sigma: not a number >= 0");
  expectRefused(replaced(kGood, "\"noise_sigma\": 0.005", "\"noise_sigma\": -1"), "t.json: accel.noise_sigma: not a number >= 0");
  expectRefused(replaced(kGood, "\"mag\": {", "\"mag\": 7, \"m\": {"), "t.json: mag: expected an object");
  expectRefused(replaced(kGood, "\"v_world\": [20, 0, 40]", "\"w\": 1"), "t.json: mag: missing \"v_world\"");
  // Truncated anywhere.
  for (std::size_t cut : {std::size_t{0}, std::size_t{1}, kGood.size() / 2, kGood.size() - 1}) {
    expectRefused(kGood.substr(0, cut), "t.json: not valid JSON (truncated or corrupt?)");
  }
  // Ill-formed UTF-8 in a string: refused, the byte shown escaped.
  auto r = parseTruth(replaced(kGood, "\"seed\"", "\"se\xff\""), "t.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("ill-formed UTF-8"), std::string::npos) << r.error();
  EXPECT_EQ(r.error().find('\xff'), std::string::npos) << r.error();
}

TEST(TruthFile, AFileLargerThanTheBoundOrMissingIsRefusedNamingIt) {
  const fs::path dir = fs::temp_directory_path() / ("imucal_json_io_tests." + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path big = dir / "big.json";
  { std::ofstream(big.string()) << kGood; }
  fs::resize_file(big, std::uintmax_t{5} << 20);  // sparse: no disk space used
  auto r = readTruth(big);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), big.string() + ": 5.0 MiB is more than the 4.0 MiB such a file may have (not one of imucal's files?) (the truth file)");
  r = readTruth(dir / "none.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find((dir / "none.json").string() + ": cannot open: No such file or directory"), std::string::npos)
      << r.error();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace imucal::app
