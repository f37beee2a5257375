// End-to-end specifications of `imucal run` (issue 4, persistence): the built executable as a
// child process on the simulator at --speed max; its state file (valid after every run, never
// touched when corrupt, overwritten only with --reset), kill -9 and restart, SIGTERM.
#include <gtest/gtest.h>

#include <chrono>
#include <cerrno>
#include <csignal>
#include <cctype>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <imucal/service/state_file.hpp>

#include <sys/resource.h>
#include "cli_harness.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using imucal::test::Child;
using imucal::test::Finished;
using imucal::test::readFile;
using imucal::test::signalChild;
using imucal::test::waitChild;
using imucal::test::writeFile;

class Run : public imucal::test::CliTest {
 protected:
  Run() { capture_stdout_ = false; }

  /// Starts `imucal run --domain 150 args...`.
  Child start(const std::vector<std::string>& args) {
    // The service always publishes over DDS: on the repository's loopback configuration, in a
    // domain of this test program's own (130..159 are the service tests').
    ::setenv("CYCLONEDDS_URI", "file://" IMUCAL_SOURCE_DIR "/config/cyclonedds-loopback.xml", 1);
    std::vector<std::string> run_args{"run", "--domain", "150"};
    run_args.insert(run_args.end(), args.begin(), args.end());
    return CliTest::start(run_args);
  }
  Finished run(const std::vector<std::string>& args) {
    Child c = start(args);
    return waitChild(c);
  }
  static imucal::service::ServiceState load(const fs::path& p) {
    auto r = imucal::service::loadStateFile(p);
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
    EXPECT_TRUE(r.ok() && r.value().has_value()) << p << " missing";
    return r.ok() && r.value() ? *r.value() : imucal::service::ServiceState{};
  }
};

