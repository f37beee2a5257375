// `imucal run --state FILE.cbor` (the compact state, issue 21) end to end, and `imucal state show
// | convert`: a run saves compact and resumes from it, a damaged compact file is reported and left
// as it is, and the conversions give back the JSON a JSON run writes.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include <imucal/service/state_file.hpp>
#include <nlohmann/json.hpp>

#include "cli_harness.hpp"

namespace {

namespace fs = std::filesystem;
using imucal::test::Finished;
using imucal::test::readFile;

class CliState : public imucal::test::CliTest {
 protected:
  /// `imucal run --domain 205 args...` (a domain of this test's own) on the loopback configuration.
  Finished runService(const std::vector<std::string>& args) {
    ::setenv("CYCLONEDDS_URI", "file://" IMUCAL_SOURCE_DIR "/config/cyclonedds-loopback.xml", 1);
    std::vector<std::string> all{"run", "--domain", "205"};
    all.insert(all.end(), args.begin(), args.end());
    return run(all);
  }
  static std::string jsonOf(const fs::path& p) {
    auto r = imucal::service::loadStateFile(p.string());
    if (!r.ok()) return "error: " + r.error();
    if (!r.value()) return "none";
    return imucal::service::encodeState(*r.value()).value();
  }
};

TEST_F(CliState, ARunSavesACompactStateThatResumesAndConvertsToTheJsonAndBack) {
  const fs::path st = file("s.cbor");
  Finished r = runService({"--speed", "max", "--duration", "70", "--state", st.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string bytes = readFile(st);
  ASSERT_GT(bytes.size(), 3U);
  EXPECT_EQ(bytes.substr(0, 3), "\xd9\xd9\xf7") << "the self-described CBOR tag";
  const std::string json = jsonOf(st);
  ASSERT_EQ(json.rfind("{", 0), 0U) << json.substr(0, 200);
  EXPECT_LT(bytes.size(), json.size() * 55 / 100);

  // show: a summary; --json: the JSON document, as `state convert` writes it.
  Finished show = run({"state", "show", st.string()});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  EXPECT_NE(show.out.find(st.string() + ": compact (CBOR) state of 1 sensor(s), " + std::to_string(bytes.size()) + " bytes"),
            std::string::npos) << show.out;
  EXPECT_NE(show.out.find("  imu0: 3500 samples | accel accepted"), std::string::npos) << show.out;
  Finished js = run({"state", "show", "--json", st.string()});
  ASSERT_EQ(js.exit_code, 0) << js.err;
  EXPECT_EQ(js.out, json);
  const auto doc = nlohmann::json::parse(js.out);
  EXPECT_EQ(doc["format"], "imucal.state/1");
  EXPECT_EQ(doc["sensors"][0]["samples"], 3500);

  const fs::path as_json = file("s.json");
  Finished c1 = run({"state", "convert", st.string(), as_json.string()});
  ASSERT_EQ(c1.exit_code, 0) << c1.err;
  EXPECT_EQ(readFile(as_json), json);
  const fs::path back = file("back.cbor");
  Finished c2 = run({"state", "convert", as_json.string(), back.string()});
  ASSERT_EQ(c2.exit_code, 0) << c2.err;
  EXPECT_EQ(jsonOf(back), json) << "JSON -> compact -> JSON is the identity, every double to the bit";
  // OUT is not written over without --force; a bad IN writes nothing.
  Finished c3 = run({"state", "convert", st.string(), as_json.string()});
  EXPECT_EQ(c3.exit_code, 2) << c3.err;
  EXPECT_NE(c3.err.find("exists (--force"), std::string::npos) << c3.err;
  EXPECT_EQ(run({"state", "convert", "--force", st.string(), as_json.string()}).exit_code, 0);

  // A second run resumes from the compact state and saves it again.
  Finished r2 = runService({"--speed", "max", "--duration", "10", "--state", st.string()});
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  EXPECT_NE(r2.err.find("resumed from " + st.string() + ": imu0 (3500 samples;"), std::string::npos) << r2.err;
  const auto after = nlohmann::json::parse(jsonOf(st));
  EXPECT_EQ(after["sensors"][0]["samples"], 4000);
}

TEST_F(CliState, ADamagedCompactStateIsReportedNamingTheFileAndLeftAsItIsUntilReset) {
  const fs::path good = file("good.cbor");
  ASSERT_EQ(runService({"--speed", "max", "--duration", "40", "--state", good.string()}).exit_code, 0);
  const std::string bytes = readFile(good);
  // A bit of a double's mantissa (after a 0xfb, the head of an 8-byte float, past the middle).
  const std::size_t dbl = bytes.find('\xfb', bytes.size() / 2);
  ASSERT_NE(dbl, std::string::npos);
  std::string flipped = bytes;
  flipped[dbl + 6] = static_cast<char>(flipped[dbl + 6] ^ 0x01);
  struct Case {
    const char* name;
    std::string content;
    const char* expect;
  };
  const std::vector<Case> cases{{"truncated", bytes.substr(0, bytes.size() * 2 / 3), "truncated"},
                                {"flipped", flipped, "checksum mismatch"},
                                {"magic", bytes.substr(0, 3), "not valid CBOR"}};
  for (const Case& c : cases) {
    const fs::path f = file(std::string(c.name) + ".cbor");
    imucal::test::writeFile(f, c.content);
    Finished r = runService({"--speed", "max", "--duration", "5", "--state", f.string()});
    EXPECT_EQ(r.exit_code, 1) << c.name << ": " << r.err;
    EXPECT_NE(r.err.find(f.string() + ": "), std::string::npos) << c.name << ": the message names the file: " << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.name << ": " << r.err;
    EXPECT_NE(r.err.find("--reset"), std::string::npos) << r.err;
    EXPECT_EQ(readFile(f), c.content) << c.name << ": the file must stay byte for byte";
    Finished s = run({"state", "show", f.string()});
    EXPECT_EQ(s.exit_code, 1) << s.err;
    EXPECT_NE(s.err.find(c.expect), std::string::npos) << s.err;
  }
  Finished r = runService({"--speed", "max", "--duration", "40", "--state", file("truncated.cbor").string(), "--reset"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(jsonOf(file("truncated.cbor")).rfind("{", 0), 0U);
}

}  // namespace
