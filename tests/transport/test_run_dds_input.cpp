// Cross-process (issue 17): a local DDS writer (raw_writer_helper) feeds `imucal run --source dds
// --state FILE` what a broken or hostile publisher on imucal/raw can send, the run is stopped
// with SIGTERM and started again on the same state, which must resume. Without the service's
// gate, a value of 1e80 made the saved state unloadable ("cannot resume: ... moments[25]: null")
// and a non-UTF-8 sensor_id aborted the run at its save (an uncaught JSON type error); an empty
// one was saved and refused at the next start; channels missing from the first sample were never
// estimated. Domains 173 to 175, and 196.
#include <gtest/gtest.h>

#include <csignal>
#include <string>
#include <vector>

#include "cli_harness.hpp"

namespace {

using imucal::test::Child;
using imucal::test::Finished;
using imucal::test::kImucal;
using imucal::test::readFile;
const std::string kWriter = IMUCAL_TEST_BINARY_DIR "/raw_writer_helper";

class RunDdsInput : public imucal::test::CliTest {
 protected:
  /// Runs the case on the domain: the run, the writer, SIGTERM, then the restart; returns the
  /// first run's and the restart's ends.
  std::pair<Finished, Finished> feed(const std::string& which, const std::string& domain,
                                     const std::vector<std::string>& more = {}) {
    const std::string state = file("state.json").string();
    std::vector<std::string> argv{kImucal, "run", "--source", "dds", "--state", state, "--domain", domain, "--reliable-corrected"};
    argv.insert(argv.end(), more.begin(), more.end());
    Child run = imucal::test::spawnChild(argv, {"/dev/null", "/dev/null", file("run.err")});
    Child writer = imucal::test::spawnChild({kWriter, domain, which}, {"/dev/null", file("w.out"), file("w.err")});
    const Finished w = imucal::test::waitChild(writer);
    EXPECT_EQ(w.exit_code, 0) << w.err << "\nrun: " << readFile(file("run.err"));
    imucal::test::signalChild(run.pid, SIGTERM);
    Finished first = imucal::test::waitChild(run);
    Child again = imucal::test::spawnChild(
        {kImucal, "run", "--source", "dds", "--state", state, "--domain", domain, "--duration", "0.5"},
        {"/dev/null", "/dev/null", file("again.err")});
    return {first, imucal::test::waitChild(again)};
  }
};

TEST_F(RunDdsInput, AHugeValueIsLeftOutAndTheStateResumes) {
  const auto [first, again] = feed("huge", "173");
  EXPECT_EQ(first.signal, 0) << first.err;
  EXPECT_EQ(first.exit_code, 0) << first.err;
  EXPECT_NE(first.err.find("imu0: 1500 samples"), std::string::npos) << first.err;
  EXPECT_NE(first.err.find("| 1 with values out of range left out"), std::string::npos) << first.err;
  EXPECT_NE(first.err.find("(stopped by a signal)"), std::string::npos) << first.err;
  EXPECT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("resumed from " + file("state.json").string() + ": imu0 (1500 samples"), std::string::npos)
      << again.err;
}

TEST_F(RunDdsInput, BadSensorIdsAreDroppedToldOnceEscapedAndTheStateResumes) {
  const auto [first, again] = feed("ids", "174");
  EXPECT_EQ(first.signal, 0) << first.err;
  EXPECT_EQ(first.exit_code, 0) << first.err;
  const std::string& e = first.err;
  // Each bad id told once (not once per sample), escaped: no control byte reaches the terminal.
  const auto count = [&e](const std::string& what) {
    std::size_t n = 0;
    for (auto p = e.find(what); p != std::string::npos; p = e.find(what, p + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count("sensor id 'ba\\xff' is not valid UTF-8"), 1U) << e;
  EXPECT_EQ(count("sensor id is empty"), 1U) << e;
  EXPECT_EQ(count("sensor id 'a\\x1b[2J' has a control character"), 1U) << e;
  EXPECT_EQ(e.find('\x1b'), std::string::npos) << e;
  EXPECT_NE(e.find("30 with a bad sensor id dropped"), std::string::npos) << e;
  EXPECT_NE(e.find("imucal/raw (1 sensors)"), std::string::npos) << e;
  EXPECT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("resumed from " + file("state.json").string() + ": imu0 (1500 samples"), std::string::npos)
      << again.err;
}

TEST_F(RunDdsInput, APeerInventingSensorIdsIsCutOffAtTheReadersBoundAndTheKnownSensorGoesOn) {
  // --max-sensors 2: the raw reader holds at most 8 keys, imu0 and the first 7 invented ids; the
  // other 1993 invented ids' samples are dropped by the reader, and imu0 loses nothing.
  const auto [first, again] = feed("flood", "196", {"--max-sensors", "2"});
  EXPECT_EQ(first.signal, 0) << first.err;
  EXPECT_EQ(first.exit_code, 0) << first.err;
  const std::string& e = first.err;
  EXPECT_NE(e.find("imu0: 1500 samples"), std::string::npos) << e;
  EXPECT_NE(e.find("1993 DDS samples of new keys dropped while 8 sensor ids or batch groups were held"),
            std::string::npos) << e;
  // Of the 7 invented ids that passed, the service itself took one (2 sensors) and refused 6.
  EXPECT_NE(e.find("imucal/raw (2 sensors)"), std::string::npos) << e;
  EXPECT_NE(e.find("6 of new ids beyond --max-sensors 2 refused"), std::string::npos) << e;
  EXPECT_EQ(again.exit_code, 0) << again.err;
}

TEST_F(RunDdsInput, ChannelsThatAppearLaterAreEstimatedAndSaved) {
  // The first 300 samples lack the gyro and the magnetometer: both still get their estimators
  // when they appear (before, the first sample fixed the channels: no mag and no gyro, ever),
  // and the state saved with them resumes.
  const auto [first, again] = feed("late", "175");
  EXPECT_EQ(first.exit_code, 0) << first.err;
  EXPECT_NE(first.err.find("imu0: 1500 samples"), std::string::npos) << first.err;
  EXPECT_NE(first.err.find("| mag "), std::string::npos) << first.err;
  EXPECT_NE(first.err.find("| gyro "), std::string::npos) << first.err;
  EXPECT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("resumed from " + file("state.json").string() + ": imu0 (1500 samples"), std::string::npos)
      << again.err;
  EXPECT_NE(again.err.find("| mag "), std::string::npos) << again.err;
}

TEST_F(RunDdsInput, ABadSensorIdOptionIsRefusedAtStart) {
  for (const std::string& id : {std::string("ba\xff"), std::string("a\x1b[2J")}) {
    Child c = start({"run", "--speed", "max", "--duration", "1", "--sensor-id", id});
    const Finished f = imucal::test::waitChild(c);
    EXPECT_EQ(f.exit_code, 2) << f.err;
    EXPECT_NE(f.err.find("1..63 bytes of UTF-8 without control characters"), std::string::npos) << f.err;
    EXPECT_EQ(f.err.find('\x1b'), std::string::npos) << f.err;
    EXPECT_EQ(f.err.find("samples from"), std::string::npos) << f.err;  // it never ran
  }
}

}  // namespace