TEST_F(Run, SimulatorAtFullSpeedSavesAStateWithEveryKindAccepted) {
  const fs::path st = file("state.json");
  Finished r = run({"--source", "sim?seed=3", "--speed", "max", "--duration", "150", "--state", st});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("imu0: 7500 samples"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("accel calibrated"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("\x1b["), std::string::npos) << "no live line when stderr is not a terminal";
  const auto s = load(st);
  ASSERT_EQ(s.sensors.size(), 1U);
  EXPECT_EQ(s.sensors[0].id, "imu0");
  EXPECT_EQ(s.sensors[0].samples, 7500);
  for (imucal::Sensor k : imucal::kSensors) EXPECT_TRUE(s.sensors[0].accepted[index(k)].valid) << name(k);
  for (const auto& e : fs::directory_iterator(st.parent_path())) {
    EXPECT_EQ(e.path().filename().string().find("state.json.tmp"), std::string::npos) << e.path();
  }

  // A restart resumes: it says so with the saved versions and carries on counting samples.
  Finished r2 = run({"--source", "sim?seed=3", "--speed", "max", "--duration", "10", "--state", st});
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  const auto& a = s.sensors[0].accepted;
  const std::string resumed = "resumed from " + st.string() + ": imu0 (7500 samples; accel v" +
                              std::to_string(a[0].version) + ", gyro v" + std::to_string(a[1].version) +
                              ", mag v" + std::to_string(a[2].version) + ")";
  EXPECT_NE(r2.err.find(resumed), std::string::npos) << r2.err;
  EXPECT_EQ(load(st).sensors[0].samples, 8000);
}

TEST_F(Run, ACorruptStateFileIsReportedAndLeftUntouchedUntilReset) {
  const fs::path good = file("good.json");
  ASSERT_EQ(run({"--speed", "max", "--duration", "70", "--state", good}).exit_code, 0);
  const std::string text = readFile(good);
  ASSERT_FALSE(text.empty());

  struct Case {
    const char* name;
    std::string content;
    const char* expect;
  };
  std::string nan_text = text;
  const std::size_t p = nan_text.find("\"weight_sum\":");
  ASSERT_NE(p, std::string::npos);
  nan_text.replace(p, 13, "\"weight_sum\":NaN,\"x\":");
  std::string version = text;
  version.replace(version.find("imucal.state/1"), 14, "imucal.state/2");
  std::string digit = text;
  const std::size_t q = digit.find("\"samples\":") + 10;
  digit[q] = digit[q] == '7' ? '6' : '7';
  const std::vector<Case> cases{{"truncated", text.substr(0, text.size() * 2 / 3), "not valid JSON"},
                                {"nan", nan_text, "not valid JSON"},
                                {"version", version, "incompatible version"},
                                {"digit", digit, "checksum mismatch"},
                                {"empty", "", "not valid JSON"},
                                {"params", "{\"format\":\"imucal.params/1\",\"accel\":{}}", "(not a state file)"}};
  for (const Case& c : cases) {
    const fs::path f = file(std::string(c.name) + ".json");
    imucal::test::writeFile(f, c.content);
    Finished r = run({"--speed", "max", "--duration", "5", "--state", f});
    EXPECT_EQ(r.exit_code, 1) << c.name << ": " << r.err;
    EXPECT_NE(r.err.find(f.string()), std::string::npos) << c.name << ": the message names the file: " << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.name << ": " << r.err;
    EXPECT_NE(r.err.find("--reset"), std::string::npos) << r.err;
    EXPECT_EQ(readFile(f), c.content) << c.name << ": the file must stay byte for byte";
    EXPECT_FALSE(fs::exists(f.string() + ".tmp")) << c.name;
  }
  // --reset starts from scratch and replaces the bad file with a valid one.
  const fs::path f = file("truncated.json");
  Finished r = run({"--speed", "max", "--duration", "70", "--state", f, "--reset"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("resumed"), std::string::npos);
  const auto s = load(f);
  ASSERT_EQ(s.sensors.size(), 1U);
  EXPECT_EQ(s.sensors[0].samples, 3500);
}

TEST_F(Run, KillNineNeverLeavesACorruptStateAndARestartResumesItsAcceptedCalibration) {
  const fs::path st = file("state.json");
  // An endless simulated stream at full speed saving at every accepted change and every 0.1 s.
  Child c = start({"--speed", "max", "--state", st, "--save-interval", "0", "--checkpoint", "0.1"});
  ASSERT_GT(c.pid, 0);  // never kill(-1): that signals every process of the user
  // Read the file while it is being replaced over and over: every read is a complete document.
  int valid_reads = 0;
  for (int i = 0; i < 40; ++i) {
    std::this_thread::sleep_for(50ms);
    if (!fs::exists(st)) continue;
    auto r = imucal::service::loadStateFile(st);
    ASSERT_TRUE(r.ok()) << "read " << i << ": " << r.error();
    ++valid_reads;
  }
  ASSERT_EQ(signalChild(c.pid, SIGKILL), 0);
  const Finished k = waitChild(c);
  ASSERT_EQ(k.signal, SIGKILL) << k.err;
  EXPECT_GT(valid_reads, 10);
  const auto before = load(st);
  ASSERT_EQ(before.sensors.size(), 1U);
  const auto& a = before.sensors[0].accepted;
  ASSERT_TRUE(a[0].valid) << "the accelerometer was accepted within 2 s of a full-speed simulation";

  Finished r = run({"--speed", "max", "--duration", "5", "--state", st});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string resumed = "(" + std::to_string(before.sensors[0].samples) + " samples; accel v" +
                              std::to_string(a[0].version) + ", gyro v" + std::to_string(a[1].version) +
                              ", mag v" + std::to_string(a[2].version) + ")";
  EXPECT_NE(r.err.find(resumed), std::string::npos) << r.err;
  const auto after = load(st);
  EXPECT_EQ(after.sensors[0].samples, before.sensors[0].samples + 250);
  for (std::size_t k2 = 0; k2 < 3; ++k2) {
    EXPECT_GE(after.sensors[0].accepted[k2].version, a[k2].version);
    if (after.sensors[0].accepted[k2].version == a[k2].version) {
      EXPECT_EQ(after.sensors[0].accepted[k2].est.cal.b, a[k2].est.cal.b) << "kept as it was";
    }
  }
}

TEST_F(Run, SigtermStopsCleanlyAndSavesTheState) {
  const fs::path st = file("state.json");
  Child c = start({"--speed", "1", "--state", st});  // real time, endless
  ASSERT_GT(c.pid, 0);  // never kill(-1): that signals every process of the user
  std::this_thread::sleep_for(1500ms);
  ASSERT_EQ(signalChild(c.pid, SIGTERM), 0);
  const Finished f = waitChild(c);
  EXPECT_EQ(f.exit_code, 0) << f.err;
  EXPECT_NE(f.err.find("stopped by a signal"), std::string::npos) << f.err;
  const auto s = load(st);
  ASSERT_EQ(s.sensors.size(), 1U);
  EXPECT_GT(s.sensors[0].samples, 10);
}

// Issue 17: a SIGTERM in the first ~100 ms (before the run's own handler) killed the process
// with rc 143 and no message. At every delay of a fixed list, from 0 to 200 ms, the run must end
// by itself: exit 143 with the start-up message and the state file byte for byte as it was, or
// exit 0 as a stop of the running loop, which saves a state that loads. The one exception is a
// signal that finds no handler installed at all (SigCgt, read just before the kill): the process
// is still in the dynamic loader, before any of its code ran (a few ms; the handler is installed
// at pre-init). Before the fix the first handler came with the loop, so no run ever exited 143.
TEST_F(Run, SigtermDuringStartUpExitsWithItsCodeAndMessageAndLeavesTheStateAsItWas) {
  const fs::path st = file("state.json");
  ASSERT_EQ(run({"--speed", "max", "--duration", "5", "--state", st}).exit_code, 0);
  const std::string saved = readFile(st);
  int during_startup = 0;
  for (const int delay_ms : {0, 1, 2, 5, 10, 20, 35, 50, 75, 100, 150, 200}) {
    ASSERT_EQ(readFile(st), saved);
    Child c = start({"--source", "sim", "--speed", "1", "--state", st});
    ASSERT_GT(c.pid, 0);  // never kill(-1): that signals every process of the user
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    const bool handled = imucal::test::catchesSignal(c.pid, SIGTERM);
    ASSERT_EQ(signalChild(c.pid, SIGTERM), 0);
    const Finished f = waitChild(c);
    if (f.signal == SIGTERM && !handled) {
      EXPECT_EQ(readFile(st), saved) << delay_ms << " ms";  // ended in the loader
      continue;
    }
    EXPECT_EQ(f.signal, 0) << "killed by signal " << f.signal << " at " << delay_ms << " ms: " << f.err;
    if (f.exit_code == 143) {
      ++during_startup;
      EXPECT_NE(f.err.find("imucal run: stopped by SIGTERM during start-up; state untouched"), std::string::npos)
          << delay_ms << " ms: " << f.err;
      EXPECT_EQ(readFile(st), saved) << delay_ms << " ms";
    } else {
      EXPECT_EQ(f.exit_code, 0) << delay_ms << " ms: " << f.err;
      EXPECT_NE(f.err.find("(stopped by a signal)"), std::string::npos) << delay_ms << " ms: " << f.err;
      const auto s = load(st);
      EXPECT_EQ(s.sensors.size(), 1U) << delay_ms << " ms";
      writeFile(st, saved);  // the next delay starts from the same file
    }
  }
  EXPECT_GT(during_startup, 0) << "no delay hit the start-up: the list does not test it";
}

// Issue 17: a replay whose rows are all malformed exited 0 with "0 samples"; it fails like an
// empty file (exit 1, the reason named), and a NaN row is refused at its line.
TEST_F(Run, AReplayWithNoUsableSampleFailsLikeAnEmptyFile) {
  writeFile(file("empty.csv"), "");
  writeFile(file("malformed.csv"), "t,ax,ay,az\nx,y,z,w\na,b,c,d\n");
  writeFile(file("nan.csv"), "t,ax,ay,az\n0,nan,nan,nan\n0.01,nan,nan,nan\n");
  for (const char* name : {"empty.csv", "malformed.csv", "nan.csv"}) {
    const Finished r = run({"--source", "replay:" + file(name).string(), "--speed", "max"});
    EXPECT_EQ(r.exit_code, 1) << name << ": " << r.err;
  }
  const Finished r = run({"--source", "replay:" + file("malformed.csv").string(), "--speed", "max"});
  EXPECT_NE(r.err.find("no usable sample"), std::string::npos) << r.err;
}

TEST_F(Run, ASecondRunOnTheSameStateFileIsRefusedNamingTheHoldersPid) {
  // Two services on one file used to race: one exited with `rename failed`, and the survivor's
  // file silently lacked the other's sensors.
  const fs::path st = file("state.json");
  Child first = start({"--speed", "1", "--state", st});  // real time, endless
  ASSERT_GT(first.pid, 0);  // never kill(-1): that signals every process of the user
  const std::string pid_line = std::to_string(first.pid) + "\n";
  for (int i = 0; i < 200 && readFile(st.string() + ".lock") != pid_line; ++i) std::this_thread::sleep_for(50ms);
  ASSERT_EQ(readFile(st.string() + ".lock"), pid_line) << "the lock file holds the holder's pid";
  const Finished second = run({"--speed", "max", "--duration", "5", "--state", st});
  EXPECT_EQ(second.exit_code, 1) << second.err;
  EXPECT_NE(second.err.find("imucal run: --state " + st.string() + ": in use by another imucal run (pid " +
                            std::to_string(first.pid) + ", which holds " + st.string() + ".lock)"),
            std::string::npos) << second.err;
  // A second of the simulator at 50 Hz: the holder's sensor has the 10 samples that get an
  // uncalibrated sensor into the state file (ServiceOptions::save_min_samples).
  std::this_thread::sleep_for(1s);
  ASSERT_EQ(signalChild(first.pid, SIGTERM), 0);
  const Finished f = waitChild(first);
  EXPECT_EQ(f.exit_code, 0) << f.err;
  EXPECT_EQ(load(st).sensors.size(), 1U);
  // Once the holder has gone, the file is free again (the lock goes with the process).
  const Finished third = run({"--speed", "max", "--duration", "5", "--state", st});
  EXPECT_EQ(third.exit_code, 0) << third.err;
}

// Issue 17 (the disk-full result kept): saves that cannot be written (here a file-size limit,
// RLIMIT_FSIZE with SIGXFSZ ignored, so write() fails with EFBIG as it fails with ENOSPC on a
// full disk) are reported, the run serves every sample meanwhile, a failed final save is exit 1,
// and the state saved before is left byte for byte, with no temporary file behind.
TEST_F(Run, SavesThatCannotBeWrittenAreReportedTheRunServesOnAndTheOldStateStays) {
  const fs::path st = file("state.json");
  ASSERT_EQ(run({"--speed", "max", "--duration", "5", "--state", st}).exit_code, 0);
  const std::string saved = readFile(st);
  ASSERT_GT(saved.size(), 8U * 1024U);
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
  rlimit small = old;
  small.rlim_cur = 4 * 1024;  // [bytes]: below any state, above the lock file and stderr
  struct sigaction ignore {};
  struct sigaction old_xfsz {};
  ignore.sa_handler = SIG_IGN;
  ASSERT_EQ(::sigaction(SIGXFSZ, &ignore, &old_xfsz), 0);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  Child c = start({"--speed", "max", "--duration", "60", "--state", st});  // inherits both
  ::setrlimit(RLIMIT_FSIZE, &old);
  ::sigaction(SIGXFSZ, &old_xfsz, nullptr);
  const Finished f = waitChild(c);
  EXPECT_EQ(f.exit_code, 1) << f.err;
  EXPECT_NE(f.err.find("imucal run: " + st.string() + ": not saved (the file is left as it was): write of " +
                       st.string() + ".tmp."),
            std::string::npos) << f.err;
  EXPECT_NE(f.err.find(std::string(" failed: ") + std::strerror(EFBIG)), std::string::npos) << f.err;
  EXPECT_NE(f.err.find("still serving, next try in 1 s"), std::string::npos) << f.err;
  EXPECT_NE(f.err.find("imu0: 3250 samples"), std::string::npos) << f.err;  // 5 s resumed + 60 s at 50 Hz
  EXPECT_EQ(readFile(st), saved);
  for (const auto& e : fs::directory_iterator(st.parent_path())) {
    EXPECT_EQ(e.path().filename().string().rfind("state.json.tmp", 0), std::string::npos) << e.path();
  }
}

TEST_F(Run, AJumpInTheStampsIsReportedAndATimeGoingBackStopsTheReplayAtItsLine) {
  const std::string csv = file("smooth.csv").string();
  ASSERT_EQ(CliTest::run({"simulate", "--path", "smooth", "--samples", "600", "--out", csv}).exit_code, 0);
  std::vector<std::string> lines;
  {
    std::istringstream in(readFile(csv));
    for (std::string l; std::getline(in, l);) lines.push_back(l);
  }
  std::size_t data = 0;  // the 21st data line gets a corrupt stamp of 1e8 s
  std::size_t k = 0;
  for (; k < lines.size(); ++k) {
    if (!lines[k].empty() && std::isdigit(static_cast<unsigned char>(lines[k][0])) != 0 && ++data == 21) break;
  }
  ASSERT_LT(k, lines.size());
  lines[k] = "1e8" + lines[k].substr(lines[k].find(','));
  std::string text;
  for (const std::string& l : lines) text += l + "\n";
  imucal::test::writeFile(file("spike.csv"), text);
  // --duration 5 ends at the jump: said, not silent.
  const Finished r = run({"--source", "replay:" + file("spike.csv").string(), "--speed", "max", "--duration", "5"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("20 samples from"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("the stamps jump 1e+08 s"), std::string::npos) << r.err;
  // Without it, the next line goes back: an error naming both lines.
  const Finished all = run({"--source", "replay:" + file("spike.csv").string(), "--speed", "max"});
  EXPECT_EQ(all.exit_code, 1) << all.err;
  EXPECT_NE(all.err.find("spike.csv:" + std::to_string(k + 2) + ": time goes back"), std::string::npos) << all.err;
  EXPECT_NE(all.err.find("on line " + std::to_string(k + 1)), std::string::npos) << all.err;
  // Paced in real time, the run waits for the corrupt stamp: said at once, not a silent hang.
  Child paced = start({"--source", "replay:" + file("spike.csv").string(), "--speed", "1"});
  ASSERT_GT(paced.pid, 0);
  // The first 20 samples span 0.4 s of their stamps; then the notice (polled, not timed).
  for (const auto give_up = std::chrono::steady_clock::now() + 30s;
       std::chrono::steady_clock::now() < give_up && readFile(paced.err).find("waiting") == std::string::npos;) {
    std::this_thread::sleep_for(50ms);
  }
  signalChild(paced.pid, SIGINT);
  const Finished waited = waitChild(paced);
  EXPECT_EQ(waited.exit_code, 0) << waited.err;
  EXPECT_NE(waited.err.find("waiting 99999999."), std::string::npos) << waited.err;
  EXPECT_NE(waited.err.find("--speed max does not wait"), std::string::npos) << waited.err;
  // With skip_bad the lines below the corrupt stamp are skipped, and the summary counts them.
  const Finished skip = run({"--source", "replay:" + file("spike.csv").string() + "?skip_bad=1", "--speed", "max"});
  EXPECT_EQ(skip.exit_code, 0) << skip.err;
  EXPECT_NE(skip.err.find("21 samples from"), std::string::npos) << skip.err;
  EXPECT_NE(skip.err.find("dropped/seen 579 malformed"), std::string::npos) << skip.err;
}

TEST_F(Run, BadArgumentsAreUsageErrors) {
  EXPECT_EQ(run({"--speed", "fast"}).exit_code, 2);
  EXPECT_EQ(run({"--speed", "0"}).exit_code, 2);
  const Finished bad_source = run({"--source", "nonsense:x"});
  EXPECT_EQ(bad_source.exit_code, 2);
  EXPECT_NE(bad_source.err.find("run also takes dds"), std::string::npos) << bad_source.err;
  // Above Cyclone's default port mapping: refused before any DDS entity is made, like echo's.
  Child c = CliTest::start({"run", "--domain", "231"});
  const Finished bad_domain = waitChild(c);
  EXPECT_EQ(bad_domain.exit_code, 2) << bad_domain.err;
  EXPECT_NE(bad_domain.err.find("--domain"), std::string::npos) << bad_domain.err;
  // A --state that cannot be written stops the command before it runs, not at its first save.
  const Finished no_dir = run({"--speed", "max", "--duration", "1", "--state", file("no/such/dir/state.json").string()});
  EXPECT_EQ(no_dir.exit_code, 1) << no_dir.err;
  EXPECT_NE(no_dir.err.find("cannot save the state"), std::string::npos) << no_dir.err;
  EXPECT_EQ(no_dir.err.find("samples from"), std::string::npos) << no_dir.err;  // it never ran
  Finished r = run({"--source", "replay:" + file("missing.csv").string()});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  // --state naming the replayed recording: refused, even with --reset (which overwrote it).
  ASSERT_EQ(CliTest::run({"simulate", "--out", file("rec.csv").string()}).exit_code, 0);
  const std::string rec = readFile(file("rec.csv"));
  for (const std::vector<std::string>& extra : {std::vector<std::string>{}, std::vector<std::string>{"--reset"}}) {
    std::vector<std::string> args{"--source", "replay:" + file("rec.csv").string(), "--speed", "max", "--state",
                                  file("rec.csv").string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const Finished same = run(args);
    EXPECT_EQ(same.exit_code, 2) << same.err;
    EXPECT_NE(same.err.find("same file as the replay file"), std::string::npos) << same.err;
    EXPECT_EQ(readFile(file("rec.csv")), rec);
  }
  // A recording given as --state of another run is named as not a state file.
  const Finished csv_state = run({"--speed", "max", "--duration", "1", "--state", file("rec.csv").string()});
  EXPECT_EQ(csv_state.exit_code, 1) << csv_state.err;
  EXPECT_NE(csv_state.err.find("not an imucal state file (not JSON"), std::string::npos) << csv_state.err;
  EXPECT_EQ(readFile(file("rec.csv")), rec);
  // A sensor_id no DDS writer takes (1..63 bytes) is refused before the run, not once per sample.
  for (const std::string& id : {std::string(), std::string(64, 'x')}) {
    const Finished bad_id = run({"--speed", "max", "--duration", "1", "--sensor-id", id});
    EXPECT_EQ(bad_id.exit_code, 2) << bad_id.err;
    EXPECT_NE(bad_id.err.find("1..63"), std::string::npos) << bad_id.err;
    EXPECT_EQ(bad_id.err.find("samples from"), std::string::npos) << bad_id.err;  // it never ran
    Child e = CliTest::start({"echo", "params", "--sensor-id", id, "--timeout", "5"});
    const Finished bad_echo = waitChild(e);
    EXPECT_EQ(bad_echo.exit_code, 2) << bad_echo.err;
    EXPECT_NE(bad_echo.err.find("1..63"), std::string::npos) << bad_echo.err;
  }
  EXPECT_EQ(run({"--speed", "max", "--duration", "1", "--sensor-id", std::string(63, 'x')}).exit_code, 0);
}

}  // namespace
